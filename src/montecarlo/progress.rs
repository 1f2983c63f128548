//! Progress on the terminal (a bar) or as plain lines.

use super::*;

/// Progress on stderr: a bar on a terminal, plain lines otherwise.
pub(super) struct ProgressShow {
    bar: Option<indicatif::ProgressBar>,
    lines: bool,
    total: u64,
    done: u64,
    resumed: u64,
    t0: std::time::Instant,
    last: std::time::Instant,
}

impl ProgressShow {
    pub(super) fn new(mode: Progress, total: u64, resumed: u64) -> ProgressShow {
        use std::io::IsTerminal;
        let tty = std::io::stderr().is_terminal();
        let bar = (mode == Progress::Auto && tty).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} trials  {msg}  elapsed {elapsed}  ETA {eta}",
                )
                .expect("valid template"),
            );
            b
        });
        let lines = mode == Progress::Lines || (mode == Progress::Auto && !tty);
        if lines && resumed > 0 {
            eprintln!("montecarlo: resuming: {resumed} trials already done, {total} to run");
        }
        let now = std::time::Instant::now();
        ProgressShow {
            bar,
            lines,
            total,
            done: 0,
            resumed,
            t0: now,
            last: now,
        }
    }

    pub(super) fn tick(&mut self, rec: &TrialRecord) {
        self.done += 1;
        let el = self.t0.elapsed().as_secs_f64();
        let rate = self.done as f64 / el.max(1e-9) * 60.0;
        if let Some(b) = &self.bar {
            b.set_message(format!("{rate:.1} trials/min"));
            b.inc(1);
        } else if self.lines {
            let now = std::time::Instant::now();
            let step = (self.total / 10).max(1);
            if self.done.is_multiple_of(step)
                || self.done == self.total
                || (now - self.last).as_secs() >= 30
            {
                self.last = now;
                let eta = (self.total - self.done) as f64 / rate.max(1e-9) * 60.0;
                eprintln!(
                    "montecarlo: {}/{} trials ({:.1} trials/min, ETA {:.0} s){}",
                    self.done + self.resumed,
                    self.total + self.resumed,
                    rate,
                    eta,
                    if rec.invalid.is_some() {
                        ", last draw invalid"
                    } else {
                        ""
                    }
                );
            }
        }
    }

    pub(super) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
