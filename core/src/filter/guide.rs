//! The guided walk: a proposal for a frame's random walk that already
//! leans towards what the frame shows, with exact importance weights.
//!
//! The bootstrap filter proposes from the motion model
//! (eq:pf_joint_motion_model, eq:lumped_error_prediction) and weighs by the
//! likelihood. The image pins the tool down far more tightly than the walk
//! spreads it, so most proposals land where the likelihood is small and a
//! frame needs several update stages (progressive correction) to keep
//! enough effective particles: 3 full evaluations of every particle per
//! frame on the stationary samples, 4 with the camera on the ECM.
//!
//! Here a pilot linearises the frame once, at one reference particle (the
//! best one; its camera-reading noise at the frame's fitted mean): the
//! images of the paired model points and keypoints and their derivatives
//! along each state direction (finite differences in the walk's own chart,
//! `1 + dim` states in a few blocks), so that near the reference the
//! log-likelihood is `ll(x) ~ ll0 + g^T x - x^T H x / 2` with
//! `H = 2 sum_p w_p J_p^T J_p` (Gauss-Newton) and `g = -2 sum_p w_p J_p^T r_p`
//! (`w_p` the pair's weight: `point_gamma` for a point; for a detector
//! keypoint `rho / (2 sigma^2)`, `rho` the probability at the reference
//! that the detection is right under the detector model's mixture, the
//! EM linearisation of a mixture, so that a detection the model takes for
//! wrong does not pull the proposal). The walk step `z` of a particle whose state
//! sits at `delta` from the reference (in the chart) is then drawn from the
//! product of its prior `N(0, Q)` and that quadratic:
//!
//! `z ~ N(mu, P)`, `P = (Q^-1 + H)^-1`, `mu = P (g - H delta)`,
//!
//! the optimal proposal of a linear-Gaussian model (Doucet, Godsill and
//! Andrieu 2000), one Cholesky factor per frame shared by every particle.
//! The particle's weight is multiplied by `N(z; 0, Q) / N(z; mu, P)`
//! besides the likelihood, so the filter's target is unchanged: only where
//! the particles are drawn moves. Edges (their cost is not quadratic) and
//! anything the linearisation misses are still weighed exactly, and the
//! update stages still follow when the weights need them.
//!
//! No guide (the plain walk) when the frame pairs fewer than
//! [`MIN_PAIRS`] features at the reference, when the state has more than
//! [`GUIDE_DIM`] dimensions, when a walk deviation is zero, or when the
//! factorisation fails.

use super::config::{GUIDE_DIM, SMALL_DIM};
use super::frame::{FrameData, Model};
use super::kernel::{pixels_in, DetectorTerms, Features, PixelOf};
use super::lanes::{quat_mul, quat_rotate, splat, Block, Rigid, L, V};
use super::motion::{normal_pairs, ErrorSteps, NoiseProposal};
use super::observation::insertion_sort;
use super::storage::Particle;
use crate::fastmath::LaneMath;
use crate::filter::KeypointCombination;
use crate::kinematics::Kinematics;
use crate::rng::Stream;
use crate::Real;

/// Most feature pairs the pilot linearises.
const MAX_GUIDE_PAIRS: usize = 16;
/// Fewest pairs for a guide (each gives two residuals).
pub const MIN_PAIRS: usize = 3;
/// The share of particles drawn from the plain walk (defensive importance
/// sampling, Hesterberg 1995): their proposal is the mixture of the prior
/// and the guide, so no particle's weight exceeds `1 / DEFENSIVE` times the
/// likelihood, and a frame the linearisation gets wrong (a reference in a
/// wrong mode, while the filter converges) still has particles where the
/// plain walk would put them.
const DEFENSIVE: f64 = 0.25;
/// Least posterior probability of being right (the detector model) for a
/// keypoint to enter the pilot.
const MIN_RESPONSIBILITY: f64 = 0.05;
/// A pilot's step along each direction, in walk deviations.
const PILOT_STEP: f64 = 0.1;

/// One frame's guided-walk proposal (see the module's notes), over
/// `u = (z, n)`: the walk step of the state and the camera-reading noise.
#[derive(Debug, Clone, Copy)]
pub(super) struct Guide<T> {
    /// State dimensions: 6 for the Lumped Error, then the tracked errors.
    dim: usize,
    /// `dim` plus the camera-reading noises.
    joint: usize,
    /// The reference particle (the chart's origin).
    q: [V<T>; 4],
    t: [V<T>; 3],
    e: [T; GUIDE_DIM],
    /// The proposal's mean for a particle at the reference.
    mean: [T; GUIDE_DIM],
    /// `A^-1 H` (its state columns), row-major: the mean's pull on a
    /// particle's offset from the reference.
    gain: [[T; GUIDE_DIM]; GUIDE_DIM],
    /// Two triangles in one matrix (on the device the guide is on the
    /// stack): on and below the diagonal `L`, `L L^T = A`, for the
    /// proposal's density at a draw; above it `L^-T`, a square root of
    /// `A^-1` (upper triangular), whose diagonal is [`Self::root_diag`].
    tri: [[T; GUIDE_DIM]; GUIDE_DIM],
    /// The diagonal of `L^-T`.
    root_diag: [T; GUIDE_DIM],
    /// The prior's precisions, `1 / Q_jj` then `1 / sd_j^2`.
    u_inv: [T; GUIDE_DIM],
    /// The prior's deviations, `sqrt(1 / u_inv)`: the plain walk's scale
    /// for the defensive share (once per frame, not per block: on the
    /// device a scalar square root is a libm call).
    prior_sd: [T; GUIDE_DIM],
    /// `ln prior(u) - ln N(u; mu, A^-1)` less its quadratic terms:
    /// `-sum ln var_j / 2 - sum ln L_jj`.
    constant: T,
}

/// A feature the reference pairs with a detection.
#[derive(Debug, Clone, Copy)]
struct Pair<T> {
    camera: usize,
    which: PixelOf,
    detection: [T; 2],
    weight: T,
}

/// The walk's variances `Q` (Lumped Error at frame n_b, then the tracked
/// errors), as [`Model::draw_walk`] draws them for a frame.
fn walk_variances<T: Real, K: Kinematics<T>>(m: &Model<'_, T, K>, steps: &ErrorSteps<T>) -> Option<heapless::Vec<T, GUIDE_DIM>> {
    let scale = steps.scale();
    let mut q = heapless::Vec::new();
    // The hidden joints' motion adds to the translation's variances.
    let [x, y, z] = *steps.lumped_extra();
    let zero = T::zero();
    for (sd, more) in m.config.lumped_walk_std.iter().zip([zero, zero, zero, x, y, z]) {
        q.push(*sd * scale * *sd * scale + more).ok()?;
    }
    for sd in steps.steps() {
        q.push(*sd * *sd).ok()?;
    }
    q.iter().all(|v| *v > T::zero() && v.is_finite()).then_some(q)
}

/// Replaces the leading `n x n` block of `a` (its lower triangle read) by
/// its lower Cholesky factor, zeros above the diagonal; `None` if it is not
/// positive definite. In place, column by column: each entry is read
/// before it is written, so no second matrix (on the device the pilot's
/// matrices are most of its stack, see docs/firmware.md).
fn cholesky_in_place<T: Real>(a: &mut [[T; GUIDE_DIM]; GUIDE_DIM], n: usize) -> Option<()> {
    let n = n.min(GUIDE_DIM);
    for j in 0..n {
        let mut s = a[j][j];
        for k in 0..j {
            s -= a[j][k] * a[j][k];
        }
        if !(s > T::zero()) {
            return None;
        }
        a[j][j] = s.sqrt();
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / a[j][j];
            a[j][i] = T::zero();
        }
    }
    Some(())
}

/// `(L L^T)^-1 x` for the factor of [`cholesky_in_place`] (first `n`
/// entries; reads `low` on and below the diagonal only).
fn solve<T: Real>(low: &[[T; GUIDE_DIM]; GUIDE_DIM], n: usize, x: &[T; GUIDE_DIM]) -> [T; GUIDE_DIM] {
    let n = n.min(GUIDE_DIM);
    let mut y = [T::zero(); GUIDE_DIM];
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= low[i][k] * y[k];
        }
        y[i] = s / low[i][i];
    }
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= low[k][i] * y[k];
        }
        y[i] = s / low[i][i];
    }
    y
}

impl<T: Real> Guide<T> {
    /// Every entry zero: the slot a pilot fills.
    fn zeroed() -> Self {
        let (z, m) = ([T::zero(); GUIDE_DIM], [[T::zero(); GUIDE_DIM]; GUIDE_DIM]);
        Guide { dim: 0, joint: 0, q: [splat(T::zero()); 4], t: [splat(T::zero()); 3], e: z, mean: z, gain: m, tri: m, root_diag: z, u_inv: z, prior_sd: z, constant: T::zero() }
    }
}

impl<T: Real, K: Kinematics<T>> Model<'_, T, K> {
    /// The frame's guide, linearised at `reference` (see the module's
    /// notes), into `out`; `None` there where the plain walk is used.
    /// Built in place: the guide's matrices are filled where the caller
    /// keeps them, not built and copied (on the device the pilot's stack
    /// frame is among the step's deepest, docs/firmware.md).
    pub(super) fn guide<const S: usize>(
        &self,
        d: &FrameData<T>,
        reference: &Particle<T, S>,
        noise: &NoiseProposal<T>,
        chart: &Rigid<T>,
        steps: &ErrorSteps<T>,
        out: &mut Option<Guide<T>>,
    ) {
        let g = out.insert(Guide::zeroed());
        if self.pilot(d, reference, noise, chart, steps, g).is_none() {
            *out = None;
        }
    }

    /// [`Self::guide`]'s work, filling `g`; `None` where the plain walk
    /// is used (`g` then partly written).
    fn pilot<const S: usize>(
        &self,
        d: &FrameData<T>,
        reference: &Particle<T, S>,
        noise: &NoiseProposal<T>,
        chart: &Rigid<T>,
        steps: &ErrorSteps<T>,
        g: &mut Guide<T>,
    ) -> Option<()> {
        let q = walk_variances(self, steps)?;
        let dim = q.len();
        let tracked = dim.saturating_sub(6);
        // Every lane the reference, its camera-reading noise at the fitted mean.
        let one = Block::load(core::slice::from_ref(reference));
        let mut base = one;
        base.count = L;
        base.q = one.q.map(|x| splat(x.at(0)));
        base.t = one.t.map(|x| splat(x.at(0)));
        base.e = one.e.map(|x| splat(x.at(0)));
        // Where the frame's pull of bounded errors (`pull_errors`) takes
        // the reference, as it takes every particle before its step.
        self.pull_errors(steps, &mut base);
        for (e, mean) in self.layout.noise_mut(&mut base.e).iter_mut().zip(noise.mean()) {
            *e = splat(*mean);
        }
        // The directions: the walk's (h_k a tenth of its deviation), then
        // each camera reading's noise (a tenth of its prior deviation),
        // which the frame's noise hides and the pilot integrates out below.
        // (Every index below is kept under GUIDE_DIM where the compiler
        // sees it: the firmware links only without panic paths.)
        let mut hv: heapless::Vec<T, GUIDE_DIM> = crate::bounded::collect(q.iter().map(|v| v.sqrt() * T::of(PILOT_STEP)));
        let noise_sd = self.config.camera_joint_noise_std.get(..self.layout.noise_count).unwrap_or(&[]);
        if noise_sd.iter().any(|sd| !(*sd > T::zero())) {
            return None;
        }
        for sd in noise_sd {
            hv.push(*sd * T::of(PILOT_STEP)).ok()?;
        }
        let joint = hv.len().min(GUIDE_DIM);
        let dim = dim.min(joint);
        let h: [T; GUIDE_DIM] = core::array::from_fn(|i| hv.get(i).copied().unwrap_or_else(T::one));
        // Pixels of every state: 0 the reference, 1 + k a step h_k along k.
        let states = 1 + joint;
        let mut scratch = Features::new();
        let mut pairs: heapless::Vec<Pair<T>, MAX_GUIDE_PAIRS> = heapless::Vec::new();
        let mut pixels = [[[T::zero(); 2]; GUIDE_DIM + 1]; MAX_GUIDE_PAIRS];
        let mut seen = [true; MAX_GUIDE_PAIRS];
        let mut first = 0;
        while first < states {
            let mut b = base;
            let mut xi = [splat(T::zero()); 6];
            for l in 0..L {
                let k = (first + l).wrapping_sub(1);
                if k < 6 {
                    xi[k].0[l] = h[k];
                } else if k < joint {
                    // Tracked errors, then the noise (`Layout`'s order).
                    if let Some(e) = b.e.get_mut(k - 6) {
                        e.0[l] += h[k];
                    }
                }
            }
            Self::step_lumped(chart, &xi, &mut b);
            if first == 0 {
                self.pair_up(d, &b, &mut scratch, &mut pairs);
                if pairs.len() < MIN_PAIRS {
                    return None;
                }
            }
            pixels_in(self, d, &b, &mut scratch, |camera, which, u, v, ok| {
                let Some(p) = pairs.iter().position(|p| p.camera == camera && p.which == which) else { return };
                let (Some(row), Some(seen)) = (pixels.get_mut(p), seen.get_mut(p)) else { return };
                for l in 0..L.min(states - first) {
                    if let Some(px) = row.get_mut(first + l) {
                        *px = [u.at(l), v.at(l)];
                    }
                    *seen &= ok.get(l);
                }
            });
            first += L;
        }
        // Gauss-Newton over state and noise: H = 2 sum w J^T J, g = -2 sum w J^T r.
        let mut hj = [[T::zero(); GUIDE_DIM]; GUIDE_DIM];
        let mut gj = [T::zero(); GUIDE_DIM];
        let mut used = 0;
        for ((p, px), ok) in pairs.iter().zip(&pixels).zip(&seen) {
            if !*ok {
                continue;
            }
            used += 1;
            for axis in 0..2 {
                let r = px[0][axis] - p.detection[axis];
                let mut jac = [T::zero(); GUIDE_DIM];
                for k in 0..joint {
                    jac[k] = (px[1 + k][axis] - px[0][axis]) / h[k];
                }
                let w2 = p.weight + p.weight;
                for i in 0..joint {
                    gj[i] -= w2 * jac[i] * r;
                    for j in 0..joint {
                        hj[i][j] += w2 * jac[i] * jac[j];
                    }
                }
            }
        }
        if used < MIN_PAIRS {
            return None;
        }
        // The prior of u = (z, n): the walk N(0, Q) and the noise
        // N(0, diag(sd^2)). A = prior precision + H = L L^T (Cholesky).
        let mut var = [T::zero(); GUIDE_DIM];
        for (v, x) in var.iter_mut().zip(q.iter().copied().chain(noise_sd.iter().map(|sd| *sd * *sd))) {
            *v = x;
        }
        // A in the guide's `tri`, factored there.
        g.tri = hj;
        for i in 0..joint {
            g.u_inv[i] = T::one() / var[i];
            g.prior_sd[i] = (T::one() / g.u_inv[i]).sqrt();
            g.tri[i][i] += g.u_inv[i];
        }
        cholesky_in_place(&mut g.tri, joint)?;
        let low = &g.tri;
        let mut constant = T::zero();
        for j in 0..joint {
            constant -= low[j][j].ln() + var[j].ln() * T::of(0.5);
        }
        // A particle's zero step sits at v = (delta, -n0) from the pilot's
        // point: mu = A^-1 (g - H v) = A^-1 (g + H_n n0) - (A^-1 H)_x delta.
        let mut rhs = gj;
        for i in 0..joint {
            for (h_in, n0) in hj[i].iter().skip(dim).take(joint - dim).zip(noise.mean()) {
                rhs[i] += *h_in * *n0;
            }
        }
        g.mean = solve(low, joint, &rhs);
        for j in 0..dim {
            let col = solve(low, joint, &core::array::from_fn(|i| hj[i][j]));
            for i in 0..joint {
                g.gain[i][j] = col[i];
            }
        }
        // root = L^-T: column j solves L^T x = e_j; above the diagonal of
        // `tri` (whose lower triangle is L), its diagonal in `root_diag`.
        let (tri, root_diag) = (&mut g.tri, &mut g.root_diag);
        // (Exclusive ranges: with `..=j` the compiler lost the bound.)
        for j in 0..joint.min(GUIDE_DIM) {
            for i in (0..j + 1).rev() {
                let mut s = if i == j { T::one() } else { T::zero() };
                for k in i + 1..j + 1 {
                    let root_kj = if k == j { root_diag[j] } else { tri[k][j] };
                    s -= tri[k][i] * root_kj;
                }
                let x = s / tri[i][i];
                if i == j {
                    root_diag[j] = x;
                } else {
                    tri[i][j] = x;
                }
            }
        }
        let finite = |m: &[[T; GUIDE_DIM]; GUIDE_DIM]| m.iter().all(|r| r.iter().all(|x| x.is_finite()));
        if !(finite(&g.gain) && finite(&g.tri) && g.root_diag.iter().all(|x| x.is_finite()) && g.mean.iter().all(|x| x.is_finite()) && constant.is_finite()) {
            return None;
        }
        for (o, x) in g.e.iter_mut().zip(base.e.iter()).take(tracked) {
            *o = x.at(0);
        }
        (g.dim, g.joint, g.q, g.t, g.constant) = (dim, joint, base.q, base.t, constant);
        Some(())
    }

    /// The reference's pairs (lane 0 of `b`): each model point with its
    /// nearest detection under the gate, one to one, cheapest first (as
    /// the filter's greedy association); each keypoint under the detector
    /// model with its probability of being right at the reference (at
    /// least [`MIN_RESPONSIBILITY`]).
    fn pair_up<const S: usize>(&self, d: &FrameData<T>, b: &Block<T, S>, scratch: &mut Features<T>, pairs: &mut heapless::Vec<Pair<T>, MAX_GUIDE_PAIRS>) {
        let c = self.config;
        // (cost, camera, model point, detection)
        let mut cands: heapless::Vec<(T, usize, usize, usize), 64> = heapless::Vec::new();
        let detector = c.keypoint_combination == KeypointCombination::Detector;
        pixels_in(self, d, b, scratch, |camera, which, u, v, ok| {
            if !ok.get(0) {
                return;
            }
            let (u, v) = (u.at(0), v.at(0));
            match which {
                PixelOf::Point(i) => {
                    let mut best: Option<(T, usize)> = None;
                    for (n, det) in d.points.get(camera).map_or(&[][..], |l| l).iter().enumerate() {
                        let cost = ((det[0] - u) * (det[0] - u) + (det[1] - v) * (det[1] - v)) * c.point_gamma;
                        if cost <= c.point_max_cost && best.is_none_or(|(b, _)| cost < b) {
                            best = Some((cost, n));
                        }
                    }
                    if let Some((cost, n)) = best {
                        let _ = cands.push((cost, camera, i, n));
                    }
                }
                PixelOf::Keypoint(n) if detector => {
                    let Some(&(_, uv, conf)) = d.keypoints.get(camera).and_then(|l| l.get(n)) else { return };
                    let Some(k) = self.scene.rig.cameras().get(camera).map(|cam| &cam.intrinsics) else { return };
                    // The detector model's mixture (`kernel::detector_keypoints`):
                    // the pair's Gauss-Newton weight is its Gaussian's,
                    // times the posterior probability at the reference that
                    // the detection is right (an EM-style linearisation of
                    // the mixture), so a likely wrong detection hardly pulls.
                    let t = DetectorTerms::of(k, self.config.keypoint_std, conf);
                    let r2 = (uv[0] - u) * (uv[0] - u) + (uv[1] - v) * (uv[1] - v);
                    let right = t.right - r2 * (t.inv_var * T::of(0.5));
                    let responsibility = T::one() / (T::one() + (t.wrong - right).exp());
                    if responsibility > T::of(MIN_RESPONSIBILITY) {
                        let weight = responsibility * (t.inv_var * T::of(0.5));
                        let _ = pairs.push(Pair { camera, which, detection: uv, weight });
                    }
                }
                PixelOf::Keypoint(_) => {}
            }
        });
        // Greedy one-to-one over the points' candidates, cheapest first.
        insertion_sort(cands.as_mut_slice(), |a, b| a.0 < b.0);
        for (k, &(_, camera, i, n)) in cands.iter().enumerate() {
            let taken = cands.iter().take(k).any(|&(_, c2, i2, n2)| c2 == camera && (i2 == i || n2 == n));
            if taken {
                continue;
            }
            let Some(det) = d.points.get(camera).and_then(|l| l.get(n)) else { continue };
            let _ = pairs.push(Pair { camera, which: PixelOf::Point(i), detection: *det, weight: c.point_gamma });
        }
    }

    /// A guided walk step for particles `first..` (see the module's
    /// notes): the block moves as [`Model::draw_walk`] moves it, by a step
    /// drawn from the guide; returns `ln N(z; 0, Q) - ln N(z; mu, P)`, which
    /// the caller adds to the candidates' log-likelihood.
    ///
    /// Its per-block arrays are sized for the guide's dimension, as the
    /// regularisation's are for its state (`SMALL_DIM`).
    #[inline(always)]
    pub(super) fn draw_guided<const S: usize>(&self, g: &Guide<T>, chart: &Rigid<T>, st: Stream, first: usize, b: &mut Block<T, S>) -> V<T> {
        if g.joint <= SMALL_DIM {
            self.draw_guided_in::<S, SMALL_DIM>(g, chart, st, first, b)
        } else {
            self.draw_guided_in::<S, GUIDE_DIM>(g, chart, st, first, b)
        }
    }

    /// [`Self::draw_guided`] with arrays of `D` entries (`D >= 6`).
    #[inline(always)]
    fn draw_guided_in<const S: usize, const D: usize>(&self, g: &Guide<T>, chart: &Rigid<T>, st: Stream, first: usize, b: &mut Block<T, S>) -> V<T> {
        let joint = g.joint.min(D).min(GUIDE_DIM);
        let dim = g.dim.min(joint);
        let zero = splat(T::zero());
        // The particle's offset from the reference in the walk's chart:
        // M [exp(w) | v] M^-1 = T_ref^-1 T (to first order in w).
        let conj = [g.q[0], -g.q[1], -g.q[2], -g.q[3]];
        let rel = quat_mul(&conj, &b.q);
        let sign = V::select(rel[0].lt(zero), splat(-T::one()), splat(T::one()));
        let two = sign * T::of(2.0);
        let w_rel = [rel[1] * two, rel[2] * two, rel[3] * two];
        let dt = [b.t[0] - g.t[0], b.t[1] - g.t[1], b.t[2] - g.t[2]];
        let t_rel = quat_rotate(&conj, &dt);
        let tm = [splat(chart.t[0]), splat(chart.t[1]), splat(chart.t[2])];
        let turned = quat_rotate(&rel, &tm);
        let r = &chart.r;
        let mut delta = [zero; D];
        for i in 0..3 {
            // R_M^T x: column i of R_M.
            delta[i] = w_rel[0] * r[i] + w_rel[1] * r[3 + i] + w_rel[2] * r[6 + i];
            let v = [turned[0] + t_rel[0] - tm[0], turned[1] + t_rel[1] - tm[1], turned[2] + t_rel[2] - tm[2]];
            delta[3 + i] = v[0] * r[i] + v[1] * r[3 + i] + v[2] * r[6 + i];
        }
        for ((o, e), r) in delta.iter_mut().take(dim).skip(6).zip(b.e.iter()).zip(g.e.iter()) {
            *o = *e - *r;
        }
        // eps ~ N(0, I), numbered as the plain walk and the noise draw
        // number their normals.
        let mut eps = [zero; D];
        for k in 0..3 {
            (eps[2 * k], eps[2 * k + 1]) = normal_pairs::<T>(st, first, k as u64);
        }
        let mut j = 6;
        while j < dim {
            let (a, c) = normal_pairs::<T>(st, first, 3 + ((j - 6) / 2) as u64);
            eps[j] = a;
            if j + 1 < dim {
                eps[j + 1] = c;
            }
            j += 2;
        }
        let mut j = dim;
        while j < joint {
            let (a, c) = normal_pairs::<T>(st.fork(1), first, ((j - dim) / 2) as u64);
            eps[j] = a;
            if j + 1 < joint {
                eps[j + 1] = c;
            }
            j += 2;
        }
        // The defensive mixture: a lane draws from the prior (the plain
        // walk and the noise's prior) with probability DEFENSIVE, else
        // u = mu - gain delta + L^-T eps from the guide.
        let mut plain = splat(T::zero());
        for l in 0..L {
            plain.0[l] = st.fork(3).unit(first + l, 0);
        }
        let plain = plain.lt(splat(T::of(DEFENSIVE)));
        let mut z = [zero; D];
        let mut mu = [zero; D];
        let mut prior = zero;
        for i in 0..joint {
            let mut m = splat(g.mean[i]);
            for k in 0..dim {
                m -= delta[k] * g.gain[i][k];
            }
            // (L^-T's diagonal, then the rest of row i above it.)
            let mut zi = m;
            zi += eps[i] * g.root_diag[i];
            for k in i + 1..joint {
                zi += eps[k] * g.tri[i][k];
            }
            mu[i] = m;
            z[i] = V::select(plain, eps[i] * g.prior_sd[i], zi);
            prior += z[i] * z[i] * g.u_inv[i];
        }
        // ln q(u) / p(u) of the guide, `d = -|L^T (u - mu)|^2 / 2 + u^T
        // diag(1 / var) u / 2 - constant`; then the weight's ratio is
        // p / (a p + (1 - a) q) = 1 / (a + (1 - a) e^d).
        let mut fit = zero;
        for i in 0..joint {
            let mut w = zero;
            for k in i..joint {
                w += (z[k] - mu[k]) * g.tri[k][i];
            }
            fit += w * w;
        }
        let d = (prior - fit) * T::of(0.5) - g.constant;
        let (ln_a, ln_b) = (splat(T::of(DEFENSIVE).ln()), d + T::of(1.0 - DEFENSIVE).ln());
        let (hi, lo) = (ln_a.max(ln_b), ln_a.min(ln_b));
        let log_ratio = -(hi + ((lo - hi).exp() + T::one()).ln());
        let xi = [z[0], z[1], z[2], z[3], z[4], z[5]];
        Self::step_lumped(chart, &xi, b);
        for (e, step) in b.e.iter_mut().zip(z.iter().take(dim).skip(6)) {
            *e += *step;
        }
        for (e, n) in self.layout.noise_mut(&mut b.e).iter_mut().zip(z.iter().take(joint).skip(dim)) {
            *e = *n;
        }
        log_ratio
    }
}
