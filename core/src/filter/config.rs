//! Filter settings: the configuration (which states are tracked), the motion
//! model's spreads and the observation models' gains and gates, all in SI.

use crate::kinematics::MAX_JOINTS;
use crate::Real;
use heapless::Vec;

/// The most readings one robot gives: its serial joints plus a jaw.
pub const MAX_READINGS: usize = MAX_JOINTS + 1;
/// Most dimensions the guide handles: the Lumped Error's 6, the tracked
/// errors and the camera-reading noises. Lumped Error + Observable Joints
/// on the ECM needs 13 and All Unknowns with a stationary camera 13; All
/// Unknowns with the camera on the ECM (21) keeps the plain walk.
pub const GUIDE_DIM: usize = 16;
/// The size of the per-block arrays of the regularisation kernel and the
/// guided draw for a state of at most this many coordinates (every PSM
/// configuration with a stationary camera, Lumped Error + Observable Joints
/// on the ECM); larger states take arrays of the largest size. Arrays of
/// the largest size were clears of up to 2 KiB per block (f64, host) and
/// 384 bytes, four times a block, in the device's regularisation.
pub(super) const SMALL_DIM: usize = 13;
/// Most tracked errors a walk steps (tool and camera arm).
pub const MAX_TRACKED: usize = 2 * MAX_READINGS;

/// The paper's particle filter configurations (Experiments, "particle filter configurations").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Lumped Error only: 6 states, joint errors taken as zero (eq:simplification).
    Lumped,
    /// Lumped Error and the errors of the observable joints n_b+1..n_j (jaw included).
    LumpedJoints,
    /// n_b = 0: the base-to-camera (or base-to-base) error and every joint
    /// error, the camera arm's too when the camera is on an arm.
    AllUnknowns,
}

/// The number and the word of each value of an enum, defined here once:
/// `code()` is what the blob and the C ABI carry (`LumpedMode`,
/// `LumpedConfig.keypoint_combination`, ...), `name()` what the file
/// formats, the program's options and the Python package say.
macro_rules! coded {
    ($t:ident { $($v:ident = $code:literal, $name:literal;)* }) => {
        impl $t {
            /// Every value, in the order of their codes.
            pub const ALL: &'static [$t] = &[$($t::$v),*];
            /// The number the blob and the C ABI give this value.
            pub const fn code(self) -> u8 {
                match self {
                    $($t::$v => $code,)*
                }
            }
            /// The value of a [`code`](Self::code), if there is one.
            pub const fn from_code(code: u8) -> Option<Self> {
                match code {
                    $($code => Some($t::$v),)*
                    _ => None,
                }
            }
            /// The word the file formats, the program and the Python package use.
            pub const fn name(self) -> &'static str {
                match self {
                    $($t::$v => $name,)*
                }
            }
            /// The value of a [`name`](Self::name), if there is one.
            pub fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($name => Some($t::$v),)*
                    _ => None,
                }
            }
        }
    };
}

coded!(Mode { Lumped = 0, "lumped"; LumpedJoints = 1, "lumped-joints"; AllUnknowns = 2, "all-unknowns"; });

/// How one camera's associated points, and its associated edges, combine
/// into a likelihood ([`Config::feature_combination`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureCombination {
    /// The paper's eq:pf_observation_model_markers as printed:
    /// `ln( (n - |A|) e^{-C_max} + sum_A e^{-C} )`. A mixture: the
    /// likelihood is about that of the best-fitting pair times the number
    /// of pairs, so seven markers that fit say little more than one.
    Sum,
    /// Independent detections (the default): each detection is its model
    /// feature's image with Gaussian noise, or a false detection, so
    /// `ln P = -sum_k min(C_k, C_max)` up to a constant, i.e. each pair under
    /// the gate credits `C_max - C`. Every feature in view must fit. Over
    /// ten seeds of the eight sample sequences this halves the worst
    /// orientation errors of the sum (see the README).
    Product,
}

/// How the labelled keypoints of one camera combine into a likelihood.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeypointCombination {
    /// The paper's eq:pf_observation_model_markers_DNN as printed:
    /// `sum_k eta_k exp(-gamma |m_k - m^_k|)`. A mixture: a hypothesis
    /// that fits one keypoint closely scores about as well as one that fits
    /// all of them, so with a sharp gamma (the paper's 5 / px) a frame says
    /// little about the pose.
    Sum,
    /// Independent detections, each tempered by its confidence:
    /// `prod_k exp(-gamma |m_k - m^_k|)^eta_k`, i.e. `ln P = -sum_k eta_k c_k`
    /// with each cost clipped at `keypoint_max_cost` (a detection far from
    /// every hypothesis then weighs all alike). Every keypoint must fit.
    Product,
    /// A learned detector's detections (the default): detection k is right
    /// with probability `c_k`, its confidence, and then off by Gaussian
    /// noise of standard deviation `keypoint_std / c_k` per axis (noise
    /// grows as confidence falls); otherwise it is anywhere in the image.
    /// `ln P = sum_k ln( c_k N(m_k; m^_k, sigma_k^2) + (1 - c_k) / A )`,
    /// `A` the image's area. `keypoint_gamma` and `keypoint_max_cost` are
    /// not used.
    Detector,
}

coded!(FeatureCombination { Sum = 0, "sum"; Product = 1, "product"; });
coded!(KeypointCombination { Sum = 0, "sum"; Product = 1, "product"; Detector = 2, "detector"; });

/// The most threads one step spreads its particles over ([`Config::threads`]).
pub const MAX_THREADS: usize = 64;

/// Per-reading lists (one entry per reading of the robot, jaw last).
pub type PerReading<T> = Vec<T, MAX_READINGS>;

/// Readings as a [`PerReading`] list (the tracker passes only readings it
/// checked against its robot, so none is dropped).
pub(crate) fn per_reading<T: Copy>(x: &[T]) -> PerReading<T> {
    crate::bounded::collect(x.iter().copied())
}

/// Every setting of the filter. Angles in rad, lengths in m, pixels in px.
#[derive(Debug, Clone, PartialEq)]
pub struct Config<T> {
    /// Which states are tracked.
    pub mode: Mode,
    /// Re-sample when the effective sample size falls below this fraction of N.
    pub resample_threshold: T,
    /// Initial standard deviations of the Lumped Error `[w; b]` (eq:lumped_error_prediction).
    pub lumped_init_std: [T; 6],
    /// Per-frame random-walk standard deviations of `[w; b]`.
    pub lumped_walk_std: [T; 6],
    /// Half-widths of the uniform initial joint errors, per tool reading (eq:pf_joint_motion_model).
    pub joint_init_halfwidth: PerReading<T>,
    /// Per-frame random-walk standard deviations of the joint errors, per tool reading.
    pub joint_walk_std: PerReading<T>,
    /// As `joint_init_halfwidth`, per camera-arm reading (All Unknowns on an arm).
    pub camera_joint_init_halfwidth: PerReading<T>,
    /// As `joint_walk_std`, per camera-arm reading.
    pub camera_joint_walk_std: PerReading<T>,
    /// How much more a tracked tool joint error walks in a frame in which its
    /// joint moved: the standard deviation of the error's step is
    /// `sqrt((joint_walk_std_j)^2 + (joint_motion_walk * dq_j)^2)`, `dq_j`
    /// the reading's change since the last frame (unitless: rad per rad, m
    /// per m). Beyond the paper (see `motion`, "Errors that move with their
    /// joint"): cable stretch and backlash change a joint's error when, and
    /// as far as, the joint moves (eq:simulated_joint_noise_1), so a walk
    /// the same in every frame either lags fast motion or shakes a still
    /// joint. 0 is the paper's walk.
    pub joint_motion_walk: T,
    /// Where the tracked tool errors' walk settles, in units of each one's
    /// `joint_init_halfwidth`: before a frame's walk each error is pulled
    /// towards zero, `e <- rho e` with `rho = sqrt(1 - q / s^2)` (`q` the
    /// step's variance for the frame, `s` this times the halfwidth), so
    /// the errors' spread settles at `s` instead of growing without bound
    /// (an AR(1) walk); a frame whose step is larger than `s` (fast motion
    /// under `joint_motion_walk`) forgets the error instead (`rho` 0), and
    /// an error with a halfwidth of 0 is not pulled. For errors that are
    /// bounded: backlash, a bias, a calibration offset of the encoder. 0
    /// (the default) is the paper's walk (eq:pf_joint_motion_model). Beyond the paper; measured in
    /// docs/filter.md: 0.577 (the initial uniform draw's deviation) on the
    /// Baxter scene, whose hand error is backlash, takes the worst seed's
    /// orientation from 0.72 to 0.56 deg, but on errors that grow with the
    /// motion (cable stretch past the halfwidth) it holds them back.
    pub joint_error_spread: T,
    /// How much more the Lumped Error's translation walks in a frame in
    /// which the hidden joints (before n_b) moved: each one's error is taken
    /// to step by `lumped_motion_walk * dq_j` (as `joint_motion_walk` does
    /// for the tracked ones), and that step, moved to frame n_b through the
    /// chain (the joint's lever arm at the tool), adds its variance to the
    /// walk's (see `motion`, "Errors that move with their joint"). Beyond
    /// the paper; 0 (the default) is the paper's walk. For a camera that
    /// sees the tool in stereo over a cable-driven arm (0.15 takes
    /// psm_stationary_hard_seed3 from 0.25 to 0.14 mm); not for errors from
    /// backlash (docs/results.md).
    pub lumped_motion_walk: T,
    /// Standard deviation of the white noise on each camera-arm reading
    /// (eq:simulated_joint_noise_2), or empty for none; see `Tracker::predict`.
    pub camera_joint_noise_std: PerReading<T>,
    /// Point cost gain gamma_m (1/px^2).
    pub point_gamma: T,
    /// Point association gate C^m_max.
    pub point_max_cost: T,
    /// Edge cost gain on rho, gamma_rho (1/px).
    pub edge_gamma_rho: T,
    /// Edge cost gain on phi, gamma_phi (1/rad).
    pub edge_gamma_phi: T,
    /// Edge association gate C^l_max.
    pub edge_max_cost: T,
    /// Keypoint gain gamma (1/px) of eq:pf_observation_model_markers_DNN.
    pub keypoint_gamma: T,
    /// Clip of a keypoint's cost `gamma |m - m^|` (see `observation::keypoints`).
    pub keypoint_max_cost: T,
    /// Pixel noise (px, per axis) of a keypoint detected with confidence 1
    /// ([`KeypointCombination::Detector`]); between [`MIN_KEYPOINT_STD`]
    /// and [`MAX_SPREAD_PX`].
    pub keypoint_std: T,
    /// How one camera's keypoints combine (a learned detector's model by
    /// default; the paper's sum is [`KeypointCombination::Sum`]).
    pub keypoint_combination: KeypointCombination,
    /// How one camera's associated points, and its edges, combine
    /// (independent detections by default; the paper's sum is
    /// [`FeatureCombination::Sum`]).
    pub feature_combination: FeatureCombination,
    /// Frames in a row with detections but no association before the tracker
    /// reports the tool as lost.
    pub lost_after: u16,
    /// Most update stages per frame (progressive correction). 1 is the
    /// paper's single update; more lets a frame whose likelihood is much
    /// narrower than the prediction be applied in parts, re-sampling between
    /// them, instead of collapsing onto a handful of particles.
    pub max_stages: usize,
    /// The move between update stages and after re-sampling: the bandwidth
    /// `h` of the regularisation kernel, as a fraction of the cloud's own
    /// spread (see `filter::regularize`), 0 to 1. 0 moves nothing.
    pub stage_jitter: T,
    /// Candidates per particle slot on the first frame after
    /// (re-)initialisation (see `Tracker::weigh`); 1 is the plain filter.
    pub init_tries: usize,
    /// Candidates per particle slot on later frames.
    pub step_tries: usize,
    /// Draws per round when fitting the camera-reading noise to a frame
    /// (see `motion`); 0 draws the noise from its prior.
    pub noise_search: usize,
    /// Draw a frame's walk (and camera-reading noise) from a Gaussian
    /// proposal linearised at the frame's paired features, with its
    /// importance weights (exact where a frame takes one update stage,
    /// tempered with the likelihood where it takes more; see
    /// `filter::guide`, docs/filter.md); false is the paper's
    /// bootstrap proposal, the motion model itself. On by default where
    /// the build has feature `guide` (which `std` implies); a build
    /// without it (for a stack budget: the guide needs about 3-4 KiB
    /// more; the Rust firmware and the C ABI's `embedded` variant have
    /// it) does not compile the guide, defaults to false and refuses true
    /// (`ConfigError::Invalid("guided_walk")`).
    pub guided_walk: bool,
    /// Threads one step spreads its particles over, 1 to [`MAX_THREADS`]
    /// (default 1, so a real-time caller is never surprised). Needs the
    /// `std` feature (a build without it uses one). The first step with
    /// `threads` > 1 makes a pool of `threads - 1` worker threads, kept for
    /// the process and shared by every tracker with that count (idle
    /// between steps); each pass gives a thread at least 256 particles.
    /// The estimates are the same for every thread count.
    pub threads: usize,
    /// The largest change of a reading between consecutive frames taken as
    /// motion: `[revolute and branch readings (rad), prismatic (m)]`. A frame
    /// with a reading farther from the last accepted one is a glitch (a
    /// unit mix-up, a stale or corrupted word): its readings are set aside,
    /// the particles only predict, and `Diagnostics::outlier_readings` says
    /// so, for up to [`OUTLIER_PATIENCE`] frames in a row; after that the
    /// readings are taken (the arm really moved, e.g. while the tracker was
    /// paused). Infinite values turn the check off.
    pub reading_jump: [T; 2],
    /// The time, in seconds, that the walk deviations (`*_walk_std`) and
    /// `reading_jump` are given for: one frame at the camera's rate (1/30 s,
    /// the paper's). A frame with a time `dt` after the last one walks with
    /// variance `dt / frame_period` times the per-frame one (see
    /// [`Frame::time`](crate::filter::Frame::time)). Between
    /// [`MIN_FRAME_PERIOD`] and [`MAX_FRAME_PERIOD`].
    pub frame_period: T,
}

/// The default [`Config::joint_motion_walk`]: the largest cable-stretch
/// coefficient of the paper's simulated PSM (its jaw's, 0.05; the joints'
/// are 0.02: eq:simulated_joint_noise_1, Appendix "da Vinci Simulation
/// Details"), so an unknown stretch up to that size is covered. Measured on
/// the sample sequences in docs/filter.md: fast real-robot wrist motion
/// tracked better, the other scenes as before; twice as much shakes the
/// Baxter hand's backlash-only error.
pub const DEFAULT_MOTION_WALK: f64 = 0.05;
/// Largest [`Config::joint_motion_walk`] and [`Config::lumped_motion_walk`]:
/// an error whose step is as large as its joint's is no longer an error of
/// the reading.
pub const MAX_MOTION_WALK: f64 = 1.0;

/// Largest [`Config::joint_error_spread`] (in initial halfwidths; at 100,
/// with a walk a tenth of the halfwidth as in the sample headers, the pull
/// takes 5e-7 of the error per frame: none).
pub const MAX_ERROR_SPREAD: f64 = 100.0;

/// Frames in a row whose readings may be set aside as outliers (see
/// [`Config::reading_jump`]) before they are taken as the arm's motion.
pub const OUTLIER_PATIENCE: u8 = 3;

/// The most frame periods one step's walk spans: a longer gap between two
/// frames walks as this many (standard deviations 10 times the per-frame
/// ones), which spreads the particles about as widely as the initial draw
/// for the paper's settings; beyond that, a wider walk only scatters them.
pub const MAX_WALK_PERIODS: f64 = 100.0;

/// Bounds of [`Config::frame_period`], in seconds.
pub const MIN_FRAME_PERIOD: f64 = 1e-6;
/// See [`MIN_FRAME_PERIOD`].
pub const MAX_FRAME_PERIOD: f64 = 1e3;

/// Most update stages per frame ([`Config::max_stages`]).
pub const MAX_STAGES: usize = 16;
/// Most candidates per particle slot ([`Config::init_tries`], [`Config::step_tries`]).
pub const MAX_TRIES: usize = 64;
/// Most draws per round of the camera-noise fit ([`Config::noise_search`]).
pub const MAX_NOISE_SEARCH: usize = 1024;
/// Largest standard deviation or half-width of any state (rad or m): far
/// beyond any calibration or reading error, small enough that sums of
/// squares of draws stay finite in f32.
pub const MAX_SPREAD: f64 = 10.0;
/// Largest gain (`*_gamma`) or gate (`*_max_cost`) of the observation models.
pub const MAX_GAIN: f64 = 1e6;
/// Largest [`Config::stage_jitter`]: at 1 the kernel replaces the cloud by
/// draws from a Gaussian of its mean and covariance.
pub const MAX_STAGE_JITTER: f64 = 1.0;
/// Smallest [`Config::keypoint_std`] (px).
pub const MIN_KEYPOINT_STD: f64 = 1e-3;
/// Largest [`Config::keypoint_std`] (px).
pub const MAX_SPREAD_PX: f64 = 1e4;

/// Why a configuration was rejected; each names the setting (as the
/// sequence format's `filter` block and the C header spell it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// The setting's value is NaN, infinite, or outside its documented
    /// range (the `MAX_*` and `MIN_*` bounds of this module; gains and
    /// gates must be positive, deviations non-negative).
    Invalid(&'static str),
    /// A per-reading list's length differs from the robot's reading count.
    WrongLength(&'static str),
}

impl ConfigError {
    /// The setting's name.
    pub fn setting(self) -> &'static str {
        match self {
            Self::Invalid(name) | Self::WrongLength(name) => name,
        }
    }
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = self.setting();
        match self {
            Self::Invalid(_) => write!(f, "filter setting `{name}` is NaN, infinite or outside its range"),
            Self::WrongLength(_) => write!(f, "filter setting `{name}` needs one value per reading of its robot"),
        }
    }
}

/// The worst-case work of one step under a configuration, in particle
/// evaluations (the observation models on one particle), counted from the
/// settings: the first frame after (re-)initialisation weighs `init_tries`
/// candidates per particle, a later one `step_tries` (each with up to
/// `noise_search` noise draws on a camera arm, [`noise_fit_rounds`] rounds,
/// on the best particle only), and every further stage one more evaluation
/// per particle; with `guided_walk`, two pilots of the guided walk at
/// most (at zero camera-reading noise, then at the fitted noise), each the
/// projections of up to `1 + GUIDE_DIM` states (`filter::guide`). A step's
/// time is this count times one evaluation's (see the benchmark), so
/// bounded settings bound the step.
pub fn worst_case_evaluations<T>(config: &Config<T>, particles: usize) -> u64 {
    let first = config.init_tries.max(config.step_tries) as u64;
    let stages = config.max_stages.saturating_sub(1) as u64;
    let noise = (noise_fit_rounds(config.mode) * config.noise_search) as u64;
    let pilots = if config.guided_walk { 2 * (1 + GUIDE_DIM) as u64 } else { 0 };
    (particles as u64).saturating_mul(first + stages).saturating_add(noise).saturating_add(pilots)
}

/// Rounds of the camera-noise fit (`noise_search` draws each, see
/// `Model::noise_proposal`): 4, but 2 under All Unknowns.
///
/// Each round draws from the Gaussian the one before fitted; the frame's
/// likelihood is so sharp that a round's weight sits on a few draws, so
/// the fit's mean closes in on the best noise by a fraction of its spread
/// per round. Measured on the two camera-on-the-ECM samples (`lumped
/// evaluate`, seeds 0-19, Lumped Error + Observable Joints, median / worst
/// position in mm): 2 rounds 0.64 / 0.91 and 0.58 / 0.75, 4 rounds 0.56 /
/// 0.80 and 0.47 / 0.62 (orientation 0.61 / 1.01 -> 0.51 / 0.89 deg and
/// 0.74 / 1.13 -> 0.59 / 1.06), for about 2% more time per step; 6 and 8
/// rounds were not better throughout. Under All Unknowns each particle also
/// carries the camera arm's reading errors, which add to the noise, and a
/// fit held at the best particle's errors starves the others the tighter
/// it gets: 4 rounds took the reproduction's All Unknowns orientation with
/// the camera on the ECM from 1.61 to 2.38 deg (median of 50 trials), so
/// it keeps 2.
pub const fn noise_fit_rounds(mode: Mode) -> usize {
    match mode {
        Mode::AllUnknowns => 2,
        Mode::Lumped | Mode::LumpedJoints => 4,
    }
}

impl<T: Real> Config<T> {
    /// The da Vinci settings of Table "Parameters used for particle filter to
    /// track da Vinci tools", converted to SI here, once. Readings chosen:
    /// - the table's `diag(...)` entries are standard deviations (rad, mm),
    ///   and `Sigma_0 = 10 Sigma_t` scales those standard deviations;
    /// - `Sigma_w,t`'s third entry, printed `005`, is 0.005 like its neighbours;
    /// - the insertion entries (2 mm half-width, 1 mm walk) are the prismatic
    ///   joint's, in m.
    ///
    /// Per-reading lists are for the PSM with its jaw (7 readings) and the ECM (4).
    /// The observation models and the stage move are this project's
    /// defaults, not the paper's (see [`FeatureCombination`],
    /// [`KeypointCombination`], [`Config::stage_jitter`]); the paper's sums
    /// are one setting away.
    pub fn paper_dvrk(mode: Mode) -> Self {
        let mm = 1e-3;
        let list = |v: &[f64]| v.iter().map(|&x| T::of(x)).collect::<PerReading<T>>();
        let walk = [0.005, 0.005, 0.005, 0.25 * mm, 0.25 * mm, 0.25 * mm];
        Self {
            mode,
            resample_threshold: T::of(0.5),
            lumped_init_std: walk.map(|x| T::of(10.0 * x)),
            lumped_walk_std: walk.map(T::of),
            joint_init_halfwidth: list(&[0.004, 0.004, 2.0 * mm, 0.004, 0.004, 0.004, 0.01]),
            joint_walk_std: list(&[0.0025, 0.0025, 1.0 * mm, 0.0025, 0.0025, 0.0025, 0.005]),
            camera_joint_init_halfwidth: list(&[0.004, 0.004, 2.0 * mm, 0.004]),
            camera_joint_walk_std: list(&[0.01, 0.01, 2.5 * mm, 0.01]),
            // sigma_{c,l} of Table "Parameters used for simulated experiments".
            camera_joint_noise_std: list(&[0.0075, 0.0075, 0.75 * mm, 0.0075]),
            joint_motion_walk: T::of(DEFAULT_MOTION_WALK),
            joint_error_spread: T::zero(),
            lumped_motion_walk: T::zero(),
            point_gamma: T::of(0.15),
            point_max_cost: T::of(25.0 * 0.15),
            edge_gamma_rho: T::of(0.1),
            edge_gamma_phi: T::of(40.0),
            edge_max_cost: T::of(0.1 * 40.0 + 25.0 * 0.1),
            keypoint_gamma: T::of(5.0),
            keypoint_max_cost: T::of(50.0),
            keypoint_std: T::of(1.5),
            keypoint_combination: KeypointCombination::Detector,
            feature_combination: FeatureCombination::Product,
            lost_after: 15,
            max_stages: 4,
            stage_jitter: T::of(0.7),
            init_tries: 8,
            step_tries: 1,
            noise_search: 64,
            guided_walk: cfg!(feature = "guide"),
            threads: 1,
            // 15 rad/s and 1.5 m/s at 30 frames/s: beyond the da Vinci's
            // joint speeds (the sample sequences move at most 0.08 rad and
            // 5 mm per frame), far below a glitch's size.
            reading_jump: [T::of(0.5), T::of(0.05)],
            // The experiments' camera rate (30 frames/s).
            frame_period: T::of(1.0 / 30.0),
        }
    }

    /// Checks values and list lengths against the robot and camera arm;
    /// the error names the first setting that fails.
    pub fn validate(&self, tool_readings: usize, camera_readings: usize) -> Result<(), ConfigError> {
        let within = |x: T, max: f64| x.is_finite() && x >= T::zero() && x.to_f64() <= max;
        let spread = |x: &T| within(*x, MAX_SPREAD);
        let gain = |x: &T| x.is_finite() && *x > T::zero() && x.to_f64() <= MAX_GAIN;
        let check = |ok: bool, name: &'static str| if ok { Ok(()) } else { Err(ConfigError::Invalid(name)) };
        check(self.lumped_init_std.iter().all(spread), "lumped_init_std")?;
        check(self.lumped_walk_std.iter().all(spread), "lumped_walk_std")?;
        check(self.joint_init_halfwidth.iter().all(spread), "joint_init_halfwidth")?;
        check(self.joint_walk_std.iter().all(spread), "joint_walk_std")?;
        check(self.camera_joint_init_halfwidth.iter().all(spread), "camera_joint_init_halfwidth")?;
        check(self.camera_joint_walk_std.iter().all(spread), "camera_joint_walk_std")?;
        check(self.camera_joint_noise_std.iter().all(spread), "camera_joint_noise_std")?;
        check(within(self.joint_motion_walk, MAX_MOTION_WALK), "joint_motion_walk")?;
        check(within(self.joint_error_spread, MAX_ERROR_SPREAD), "joint_error_spread")?;
        check(within(self.lumped_motion_walk, MAX_MOTION_WALK), "lumped_motion_walk")?;
        check(gain(&self.point_gamma), "point_gamma")?;
        check(gain(&self.point_max_cost), "point_max_cost")?;
        check(gain(&self.edge_gamma_rho), "edge_gamma_rho")?;
        check(gain(&self.edge_gamma_phi), "edge_gamma_phi")?;
        check(gain(&self.edge_max_cost), "edge_max_cost")?;
        check(gain(&self.keypoint_gamma), "keypoint_gamma")?;
        check(gain(&self.keypoint_max_cost), "keypoint_max_cost")?;
        let px = self.keypoint_std.to_f64();
        check(self.keypoint_std.is_finite() && (MIN_KEYPOINT_STD..=MAX_SPREAD_PX).contains(&px), "keypoint_std")?;
        let fraction = self.resample_threshold;
        check(fraction.is_finite() && fraction > T::zero() && fraction <= T::one(), "resample_threshold")?;
        check(within(self.stage_jitter, MAX_STAGE_JITTER), "stage_jitter")?;
        check((1..=MAX_STAGES).contains(&self.max_stages), "max_stages")?;
        check((1..=MAX_TRIES).contains(&self.init_tries), "init_tries")?;
        check((1..=MAX_TRIES).contains(&self.step_tries), "step_tries")?;
        check(self.noise_search <= MAX_NOISE_SEARCH, "noise_search")?;
        check(cfg!(feature = "guide") || !self.guided_walk, "guided_walk")?;
        check((1..=MAX_THREADS).contains(&self.threads), "threads")?;
        // Infinite turns the check off; NaN and <= 0 are mistakes.
        check(self.reading_jump.iter().all(|x| *x > T::zero()), "reading_jump")?;
        let period = self.frame_period.to_f64();
        check((MIN_FRAME_PERIOD..=MAX_FRAME_PERIOD).contains(&period), "frame_period")?;
        let length = |ok: bool, name: &'static str| if ok { Ok(()) } else { Err(ConfigError::WrongLength(name)) };
        if self.mode != Mode::Lumped {
            length(self.joint_init_halfwidth.len() == tool_readings, "joint_init_halfwidth")?;
            length(self.joint_walk_std.len() == tool_readings, "joint_walk_std")?;
        }
        // On an arm every mode uses the camera-arm walk (see `Tracker::predict`).
        if camera_readings > 0 {
            let noise = &self.camera_joint_noise_std;
            length(noise.is_empty() || noise.len() == camera_readings, "camera_joint_noise_std")?;
            length(self.camera_joint_init_halfwidth.len() == camera_readings, "camera_joint_init_halfwidth")?;
            length(self.camera_joint_walk_std.len() == camera_readings, "camera_joint_walk_std")?;
        }
        Ok(())
    }
}
