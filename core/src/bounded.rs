//! Filling fixed-capacity lists without a panic path.
//!
//! heapless' `collect` panics when the items outnumber the capacity. Every
//! caller here has checked its lengths first, so that cannot happen, but the
//! compiler cannot see the check and would keep the panic in the firmware
//! build (see the `panic-never` feature of lumped-ffi).

use heapless::Vec;

/// The first `C` items as a fixed-capacity list (callers pass at most `C`).
pub fn collect<T, const C: usize>(items: impl IntoIterator<Item = T>) -> Vec<T, C> {
    let mut v = Vec::new();
    for x in items.into_iter().take(C) {
        // Cannot fail: at most C items are taken.
        let _ = v.push(x);
    }
    v
}
