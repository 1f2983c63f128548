//! The command line: exit codes and one-line errors.

use crate::common::tg;

#[test]
fn hold_default_setup_holds_and_exits_0() {
    let (code, out, err) = tg(&["hold", "--hold-time", "1"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("HELD") && out.contains("steps/s"), "{out}");
}

#[test]
fn hold_with_a_payload_beyond_friction_drops_and_exits_1() {
    // 1 kg needs 9.8 N of friction; the pinch gives about 2 mu N_thumb = 2 * 0.8 * 1.9 N.
    let (code, out, err) = tg(&["hold", "--hold-time", "0.5", "--mass", "1.0"]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("NOT HELD"), "{out}");
}

#[test]
fn bad_values_and_files_exit_2_with_one_line() {
    for args in [
        vec!["hold", "--mass=-1"],
        vec!["hold", "--friction=nan"],
        vec!["hold", "--dt", "0"],
        vec!["hold", "--hold-time", "0"],
        vec!["hold", "--hand", "no/such/hand.toml"],
        // The four-finger hand has no pinch_sphere60 pose.
        vec![
            "hold",
            "--setup",
            "allegro-sphere",
            "--hand",
            "assets/hands/four_finger/hand.toml",
        ],
        vec!["hold", "--solver-iterations", "0"],
    ] {
        let (code, out, err) = tg(&args);
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        let lines: Vec<_> = err.lines().filter(|l| l.starts_with("error")).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    let (_, _, err) = tg(&["hold", "--hand", "no/such/hand.toml"]);
    assert!(err.contains("no/such/hand.toml"), "{err}");
}

#[test]
fn compare_rejects_unknown_controllers_and_bad_values() {
    for args in [
        vec!["compare", "--controllers", "open-loop,pid"],
        vec!["compare", "--payload=-1"],
        vec!["compare", "--duration", "0"],
    ] {
        let (code, out, err) = tg(&args);
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert_eq!(
            err.lines().filter(|l| l.starts_with("error")).count(),
            1,
            "{err}"
        );
    }
    let (_, _, err) = tg(&["compare", "--controllers", "pid"]);
    assert!(
        err.contains("'pid'") && err.contains("open-loop, grip, gradient, qp"),
        "{err}"
    );
}

#[test]
fn hand_check_reports_every_pad_and_refuses_a_pad_off_its_link() {
    let (code, out, err) = tg(&[
        "hand",
        "check",
        "assets/hands/four_finger/hand.toml",
        "--samples",
        "200",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    for pad in ["index", "middle", "ring", "thumb"] {
        assert!(
            out.lines()
                .any(|l| l.starts_with(pad) && l.contains("0.00")),
            "{pad}: {out}"
        );
    }
    // The same hand with a fifth pad 5 cm off the thumb's fingertip.
    let dir = crate::common::tmp_dir("hand-check");
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/four_finger");
    std::fs::copy(src.join("four_finger.urdf"), dir.join("four_finger.urdf")).unwrap();
    let toml = std::fs::read_to_string(src.join("hand.toml")).unwrap();
    let i = toml.find("[poses.open]").unwrap();
    let moved = format!(
        "{}[[pads]]\nname = \"extra\"\nlink = \"thumb_tip\"\nshape = {{ type = \"sphere_cap\", radius = 0.012, half_angle = 0.6 }}\norigin = {{ xyz = [0.0, 0.0, 0.05] }}\n\n{}",
        &toml[..i],
        &toml[i..]
    );
    std::fs::write(dir.join("hand.toml"), moved).unwrap();
    let (code, out, err) = tg(&["hand", "check", dir.join("hand.toml").to_str().unwrap()]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains("('extra').origin") && err.contains("mm from the collision surface"),
        "{err}"
    );
}
