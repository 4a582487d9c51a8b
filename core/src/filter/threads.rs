//! Spreading one pass's particles over threads ([`Config::threads`]).
//!
//! A pass that works on each particle alone (the weighing, the
//! regularisation's move) gives each thread one contiguous range of whole
//! blocks. A pass that sums over the particles (the regularisation's
//! moments, the estimate) sums each chunk of [`CHUNK`] particles from zero
//! and adds the chunks' sums in chunk order, whatever thread computed them,
//! so the sums, and every estimate, are the same bits for any thread count
//! (and, for at most `CHUNK` particles, the bits of one running sum).
//!
//! The threads are a pool per thread count (rayon's, `threads - 1`
//! workers beside the calling thread), made at the first pass that needs it
//! and kept for the process: threads started per pass cost about 250 us of
//! CPU each (a fresh stack's page faults, the start, the exit's TLB
//! shootdown; measured in a 2-vCPU VM, 6-8 starts a frame), a quarter of
//! what two threads saved at 10,000 particles (docs/speed.md). A build
//! without `std` runs every pass on the calling thread.
//!
//! [`Config::threads`]: super::config::Config::threads

use super::lanes::{GROUP, L};

/// Particles per thread below which a pass stays on the calling thread
/// (a few evaluations' worth, against handing a range to another thread).
pub(super) const MIN_PER_THREAD: usize = 256;

/// Particles per chunk of a sum over particles: small enough that 10,000
/// particles split evenly over two threads, large enough that the default
/// 1000 are one chunk (the bits of a single running sum).
pub(super) const CHUNK: usize = 1024;
const _: () = assert!(CHUNK % L == 0 && CHUNK % GROUP == 0);

/// The threads a pass over `n` particles uses: at most `threads`, each with
/// at least [`MIN_PER_THREAD`] particles.
fn used(threads: usize, n: usize) -> usize {
    threads.clamp(1, (n / MIN_PER_THREAD).max(1))
}

/// The pool for `threads` threads (`threads - 1` workers; the calling
/// thread takes the first range; a pass with fewer particles uses fewer
/// of them), or `None` for one thread or when no pool can be made (the
/// pass then runs on the calling thread alone).
///
/// A pool belongs to the process that made it: a child of `fork` (Python's
/// `multiprocessing` on Linux) has none of its threads, and waiting on them
/// would never end, so the child makes its own.
#[cfg(feature = "std")]
fn pool(threads: usize) -> Option<std::sync::Arc<rayon_core::ThreadPool>> {
    use std::sync::{Arc, Mutex};
    type Pools = std::vec::Vec<(usize, u32, Arc<rayon_core::ThreadPool>)>;
    static POOLS: Mutex<Pools> = Mutex::new(std::vec::Vec::new());
    if threads < 2 {
        return None;
    }
    let process = std::process::id();
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    // A parent's pools are forgotten, not dropped: their threads are not
    // in this process, and dropping one would signal them under locks the
    // parent's threads may have held at the fork.
    if pools.iter().any(|(_, pid, _)| *pid != process) {
        let (mine, parents): (Pools, Pools) = core::mem::take(&mut *pools).into_iter().partition(|(_, pid, _)| *pid == process);
        core::mem::forget(parents);
        *pools = mine;
    }
    if let Some((_, _, p)) = pools.iter().find(|(n, _, _)| *n == threads) {
        return Some(p.clone());
    }
    let p = Arc::new(rayon_core::ThreadPoolBuilder::new().num_threads(threads - 1).thread_name(|i| std::format!("lumped-{i}")).build().ok()?);
    pools.push((threads, process, p.clone()));
    Some(p)
}

/// What [`each_mut`] splits into ranges: a mutable slice, or several
/// split alike (the particles with their log-likelihoods).
pub(super) trait Split: Sized + Send {
    /// Items (the first slice's, for several).
    fn len(&self) -> usize;
    /// The first `k` items and the rest (`k` clamped to each slice).
    #[cfg_attr(not(feature = "std"), allow(dead_code))]
    fn split(self, k: usize) -> (Self, Self);
}

impl<X: Send> Split for &mut [X] {
    fn len(&self) -> usize {
        <[X]>::len(self)
    }
    fn split(self, k: usize) -> (Self, Self) {
        self.split_at_mut(k.min(<[X]>::len(self)))
    }
}

impl<X: Sync> Split for &[X] {
    fn len(&self) -> usize {
        <[X]>::len(self)
    }
    fn split(self, k: usize) -> (Self, Self) {
        self.split_at(k.min(<[X]>::len(self)))
    }
}

impl<A: Split, B: Split> Split for (A, B) {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn split(self, k: usize) -> (Self, Self) {
        let ((a0, a1), (b0, b1)) = (self.0.split(k), self.1.split(k));
        ((a0, b0), (a1, b1))
    }
}

/// Runs `f(first, range)` on contiguous ranges of `items` (each a multiple
/// of `align` items but the last, `first` its first index) spread over up to
/// `threads` threads, the first range on the calling thread; returns the
/// results in range order.
pub(super) fn each_mut<S: Split, R: Send>(threads: usize, items: S, align: usize, f: impl Fn(usize, S) -> R + Sync) -> heapless::Vec<R, { super::config::MAX_THREADS }> {
    let mut out = heapless::Vec::new();
    let (want, threads) = (threads, used(threads, items.len()));
    // (The pool is looked up only for a pass that uses it.)
    #[cfg(feature = "std")]
    if let Some(pool) = (threads > 1).then(|| pool(want)).flatten() {
        let align = align.max(1);
        let per = items.len().div_ceil(threads).div_ceil(align) * align;
        let mut slots: std::vec::Vec<Option<R>> = (0..threads).map(|_| None).collect();
        let (mine, mut rest) = items.split(per);
        let f = &f;
        pool.in_place_scope(|scope| {
            let (own, others) = slots.split_at_mut(1);
            let mut first = mine.len();
            for slot in others.iter_mut() {
                if rest.len() == 0 {
                    break;
                }
                let (range, tail) = rest.split(per);
                let at = first;
                first += range.len();
                rest = tail;
                scope.spawn(move |_| *slot = Some(f(at, range)));
            }
            if let Some(slot) = own.first_mut() {
                *slot = Some(f(0, mine));
            }
        });
        for r in slots.into_iter().flatten() {
            // (At most `threads <= MAX_THREADS` results.)
            let _ = out.push(r);
        }
        return out;
    }
    let _ = (want, threads, align);
    let _ = out.push(f(0, items));
    out
}

/// Runs `f(first, chunk)` on every chunk of [`CHUNK`] items of `items` (the
/// last one shorter), spread over up to `threads` threads in contiguous
/// runs of whole chunks ([`each_mut`]), and adds the results up in chunk
/// order: the first chunk's result as it is, each later one onto it by
/// `add`. `None` for no items.
pub(super) fn sum_chunks<X: Sync, R: Send>(threads: usize, items: &[X], f: impl Fn(usize, &[X]) -> R + Sync, mut add: impl FnMut(&mut R, R)) -> Option<R> {
    let mut total: Option<R> = None;
    let mut add_on = |r: R| match total.as_mut() {
        None => total = Some(r),
        Some(t) => add(t, r),
    };
    #[cfg(feature = "std")]
    if used(threads, items.len()).min(items.len().div_ceil(CHUNK)) > 1 {
        let run = |first: usize, range: &[X]| -> std::vec::Vec<R> { range.chunks(CHUNK).enumerate().map(|(k, c)| f(first + k * CHUNK, c)).collect() };
        each_mut(threads, items, CHUNK, run).into_iter().flatten().for_each(add_on);
        return total;
    }
    let _ = threads;
    for (k, c) in items.chunks(CHUNK).enumerate() {
        add_on(f(k * CHUNK, c));
    }
    total
}

/// Adds a chunk's sums onto the running ones, entry by entry.
pub(super) fn add_each<T: crate::Real>(total: &mut [T], chunk: &[T]) {
    for (a, b) in total.iter_mut().zip(chunk) {
        *a += *b;
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn chunks_are_added_in_order_for_any_thread_count() {
        let items: std::vec::Vec<u32> = (0..10_000).collect();
        for threads in [1, 2, 3, 7] {
            let seen = sum_chunks(threads, &items, |first, c| std::vec![(first, c.len(), c.first().copied())], |t, r| t.extend(r)).unwrap_or_default();
            // Chunks of CHUNK items from 0, whatever ran them.
            let expect: std::vec::Vec<_> = (0..10_000usize).step_by(CHUNK).map(|f| (f, CHUNK.min(10_000 - f), Some(f as u32))).collect();
            assert_eq!(seen, expect, "threads {threads}");
        }
    }

    #[test]
    fn ranges_cover_every_item_once() {
        for threads in [1, 2, 5] {
            let mut items = std::vec![0u32; 3001];
            let firsts = each_mut(threads, &mut items[..], L, |first, r: &mut [u32]| {
                for (i, x) in r.iter_mut().enumerate() {
                    *x += (first + i) as u32 + 1;
                }
                (first, r.len())
            });
            assert!(items.iter().enumerate().all(|(i, x)| *x == i as u32 + 1), "threads {threads}");
            let mut next = 0;
            for (first, len) in firsts {
                assert_eq!(first, next);
                assert!(first % L == 0);
                next += len;
            }
            assert_eq!(next, items.len());
        }
    }
}
