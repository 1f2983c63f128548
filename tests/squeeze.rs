//! Issue 15, part 3: a squeeze to a normal force, reached by a force loop on the tactile
//! reading during the squeeze phase.

use std::path::Path;
use tactile_grasp::scenario::{LoadedScenario, execute, hand_with_overrides, parse};

/// The scenario `file` with `edit` applied, run; its squeeze figures.
fn squeezed(file: &str, edit: impl Fn(&str) -> String) -> tactile_grasp::runner::SqueezeFigures {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let spec = parse(&edit(&text), &path).unwrap();
    let hand = tactile_grasp::model::HandModel::load(&spec.hand.file).unwrap();
    let sc = LoadedScenario {
        path,
        hand: hand_with_overrides(&hand, &spec),
        spec,
    };
    let run = execute(&sc).unwrap();
    run.outcome.squeeze.expect("a squeeze to a force")
}

fn within_a_fifth(f: &tactile_grasp::runner::SqueezeFigures) {
    for (k, &(p, target)) in f.targets.iter().enumerate() {
        let (fin, max) = (f.final_true[k], f.max_true[k]);
        assert!(
            (fin - target).abs() <= 0.2 * target,
            "pad {p} at {target} N: ends at {fin:.2} N (estimated {:.2} N)",
            f.final_estimated[k]
        );
        assert!(
            max <= 1.2 * target,
            "pad {p} at {target} N: peaks at {max:.2} N"
        );
    }
}

#[test]
fn three_fingers_reach_one_force_without_overshooting_by_more_than_a_fifth() {
    // From 2 N up: the pinch pose alone presses about 1.3 N at the end of its ramp.
    for target in [2.0, 3.0] {
        let f = squeezed("scenarios/three_finger.toml", |t| {
            t.replace(
                "pose = \"pinch_sphere60\"",
                &format!("pose = \"pinch_sphere60\"\nsqueeze_force = {target:?}"),
            )
        });
        assert_eq!(f.targets.len(), 3);
        within_a_fifth(&f);
    }
}

#[test]
fn four_fingers_reach_forces_per_pad_that_balance() {
    // The thumb opposes three fingers: balanced forces are 1 N each against 3 N.
    let f = squeezed("scenarios/slip.toml", |t| {
        t.replace(
            "pose = \"pinch_cube50\"",
            "pose = \"pinch_cube50\"\nsqueeze_force = { index = 1.0, middle = 1.0, ring = 1.0, thumb = 3.0 }",
        )
    });
    assert_eq!(f.targets.len(), 4);
    within_a_fifth(&f);
}

#[test]
fn closing_until_contact_then_squeezing_to_a_force_stays_within_a_fifth() {
    // Each finger stops at first touch (about 0 N), then the loop raises the force.
    let f = squeezed("scenarios/close_until_contact.toml", |t| {
        t.replace(
            "squeeze = 0.008",
            "squeeze_force = { index = 1.0, middle = 1.0, ring = 1.0, thumb = 3.0 }",
        )
    });
    assert_eq!(f.targets.len(), 4);
    within_a_fifth(&f);
}
