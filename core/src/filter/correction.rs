//! Corrected poses at the controller's rate, between image frames.
//!
//! A controller reads its joints every millisecond; images come at 30-60
//! Hz. What a step learns, the Lumped Error `T_L` and the tracked joint
//! errors `e`, changes only at frames, so between them the corrected pose of
//! eq:final_estimation_equation,
//! `T^c_e = T^c_{b-}(q~^c + e^c) T_L FK_{0..n_b}(q~) FK_{n_b..n}(q~ + e)`,
//! only needs the newest readings `q~` (and `q~^c` on a camera arm): forward
//! kinematics, no particles.
//!
//! The pieces are split so that a control thread never touches a tracker
//! another thread is stepping: a [`Corrector`] (the robot's kinematics and
//! the camera's mount, copied once from the tracker, never changed) and a
//! [`Correction`] (a small `Copy` value a step hands out:
//! [`TrackerIn::correction`](super::TrackerIn::correction)). The stepping
//! thread passes each new `Correction` over; the control thread calls
//! [`Corrector::camera_from_end_effector`] with it every tick. The call
//! allocates nothing, takes no lock and costs the same every time (one chain
//! of forward kinematics).
//!
//! Latency: a frame's readings should be those at the image's exposure
//! (the step weighs the image against them); the correction is then applied
//! to whatever tool readings are newest, which is right as long as the
//! errors drift slowly compared with the image's age (the Lumped Error
//! model's premise). For a camera on an arm see [`Correction::camera_joints`].

use super::config::{PerReading, MAX_READINGS};
use super::layout::Layout;
use crate::kinematics::{Kinematics, Link};
use crate::lumped::Mount;
use crate::se3::{pose_from_vector, Pose};
use crate::Real;

/// What a step learned, as a value a control loop keeps: the Lumped Error
/// and the tracked joint errors of the estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction<T, const S: usize> {
    /// Lumped Error `[w; b]` (axis-angle rad, translation m), as
    /// [`Estimate::lumped`](super::Estimate::lumped).
    pub lumped: [T; 6],
    /// Tracked joint errors: the tool's tracked readings, then the camera
    /// arm's; only the first `error_count` are meaningful.
    pub errors: [T; S],
    /// How many entries of `errors` are tracked.
    pub error_count: usize,
    /// The camera-arm readings of the frame the correction was made at
    /// (first `camera_count`; none for a stationary camera). See
    /// [`Correction::camera_joints`].
    pub camera_readings: [T; MAX_READINGS],
    /// How many entries of `camera_readings` there are.
    pub camera_count: usize,
    /// Whether the tracker had taken a frame. Before that the correction is
    /// zero: the poses it gives are calibration only.
    pub started: bool,
}

impl<T: Real, const S: usize> Correction<T, S> {
    /// No correction at all (calibration only) for a layout tracking
    /// `error_count` errors.
    pub fn none(error_count: usize) -> Self {
        let z = T::zero();
        Correction { lumped: [z; 6], errors: [z; S], error_count: error_count.min(S), camera_readings: [z; MAX_READINGS], camera_count: 0, started: false }
    }

    /// The tracked joint errors.
    pub fn joint_errors(&self) -> &[T] {
        self.errors.get(..self.error_count).unwrap_or(&self.errors)
    }

    /// The camera-arm readings of the correction's frame. With the camera
    /// on an arm, pass these as a pose call's `camera_joints` to keep the
    /// camera where the frame's image put it: right while the camera arm
    /// holds still between frames, and the better choice when its readings
    /// carry white noise (the paper's eq:simulated_joint_noise_2, which
    /// the tracker estimates per frame, so that the correction is tied to
    /// that frame's readings): newer noisy readings would add their noise
    /// to every pose (on the sample `psm_eye_in_hand_seed1`, 1.1 mm against
    /// 2.9 mm at the next frame's readings). Pass the newest readings while the camera arm moves.
    pub fn camera_joints(&self) -> &[T] {
        self.camera_readings.get(..self.camera_count).unwrap_or(&self.camera_readings)
    }
}

/// Why a pose was not computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseError {
    /// `joints` does not have one entry per tool reading.
    WrongReadingCount,
    /// `camera_joints` does not have one entry per camera-arm reading.
    WrongCameraReadingCount,
    /// The correction tracks another number of errors than this corrector's
    /// tracker (it came from a tracker in another configuration).
    WrongCorrection,
    /// A reading or the correction is NaN or infinite, or the pose would be.
    NotFinite,
    /// The link is before frame n_b (the Lumped Error says nothing about
    /// it) or not on the robot.
    NoSuchLink,
}

/// Applies a [`Correction`] to readings: the robot's kinematics and the
/// camera's mount, copied from a tracker once
/// ([`TrackerIn::corrector`](super::TrackerIn::corrector)).
#[derive(Debug, Clone, PartialEq)]
pub struct Corrector<T: Real, K> {
    robot: K,
    mount: Mount<T, K>,
    layout: Layout,
}

impl<T: Real, K: Kinematics<T>> Corrector<T, K> {
    pub(super) fn new(robot: K, mount: Mount<T, K>, layout: Layout) -> Self {
        Corrector { robot, mount, layout }
    }

    /// Tool readings a pose call takes.
    pub fn reading_count(&self) -> usize {
        self.robot.reading_count()
    }

    /// Camera-arm readings a pose call takes (0 for a stationary camera).
    pub fn camera_reading_count(&self) -> usize {
        self.mount.camera_reading_count()
    }

    /// Tracked errors a [`Correction`] for this corrector carries.
    pub fn error_count(&self) -> usize {
        self.layout.tool_count + self.layout.camera_count
    }

    /// The camera-from-end-effector pose (rig frame) for readings `joints`
    /// (and `camera_joints` on a camera arm; empty otherwise) under
    /// `correction`.
    pub fn camera_from_end_effector<const S: usize>(&self, correction: &Correction<T, S>, joints: &[T], camera_joints: &[T]) -> Result<Pose<T>, PoseError> {
        pose(&self.robot, &self.mount, self.layout, correction, joints, camera_joints, None)
    }

    /// The camera-from-link pose for `link` (frame n_b or later, or a
    /// branch) under `correction`, as [`Corrector::camera_from_end_effector`].
    pub fn camera_from_link<const S: usize>(
        &self,
        correction: &Correction<T, S>,
        joints: &[T],
        camera_joints: &[T],
        link: Link,
    ) -> Result<Pose<T>, PoseError> {
        pose(&self.robot, &self.mount, self.layout, correction, joints, camera_joints, Some(link))
    }
}

/// The corrected pose of `link` (`None`: the end effector) on borrowed
/// parts: the [`Corrector`]'s calls and the tracker's own queries.
pub(super) fn pose<T: Real, K: Kinematics<T>, const S: usize>(
    robot: &K,
    mount: &Mount<T, K>,
    layout: Layout,
    correction: &Correction<T, S>,
    joints: &[T],
    camera_joints: &[T],
    link: Option<Link>,
) -> Result<Pose<T>, PoseError> {
    let c = corrected(robot, mount, layout, correction, joints, camera_joints)?;
    let (n_b, base, lumped, q) = (layout.n_b, &c.camera_from_base, &c.lumped, &c.q);
    let pose = match link {
        None => crate::lumped::camera_from_end_effector(base, lumped, robot, n_b, q),
        Some(l) => crate::lumped::camera_from_link(base, lumped, robot, n_b, q, l).ok_or(PoseError::NoSuchLink)?,
    };
    finite(pose)
}

/// The tool readings with their tracked errors added (from n_b on), the
/// camera-from-base transform at the camera readings with theirs, and the
/// Lumped Error as a pose.
pub(super) fn corrected<T: Real, K: Kinematics<T>, const S: usize>(
    robot: &K,
    mount: &Mount<T, K>,
    l: Layout,
    c: &Correction<T, S>,
    joints: &[T],
    camera_joints: &[T],
) -> Result<Corrected<T>, PoseError> {
    if joints.len() != robot.reading_count() {
        return Err(PoseError::WrongReadingCount);
    }
    if camera_joints.len() != mount.camera_reading_count() {
        return Err(PoseError::WrongCameraReadingCount);
    }
    if c.error_count != l.tool_count + l.camera_count {
        return Err(PoseError::WrongCorrection);
    }
    let all_finite = |x: &[T]| x.iter().all(|v| v.is_finite());
    if !(all_finite(joints) && all_finite(camera_joints) && all_finite(&c.lumped) && all_finite(c.joint_errors())) {
        return Err(PoseError::NotFinite);
    }
    let e = c.joint_errors();
    let mut q = super::config::per_reading(joints);
    for (x, d) in l.tool_readings_mut(&mut q).iter_mut().zip(l.tool(e)) {
        *x += *d;
    }
    let mut qc = super::config::per_reading(camera_joints);
    for (x, d) in qc.iter_mut().zip(l.camera(e)) {
        *x += *d;
    }
    Ok(Corrected { q, camera_from_base: mount.camera_from_base(&qc), lumped: pose_from_vector(&c.lumped) })
}

/// What [`corrected`] gives.
pub(super) struct Corrected<T: Real> {
    /// The tool readings with their tracked errors added.
    pub q: PerReading<T>,
    /// The camera-from-base transform at the corrected camera readings.
    pub camera_from_base: Pose<T>,
    /// The Lumped Error.
    pub lumped: Pose<T>,
}

/// `pose`, unless a reading far out of range made it NaN or infinite.
fn finite<T: Real>(pose: Pose<T>) -> Result<Pose<T>, PoseError> {
    let m = pose.to_homogeneous();
    if m.iter().all(|v| v.is_finite()) {
        Ok(pose)
    } else {
        Err(PoseError::NotFinite)
    }
}
