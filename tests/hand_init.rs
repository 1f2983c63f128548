//! `tactile-grasp hand init URDF`: the proposed hand.toml loads, its pads lie on their links
//! and face the way their fingers close. The independent expectation is the hand.toml the
//! project ships for each of its hands (written by hand): the same links and normals.

use crate::common::{tg, tmp_dir};
use nalgebra::Vector3;
use std::path::Path;
use tactile_grasp::model::{HandModel, Kinematics};

/// Pad link → (centre, normal) in the palm frame, open pose.
fn pads_open(hand: &HandModel) -> Vec<(String, nalgebra::Point3<f64>, Vector3<f64>)> {
    let kin = Kinematics::new(hand);
    let at = kin.poses(hand.poses["open"].as_slice());
    hand.pads
        .iter()
        .map(|p| {
            let pose = at.bodies[p.body] * p.pose_in_body;
            (
                p.link.clone(),
                pose * p.shape.centre(),
                pose.rotation * Vector3::z(),
            )
        })
        .collect()
}

fn init_copy(hand: &str, urdf: &str) -> (std::path::PathBuf, String) {
    let dir = tmp_dir("init");
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/hands")
        .join(hand);
    for e in std::fs::read_dir(&src).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() && e.file_name() != "hand.toml" {
            std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
        }
    }
    if src.join("meshes").exists() {
        std::fs::create_dir_all(dir.join("meshes")).unwrap();
        for e in std::fs::read_dir(src.join("meshes")).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), dir.join("meshes").join(e.file_name())).unwrap();
        }
    }
    let u = dir.join(urdf);
    let (code, out, err) = tg(&["hand", "init", u.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    (dir, out)
}

#[test]
fn hand_init_proposes_the_shipped_pads_of_all_three_hands() {
    for (hand, urdf) in [
        ("allegro", "allegro_hand_right.urdf"),
        ("four_finger", "four_finger.urdf"),
        ("three_finger", "three_finger.urdf"),
    ] {
        let (dir, out) = init_copy(hand, urdf);
        assert!(out.contains("wrote "), "{out}");
        let proposed = HandModel::load(dir.join("hand.toml")).unwrap();
        let shipped = HandModel::load(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assets/hands")
                .join(hand)
                .join("hand.toml"),
        )
        .unwrap();
        let (p, s) = (pads_open(&proposed), pads_open(&shipped));
        assert_eq!(p.len(), s.len(), "{hand}");
        for ((pl, pc, pn), (sl, sc, sn)) in p.iter().zip(&s) {
            assert_eq!(pl, sl, "{hand}");
            assert!((pc - sc).norm() < 1e-5, "{hand} {pl}: centre {pc} vs {sc}");
            assert!(pn.dot(sn) > 1.0 - 1e-9, "{hand} {pl}: normal {pn} vs {sn}");
        }
        // Pads are named after the finger a link's name says (the four-finger hand's are the
        // shipped names), else after the link.
        let names: Vec<&str> = proposed.pads.iter().map(|p| p.name.as_str()).collect();
        match hand {
            "four_finger" => assert_eq!(names, ["index", "middle", "ring", "thumb"]),
            _ => assert!(proposed.pads.iter().all(|p| p.name == p.link), "{names:?}"),
        }
        // Same joints, limits and open pose; the Allegro's gains are the shipped ones.
        assert_eq!(proposed.poses["open"], shipped.poses["open"], "{hand}");
        if hand == "allegro" {
            for (a, b) in proposed.actuators.iter().zip(&shipped.actuators) {
                assert_eq!((a.stiffness, a.damping), (b.stiffness, b.damping));
                assert_eq!(a.max_torque, b.max_torque);
            }
        }
        // `hand check` agrees: every pad on its surface.
        let (code, out, err) = tg(&["hand", "check", dir.join("hand.toml").to_str().unwrap()]);
        assert_eq!(code, 0, "{out}{err}");
    }
}

#[test]
fn hand_init_fits_pads_to_a_mesh_tip_a_box_and_a_capsule() {
    let dir = tmp_dir("init-fingers");
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/init_fingers");
    for f in ["fingers.urdf", "tip.stl", "distal.stl"] {
        std::fs::copy(fx.join(f), dir.join(f)).unwrap();
    }
    let out_file = dir.join("sub").join("my_hand.toml");
    std::fs::create_dir_all(out_file.parent().unwrap()).unwrap();
    let u = dir.join("fingers.urdf");
    let (code, out, err) = tg(&[
        "hand",
        "init",
        u.to_str().unwrap(),
        "--output",
        out_file.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let text = std::fs::read_to_string(&out_file).unwrap();
    // The URDF is named relative to the file written.
    assert!(text.contains("urdf = \"../fingers.urdf\""), "{text}");
    let hand = HandModel::load(&out_file).unwrap();
    use tactile_grasp::model::PadShape;
    let by_link = |l: &str| hand.pads.iter().find(|p| p.link == l).unwrap();
    // The Allegro fingertip mesh is a 12 mm dome: a cap of that radius is fitted.
    match by_link("tip").shape {
        PadShape::SphereCap { radius, .. } => assert!((radius - 0.012).abs() < 3e-4, "{radius}"),
        ref s => panic!("tip: {s:?}"),
    }
    assert!(matches!(by_link("boxfinger").shape, PadShape::Flat { .. }));
    assert!(matches!(
        by_link("capfinger").shape,
        PadShape::CylinderPatch { .. }
    ));
    // Each pad faces the way its finger closes: the pad centre moves along its normal when
    // the finger's joints move toward their larger limit (finite difference).
    let kin = Kinematics::new(&hand);
    let q0 = hand.poses["open"].clone();
    let at0 = kin.poses(q0.as_slice());
    for pad in &hand.pads {
        let mut q = q0.clone();
        for &j in &hand.chain(pad.body) {
            let jt = &hand.joints[j];
            q[j] += 1e-4
                * if jt.upper.abs() >= jt.lower.abs() {
                    1.0
                } else {
                    -1.0
                };
        }
        let at1 = kin.poses(q.as_slice());
        let c0 = at0.bodies[pad.body] * pad.pose_in_body * pad.shape.centre();
        let c1 = at1.bodies[pad.body] * pad.pose_in_body * pad.shape.centre();
        let n = at0.bodies[pad.body].rotation * (pad.pose_in_body.rotation * Vector3::z());
        let v = (c1 - c0).normalize();
        assert!(v.dot(&n) > 0.8, "{}: moves {v}, faces {n}", pad.name);
    }
}

#[test]
fn hand_init_refuses_to_replace_a_file_and_names_bad_input() {
    let dir = tmp_dir("init-bad");
    std::fs::write(dir.join("hand.toml"), "keep me").unwrap();
    let fx =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/four_finger/four_finger.urdf");
    std::fs::copy(&fx, dir.join("four_finger.urdf")).unwrap();
    let u = dir.join("four_finger.urdf");
    let (code, out, err) = tg(&["hand", "init", u.to_str().unwrap()]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(err.contains("hand.toml: exists (pass --force"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("hand.toml")).unwrap(),
        "keep me"
    );
    let (code, _, err) = tg(&["hand", "init", u.to_str().unwrap(), "--force"]);
    assert_eq!(code, 0, "{err}");
    assert!(HandModel::load(dir.join("hand.toml")).is_ok());
    // A URDF that does not exist, a bad --package.
    let (code, _, err) = tg(&["hand", "init", "no/such.urdf"]);
    assert_eq!(code, 2);
    assert!(err.contains("no/such.urdf: cannot read file"), "{err}");
    let (code, _, err) = tg(&["hand", "init", u.to_str().unwrap(), "--package", "nodir"]);
    assert_eq!(code, 2);
    assert!(err.contains("expected NAME=DIR"), "{err}");
    // A URDF without actuated joints.
    std::fs::write(
        dir.join("rigid.urdf"),
        r#"<robot name="r"><link name="a"><collision><geometry><sphere radius="0.01"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let r = dir.join("rigid.urdf");
    let out = dir.join("rigid.toml");
    let (code, _, err) = tg(&[
        "hand",
        "init",
        r.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("expected at least one actuated"), "{err}");
    assert!(!out.exists());
}
