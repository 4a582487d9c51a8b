//! The motion model: the initial distribution and the per-frame random walk
//! (eq:pf_joint_motion_model, eq:lumped_error_prediction), plus the white
//! noise of a camera arm's readings.

use super::config::{PerReading, MAX_READINGS};
use super::types::Frame;
use super::{State, Tracker};
use crate::kinematics::Kinematics;
use crate::lumped::{CameraArm, Mount};
use crate::rng;
use crate::se3::{pose_from_vector, vector_from_pose, Pose};
use crate::Real;
use rand_core::Rng;

/// What a frame's prediction needs besides the particle: for the camera-noise
/// model in the Lumped Error modes, the camera arm's chain at the previous
/// and at this frame's readings. Owned, so the tracker can be updated while
/// it is in use.
pub(super) struct MotionContext<T: Real> {
    lumped_noise: bool,
    previous: PerReading<T>,
    now: PerReading<T>,
    fk_previous: Pose<T>,
    fk_now: Pose<T>,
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
        for j in 0..l.tool_count {
            s.errors[j] = rng::uniform_symmetric(rng, c.joint_init_halfwidth[l.n_b + j]);
        }
        for j in 0..l.camera_count {
            s.errors[l.tool_count + j] = rng::uniform_symmetric(rng, c.camera_joint_init_halfwidth[j]);
        }
        s
    }

    /// Per-frame preparation of [`Self::draw_step`].
    pub(super) fn motion_context(&self, frame: &Frame<'_, T>) -> MotionContext<T> {
        let l = self.layout;
        let previous = &self.last_camera_joints[..];
        let arm = match &self.scene.mount {
            Mount::OnArm(a)
                if l.noise_count > 0
                    && l.camera_count == 0
                    && previous.len() == frame.camera_joints.len() =>
            {
                Some(a)
            }
            _ => None,
        };
        let fk = |q: &[T]| arm.map_or(Pose::identity(), |a| a.arm.chain(0, a.arm.joint_count(), q));
        MotionContext {
            lumped_noise: arm.is_some(),
            previous: previous.iter().copied().collect(),
            now: frame.camera_joints.iter().copied().collect(),
            fk_previous: fk(previous),
            fk_now: fk(frame.camera_joints),
        }
    }

    fn camera_arm(&self) -> Option<&CameraArm<T, K>> {
        match &self.scene.mount {
            Mount::OnArm(a) => Some(a),
            Mount::Stationary { .. } => None,
        }
    }

    /// One step of the motion model from state `s`.
    ///
    /// Every tracked state takes a Wiener-process step, each standard
    /// deviation times `scale` (1 for a frame; [`super::Config::stage_jitter`]
    /// between update stages).
    ///
    /// With the camera on an arm and `camera_joint_noise_std` set, the camera
    /// readings also carry white noise (eq:simulated_joint_noise_2): error
    /// `e = bias + n_t`, `n_t` fresh every frame. A random walk cannot follow
    /// a quantity that jumps every frame, so each particle carries its current
    /// `n_t`: on a frame step the old one is taken out, the slow part walks,
    /// and a fresh one is put in (stage steps keep it). Under All Unknowns the
    /// noise adds to the tracked camera-joint errors. In the Lumped Error modes
    /// it enters through the camera arm (eq:explicit_endoscope_lumped_error):
    /// the calibrated camera pose at readings q~ with noise n is
    /// `C(q~ + n) = C(q~) G(q~, n)`, with
    /// `G = (T^{c_b}_{b-})^-1 FK_c(q~) FK_c(q~ + n)^-1 T^{c_b}_{b-}`,
    /// so the state is `T_L = G(q~_t, n_t) T_slow`.
    pub(super) fn draw_step<R: Rng + ?Sized>(
        &self,
        s: &State<T, S>,
        ctx: &MotionContext<T>,
        scale: T,
        rng: &mut R,
    ) -> State<T, S> {
        let c = &self.config;
        let l = self.layout;
        let noise_at = l.tool_count + l.camera_count;
        let frame_step = scale == T::one();
        let mut fresh = [T::zero(); MAX_READINGS];
        if frame_step {
            for (j, x) in fresh.iter_mut().enumerate().take(l.noise_count) {
                *x = rng::normal(rng, T::zero(), c.camera_joint_noise_std[j]);
            }
        } else {
            fresh[..l.noise_count].copy_from_slice(&s.errors[noise_at..noise_at + l.noise_count]);
        }
        let old_noise = &s.errors[noise_at..noise_at + l.noise_count];
        let mut out = *s;
        let lumped_noise = self.camera_arm().filter(|_| ctx.lumped_noise && frame_step);
        if let Some(a) = lumped_noise {
            let g_old = g(a, &ctx.previous, &ctx.fk_previous, old_noise);
            let slow = g_old.inverse() * pose_from_vector(&s.lumped);
            out.lumped = vector_from_pose(&slow);
        }
        for (k, x) in out.lumped.iter_mut().enumerate() {
            *x = rng::normal(rng, *x, c.lumped_walk_std[k] * scale);
        }
        if let Some(a) = lumped_noise {
            let g_new = g(a, &ctx.now, &ctx.fk_now, &fresh[..l.noise_count]);
            let now = g_new * pose_from_vector(&out.lumped);
            out.lumped = vector_from_pose(&now);
        }
        let e = &mut out.errors;
        for j in 0..l.tool_count {
            e[j] = rng::normal(rng, e[j], c.joint_walk_std[l.n_b + j] * scale);
        }
        for j in 0..l.camera_count {
            let i = l.tool_count + j;
            let noise = if l.noise_count > 0 { fresh[j] - old_noise[j] } else { T::zero() };
            e[i] = rng::normal(rng, e[i], c.camera_joint_walk_std[j] * scale) + noise;
        }
        e[noise_at..noise_at + l.noise_count].copy_from_slice(&fresh[..l.noise_count]);
        out
    }
}

/// `G(q, n) = (T^{c_b}_{b-})^-1 FK_c(q) FK_c(q + n)^-1 T^{c_b}_{b-}` (see `draw_step`).
fn g<T: Real, K: Kinematics<T>>(arm: &CameraArm<T, K>, q: &[T], fk_q: &Pose<T>, n: &[T]) -> Pose<T> {
    let mut qn: PerReading<T> = q.iter().copied().collect();
    for (x, d) in qn.iter_mut().zip(n) {
        *x += *d;
    }
    let b = arm.camera_base_from_base;
    b.inverse() * fk_q * arm.arm.chain(0, arm.arm.joint_count(), &qn).inverse() * b
}
