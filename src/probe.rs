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
