//! Grasp search ([`tactile_grasp::search`]): the pinch poses the project ships (found by
//! hand or by outside scripts) are found again, or grasps of at least their quality; the
//! scenario key and the `hand grasp` command use it.

use crate::common::{tg, tmp_dir};
use nalgebra::{Isometry3, Vector3};
use tactile_grasp::model::HandModel;
use tactile_grasp::search::{SearchConfig, evaluate, search};
use tactile_grasp::sim::ObjectShape;

fn hand(name: &str) -> HandModel {
    HandModel::load(format!(
        "{}/assets/hands/{name}/hand.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// The search, on the object where the shipped pose grasps it, finds the shipped pose
/// (every joint within 0.05 rad) or a grasp whose ε is at least 95% of the shipped
/// pose's (its first contacts on the way from the open pose: the shipped poses are joint
/// targets). The 5%: the shipped four-finger pads meet the cube 0.115 rad off its normals,
/// a grasp the search, which holds pad normals within 0.05 rad of opposed, does not make.
fn reproduces(hand_name: &str, pose: &str, pads: &[usize], object: ObjectShape, at: Vector3<f64>) {
    let h = hand(hand_name);
    let cfg = SearchConfig {
        pads: pads.to_vec(),
        ..Default::default()
    };
    let in_palm = Isometry3::translation(at.x, at.y, at.z);
    // The shipped pose is a joint target: its grasp is where each finger first touches
    // on the way to it from the open pose.
    let touch = first_contact(&h, &h.poses[pose], pads, &object, &at);
    let shipped = evaluate(&h, &object, &in_palm, &cfg, &touch).unwrap();
    let r = search(&h, &object, &in_palm, &cfg).unwrap();
    let best = r
        .candidates
        .first()
        .unwrap_or_else(|| panic!("{hand_name}: nothing found"));
    eprintln!(
        "{hand_name}: search eps {:.4} (of {} grasps, {} starts), shipped {:.4} (gap {:.2} mm, normals {:.3} rad)",
        best.quality.epsilon,
        r.candidates.len(),
        r.starts,
        shipped.quality.epsilon,
        shipped.gap * 1e3,
        shipped.normal_error
    );
    let near = r.candidates.iter().any(|c| {
        c.q.iter()
            .zip(h.poses[pose].iter())
            .all(|(a, b)| (a - b).abs() < 0.05)
    });
    assert!(
        near || best.quality.epsilon >= 0.95 * shipped.quality.epsilon,
        "{hand_name}: best eps {} < shipped {} (gap {:.2} mm, normals {:.3} rad)",
        best.quality.epsilon,
        shipped.quality.epsilon,
        shipped.gap * 1e3,
        shipped.normal_error
    );
    // What is found is a grasp: on the surface, normals opposed, nothing inside the object.
    assert!(
        best.quality.force_closure,
        "{hand_name}: {:?}",
        best.quality
    );
    assert!(best.gap < 5e-4 && best.normal_error < 0.05 && best.penetration < 1e-3);
    // Same seed, same ranking, to the bit.
    let again = search(&h, &object, &in_palm, &cfg).unwrap();
    assert_eq!(again.candidates[0].q, best.q);
}

/// Signed distance of a palm-frame point to the object centred at `at` (an independent,
/// analytic implementation for the sphere and the box).
fn signed_distance(object: &ObjectShape, at: &Vector3<f64>, p: &nalgebra::Point3<f64>) -> f64 {
    let v = p.coords - at;
    match object {
        ObjectShape::Sphere { radius } => v.norm() - radius,
        ObjectShape::Box { half_extents: h } => {
            let d = v.abs() - h;
            let outside = d.map(|x| x.max(0.0)).norm();
            outside + d.max().min(0.0)
        }
        _ => unimplemented!("only the shapes of the shipped pinches"),
    }
}

/// Each pad's chain moves from the open pose toward `target` (the others wait) until the
/// pad centre reaches the surface.
fn first_contact(
    h: &HandModel,
    target: &nalgebra::DVector<f64>,
    pads: &[usize],
    object: &ObjectShape,
    at: &Vector3<f64>,
) -> nalgebra::DVector<f64> {
    let kin = tactile_grasp::model::Kinematics::new(h);
    let open = &h.poses["open"];
    let mut q = open.clone();
    for &p in pads {
        let pad = &h.pads[p];
        let chain = h.chain(pad.body);
        let at_s = |s: f64, q: &mut nalgebra::DVector<f64>| {
            for &j in &chain {
                q[j] = open[j] + (target[j] - open[j]) * s;
            }
        };
        let dist = |q: &nalgebra::DVector<f64>| {
            let poses = kin.poses(q.as_slice());
            signed_distance(
                object,
                at,
                &(poses.bodies[pad.body] * pad.pose_in_body * pad.shape.centre()),
            )
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        at_s(1.0, &mut q);
        if dist(&q) > 0.0 {
            continue;
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            at_s(mid, &mut q);
            if dist(&q) > 0.0 { lo = mid } else { hi = mid }
        }
        at_s(hi, &mut q);
    }
    q
}

#[test]
fn grasp_search_finds_the_allegro_sphere_pinch_or_a_better_one() {
    reproduces(
        "allegro",
        "pinch_sphere60",
        &[0, 1, 3],
        ObjectShape::Sphere { radius: 0.03 },
        Vector3::new(0.1162, 0.0440, -0.0240),
    );
}

#[test]
fn grasp_search_finds_the_three_finger_sphere_pinch_or_a_better_one() {
    // The sphere of `three_finger.toml`: 3 cm, centre 10.5 cm along the palm's z.
    reproduces(
        "three_finger",
        "pinch_sphere60",
        &[0, 1, 2],
        ObjectShape::Sphere { radius: 0.03 },
        Vector3::new(0.0, 0.0, 0.105),
    );
}

#[test]
fn grasp_search_finds_the_four_finger_cube_pinch_or_a_better_one() {
    // The cube of `slip.toml`: 5 cm, centre 13 cm along the palm's z.
    reproduces(
        "four_finger",
        "pinch_cube50",
        &[0, 1, 2, 3],
        ObjectShape::Box {
            half_extents: Vector3::repeat(0.025),
        },
        Vector3::new(0.0, 0.0, 0.13),
    );
}

#[test]
fn a_grasp_search_scenario_holds_and_a_search_that_finds_nothing_is_a_located_error() {
    let (code, out, err) = tg(&[
        "scenario",
        "scenarios/search_allegro.toml",
        "--out",
        tmp_dir("search").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("PASS") && out.contains("held"), "{out}");
    // The object out of reach: the error names the key and what the search saw.
    let dir = tmp_dir("search-bad");
    let text = std::fs::read_to_string("scenarios/search_allegro.toml")
        .unwrap()
        .replace(
            "pose = { xyz = [-0.024, 0.044, 0.03] }",
            "pose = { xyz = [-0.5, 0.044, 0.03] }",
        )
        .replace(
            "../assets",
            &format!("{}/assets", env!("CARGO_MANIFEST_DIR")),
        );
    let f = dir.join("far.toml");
    std::fs::write(&f, text).unwrap();
    let (code, _, err) = tg(&["validate", f.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("grasp.search: found 0 grasp(s)"), "{err}");
    assert!(err.contains("far.toml:"), "{err}");
}

#[test]
fn hand_grasp_writes_a_pose_that_loads_and_refuses_bad_input() {
    let dir = tmp_dir("hand-grasp");
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/three_finger");
    for f in ["hand.toml", "three_finger.urdf"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let h = dir.join("hand.toml");
    let hs = h.to_str().unwrap();
    let sphere = r#"{ type = "sphere", radius = 0.03 }"#;
    let (code, out, err) = tg(&[
        "hand", "grasp", hs, "--pads", "f1,f2,f3", "--object", sphere, "--write", "found",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("wrote [poses.found]"), "{out}");
    assert!(out.contains("[grasp]\npose = \"found\""), "{out}");
    let hand = HandModel::load(&h).unwrap();
    assert!(hand.poses.contains_key("found"));
    // The same name again, an unknown pad, a bad shape, a bad --at.
    let (code, _, err) = tg(&[
        "hand", "grasp", hs, "--pads", "f1,f2", "--object", sphere, "--write", "found",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("already has a pose 'found'"), "{err}");
    let (code, _, err) = tg(&[
        "hand", "grasp", hs, "--pads", "f1,thumb", "--object", sphere,
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no pad 'thumb'") && err.contains("f1, f2, f3"),
        "{err}"
    );
    let (code, _, err) = tg(&[
        "hand",
        "grasp",
        hs,
        "--pads",
        "f1,f2",
        "--object",
        "{ type = \"cone\" }",
    ]);
    assert_eq!(code, 2);
    assert!(err.starts_with("error: --object:"), "{err}");
    let (code, _, err) = tg(&[
        "hand", "grasp", hs, "--pads", "f1,f2", "--object", sphere, "--at", "1,2",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("expected X,Y,Z"), "{err}");
}

#[test]
fn the_estimated_grasp_quality_matches_the_true_one_on_an_ideal_sensor() {
    // slip.toml (the ideal sensor): the ε from the estimated contacts (centres of pressure,
    // pad normals, torques about their centroid) within 5% of the true contacts' ε (about
    // the true centre of mass); a cube pinched by four pads is in force closure.
    let out = tmp_dir("quality");
    let (code, _, err) = tg(&[
        "scenario",
        "scenarios/slip.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let q = &s["outcome"]["grasp_quality"];
    let (est, truth, plan) = (
        q["epsilon_estimated"].as_f64().unwrap(),
        q["epsilon_true"].as_f64().unwrap(),
        q["epsilon_planned"].as_f64().unwrap(),
    );
    assert!(truth > 0.1, "{q}");
    assert!((est - truth).abs() < 0.05 * truth, "{q}");
    assert!((plan - truth).abs() < 0.1 * truth, "{q}");
}
