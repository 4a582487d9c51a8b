//! Which handles are live (hosted builds): every tracker and sequence made
//! through the C ABI is recorded by address, and every call checks its
//! handle here before touching the memory behind it. So a second free, a
//! call after free, or freeing a tracker in caller memory gets a status and
//! reads no freed memory (valgrind-clean), instead of relying on a magic
//! number in memory the allocator may already have reused.
//!
//! An address freed and then handed out again by the allocator to a new
//! handle of the same kind is that new handle: the registry cannot tell a
//! stale copy of the old pointer from it (no allocator can).

use std::collections::HashMap;
use std::sync::Mutex;

/// What lives at a recorded address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// A tracker on the heap (`lumped_tracker_new*`): freed by `lumped_tracker_free`.
    HeapTracker,
    /// A tracker in caller memory (`lumped_tracker_init`): never freed by us.
    CallerTracker,
    /// A sequence (`lumped_sequence_open`).
    Sequence,
}

static LIVE: Mutex<Option<HashMap<usize, Kind>>> = Mutex::new(None);

fn with<R>(f: impl FnOnce(&mut HashMap<usize, Kind>) -> R) -> R {
    // A panic while the lock was held cannot leave the map half-written
    // (each call makes one insert or remove), so a poisoned lock is usable.
    let mut g = LIVE.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    f(g.get_or_insert_with(HashMap::new))
}

/// Records `p` as a live handle of `kind` (replacing whatever was recorded
/// there: caller memory may be reused for a new tracker).
pub(crate) fn add<T>(p: *const T, kind: Kind) {
    with(|m| m.insert(p as usize, kind));
}

/// What is recorded at `p`, if anything.
pub(crate) fn kind<T>(p: *const T) -> Option<Kind> {
    with(|m| m.get(&(p as usize)).copied())
}

/// Forgets `p` if it is recorded as `kind`; whether it was.
pub(crate) fn remove<T>(p: *const T, kind: Kind) -> bool {
    with(|m| match m.get(&(p as usize)) {
        Some(k) if *k == kind => m.remove(&(p as usize)).is_some(),
        _ => false,
    })
}
