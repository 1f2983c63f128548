//! Building a world: the hand as a Rapier multibody (links, joints, servos, colliders,
//! pads), the ground, and objects.

use super::*;

/// Rotation taking the x axis to `axis` (Rapier's joints act about their frame's x axis).
fn x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // Antiparallel: half a turn about z.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

pub(crate) fn shape_collider(g: &Geometry) -> (ColliderBuilder, Isometry3<f64>) {
    match g {
        Geometry::Box { half_extents: h } => (
            ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32),
            Isometry3::identity(),
        ),
        Geometry::Sphere { radius } => {
            (ColliderBuilder::ball(*radius as f32), Isometry3::identity())
        }
        Geometry::Cylinder {
            radius,
            half_length,
        } => (
            ColliderBuilder::cylinder(*half_length as f32, *radius as f32),
            // Rapier's cylinder is along y; URDF's along z.
            Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2),
        ),
        Geometry::Capsule {
            radius,
            half_length,
        } => (
            ColliderBuilder::capsule_z(*half_length as f32, *radius as f32),
            Isometry3::identity(),
        ),
        Geometry::ConvexMesh { vertices, .. } => {
            let pts: Vec<_> = vertices.iter().map(point_to_glam).collect();
            (
                ColliderBuilder::convex_hull(&pts).expect("hull validated at load"),
                Isometry3::identity(),
            )
        }
    }
}

impl World {
    /// Builds the world with the hand in `placement` and no objects.
    pub fn new(
        config: &WorldConfig,
        model: &HandModel,
        placement: &HandPlacement,
    ) -> Result<Self, SimError> {
        config.validate()?;
        let mut pw = PhysicsWorld::new();
        pw.gravity = vec_to_glam(&Vector3::from(config.gravity));
        let ip = &mut pw.integration_parameters;
        ip.dt = config.dt as f32;
        ip.num_solver_iterations = config.solver_iterations;
        ip.num_internal_pgs_iterations = config.pgs_iterations;
        ip.friction_in_bias_pass = config.friction_in_bias_pass;
        ip.friction_model = if config.coulomb_friction {
            FrictionModel::Coulomb
        } else {
            FrictionModel::Simplified
        };
        ip.contact_recycling = config.contact_recycling;
        ip.length_unit = config.length_unit as f32;
        ip.multibody_mass_tolerance = config.mass_matrix_tolerance as f32;
        ip.normalized_prediction_distance =
            (config.prediction_distance / config.length_unit) as f32;

        let n = model.num_joints();
        let q0 = placement
            .q0
            .clone()
            .unwrap_or_else(|| model.poses["open"].clone());
        if q0.len() != n {
            return Err(SimError::Length {
                what: "initial joint values",
                expected: n,
                got: q0.len(),
            });
        }
        if !q0.iter().all(|v| v.is_finite())
            || !placement
                .pose
                .translation
                .vector
                .iter()
                .all(|v| v.is_finite())
        {
            return Err(SimError::NonFinite {
                what: "hand placement",
            });
        }
        let kin = crate::model::Kinematics::new(model);
        let poses = kin.poses(q0.as_slice());

        let hand_groups = InteractionGroups::new(HAND, Group::ALL ^ HAND, InteractionTestMode::And);
        let mut bodies = Vec::with_capacity(model.bodies.len());
        let mut hand_colliders = HandColliders::default();
        for (bi, b) in model.bodies.iter().enumerate() {
            let world_pose = placement.pose * poses.bodies[bi];
            let builder = if bi == 0 && !placement.driven {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let i = &b.inertial;
            let mprops = MassProperties::with_inertia_matrix(
                vec_to_glam(&i.com),
                i.mass as f32,
                mat_to_glam(&i.inertia),
            );
            let rb = builder
                .pose(iso_to_glam(&world_pose))
                .additional_mass_properties(mprops)
                .can_sleep(false)
                .build();
            let h = pw.insert_body(rb);
            for (si, s) in b.shapes.iter().enumerate() {
                let (cb, pre) = shape_collider(&s.geometry);
                let c = cb
                    .position(iso_to_glam(&(s.origin * pre)))
                    .density(0.0)
                    .friction(config.hand_friction as f32)
                    .friction_combine_rule(CoefficientCombineRule::Min)
                    .collision_groups(hand_groups)
                    .build();
                let ch = pw.insert_collider(c, Some(h));
                hand_colliders.insert(
                    ch,
                    HandCollider {
                        body: bi,
                        shape: si,
                    },
                );
            }
            bodies.push(h);
        }
        let mut joints = Vec::with_capacity(n);
        let mut gains = Vec::with_capacity(n);
        for (j, mj) in model.joints.iter().enumerate() {
            let a = x_to(&mj.axis);
            let frame1 = iso_to_glam(&(mj.origin * Isometry3::from_parts(Default::default(), a)));
            let frame2 = iso_to_glam(&Isometry3::from_parts(Default::default(), a));
            let (mut data, axis): (GenericJoint, JointAxis) = match mj.kind {
                JointKind::Revolute => (
                    RevoluteJointBuilder::new(Vector::X).build().into(),
                    JointAxis::AngX,
                ),
                JointKind::Prismatic => (
                    PrismaticJointBuilder::new(Vector::X).build().into(),
                    JointAxis::LinX,
                ),
            };
            data.set_local_frame1(frame1);
            data.set_local_frame2(frame2);
            if mj.lower.is_finite() && mj.upper.is_finite() {
                data.set_limits(axis, [mj.lower as f32, mj.upper as f32]);
            }
            let act = model.actuators[j];
            data.set_motor_model(axis, MotorModel::ForceBased);
            data.set_motor_position(
                axis,
                mj.clamp(q0[j]) as f32,
                act.stiffness as f32,
                act.damping as f32,
            );
            data.set_motor_max_force(axis, act.max_torque as f32);
            data.set_contacts_enabled(false);
            // With a fixed palm, every chain hanging off the palm gets its own fixed base
            // body at the palm's pose and so becomes its own multibody. The chains are then
            // independent (their joint-space mass matrix is block diagonal anyway), and
            // Rapier factors four 4×4 systems per substep instead of one dense 16×16 one:
            // the same dynamics at a fraction of the cost.
            let parent = if mj.parent_body == 0 && !placement.driven {
                pw.insert_body(
                    RigidBodyBuilder::fixed()
                        .pose(iso_to_glam(&(placement.pose * poses.bodies[0])))
                        .build(),
                )
            } else {
                bodies[mj.parent_body]
            };
            let child = bodies[j + 1];
            let h = pw
                .multibody_joints
                .insert(parent, child, data, true)
                .expect("the model is a tree");
            joints.push(h);
            gains.push((act.stiffness, act.damping, act.max_torque));
        }
        for h in &joints {
            if let Some((mb, _)) = pw.multibody_joints.get_mut(*h) {
                mb.set_self_contacts_enabled(false);
            }
        }
        // Initial joint coordinates: the bodies were placed at q0; set the reduced
        // coordinates to match so that the first step does not snap them.
        for (j, h) in joints.iter().enumerate() {
            if let Some((mb, link)) = pw.multibody_joints.get_mut(*h) {
                let l = mb.link_mut(link).expect("link exists");
                let disp = [q0[j] as f32];
                l.joint.apply_displacement(&disp);
            }
        }
        for h in &joints {
            if let Some((mb, _)) = pw.multibody_joints.get_mut(*h) {
                mb.forward_kinematics(&pw.bodies, true);
                mb.update_rigid_bodies(&mut pw.bodies, true);
            }
        }
        let wrist = if placement.driven {
            let w = pw.insert_body(
                RigidBodyBuilder::kinematic_position_based()
                    .pose(iso_to_glam(&placement.pose))
                    .build(),
            );
            pw.insert_impulse_joint(w, bodies[0], FixedJointBuilder::new().build());
            Some(w)
        } else {
            None
        };

        let ground = config.ground.map(|g| {
            let c = ColliderBuilder::cuboid(5.0, 5.0, 0.05)
                .translation(Vector::new(0.0, 0.0, g.height as f32 - 0.05))
                .friction(g.friction as f32)
                .collision_groups(InteractionGroups::new(
                    GROUND,
                    Group::ALL,
                    InteractionTestMode::And,
                ))
                .build();
            pw.insert_collider(c, None)
        });

        let pads = model
            .pads
            .iter()
            .map(|p| PadSite {
                body: p.body,
                shapes: p.shape_indices.clone(),
                pose_in_body: p.pose_in_body,
                surface: p.shape.clone(),
            })
            .collect();
        Ok(World {
            pw,
            hand: HandHandles {
                bodies,
                joints,
                wrist,
            },
            joint_kinds: model.joints.iter().map(|j| j.kind).collect(),
            lower: model.joints.iter().map(|j| j.lower).collect(),
            upper: model.joints.iter().map(|j| j.upper).collect(),
            gains,
            targets: q0.iter().copied().collect(),
            hand_colliders,
            pads,
            objects: Vec::new(),
            wrenches: Vec::new(),
            ground,
            palm_target: placement.pose,
            time: 0.0,
            steps: 0,
            diverged: false,
        })
    }

    /// Adds an object; returns its index.
    pub fn add_object(&mut self, spec: &ObjectSpec) -> Result<usize, SimError> {
        spec.validate()?;
        let (cb, pre) = spec.shape.collider();
        let rb = RigidBodyBuilder::dynamic()
            .pose(iso_to_glam(&spec.pose))
            .can_sleep(false)
            .build();
        let h = self.pw.insert_body(rb);
        let volume = spec.shape.volume();
        let c = cb
            .position(iso_to_glam(&pre))
            .density((spec.mass / volume) as f32)
            .friction(spec.friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution(spec.restitution as f32)
            .collision_groups(InteractionGroups::new(
                OBJECT,
                Group::ALL,
                InteractionTestMode::And,
            ))
            .build();
        let ch = self.pw.insert_collider(c, Some(h));
        self.objects.push((h, ch));
        Ok(self.objects.len() - 1)
    }
}
