//! Marks the stretches of a step that run inside third-party engines (Rapier's step,
//! Clarabel's solve), so that a counting allocator can tell their heap allocations from
//! ours (`tests/no_alloc.rs`), and the engine calls whose panics are caught (for the CLI's
//! panic hook). Thread-local depth counters: two accesses per marked call.

use std::cell::Cell;

thread_local! {
    static DEPTH: Cell<u32> = const { Cell::new(0) };
    static CAUGHT: Cell<u32> = const { Cell::new(0) };
}

/// Whether the current thread is inside an engine call whose panics are caught and
/// reported as an outcome ([`World::step`](crate::sim::World::step): a divergence), so that
/// a panic hook can keep quiet about them.
pub fn in_caught_call() -> bool {
    CAUGHT.with(|d| d.get() > 0)
}

/// While alive, the current thread counts as inside a caught engine call.
pub(crate) struct Caught(());

impl Caught {
    /// Enters a caught stretch.
    pub(crate) fn enter() -> Caught {
        CAUGHT.with(|d| d.set(d.get() + 1));
        Caught(())
    }
}

impl Drop for Caught {
    fn drop(&mut self) {
        CAUGHT.with(|d| d.set(d.get() - 1));
    }
}

/// Whether the current thread is inside a marked third-party call.
pub fn in_dependency() -> bool {
    DEPTH.with(|d| d.get() > 0)
}

/// While alive, the current thread counts as inside a third-party call.
pub(crate) struct Dependency(());

impl Dependency {
    /// Enters a marked stretch.
    pub(crate) fn enter() -> Dependency {
        DEPTH.with(|d| d.set(d.get() + 1));
        Dependency(())
    }
}

impl Drop for Dependency {
    fn drop(&mut self) {
        DEPTH.with(|d| d.set(d.get() - 1));
    }
}
