//! Weighing the particles by a frame: proposals, the observation models,
//! progressive correction; block by block, on one thread or several.
//!
//! Every particle's work depends only on its own state, the frame and its
//! index (its random draws come from a counter-based stream), and every sum
//! over particles runs afterwards, in index order, on one thread: so the
//! result is the same, bit for bit, for any thread count and SIMD width.

use super::frame::{FrameData, Model};
use super::kernel::{evaluate_in, Features, Scores};
use super::lanes::{fastest, splat, Block, Pass, Rigid, L, V};
use crate::fastmath::LaneMath;
#[cfg(feature = "guide")]
use super::guide::Guide;
use super::motion::{ErrorSteps, NoiseProposal};
use super::storage::Particle;
use crate::kinematics::Kinematics;
use crate::rng::Stream;
use crate::Real;

/// Where a particle's candidates come from in [`weigh`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Proposal<T> {
    /// The current state, then fresh draws from the initial distribution.
    Initial,
    /// A frame's motion step, the walk scaled by the value (the square
    /// root of the frame periods since the last frame). With camera-reading
    /// noise the tries share one walk and differ in the noise (so a slot's
    /// weight estimates the likelihood of its slow state with the noise
    /// averaged out); without, each try is a walk of its own.
    Frame(T),
    /// A jitter between update stages: a walk scaled by the value, noise kept.
    Jitter(T),
}

/// One weighing pass: what every block needs besides its particles.
#[derive(Debug, Clone, Copy)]
pub(super) struct Job<'g, T> {
    pub proposal: Proposal<T>,
    /// Candidates per particle slot (>= 1).
    pub tries: usize,
    pub stream: Stream,
    pub noise: NoiseProposal<T>,
    /// The walk's chart `FK_{n_b}(q~)`.
    pub chart: Rigid<T>,
    /// The tracked errors' steps (and pulls) for the proposal's walk or
    /// jitter: [`Model::error_steps`] at its scale, with the frame's motion
    /// walk for `Proposal::Frame` (see `motion`).
    pub steps: ErrorSteps<T>,
    /// The frame's guided walk (`guide`), for `Proposal::Frame`; `None`
    /// for the plain walk. Builds with feature `guide` only; without it
    /// the lifetime is unused. (A reference, so the pass does not copy the
    /// guide's three 16 x 16 matrices; on the device this saved 0.1 KB of
    /// the peak stack, see docs/firmware.md.)
    #[cfg(feature = "guide")]
    pub guide: Option<&'g Guide<T>>,
    #[cfg(not(feature = "guide"))]
    pub guide: core::marker::PhantomData<&'g ()>,
}

impl<T> Job<'_, T> {
    /// Whether the frame's walk is guided (`guide`), which then draws the
    /// camera-reading noise too.
    fn guided(&self) -> bool {
        #[cfg(feature = "guide")]
        return self.guide.is_some();
        #[cfg(not(feature = "guide"))]
        false
    }
}

/// The particle with the highest weight after a pass, and what it matched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Best<T> {
    pub index: usize,
    pub log_weight: T,
    pub points: u16,
    pub edges: u16,
    pub keypoints: u16,
}

impl<T: Real> Best<T> {
    /// The better of two: the higher weight, the lower index on a tie (as one
    /// pass in index order would find).
    fn or(self, other: Option<Self>) -> Self {
        match other {
            Some(o) if o.log_weight > self.log_weight || (o.log_weight == self.log_weight && o.index < self.index) => o,
            _ => self,
        }
    }
}

/// `ln(e^a + e^b)` without overflow, per lane.
#[inline(always)]
fn log_add_exp<T: Real>(a: V<T>, b: V<T>) -> V<T> {
    let (hi, lo) = (a.max(b), a.min(b));
    hi + ((lo - hi).exp() + T::one()).ln()
}

/// Weighs particles `first..first + states.len()`: replaces each by one of
/// `tries` candidates and writes its log-likelihood to `log_l`.
///
/// Each slot draws `tries` candidates, keeps one with probability
/// proportional to its likelihood, and is weighted by the candidates'
/// mean likelihood: an unbiased estimate of the slot's marginal
/// likelihood, so the weighted particles still represent the posterior
/// (with one try this is the plain bootstrap filter). Several tries buy
/// a better proposal where memory is scarce: N slots, K-fold work.
#[inline(always)]
fn weigh_range<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    d: &FrameData<T>,
    job: &Job<'_, T>,
    first: usize,
    states: &mut [Particle<T, S>],
    log_w: &[T],
    log_l: &mut [T],
) -> Option<Best<T>> {
    let tries = job.tries.max(1);
    let ln_tries = T::of(tries as f64).fast_ln();
    let noise = m.has_camera_noise();
    let mut best: Option<Best<T>> = None;
    let mut at = 0;
    let mut scratch = Features::new();
    let len = m.layout.state_len();
    for chunk in states.chunks_mut(L) {
        let index = first + at;
        let base = Block::load_n(chunk, len);
        if tries == 1 {
            // One candidate (the usual case): proposed and evaluated in
            // place, as the loop below does for its first (no copies of
            // the block: they were 3% of a step).
            let mut cand = base;
            let log_ratio = first_candidate(m, job, noise, index, &mut cand, None);
            let sc = evaluate_in(m, d, &cand, &mut scratch, false);
            cand.store_n(chunk, len);
            // The proposal's ratio goes with the log-likelihood, so a frame
            // applied in stages tempers it too (`Tracker::update` scales
            // `log_l`). On purpose: weighed whole, as exact importance
            // sampling would, the guided walk's ratio dominated the weights
            // and doubled the ECM's orientation error (docs/filter.md).
            let lse = sc.log_likelihood + log_ratio;
            record(&mut best, first, at, chunk.len(), lse - ln_tries, &sc, log_w, log_l);
            at += chunk.len();
            continue;
        }
        let mut kept = base;
        let mut scores = None;
        let mut walked = base;
        let mut walk_ratio = splat(T::zero());
        let mut lse = splat(T::zero());
        for k in 0..tries {
            let st = job.stream.fork(k as u64);
            let mut cand = base;
            let mut log_ratio = splat(T::zero());
            match job.proposal {
                _ if k == 0 => log_ratio = first_candidate(m, job, noise, index, &mut cand, Some((&mut walked, &mut walk_ratio))),
                Proposal::Initial => m.draw_initial(st, index, &mut cand),
                Proposal::Frame(_) => {
                    if !noise {
                        walked = base;
                        walk_ratio = walk(m, job, st, index, &mut walked);
                    }
                    cand = walked;
                    log_ratio = walk_ratio;
                    if noise {
                        log_ratio += m.draw_noise(&job.noise, st.fork(1), index, &mut cand);
                    }
                }
                Proposal::Jitter(_) => m.draw_walk(&job.chart, &job.steps, st, index, &mut cand),
            }
            let s = evaluate_in(m, d, &cand, &mut scratch, false);
            let lw = s.log_likelihood + log_ratio;
            if k == 0 {
                // The first candidate is kept as it is (no selection to make).
                lse = lw;
                kept = cand;
                scores = Some(s);
                continue;
            }
            lse = log_add_exp(lse, lw);
            // Keep candidate k with probability w_k / sum_{j<=k} w_j.
            let mut u = splat(T::zero());
            for l in 0..L {
                u.0[l] = st.fork(2).unit(index + l, 0);
            }
            let take = u.lt((lw - lse).exp());
            kept.select(&take, &cand);
            let sc = scores.get_or_insert(s);
            for l in 0..L {
                if take.get(l) {
                    sc.points[l] = s.points[l];
                    sc.edges[l] = s.edges[l];
                    sc.keypoints[l] = s.keypoints[l];
                }
            }
        }
        kept.store_n(chunk, len);
        let Some(sc) = scores else { continue };
        record(&mut best, first, at, chunk.len(), lse - ln_tries, &sc, log_w, log_l);
        at += chunk.len();
    }
    best
}

/// A frame's walk step of the block, after the pull of bounded errors
/// (`Model::pull_errors`): guided when the job has a guide (`guide`),
/// else the plain walk. Returns its log proposal ratio.
#[inline(always)]
fn walk<T: Real, K: Kinematics<T>, const S: usize>(m: &Model<'_, T, K>, job: &Job<'_, T>, st: Stream, index: usize, b: &mut Block<T, S>) -> V<T> {
    m.pull_errors(&job.steps, b);
    #[cfg(feature = "guide")]
    if let Some(g) = job.guide {
        return m.draw_guided(g, &job.chart, st, index, b);
    }
    m.draw_walk(&job.chart, &job.steps, st, index, b);
    splat(T::zero())
}

/// Candidate 0 of a slot, in place in `b` (the slot's state): the state
/// itself (`Initial`), the state moved by the frame's walk and, with
/// camera-reading noise, given fresh noise (`Frame`; `walked`, if given,
/// receives the state after the walk and before the noise, which the later
/// tries share, and the walk's log ratio), or jittered (`Jitter`). Returns
/// its log proposal ratio.
#[cfg_attr(simd_lanes, inline(always))]
#[cfg_attr(not(simd_lanes), inline(never))]
fn first_candidate<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    job: &Job<'_, T>,
    noise: bool,
    index: usize,
    b: &mut Block<T, S>,
    walked: Option<(&mut Block<T, S>, &mut V<T>)>,
) -> V<T> {
    let st = job.stream.fork(0);
    match job.proposal {
        Proposal::Initial => {}
        Proposal::Frame(_) => {
            let ratio = walk(m, job, st, index, b);
            if let Some((w, r)) = walked {
                *w = *b;
                *r = ratio;
            }
            // A guide draws the noise too.
            if noise && !job.guided() {
                return ratio + m.draw_noise(&job.noise, st.fork(1), index, b);
            }
            return ratio;
        }
        Proposal::Jitter(_) => m.draw_walk(&job.chart, &job.steps, st, index, b),
    }
    splat(T::zero())
}

/// Writes a block's log-likelihoods (`ll`, per lane) for the `len`
/// particles at `at` of the range starting at particle `first`, and keeps
/// the best weight so far.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn record<T: Real>(best: &mut Option<Best<T>>, first: usize, at: usize, len: usize, ll: V<T>, sc: &Scores<T>, log_w: &[T], log_l: &mut [T]) {
    for l in 0..len.min(L) {
        let i = at + l;
        let (Some(out), Some(w)) = (log_l.get_mut(i), log_w.get(i)) else { continue };
        *out = ll.at(l);
        let lw = *w + *out;
        if best.is_none_or(|b| lw > b.log_weight) {
            *best = Some(Best { index: first + i, log_weight: lw, points: sc.points[l], edges: sc.edges[l], keypoints: sc.keypoints[l] });
        }
    }
}

/// [`weigh_range`]'s arguments, as a [`Pass`].
struct WeighRange<'a, 'm, T: Real, K, const S: usize> {
    m: &'a Model<'m, T, K>,
    d: &'a FrameData<T>,
    job: &'a Job<'a, T>,
    first: usize,
    states: &'a mut [Particle<T, S>],
    log_w: &'a [T],
    log_l: &'a mut [T],
}

impl<T: Real, K: Kinematics<T>, const S: usize> Pass for WeighRange<'_, '_, T, K, S> {
    type Out = Option<Best<T>>;
    #[inline(always)]
    fn run(self) -> Self::Out {
        weigh_range(self.m, self.d, self.job, self.first, self.states, self.log_w, self.log_l)
    }
}

/// [`weigh_range`] compiled for AVX2 where the processor has it
/// ([`fastest`]).
#[inline]
fn weigh_range_fastest<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    d: &FrameData<T>,
    job: &Job<'_, T>,
    first: usize,
    states: &mut [Particle<T, S>],
    log_w: &[T],
    log_l: &mut [T],
) -> Option<Best<T>> {
    fastest(WeighRange { m, d, job, first, states, log_w, log_l })
}

/// Weighs the particles `states` (see [`weigh_range`]) on `threads`
/// threads (std builds; one otherwise); returns the particle with the
/// highest weight `log_w + log_l`.
pub(super) fn weigh<T: Real, K: Kinematics<T> + Sync, const S: usize>(
    m: &Model<'_, T, K>,
    d: &FrameData<T>,
    job: &Job<'_, T>,
    threads: usize,
    states: &mut [Particle<T, S>],
    log_w: &[T],
    log_l: &mut [T],
) -> Option<Best<T>> {
    // Contiguous ranges of whole blocks; the best of the ranges' bests.
    let bests = super::threads::each_mut(threads, (states, log_l), L, |first, (s, ll)| {
        let w = log_w.get(first..).unwrap_or(&[]);
        weigh_range_fastest(m, d, job, first, s, w, ll)
    });
    bests.into_iter().flatten().reduce(|best, b| b.or(Some(best)))
}

/// The motion step alone, for a frame with nothing to weigh by: every
/// particle walks (scaled by `walk`, see [`Proposal::Frame`]; at the
/// frame's `FK_{n_b}`, with its readings' motion) and draws its
/// camera-reading noise from the prior.
pub(super) fn predict<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    data: &FrameData<T>,
    walk: T,
    stream: Stream,
    states: &mut [Particle<T, S>],
) {
    let prior = m.noise_prior();
    let mut at = 0;
    let len = m.layout.state_len();
    let chart = &Rigid::of(&data.fk_nb);
    let steps = m.error_steps(walk, Some(data));
    for chunk in states.chunks_mut(L) {
        let mut b = Block::load_n(chunk, len);
        m.pull_errors(&steps, &mut b);
        m.draw_walk(chart, &steps, stream, at, &mut b);
        if m.has_camera_noise() {
            let _ = m.draw_noise(&prior, stream.fork(1), at, &mut b);
        }
        b.store_n(chunk, len);
        at += chunk.len();
    }
}
