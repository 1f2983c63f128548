//! Marks the stretches of a step that run inside third-party engines (Rapier's step,
//! Clarabel's solve), so that a counting allocator can tell their heap allocations from
//! ours (`tests/no_alloc.rs`), and the engine calls whose panics are caught (for the CLI's
//! panic hook). Thread-local depth counters: two accesses per marked call.

use std::cell::Cell;
use std::thread::LocalKey;

thread_local! {
    static DEPTH: Cell<u32> = const { Cell::new(0) };
    static CAUGHT: Cell<u32> = const { Cell::new(0) };
}

/// One level of a depth counter, held while alive.
struct Mark(&'static LocalKey<Cell<u32>>);

impl Mark {
    fn enter(counter: &'static LocalKey<Cell<u32>>) -> Mark {
        counter.with(|d| d.set(d.get() + 1));
        Mark(counter)
    }
}

impl Drop for Mark {
    fn drop(&mut self) {
        self.0.with(|d| d.set(d.get() - 1));
    }
}

/// Whether the current thread is inside an engine call whose panics are caught and
/// reported as an outcome ([`World::step`](crate::sim::World::step): a divergence), so that
/// a panic hook can keep quiet about them.
pub fn in_caught_call() -> bool {
    CAUGHT.with(|d| d.get() > 0)
}

/// While alive, the current thread counts as inside a caught engine call.
pub(crate) struct Caught {
    _mark: Mark,
}

impl Caught {
    /// Enters a caught stretch.
    pub(crate) fn enter() -> Caught {
        Caught {
            _mark: Mark::enter(&CAUGHT),
        }
    }
}

/// Installs (once per process, chained before the hook that was in place) a panic hook
/// that keeps quiet about panics inside a caught engine call ([`in_caught_call`]) or
/// located in Rapier or Parry: [`World::step`](crate::sim::World::step) catches them and
/// reports a divergence, so their message and backtrace would only alarm. A NaN reaching
/// `f32::clamp` in Rapier's motor constraint panics at a location in `core`, which is why
/// the engine call, not the location, is the test. Used by the CLI and the Python module.
pub fn quiet_caught_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let engine = in_caught_call()
                || info.location().is_some_and(|l| {
                    let f = l.file();
                    f.contains("rapier3d") || f.contains("parry3d")
                });
            if !engine {
                previous(info);
            }
        }));
    });
}

/// Whether the current thread is inside a marked third-party call.
pub fn in_dependency() -> bool {
    DEPTH.with(|d| d.get() > 0)
}

/// While alive, the current thread counts as inside a third-party call.
pub(crate) struct Dependency {
    _mark: Mark,
}

impl Dependency {
    /// Enters a marked stretch.
    pub(crate) fn enter() -> Dependency {
        Dependency {
            _mark: Mark::enter(&DEPTH),
        }
    }
}
