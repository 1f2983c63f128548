//! Issue 5: thousands of random mutations of the shipped scenarios never panic the parser
//! or the validator; every error is one line that names the file.

use rand::{RngExt, SeedableRng, rngs::StdRng};
use std::path::Path;
use tactile_grasp::scenario::parse;

fn mutate(text: &str, rng: &mut StdRng) -> String {
    let mut t: Vec<char> = text.chars().collect();
    let n = t.len().max(1);
    match rng.random_range(0..6) {
        0 => {
            // Delete a span.
            let i = rng.random_range(0..n);
            let j = (i + rng.random_range(1..8)).min(t.len());
            t.drain(i..j);
        }
        1 => {
            // Insert a character from TOML's alphabet.
            let alphabet: Vec<char> = "=[]{}\",.#-+0123456789eEabcxyz \n".chars().collect();
            let i = rng.random_range(0..n);
            t.insert(
                i.min(t.len()),
                alphabet[rng.random_range(0..alphabet.len())],
            );
        }
        2 => {
            // Replace a number with an extreme one.
            let s: String = t.iter().collect();
            let vals = [
                "0",
                "-1",
                "1e308",
                "-1e-300",
                "nan",
                "inf",
                "-inf",
                "99999999999999999999",
                "0.0",
                "3",
            ];
            let digits: Vec<usize> = s
                .char_indices()
                .filter(|(_, c)| c.is_ascii_digit())
                .map(|(i, _)| i)
                .collect();
            if let Some(&i) = digits.get(rng.random_range(0..digits.len().max(1))) {
                let end = s[i..]
                    .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                    .map_or(s.len(), |e| i + e);
                return format!(
                    "{}{}{}",
                    &s[..i],
                    vals[rng.random_range(0..vals.len())],
                    &s[end..]
                );
            }
        }
        3 => {
            // Duplicate a line.
            let s: String = t.iter().collect();
            let lines: Vec<&str> = s.lines().collect();
            let k = rng.random_range(0..lines.len().max(1));
            let mut out: Vec<&str> = lines.clone();
            if let Some(l) = lines.get(k) {
                out.insert(k, l);
            }
            return out.join("\n");
        }
        4 => {
            // Swap two characters.
            let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
            if i < t.len() && j < t.len() {
                t.swap(i, j);
            }
        }
        _ => {
            // Drop a whole line.
            let s: String = t.iter().collect();
            let lines: Vec<&str> = s.lines().collect();
            let k = rng.random_range(0..lines.len().max(1));
            return lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n");
        }
    }
    t.into_iter().collect()
}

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
