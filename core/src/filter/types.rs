//! The filter's inputs and outputs: the scene, one frame of input, errors,
//! diagnostics and the estimate.

use super::config::{ConfigError, MAX_READINGS};
use crate::camera::Rig;
use crate::features::{FeatureError, ToolModel};
use crate::lumped::Mount;
use crate::Real;

/// The most detections of one kind one camera may report in a frame.
pub const MAX_DETECTIONS: usize = 32;

/// The largest length anywhere in a scene or a reading, in metres: every
/// translation of the calibration and the mount, every link frame of a
/// robot at zero readings, every feature position and radius, every
/// prismatic reading. A kilometre is beyond any robot or camera, and keeps
/// the products of a step finite in f32 (a translation of 1e38 m, finite in
/// f32, made the estimate infinite: found by fuzzing the blob).
pub const MAX_LENGTH: f64 = 1e3;

/// What the tracker looks at: the robot, its features, the cameras and where
/// they are mounted, and n_b (joints 1..n_b never appear in the images).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene<T: Real, K> {
    /// The tracked robot's kinematics.
    pub robot: K,
    /// Its features.
    pub model: ToolModel<T>,
    /// The calibrated cameras.
    pub rig: Rig<T>,
    /// Stationary camera or camera on an arm.
    pub mount: Mount<T, K>,
    /// The paper's n_b.
    pub n_b: usize,
}

/// A labelled keypoint detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeypointDetection<T> {
    /// The label, matched against [`crate::features::Keypoint::id`].
    pub id: u32,
    /// Pixel `[u, v]`.
    pub uv: [T; 2],
    /// Detector confidence eta in [0, 1].
    pub confidence: T,
}

/// One camera's detections in a frame; any list may be empty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraObservations<'a, T> {
    /// Unassociated point detections `[u, v]` (may include false ones).
    pub points: &'a [[T; 2]],
    /// Hough lines `[rho, phi]` (any `phi`; folded into `[0, pi)`).
    pub edges: &'a [[T; 2]],
    /// Labelled keypoints.
    pub keypoints: &'a [KeypointDetection<T>],
}

impl<T> Default for CameraObservations<'_, T> {
    fn default() -> Self {
        Self { points: &[], edges: &[], keypoints: &[] }
    }
}

/// One frame of input.
///
/// `Frame { joints: &q, ..Default::default() }` is a frame with readings
/// only (no time, nothing seen).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame<'a, T> {
    /// The tool's readings q~ (jaw last).
    pub joints: &'a [T],
    /// The camera arm's readings (empty for a stationary camera).
    pub camera_joints: &'a [T],
    /// Detections per camera, in rig order; fewer lists than cameras means
    /// the rest saw nothing.
    pub cameras: &'a [CameraObservations<'a, T>],
    /// When the frame was taken, in seconds on any clock that does not go
    /// back (the sequence format's `t`), or `None`. Always `f64`, whatever
    /// the tracker's precision, so that a clock's reading (seconds since
    /// 1970, say) keeps its resolution: only differences are used. With
    /// times, frames must come in increasing time (else
    /// [`StepError::TimeNotIncreasing`]) and the random walk spreads with
    /// the time since the last frame: its variance is
    /// `dt / Config::frame_period` times the per-frame one (a Wiener
    /// process), so dropped frames and uneven rates are tracked as what they
    /// are. A frame without a time counts as one frame period.
    pub time: Option<f64>,
}

impl<T> Default for Frame<'_, T> {
    fn default() -> Self {
        Self { joints: &[], camera_joints: &[], cameras: &[], time: None }
    }
}

/// Why a tracker could not be set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetupError {
    /// The rig has no camera.
    NoCameras,
    /// n_b exceeds the robot's joint count.
    NbOutOfRange,
    /// A feature sits on a link before frame n_b, which the Lumped Error cannot place.
    FeatureBeforeNb,
    /// A feature names a link the robot does not have.
    Feature(FeatureError),
    /// The configuration is invalid.
    Config(ConfigError),
    /// The configuration tracks more joint errors than the state capacity `S`.
    StateCapacity,
    /// The robot has more readings than [`super::MAX_READINGS`].
    TooManyReadings,
    /// The particle count is 0 or above the capacity `N`.
    ParticleCount,
    /// A length in the named part of the scene exceeds [`MAX_LENGTH`].
    TooLarge(&'static str),
}

/// Why a frame was refused. A refused frame leaves the tracker untouched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepError {
    /// `joints` does not have one entry per tool reading.
    WrongReadingCount,
    /// `camera_joints` does not have one entry per camera-arm reading.
    WrongCameraReadingCount,
    /// A reading or detection is NaN or infinite.
    NotFinite,
    /// More observation lists than cameras.
    TooManyCameras,
    /// More than [`MAX_DETECTIONS`] detections of one kind in one camera.
    TooManyDetections,
    /// A keypoint confidence is outside [0, 1].
    InvalidConfidence,
    /// A reading (of the tool or of the camera's arm) is outside its
    /// robot's [`Kinematics::reading_limits`](crate::kinematics::Kinematics::reading_limits)
    /// by more than [`LIMIT_MARGIN`](crate::kinematics::LIMIT_MARGIN) of the range.
    OutsideLimits,
    /// The frame's time is not after the last accepted frame's (or is NaN
    /// or infinite).
    TimeNotIncreasing,
    /// A likelihood of the camera's shake ([`CameraNoise`],
    /// [`Tracker::weigh_by_noise`](super::Tracker::weigh_by_noise)) for a
    /// tracker that draws no camera-reading noise, whose last step did not
    /// weigh its frame or that was weighed for it already, or that does
    /// not fit it: its count, a mean that is not finite, a deviation that
    /// is not positive.
    InvalidNoiseLikelihood,
}

impl core::fmt::Display for SetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NoCameras => write!(f, "the rig has no camera"),
            Self::NbOutOfRange => write!(f, "n_b exceeds the robot's joint count"),
            Self::FeatureBeforeNb => write!(f, "a feature sits on a link before frame n_b, which the Lumped Error cannot place"),
            Self::Feature(e) => write!(f, "a feature is invalid ({e:?})"),
            Self::Config(e) => write!(f, "{e}"),
            Self::StateCapacity => write!(f, "the configuration tracks more joint errors than the tracker has room for"),
            Self::TooManyReadings => write!(f, "the robot has more readings than {}", super::MAX_READINGS),
            Self::ParticleCount => write!(f, "the particle count is 0 or above the tracker's capacity"),
            Self::TooLarge(part) => write!(f, "{part}: a length beyond {MAX_LENGTH} m"),
        }
    }
}

/// The sentence the CLI, the Python package and the docs give for a refused
/// frame; `{:?}` gives the variant's name.
impl core::fmt::Display for StepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let why = match self {
            Self::WrongReadingCount => "joints: not one reading per tool reading",
            Self::WrongCameraReadingCount => "camera_joints: not one reading per camera-arm reading",
            Self::NotFinite => "a reading or detection is NaN or infinite",
            Self::TooManyCameras => "more observation lists than cameras",
            Self::TooManyDetections => "more detections of one kind in one camera than the tracker takes",
            Self::InvalidConfidence => "a keypoint confidence is outside [0, 1]",
            Self::OutsideLimits => "a reading is outside its joint's limits",
            Self::TimeNotIncreasing => "the frame's time is not after the last accepted frame's",
            Self::InvalidNoiseLikelihood => "the camera-shake likelihood does not fit the tracker (no camera-reading noise; no frame weighed, or weighed by the shake already; its count; a mean not finite or a deviation not positive)",
        };
        write!(f, "{why} ({self:?})")
    }
}

/// A Gaussian over one frame's camera-arm reading noise (the camera's
/// shake, `filter::motion`), independent per reading (rad, or m for a
/// prismatic reading): the settings' prior
/// ([`Tracker::noise_prior`](super::Tracker::noise_prior)), what the
/// particles carry after a step
/// ([`Tracker::camera_noise`](super::Tracker::camera_noise)), or a
/// likelihood from other tools' frames
/// ([`Tracker::weigh_by_noise`](super::Tracker::weigh_by_noise),
/// `multi::shake_of_others`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraNoise<T> {
    /// Mean per camera-arm reading; the first `count` count.
    pub mean: [T; MAX_READINGS],
    /// Standard deviation per camera-arm reading; the first `count` count.
    pub std: [T; MAX_READINGS],
    /// The camera arm's reading count.
    pub count: usize,
}

impl<T: Real> CameraNoise<T> {
    /// `N(0, diag(std^2))` over `std.len()` readings (at most
    /// [`MAX_READINGS`]; the rest are left out).
    pub fn centred(std: &[T]) -> Self {
        let mut out = CameraNoise { mean: [T::zero(); MAX_READINGS], std: [T::zero(); MAX_READINGS], count: std.len().min(MAX_READINGS) };
        for (o, s) in out.std.iter_mut().zip(std) {
            *o = *s;
        }
        out
    }

    /// The means that count.
    pub fn means(&self) -> &[T] {
        self.mean.get(..self.count).unwrap_or(&self.mean)
    }

    /// The deviations that count.
    pub fn deviations(&self) -> &[T] {
        self.std.get(..self.count).unwrap_or(&self.std)
    }
}

/// What happened in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics<T> {
    /// Effective sample size after the update, before any re-sampling.
    pub effective_particles: T,
    /// `ln` of the weighted mean likelihood of the frame (relative: the
    /// observation models are unnormalised). 0 when nothing was observed.
    pub log_likelihood: T,
    /// Points associated by the best particle, over all cameras.
    pub points_associated: u16,
    /// Edges associated by the best particle.
    pub edges_associated: u16,
    /// Keypoints with a projection for the best particle.
    pub keypoints_used: u16,
    /// Whether the particles were re-sampled.
    pub resampled: bool,
    /// Update stages used (1: the frame was applied at once; 0: no update).
    pub stages: u8,
    /// Whether any feature updated the weights (false: predicted only).
    pub updated: bool,
    /// Detections skipped: points/keypoints outside the image, unknown keypoint
    /// ids, keypoints of confidence 0, a second detection of one keypoint id.
    pub skipped_detections: u16,
    /// Whether the tool is reported lost: [`super::Config::lost_after`]
    /// frames in a row associated nothing, or the estimate's average fit is
    /// poor (`poor_fit`).
    pub lost: bool,
    /// The estimate's fit to this frame, in [0, 1]: the share of the
    /// features it should explain that it does (see [`super::fit`]); 1 when
    /// the frame offers too little to judge or did not update.
    pub fit: T,
    /// The fit averaged over about `lost_after` frames is below
    /// [`super::fit::FIT_LOST`]: the estimate does not explain the images
    /// (a converged wrong mode), and the tool is reported lost.
    pub poor_fit: bool,
    /// Whether the frame's readings were set aside as a glitch (see
    /// `Config::reading_jump`): the step predicted from the last accepted
    /// readings, and the estimate's poses use those.
    pub outlier_readings: bool,
}

impl<T: Real> Diagnostics<T> {
    pub(super) fn empty(skipped: u16) -> Self {
        Self {
            effective_particles: T::zero(),
            log_likelihood: T::zero(),
            points_associated: 0,
            edges_associated: 0,
            keypoints_used: 0,
            resampled: false,
            stages: 0,
            updated: false,
            skipped_detections: skipped,
            lost: false,
            fit: T::one(),
            poor_fit: false,
            outlier_readings: false,
        }
    }
}

/// The tracked estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate<T, const S: usize> {
    /// Lumped Error `[w; b]` (axis-angle rad, translation m); under All
    /// Unknowns the base-to-camera (or base-to-base) error.
    pub lumped: [T; 6],
    /// Tracked joint errors: the tool's tracked readings, then the camera
    /// arm's; only the first `error_count` are meaningful.
    pub errors: [T; S],
    /// How many entries of `errors` are tracked.
    pub error_count: usize,
    /// The particle with the highest weight: its Lumped Error.
    pub best_lumped: [T; 6],
    /// The particle with the highest weight: its tracked joint errors.
    pub best_errors: [T; S],
}

impl<T: Real, const S: usize> Estimate<T, S> {
    /// The tracked joint errors.
    pub fn joint_errors(&self) -> &[T] {
        self.errors.get(..self.error_count).unwrap_or(&self.errors)
    }
}
