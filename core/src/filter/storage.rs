//! Where the particles live: in fixed arrays of capacity `N` inside the
//! tracker ([`Fixed`], no allocation: caller memory, a `static`, firmware),
//! or in vectors sized at set-up (`Heap`, with the `alloc` feature: any
//! particle count on a host).

/// One particle's state: the Lumped Error as a unit quaternion `(w, x, y, z)`
/// and a translation, and the joint errors (tracked tool readings, tracked
/// camera readings, camera-reading noise; see `Layout`).
///
/// The quaternion form lets the random walk compose a small step without a
/// logarithm (the paper's `[w; b]` is what the estimate reports).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle<T, const S: usize> {
    pub(super) pose: [T; 7],
    pub(super) errors: [T; S],
}

/// The particle arrays, borrowed for one step.
pub struct Parts<'a, T, const S: usize> {
    pub(super) states: &'a mut [Particle<T, S>],
    pub(super) log_w: &'a mut [T],
    pub(super) log_l: &'a mut [T],
    pub(super) ancestor: &'a mut [u32],
}

/// Storage of a tracker's particles. Implemented by [`Fixed`] and `Heap`;
/// sealed, since the tracker relies on its slices having equal lengths.
pub trait Particles<T, const S: usize>: sealed::Sealed {
    /// How many particles fit.
    fn capacity(&self) -> usize;
    /// The arrays, each `capacity()` long.
    fn parts(&mut self) -> Parts<'_, T, S>;
    /// The states, read-only.
    fn states(&self) -> &[Particle<T, S>];
    /// The log-weights, read-only.
    fn log_w(&self) -> &[T];
}

mod sealed {
    pub trait Sealed {}
}

/// Room for `N` particles inside the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct Fixed<T, const N: usize, const S: usize> {
    pub(super) states: [Particle<T, S>; N],
    pub(super) log_w: [T; N],
    /// The current frame's log-likelihood per particle (scratch).
    pub(super) log_l: [T; N],
    /// Re-sampling scratch.
    pub(super) ancestor: [u32; N],
}

impl<T, const N: usize, const S: usize> sealed::Sealed for Fixed<T, N, S> {}

impl<T, const N: usize, const S: usize> Particles<T, S> for Fixed<T, N, S> {
    fn capacity(&self) -> usize {
        N
    }
    fn parts(&mut self) -> Parts<'_, T, S> {
        Parts { states: &mut self.states, log_w: &mut self.log_w, log_l: &mut self.log_l, ancestor: &mut self.ancestor }
    }
    fn states(&self) -> &[Particle<T, S>] {
        &self.states
    }
    fn log_w(&self) -> &[T] {
        &self.log_w
    }
}

/// Room for a particle count chosen at set-up, on the heap.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct Heap<T, const S: usize> {
    pub(super) states: alloc::vec::Vec<Particle<T, S>>,
    pub(super) log_w: alloc::vec::Vec<T>,
    pub(super) log_l: alloc::vec::Vec<T>,
    pub(super) ancestor: alloc::vec::Vec<u32>,
}

#[cfg(feature = "alloc")]
impl<T: Copy + Default, const S: usize> Heap<T, S> {
    /// Room for `n` particles.
    pub(super) fn new(n: usize) -> Self {
        let zero = T::default();
        let p = Particle { pose: [zero; 7], errors: [zero; S] };
        Self { states: alloc::vec![p; n], log_w: alloc::vec![zero; n], log_l: alloc::vec![zero; n], ancestor: alloc::vec![0; n] }
    }
}

#[cfg(feature = "alloc")]
impl<T, const S: usize> sealed::Sealed for Heap<T, S> {}

#[cfg(feature = "alloc")]
impl<T, const S: usize> Particles<T, S> for Heap<T, S> {
    fn capacity(&self) -> usize {
        self.states.len()
    }
    fn parts(&mut self) -> Parts<'_, T, S> {
        Parts { states: &mut self.states, log_w: &mut self.log_w, log_l: &mut self.log_l, ancestor: &mut self.ancestor }
    }
    fn states(&self) -> &[Particle<T, S>] {
        &self.states
    }
    fn log_w(&self) -> &[T] {
        &self.log_w
    }
}
