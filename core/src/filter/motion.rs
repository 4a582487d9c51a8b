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
//! Lumped Error of the frame is `T_L = G(q~_t, n_t) T_slow` ([`Tracker::effective_lumped`]).

use super::config::PerReading;
use super::{State, Tracker};
use crate::kinematics::Kinematics;
use crate::lumped::{CameraArm, Mount};
use crate::rng;
use crate::se3::{pose_from_vector, vector_from_pose, Pose};
use crate::Real;
use rand_core::Rng;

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
        for j in 0..l.tool_count {
            s.errors[j] = rng::uniform_symmetric(rng, c.joint_init_halfwidth[l.n_b + j]);
        }
        for j in 0..l.camera_count {
            s.errors[l.tool_count + j] = rng::uniform_symmetric(rng, c.camera_joint_init_halfwidth[j]);
        }
        s
    }

    /// A Wiener-process step of every slowly moving state, each standard
    /// deviation times `scale` (1 for a frame; [`super::Config::stage_jitter`]
    /// between update stages). The camera-reading noise is left as it is.
    pub(super) fn draw_walk<R: Rng + ?Sized>(&self, s: &State<T, S>, scale: T, rng: &mut R) -> State<T, S> {
        let c = &self.config;
        let l = self.layout;
        let mut out = *s;
        for (k, x) in out.lumped.iter_mut().enumerate() {
            *x = rng::normal(rng, *x, c.lumped_walk_std[k] * scale);
        }
        for j in 0..l.tool_count {
            out.errors[j] = rng::normal(rng, s.errors[j], c.joint_walk_std[l.n_b + j] * scale);
        }
        for j in 0..l.camera_count {
            let i = l.tool_count + j;
            out.errors[i] = rng::normal(rng, s.errors[i], c.camera_joint_walk_std[j] * scale);
        }
        out
    }

    /// Whether particles carry camera-reading noise.
    pub(super) fn has_camera_noise(&self) -> bool {
        self.layout.noise_count > 0
    }

    /// Replaces the camera-reading noise with a fresh draw.
    pub(super) fn draw_noise<R: Rng + ?Sized>(&self, s: &mut State<T, S>, rng: &mut R) {
        let l = self.layout;
        let at = l.tool_count + l.camera_count;
        for j in 0..l.noise_count {
            s.errors[at + j] = rng::normal(rng, T::zero(), self.config.camera_joint_noise_std[j]);
        }
    }

    /// The state's offsets to the camera-arm readings: tracked errors plus noise.
    pub(super) fn camera_offsets(&self, s: &State<T, S>, out: &mut [T]) {
        let l = self.layout;
        for (j, o) in out.iter_mut().enumerate() {
            let tracked = if j < l.camera_count { s.errors[l.tool_count + j] } else { T::zero() };
            let noise = if j < l.noise_count && l.camera_count > 0 {
                s.errors[l.tool_count + l.camera_count + j]
            } else {
                T::zero()
            };
            *o = tracked + noise;
        }
    }

    /// The Lumped Error a state has at camera-arm readings `camera_joints`:
    /// `G(q~, n) T_slow` in the Lumped Error modes with camera-reading noise
    /// (see the module documentation), else the state's own.
    pub(super) fn effective_lumped(&self, s: &State<T, S>, camera_joints: &[T]) -> [T; 6] {
        let l = self.layout;
        match &self.scene.mount {
            Mount::OnArm(a) if l.noise_count > 0 && l.camera_count == 0 && camera_joints.len() == l.noise_count => {
                let n = &s.errors[l.tool_count..l.tool_count + l.noise_count];
                vector_from_pose(&(g(a, camera_joints, n) * pose_from_vector(&s.lumped)))
            }
            _ => s.lumped,
        }
    }
}

/// `G(q, n) = (T^{c_b}_{b-})^-1 FK_c(q) FK_c(q + n)^-1 T^{c_b}_{b-}`.
fn g<T: Real, K: Kinematics<T>>(arm: &CameraArm<T, K>, q: &[T], n: &[T]) -> Pose<T> {
    let k = &arm.arm;
    let mut qn: PerReading<T> = q.iter().copied().collect();
    for (x, d) in qn.iter_mut().zip(n) {
        *x += *d;
    }
    let b = arm.camera_base_from_base;
    b.inverse() * k.chain(0, k.joint_count(), q) * k.chain(0, k.joint_count(), &qn).inverse() * b
}
