//! Issue 2, part 4: ground-truth contact wrenches against statics.

use nalgebra::{Isometry3, Vector3};
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{GroundConfig, HandPlacement, ObjectSpec, Other, World, WorldConfig};

fn ground_world() -> (World, usize) {
    let hand = HandModel::load("assets/hands/three_finger/hand.toml").unwrap();
    let config = WorldConfig {
        ground: Some(GroundConfig::default()),
        ..Default::default()
    };
    // The hand far away: only the box and the ground interact.
    let placement = HandPlacement {
        pose: Isometry3::translation(1.0, 1.0, 1.0),
        ..Default::default()
    };
    let mut world = World::new(&config, &hand, &placement).unwrap();
    let mut b = ObjectSpec::cube(0.05, 0.2);
    b.pose = Isometry3::translation(0.0, 0.0, 0.025);
    let o = world.add_object(&b).unwrap();
    (world, o)
}

#[test]
fn box_resting_on_the_ground_reports_forces_summing_to_mg() {
    let (mut world, o) = ground_world();
    for _ in 0..500 {
        world.step();
    }
    let gt = world.ground_truth();
    let f: Vector3<f64> = gt
        .points
        .iter()
        .filter(|(oi, c)| *oi == o && c.other == Other::Ground)
        .map(|(_, c)| c.force)
        .sum();
    let mg = 0.2 * 9.81;
    assert!(
        (f.z - mg).abs() <= 0.01 * mg,
        "ground force {f:?}, m g = {mg}"
    );
    assert!(
        f.xy().norm() <= 0.01 * mg,
        "no horizontal force at rest: {f:?}"
    );
    // Each point pushes the box up, along its normal.
    for (_, c) in &gt.points {
        assert!(c.normal.z > 0.99 && c.normal_force() >= 0.0, "{c:?}");
    }
}

#[test]
fn static_friction_on_the_ground_balances_a_horizontal_push() {
    // A push below mu m g: the box stays, so friction must be exactly -push. This pins the
    // sign and basis of the tangential impulses, which a resting box cannot.
    let (mut world, o) = ground_world();
    let push = Vector3::new(0.6, -0.9, 0.0); // N; mu m g = 0.8 * 1.962 = 1.57 N
    world.set_object_external_wrench(o, push, Vector3::zeros());
    for _ in 0..500 {
        world.step();
    }
    let (v, _) = world.object_velocity(o);
    assert!(v.norm() < 1e-3, "box should not slide: v = {v:?}");
    let f = world.ground_truth().total_force_on(o);
    let err = (f.xy() + push.xy()).norm();
    assert!(err <= 0.01 * push.norm(), "friction {f:?} vs push {push:?}");
}

#[test]
fn sliding_box_reported_friction_is_the_force_that_decelerates_it() {
    // Momentum balance over one step: m (v1 - v0) / dt = push + reported contact force.
    let (mut world, o) = ground_world();
    let push = Vector3::new(3.0, 0.0, 0.0); // above mu m g = 1.57 N
    world.set_object_external_wrench(o, push, Vector3::zeros());
    for _ in 0..200 {
        world.step();
    }
    let (v0, _) = world.object_velocity(o);
    world.step();
    let (v1, _) = world.object_velocity(o);
    let gt = world.ground_truth();
    let f = gt.total_force_on(o);
    let m = world.object_mass(o);
    let dt = world.dt();
    let lhs = m * (v1 - v0) / dt;
    let rhs = push + f + Vector3::new(0.0, 0.0, -9.81 * m);
    assert!(v0.x > 0.1, "box slides along the push: {v0:?}");
    assert!(
        (lhs - rhs).norm() <= 0.02 * push.norm(),
        "m dv/dt = {lhs:?}, forces = {rhs:?}"
    );
    // Coulomb: friction opposes the motion and lies on (within 10% of) the cone.
    let (ft, fnorm) = (f.xy().norm(), f.z);
    assert!(
        f.x < 0.0 && ft <= 0.8 * fnorm * 1.001 && ft >= 0.9 * 0.8 * fnorm,
        "friction {f:?}"
    );
    for (_, c) in &gt.points {
        assert!(
            c.relative_velocity.x > 0.1,
            "slip velocity {:?}",
            c.relative_velocity
        );
    }
}

#[test]
fn fingertip_pads_of_a_held_box_carry_its_weight() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let (mut world, _) = setup
        .held_world(&WorldConfig::default(), &hand, 0.3)
        .unwrap();
    for _ in 0..500 {
        world.step();
    }
    let gt = world.ground_truth();
    let pad_sum: Vector3<f64> = gt.pads.iter().map(|p| p.contact.force).sum();
    let mg = 0.1 * 9.81;
    assert!(
        gt.pads.iter().all(|p| p.in_contact),
        "every pad touches: {:?}",
        gt.pads
    );
    assert!(
        (pad_sum.z - mg).abs() <= 0.02 * mg && pad_sum.xy().norm() <= 0.02 * mg,
        "pads carry {pad_sum:?}, m g = {mg}"
    );
    // Internal forces: thumb normal force balances the three fingers'.
    let thumb = gt.pads[3].contact.normal_force;
    let fingers: f64 = gt.pads[..3].iter().map(|p| p.contact.normal_force).sum();
    assert!(
        (thumb - fingers).abs() <= 0.05 * thumb,
        "thumb {thumb} vs fingers {fingers}"
    );
    // Each pad pushes along +-x (the pinch axis in the palm frame = +-x in the world).
    for p in &gt.pads {
        assert!(p.contact.normal.x.abs() > 0.95, "{:?}", p.contact.normal);
    }
}

#[test]
fn every_object_shape_rests_with_forces_summing_to_mg() {
    use nalgebra::Point3;
    use tactile_grasp::sim::ObjectShape;
    let hex = tactile_grasp::model::load_convex_mesh(
        std::path::Path::new("assets/objects/hex_prism.stl"),
        Vector3::repeat(1.0),
    )
    .unwrap();
    assert_eq!(hex.len(), 12, "the prism's hull has 12 corners");
    let shapes: Vec<(ObjectShape, f64)> = vec![
        (
            ObjectShape::Box {
                half_extents: Vector3::new(0.03, 0.02, 0.01),
            },
            0.01,
        ),
        (ObjectShape::Sphere { radius: 0.02 }, 0.02),
        (
            ObjectShape::Cylinder {
                radius: 0.02,
                half_height: 0.03,
            },
            0.03,
        ),
        (
            ObjectShape::Capsule {
                radius: 0.015,
                half_height: 0.02,
            },
            0.015,
        ),
        (
            ObjectShape::ConvexMesh {
                points: hex.iter().map(|p| Point3::new(p.x, p.y, p.z)).collect(),
            },
            0.025,
        ),
    ];
    for (shape, z) in shapes {
        let (mut world, _) = ground_world();
        let o = world
            .add_object(&ObjectSpec {
                shape: shape.clone(),
                mass: 0.15,
                friction: 0.8,
                restitution: 0.0,
                // Capsules lie on their side (upright they would topple and roll).
                pose: if matches!(shape, ObjectShape::Capsule { .. }) {
                    Isometry3::new(
                        Vector3::new(0.2, 0.0, z),
                        Vector3::x() * std::f64::consts::FRAC_PI_2,
                    )
                } else {
                    Isometry3::translation(0.2, 0.0, z)
                },
            })
            .unwrap();
        for _ in 0..800 {
            world.step();
        }
        let (v0, _) = world.object_velocity(o);
        world.step();
        let (v1, _) = world.object_velocity(o);
        assert!(
            (world.object_mass(o) - 0.15).abs() < 1e-5,
            "{shape:?}: mass {}",
            world.object_mass(o)
        );
        let f = world.ground_truth().total_force_on(o);
        let mg = 0.15 * 9.81;
        assert!((f.z - mg).abs() <= 0.01 * mg, "{shape:?}: {f:?}");
        // Horizontally, whatever friction remains (a lying capsule may still roll slowly)
        // is exactly what changes the momentum.
        let dp = 0.15 * (v1 - v0) / world.dt();
        assert!(
            (dp.xy() - f.xy()).norm() <= 0.01 * mg,
            "{shape:?}: m dv/dt {dp:?} vs {f:?}"
        );
    }
}

#[test]
fn a_payload_adds_its_weight_to_the_contact_forces() {
    let (mut world, o) = ground_world();
    for _ in 0..300 {
        world.step();
    }
    world.add_object_mass(o, 0.1).unwrap();
    for _ in 0..300 {
        world.step();
    }
    assert!(
        (world.object_mass(o) - 0.3).abs() < 1e-5,
        "mass {}",
        world.object_mass(o)
    );
    let f = world.ground_truth().total_force_on(o);
    assert!((f.z - 0.3 * 9.81).abs() <= 0.01 * 0.3 * 9.81, "{f:?}");
    assert!(
        world.add_object_mass(o, -0.5).is_err(),
        "a mass cannot go negative"
    );
    assert!(world.add_object_mass(o, f64::NAN).is_err());
}
