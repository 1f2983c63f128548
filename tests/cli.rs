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
