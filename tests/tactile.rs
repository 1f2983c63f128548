//! Issue 3: taxel maps carry the physics, spread like an elastomer, encode shear, and
//! degrade like real sensors, reproducibly.

use nalgebra::{Isometry3, Point3, Vector3};
use tactile_grasp::estimate::{EstimatorConfig, PadEstimator};
use tactile_grasp::metrics::EstimationError;
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{HandPlacement, ObjectShape, ObjectSpec, World, WorldConfig};
use tactile_grasp::tactile::{SensorModel, TactileSystem};

const RIG: &str = "tests/fixtures/pad_rig/hand.toml";
/// Top of the rig's pad sphere (centre 0.02 m, radius 0.012 m).
const PAD_TOP: f64 = 0.032;

fn hex_points() -> Vec<Point3<f64>> {
    tactile_grasp::model::load_convex_mesh(
        std::path::Path::new("assets/objects/hex_prism.stl"),
        Vector3::repeat(1.0),
    )
    .unwrap()
}

/// The shapes, each with the height of its origin above its lowest point when upright.
fn shapes() -> Vec<(&'static str, ObjectShape, f64)> {
    let (v, t) = tactile_grasp::model::load_trimesh(
        std::path::Path::new("assets/objects/hex_prism.stl"),
        Vector3::repeat(1.0),
    )
    .unwrap();
    vec![
        ("ball", ObjectShape::Sphere { radius: 0.02 }, 0.02),
        (
            "cuboid",
            ObjectShape::Box {
                half_extents: Vector3::new(0.02, 0.02, 0.01),
            },
            0.01,
        ),
        (
            "cylinder",
            ObjectShape::Cylinder {
                radius: 0.02,
                half_height: 0.015,
            },
            0.015,
        ),
        (
            "capsule",
            ObjectShape::Capsule {
                radius: 0.015,
                half_height: 0.01,
            },
            0.025,
        ),
        (
            "convex mesh",
            ObjectShape::ConvexMesh {
                points: hex_points(),
            },
            0.025,
        ),
        (
            "trimesh",
            ObjectShape::TriMesh {
                vertices: v,
                triangles: t,
            },
            0.025,
        ),
    ]
}

/// The rig with `shape` laid on the pad, weighing `weight` newtons; guided along z (no
/// rotation) unless `free`. (Rapier 0.36 applies no friction at all to a body with locked
/// axes, so the shear test leaves the object free.)
fn press(
    shape: ObjectShape,
    bottom: f64,
    weight: f64,
    x: f64,
    free: bool,
) -> (HandModel, World, usize) {
    let hand = HandModel::load(RIG).unwrap();
    let mut world = World::new(&WorldConfig::default(), &hand, &HandPlacement::default()).unwrap();
    let o = world
        .add_object(&ObjectSpec {
            shape,
            mass: weight / 9.81,
            friction: 0.8,
            restitution: 0.0,
            pose: Isometry3::translation(x, 0.0, PAD_TOP + bottom),
        })
        .unwrap();
    if !free {
        world.set_object_locks(o, [true, true, false], true);
    }
    (hand, world, o)
}

fn settle(world: &mut World, tactile: &mut TactileSystem, steps: usize) {
    for _ in 0..steps {
        world.step();
        let gt = world.ground_truth();
        tactile.step(world, &gt);
    }
}

fn map_force(tactile: &TactileSystem, pad: usize) -> f64 {
    let layout = &tactile.synth.pads[pad].layout;
    tactile.true_maps()[pad]
        .pressure
        .iter()
        .zip(&layout.taxels)
        .map(|(p, t)| p * t.area)
        .sum()
}

#[test]
fn maps_sum_to_the_solver_force_for_every_shape_at_0_2_and_10_newtons() {
    for (name, shape, bottom) in shapes() {
        for weight in [0.2, 10.0] {
            let (hand, mut world, _) = press(shape.clone(), bottom, weight, 0.0, false);
            let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
            settle(&mut world, &mut tactile, 400);
            let gt = world.ground_truth();
            tactile.step(&world, &gt);
            let solver = gt.pads[0].contact.normal_force;
            assert!(
                (solver - weight).abs() <= 0.02 * weight,
                "{name} {weight} N: solver says {solver}"
            );
            for pad in 0..2 {
                let sum = map_force(&tactile, pad);
                assert!(
                    (sum - solver).abs() <= 0.01 * solver,
                    "{name} {weight} N pad {pad}: map {sum} vs solver {solver}"
                );
                let lit = tactile.true_maps()[pad]
                    .pressure
                    .iter()
                    .filter(|p| **p > 0.0)
                    .count();
                assert!(lit >= 1, "{name}: nothing lit");
            }
        }
    }
}

#[test]
fn two_objects_on_one_pad_share_its_force() {
    let hand = HandModel::load(RIG).unwrap();
    let mut world = World::new(&WorldConfig::default(), &hand, &HandPlacement::default()).unwrap();
    let mut ids = Vec::new();
    for x in [-0.0052, 0.0052] {
        let o = world
            .add_object(&ObjectSpec {
                shape: ObjectShape::Box {
                    half_extents: Vector3::new(0.005, 0.01, 0.005),
                },
                mass: 0.2,
                friction: 0.8,
                restitution: 0.0,
                pose: Isometry3::translation(x, 0.0, PAD_TOP + 0.005),
            })
            .unwrap();
        world.set_object_locks(o, [true, true, false], true);
        ids.push(o);
    }
    let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
    settle(&mut world, &mut tactile, 400);
    let gt = world.ground_truth();
    tactile.step(&world, &gt);
    let solver = gt.pads[0].contact.normal_force;
    assert!(
        (solver - 2.0 * 0.2 * 9.81).abs() < 0.04 * solver,
        "solver {solver}"
    );
    assert!((map_force(&tactile, 0) - solver).abs() <= 0.01 * solver);
    // Both patches are in the map: pressure on both sides of x = 0.
    let layout = &tactile.synth.pads[0].layout;
    let side = |s: f64| -> f64 {
        tactile.true_maps()[0]
            .pressure
            .iter()
            .zip(&layout.taxels)
            .filter(|(_, t)| t.position.x * s > 1e-4)
            .map(|(p, t)| p * t.area)
            .sum()
    };
    assert!(
        side(1.0) > 0.3 * solver && side(-1.0) > 0.3 * solver,
        "{} {}",
        side(1.0),
        side(-1.0)
    );
}

#[test]
fn a_flat_face_lights_a_patch_that_grows_with_load_centred_on_the_contact() {
    let mut lit_at = Vec::new();
    for weight in [2.0, 8.0] {
        let (hand, mut world, _) = press(
            ObjectShape::Box {
                half_extents: Vector3::new(0.02, 0.02, 0.01),
            },
            0.01,
            weight,
            0.0,
            false,
        );
        let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
        let mut est = PadEstimator::new(&tactile.synth.pads[0], &EstimatorConfig::default());
        settle(&mut world, &mut tactile, 400);
        let gt = world.ground_truth();
        tactile.step(&world, &gt);
        let e = est.update(&tactile.readings()[0], &hand.pads[0].pose_in_body);
        let lit = tactile.true_maps()[0]
            .pressure
            .iter()
            .filter(|p| **p > 0.0)
            .count();
        let pitch = tactile.synth.pads[0].layout.pitch;
        let err = EstimationError::of(&e, &gt.pads[0], &world.palm_pose());
        eprintln!(
            "{weight} N: {lit} taxels lit, pitch {:.2} mm, CoP error {:.3} mm, F_n {:.3}",
            pitch * 1e3,
            err.cop_mm,
            e.f_n
        );
        assert!(
            err.cop_mm * 1e-3 <= pitch,
            "CoP {} mm from the contact point",
            err.cop_mm
        );
        assert!(err.f_n_rel.abs() < 0.01);
        lit_at.push(lit);
    }
    assert!(lit_at[0] >= 9, "2 N lights {} taxels", lit_at[0]);
    assert!(
        lit_at[1] > lit_at[0],
        "8 N lights {} <= {}",
        lit_at[1],
        lit_at[0]
    );
}

#[test]
fn a_known_tangential_load_is_recovered_from_both_pad_kinds() {
    // A flat plate (centre 4 mm above the contact, well below the 12 mm pad radius) rests
    // stiffly on the sphere: it barely rocks, so the contact point itself hardly moves.
    let (hand, mut world, o) = press(
        ObjectShape::Box {
            half_extents: Vector3::new(0.02, 0.02, 0.004),
        },
        0.004,
        4.0,
        0.0,
        true,
    );
    let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
    let cfg = EstimatorConfig::default();
    let mut est: Vec<_> = tactile
        .synth
        .pads
        .iter()
        .map(|p| PadEstimator::new(p, &cfg))
        .collect();
    let mut run = |world: &mut World, tactile: &mut TactileSystem, n: usize| {
        let mut out = Vec::new();
        for _ in 0..n {
            world.step();
            let gt = world.ground_truth();
            tactile.step(world, &gt);
            out = (0..2)
                .map(|i| est[i].update(&tactile.readings()[i], &hand.pads[i].pose_in_body))
                .collect();
        }
        out
    };
    run(&mut world, &mut tactile, 300);
    // Push 1 N along +x, applied as if at the contact point (the torque cancels the moment
    // about it): below mu m g = 3.2 N, so static friction at the pad carries it.
    let push = Vector3::new(1.0, 0.0, 0.0);
    let lever = Vector3::new(0.0, 0.0, 0.004);
    world.set_object_external_wrench(o, push, -lever.cross(&push));
    let e = run(&mut world, &mut tactile, 300);
    let (v, _) = world.object_velocity(o);
    assert!(v.norm() < 1e-3, "object must not slide: {v:?}");
    let truth_on_pad = -world.ground_truth().pads[0].contact.tangential_force;
    // The solver's tangential force on the pad is the push (within the box's slight rocking).
    assert!(
        (truth_on_pad - push).norm() < 0.05,
        "solver tangential force {truth_on_pad:?}"
    );
    let three_axis = (e[1].f_t - truth_on_pad).norm() / truth_on_pad.norm();
    let pressure_only = (e[0].f_t - truth_on_pad).norm() / truth_on_pad.norm();
    eprintln!(
        "3-axis {:?} ({:.1}%), pressure-only {:?} ({:.1}%)",
        e[1].f_t,
        three_axis * 100.0,
        e[0].f_t,
        pressure_only * 100.0
    );
    assert!(
        three_axis <= 0.10,
        "3-axis shear error {:.1}%",
        three_axis * 100.0
    );
    assert!(
        pressure_only <= 0.20,
        "pressure-only shear error {:.1}%",
        pressure_only * 100.0
    );
    // gamma and h follow from the estimates (mu 0.8): inside the cone.
    assert!(e[1].gamma > 0.0 && e[1].h < 0.0);
}

#[test]
fn dead_taxels_degrade_gracefully_and_an_all_dead_pad_reads_no_contact() {
    for (fraction, seed) in [(0.25, 3u64), (0.25, 4), (0.25, 5), (1.0, 6)] {
        let (hand, mut world, _) = press(
            ObjectShape::Box {
                half_extents: Vector3::new(0.02, 0.02, 0.01),
            },
            0.01,
            4.0,
            0.0,
            false,
        );
        let model = SensorModel {
            dead_fraction: fraction,
            ..Default::default()
        };
        let mut tactile = TactileSystem::new(&hand, &model, seed).unwrap();
        let mut est = PadEstimator::new(&tactile.synth.pads[0], &EstimatorConfig::default());
        let mut e = Default::default();
        for _ in 0..400 {
            world.step();
            let gt = world.ground_truth();
            tactile.step(&world, &gt);
            e = est.update(&tactile.readings()[0], &hand.pads[0].pose_in_body);
            assert!(
                e.f_n.is_finite()
                    && e.h.is_finite()
                    && e.gamma.is_finite()
                    && e.cop.coords.iter().all(|v| v.is_finite())
            );
        }
        let truth = world.ground_truth().pads[0].contact.normal_force;
        if fraction < 1.0 {
            let rel = (e.f_n - truth).abs() / truth;
            eprintln!(
                "{}% dead (seed {seed}): F_n {:.3} vs {:.3} ({:.1}%), {} repaired",
                fraction * 100.0,
                e.f_n,
                truth,
                rel * 100.0,
                est.dead_taxels().len()
            );
            assert!(rel <= 0.30, "F_n error {:.1}%", rel * 100.0);
            assert!(e.in_contact);
        } else {
            assert!(
                !e.in_contact && e.f_n == 0.0 && e.h == -1.0 && e.gamma == 0.0,
                "{e:?}"
            );
        }
    }
}

#[test]
fn in_a_held_grasp_every_pad_estimate_matches_the_physics() {
    use tactile_grasp::estimate::Perception;
    use tactile_grasp::grasp::GraspSetup;
    for three_axis in [true, false] {
        let mut hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
        for p in &mut hand.pads {
            p.taxels.three_axis = three_axis;
        }
        let setup = GraspSetup::four_finger_cube(&hand).unwrap();
        let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
        let mut perception =
            Perception::new(&hand, &tactile.synth.pads, &EstimatorConfig::default());
        // Run the estimators through the closing too: pressure-only pads calibrate their rest
        // centre of pressure at first contact.
        let mut world = World::new(
            &WorldConfig {
                ground: Some(Default::default()),
                ..Default::default()
            },
            &hand,
            &setup.placement,
        )
        .unwrap();
        world.add_object(&setup.object).unwrap();
        let open = hand.poses["open"].clone();
        let mut errs = Vec::new();
        for i in 0..1200 {
            let s = ((i + 1) as f64 / 300.0).min(1.0);
            world
                .set_joint_targets((&open * (1.0 - s) + &setup.grasp * s).as_slice())
                .unwrap();
            if i == 499 {
                // Closed on the cube still on the table: no tangential load yet, tare.
                perception.tare();
            }
            if i == 500 {
                world.remove_ground();
            }
            world.step();
            let gt = world.ground_truth();
            tactile.step(&world, &gt);
            let q = world.joint_positions();
            let est = perception.update(q.as_slice(), tactile.readings());
            errs = (0..4)
                .map(|k| EstimationError::of(&est[k], &gt.pads[k], &world.palm_pose()))
                .collect();
        }
        for (i, e) in errs.iter().enumerate() {
            let pitch = tactile.synth.pads[i].layout.pitch * 1e3;
            eprintln!(
                "{} pad {i}: F_n {:.3} N ({:+.2}%), CoP {:.2} mm (pitch {pitch:.2}), shear err {:.3} N, gamma err {:.3} N (true gamma {:.3})",
                if three_axis {
                    "3-axis"
                } else {
                    "pressure-only"
                },
                e.true_f_n,
                e.f_n_rel * 100.0,
                e.cop_mm,
                e.shear_n,
                e.gamma_n,
                e.true_gamma
            );
            assert!(e.true_f_n > 0.1, "pad {i} carries load");
            assert!(
                e.f_n_rel.abs() < 0.01,
                "pad {i}: F_n error {:.2}%",
                e.f_n_rel * 100.0
            );
            assert!(e.cop_mm < pitch, "pad {i}: CoP {:.2} mm off", e.cop_mm);
            assert!(!e.true_slip, "held: no slip");
            if three_axis {
                assert!(
                    e.shear_n < 0.05 * e.true_f_n.max(1.0),
                    "pad {i}: shear error {:.3} N",
                    e.shear_n
                );
            } else {
                // Tared on the table, the pressure-only estimate still reads the contact
                // point's own motion over the fingertip (the fingers flex under the load,
                // the cube creeps) as shear: in this grasp it reads 0.07-0.58 N against true
                // shears of 0.13-0.47 N, one pad in the opposite direction. The controlled
                // test above bounds the model; here the error is reported, not bounded.
                let est = world.palm_pose() * perception.estimates()[i].f_t;
                let truth = -world.ground_truth().pads[i].contact.tangential_force;
                eprintln!(
                    "  pressure-only f_t {:?} N vs true {:?} N",
                    est.as_slice(),
                    truth.as_slice()
                );
                assert!(est.iter().all(|v| v.is_finite()));
            }
        }
    }
}

/// Issue 12, part 8: a pad senses only the contacts on its sensing surface.
fn housing_rig_with(objects: &[(f64, f64)]) -> (World, TactileSystem, Vec<usize>) {
    let hand = HandModel::load("tests/fixtures/pad_rig/housing.toml").unwrap();
    let mut world = World::new(&WorldConfig::default(), &hand, &HandPlacement::default()).unwrap();
    let ids = objects
        .iter()
        .map(|&(x, z)| {
            let o = world
                .add_object(&ObjectSpec {
                    shape: ObjectShape::Box {
                        half_extents: Vector3::repeat(0.005),
                    },
                    mass: 0.05,
                    friction: 0.8,
                    restitution: 0.0,
                    pose: Isometry3::translation(x, 0.0, z),
                })
                .unwrap();
            world.set_object_locks(o, [true, true, false], true);
            o
        })
        .collect();
    let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
    settle(&mut world, &mut tactile, 400);
    (world, tactile, ids)
}

#[test]
fn a_contact_on_the_link_beside_the_pad_leaves_the_map_empty() {
    // A 1 cm, 50 g cube on the housing (top at 30 mm), clear of the pad sphere.
    let (world, mut tactile, ids) = housing_rig_with(&[(0.026, 0.0355)]);
    let gt = world.ground_truth();
    tactile.step(&world, &gt);
    let weight = 0.05 * 9.81;
    let on_housing: f64 = gt
        .points
        .iter()
        .filter(|(o, c)| *o == ids[0] && matches!(c.other, tactile_grasp::sim::Other::Hand { .. }))
        .map(|(_, c)| c.normal_force())
        .sum();
    assert!(
        (on_housing - weight).abs() < 0.02 * weight,
        "the housing carries the cube: {on_housing} N"
    );
    assert!(!gt.pads[0].in_contact, "{:?}", gt.pads[0]);
    assert_eq!(map_force(&tactile, 0), 0.0);
    let u = gt.unsensed_on(ids[0]);
    assert!(
        u.count > 0 && (u.normal_force - on_housing).abs() < 1e-9,
        "{u:?}"
    );
}

#[test]
fn the_map_sums_to_the_force_of_the_contacts_on_the_pad_only() {
    // One cube on the pad's top, one on the housing: the map carries the first only.
    let (world, mut tactile, ids) = housing_rig_with(&[(0.0, PAD_TOP + 0.005), (0.026, 0.0355)]);
    let gt = world.ground_truth();
    tactile.step(&world, &gt);
    let weight = 0.05 * 9.81;
    let on_pad: f64 = gt
        .points
        .iter()
        .filter(|(_, c)| c.sensed_by(0))
        .map(|(_, c)| c.normal_force())
        .sum();
    assert!(
        (on_pad - weight).abs() < 0.02 * weight,
        "pad carries {on_pad} N"
    );
    assert!((gt.pads[0].contact.normal_force - on_pad).abs() < 1e-9);
    let sum = map_force(&tactile, 0);
    assert!(
        (sum - on_pad).abs() <= 0.01 * on_pad,
        "map {sum} vs pad contacts {on_pad}"
    );
    let u = gt.unsensed_on(ids[1]);
    assert!((u.normal_force - weight).abs() < 0.02 * weight, "{u:?}");
    assert_eq!(gt.unsensed_on(ids[0]).count, 0, "{:?}", gt.points);
}
