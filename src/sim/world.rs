//! A built world: stepping (with divergence detection), the joint servos, the palm, the
//! objects and their perturbations, and read access for ground truth.

use super::*;

impl World {
    /// Removes the ground (e.g. after the grasp has closed). No-op without a ground.
    pub fn remove_ground(&mut self) {
        if let Some(g) = self.ground.take() {
            self.pw.remove_collider(g);
        }
    }

    /// Whether a ground is present.
    pub fn has_ground(&self) -> bool {
        self.ground.is_some()
    }

    /// Advances one step. Never panics on numerical trouble: a non-finite or quarantined
    /// body is reported as [`StepStatus::Diverged`].
    ///
    /// Divergence is sticky: once a body or a joint is non-finite (or the engine panicked on
    /// such a state), the world never steps again, so that no non-finite joint state reaches
    /// Rapier (its motor clamp panics on NaN).
    pub fn step(&mut self) -> StepStatus {
        if self.diverged {
            return StepStatus::Diverged;
        }
        if let Some(w) = self.hand.wrist {
            let pose = iso_to_glam(&self.palm_target);
            self.pw.bodies[w].set_next_kinematic_position(pose);
        }
        self.arm_limits();
        let stepped = {
            let _rapier = crate::probe::Dependency::enter();
            let _caught = crate::probe::Caught::enter();
            let pw = std::panic::AssertUnwindSafe(&mut self.pw);
            std::panic::catch_unwind(move || {
                let pw = pw;
                pw.0.step()
            })
        };
        self.time += self.pw.integration_parameters.dt as f64;
        self.steps += 1;
        self.diverged =
            stepped.is_err() || !self.pw.quarantine().is_empty() || !self.state_finite();
        if self.diverged {
            StepStatus::Diverged
        } else {
            StepStatus::Ok
        }
    }

    /// Enables each joint's limit in Rapier only while the joint is within reach of it.
    ///
    /// Rapier builds a limit row for every joint with limits, every substep, whether or
    /// not the joint is near them; away from its limits the row's impulse bounds are
    /// [0, 0] and it changes nothing, but its build (a solve with the chain's mass matrix)
    /// and its PGS passes still cost. A row matters only once the joint is beyond a
    /// limit at the start of a substep, so it is armed when the joint is within one
    /// step's travel (at twice its current rate, plus [`LIMIT_ARM_MARGIN`]) of a limit.
    /// The motor's velocity clamp, which also reads the limits, is likewise inactive
    /// inside them. The same dynamics at less cost (the unit test below compares it with
    /// the limit rows always built, bit for bit).
    fn arm_limits(&mut self) {
        let dt = self.pw.integration_parameters.dt;
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (lo, hi) = (self.lower[j] as f32, self.upper[j] as f32);
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            let (axis, coord) = free_axis(self.joint_kinds[j]);
            let Some((mb, link)) = self.pw.multibody_joints.get_mut(*h) else {
                continue;
            };
            let rate = mb.joint_velocity(mb.link(link).expect("link"))[0];
            let l = mb.link_mut(link).expect("link");
            let q = l.joint.coords()[coord];
            let reach = 2.0 * rate.abs() * dt + LIMIT_ARM_MARGIN;
            let near = q < lo + reach || q > hi - reach;
            let data = &mut l.joint.data;
            let armed = data.limit_axes.contains(axis.into());
            if near && !armed {
                data.set_limits(axis, [lo, hi]);
            } else if !near && armed {
                data.limit_axes.remove(axis.into());
            }
        }
    }

    /// Whether every body's position and velocity and every joint's coordinate and rate
    /// are finite.
    fn state_finite(&self) -> bool {
        let finite = |h: RigidBodyHandle| {
            let rb = &self.pw.bodies[h];
            rb.translation().is_finite() && rb.linvel().is_finite() && rb.angvel().is_finite()
        };
        let joints_finite = self.hand.joints.iter().all(|h| {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let l = mb.link(link).expect("link");
            l.joint.coords().iter().all(|c| c.is_finite())
                && mb.joint_velocity(l).iter().all(|v| v.is_finite())
        });
        joints_finite
            && self.objects.iter().all(|(h, _)| finite(*h))
            && self.hand.bodies.iter().all(|h| finite(*h))
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.pw.integration_parameters.dt as f64
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.hand.joints.len()
    }

    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// Sets every joint's servo target, clamped to the joint limits. Errors (and changes
    /// nothing) on a wrong length or a non-finite value.
    pub fn set_joint_targets(&mut self, q: &[f64]) -> Result<(), SimError> {
        if q.len() != self.targets.len() {
            return Err(SimError::Length {
                what: "joint targets",
                expected: self.targets.len(),
                got: q.len(),
            });
        }
        if !q.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "joint target",
            });
        }
        for (j, &v) in q.iter().enumerate() {
            self.targets[j] = v.clamp(self.lower[j], self.upper[j]);
        }
        self.push_targets();
        Ok(())
    }

    /// The current servo targets (after clamping).
    pub fn joint_targets(&self) -> &[f64] {
        &self.targets
    }

    /// Changes a joint's servo gains (N·m/rad, N·m·s/rad, N·m); all must be finite and ≥ 0.
    pub fn set_joint_gains(
        &mut self,
        j: usize,
        stiffness: f64,
        damping: f64,
        max_torque: f64,
    ) -> Result<(), SimError> {
        if ![stiffness, damping, max_torque]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(SimError::NonFinite { what: "joint gain" });
        }
        self.gains[j] = (stiffness, damping, max_torque);
        self.push_targets();
        Ok(())
    }

    fn push_targets(&mut self) {
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (axis, _) = free_axis(self.joint_kinds[j]);
            let (k, d, t) = self.gains[j];
            if let Some((mb, link)) = self.pw.multibody_joints.get_mut(*h) {
                let data = &mut mb.link_mut(link).expect("link").joint.data;
                data.set_motor_position(axis, self.targets[j] as f32, k as f32, d as f32);
                data.set_motor_max_force(axis, t as f32);
            }
        }
    }

    /// Joint values, rad or m.
    pub fn joint_positions(&self) -> DVector<f64> {
        let mut out = DVector::zeros(self.hand.joints.len());
        self.read_joint_positions(out.as_mut_slice());
        out
    }

    /// Joint values into a caller buffer (no allocation).
    pub fn read_joint_positions(&self, out: &mut [f64]) {
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let c = mb.link(link).expect("link").joint.coords();
            out[j] = c[free_axis(self.joint_kinds[j]).1] as f64;
        }
    }

    /// Joint velocities, rad/s or m/s.
    pub fn joint_velocities(&self) -> DVector<f64> {
        let mut out = DVector::zeros(self.hand.joints.len());
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let v = mb.joint_velocity(mb.link(link).expect("link"));
            out[j] = v[0] as f64;
        }
        out
    }

    /// Pose of a hand body in the world (as Rapier has it).
    pub fn body_pose(&self, body: usize) -> Isometry3<f64> {
        iso_from_glam(self.pw.bodies[self.hand.bodies[body]].position())
    }

    /// The palm pose in the world.
    pub fn palm_pose(&self) -> Isometry3<f64> {
        self.body_pose(0)
    }

    /// Whether the palm follows [`World::set_palm_target`] (a driven palm).
    pub fn is_palm_driven(&self) -> bool {
        self.hand.wrist.is_some()
    }

    /// Sets where the palm should be at the end of the next step (driven palms only; an
    /// error for a fixed palm).
    pub fn set_palm_target(&mut self, pose: Isometry3<f64>) -> Result<(), SimError> {
        if self.hand.wrist.is_none() {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "palm",
                "the palm is fixed; build the world with HandPlacement::driven",
            )));
        }
        if !pose.translation.vector.iter().all(|v| v.is_finite())
            || !pose.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(SimError::NonFinite { what: "palm pose" });
        }
        self.palm_target = pose;
        Ok(())
    }

    /// Object pose in the world (of the body frame, which is the shape's frame).
    pub fn object_pose(&self, object: usize) -> Isometry3<f64> {
        iso_from_glam(self.pw.bodies[self.objects[object].0].position())
    }

    /// Object linear velocity (of the centre of mass) and angular velocity, world frame.
    pub fn object_velocity(&self, object: usize) -> (Vector3<f64>, Vector3<f64>) {
        let rb = &self.pw.bodies[self.objects[object].0];
        (vec_from_glam(rb.linvel()), vec_from_glam(rb.angvel()))
    }

    /// The object's collision shape, in the object frame, with the object's pose in the
    /// world (for tactile synthesis).
    pub fn object_geometry(&self, object: usize) -> (&dyn parry3d::shape::Shape, Pose) {
        let c = &self.pw.colliders[self.objects[object].1];
        (c.shape(), *c.position())
    }

    /// Pose of a hand body in the world as Rapier has it, `f32` (for tactile synthesis).
    pub fn body_pose_f32(&self, body: usize) -> Pose {
        *self.pw.bodies[self.hand.bodies[body]].position()
    }

    /// Object mass, kg.
    pub fn object_mass(&self, object: usize) -> f64 {
        self.pw.bodies[self.objects[object].0].mass() as f64
    }

    /// Object centre of mass in the world.
    pub fn object_com(&self, object: usize) -> Point3<f64> {
        point_from_glam(self.pw.bodies[self.objects[object].0].center_of_mass())
    }

    /// Adds a mass to an object at its centre of mass (a payload), kg; may be negative down
    /// to the object's own mass.
    pub fn add_object_mass(&mut self, object: usize, extra: f64) -> Result<(), SimError> {
        if !extra.is_finite() {
            return Err(SimError::NonFinite { what: "payload" });
        }
        let _rapier = crate::probe::Dependency::enter();
        let rb = &mut self.pw.bodies[self.objects[object].0];
        let current = rb.mass() as f64;
        if current + extra <= 0.0 {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "payload",
                format!("object mass would become {} kg", current + extra),
            )));
        }
        let scale = ((current + extra) / current) as f32;
        // Scale the collider density: keeps the inertia consistent with a uniform solid.
        let ch = self.objects[object].1;
        let density = self.pw.colliders[ch].density();
        self.pw.colliders[ch].set_density(density * scale);
        Ok(())
    }

    /// Constrains an object: `lock_translation[i]` forbids motion along world axis i,
    /// `lock_rotation` forbids rotation (for test rigs and guided objects).
    pub fn set_object_locks(
        &mut self,
        object: usize,
        lock_translation: [bool; 3],
        lock_rotation: bool,
    ) {
        let mut axes = LockedAxes::empty();
        for (i, flag) in [
            LockedAxes::TRANSLATION_LOCKED_X,
            LockedAxes::TRANSLATION_LOCKED_Y,
            LockedAxes::TRANSLATION_LOCKED_Z,
        ]
        .into_iter()
        .enumerate()
        {
            if lock_translation[i] {
                axes |= flag;
            }
        }
        if lock_rotation {
            axes |= LockedAxes::ROTATION_LOCKED;
        }
        self.pw.bodies[self.objects[object].0].set_locked_axes(axes, true);
    }

    /// Sets an object's friction coefficient.
    pub fn set_object_friction(&mut self, object: usize, mu: f64) -> Result<(), SimError> {
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "friction",
                format!("expected a finite value >= 0, got {mu}"),
            )));
        }
        let ch = self.objects[object].1;
        let _rapier = crate::probe::Dependency::enter();
        self.pw.colliders[ch].set_friction(mu as f32);
        Ok(())
    }

    /// Sets the external force (N) and torque (N·m), world frame, applied at the object's
    /// centre of mass on every step until changed (zero to remove).
    pub fn set_object_external_wrench(
        &mut self,
        object: usize,
        force: Vector3<f64>,
        torque: Vector3<f64>,
    ) {
        // Rapier keeps user forces from step to step: touch the body (which also books it
        // as modified, an allocation inside Rapier) only when the wrench changes.
        if self.wrenches.get(object) == Some(&(force, torque)) {
            return;
        }
        if self.wrenches.len() <= object {
            self.wrenches
                .resize(object + 1, (Vector3::zeros(), Vector3::zeros()));
        }
        self.wrenches[object] = (force, torque);
        let _rapier = crate::probe::Dependency::enter();
        let rb = &mut self.pw.bodies[self.objects[object].0];
        rb.reset_forces(false);
        rb.reset_torques(false);
        rb.add_force(vec_to_glam(&force), true);
        rb.add_torque(vec_to_glam(&torque), true);
    }

    /// Read-only access to the Rapier world (for tests and diagnostics).
    pub fn rapier(&self) -> &PhysicsWorld {
        &self.pw
    }

    /// The Rapier handle of a hand body.
    pub fn body_handle(&self, body: usize) -> RigidBodyHandle {
        self.hand.bodies[body]
    }

    /// The Rapier handle of an object body.
    pub fn object_handle(&self, object: usize) -> RigidBodyHandle {
        self.objects[object].0
    }

    /// Largest joint-limit violation, rad (0 when all joints are within limits).
    pub fn max_limit_violation(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let c = mb.link(link).expect("link").joint.coords();
            let v = c[free_axis(self.joint_kinds[j]).1] as f64;
            worst = worst.max(self.violation(j, v));
        }
        worst
    }

    /// [`World::max_limit_violation`] of joint values already read (by
    /// [`World::read_joint_positions`]), without reading the joints again.
    pub fn limit_violation(&self, q: &[f64]) -> f64 {
        q.iter()
            .enumerate()
            .fold(0.0, |worst: f64, (j, v)| worst.max(self.violation(j, *v)))
    }

    /// How far joint `j` at `v` is beyond its limits, rad (0 within them).
    fn violation(&self, j: usize, v: f64) -> f64 {
        (self.lower[j] - v).max(v - self.upper[j]).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression for `arm_limits`: a finger driven into its limit by a torque, with its
    /// servo off, moves exactly as with Rapier's limit rows always built (a world stepped
    /// without the arming), stops at the limit, and would pass it without the limit.
    #[test]
    fn armed_limits_stop_a_joint_exactly_as_limits_always_on() {
        let hand = HandModel::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/hands/four_finger/hand.toml"
        ))
        .unwrap();
        let mcp = hand
            .joints
            .iter()
            .position(|j| j.name == "index_mcp")
            .unwrap();
        let upper = hand.joints[mcp].upper;
        let cfg = WorldConfig {
            ground: None,
            ..Default::default()
        };
        let world = || {
            let mut w = World::new(&cfg, &hand, &HandPlacement::default()).unwrap();
            w.set_joint_gains(mcp, 0.0, 0.0, 0.0).unwrap();
            // Flexion of index_mcp (axis -y at the open pose), on the link it moves.
            let link = w.hand.bodies[mcp + 1];
            w.pw.bodies[link].add_torque(Vector::new(0.0, -0.6, 0.0), true);
            w
        };
        let trajectory = |mut w: World, how: &dyn Fn(&mut World)| -> Vec<f64> {
            (0..600)
                .map(|_| {
                    how(&mut w);
                    w.joint_positions()[mcp]
                })
                .collect()
        };
        let armed = trajectory(world(), &|w| {
            assert_eq!(w.step(), StepStatus::Ok);
        });
        // Rapier as built: every limit row every step.
        let always = trajectory(world(), &|w| w.pw.step());
        let mut free = world();
        for h in &free.hand.joints {
            let (mb, link) = free.pw.multibody_joints.get_mut(*h).unwrap();
            mb.link_mut(link).unwrap().joint.data.limit_axes = JointAxesMask::empty();
        }
        let free = trajectory(free, &|w| w.pw.step());

        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&armed), bits(&always), "trajectories differ");
        let peak = armed.iter().copied().fold(f64::MIN, f64::max);
        assert!(
            peak > upper - 0.01,
            "the joint never reached its limit: {peak}"
        );
        assert!(
            peak < upper + 0.01,
            "the limit did not hold: {peak} > {upper}"
        );
        let free_peak = free.iter().copied().fold(f64::MIN, f64::max);
        assert!(free_peak > upper + 0.1, "without a limit: {free_peak}");
    }
}
