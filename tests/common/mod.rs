//! Helpers shared by the command-line tests.

use rand::{RngExt, rngs::StdRng};

use std::process::Command;

/// Runs the `tactile-grasp` binary from the crate root: (exit code, stdout, stderr).
#[allow(dead_code)]
pub fn tg(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A file of the crate, by its path from the crate root (a panic naming it if unreadable).
#[allow(dead_code)]
pub fn crate_file(path: &str) -> String {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The body of the first ```` ```text ```` block of `text` that opens at or after the first
/// occurrence of `marker` (a heading, or the block's own opening line).
#[allow(dead_code)]
pub fn text_block_after<'a>(text: &'a str, marker: &str) -> &'a str {
    let at = text
        .find(marker)
        .unwrap_or_else(|| panic!("no {marker:?} in the text"));
    let start = at
        + text[at..]
            .find("```text\n")
            .unwrap_or_else(|| panic!("no text block after {marker:?}"))
        + "```text\n".len();
    let end = start
        + text[start..]
            .find("\n```")
            .unwrap_or_else(|| panic!("the text block after {marker:?} is not closed"));
    &text[start..end]
}

/// A fresh, empty temporary folder, unique per process and call (`tg-<tag>-<pid>-<n>`).
#[allow(dead_code)]
pub fn tmp_dir(tag: &str) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "tg-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One random edit of a text file (TOML or XML): a deleted span, an inserted character, an
/// extreme number, a duplicated or dropped line, or two characters swapped.
#[allow(dead_code)]
pub fn mutate(text: &str, rng: &mut StdRng) -> String {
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
