//! Issue 5: thousands of random mutations of the shipped scenarios never panic the parser
//! or the validator; every error is one line that names the file.

use crate::common::mutate;
use rand::{RngExt, SeedableRng, rngs::StdRng};
use std::path::Path;
use tactile_grasp::scenario::parse;

#[test]
fn random_mutations_never_panic_the_parser_or_validator() {
    // The scenario library and the Monte Carlo studies (their [montecarlo] tables too).
    let mut files: Vec<_> = ["scenarios", "scenarios/montecarlo"]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut rng = StdRng::seed_from_u64(5);
    let (mut ok, mut errors) = (0, 0);
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(
            parse(&text, f).is_ok(),
            "{} must parse as shipped",
            f.display()
        );
        for _ in 0..300 {
            let mut m = text.clone();
            for _ in 0..rng.random_range(1..4) {
                m = mutate(&m, &mut rng);
            }
            let p = Path::new("mutant.toml");
            match std::panic::catch_unwind(|| parse(&m, p)) {
                Err(_) => panic!("the parser panicked on a mutant of {}:\n{m}", f.display()),
                Ok(Ok(_)) => ok += 1,
                Ok(Err(e)) => {
                    let s = e.to_string();
                    assert!(!s.contains('\n') && s.starts_with("mutant.toml"), "{s}");
                    errors += 1;
                }
            }
        }
    }
    eprintln!(
        "{} mutants: {ok} still valid, {errors} rejected with an error",
        ok + errors
    );
    assert!(errors > 1000, "the mutations must exercise the error paths");
}

/// Loads the hand in `dir`, and when it loads, builds its world and steps it: neither may
/// panic. Returns whether it loaded.
fn load_and_step(dir: &Path) -> Result<bool, String> {
    use tactile_grasp::model::HandModel;
    use tactile_grasp::sim::{HandPlacement, World, WorldConfig};
    let r = std::panic::catch_unwind(|| {
        let hand = match HandModel::load(dir.join("hand.toml")) {
            Ok(h) => h,
            Err(e) => {
                let s = e.to_string();
                assert!(
                    !s.contains('\n') && s.contains(dir.to_str().unwrap()),
                    "{s}"
                );
                return false;
            }
        };
        if let Ok(mut w) = World::new(&WorldConfig::default(), &hand, &HandPlacement::default()) {
            for _ in 0..20 {
                w.step();
            }
        }
        true
    });
    r.map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

#[test]
fn random_mutations_of_hands_and_urdfs_never_panic_the_loaders_or_the_world() {
    let mut rng = StdRng::seed_from_u64(14);
    let (mut loaded, mut refused) = (0, 0);
    for (hand_dir, urdf) in [
        ("assets/hands/four_finger", "four_finger.urdf"),
        ("assets/hands/three_finger", "three_finger.urdf"),
    ] {
        let toml = std::fs::read_to_string(Path::new(hand_dir).join("hand.toml")).unwrap();
        let xml = std::fs::read_to_string(Path::new(hand_dir).join(urdf)).unwrap();
        for k in 0..240 {
            let dir = crate::common::tmp_dir("hand-fuzz");
            let (mut t, mut x) = (toml.clone(), xml.clone());
            for _ in 0..rng.random_range(1..4) {
                if k % 2 == 0 {
                    t = mutate(&t, &mut rng);
                } else {
                    x = mutate(&x, &mut rng);
                }
            }
            std::fs::write(dir.join("hand.toml"), &t).unwrap();
            std::fs::write(dir.join(urdf), &x).unwrap();
            match load_and_step(&dir) {
                Ok(true) => loaded += 1,
                Ok(false) => refused += 1,
                Err(msg) => panic!(
                    "a mutant of {hand_dir} panicked: {msg}\n--- hand.toml\n{t}\n--- {urdf}\n{x}"
                ),
            }
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
    eprintln!(
        "{} hand mutants: {loaded} loaded and stepped, {refused} refused",
        loaded + refused
    );
    assert!(
        refused > 100 && loaded > 50,
        "{loaded} loaded, {refused} refused"
    );
}
