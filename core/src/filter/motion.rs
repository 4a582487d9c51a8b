//! The motion model on a block of particles: the initial distribution and
//! the per-frame random walk (eq:pf_joint_motion_model,
//! eq:lumped_error_prediction), plus the white noise of a camera arm's
//! readings. Every draw comes from a counter-based [`Stream`] at the
//! particle's index, so a particle's proposal does not depend on which
//! block or thread computes it.
//!
//! ## Camera-reading noise
//! With the camera on an arm and `camera_joint_noise_std` set, the camera
//! readings carry white noise (eq:simulated_joint_noise_2): their error is
//! `e = bias + n_t` with `n_t` fresh every frame. A random walk cannot follow
//! a quantity that jumps every frame, so a particle keeps the slowly moving
//! part (Lumped Error, joint errors) apart from its current `n_t`, which is
//! drawn afresh each frame from `N(0, diag(camera_joint_noise_std^2))`.
//! Under All Unknowns `n_t` adds to the tracked camera-joint errors. In the
//! Lumped Error modes it enters through the camera arm
//! (eq:explicit_endoscope_lumped_error): the calibrated camera pose at
//! readings q~ with noise n is `C(q~ + n) = C(q~) G(q~, n)` with
//! `G = (T^{c_b}_{b-})^-1 FK_c(q~) FK_c(q~ + n)^-1 T^{c_b}_{b-}`, so the
//! Lumped Error of the frame is `T_L = G(q~_t, n_t) T_slow` (`estimate`
//! reports that one). The likelihood evaluates `C(q~ + n) T_slow` directly.
//!
//! ## Errors that move with their joint
//! The paper walks each tracked joint error by the same deviation every
//! frame (eq:pf_joint_motion_model). But the errors it models change with
//! the joint's motion, not with time: cable stretch adds a fixed fraction of
//! the angle (eq:simulated_joint_noise_1, 0.02-0.05 in the paper's
//! simulation), backlash flips when the joint reverses. A walk tuned for
//! slow motion lags fast motion: on joint paths recorded on a real dVRK
//! (`psm_fast_wrist_seed4`, the wrist moving up to 0.08 rad a frame) the
//! wrist-pitch error drifted by 55 mrad over the run and the estimate
//! trailed it by 15-20 mrad, a 1.1 mm depth error. So each tracked tool
//! error's step has deviation `sqrt(s_j^2 + (kappa dq_j)^2)`: `s_j` the
//! walk (`joint_walk_std`), `dq_j` how far the reading moved since the last
//! frame, `kappa = Config::joint_motion_walk` (default 0.05, the paper's
//! largest stretch coefficient; 0 is the paper's walk). A still joint walks
//! as before. Measured, over seeds 0-9 of the samples (docs/filter.md): the
//! fast-wrist position error 0.79 / 1.21 mm (median / worst) -> 0.55 /
//! 0.91 mm, the other scenes within their seeds' spread.
//!
//! Tried first and not kept: a stretch per joint as a tracked state,
//! predicting `e_j += k_j dq_j`. With the slope known it halves that error
//! again (0.30 mm median), but tracked it is barely learned in 140 frames
//! (the wrist's errors are weakly seen) while its spread moves weakly seen
//! errors in a persistent direction: the stationary scenes' worst-seed
//! orientation grew from 0.47-0.57 deg to 0.65-0.84 deg.
//!
//! The hidden joints' errors (joints before n_b) move with their joints
//! too, and the Lumped Error absorbs them (Claim 1), so with
//! `Config::lumped_motion_walk` (`kappa_L`) set, the Lumped Error's
//! translation walks further in a frame in which they moved: each hidden
//! joint's error is taken to step by `kappa_L dq_j`, moved to frame n_b
//! through the chain (its lever arm at the tool; `Model::lumped_motion`).
//! Beyond the paper, and off by default (0): measured on the sample
//! sequences (docs/results.md), a halved walk's loss on the stationary
//! stereo scenes is a depth bias that lags the hidden joints' cable
//! stretch, which 0.15 removes (psm_stationary_hard_seed3 0.25 -> 0.14 mm
//! median at the header's walk), but the Baxter scene (six hidden joints
//! with long lever arms, errors from backlash, which does not move with
//! the motion) loses orientation with it. Its rotation part is left out:
//! it cost orientation on the scenes with the camera on an arm and was not
//! needed for the gain in position. A camera arm's readings are not
//! included: their errors in the paper's model (a bias and white noise,
//! eq:simulated_joint_noise_2) do not grow with the motion.
//!
//! ## Errors that stay bounded
//! A random walk's spread grows without bound (as the square root of the
//! frames), while backlash, an encoder's offset or a bias stay within a
//! range. An error that the images barely see then drifts as far as the
//! walk lets it: on the Baxter scene the hand roll's tracked error wanders
//! to -9..-18 mrad over frames 100-139 against a true -3 mrad, and the
//! Lumped Error turns the hand to make up for it. With
//! `Config::joint_error_spread` set, each tracked tool error is pulled
//! towards zero before the frame's walk (`e <- rho e + z`, `rho = sqrt(1 -
//! q / s^2)`, `q` the step's variance, `s` the spread times the error's
//! initial halfwidth), whose spread settles at `s`: an AR(1) walk, the
//! paper's with no pull. It is a choice about the robot, not a default:
//! errors that grow with the motion (cable stretch) past the halfwidth
//! are held back by it (docs/filter.md).
//!
//! ## Where the noise is applied
//! The state is the paper's left Lumped Error T_L at the base
//! (eq:final_estimation_equation), and so is its initial spread (a
//! calibration error turns the whole robot about its base). Its random walk,
//! though, is drawn at frame n_b (the right placement, eq:right_handed_lumped_error):
//! `T_L <- T_L M exp(xi) M^-1` with `M = FK_{n_b}(q~)` of the frame and
//! `xi ~ N(0, diag(std^2))`. The two charts describe the same transform;
//! they differ in what a random step does. At the base a rotation step of
//! 0.003 rad swings the tool, 0.1 m away, by 0.3 mm, so a particle can only
//! turn the tool by drawing a matching translation too, and orientation
//! diffuses slowly along a narrow ridge of the likelihood. At frame n_b,
//! next to the tool, rotation and translation steps act independently in
//! the image. Under All Unknowns n_b = 0 and the charts coincide.

use super::config::{noise_fit_rounds, MAX_READINGS, MAX_TRACKED};
use super::frame::{FrameData, Model};
use super::kernel::{evaluate_in, Features};
use super::lanes::{fastest, quat_mul, quat_rotate, splat, Block, Pass, Points, Rigid, L, V};
use crate::fastmath::LaneMath;
use super::storage::Particle;
use crate::kinematics::Kinematics;
use crate::rng::Stream;
use crate::Real;

/// The tracked errors' walk for one pass ([`Model::error_steps`]): the same
/// for every particle, so computed once per pass instead of once per block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ErrorSteps<T> {
    /// The walk's scale (1 for a frame; `Config::stage_jitter` between
    /// update stages; see [`Model::draw_walk`]).
    scale: T,
    /// Each tracked error's step deviation at that scale (tool, then camera
    /// arm); the first `len` are used.
    step: [T; MAX_TRACKED],
    len: usize,
    /// Each tool error's pull towards zero under
    /// `Config::joint_error_spread` (see the module's notes): `rho = sqrt(1 -
    /// q / s^2)`, `q` the step's variance, `s` the spread times the error's
    /// `joint_init_halfwidth`; 1 where there is none.
    rho: [T; MAX_TRACKED],
    /// Whether any `rho` is not 1 (a spread is set).
    pulls: bool,
    /// The Lumped Error walk's deviation per coordinate `[w; v]` at frame
    /// n_b: `lumped_walk_std` at the scale, with a frame's share of the
    /// hidden joints' motion in quadrature (`Config::lumped_motion_walk`).
    lumped: [T; 6],
    /// That share: the variance added to each translation coordinate (the
    /// guide adds it to its own `(sd scale)^2`, so that without it its
    /// variances are what they were, bit for bit).
    lumped_extra: [T; 3],
}

impl<T: Copy> ErrorSteps<T> {
    /// The walk's scale, which the Lumped Error's steps take too (read by
    /// the guide; the plain walk reads the field).
    #[cfg(feature = "guide")]
    pub fn scale(&self) -> T {
        self.scale
    }
    /// The step deviations in use.
    pub fn steps(&self) -> &[T] {
        self.step.get(..self.len).unwrap_or(&[])
    }
    /// The variance the hidden joints' motion adds to each translation
    /// coordinate of the Lumped Error's walk (read by the guide).
    #[cfg(feature = "guide")]
    pub fn lumped_extra(&self) -> &[T; 3] {
        &self.lumped_extra
    }
}

/// [`Model::noise_proposal`]'s arguments, as a [`Pass`].
struct NoiseFit<'a, 'm, T: Real, K, const S: usize> {
    m: &'a Model<'m, T, K>,
    reference: &'a Particle<T, S>,
    d: &'a FrameData<T>,
    st: Stream,
}

impl<T: Real, K: Kinematics<T>, const S: usize> Pass for NoiseFit<'_, '_, T, K, S> {
    type Out = NoiseProposal<T>;
    #[inline(always)]
    fn run(self) -> Self::Out {
        self.m.fit_noise(self.reference, self.d, self.st)
    }
}

/// A Gaussian for the camera-reading noise, per camera-arm reading.
#[derive(Debug, Clone, Copy)]
pub(super) struct NoiseProposal<T> {
    mean: [T; MAX_READINGS],
    std: [T; MAX_READINGS],
}

#[cfg(feature = "guide")]
impl<T> NoiseProposal<T> {
    /// The proposal's mean per camera-arm reading.
    pub(super) fn mean(&self) -> &[T] {
        &self.mean
    }
}

/// Unit quaternions `exp(w)` of axis-angle vectors, lane by lane, with
/// `sin(t/2)/t` from its Taylor series for tiny angles.
#[inline(always)]
fn quaternions_of<T: Real>(w: &Points<T>) -> [V<T>; 4] {
    let one = splat(T::one());
    let t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    let small = t2.lt(splat(T::EPSILON.sqrt() * T::of(1e-2)));
    let t = V::select(small, one, t2.sqrt());
    let (s, c) = (t * T::of(0.5)).sin_cos_small();
    let k = V::select(small, splat(T::of(0.5)) - t2 / T::of(48.0), s / t);
    let c = V::select(small, one - t2 / T::of(8.0), c);
    [c, w[0] * k, w[1] * k, w[2] * k]
}

/// Normals for particles `first..first + L`: pair `k` of each lane.
#[inline(always)]
pub(super) fn normal_pairs<T: Real>(st: Stream, first: usize, k: u64) -> (V<T>, V<T>) {
    let (mut u1, mut u2) = (splat(T::zero()), splat(T::zero()));
    for l in 0..L {
        (u1.0[l], u2.0[l]) = st.unit_pair(first + l, k);
    }
    // Box-Muller: r (cos a, sin a), r = sqrt(-2 ln u1), a = 2 pi u2.
    let r = (u1.ln() * -(T::one() + T::one())).sqrt();
    let (s, c) = (u2 * T::two_pi()).sin_cos();
    (r * c, r * s)
}

impl<T: Real, K: Kinematics<T>> Model<'_, T, K> {
    /// Fills the block with draws from the initial distribution for
    /// particles `first..`: Lumped Error `N(0, diag(lumped_init_std^2))`
    /// (axis-angle and translation), joint errors uniform in
    /// `(-halfwidth, halfwidth)`, camera-reading noise zero.
    #[inline(always)]
    pub fn draw_initial<const S: usize>(&self, st: Stream, first: usize, b: &mut Block<T, S>) {
        let c = self.config;
        let lay = self.layout;
        let mut x = [splat(T::zero()); 6];
        for k in 0..3 {
            let (z0, z1) = normal_pairs::<T>(st, first, k as u64);
            x[2 * k] = z0 * c.lumped_init_std[2 * k];
            x[2 * k + 1] = z1 * c.lumped_init_std[2 * k + 1];
        }
        b.q = quaternions_of(&[x[0], x[1], x[2]]);
        b.t = [x[3], x[4], x[5]];
        for e in b.e.iter_mut() {
            *e = splat(T::zero());
        }
        let halfwidths = self.tool_settings(&c.joint_init_halfwidth).iter().chain(c.camera_joint_init_halfwidth.iter().take(lay.camera_count));
        for (j, (e, h)) in b.e.iter_mut().zip(halfwidths).enumerate() {
            let mut u = splat(T::zero());
            for l in 0..L {
                u.0[l] = st.unit(first + l, 8 + j as u64);
            }
            *e = (u + u - T::one()) * *h;
        }
    }

    /// A Wiener-process step of every slowly moving state, each standard
    /// deviation times `steps.scale()` (1 for a frame; `Config::stage_jitter`
    /// between update stages); the Lumped Error's at frame n_b, `m` being the
    /// frame's `FK_{n_b}(q~)`:
    /// `M [exp(w) | v] M^-1 = [exp(R_M w) | R_M v + t_M - exp(R_M w) t_M]`.
    /// The camera-reading noise is left as it is. The tracked errors step
    /// by `steps` ([`Self::error_steps`]: with the frame's motion walk for a
    /// frame, without it for a stage's jitter).
    #[inline(always)]
    pub fn draw_walk<const S: usize>(&self, m: &Rigid<T>, steps: &ErrorSteps<T>, st: Stream, first: usize, b: &mut Block<T, S>) {
        let mut xi = [splat(T::zero()); 6];
        for k in 0..3 {
            let (z0, z1) = normal_pairs::<T>(st, first, k as u64);
            xi[2 * k] = z0 * steps.lumped[2 * k];
            xi[2 * k + 1] = z1 * steps.lumped[2 * k + 1];
        }
        Self::step_lumped(m, &xi, b);
        let mut pair = (splat(T::zero()), splat(T::zero()));
        for (j, (e, step)) in b.e.iter_mut().zip(steps.steps()).enumerate() {
            if j % 2 == 0 {
                pair = normal_pairs::<T>(st, first, 3 + (j / 2) as u64);
            }
            *e += if j % 2 == 0 { pair.0 } else { pair.1 } * *step;
        }
    }

    /// Pulls each tracked tool error towards zero before a frame's walk
    /// (`Config::joint_error_spread`, see the module's notes): `e <- rho
    /// e`, `rho` from `steps` ([`ErrorSteps::rho`]). Nothing with a spread
    /// of 0 (the paper's walk).
    #[inline(always)]
    pub fn pull_errors<const S: usize>(&self, steps: &ErrorSteps<T>, b: &mut Block<T, S>) {
        if !steps.pulls {
            return;
        }
        for (e, rho) in b.e.iter_mut().zip(steps.rho.iter()).take(self.layout.tool_count) {
            *e = *e * *rho;
        }
    }

    /// The walk's standard deviation for each tracked error (tool, then
    /// camera arm) and for the Lumped Error, each times `scale`; a frame's
    /// step (`frame`: its readings' motion, `FrameData::moved` and
    /// `FrameData::lumped_motion`) adds `Config::joint_motion_walk` times
    /// each tool reading's motion in quadrature, and the hidden joints'
    /// share to the Lumped Error's translation (see the module's notes).
    /// With it, each tool error's pull under `Config::joint_error_spread`.
    /// The same for every particle of a pass, which computes it once (not
    /// per block).
    pub fn error_steps(&self, scale: T, frame: Option<&FrameData<T>>) -> ErrorSteps<T> {
        let none = [T::zero(); 3];
        let hidden = frame.map_or(&none, |d| &d.lumped_motion);
        let moved = frame.map(|d| &d.moved);
        let c = self.config;
        let lay = self.layout;
        let walks = self.tool_settings(&c.joint_walk_std).iter().chain(c.camera_joint_walk_std.iter().take(lay.camera_count));
        let kappa = c.joint_motion_walk;
        let moved = moved.filter(|_| kappa > T::zero());
        // The Lumped Error's rotation walks as set; its translation adds
        // the hidden joints' motion (a variance) in quadrature.
        let mut lumped = c.lumped_walk_std.map(|sd| sd * scale);
        for (o, v) in lumped.iter_mut().skip(3).zip(hidden) {
            if *v > T::zero() {
                *o = (*o * *o + *v).sqrt();
            }
        }
        let mut out = ErrorSteps { scale, step: [T::zero(); MAX_TRACKED], rho: [T::one(); MAX_TRACKED], len: 0, pulls: false, lumped, lumped_extra: *hidden };
        for (j, (sd, o)) in walks.zip(out.step.iter_mut()).take(lay.tool_count + lay.camera_count).enumerate() {
            let mut step = *sd * scale;
            // The tool's errors (the first `tool_count`) move with their joints.
            if let Some(dq) = moved.and_then(|d| d.get(j)).filter(|_| j < lay.tool_count) {
                let by_motion = kappa * *dq;
                step = (step * step + by_motion * by_motion).sqrt();
            }
            *o = step;
            out.len = j + 1;
        }
        if c.joint_error_spread > T::zero() {
            let halfwidths = self.tool_settings(&c.joint_init_halfwidth);
            for ((rho, step), h) in out.rho.iter_mut().zip(out.step.iter()).zip(halfwidths).take(lay.tool_count) {
                let s = c.joint_error_spread * *h;
                if !(s > T::zero()) {
                    continue;
                }
                // rho = sqrt(1 - q / s^2); a step as large as the spread
                // forgets the error at once.
                *rho = (T::one() - (*step * *step) / (s * s)).max(T::zero()).sqrt();
                out.pulls = true;
            }
        }
        out
    }

    /// `T_L <- T_L M [exp(w) | v] M^-1` for the step `xi = [w; v]` at frame
    /// n_b (`m` = `FK_{n_b}(q~)`), every lane:
    /// `M [exp(w) | v] M^-1 = [exp(R_M w) | R_M v + t_M - exp(R_M w) t_M]`.
    #[inline(always)]
    pub fn step_lumped<const S: usize>(m: &Rigid<T>, xi: &[V<T>; 6], b: &mut Block<T, S>) {
        let r = &m.r;
        let tm = [splat(m.t[0]), splat(m.t[1]), splat(m.t[2])];
        let mut w = [splat(T::zero()); 3];
        let mut step_t = tm;
        for i in 0..3 {
            w[i] = xi[0] * r[3 * i] + xi[1] * r[3 * i + 1] + xi[2] * r[3 * i + 2];
            step_t[i] += xi[3] * r[3 * i] + xi[4] * r[3 * i + 1] + xi[5] * r[3 * i + 2];
        }
        let qs = quaternions_of(&w);
        let turned = quat_rotate(&qs, &tm);
        for i in 0..3 {
            step_t[i] -= turned[i];
        }
        // T_L <- T_L step: t += R_L t_step, q <- q q_step (renormalised).
        let shift = quat_rotate(&b.q, &step_t);
        for i in 0..3 {
            b.t[i] += shift[i];
        }
        let [qw, qx, qy, qz] = quat_mul(&b.q, &qs);
        let inv = splat(T::one()) / (qw * qw + qx * qx + qy * qy + qz * qz).sqrt();
        b.q = [qw * inv, qx * inv, qy * inv, qz * inv];
    }

    /// The variance the hidden joints' motion adds to the Lumped Error
    /// walk's translation at frame n_b, per axis, for readings `now` after
    /// `before` (`Config::lumped_motion_walk`, `kappa`; see the module's
    /// notes): each joint `j < n_b` whose reading moved by `dq_j` has an
    /// error taken to step by `kappa dq_j`. An error step `d` of joint j
    /// turns the calibrated chain into `FK_{n_b} X_j(d)` with `X_j(d) = C^-1
    /// E_j(d) C` (`E_j` the joint's error transform, `C` frame j from frame
    /// n_b), so the Lumped Error steps by `X_j` at frame n_b, where its walk
    /// is drawn (eq:right_handed_lumped_error); the translation of `X_j` per
    /// unit error, `x_j`, is the joint's lever arm at the tool (taken at `d
    /// = 1e-3`, where the chord differs from the tangent by 5e-4 of its
    /// length). The variances are `sum_j (kappa dq_j x_j)^2` per axis (the
    /// diagonal: the walk draws its coordinates independently). Zero for a
    /// `kappa` of 0, and under All Unknowns (no hidden joints).
    pub fn lumped_motion(&self, now: &[T], before: &[T]) -> [T; 3] {
        let mut var = [T::zero(); 3];
        let kappa = self.config.lumped_motion_walk;
        if !(kappa > T::zero()) || before.len() != now.len() {
            return var;
        }
        let robot = &self.scene.robot;
        let n_b = self.layout.n_b;
        let d = T::of(1e-3);
        for (j, (q, p)) in now.iter().zip(before).enumerate().take(n_b) {
            let per = kappa * (*q - *p) / d;
            if per == T::zero() {
                continue;
            }
            let c = robot.chain(j, n_b, now);
            let x = (c.inverse() * robot.error_transform(j, d) * c).translation.vector;
            for (o, t) in var.iter_mut().zip([x.x, x.y, x.z]) {
                *o += (per * t) * (per * t);
            }
        }
        var
    }

    /// Whether particles carry camera-reading noise.
    pub fn has_camera_noise(&self) -> bool {
        self.layout.noise_count > 0
    }

    /// The prior of the camera-reading noise, `N(0, diag(camera_joint_noise_std^2))`.
    pub fn noise_prior(&self) -> NoiseProposal<T> {
        let mut q = NoiseProposal { mean: [T::zero(); MAX_READINGS], std: [T::zero(); MAX_READINGS] };
        for (sd, prior) in q.std.iter_mut().zip(&self.config.camera_joint_noise_std).take(self.layout.noise_count) {
            *sd = *prior;
        }
        q
    }

    /// Replaces the camera-reading noise with a draw from `q` and returns
    /// the importance ratio `ln p(n) - ln q(n)` against the prior, which the
    /// caller adds to the candidate's log-likelihood (0 when `q` is the prior).
    #[inline(always)]
    pub fn draw_noise<const S: usize>(&self, q: &NoiseProposal<T>, st: Stream, first: usize, b: &mut Block<T, S>) -> V<T> {
        let half = T::of(0.5);
        let mut log_ratio = splat(T::zero());
        let proposal = q.mean.iter().zip(&q.std).zip(&self.config.camera_joint_noise_std);
        let mut pair = (splat(T::zero()), splat(T::zero()));
        for (j, (e, ((&mean, &sd), &prior))) in self.layout.noise_mut(&mut b.e).iter_mut().zip(proposal).enumerate() {
            if j % 2 == 0 {
                pair = normal_pairs::<T>(st, first, (j / 2) as u64);
            }
            let n = if j % 2 == 0 { pair.0 } else { pair.1 } * sd + mean;
            *e = n;
            if sd != prior || mean != T::zero() {
                let zp = n / prior;
                let zq = (n - mean) / sd;
                log_ratio += (zq * zq - zp * zp) * half + (sd / prior).fast_ln();
            }
        }
        log_ratio
    }

    /// A proposal for this frame's camera-reading noise, fitted to the frame.
    ///
    /// The noise is one physical camera shake shared by every particle, and
    /// the frame pins it down far more tightly than its prior: drawing it from
    /// the prior wastes most particles. So, with the best particle's slow
    /// state held fixed, rounds of `noise_search` draws (from the prior,
    /// then each from the Gaussian the round before fitted, see
    /// [`noise_fit_rounds`]) weighted by likelihood (and prior over
    /// proposal) give a mean and spread; the particles then draw from that
    /// Gaussian, widened by half and kept between 0.2 and 1 prior standard
    /// deviation, with [`Self::draw_noise`]'s importance ratio keeping the
    /// weights exact.
    ///
    /// Compiled for AVX2 where the processor has it, as the weighing passes
    /// are ([`fastest`]): the fit's 256 evaluations per frame (Lumped
    /// Error + Observable Joints on a camera arm) took 5% of a step as
    /// baseline SSE2 code.
    #[cfg_attr(not(simd_lanes), inline(never))]
    pub fn noise_proposal<const S: usize>(&self, reference: &Particle<T, S>, d: &FrameData<T>, st: Stream) -> NoiseProposal<T> {
        fastest(NoiseFit { m: self, reference, d, st })
    }

    /// [`noise_proposal`](Self::noise_proposal)'s work.
    #[inline(always)]
    fn fit_noise<const S: usize>(&self, reference: &Particle<T, S>, d: &FrameData<T>, st: Stream) -> NoiseProposal<T> {
        let lay = self.layout;
        let k = self.config.noise_search;
        let mut q = self.noise_prior();
        if k == 0 || lay.noise_count == 0 {
            return q;
        }
        let base = Block::load(core::slice::from_ref(reference));
        let mut scratch = Features::new();
        for round in 0..noise_fit_rounds(self.config.mode) as u64 {
            let mut max = T::zero();
            let mut sum_w = T::zero();
            let mut mean = [T::zero(); MAX_READINGS];
            let mut second = [T::zero(); MAX_READINGS];
            let mut i = 0;
            while i < k {
                let mut c = base;
                let lr = self.draw_noise(&q, st.fork(round), i, &mut c);
                // Every draw keeps the reference's tool errors: the features
                // they place are the first evaluation's.
                let s = evaluate_in(self, d, &c, &mut scratch, round > 0 || i > 0);
                for l in 0..L.min(k - i) {
                    let ll = s.log_likelihood.at(l) + lr.at(l);
                    // Running weighted moments with a moving log-scale.
                    if i + l == 0 || ll > max {
                        let shrink = if i + l == 0 { T::zero() } else { (max - ll).fast_exp() };
                        sum_w *= shrink;
                        for (m, s2) in mean.iter_mut().zip(second.iter_mut()).take(lay.noise_count) {
                            *m *= shrink;
                            *s2 *= shrink;
                        }
                        max = ll;
                    }
                    let w = (ll - max).fast_exp();
                    sum_w += w;
                    for ((m, s2), n) in mean.iter_mut().zip(second.iter_mut()).zip(lay.noise(&c.e)) {
                        *m += w * n.at(l);
                        *s2 += w * n.at(l) * n.at(l);
                    }
                }
                i += L;
            }
            let fitted = q.mean.iter_mut().zip(q.std.iter_mut()).zip(mean.iter().zip(&second));
            for (((qm, qs), (m1, m2)), &prior) in fitted.zip(&self.config.camera_joint_noise_std).take(lay.noise_count) {
                let m = *m1 / sum_w;
                let var = *m2 / sum_w - m * m;
                let sd = if var > T::zero() { var.sqrt() } else { T::zero() } * T::of(1.5);
                *qm = m;
                *qs = sd.max(prior * T::of(0.2)).min(prior);
            }
        }
        q
    }
}
