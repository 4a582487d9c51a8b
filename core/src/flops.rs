//! The floating-point operations of the particle loop, counted by
//! construction: with the `flops` feature every lane operation (`+`, `-`,
//! `*`, `/`, `sqrt` on [`V`](crate::filter::lanes::V)) adds its lane count
//! to a global counter. The transcendental kernels are made of those
//! operations, so they count too, term by term. Not counted: comparisons,
//! selects and bit operations, the per-frame set-up (one transform per
//! joint and camera), and the greedy association of the rare lanes where
//! two pairs compete for one feature.
//!
//! For the benchmark's limit ratio (`lumped bench`); without the feature
//! the counter is not compiled in and [`count`] is always 0.

#[cfg(feature = "flops")]
static COUNT: core::sync::atomic::AtomicUsize = core::sync::atomic::AtomicUsize::new(0);

/// Operations counted since the start (0 without the `flops` feature).
pub fn count() -> usize {
    #[cfg(feature = "flops")]
    {
        COUNT.load(core::sync::atomic::Ordering::Relaxed)
    }
    #[cfg(not(feature = "flops"))]
    {
        0
    }
}

/// Whether this build counts.
pub const ENABLED: bool = cfg!(feature = "flops");

/// Adds `n` operations.
#[inline(always)]
pub(crate) fn add(n: usize) {
    #[cfg(feature = "flops")]
    COUNT.fetch_add(n, core::sync::atomic::Ordering::Relaxed);
    let _ = n;
}
