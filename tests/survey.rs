//! `tactile-grasp hand survey DIR`: every URDF under a folder proposed, loaded and held.

use crate::common::{tg, tmp_dir};

#[test]
fn the_survey_runs_the_shipped_hands_and_the_diverging_urdf_under_the_mass_floor() {
    let (code, out, err) = tg(&["hand", "survey", "assets"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("3 URDFs: 3 ran, 0 diverged"), "{out}");
    // The diverging fixture's URDF (1e-12 kg links) diverges with `[mass_floor]` off (its
    // hand.toml; `tests/sim_input.rs`); under the default floor the survey uses it runs. A
    // broken file (a missing mesh) is counted as broken.
    let dir = tmp_dir("survey");
    let fx = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/diverging_hand");
    for e in std::fs::read_dir(&fx).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
    }
    std::fs::write(
        dir.join("missing_mesh.urdf"),
        r#"<robot name="m"><link name="a"><collision><geometry><mesh filename="nowhere.stl"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let csv = dir.join("out.csv");
    let (code, out, err) = tg(&[
        "hand",
        "survey",
        dir.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("1 ran, 0 diverged (detected), 0 silent divergences, 0 panics"),
        "{out}"
    );
    assert!(out.contains("1 broken as shipped"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.starts_with("file,outcome,joints,pads,detail\n"),
        "{text}"
    );
    assert!(text.contains("missing_mesh.urdf,broken,"), "{text}");
    assert!(text.contains("three_finger.urdf,ran,9,1,"), "{text}");
    // The same hand.toml without its opt-out loads with the floor's warning.
    let toml = std::fs::read_to_string(dir.join("hand.toml")).unwrap();
    let floored = toml[..toml.find("[mass_floor]").unwrap()].to_string();
    std::fs::write(dir.join("hand.toml"), floored).unwrap();
    let hand = tactile_grasp::model::HandModel::load(dir.join("hand.toml")).unwrap();
    assert!(
        hand.warnings
            .iter()
            .any(|w| w.contains("below [mass_floor] raised to it")),
        "{:?}",
        hand.warnings
    );
    assert!(hand.bodies.iter().skip(1).all(|b| b.inertial.mass >= 1e-4));
    // Not a folder.
    let (code, _, err) = tg(&["hand", "survey", "no/such/dir"]);
    assert_eq!(code, 2);
    assert!(err.contains("no/such/dir: not a folder"), "{err}");
}
