//! The C-visible types: status codes, constants and plain structs.

use lumped::{Config, Diagnostics};

/// Particle capacity of a tracker (the `particles` of a `LumpedConfig` may be less).
#[cfg(not(feature = "embedded"))]
pub const LUMPED_MAX_PARTICLES: usize = 2048;
/// Particle capacity of a tracker in the firmware variant (feature
/// `embedded`, `LUMPED_EMBEDDED` in C).
#[cfg(feature = "embedded")]
pub const LUMPED_MAX_PARTICLES: usize = 256;
/// Most particles of a heap tracker (`lumped_tracker_new*`, hosted builds):
/// its particles have their own allocation, sized for the count in use
/// (about 200 bytes each at f64, with 16 joint-error states).
pub const LUMPED_MAX_HEAP_PARTICLES: usize = 2_000_000;
/// Joint-error state capacity (tool and camera-arm readings, camera noise).
pub const LUMPED_MAX_STATE: usize = 16;
/// Most readings of one robot: serial joints plus a jaw.
pub const LUMPED_MAX_READINGS: usize = 13;
/// Most serial joints of one robot.
pub const LUMPED_MAX_JOINTS: usize = 12;
/// Most cameras in a rig.
pub const LUMPED_MAX_CAMERAS: usize = 4;
/// Most detections of one kind per camera and frame.
pub const LUMPED_MAX_DETECTIONS: usize = 32;
/// Link code of a symmetric gripper's left jaw (links k >= 0 are frames).
pub const LUMPED_LINK_JAW_LEFT: i32 = -1;
/// Link code of a symmetric gripper's right jaw.
pub const LUMPED_LINK_JAW_RIGHT: i32 = -2;
/// Link code of the end effector (for `lumped_tracker_forward_kinematics`).
pub const LUMPED_LINK_END_EFFECTOR: i32 = -3;

const _: () = {
    assert!(LUMPED_MAX_READINGS == lumped::filter::MAX_READINGS);
    assert!(LUMPED_MAX_JOINTS == lumped::kinematics::MAX_JOINTS);
    assert!(LUMPED_MAX_CAMERAS == lumped::camera::MAX_CAMERAS);
    assert!(LUMPED_MAX_DETECTIONS == lumped::filter::MAX_DETECTIONS);
};

/// What a call returned. Every function returns one; outputs are written
/// only with `LUMPED_STATUS_OK`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LumpedStatus {
    /// Success.
    Ok = 0,
    /// A required pointer was NULL.
    NullPointer = 1,
    /// A pointer is not aligned for its type.
    Misaligned = 2,
    /// The tracker pointer is not a live tracker.
    InvalidHandle = 3,
    /// A length or count does not fit (wrong reading count, too many cameras).
    InvalidLength = 4,
    /// A number is NaN or infinite.
    NotFinite = 5,
    /// A 4x4 or 3x3 matrix is not a rigid transform / rotation.
    NotRigid = 6,
    /// An argument is out of range (mode, link, joint kind, particle count, a setting).
    InvalidArgument = 7,
    /// An output buffer or caller memory is too small.
    BufferTooSmall = 8,
    /// The scene cannot be tracked (no camera, features before n_b, n_b too large...).
    Setup = 9,
    /// More than `LUMPED_MAX_DETECTIONS` detections of one kind in one camera.
    TooManyDetections = 10,
    /// A keypoint confidence is outside [0, 1].
    InvalidConfidence = 11,
    /// No frame has been accepted yet, so there is no pose to give.
    NoFrameYet = 12,
    /// A JSON text or file could not be read (hosted builds).
    Parse = 13,
    /// An internal error was caught before it could reach C (a bug: please report).
    Panic = 14,
    /// A reading is outside its joint's limits (from the robot's files) by
    /// more than `LUMPED_LIMIT_MARGIN` of the range: the frame is refused.
    OutsideLimits = 15,
    /// `lumped_tracker_free` on a tracker from `lumped_tracker_init`: its
    /// memory is the caller's, nothing was freed.
    CallerMemory = 16,
    /// The frame has a time (`has_time`) that is not after the last
    /// accepted frame's, or is NaN or infinite: the frame is refused.
    TimeNotIncreasing = 17,
}

/// How far outside its joint limits a reading may be, as a fraction of the
/// limits' range, before a frame is refused (`LUMPED_STATUS_OUTSIDE_LIMITS`).
pub const LUMPED_LIMIT_MARGIN: f64 = 0.05;
// Written as a literal for cbindgen; the core's value is the one that acts.
const _: () = assert!(LUMPED_LIMIT_MARGIN == lumped::kinematics::LIMIT_MARGIN);

impl LumpedStatus {
    /// The status for an integer code from C.
    pub fn from_code(c: i32) -> Option<Self> {
        use LumpedStatus::*;
        [Ok, NullPointer, Misaligned, InvalidHandle, InvalidLength, NotFinite, NotRigid, InvalidArgument, BufferTooSmall, Setup, TooManyDetections, InvalidConfidence, NoFrameYet, Parse, Panic, OutsideLimits, CallerMemory, TimeNotIncreasing]
            .into_iter()
            .find(|s| *s as i32 == c)
    }

    /// A NUL-terminated message.
    pub fn message(self) -> &'static str {
        use LumpedStatus::*;
        match self {
            Ok => "ok\0",
            NullPointer => "a required pointer is NULL\0",
            Misaligned => "a pointer is not aligned for its type\0",
            InvalidHandle => "not a live tracker\0",
            InvalidLength => "a length or count does not fit\0",
            NotFinite => "a number is NaN or infinite\0",
            NotRigid => "a matrix is not a rigid transform\0",
            InvalidArgument => "an argument is out of range\0",
            BufferTooSmall => "a buffer is too small\0",
            Setup => "the scene or settings cannot be tracked\0",
            TooManyDetections => "too many detections of one kind in one camera\0",
            InvalidConfidence => "a keypoint confidence is outside [0, 1]\0",
            NoFrameYet => "no frame has been accepted yet\0",
            Parse => "a JSON text or file could not be read\0",
            Panic => "internal error (please report)\0",
            OutsideLimits => "a reading is outside its joint limits\0",
            CallerMemory => "the tracker is in caller memory: nothing to free\0",
            TimeNotIncreasing => "the frame's time is not after the last frame's\0",
        }
    }
}

/// The paper's particle filter configurations.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LumpedMode {
    /// Lumped Error only (6 states).
    Lumped = 0,
    /// Lumped Error and the observable joints' errors.
    LumpedJoints = 1,
    /// All Unknowns (n_b = 0).
    AllUnknowns = 2,
}

/// Joint kinds of a `LumpedDhRow`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LumpedJointKind {
    /// Angle about z.
    Revolute = 0,
    /// Displacement along z.
    Prismatic = 1,
}

/// One modified-DH row: `T_x(alpha, a) T_z(theta_i, d_i)` (FORMATS.md).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedDhRow {
    /// A `LumpedJointKind` value.
    pub kind: i32,
    /// Twist (rad).
    pub alpha: f64,
    /// Length (m).
    pub a: f64,
    /// Fixed angle (rad).
    pub theta: f64,
    /// Fixed offset (m).
    pub d: f64,
    /// Offset added to the reading.
    pub offset: f64,
}

/// An unlabelled point feature (marker).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedPointFeature {
    /// Link code (k >= 0 frame k, or `LUMPED_LINK_JAW_*`).
    pub link: i32,
    /// Position in the link frame (m).
    pub position: [f64; 3],
}

/// A cylinder feature (its two occluding edges are observed).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedCylinderFeature {
    /// Link code.
    pub link: i32,
    /// A point on the axis in the link frame (m).
    pub point: [f64; 3],
    /// Axis direction in the link frame.
    pub direction: [f64; 3],
    /// Radius (m).
    pub radius: f64,
}

/// A labelled keypoint feature.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedKeypointFeature {
    /// Label reported by the detector.
    pub id: u32,
    /// Link code.
    pub link: i32,
    /// Position in the link frame (m).
    pub position: [f64; 3],
}

/// A robot: DH rows, optional symmetric jaw, end-effector offset, features.
/// Arrays are read during the call only.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct LumpedRobot {
    /// DH rows in chain order.
    pub rows: *const LumpedDhRow,
    /// Number of rows.
    pub row_count: usize,
    /// 1: a symmetric two-jaw gripper adds one reading (the opening angle).
    pub symmetric_jaw: i32,
    /// End effector in the last DH frame, row-major `double[16]`; NULL for identity.
    pub end_effector: *const f64,
    /// Point features.
    pub points: *const LumpedPointFeature,
    /// Number of point features.
    pub point_count: usize,
    /// Cylinders.
    pub cylinders: *const LumpedCylinderFeature,
    /// Number of cylinders.
    pub cylinder_count: usize,
    /// Keypoints.
    pub keypoints: *const LumpedKeypointFeature,
    /// Number of keypoints.
    pub keypoint_count: usize,
}

/// A calibrated pinhole camera of the rig.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedCamera {
    /// Image width (px).
    pub width: f64,
    /// Image height (px).
    pub height: f64,
    /// Focal length u (px).
    pub fx: f64,
    /// Focal length v (px).
    pub fy: f64,
    /// Principal point u (px).
    pub cx: f64,
    /// Principal point v (px).
    pub cy: f64,
    /// This camera from the rig frame, row-major.
    pub camera_from_rig: [f64; 16],
}

/// Everything the tracker looks at. Give `camera_from_base` for a stationary
/// camera, or `camera_arm` with `camera_from_last_link` and
/// `camera_base_from_base` for a camera on an arm (then the other is NULL).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct LumpedSetup {
    /// The tracked robot.
    pub robot: LumpedRobot,
    /// Cameras, in the order frames list their detections.
    pub cameras: *const LumpedCamera,
    /// Number of cameras.
    pub camera_count: usize,
    /// Joints 1..n_b never appear in the images.
    pub n_b: usize,
    /// Stationary camera: the calibration T^c_{b-}, row-major `double[16]`.
    pub camera_from_base: *const f64,
    /// Camera arm (features ignored); NULL for a stationary camera.
    pub camera_arm: *const LumpedRobot,
    /// Camera (rig) from the arm's last frame, `double[16]`.
    pub camera_from_last_link: *const f64,
    /// Calibrated camera-arm base from tool base T^{c_b}_{b-}, `double[16]`.
    pub camera_base_from_base: *const f64,
}

/// Filter settings (SI units); start from `lumped_config_default`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedConfig {
    /// A `LumpedMode` value.
    pub mode: i32,
    /// Particles: 1..=`LUMPED_MAX_PARTICLES` for a tracker in caller memory
    /// (`lumped_tracker_init`), 1..=`LUMPED_MAX_HEAP_PARTICLES` on the heap.
    pub particles: u32,
    /// RNG seed: the same seed and inputs give the same estimates.
    pub seed: u64,
    /// Re-sample below this fraction of effective particles.
    pub resample_threshold: f64,
    /// Initial standard deviations of `[w; b]`.
    pub lumped_init_std: [f64; 6],
    /// Per-frame random walk of `[w; b]`.
    pub lumped_walk_std: [f64; 6],
    /// Entries used in the two tool-joint arrays (the robot's reading count).
    pub joint_count: u32,
    /// Half-widths of the uniform initial joint errors.
    pub joint_init_halfwidth: [f64; LUMPED_MAX_READINGS],
    /// Per-frame random walk of the joint errors.
    pub joint_walk_std: [f64; LUMPED_MAX_READINGS],
    /// Entries used in the three camera-arm arrays (0 for a stationary camera).
    pub camera_joint_count: u32,
    /// As `joint_init_halfwidth`, for the camera arm.
    pub camera_joint_init_halfwidth: [f64; LUMPED_MAX_READINGS],
    /// As `joint_walk_std`, for the camera arm.
    pub camera_joint_walk_std: [f64; LUMPED_MAX_READINGS],
    /// White noise on camera-arm readings; all zero turns the model off.
    pub camera_joint_noise_std: [f64; LUMPED_MAX_READINGS],
    /// Point cost gain (1/px^2).
    pub point_gamma: f64,
    /// Point gate.
    pub point_max_cost: f64,
    /// Edge gain on rho (1/px).
    pub edge_gamma_rho: f64,
    /// Edge gain on phi (1/rad).
    pub edge_gamma_phi: f64,
    /// Edge gate.
    pub edge_max_cost: f64,
    /// Keypoint gain (1/px).
    pub keypoint_gamma: f64,
    /// Keypoint cost clip.
    pub keypoint_max_cost: f64,
    /// Frames with detections but no association before the tool is reported lost.
    pub lost_after: u32,
    /// Most update stages per frame.
    pub max_stages: u32,
    /// Walk between stages, as a fraction.
    pub stage_jitter: f64,
    /// Candidates per particle on the first frame.
    pub init_tries: u32,
    /// Candidates per particle on later frames.
    pub step_tries: u32,
    /// Draws per round when fitting the camera-reading noise (0: prior).
    pub noise_search: u32,
    /// How one camera's keypoints combine: 0, the paper's sum; 1, the
    /// product of independent detections; 2 (the default), a learned
    /// detector's detections, right with probability their confidence and
    /// noisier as it falls (see `lumped::KeypointCombination`).
    pub keypoint_combination: u32,
    /// Threads one step spreads its particles over (1 to 64; 1 by default,
    /// so a real-time controller is never surprised). The hosted library
    /// only; the estimates are the same for any count.
    pub threads: u32,
    /// The largest change of a reading between frames taken as motion,
    /// `{revolute and jaw (rad), prismatic (m)}`; a frame that jumps farther
    /// has its readings set aside as a glitch (`LumpedDiagnostics.outlier_readings`),
    /// up to 3 frames in a row. `INFINITY` turns the check off. Per
    /// `frame_period`: frames `dt` apart may move `dt / frame_period` times
    /// as far (at least the bound itself).
    pub reading_jump: [f64; 2],
    /// Seconds the walk deviations and `reading_jump` are given for (one
    /// frame at the camera's rate; 1/30 s by default, 1e-6 to 1000). Frames
    /// with times (`LumpedFrame.has_time`) walk with variance
    /// `dt / frame_period` times the per-frame one, at most 100 times.
    pub frame_period: f64,
    /// How one camera's associated points, and its edges, combine: 0, the
    /// paper's sum; 1 (the default), independent detections (see
    /// `lumped::FeatureCombination`).
    pub feature_combination: u32,
    /// Pixel noise (px, per axis) of a keypoint detected with confidence 1,
    /// for `keypoint_combination` 2 (1.5 by default; 1e-3 to 1e4).
    pub keypoint_std: f64,
    /// How much more a tracked tool joint error walks in a frame in which
    /// its joint moved: its step's deviation is
    /// `sqrt(joint_walk_std^2 + (joint_motion_walk * dq)^2)`, `dq` the
    /// reading's change since the last frame (0.05 by default; 0, the
    /// paper's walk, to 1; see `lumped::Config::joint_motion_walk`).
    pub joint_motion_walk: f64,
    /// 1: draw a frame's walk from the guided proposal, which leans towards
    /// the frame's features with its importance weights (see
    /// `lumped::Config::guided_walk`; the default of the hosted library
    /// and of the `embedded` variant); 0: the paper's plain walk (the
    /// default of a `no_std` library without feature `guide`, which then
    /// refuses 1).
    pub guided_walk: u32,
    /// Where the tracked tool errors' walk settles, in units of each one's
    /// `joint_init_halfwidth`: each is pulled towards zero before a
    /// frame's walk so that its spread stays there (for bounded errors:
    /// backlash, a bias). 0 by default, the paper's unbounded walk; up to
    /// 100; see `lumped::Config::joint_error_spread`.
    pub joint_error_spread: f64,
    /// How much more the Lumped Error's translation walks in a frame in
    /// which the hidden joints (before n_b) moved: each one's error steps
    /// by this times its reading's change, moved to the tool through the
    /// chain. 0 by default, the paper's walk; up to 1; see
    /// `lumped::Config::lumped_motion_walk`.
    pub lumped_motion_walk: f64,
}

fn pad(v: &[f64]) -> [f64; LUMPED_MAX_READINGS] {
    let mut a = [0.0; LUMPED_MAX_READINGS];
    for (o, x) in a.iter_mut().zip(v) {
        *o = *x;
    }
    a
}

impl LumpedConfig {
    /// The C form of a core configuration.
    pub fn from_core(c: &Config<f64>) -> Self {
        Self {
            mode: i32::from(c.mode.code()),
            particles: 1000,
            seed: 0,
            resample_threshold: c.resample_threshold,
            lumped_init_std: c.lumped_init_std,
            lumped_walk_std: c.lumped_walk_std,
            joint_count: c.joint_walk_std.len() as u32,
            joint_init_halfwidth: pad(&c.joint_init_halfwidth),
            joint_walk_std: pad(&c.joint_walk_std),
            camera_joint_count: c.camera_joint_walk_std.len() as u32,
            camera_joint_init_halfwidth: pad(&c.camera_joint_init_halfwidth),
            camera_joint_walk_std: pad(&c.camera_joint_walk_std),
            camera_joint_noise_std: pad(&c.camera_joint_noise_std),
            point_gamma: c.point_gamma,
            point_max_cost: c.point_max_cost,
            edge_gamma_rho: c.edge_gamma_rho,
            edge_gamma_phi: c.edge_gamma_phi,
            edge_max_cost: c.edge_max_cost,
            keypoint_gamma: c.keypoint_gamma,
            keypoint_max_cost: c.keypoint_max_cost,
            lost_after: c.lost_after as u32,
            max_stages: c.max_stages as u32,
            stage_jitter: c.stage_jitter,
            init_tries: c.init_tries as u32,
            step_tries: c.step_tries as u32,
            noise_search: c.noise_search as u32,
            keypoint_combination: u32::from(c.keypoint_combination.code()),
            threads: c.threads as u32,
            reading_jump: c.reading_jump,
            frame_period: c.frame_period,
            feature_combination: u32::from(c.feature_combination.code()),
            keypoint_std: c.keypoint_std,
            joint_motion_walk: c.joint_motion_walk,
            guided_walk: u32::from(c.guided_walk),
            joint_error_spread: c.joint_error_spread,
            lumped_motion_walk: c.lumped_motion_walk,
        }
    }
}

/// A labelled keypoint detection.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedKeypointDetection {
    /// Label.
    pub id: u32,
    /// Pixel u.
    pub u: f64,
    /// Pixel v.
    pub v: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
}

/// One camera's detections in a frame. Arrays are read during the call only;
/// NULL is fine with a count of 0.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct LumpedCameraFrame {
    /// Point detections, `u0, v0, u1, v1, ...` (2 doubles each).
    pub points: *const f64,
    /// Number of points.
    pub point_count: usize,
    /// Hough lines, `rho0, phi0, rho1, phi1, ...` (OpenCV's convention).
    pub edges: *const f64,
    /// Number of lines.
    pub edge_count: usize,
    /// Keypoint detections.
    pub keypoints: *const LumpedKeypointDetection,
    /// Number of keypoints.
    pub keypoint_count: usize,
}

/// One frame of input.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct LumpedFrame {
    /// The tool's readings (jaw last).
    pub joints: *const f64,
    /// Number of readings.
    pub joint_count: usize,
    /// The camera arm's readings (NULL and 0 when stationary).
    pub camera_joints: *const f64,
    /// Number of camera-arm readings.
    pub camera_joint_count: usize,
    /// Detections per camera, in setup order (fewer lists: the rest saw nothing).
    pub cameras: *const LumpedCameraFrame,
    /// Number of lists.
    pub camera_count: usize,
    /// 1 when `time` holds the frame's time, 0 when the frame has none (a
    /// zero-initialised frame has none). With times, frames must come in
    /// increasing time (else `LUMPED_STATUS_TIME_NOT_INCREASING`) and the
    /// random walk spreads with the time since the last frame
    /// (`LumpedConfig.frame_period`); without, the frame is one period and
    /// the clock stays at the last timed frame's time.
    pub has_time: u32,
    /// When the frame was taken (s, any clock that does not go back).
    pub time: f64,
}

/// What happened in one step.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedDiagnostics {
    /// Effective sample size after the update.
    pub effective_particles: f64,
    /// ln of the frame's mean likelihood (relative).
    pub log_likelihood: f64,
    /// Points associated by the best particle.
    pub points_associated: u32,
    /// Edges associated by the best particle.
    pub edges_associated: u32,
    /// Keypoints used by the best particle.
    pub keypoints_used: u32,
    /// 1 if the particles were re-sampled.
    pub resampled: i32,
    /// Update stages (0: prediction only).
    pub stages: u32,
    /// Detections skipped (outside the image, unknown ids).
    pub skipped_detections: u32,
    /// 1 if the tool is reported lost.
    pub lost: i32,
    /// 1 if the frame's readings were set aside as a glitch
    /// (`LumpedConfig.reading_jump`): the tracker predicted from the last
    /// accepted readings.
    pub outlier_readings: i32,
    /// The estimate's fit to the frame in [0, 1]: the share of the features
    /// it should explain that it does (1 when the frame offers too little
    /// to judge).
    pub fit: f64,
    /// 1 if the fit averaged over about `lost_after` frames is below 0.35:
    /// the estimate does not explain the images (a converged wrong mode),
    /// and `lost` is 1.
    pub poor_fit: i32,
}

impl LumpedDiagnostics {
    /// The C form of core diagnostics.
    pub fn from_core<T: lumped::Real>(d: &Diagnostics<T>) -> Self {
        Self {
            effective_particles: d.effective_particles.to_f64(),
            log_likelihood: d.log_likelihood.to_f64(),
            points_associated: d.points_associated.into(),
            edges_associated: d.edges_associated.into(),
            keypoints_used: d.keypoints_used.into(),
            resampled: d.resampled.into(),
            stages: d.stages.into(),
            skipped_detections: d.skipped_detections.into(),
            lost: d.lost.into(),
            outlier_readings: d.outlier_readings.into(),
            fit: d.fit.to_f64(),
            poor_fit: d.poor_fit.into(),
        }
    }
}

/// What a step learned, copied out of a tracker (`lumped_tracker_correction`)
/// for a control loop: apply it to newer readings with a `LumpedCorrector`,
/// on any thread, without touching the tracker. A plain value: copy it
/// between threads as you like (under your own lock or double buffer).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedCorrection {
    /// The Lumped Error `[wx, wy, wz, bx, by, bz]` (axis-angle rad, m).
    pub lumped: [f64; 6],
    /// The tracked joint errors (tool readings from n_b on, then camera-arm
    /// readings under All Unknowns); the first `error_count`.
    pub errors: [f64; LUMPED_MAX_STATE],
    /// How many entries of `errors` are tracked.
    pub error_count: u32,
    /// How many entries of `camera_joints` there are (0: stationary camera).
    pub camera_count: u32,
    /// The camera-arm readings of the frame the correction was made at. On
    /// a camera arm, pass these as the pose call's camera readings to keep
    /// the camera where the frame's image put it (right while the arm holds
    /// still, and when its readings carry white noise, which the tracker
    /// estimated for that frame); pass the newest while the camera arm moves.
    pub camera_joints: [f64; LUMPED_MAX_READINGS],
    /// 1 once the tracker had taken a frame; 0 before (the correction is then
    /// zero: poses are calibration only).
    pub started: i32,
}

impl LumpedCorrection {
    /// The C value of a core correction.
    pub fn from_core(c: &lumped::Correction<crate::Scalar, LUMPED_MAX_STATE>) -> Self {
        use lumped::Real;
        let mut camera_joints = [0.0; LUMPED_MAX_READINGS];
        for (o, x) in camera_joints.iter_mut().zip(c.camera_joints()) {
            *o = x.to_f64();
        }
        LumpedCorrection {
            lumped: c.lumped.map(Real::to_f64),
            errors: c.errors.map(Real::to_f64),
            error_count: c.error_count as u32,
            camera_count: c.camera_joints().len() as u32,
            camera_joints,
            started: i32::from(c.started),
        }
    }
}
