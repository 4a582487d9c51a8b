//! The motion model: the initial distribution and the per-frame random walk
//! (eq:pf_joint_motion_model, eq:lumped_error_prediction), plus the white
//! noise of a camera arm's readings.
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
//! Lumped Error of the frame is `T_L = G(q~_t, n_t) T_slow` (`Tracker::effective_lumped`).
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

use super::config::{PerReading, MAX_READINGS};
use super::likelihood::FrameData;
use super::types::Frame;
use super::{State, Tracker};
use crate::kinematics::Kinematics;
use crate::lumped::Mount;
use crate::rng;
use crate::se3::{pose_from_vector, vector_from_pose, Pose};
use crate::Real;
use rand_core::Rng;

/// A Gaussian for the camera-reading noise, per camera-arm reading.
#[derive(Debug, Clone, Copy)]
pub(super) struct NoiseProposal<T> {
    mean: [T; MAX_READINGS],
    std: [T; MAX_READINGS],
}

impl<T: Real, K: Kinematics<T>, const N: usize, const S: usize> Tracker<T, K, N, S> {
    /// A state drawn from the initial distribution: Lumped Error
    /// `N(0, diag(lumped_init_std^2))`, joint errors uniform in
    /// `(-halfwidth, halfwidth)`, camera-reading noise zero.
    pub(super) fn draw_initial<R: Rng + ?Sized>(&self, rng: &mut R) -> State<T, S> {
        let c = &self.config;
        let l = self.layout;
        let mut s = State { lumped: [T::zero(); 6], errors: [T::zero(); S] };
        for (k, x) in s.lumped.iter_mut().enumerate() {
            *x = rng::normal(rng, T::zero(), c.lumped_init_std[k]);
        }
        for (e, h) in l.tool_mut(&mut s.errors).iter_mut().zip(l.tool_readings(&c.joint_init_halfwidth)) {
            *e = rng::uniform_symmetric(rng, *h);
        }
        for (e, h) in l.camera_mut(&mut s.errors).iter_mut().zip(&c.camera_joint_init_halfwidth) {
            *e = rng::uniform_symmetric(rng, *h);
        }
        s
    }

    /// A Wiener-process step of every slowly moving state, each standard
    /// deviation times `scale` (1 for a frame; [`super::Config::stage_jitter`]
    /// between update stages); the Lumped Error's at frame n_b, `m` being the
    /// frame's `FK_{n_b}(q~)`. The camera-reading noise is left as it is.
    pub(super) fn draw_walk<R: Rng + ?Sized>(
        &self,
        s: &State<T, S>,
        m: &Pose<T>,
        scale: T,
        rng: &mut R,
    ) -> State<T, S> {
        let c = &self.config;
        let l = self.layout;
        let mut out = *s;
        let mut xi = [T::zero(); 6];
        rng::fill_standard_normal(rng, &mut xi);
        for (k, x) in xi.iter_mut().enumerate() {
            *x *= c.lumped_walk_std[k] * scale;
        }
        let step = m * pose_from_vector(&xi) * m.inverse();
        out.lumped = vector_from_pose(&(pose_from_vector(&s.lumped) * step));
        let mut z = [T::zero(); S];
        let tracked = (l.tool_count + l.camera_count).min(S);
        rng::fill_standard_normal(rng, &mut z[..tracked]);
        for ((e, zj), sd) in l.tool_mut(&mut out.errors).iter_mut().zip(l.tool(&z)).zip(l.tool_readings(&c.joint_walk_std)) {
            *e += *zj * *sd * scale;
        }
        for ((e, zj), sd) in l.camera_mut(&mut out.errors).iter_mut().zip(l.camera(&z)).zip(&c.camera_joint_walk_std) {
            *e += *zj * *sd * scale;
        }
        out
    }

    /// Whether particles carry camera-reading noise.
    pub(super) fn has_camera_noise(&self) -> bool {
        self.layout.noise_count > 0
    }

    /// The prior of the camera-reading noise, `N(0, diag(camera_joint_noise_std^2))`.
    pub(super) fn noise_prior(&self) -> NoiseProposal<T> {
        let mut q = NoiseProposal { mean: [T::zero(); MAX_READINGS], std: [T::zero(); MAX_READINGS] };
        for (sd, prior) in q.std.iter_mut().zip(&self.config.camera_joint_noise_std).take(self.layout.noise_count) {
            *sd = *prior;
        }
        q
    }

    /// Replaces the camera-reading noise with a draw from `q` and returns the
    /// importance ratio `ln p(n) - ln q(n)` against the prior, which the
    /// caller adds to the candidate's log-likelihood (0 when `q` is the prior).
    pub(super) fn draw_noise<R: Rng + ?Sized>(
        &self,
        s: &mut State<T, S>,
        q: &NoiseProposal<T>,
        rng: &mut R,
    ) -> T {
        let half = T::of(0.5);
        let mut log_ratio = T::zero();
        let proposal = q.mean.iter().zip(&q.std).zip(&self.config.camera_joint_noise_std);
        for (e, ((&mean, &sd), &prior)) in self.layout.noise_mut(&mut s.errors).iter_mut().zip(proposal) {
            let n = rng::normal(rng, mean, sd);
            *e = n;
            if sd != prior || mean != T::zero() {
                let zp = n / prior;
                let zq = (n - mean) / sd;
                log_ratio += half * (zq * zq - zp * zp) + (sd / prior).ln();
            }
        }
        log_ratio
    }

    /// A proposal for this frame's camera-reading noise, fitted to the frame.
    ///
    /// The noise is one physical camera shake shared by every particle, and
    /// the frame pins it down far more tightly than its prior: drawing it from
    /// the prior wastes most particles. So, with the best particle's slow
    /// state held fixed, two rounds of `noise_search` draws (from the prior,
    /// then from the fitted Gaussian) weighted by likelihood (and prior over
    /// proposal) give a mean and spread; the particles then draw from that
    /// Gaussian, widened by half and kept between 0.2 and 1 prior standard
    /// deviation, with [`Self::draw_noise`]'s importance ratio keeping the
    /// weights exact.
    pub(super) fn noise_proposal<R: Rng + ?Sized>(
        &self,
        reference: &State<T, S>,
        frame: &Frame<'_, T>,
        data: &FrameData<T>,
        rng: &mut R,
    ) -> NoiseProposal<T> {
        let l = self.layout;
        let k = self.config.noise_search;
        let mut q = self.noise_prior();
        if k == 0 || l.noise_count == 0 {
            return q;
        }
        for _round in 0..2 {
            let mut max = T::zero();
            let mut sum_w = T::zero();
            let mut mean = [T::zero(); MAX_READINGS];
            let mut second = [T::zero(); MAX_READINGS];
            for i in 0..k {
                let mut c = *reference;
                let lr = self.draw_noise(&mut c, &q, rng);
                let ll = self.evaluate_state(&c, frame, data).log_likelihood + lr;
                // Running weighted moments with a moving log-scale.
                if i == 0 || ll > max {
                    let shrink = if i == 0 { T::zero() } else { (max - ll).exp() };
                    sum_w *= shrink;
                    for (m, s2) in mean.iter_mut().zip(second.iter_mut()).take(l.noise_count) {
                        *m *= shrink;
                        *s2 *= shrink;
                    }
                    max = ll;
                }
                let w = (ll - max).exp();
                sum_w += w;
                for ((m, s2), &n) in mean.iter_mut().zip(second.iter_mut()).zip(l.noise(&c.errors)) {
                    *m += w * n;
                    *s2 += w * n * n;
                }
            }
            let fitted = q.mean.iter_mut().zip(q.std.iter_mut()).zip(mean.iter().zip(&second));
            for (((qm, qs), (m1, m2)), &prior) in fitted.zip(&self.config.camera_joint_noise_std).take(l.noise_count) {
                let m = *m1 / sum_w;
                let var = *m2 / sum_w - m * m;
                let sd = if var > T::zero() { var.sqrt() } else { T::zero() } * T::of(1.5);
                *qm = m;
                *qs = sd.max(prior * T::of(0.2)).min(prior);
            }
        }
        q
    }

    /// The state's offsets to the camera-arm readings: tracked errors plus noise.
    pub(super) fn camera_offsets(&self, s: &State<T, S>, out: &mut [T]) {
        let l = self.layout;
        let tracked = l.camera(&s.errors);
        // Under All Unknowns the noise adds to the tracked errors; in the
        // Lumped Error modes it enters through `effective_lumped` instead.
        let noise = if l.camera_count > 0 { l.noise(&s.errors) } else { &[] };
        for (j, o) in out.iter_mut().enumerate() {
            let at = |x: &[T]| x.get(j).copied().unwrap_or_else(T::zero);
            *o = at(tracked) + at(noise);
        }
    }

    /// The camera arm's part of `G` for this frame's readings, computed once
    /// per frame; `None` unless the Lumped Error modes carry camera noise.
    pub(super) fn noise_frame(&self, camera_joints: &[T]) -> Option<NoiseFrame<T>> {
        let l = self.layout;
        match &self.scene.mount {
            Mount::OnArm(a) if l.noise_count > 0 && l.camera_count == 0 && camera_joints.len() == l.noise_count => {
                let b = a.camera_base_from_base;
                Some(NoiseFrame {
                    q: super::config::per_reading(camera_joints),
                    b_inv_fk: b.inverse() * a.arm.chain(0, a.arm.joint_count(), camera_joints),
                    b,
                })
            }
            _ => None,
        }
    }

    /// The Lumped Error a state has in the frame `nf` describes:
    /// `G(q~, n) T_slow` (see the module documentation), else the state's own.
    pub(super) fn effective_lumped(&self, s: &State<T, S>, nf: Option<&NoiseFrame<T>>) -> Pose<T> {
        let slow = pose_from_vector(&s.lumped);
        let Some(nf) = nf else { return slow };
        let Mount::OnArm(a) = &self.scene.mount else { return slow };
        let l = self.layout;
        let mut qn = nf.q.clone();
        // `nf` exists only with no camera-arm errors tracked: the noise
        // follows the tool errors.
        for (x, d) in qn.iter_mut().zip(l.noise(&s.errors)) {
            *x += *d;
        }
        nf.b_inv_fk * a.arm.chain(0, a.arm.joint_count(), &qn).inverse() * nf.b * slow
    }
}

/// Per-frame part of `G(q, n) = (T^{c_b}_{b-})^-1 FK_c(q) FK_c(q + n)^-1 T^{c_b}_{b-}`.
pub(super) struct NoiseFrame<T: Real> {
    q: PerReading<T>,
    b_inv_fk: Pose<T>,
    b: Pose<T>,
}
