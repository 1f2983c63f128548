//! Issue 2, bad input: every malformed hand gets a one-line error naming the file and the
//! element, never a panic.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use tactile_grasp::model::{HandModel, ModelError};

static N: AtomicUsize = AtomicUsize::new(0);

/// A fresh folder with `hand.toml` and `hand.urdf`.
fn setup(urdf: &str, extra_toml: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "tg-bad-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("hand.urdf"), urdf).unwrap();
    std::fs::write(
        dir.join("hand.toml"),
        format!("urdf = \"hand.urdf\"\n{extra_toml}\n[poses.open]\n"),
    )
    .unwrap();
    dir
}

const LINK_BOX: &str =
    r#"<collision><geometry><box size="0.02 0.02 0.05"/></geometry></collision>"#;

fn robot(body: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="t">
  <link name="palm">{LINK_BOX}</link>
  <link name="a">{LINK_BOX}</link>
{body}
</robot>"#
    )
}

fn joint(name: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"  <joint name="{name}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="0 0 0.05"/>
    {extra}
  </joint>"#
    )
}

const AXIS_LIMIT: &str =
    r#"<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>"#;

fn load_err(dir: &Path) -> String {
    let r = std::panic::catch_unwind(|| HandModel::load(dir.join("hand.toml")));
    let r = r.expect("the loader must not panic");
    let e: ModelError = r.expect_err("bad input must be an error");
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "error must be one line: {msg}");
    msg
}

#[test]
fn a_well_formed_minimal_hand_loads() {
    let dir = setup(&robot(&joint("j", "palm", "a", AXIS_LIMIT)), "");
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    assert_eq!(hand.num_joints(), 1);
    // No inertial anywhere: computed from the 2 x 2 x 5 cm boxes at 1000 kg/m^3.
    assert!((hand.bodies[1].inertial.mass - 1000.0 * 0.02 * 0.02 * 0.05).abs() < 1e-12);
    assert!(
        hand.warnings.iter().any(|w| w.contains("no <inertial>")),
        "{:?}",
        hand.warnings
    );
}

#[test]
fn urdf_that_is_not_xml() {
    let dir = setup("this is <not xml", "");
    let e = load_err(&dir);
    assert!(
        e.contains("hand.urdf") && e.contains("not a valid URDF"),
        "{e}"
    );
}

#[test]
fn joint_naming_a_link_that_does_not_exist() {
    let dir = setup(&robot(&joint("j", "palm", "ghost", AXIS_LIMIT)), "");
    let e = load_err(&dir);
    assert!(
        e.contains("hand.urdf") && e.contains("joint 'j'") && e.contains("'ghost' does not exist"),
        "{e}"
    );
}

#[test]
fn two_roots() {
    let dir = setup(&robot(""), "");
    let e = load_err(&dir);
    assert!(
        e.contains("hand.urdf") && e.contains("expected one root link, found 2"),
        "{e}"
    );
}

#[test]
fn a_cycle() {
    let body = format!(
        "  <link name=\"b\">{LINK_BOX}</link>\n{}\n{}\n{}",
        joint("j1", "palm", "a", AXIS_LIMIT),
        joint("j2", "a", "b", AXIS_LIMIT),
        joint("j3", "b", "a", AXIS_LIMIT)
    );
    let dir = setup(&robot(&body), "");
    let e = load_err(&dir);
    assert!(
        e.contains("hand.urdf") && e.contains("joint 'j3'") && e.contains("already has parent"),
        "{e}"
    );
    // A pure cycle with no root at all.
    let body = format!(
        "{}\n{}",
        joint("j1", "palm", "a", AXIS_LIMIT),
        joint("j2", "a", "palm", AXIS_LIMIT)
    );
    let dir = setup(&robot(&body), "");
    let e = load_err(&dir);
    assert!(e.contains("cycle"), "{e}");
}

#[test]
fn lower_above_upper() {
    let lim = r#"<axis xyz="0 1 0"/><limit lower="1" upper="-1" effort="1" velocity="1"/>"#;
    let dir = setup(&robot(&joint("j", "palm", "a", lim)), "");
    let e = load_err(&dir);
    assert!(
        e.contains("joint 'j' <limit>") && e.contains("lower <= upper"),
        "{e}"
    );
}

#[test]
fn zero_length_axis() {
    let lim = r#"<axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>"#;
    let dir = setup(&robot(&joint("j", "palm", "a", lim)), "");
    let e = load_err(&dir);
    assert!(
        e.contains("joint 'j' <axis>") && e.contains("non-zero"),
        "{e}"
    );
}

#[test]
fn nan_or_inf_anywhere() {
    for bad in ["nan", "NaN", "inf", "-inf"] {
        let lim = format!(
            r#"<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/><dynamics damping="{bad}"/>"#
        );
        let dir = setup(&robot(&joint("j", "palm", "a", &lim)), "");
        let e = load_err(&dir);
        assert!(
            e.contains("hand.urdf") && e.contains("<dynamics damping=") && e.contains("line "),
            "{e}"
        );
        let urdf = robot(&joint("j", "palm", "a", AXIS_LIMIT))
            .replace("0.02 0.02 0.05", &format!("0.02 {bad} 0.05"));
        let dir = setup(&urdf, "");
        let e = load_err(&dir);
        assert!(e.contains("<box size="), "{e}");
    }
}

#[test]
fn missing_collision_mesh_is_an_error_missing_visual_mesh_a_warning() {
    let mesh = |kind: &str| {
        format!(
            r#"<link name="b"><{kind}><geometry><mesh filename="package://nopkg/meshes/missing.stl"/></geometry></{kind}>{LINK_BOX}</link>"#
        )
    };
    let body = format!(
        "{}\n{}\n{}",
        mesh("collision").replace(LINK_BOX, ""),
        joint("j", "palm", "a", AXIS_LIMIT),
        joint("k", "a", "b", AXIS_LIMIT)
    );
    let dir = setup(&robot(&body), "");
    let e = load_err(&dir);
    assert!(
        e.contains("link 'b' <collision> #0")
            && e.contains("missing.stl")
            && e.contains("not found"),
        "{e}"
    );

    let body = format!(
        "{}\n{}\n{}",
        mesh("visual"),
        joint("j", "palm", "a", AXIS_LIMIT),
        joint("k", "a", "b", AXIS_LIMIT)
    );
    let dir = setup(&robot(&body), "");
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("<visual>") && w.contains("missing.stl")),
        "{:?}",
        hand.warnings
    );
}

fn write_binary_stl(path: &Path, tris: &[[[f32; 3]; 3]]) {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for v in t {
            for c in v {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    std::fs::write(path, b).unwrap();
}

fn mesh_hand(file: &str) -> String {
    let body = format!(
        r#"<link name="b"><collision><geometry><mesh filename="{file}" scale="2 2 2"/></geometry></collision></link>
{}
{}"#,
        joint("j", "palm", "a", AXIS_LIMIT),
        joint("k", "a", "b", AXIS_LIMIT)
    );
    robot(&body)
}

#[test]
fn binary_and_ascii_stl_meshes_load_as_convex_hulls() {
    // A unit-corner tetrahedron, scaled by 2: volume 8/6 m^3... in millimetres-ish units.
    let s = 0.01f32;
    let (o, x, y, z) = ([0.0, 0.0, 0.0], [s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]);
    let tris = [[o, y, x], [o, x, z], [o, z, y], [x, y, z]];
    let dir = setup(&mesh_hand("tet.stl"), "");
    write_binary_stl(&dir.join("tet.stl"), &tris);
    let bin = HandModel::load(dir.join("hand.toml")).unwrap();
    let vol = 8.0 * (s as f64).powi(3) / 6.0;
    assert!((bin.bodies[2].inertial.mass - 1000.0 * vol).abs() < 1e-6 * 1000.0 * vol);

    let mut ascii = String::from("solid tet\n");
    for t in &tris {
        ascii.push_str("facet normal 0 0 0\n outer loop\n");
        for v in t {
            ascii.push_str(&format!("  vertex {} {} {}\n", v[0], v[1], v[2]));
        }
        ascii.push_str(" endloop\nendfacet\n");
    }
    ascii.push_str("endsolid tet\n");
    let dir = setup(&mesh_hand("tet_ascii.stl"), "");
    std::fs::write(dir.join("tet_ascii.stl"), ascii).unwrap();
    let asc = HandModel::load(dir.join("hand.toml")).unwrap();
    assert!((asc.bodies[2].inertial.mass - bin.bodies[2].inertial.mass).abs() < 1e-12);
}

#[test]
fn empty_or_degenerate_mesh() {
    let dir = setup(&mesh_hand("empty.stl"), "");
    write_binary_stl(&dir.join("empty.stl"), &[]);
    let e = load_err(&dir);
    assert!(
        e.contains("link 'b' <collision> #0") && e.contains("empty.stl"),
        "{e}"
    );

    let dir = setup(&mesh_hand("flat.stl"), "");
    let f = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]];
    let g = [[0.01, 0.01, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]];
    write_binary_stl(&dir.join("flat.stl"), &[f, g]);
    let e = load_err(&dir);
    assert!(e.contains("flat.stl") && e.contains("degenerate"), "{e}");

    let dir = setup(&mesh_hand("garbage.stl"), "");
    std::fs::write(dir.join("garbage.stl"), b"solid x\nfacet nonsense").unwrap();
    let e = load_err(&dir);
    assert!(e.contains("garbage.stl"), "{e}");
}

#[test]
fn hand_toml_naming_a_link_not_in_the_urdf() {
    let pad = "[[pads]]\nname = \"tip\"\nlink = \"nope\"\nshape = { type = \"flat\", size = [0.01, 0.01] }\n";
    let dir = setup(&robot(&joint("j", "palm", "a", AXIS_LIMIT)), pad);
    let e = load_err(&dir);
    assert!(
        e.contains("hand.toml")
            && e.contains("pads[0] ('tip').link")
            && e.contains("'nope' is not in"),
        "{e}"
    );
}

#[test]
fn hand_toml_syntax_unknown_keys_and_values() {
    let dir = setup(&robot(&joint("j", "palm", "a", AXIS_LIMIT)), "density = \n");
    let e = load_err(&dir);
    assert!(e.contains("hand.toml:2:"), "{e}");
    let dir = setup(
        &robot(&joint("j", "palm", "a", AXIS_LIMIT)),
        "densty = 3.0\n",
    );
    let e = load_err(&dir);
    assert!(e.contains("hand.toml:2:") && e.contains("densty"), "{e}");
    let dir = setup(
        &robot(&joint("j", "palm", "a", AXIS_LIMIT)),
        "density = -3.0\n",
    );
    let e = load_err(&dir);
    assert!(
        e.contains("hand.toml") && e.contains("density") && e.contains("> 0"),
        "{e}"
    );
    let dir = setup(
        &robot(&joint("j", "palm", "a", AXIS_LIMIT)),
        "[actuator.joints.zz]\nstiffness = 1.0\n",
    );
    let e = load_err(&dir);
    assert!(
        e.contains("actuator.joints.zz") && e.contains("no actuated joint"),
        "{e}"
    );
}

#[test]
fn zero_effort_and_missing_limits_take_the_defaults_with_a_warning() {
    let lim = r#"<axis xyz="0 1 0"/><limit effort="0" velocity="0"/>"#;
    let dir = setup(
        &robot(&joint("j", "palm", "a", lim)),
        "[joint_defaults]\neffort = 0.9\nlower = -0.5\nupper = 0.7\n",
    );
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    let j = &hand.joints[0];
    assert_eq!(
        (j.effort, j.lower, j.upper, j.velocity),
        (0.9, -0.5, 0.7, 6.0)
    );
    assert!(
        hand.warnings.iter().any(|w| w.contains("effort")),
        "{:?}",
        hand.warnings
    );
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("no position limits")),
        "{:?}",
        hand.warnings
    );
}

// Issue 14, part 7: what validates also runs.

#[test]
fn absurd_magnitudes_in_a_urdf_are_refused_with_the_element() {
    let big_box = robot(&joint("j", "palm", "a", AXIS_LIMIT)).replace(
        r#"<link name="a"><collision><geometry><box size="0.02 0.02 0.05"/>"#,
        r#"<link name="a"><collision><geometry><box size="1e30 0.02 0.05"/>"#,
    );
    let e = load_err(&setup(&big_box, ""));
    assert!(
        e.contains("link 'a' <collision> #0 <geometry>") && e.contains("1e30"),
        "{e}"
    );
    let far = robot(&joint("j", "palm", "a", AXIS_LIMIT)).replace(
        r#"<origin xyz="0 0 0.05"/>"#,
        r#"<origin xyz="0 1e30 0.05"/>"#,
    );
    let e = load_err(&setup(&far, ""));
    assert!(
        e.contains("joint 'j' <origin>") && e.contains("within ±10 m"),
        "{e}"
    );
}

#[test]
fn an_inertia_that_violates_the_triangle_inequality_is_balanced_with_a_warning() {
    // CAD exports break the inequality; ROS tools load them. The two smaller moments are
    // scaled to sum to the largest (1e-5 + 1e-5 -> 5e-5 + 5e-5 against 1e-4).
    let body = joint("j", "palm", "a", AXIS_LIMIT);
    let urdf = robot(&body).replace(
        r#"<link name="a">"#,
        r#"<link name="a"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-4"/></inertial>"#,
    );
    let hand = HandModel::load(setup(&urdf, "").join("hand.toml")).unwrap();
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("triangle inequality")
                && w.contains("a (1.000e-5, 1.000e-5, 1.000e-4")),
        "{:?}",
        hand.warnings
    );
    let b = hand.bodies.iter().find(|b| b.name == "a").unwrap();
    let mut e: Vec<f64> = b
        .inertial
        .inertia
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    e.sort_by(f64::total_cmp);
    for (got, want) in e.iter().zip([5e-5, 5e-5, 1e-4]) {
        assert!((got - want).abs() < 1e-12, "{e:?}");
    }
    // On the boundary (a thin rod: 0 + I = I) it loads unchanged, without the warning.
    let ok = robot(&body).replace(
        r#"<link name="a">"#,
        r#"<link name="a"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="2e-5"/></inertial>"#,
    );
    let hand = HandModel::load(setup(&ok, "").join("hand.toml")).unwrap();
    assert!(
        !hand
            .warnings
            .iter()
            .any(|w| w.contains("triangle inequality"))
    );
}

#[test]
fn a_mimic_naming_a_joint_that_does_not_exist_is_refused() {
    let urdf = robot(&joint(
        "j",
        "palm",
        "a",
        &format!(r#"{AXIS_LIMIT}<mimic joint="nope" multiplier="1"/>"#),
    ));
    let e = load_err(&setup(&urdf, ""));
    assert!(
        e.contains("joint 'j' <mimic>") && e.contains("'nope'"),
        "{e}"
    );
}

#[test]
fn a_truncated_urdf_says_it_ends_early() {
    let full = robot(&joint("j", "palm", "a", AXIS_LIMIT));
    let cut = &full[..full.len() / 2];
    let e = load_err(&setup(cut, ""));
    assert!(e.contains("ends before </robot>"), "{e}");
}

#[test]
fn a_device_is_not_read_as_a_urdf_or_a_mesh() {
    let dir = setup("", "");
    std::fs::write(
        dir.join("hand.toml"),
        "urdf = \"/dev/zero\"\n[poses.open]\n",
    )
    .unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("/dev/zero") && e.contains("not a regular file"),
        "{e}"
    );
    // A mesh path that is a device is not a mesh file (never read).
    let e = load_err(&setup(&mesh_hand("/dev/zero"), ""));
    assert!(
        e.contains("link 'b' <collision> #0") && e.contains("/dev/zero"),
        "{e}"
    );
}

#[test]
fn links_without_collision_geometry_are_a_warning() {
    let urdf = robot(&joint("j", "palm", "a", AXIS_LIMIT)).replace(
        &format!(r#"<link name="a">{LINK_BOX}</link>"#),
        r#"<link name="a"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>"#,
    );
    let hand = HandModel::load(setup(&urdf, "").join("hand.toml")).unwrap();
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("no <collision> geometry") && w.ends_with(": a")),
        "{:?}",
        hand.warnings
    );
}

// Issue 15, part 1: a pad lies on its link.

#[test]
fn a_pad_off_its_links_surface_is_refused_and_one_on_it_loads() {
    // Link 'a' is a 2 x 2 x 5 cm box centred on its origin: its top face is at z = 25 mm.
    let pad = |z: f64| {
        format!(
            "[[pads]]\nname = \"tip\"\nlink = \"a\"\nshape = {{ type = \"flat\", size = [0.01, 0.01] }}\norigin = {{ xyz = [0.0, 0.0, {z}] }}\n"
        )
    };
    let urdf = robot(&joint("j", "palm", "a", AXIS_LIMIT));
    let hand = HandModel::load(setup(&urdf, &pad(0.025)).join("hand.toml")).unwrap();
    assert_eq!(hand.pads.len(), 1);
    // 5 cm above the face.
    let e = load_err(&setup(&urdf, &pad(0.075)));
    assert!(
        e.contains("pads[0] ('tip').origin") && e.contains("50.0 mm from the collision surface"),
        "{e}"
    );
    // Buried 10 mm inside the box (its centre is 10 mm from every face but the near one).
    let e = load_err(&setup(&urdf, &pad(0.015)));
    assert!(e.contains("10.0 mm"), "{e}");
}

// Issue 15, part 5: what ROS tools tolerate loads.

fn tetrahedron(path: &Path) {
    let s = 0.01f32;
    let (o, x, y, z) = ([0.0, 0.0, 0.0], [s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]);
    write_binary_stl(path, &[[o, y, x], [o, x, z], [o, z, y], [x, y, z]]);
}

#[test]
fn package_paths_resolve_through_the_packages_table_and_three_slashes() {
    // The mesh lives in a package folder far from the URDF.
    let dir = setup(&mesh_hand("package:///my_hand/meshes/tet.stl"), "");
    let pkg = dir.join("elsewhere/my_hand_description");
    std::fs::create_dir_all(pkg.join("meshes")).unwrap();
    tetrahedron(&pkg.join("meshes/tet.stl"));
    // Without [packages]: every place looked is named, and where to add the folder.
    let e = load_err(&dir);
    assert!(
        e.contains("mesh 'package:///my_hand/meshes/tet.stl' not found (looked at ")
            && e.matches(", ").count() >= 1
            && e.contains("[packages]"),
        "{e}"
    );
    std::fs::write(
        dir.join("hand.toml"),
        "urdf = \"hand.urdf\"\n[packages]\nmy_hand = \"elsewhere/my_hand_description\"\n[poses.open]\n",
    )
    .unwrap();
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    let vol = 8.0 * 0.01f64.powi(3) / 6.0;
    assert!((hand.bodies[2].inertial.mass - 1000.0 * vol).abs() < 1e-6 * 1000.0 * vol);
}

#[test]
fn a_negative_mesh_scale_mirrors_the_mesh() {
    let urdf = mesh_hand("tet.stl").replace("scale=\"2 2 2\"", "scale=\"-2 2 2\"");
    let dir = setup(&urdf, "");
    tetrahedron(&dir.join("tet.stl"));
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    let shape = &hand.bodies[2].shapes[0];
    let tactile_grasp::model::Geometry::ConvexMesh { vertices, .. } = &shape.geometry else {
        panic!("{:?}", shape.geometry);
    };
    // The tetrahedron's x corner is now at x = -0.02; nothing is at x > 0.
    assert!(
        vertices.iter().any(|v| (v.x + 0.02).abs() < 1e-6),
        "{vertices:?}"
    );
    assert!(vertices.iter().all(|v| v.x <= 1e-9), "{vertices:?}");
    let vol = 8.0 * 0.01f64.powi(3) / 6.0;
    assert!((hand.bodies[2].inertial.mass - 1000.0 * vol).abs() < 1e-6 * 1000.0 * vol);
}

#[test]
fn degenerate_mass_properties_of_light_links_are_recomputed_with_a_warning() {
    let with_inertial = |mass: &str, ixx: &str| {
        robot(&joint("j", "palm", "a", AXIS_LIMIT)).replace(
            r#"<link name="a">"#,
            &format!(
                r#"<link name="a"><inertial><mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>"#
            ),
        )
    };
    // Mass 0 with a stray inertia, and a 1 g link with a negative moment: from the box.
    for (mass, ixx) in [("0", "1e-6"), ("0.001", "-1e-6")] {
        let hand = HandModel::load(setup(&with_inertial(mass, ixx), "").join("hand.toml")).unwrap();
        assert!(
            (hand.bodies[1].inertial.mass - 1000.0 * 0.02 * 0.02 * 0.05).abs() < 1e-12,
            "{mass}"
        );
        assert!(
            hand.warnings
                .iter()
                .any(|w| w.contains("computed from collision geometry") && w.ends_with(": a")),
            "{:?}",
            hand.warnings
        );
    }
    // A 1 kg link with a negative moment keeps its kilogram; its inertia is the box's
    // (2 x 2 x 5 cm), scaled to 1 kg: (0.02² + 0.05²)/12 about x and y, 2·0.02²/12 about z.
    let hand =
        HandModel::load(setup(&with_inertial("1.0", "-1e-6"), "").join("hand.toml")).unwrap();
    let b = &hand.bodies[1].inertial;
    assert!((b.mass - 1.0).abs() < 1e-12, "{}", b.mass);
    let want = [
        (0.02f64.powi(2) + 0.05f64.powi(2)) / 12.0,
        (0.02f64.powi(2) + 0.05f64.powi(2)) / 12.0,
        2.0 * 0.02f64.powi(2) / 12.0,
    ];
    for (k, w) in want.iter().enumerate() {
        assert!(
            (b.inertia[(k, k)] - w).abs() < 1e-12,
            "{k}: {} vs {w}",
            b.inertia[(k, k)]
        );
    }
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("keep their mass") && w.ends_with(": a")),
        "{:?}",
        hand.warnings
    );
    // Still refused: a negative mass.
    let e = load_err(&setup(&with_inertial("-1.0", "1e-6"), ""));
    assert!(e.contains("<mass>"), "{e}");
}

// Issue 15, part 4: OBJ and DAE collision meshes.

#[test]
fn obj_and_dae_meshes_load_as_convex_hulls_with_the_dae_unit_and_node_transform() {
    let vol = 8.0 * 0.01f64.powi(3) / 6.0; // the 1 cm tetrahedron scaled by 2
    // OBJ: the tetrahedron, 1-based faces.
    let dir = setup(&mesh_hand("tet.obj"), "");
    std::fs::write(
        dir.join("tet.obj"),
        "# tetrahedron\nv 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0 0 0.01\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    assert!((hand.bodies[2].inertial.mass - 1000.0 * vol).abs() < 1e-6 * 1000.0 * vol);
    // DAE: the same tetrahedron in millimetres (unit 0.001 m), moved 5 mm up by its node.
    let dae = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tet" name="tet"><mesh>
      <source id="tet-pos">
        <float_array id="tet-pos-array" count="12">0 0 0 10 0 0 0 10 0 0 0 10</float_array>
        <technique_common><accessor source="#tet-pos-array" count="4" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common>
      </source>
      <vertices id="tet-vtx"><input semantic="POSITION" source="#tet-pos"/></vertices>
      <triangles count="4"><input semantic="VERTEX" source="#tet-vtx" offset="0"/><p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene"><node id="n"><translate>0 0 5</translate><instance_geometry url="#tet"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##;
    let dir = setup(&mesh_hand("tet.dae"), "");
    std::fs::write(dir.join("tet.dae"), dae).unwrap();
    let hand = HandModel::load(dir.join("hand.toml")).unwrap();
    assert!(
        (hand.bodies[2].inertial.mass - 1000.0 * vol).abs() < 1e-4 * 1000.0 * vol,
        "{} vs {}",
        hand.bodies[2].inertial.mass,
        1000.0 * vol
    );
    let tactile_grasp::model::Geometry::ConvexMesh { vertices, .. } =
        &hand.bodies[2].shapes[0].geometry
    else {
        panic!()
    };
    // 5 mm up in the file's units, then scaled by 2: the base sits at z = 0.01 m.
    let zmin = vertices.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    assert!((zmin - 0.010).abs() < 1e-6, "{zmin}");
    // An extension no loader reads.
    let dir = setup(&mesh_hand("tet.ply"), "");
    std::fs::write(dir.join("tet.ply"), "ply\n").unwrap();
    let e = load_err(&dir);
    assert!(e.contains("unsupported mesh format '.ply'"), "{e}");
}

#[test]
fn a_non_convex_mesh_is_split_into_convex_parts_when_asked() {
    // An L-shaped prism: 3 cm^2 of L (a 2 x 2 cm square less a 1 x 1 cm corner), 1 cm deep.
    let l = [
        [0.0, 0.0],
        [0.02, 0.0],
        [0.02, 0.01],
        [0.01, 0.01],
        [0.01, 0.02],
        [0.0, 0.02],
    ];
    let at = |k: usize, z: f32| [l[k][0] as f32, l[k][1] as f32, z];
    let mut tris = Vec::new();
    // Caps: the L as four triangles (fanned from the concave corner 3), bottom reversed.
    for (a, b, c) in [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)] {
        tris.push([at(a, 0.01), at(b, 0.01), at(c, 0.01)]);
        tris.push([at(a, 0.0), at(c, 0.0), at(b, 0.0)]);
    }
    for k in 0..6 {
        let n = (k + 1) % 6;
        tris.push([at(k, 0.0), at(n, 0.0), at(n, 0.01)]);
        tris.push([at(k, 0.0), at(n, 0.01), at(k, 0.01)]);
    }
    let mass = |decompose: bool| {
        let dir = setup(
            &mesh_hand("l.stl"),
            if decompose {
                "decompose_meshes = true"
            } else {
                ""
            },
        );
        write_binary_stl(&dir.join("l.stl"), &tris);
        let hand = HandModel::load(dir.join("hand.toml")).unwrap();
        (hand.bodies[2].inertial.mass, hand.bodies[2].shapes.len())
    };
    // Scaled by 2 at 1000 kg/m^3: the L weighs 24 g, its hull (3.5 cm^2 of section) 28 g.
    let (hull, n1) = mass(false);
    assert!((hull - 0.028).abs() < 1e-6, "{hull}");
    assert_eq!(n1, 1);
    let (parts, n) = mass(true);
    assert!(n >= 2, "{n} parts");
    assert!(
        (parts - 0.024).abs() < 0.05 * 0.024,
        "{parts} kg in {n} parts"
    );
}

#[test]
fn a_texture_without_a_file_and_an_undeclared_xacro_prefix_load_with_warnings() {
    let urdf = robot(&joint("j", "palm", "a", AXIS_LIMIT))
        .replace(
            "<robot name=\"t\">",
            "<robot name=\"t\">\n  <material name=\"m\"><color rgba=\"1 1 1 1\"/><texture/></material>\n  <xacro:property name=\"len\" value=\"0.05\"/>",
        )
        .replace("<link name=\"a\">", "<link name=\"a\" xacro:if=\"1\">");
    let hand = HandModel::load(setup(&urdf, "").join("hand.toml")).unwrap();
    assert_eq!(hand.num_joints(), 1);
    let w = hand.warnings.join("\n");
    assert!(
        w.contains("<texture/> element(s) without a filename"),
        "{w}"
    );
    assert!(
        w.contains("without a declaration") && w.contains("xacro"),
        "{w}"
    );
    // A genuine syntax error still names its line.
    let broken = urdf.replace("<link name=\"palm\">", "<link name=\"palm\"");
    let e = load_err(&setup(&broken, ""));
    assert!(e.contains("not a valid URDF document"), "{e}");
}

// Issue 15, part 5: what the URDF survey found refused that ROS tools load.

#[test]
fn zero_size_primitives_massless_frames_and_floating_joints_load_with_warnings() {
    let urdf = format!(
        r#"<?xml version="1.0"?>
<robot name="t">
  <link name="world"/>
  <joint name="float" type="floating"><parent link="world"/><child link="palm"/></joint>
  <link name="palm">{LINK_BOX}<collision><geometry><box size="0 0.1 0.1"/></geometry></collision></link>
  <link name="a">{LINK_BOX}<collision><geometry><sphere radius="0"/></geometry></collision></link>
  <link name="frame"/>
{}
  <joint name="f" type="revolute"><parent link="a"/><child link="frame"/>{AXIS_LIMIT}</joint>
</robot>"#,
        joint("j", "palm", "a", AXIS_LIMIT)
    );
    let hand = HandModel::load(setup(&urdf, "").join("hand.toml")).unwrap();
    let warned = |s: &str| hand.warnings.iter().any(|w| w.contains(s));
    // The zero-size shapes are gone (one box on the palm, one on `a`), the frame weighs 1 g,
    // the floating joint is fixed (two actuated joints, j and f).
    assert!(
        warned("2 collision primitive(s) of size 0 skipped"),
        "{:?}",
        hand.warnings
    );
    assert!(
        warned("given a floor of 1 g") && warned(": frame"),
        "{:?}",
        hand.warnings
    );
    assert!(
        warned("held fixed") && warned(": float"),
        "{:?}",
        hand.warnings
    );
    assert_eq!(hand.num_joints(), 2);
    let frame = hand.bodies.iter().find(|b| b.name == "frame").unwrap();
    assert_eq!(frame.inertial.mass, 1e-3);
    assert_eq!(
        hand.bodies.iter().map(|b| b.shapes.len()).sum::<usize>(),
        2,
        "{:?}",
        hand.bodies
            .iter()
            .map(|b| b.shapes.len())
            .collect::<Vec<_>>()
    );
}

#[test]
fn visual_materials_with_non_ascii_names_duplicates_and_no_axis_xyz_load() {
    // Unitree's Go2: several named materials (in Chinese) per <visual>; an <axis/> with no
    // xyz (urdfdom takes x). Blanking must keep byte offsets (a multi-byte name shifted them).
    let visual = r#"<visual><geometry><box size="0.01 0.01 0.01"/></geometry><material name="深色橡胶_001"><color rgba="0.6 0.7 0.8 1"/></material><material name="白色logo"><color rgba="1 1 1 1"/></material></visual>"#;
    let urdf = robot(
        r#"  <joint name="j" type="revolute"><parent link="palm"/><child link="a"/><axis/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
    )
    .replace(r#"<link name="a">"#, &format!(r#"<link name="a">{visual}"#));
    let hand = HandModel::load(setup(&urdf, "").join("hand.toml")).unwrap();
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("2 <material> element(s) of <visual>")),
        "{:?}",
        hand.warnings
    );
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("without xyz taken as x")),
        "{:?}",
        hand.warnings
    );
    assert!((hand.joints[0].axis.into_inner() - nalgebra::Vector3::x()).norm() < 1e-12);
}
