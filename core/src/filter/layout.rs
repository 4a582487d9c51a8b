//! Which readings carry tracked errors, checked once at set-up, and the
//! slices of a state or a per-reading list that belong to each part.

use super::config::{Config, Mode, MAX_READINGS};
use super::types::{Scene, SetupError, MAX_LENGTH};
use crate::kinematics::{Kinematics, MAX_JOINTS};
use crate::lumped::Mount;
use crate::se3::Pose;
use crate::Real;

/// Which readings carry tracked errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Layout {
    /// The n_b the model is evaluated at (0 under All Unknowns).
    pub n_b: usize,
    /// Tool readings tracked: `n_b..n_b + tool_count` (all from n_b on, or none).
    pub tool_count: usize,
    /// Camera-arm readings tracked (All Unknowns on an arm), all or none.
    pub camera_count: usize,
    /// Camera-arm readings whose white noise each particle carries (see
    /// `motion`); stored after the tracked errors.
    pub noise_count: usize,
}

/// `x[at..at + len]`, or empty if that is out of range.
///
/// Every list the tracker indexes by its layout has been checked against it
/// at setup ([`Layout::check`], `Config::validate`), so this never cuts
/// anything short. It exists because the compiler cannot see those checks:
/// plain indexing would leave a panic path in the firmware build (see the
/// `panic-never` feature of lumped-ffi).
pub(super) fn part<X>(x: &[X], at: usize, len: usize) -> &[X] {
    x.get(at..at.saturating_add(len)).unwrap_or(&[])
}

/// [`part`], mutable.
pub(super) fn part_mut<X>(x: &mut [X], at: usize, len: usize) -> &mut [X] {
    x.get_mut(at..at.saturating_add(len)).unwrap_or(&mut [])
}

/// [`SetupError::TooLarge`] unless every length of the scene is within
/// [`MAX_LENGTH`]: the robots' link frames and end effectors at zero
/// readings (which covers their DH lengths and offsets), the features, the
/// cameras and the mount.
fn bounded_lengths<T: Real, K: Kinematics<T>>(scene: &Scene<T, K>) -> Result<(), SetupError> {
    let max = T::of(MAX_LENGTH);
    let short = |p: &Pose<T>| p.translation.vector.norm() <= max;
    let check = |ok: bool, part: &'static str| if ok { Ok(()) } else { Err(SetupError::TooLarge(part)) };
    let chain_ok = |k: &K| {
        let zeros = [T::zero(); MAX_READINGS];
        let q = zeros.get(..k.reading_count()).unwrap_or(&zeros);
        (0..=k.joint_count()).all(|j| short(&k.chain(0, j, q))) && short(&k.end_effector_pose(0, q))
    };
    check(chain_ok(&scene.robot), "robot")?;
    let m = &scene.model;
    let near = |v: &nalgebra::Vector3<T>| v.norm() <= max;
    let features = m.points.iter().all(|p| near(&p.position))
        && m.cylinders.iter().all(|c| near(&c.point) && c.radius <= max)
        && m.keypoints.iter().all(|k| near(&k.position));
    check(features, "features")?;
    check(scene.rig.cameras().iter().all(|c| short(&c.camera_from_rig)), "cameras.camera_from_rig")?;
    match &scene.mount {
        Mount::Stationary { camera_from_base } => check(short(camera_from_base), "camera_from_base"),
        Mount::OnArm(a) => {
            check(chain_ok(&a.arm), "camera_arm")?;
            check(short(&a.camera_from_last_link), "camera_arm.camera_from_last_link")?;
            check(short(&a.camera_base_from_base), "camera_base_from_base")
        }
    }
}

impl Layout {
    /// Checks a scene and settings and works out the layout for state capacity `s`.
    pub fn check<T: Real, K: Kinematics<T>>(scene: &Scene<T, K>, config: &Config<T>, s: usize) -> Result<Self, SetupError> {
        let robot = &scene.robot;
        if scene.rig.cameras().is_empty() {
            return Err(SetupError::NoCameras);
        }
        if scene.n_b > robot.joint_count() {
            return Err(SetupError::NbOutOfRange);
        }
        let readings = robot.reading_count();
        let cam_readings = scene.mount.camera_reading_count();
        if readings > MAX_READINGS || cam_readings > MAX_READINGS || robot.joint_count() > MAX_JOINTS {
            return Err(SetupError::TooManyReadings);
        }
        scene.model.check_links(robot).map_err(SetupError::Feature)?;
        if scene.model.first_visible_frame(robot) < scene.n_b {
            return Err(SetupError::FeatureBeforeNb);
        }
        bounded_lengths(scene)?;
        config.validate(readings, cam_readings).map_err(SetupError::Config)?;
        let noise_count = if config.camera_joint_noise_std.is_empty() { 0 } else { cam_readings };
        let (n_b, tool_count, camera_count) = match config.mode {
            Mode::Lumped => (scene.n_b, 0, 0),
            Mode::LumpedJoints => (scene.n_b, readings - scene.n_b, 0),
            Mode::AllUnknowns => (0, readings, cam_readings),
        };
        let layout = Layout { n_b, tool_count, camera_count, noise_count };
        if layout.state_len() > s {
            return Err(SetupError::StateCapacity);
        }
        Ok(layout)
    }

    /// Entries of a state's error list in use.
    pub fn state_len(self) -> usize {
        self.tool_count + self.camera_count + self.noise_count
    }

    /// Whether each particle has its own camera pose: tracked camera-arm
    /// errors (All Unknowns) or camera-reading noise.
    pub fn camera_per_particle(self) -> bool {
        self.camera_count + self.noise_count > 0
    }

    /// A state's tracked tool errors (or a per-state list in that order).
    pub fn tool<X>(self, e: &[X]) -> &[X] {
        part(e, 0, self.tool_count)
    }
    /// [`Layout::tool`], mutable.
    pub fn tool_mut<X>(self, e: &mut [X]) -> &mut [X] {
        part_mut(e, 0, self.tool_count)
    }
    /// A state's tracked camera-arm errors.
    pub fn camera<X>(self, e: &[X]) -> &[X] {
        part(e, self.tool_count, self.camera_count)
    }
    /// [`Layout::camera`], mutable.
    pub fn camera_mut<X>(self, e: &mut [X]) -> &mut [X] {
        part_mut(e, self.tool_count, self.camera_count)
    }
    /// A state's camera-reading noise.
    pub fn noise<X>(self, e: &[X]) -> &[X] {
        part(e, self.tool_count + self.camera_count, self.noise_count)
    }
    /// [`Layout::noise`], mutable.
    pub fn noise_mut<X>(self, e: &mut [X]) -> &mut [X] {
        part_mut(e, self.tool_count + self.camera_count, self.noise_count)
    }
    /// The tracked tool readings' entries of a per-reading list (readings
    /// n_b.., or the settings for them).
    pub fn tool_readings<X>(self, x: &[X]) -> &[X] {
        part(x, self.n_b, self.tool_count)
    }
    /// [`Layout::tool_readings`], mutable.
    pub fn tool_readings_mut<X>(self, x: &mut [X]) -> &mut [X] {
        part_mut(x, self.n_b, self.tool_count)
    }
}
