//! The particle filter of Algorithm 1 for the Lumped Error, in the paper's
//! three configurations ([`Mode`]), for a stationary camera or a camera on
//! an arm, with any number of calibrated cameras.
//!
//! What differs from the paper's Algorithm 1, and why:
//! - The proposal is the motion model (eq:pf_joint_motion_model,
//!   eq:lumped_error_prediction), so a particle's weight is multiplied by the
//!   likelihood alone. Algorithm 1 also multiplies by the Gaussian density
//!   of the freshly drawn sample (`G(...)`), which would favour particles
//!   whose random step happened to be small; that is not part of the posterior.
//! - Re-sampling happens when the effective sample size falls *below*
//!   `resample_threshold * N` (Algorithm 1 prints the test reversed), by
//!   systematic re-sampling, in place.
//! - Weights live in the log domain and are re-normalised every frame, so a
//!   product of many small likelihoods never underflows, in f32 either.
//! - The rotation estimate is the chordal L2 mean on SO(3), not the mean of
//!   axis-angle vectors (see `estimate`).
//! - The first frame after (re-)initialisation weights the initial
//!   distribution directly; later frames predict, then update.
//! - Three additions, each off when set to 1 / empty: several proposals per
//!   particle slot (`init_tries`, `step_tries`), progressive correction for
//!   frames far sharper than the prediction (`max_stages`), and the white
//!   noise of camera-arm readings (`camera_joint_noise_std`, see [`motion`]).
//! - A frame's walk is drawn from the guided walk (`guided_walk`, see
//!   `guide`; feature `guide`, which `std` implies, and the default
//!   there): a Gaussian
//!   proposal linearised at the frame's paired features, with exact
//!   importance weights, so the target is the same posterior and fewer
//!   update stages are needed.
//!
//! Where things are: the tracker's value and its accessors here; setting
//! it up in `setup`; one frame, top to bottom, in `step`
//! ([`TrackerIn::step`]): `frame` checks the frame and computes what is the
//! same for every particle; `update` weighs the particles block by block
//! (`motion` proposes, `kernel` evaluates the observation models of
//! [`observation`] on a block of [`lanes`]), in stages when the frame is
//! sharp; [`resample`], `regularize` and `estimate` follow. What the
//! estimate says (poses, the [`Correction`] a control loop applies) is read
//! back in `poses`; the camera's shake shared between tools in `shake`. The
//! particles live in a [`storage`] (fixed arrays, or the heap).

pub mod config;
mod correction;
mod estimate;
pub mod fit;
mod frame;
// The guided walk: feature `guide` (on with `std`, in the Rust firmware's
// default and in the C ABI's `embedded` variant). A `no_std` build without
// it (a budgeted stack: the guide costs about 3-4 KiB of it) refuses
// `Config::guided_walk` and does not compile it.
#[cfg(feature = "guide")]
mod guide;
mod kernel;
pub mod lanes;
mod layout;
pub mod motion;
pub mod observation;
mod owned;
mod poses;
mod regularize;
pub mod resample;
mod setup;
mod shake;
mod step;
mod threads;
pub mod storage;
pub mod types;
mod update;
#[cfg(test)]
mod tests;

pub use config::{
    noise_fit_rounds, worst_case_evaluations, Config, ConfigError, FeatureCombination, KeypointCombination, Mode, PerReading, MAX_FRAME_PERIOD, MAX_GAIN,
    MAX_NOISE_SEARCH, MAX_READINGS, MAX_SPREAD, MAX_SPREAD_PX, MAX_STAGES, MAX_STAGE_JITTER, MAX_THREADS, MAX_TRIES, MAX_WALK_PERIODS,
    MIN_FRAME_PERIOD, MIN_KEYPOINT_STD, OUTLIER_PATIENCE, DEFAULT_MOTION_WALK, MAX_MOTION_WALK, MAX_ERROR_SPREAD,
};
#[cfg(feature = "alloc")]
pub use storage::Heap;
pub use correction::{Correction, Corrector, PoseError};
pub use owned::{CameraDetections, OwnedFrame};
pub use shake::MIN_SHAKE_GAIN;
pub use storage::{Fixed, Particle, Particles};
pub use types::{
    CameraNoise, CameraObservations, Diagnostics, Estimate, Frame, KeypointDetection, Scene, SetupError, StepError, MAX_DETECTIONS, MAX_LENGTH,
};

use crate::kinematics::Kinematics;
use crate::se3::so3_log;
use crate::Real;
use frame::Model;
use layout::{part, Layout};

/// The Lumped Error tracker, its particles in storage `P`.
///
/// Use [`Tracker`] (room for `N` particles inside the value: no allocation,
/// `size_of` is its whole memory) or, with the `alloc` feature,
/// `HeapTracker` (any particle count).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerIn<T: Real, K, P, const S: usize> {
    /// Particles in use (`<= capacity`).
    n: usize,
    scene: Scene<T, K>,
    config: Config<T>,
    layout: Layout,
    particles: P,
    estimate: Estimate<T, S>,
    /// No frame has updated the particles since the initial draw.
    fresh: bool,
    lost_frames: u16,
    /// The estimate's fit to the image, averaged over about `lost_after`
    /// updated frames (see `fit`).
    fit_average: T,
    /// Frames in a row whose readings were set aside (`Config::reading_jump`).
    outlier_frames: u8,
    /// The last step weighed the particles by its frame and nothing has
    /// weighed them since (`shake_likelihood`, `weigh_by_noise`).
    own_frame_only: bool,
    last_joints: PerReading<T>,
    last_camera_joints: PerReading<T>,
    /// The last accepted frame's time, if it had one.
    last_time: Option<f64>,
}

/// The tracker with capacity for `N` particles and `S` joint errors, all
/// inside the value.
pub type Tracker<T, K, const N: usize, const S: usize> = TrackerIn<T, K, Fixed<T, N, S>, S>;

/// The tracker with its particles on the heap: any count, fixed at set-up.
#[cfg(feature = "alloc")]
pub type HeapTracker<T, K, const S: usize> = TrackerIn<T, K, Heap<T, S>, S>;

impl<T: Real, K: Kinematics<T> + Sync, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    /// The scene, settings and layout, as the per-frame and per-block code
    /// takes them (`frame`, `update`, `motion`, `kernel`).
    fn model(&self) -> Model<'_, T, K> {
        Model { scene: &self.scene, config: &self.config, layout: self.layout }
    }

    /// Particles in use; `n <= capacity` holds from setup on.
    fn live(&self) -> usize {
        self.n.min(self.particles.capacity())
    }

    /// The scene.
    pub fn scene(&self) -> &Scene<T, K> {
        &self.scene
    }

    /// The configuration.
    pub fn config(&self) -> &Config<T> {
        &self.config
    }

    /// The n_b the model is evaluated at (0 under All Unknowns).
    pub fn effective_n_b(&self) -> usize {
        self.layout.n_b
    }

    /// The current estimate.
    pub fn estimate(&self) -> &Estimate<T, S> {
        &self.estimate
    }

    /// Particles in use.
    pub fn particle_count(&self) -> usize {
        self.live()
    }

    /// Particle `i`'s Lumped Error `[w; b]`, tracked joint errors and
    /// log-weight (for plots and tests).
    pub fn particle(&self, i: usize) -> Option<([T; 6], &[T], T)> {
        let k = self.estimate.error_count;
        let s = self.particles.states().get(i).filter(|_| i < self.live())?;
        let p = &s.pose;
        let q = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(p[0], p[1], p[2], p[3]));
        let w = so3_log(&q);
        let lumped = [w.x, w.y, w.z, p[4], p[5], p[6]];
        Some((lumped, part(&s.errors, 0, k), self.particles.log_w().get(i).copied().unwrap_or_else(T::zero)))
    }

    /// Whether the tracker currently reports the tool as lost.
    pub fn is_lost(&self) -> bool {
        self.lost_frames >= self.config.lost_after || self.fit_average < T::of(fit::FIT_LOST)
    }
}
