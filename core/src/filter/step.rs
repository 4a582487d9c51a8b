//! One frame, top to bottom ([`TrackerIn::step`]): the frame's checks
//! (times, jumping readings), the update in stages of progressive
//! correction (each stage a weighing pass of `update` over every particle,
//! then re-sampling and the regularisation kernel), and the end of a
//! weighing (normalise, re-sample when the effective sample size is low,
//! the estimate). What a frame computes once for every particle is in
//! `frame`; what a pass does to a block of particles, in `update`.

use super::config::{self, MAX_WALK_PERIODS};
use super::frame::{ArmFrame, FrameData, Model};
use super::lanes::{self, Rigid};
use super::storage::Particles;
use super::types::{Diagnostics, Frame, StepError};
use super::update::{self, Job, Proposal};
#[cfg(feature = "guide")]
use super::motion::NoiseProposal;
use super::{estimate, fit, regularize, resample, TrackerIn};
use crate::kinematics::{JointKind, Kinematics};
use crate::rng::{self, Stream};
use crate::se3::Pose;
use crate::Real;
use rand_core::Rng;

impl<T: Real, K: Kinematics<T> + Sync, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    /// One frame: predict with the motion model, weight by the observation
    /// models, re-sample if needed, update the estimate.
    ///
    /// A refused frame (`Err`) leaves the tracker exactly as it was.
    pub fn step<R: Rng + ?Sized>(&mut self, frame: &Frame<'_, T>, rng: &mut R) -> Result<Diagnostics<T>, StepError> {
        // One frame's data, prepared in place (twice for an outlier).
        let mut data = FrameData::empty();
        self.model().prepare_into(frame, &mut data)?;
        let periods = self.periods_since(frame.time)?;
        let outlier = self.jumps(frame, periods);
        let (last, held);
        let frame = if outlier {
            // Predict from the last accepted readings, weigh by nothing.
            last = (self.last_joints.clone(), self.last_camera_joints.clone());
            held = Frame { joints: &last.0, camera_joints: &last.1, cameras: &[], time: frame.time };
            self.model().prepare_into(&held, &mut data)?;
            self.outlier_frames = self.outlier_frames.saturating_add(1);
            &held
        } else {
            self.outlier_frames = 0;
            frame
        };
        // How far the tracked tool readings moved since the last frame, and
        // what the hidden ones' motion adds to the Lumped Error's walk, for
        // the walk (`motion`): nothing on a fresh tracker or an outlier.
        if !self.last_joints.is_empty() {
            let (now, before) = (self.layout.tool_readings(frame.joints), self.layout.tool_readings(&self.last_joints));
            for ((d, q), p) in data.moved.iter_mut().zip(now).zip(before) {
                *d = *q - *p;
            }
            data.lumped_motion = self.model().lumped_motion(frame.joints, &self.last_joints);
        }
        let mut diag = Diagnostics::empty(data.skipped);
        diag.outlier_readings = outlier;
        // The walk's standard deviations grow with the square root of the
        // time since the last frame (its variance with the time).
        let walk = T::of(periods).sqrt();
        self.own_frame_only = data.any;
        if data.any {
            self.update(&data, walk, &mut diag, rng);
        } else if !self.fresh {
            // Nothing to weigh by: predict only. (A fresh tracker keeps its
            // initial draw for the first frame that shows the tool.)
            let st = Stream::new(rng);
            let live = self.live();
            let m = Model { scene: &self.scene, config: &self.config, layout: self.layout };
            update::predict(&m, &data, walk, st, &mut self.particles.parts().states[..live]);
        }
        self.last_joints = config::per_reading(frame.joints);
        self.last_camera_joints = config::per_reading(frame.camera_joints);
        // A frame without a time keeps the last one's: times must still
        // increase across it (else one untimed frame would let the next go
        // back in time).
        if frame.time.is_some() {
            self.last_time = frame.time;
        }
        let (ess, resampled) = self.settle(data.any.then_some(&data.fk_nb), rng);
        diag.effective_particles = ess;
        diag.resampled |= resampled;
        if data.any {
            let seen = diag.points_associated + diag.edges_associated + diag.keypoints_used;
            // Nothing associated, or a converged wrong mode: the estimate's
            // fit, averaged over about `lost_after` frames (one frame's fit
            // is noisy: misses, clutter, a wrong match under the gate),
            // below `fit::FIT_LOST` (see `fit`).
            let fit = self.estimate_fit(&data);
            if let Some(f) = fit {
                let span = T::of(f64::from(self.config.lost_after.max(1)));
                self.fit_average += (f - self.fit_average) / span;
            }
            diag.fit = fit.unwrap_or_else(T::one);
            diag.poor_fit = self.fit_average < T::of(fit::FIT_LOST);
            self.lost_frames = if seen == 0 { self.lost_frames.saturating_add(1) } else { 0 };
        }
        diag.lost = self.is_lost();
        Ok(diag)
    }

    /// The end of a weighing: normalises the weights, re-samples when the
    /// effective sample size is below `resample_threshold N` (moving the
    /// copies apart by the regularisation kernel in `chart`, a frame's
    /// `FK_{n_b}(q~)`, if given) and makes the estimate. Returns the
    /// effective sample size before any re-sampling, and whether it
    /// re-sampled.
    pub(super) fn settle<R: Rng + ?Sized>(&mut self, chart: Option<&Pose<T>>, rng: &mut R) -> (T, bool) {
        let live = self.live();
        let nf = T::of(live as f64);
        let parts = self.particles.parts();
        let (sum, ess) = resample::normalize(&mut parts.log_w[..live]).unwrap_or((nf, nf));
        let resampled = ess < self.config.resample_threshold * nf;
        if resampled {
            self.resample(sum, rng);
            if let Some(chart) = chart {
                self.regularize(chart, rng);
            }
        }
        self.compute_estimate();
        (ess, resampled)
    }

    /// Frame periods since the last accepted frame (`Config::frame_period`;
    /// at most [`MAX_WALK_PERIODS`]): 1 when this frame or the last has no
    /// time. A time that is not after the last one refuses the frame.
    fn periods_since(&self, time: Option<f64>) -> Result<f64, StepError> {
        let Some(t) = time else { return Ok(1.0) };
        if !t.is_finite() {
            return Err(StepError::TimeNotIncreasing);
        }
        let Some(last) = self.last_time else { return Ok(1.0) };
        if !(t > last) {
            return Err(StepError::TimeNotIncreasing);
        }
        Ok(((t - last) / self.config.frame_period.to_f64()).min(MAX_WALK_PERIODS))
    }

    /// Whether `frame`'s readings jump from the last accepted ones by more
    /// than `Config::reading_jump` per frame period (`periods` of them have
    /// passed, at least one is allowed; and fewer than `OUTLIER_PATIENCE`
    /// frames in a row were set aside already). A fresh tracker has nothing
    /// to compare with.
    fn jumps(&self, frame: &Frame<'_, T>, periods: f64) -> bool {
        if self.last_joints.is_empty() || self.outlier_frames >= config::OUTLIER_PATIENCE {
            return false;
        }
        let reach = T::of(periods.max(1.0));
        let [rev, pri] = self.config.reading_jump.map(|x| x * reach);
        // Any reading of `robot` farther from its last accepted value than
        // the bound of its kind; branch readings (the jaw) are angles.
        let far = |robot: &K, now: &[T], before: &[T]| {
            now.iter().zip(before).enumerate().any(|(k, (q, p))| {
                let d = (*q - *p).abs();
                match (k < robot.joint_count()).then(|| robot.joint_kind(k)) {
                    Some(JointKind::Prismatic) => d > pri,
                    _ => d > rev,
                }
            })
        };
        let arm = match &self.scene.mount {
            crate::lumped::Mount::OnArm(a) => far(&a.arm, frame.camera_joints, &self.last_camera_joints),
            crate::lumped::Mount::Stationary { .. } => false,
        };
        far(&self.scene.robot, frame.joints, &self.last_joints) || arm
    }

    /// One weighing pass over every particle (see `update::weigh`).
    fn weigh<R: Rng + ?Sized>(&mut self, data: &FrameData<T>, proposal: Proposal<T>, tries: usize, rng: &mut R) -> update::Best<T> {
        let live = self.live();
        let m = Model { scene: &self.scene, config: &self.config, layout: self.layout };
        let parts = self.particles.parts();
        let guided = cfg!(feature = "guide") && tries == 1 && self.config.guided_walk;
        // The particle with the highest weight (the first of equals): the
        // reference of the frame's noise fit and guided walk, where either
        // is used.
        let reference = match proposal {
            Proposal::Frame(_) if guided || m.has_camera_noise() => {
                let mut best: Option<(usize, T)> = None;
                for (i, w) in parts.log_w[..live].iter().enumerate() {
                    if best.is_none_or(|(_, b)| *w > b) {
                        best = Some((i, *w));
                    }
                }
                best.and_then(|(i, _)| parts.states.get(i))
            }
            _ => None,
        };
        let chart = Rigid::of(&data.fk_nb);
        // The tracked errors' steps, the same for every particle of the pass.
        let steps = match proposal {
            Proposal::Frame(scale) => m.error_steps(scale, Some(data)),
            Proposal::Jitter(scale) => m.error_steps(scale, None),
            Proposal::Initial => m.error_steps(T::zero(), None),
        };
        let mut noise = m.noise_prior();
        // The guided walk (`guide`) for a frame's single candidate per slot;
        // it draws the camera-reading noise too, linearised at zero noise
        // or, where the reference pairs too few features there (a large
        // camera shake), at the noise fitted to the frame
        // (`motion::noise_proposal`), which is the noise's proposal when
        // there is no guide.
        // (One slot, which the pilot fills in place: on the device a guide
        // returned by value was a second copy on the stack.)
        #[cfg(feature = "guide")]
        let mut guide = None;
        #[cfg(feature = "guide")]
        {
            let frame = matches!(proposal, Proposal::Frame(_));
            let try_guide = |noise: &NoiseProposal<T>, guide: &mut Option<_>| match reference {
                Some(r) if guided && frame => m.guide(data, r, noise, &chart, &steps, guide),
                _ => {}
            };
            try_guide(&noise, &mut guide);
            if let Some(r) = reference.filter(|_| guide.is_none() && m.has_camera_noise()) {
                noise = m.noise_proposal(r, data, Stream::new(rng));
                try_guide(&noise, &mut guide);
            }
        }
        #[cfg(not(feature = "guide"))]
        if let Some(r) = reference.filter(|_| m.has_camera_noise()) {
            noise = m.noise_proposal(r, data, Stream::new(rng));
        }
        let job = Job {
            proposal,
            tries,
            stream: Stream::new(rng),
            noise,
            chart,
            steps,
            #[cfg(feature = "guide")]
            guide: guide.as_ref(),
            #[cfg(not(feature = "guide"))]
            guide: core::marker::PhantomData,
        };
        let threads = self.config.threads;
        update::weigh(&m, data, &job, threads, &mut parts.states[..live], &parts.log_w[..live], &mut parts.log_l[..live])
            .unwrap_or(update::Best { index: 0, log_weight: T::zero(), points: 0, edges: 0, keypoints: 0 })
    }

    /// Effective sample size of `log_w + a log_l`.
    fn ess_with(&mut self, a: T) -> T {
        let live = self.live();
        let parts = self.particles.parts();
        let (lw, ll) = (&parts.log_w[..live], &parts.log_l[..live]);
        let plus = Some((ll, a));
        let max = lanes::max_of(lw, plus);
        let (s, s2) = lanes::exp_sums(lw, plus, max);
        s * s / s2
    }

    /// Predicts and weighs the particles by a frame that shows the tool.
    ///
    /// When applying the whole frame at once would leave fewer than
    /// `resample_threshold * N` effective particles, the frame is applied in
    /// stages (progressive correction, up to [`Config::max_stages`]): each
    /// stage applies the largest fraction `a` of the remaining log-likelihood
    /// that keeps the effective sample size at that level, re-samples, moves
    /// the copies apart with a motion step scaled by [`Config::stage_jitter`],
    /// and evaluates the frame afresh. The fractions add up to 1, so the
    /// frame counts exactly once.
    fn update<R: Rng + ?Sized>(&mut self, data: &FrameData<T>, walk: T, diag: &mut Diagnostics<T>, rng: &mut R) {
        let (first, tries) = if self.fresh {
            (Proposal::Initial, self.config.init_tries)
        } else {
            (Proposal::Frame(walk), self.config.step_tries)
        };
        self.fresh = false;
        let live = self.live();
        let target = self.config.resample_threshold * T::of(live as f64);
        let mut remaining = T::one();
        let mut stage = 1;
        let mut best = self.weigh(data, first, tries, rng);
        loop {
            let a = if stage < self.config.max_stages { self.stage_fraction(remaining, target) } else { remaining };
            let parts = self.particles.parts();
            let (lw, ll) = (&mut parts.log_w[..live], &parts.log_l[..live]);
            let before = log_sum_exp(lw);
            for (w, l) in lw.iter_mut().zip(ll) {
                *w += a * *l;
            }
            diag.log_likelihood += log_sum_exp(lw) - before;
            remaining -= a;
            if !(remaining > T::EPSILON) {
                break;
            }
            let n = T::of(live as f64);
            let (sum, _) = resample::normalize(lw).unwrap_or((n, n));
            self.resample(sum, rng);
            diag.resampled = true;
            // The copies move apart by the cloud's own kernel; where it
            // cannot (a state too large, no spread), by the walk.
            let moved = self.regularize(&data.fk_nb, rng);
            let walk = if moved { T::zero() } else { self.config.stage_jitter };
            best = self.weigh(data, Proposal::Jitter(walk), 1, rng);
            stage += 1;
        }
        diag.points_associated = best.points;
        diag.edges_associated = best.edges;
        diag.keypoints_used = best.keypoints;
        diag.stages = stage as u8;
        diag.updated = true;
    }

    /// The largest fraction `a` of the `remaining` log-likelihood that keeps
    /// the effective sample size of `log_w + a log_l` at `target` (all of
    /// it when that does not fall below the target), and at least 5% of it.
    ///
    /// Each evaluation is a pass with an `exp` per particle, so the search
    /// is a safeguarded secant method rather than bisection: for weights
    /// whose log-likelihood spread is Gaussian, `ln ESS(a)` falls as `-a^2`
    /// (the weights are log-normal), so `g = ln ESS - ln target` is close
    /// to linear in `a^2` and a secant step in `a^2` lands near the root;
    /// the bracket `[lo, hi]` always holds it, and the step is kept inside
    /// it (Illinois rule against one-sided stalls). It stops once the ESS
    /// is within 1% above the target: on the sample sequences 5.4 to 6.6
    /// passes per search on average, the two ends included, where the
    /// 12-step bisection took 13.
    fn stage_fraction(&mut self, remaining: T, target: T) -> T {
        let ln_target = target.ln();
        let g = |s: &mut Self, a: T| s.ess_with(a).ln() - ln_target;
        let g_hi0 = g(self, remaining);
        if !(g_hi0 < T::zero()) {
            return remaining;
        }
        let least = remaining * T::of(0.05);
        let g_lo0 = g(self, T::zero());
        if !(g_lo0 > T::zero()) {
            return least;
        }
        // Bracket in b = a^2: g(lo) > 0 > g(hi).
        let (mut lo, mut hi) = (T::zero(), remaining * remaining);
        let (mut g_lo, mut g_hi) = (g_lo0, g_hi0);
        let tolerance = T::of(0.01);
        let width = hi;
        // Which end the last step replaced (Illinois: an end kept twice
        // has its value halved, so the secant cannot stall against it).
        let mut side = 0i8;
        for _ in 0..12 {
            // Secant in b, kept 1% of the bracket away from its ends.
            let mut b = hi - g_hi * (hi - lo) / (g_hi - g_lo);
            let margin = (hi - lo) * T::of(0.01);
            b = if b < lo + margin { lo + margin } else if b > hi - margin { hi - margin } else { b };
            let gb = g(self, b.sqrt());
            if !(gb < T::zero()) {
                lo = b;
                g_lo = gb;
                if gb <= tolerance {
                    break;
                }
                if side == 1 {
                    g_hi *= T::of(0.5);
                }
                side = 1;
            } else {
                hi = b;
                g_hi = gb;
                if side == -1 {
                    g_lo *= T::of(0.5);
                }
                side = -1;
            }
            if hi - lo < width * T::of(1e-6) {
                break;
            }
        }
        let a = lo.sqrt();
        if a > least { a } else { least }
    }

    /// Moves the just re-sampled particles apart by the regularisation
    /// kernel (`regularize`); false if it could not.
    fn regularize<R: Rng + ?Sized>(&mut self, chart: &Pose<T>, rng: &mut R) -> bool {
        let live = self.live();
        let errors = self.layout.tool_count + self.layout.camera_count;
        let st = Stream::new(rng);
        regularize::regularize(&mut self.particles.parts().states[..live], errors, chart, self.config.stage_jitter, st, self.config.threads)
    }

    fn resample<R: Rng + ?Sized>(&mut self, sum: T, rng: &mut R) {
        let u: T = rng::unit(rng);
        let n = self.live();
        let parts = self.particles.parts();
        resample::systematic(&parts.log_w[..n], sum, u, &mut parts.ancestor[..n]);
        for i in 0..n {
            // `systematic` only names particles below n.
            let a = parts.ancestor[i] as usize;
            if a != i && a < n {
                parts.states[i] = parts.states[a];
            }
            parts.log_w[i] = T::zero();
        }
    }

    /// The estimate of the current particles (see `estimate`).
    pub(super) fn compute_estimate(&mut self) {
        let live = self.live();
        let m = self.model();
        let arm = if self.layout.noise_count > 0 { ArmFrame::new(&self.scene.mount, &self.last_camera_joints) } else { None };
        let arm = arm.filter(|_| self.last_camera_joints.len() == self.layout.noise_count);
        let e = estimate::compute(&m, arm.as_ref(), &self.particles.states()[..live], &self.particles.log_w()[..live], self.config.threads);
        self.estimate = e;
    }
}

/// `ln sum exp(x)` without overflow.
fn log_sum_exp<T: Real>(x: &[T]) -> T {
    // (Vectorised: as a scalar fold outside the AVX2 passes this was 2% of
    // a step.)
    let max = lanes::max_of(x, None);
    if !max.is_finite() {
        // Empty (-inf) or NaN / +inf: nothing to add.
        return max;
    }
    max + lanes::exp_sums(x, None, max).0.fast_ln()
}
