//! Issue 15 part 4, the MJCF importer: checked against MuJoCo's own forward kinematics
//! and mass properties (recorded by `tests/fixtures/mjcf/record_mujoco_fk.py` with mujoco
//! 4.0.0), on a model that exercises what the importer reads and on the vendored
//! Menagerie LEAP hand; its actuators' gains against their analytic values; bad MJCF gets
//! a one-line error naming the file, the line and the element.

use nalgebra::{Matrix3, Point3, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tactile_grasp::model::{
    Geometry, HandDescription, HandModel, Inertial, JointKind, Kinematics, ModelFormat,
};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn load_bare(file: &Path) -> HandModel {
    HandModel::from_description(&HandDescription::for_urdf(
        file,
        BTreeMap::new(),
        Vec::new(),
    ))
    .unwrap_or_else(|e| panic!("{e}"))
}

fn v3(v: &serde_json::Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

fn m3(v: &serde_json::Value) -> Matrix3<f64> {
    let a: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    Matrix3::from_row_slice(&a)
}

/// Every sample of `key` in mujoco_fk.json against the model loaded from `file`.
fn check_against_mujoco(key: &str, file: &Path) {
    let fk: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/fixtures/mjcf/mujoco_fk.json")).unwrap(),
    )
    .unwrap();
    let model = load_bare(file);
    assert_eq!(model.format, ModelFormat::Mjcf);
    let kin = Kinematics::new(&model);
    let samples = fk[key]["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 6);
    for (s, sample) in samples.iter().enumerate() {
        let mut q = vec![0.0; model.num_joints()];
        for (name, v) in sample["qpos"].as_object().unwrap() {
            let j = model
                .joint_index(name)
                .unwrap_or_else(|| panic!("joint {name} missing"));
            q[j] = v.as_f64().unwrap();
        }
        let poses = kin.poses(&q);

        // Joint anchors and axes.
        let joints = sample["joints"].as_object().unwrap();
        assert_eq!(joints.len(), model.num_joints(), "sample {s}: joint count");
        for (name, jv) in joints {
            let j = model.joint_index(name).unwrap();
            let (axis, origin) = kin.joint_axis_origin(&poses, j);
            // MuJoCo's anchor of a slide joint is where the body was before the slide;
            // ours is the moved body's frame.
            let slid = match model.joints[j].kind {
                JointKind::Prismatic => v3(&jv["axis"]) * q[j],
                JointKind::Revolute => Vector3::zeros(),
            };
            let da = (origin.coords - v3(&jv["anchor"]) - slid).norm();
            let dx = (axis - v3(&jv["axis"])).norm();
            assert!(
                da < 1e-9 && dx < 1e-9,
                "{key} sample {s} joint {name}: anchor off by {da:e} m, axis by {dx:e}"
            );
        }

        // Every primitive collision geom: one of ours of the same kind and size at the
        // same pose (a cylinder's or capsule's frame only up to a turn about its axis).
        let geoms = sample["geoms"].as_object().unwrap();
        let mut ours = Vec::new();
        for (b, body) in model.bodies.iter().enumerate() {
            for sh in &body.shapes {
                if !matches!(sh.geometry, Geometry::ConvexMesh { .. }) {
                    ours.push((poses.bodies[b] * sh.origin, &sh.geometry));
                }
            }
        }
        assert_eq!(ours.len(), geoms.len(), "{key} sample {s}: primitive count");
        for (name, g) in geoms {
            let pos = v3(&g["pos"]);
            let mat = m3(&g["mat"]);
            let size = v3(&g["size"]);
            let kind = g["type"].as_i64().unwrap();
            let best = ours
                .iter()
                .map(|(pose, geo)| {
                    let r = pose.rotation.to_rotation_matrix().into_inner();
                    let same_size = match (kind, geo) {
                        (2, Geometry::Sphere { radius }) => (radius - size.x).abs() < 1e-12,
                        (
                            3,
                            Geometry::Capsule {
                                radius,
                                half_length,
                            },
                        )
                        | (
                            5,
                            Geometry::Cylinder {
                                radius,
                                half_length,
                            },
                        ) => (radius - size.x).abs() < 1e-12 && (half_length - size.y).abs() < 1e-9,
                        (6, Geometry::Box { half_extents }) => (half_extents - size).norm() < 1e-12,
                        _ => false,
                    };
                    let rot_err = match kind {
                        2 => 0.0,
                        // Symmetric end to end: the axis up to its sign.
                        3 | 5 => (r.column(2) - mat.column(2))
                            .norm()
                            .min((r.column(2) + mat.column(2)).norm()),
                        _ => (r - mat).norm(),
                    };
                    let err = (pose.translation.vector - pos).norm() + rot_err;
                    if same_size { err } else { f64::INFINITY }
                })
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-9, "{key} sample {s} geom {name}: off by {best:e}");
        }

        // Mass, centre of mass and inertia about it, of the whole hand.
        let total = model
            .bodies
            .iter()
            .enumerate()
            .fold(Inertial::zero(), |acc, (b, body)| {
                acc.combined(&body.inertial.transformed(&poses.bodies[b]))
            });
        let mass = sample["mass"].as_f64().unwrap();
        // Intermediate links of multi-joint bodies carry the 0.1 g mass floor.
        let extra = model.bodies.iter().filter(|b| b.name.contains('/')).count() as f64 * 1e-4;
        assert!(
            (total.mass - mass - extra).abs() < 1e-12,
            "{key} sample {s}: mass {} vs MuJoCo {mass} (+{extra})",
            total.mass
        );
        let com_tol = if extra > 0.0 {
            1e-4 * 0.1 / mass
        } else {
            1e-12
        };
        let dcom = (total.com - v3(&sample["com"])).norm();
        assert!(
            dcom < com_tol,
            "{key} sample {s}: centre of mass off by {dcom:e} m"
        );
        let inertia = m3(&sample["inertia"]);
        let rel = (total.inertia - inertia).norm() / inertia.norm();
        let tol = if extra > 0.0 { 1e-3 } else { 1e-9 };
        assert!(
            rel < tol,
            "{key} sample {s}: inertia off by {rel:e} (relative)"
        );
    }
}

#[test]
fn the_feature_model_matches_mujoco_kinematics_and_mass() {
    check_against_mujoco("features", &root().join("tests/fixtures/mjcf/features.xml"));
}

#[test]
fn the_menagerie_leap_hand_matches_mujoco_kinematics_and_mass() {
    check_against_mujoco("leap", &root().join("assets/hands/leap/right_hand.xml"));
}

#[test]
fn actuators_give_the_servo_gains_and_limits_mujoco_defines() {
    let m = load_bare(&root().join("tests/fixtures/mjcf/features.xml"));
    let a = |name: &str| {
        let j = m.joint_index(name).unwrap();
        (m.actuators[j], m.joints[j].clone())
    };
    let deg = std::f64::consts::PI / 180.0;
    // position kp 2.5, kv 0.02; the finger class's joint damping 0.03 adds.
    let (s, j) = a("f1_abd");
    assert!((s.stiffness - 2.5).abs() < 1e-12 && (s.damping - 0.05).abs() < 1e-12);
    assert!((j.lower + 30.0 * deg).abs() < 1e-12 && (j.upper - 30.0 * deg).abs() < 1e-12);
    // gear 2: stiffness kp g² = 6, torque cap forcerange g = 0.8 N·m.
    let (s, j) = a("f1_flex");
    assert!((s.stiffness - 6.0).abs() < 1e-12 && (s.damping - 0.03).abs() < 1e-12);
    assert!((s.max_torque - 0.8).abs() < 1e-12 && (j.effort - 0.8).abs() < 1e-12);
    assert!(j.lower.abs() < 1e-12 && (j.upper - 90.0 * deg).abs() < 1e-12);
    // general with an affine bias (0, -kp, -kv): kp 4, kv 0.1 (+ 0.03).
    let (s, j) = a("f1_dist");
    assert!((s.stiffness - 4.0).abs() < 1e-12 && (s.damping - 0.13).abs() < 1e-12);
    assert!((j.lower + 10.0 * deg).abs() < 1e-12 && (j.upper - 100.0 * deg).abs() < 1e-12);
    // A motor is not a servo: hand.toml's defaults; limited="false": continuous.
    let (s, j) = a("f2_flex");
    let d = tactile_grasp::model::ActuatorConfig::default();
    assert_eq!((s.stiffness, s.damping), (d.stiffness, d.damping));
    assert!(j.lower == f64::NEG_INFINITY && j.upper == f64::INFINITY);
    let (_, j) = a("f2_slide");
    assert_eq!(j.kind, JointKind::Prismatic);
    assert_eq!((j.lower, j.upper), (-0.01, 0.02));
    let w = m.warnings.join("\n");
    for expect in [
        "geom(s) of <worldbody> outside any body skipped",
        "not position servos (motor",
        "without a position actuator, servoed with hand.toml's [actuator] gains: f2_flex, f2_slide",
        "intermediate link(s) between the joints of a body with several",
        "1 <exclude> contact pair(s) read",
    ] {
        assert!(w.contains(expect), "missing warning '{expect}' in:\n{w}");
    }
}

#[test]
fn hand_toml_overrides_the_mjcf_gains_per_joint() {
    let dir = crate::common::tmp_dir("mjcf-override");
    let fx = root().join("tests/fixtures/mjcf");
    for f in ["features.xml", "features_defaults.xml"] {
        std::fs::copy(fx.join(f), dir.join(f)).unwrap();
    }
    std::fs::write(
        dir.join("hand.toml"),
        "mjcf = \"features.xml\"\n[actuator]\nstiffness = 7.0\n[actuator.joints.f1_abd]\nstiffness = 9.0\n[poses.open]\n",
    )
    .unwrap();
    let m = HandModel::load(dir.join("hand.toml")).unwrap();
    let k = |n: &str| m.actuators[m.joint_index(n).unwrap()].stiffness;
    // Per joint: hand.toml, else the model's actuator, else hand.toml's default.
    assert_eq!(k("f1_abd"), 9.0);
    assert_eq!(k("f1_flex"), 6.0);
    assert_eq!(k("f2_flex"), 7.0);
}

#[test]
fn the_vendored_leap_hand_toml_proposed_by_hand_init_loads_with_its_pads() {
    let m = HandModel::load(root().join("assets/hands/leap/hand.toml")).unwrap();
    assert_eq!(m.num_joints(), 16);
    let names: Vec<&str> = m.pads.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["index", "middle", "ring", "thumb"]);
    // LEAP's actuators: kp 3, kv 0.01, joint damping 0.03.
    for a in &m.actuators {
        assert!((a.stiffness - 3.0).abs() < 1e-12 && (a.damping - 0.04).abs() < 1e-12);
    }
    // hand init on the MJCF proposes the same pads.
    let dir = crate::common::tmp_dir("mjcf-init");
    let out = dir.join("hand.toml");
    let xml = root().join("assets/hands/leap/right_hand.xml");
    let (code, _, err) = crate::common::tg(&[
        "hand",
        "init",
        xml.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let proposed = HandModel::load(&out).unwrap();
    for (a, b) in proposed.pads.iter().zip(&m.pads) {
        assert_eq!((&a.name, &a.link), (&b.name, &b.link));
        let d = (a.pose_in_body.translation.vector - b.pose_in_body.translation.vector).norm();
        assert!(d < 1e-5, "pad {} moved {d} m", a.name);
    }
    let _ = Point3::<f64>::origin();
}

/// Writes `xml` as `hand.xml` beside a hand.toml and returns the loader's error.
fn mjcf_err(xml: &str) -> String {
    let dir = crate::common::tmp_dir("mjcf-bad");
    std::fs::write(dir.join("hand.xml"), xml).unwrap();
    std::fs::write(dir.join("hand.toml"), "mjcf = \"hand.xml\"\n[poses.open]\n").unwrap();
    let r = std::panic::catch_unwind(|| HandModel::load(dir.join("hand.toml")));
    let e = r.expect("no panic").expect_err("bad MJCF is an error");
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "one line: {msg}");
    assert!(msg.contains("hand.xml"), "names the file: {msg}");
    msg
}

fn hand(body: &str) -> String {
    format!(
        r#"<mujoco model="t">
  <worldbody>
    <body name="palm">
      <geom type="box" size="0.02 0.02 0.01"/>
      {body}
    </body>
  </worldbody>
</mujoco>"#
    )
}

#[test]
fn bad_mjcf_gets_a_one_line_error_naming_line_and_element() {
    let cases: [(String, &[&str]); 9] = [
        (
            hand(r#"<body name="f" class="nope"><joint/><geom size="0.01"/></body>"#),
            &["line 5", "<body name='f'>", "class 'nope' is not defined"],
        ),
        (
            hand(r#"<body name="f"><joint axis="0 0 0"/><geom size="0.01"/></body>"#),
            &["line 5", "<joint>", "axis: expected a non-zero vector"],
        ),
        (
            hand(r#"<body name="f" pos="1 2"><joint/><geom size="0.01"/></body>"#),
            &["<body name='f'>", "pos='1 2': expected 3 finite number(s)"],
        ),
        (
            hand(r#"<body name="f"><joint/><geom type="ellipsoid" size="0.01 0.02 0.03"/></body>"#),
            &["<geom>", "type='ellipsoid' is not supported"],
        ),
        (
            hand(r#"<body name="f"><joint/><geom type="mesh" mesh="tip"/></body>"#),
            &["<geom>", "mesh 'tip' is not an <asset> mesh"],
        ),
        (
            hand(r#"<body name="f"><joint type="hinge" range="0 nan"/><geom size="0.01"/></body>"#),
            &["<joint>", "range='0 nan'"],
        ),
        (
            r#"<mujoco><worldbody><body name="a"/><body name="b"/></worldbody></mujoco>"#.into(),
            &["<worldbody>", "found 2: a, b"],
        ),
        (
            r#"<mujoco><include file="missing.xml"/></mujoco>"#.into(),
            &[
                "line 1: <include>",
                "cannot read the included file",
                "missing.xml",
            ],
        ),
        (
            r#"<mujoco><worldbody><body name="a"></worldbody></mujoco>"#.into(),
            &["not a valid MJCF document"],
        ),
    ];
    for (xml, expect) in cases {
        let msg = mjcf_err(&xml);
        for e in expect {
            assert!(msg.contains(e), "expected '{e}' in: {msg}");
        }
    }
}
