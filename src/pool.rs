//! The worker pool shared by `check` and Monte Carlo studies: items are handed out in
//! order to up to `jobs` scoped threads; each result is passed, on the calling thread, to a
//! sink in the order they finish. A raised stop flag lets the running items finish and
//! starts no new one.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs `work` on every item with up to `jobs` threads (at least 1), calling `sink(index,
/// result)` on this thread as each finishes. Stops handing out items once `stop` is set:
/// by the caller (the results of the items running then are still delivered), or by `sink`
/// returning `false` (it is then not called again). Returns how many results were
/// delivered.
pub fn run<T, R, W, S>(items: &[T], jobs: usize, stop: &AtomicBool, work: W, mut sink: S) -> usize
where
    T: Sync,
    R: Send,
    W: Fn(&T) -> R + Sync,
    S: FnMut(usize, R) -> bool,
{
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, R)>();
    let mut ran = 0;
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            let tx = tx.clone();
            let (next, work) = (&next, &work);
            s.spawn(move || {
                loop {
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(item) = items.get(k) else { break };
                    if tx.send((k, work(item))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut open = true;
        for (k, r) in rx {
            if !open {
                continue;
            }
            ran += 1;
            if !sink(k, r) {
                open = false;
                stop.store(true, Ordering::SeqCst);
            }
        }
    });
    ran
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_runs_once_whatever_the_thread_count() {
        let items: Vec<u64> = (0..100).collect();
        for jobs in [1, 2, 7, 200] {
            let mut seen = vec![0u32; items.len()];
            let stop = AtomicBool::new(false);
            let ran = run(
                &items,
                jobs,
                &stop,
                |x| x * x,
                |k, r| {
                    assert_eq!(r, items[k] * items[k]);
                    seen[k] += 1;
                    true
                },
            );
            assert_eq!(ran, 100);
            assert!(seen.iter().all(|n| *n == 1), "{jobs} jobs");
        }
    }

    #[test]
    fn a_sink_that_refuses_stops_new_items() {
        let items: Vec<u64> = (0..1000).collect();
        let stop = AtomicBool::new(false);
        let mut calls = 0;
        let ran = run(
            &items,
            2,
            &stop,
            |x| *x,
            |_, _| {
                calls += 1;
                false
            },
        );
        assert_eq!((ran, calls), (1, 1));
        assert!(stop.load(Ordering::SeqCst));
    }
}
