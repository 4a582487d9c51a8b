//! What the estimate says, read back: the corrected poses of the last
//! frame, the [`Correction`] a control loop applies at its own rate, the
//! estimate's fit to a frame (see `fit`), and the likelihood of any one
//! hypothesis (diagnostics).

use super::correction::{self, Correction, Corrector};
use super::frame::FrameData;
use super::kernel;
use super::lanes::Block;
use super::storage::{Particle, Particles};
use super::types::{Frame, StepError};
use super::{config::MAX_READINGS, fit, TrackerIn};
use crate::kinematics::{Kinematics, Link};
use crate::se3::{pose_from_vector, so3_exp, Pose};
use crate::Real;
use nalgebra::Vector3;

impl<T: Real, K: Kinematics<T> + Sync, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    /// The observation log-likelihood a frame gives one hypothesis: a
    /// Lumped Error `[w; b]` and the tracked joint errors in the mode's order.
    /// For diagnostics (is the truth more likely than the estimate?); the
    /// tracker is not changed.
    pub fn log_likelihood_of(&self, frame: &Frame<'_, T>, lumped: &[T; 6], errors: &[T]) -> Result<T, StepError> {
        let l = self.layout;
        if errors.len() != l.tool_count + l.camera_count {
            return Err(StepError::WrongReadingCount);
        }
        let m = self.model();
        let data = m.prepare(frame)?;
        let s: Particle<T, S> = particle_of(lumped, errors);
        let scores = kernel::evaluate(&m, &data, &Block::load(core::slice::from_ref(&s)));
        Ok(scores.log_likelihood.at(0))
    }

    /// The estimate's fit to a prepared frame (see [`fit`]).
    pub(super) fn estimate_fit(&self, data: &FrameData<T>) -> Option<T> {
        let e = &self.estimate;
        let s: Particle<T, S> = particle_of(&e.lumped, e.errors.get(..e.error_count).unwrap_or(&[]));
        // One correction for every link the fit asks about.
        let c = self.correction();
        fit::estimate_fit(&self.model(), data, &s, |link| self.at_last_frame(&c, Some(link)))
    }

    /// What the estimate corrects, as a value a control loop keeps and
    /// applies to newer readings with a [`Corrector`] (poses at the
    /// controller's rate, between frames): zero before the first frame.
    pub fn correction(&self) -> Correction<T, S> {
        let e = &self.estimate;
        let count = self.layout.tool_count + self.layout.camera_count;
        if self.last_joints.is_empty() {
            return Correction::none(count);
        }
        let mut errors = [T::zero(); S];
        for (o, x) in errors.iter_mut().zip(e.joint_errors().iter().take(count)) {
            *o = *x;
        }
        let mut camera_readings = [T::zero(); MAX_READINGS];
        for (o, x) in camera_readings.iter_mut().zip(self.last_camera_joints.iter()) {
            *o = *x;
        }
        let camera_count = self.last_camera_joints.len().min(MAX_READINGS);
        Correction { lumped: e.lumped, errors, error_count: count.min(S), camera_readings, camera_count, started: true }
    }

    /// The robot's kinematics and the camera's mount, for applying
    /// [`TrackerIn::correction`]s to readings on another thread.
    pub fn corrector(&self) -> Corrector<T, K>
    where
        K: Clone,
    {
        Corrector::new(self.scene.robot.clone(), self.scene.mount.clone(), self.layout)
    }

    /// The tracked camera-from-end-effector pose for the last frame's readings
    /// (rig frame); `None` before the first frame.
    pub fn camera_from_end_effector(&self) -> Option<Pose<T>> {
        self.at_last_frame(&self.correction(), None)
    }

    /// The tracked camera-from-link pose for the last frame's readings;
    /// `None` before the first frame or for a link before frame n_b.
    pub fn camera_from_link(&self, link: Link) -> Option<Pose<T>> {
        self.at_last_frame(&self.correction(), Some(link))
    }

    /// The pose of `link` (`None`: the end effector) under `c` at the last
    /// frame's readings; `None` before the first frame.
    fn at_last_frame(&self, c: &Correction<T, S>, link: Option<Link>) -> Option<Pose<T>> {
        if self.last_joints.is_empty() {
            return None;
        }
        let s = &self.scene;
        correction::pose(&s.robot, &s.mount, self.layout, c, &self.last_joints, &self.last_camera_joints, link).ok()
    }

    /// The tracked Lumped Error as a pose.
    pub fn lumped_pose(&self) -> Pose<T> {
        pose_from_vector(&self.estimate.lumped)
    }

    /// The calibrated camera-from-base transform of the last frame, with the
    /// estimated Lumped Error: the virtual base `T^c_{b-} T_L` the control
    /// helpers of Appendix "Previous Works" work in.
    pub fn camera_from_virtual_base(&self) -> Option<Pose<T>> {
        if self.last_joints.is_empty() {
            return None;
        }
        let (s, c) = (&self.scene, self.correction());
        let parts = correction::corrected(&s.robot, &s.mount, self.layout, &c, &self.last_joints, &self.last_camera_joints).ok()?;
        Some(parts.camera_from_base * parts.lumped)
    }
}

/// A particle with Lumped Error `[w; b]` (axis-angle, translation) and
/// tracked errors `errors` (the rest zero).
fn particle_of<T: Real, const S: usize>(lumped: &[T; 6], errors: &[T]) -> Particle<T, S> {
    let q = so3_exp(&Vector3::new(lumped[0], lumped[1], lumped[2]));
    let mut s = Particle { pose: [q.w, q.i, q.j, q.k, lumped[3], lumped[4], lumped[5]], errors: [T::zero(); S] };
    for (o, e) in s.errors.iter_mut().zip(errors) {
        *o = *e;
    }
    s
}
