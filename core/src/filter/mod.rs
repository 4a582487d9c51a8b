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
//! How a step runs, top to bottom ([`TrackerIn::step`]): `frame` checks the
//! frame and computes what is the same for every particle; `update` weighs
//! the particles block by block (`motion` proposes, `kernel` evaluates the
//! observation models of [`observation`] on a block of [`lanes`]), in stages
//! when the frame is sharp; [`resample`] and `estimate` follow. The
//! particles live in a [`storage`] (fixed arrays, or the heap).

pub mod config;
mod correction;
mod estimate;
pub mod fit;
mod frame;
// The guided walk: feature `guide` (on with `std`). A `no_std` build
// without it (the default firmware, whose stack is budgeted: the pilot
// costs 13 KiB of it) refuses `Config::guided_walk` and does not compile it.
#[cfg(feature = "guide")]
mod guide;
mod kernel;
pub mod lanes;
mod layout;
pub mod motion;
pub mod observation;
mod owned;
mod regularize;
pub mod resample;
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
pub use storage::{Fixed, Particle, Particles};
pub use types::{
    CameraNoise, CameraObservations, Diagnostics, Estimate, Frame, KeypointDetection, Scene, SetupError, StepError, MAX_DETECTIONS, MAX_LENGTH,
};

use crate::kinematics::{JointKind, Kinematics, Link};
use crate::rng::{self, Stream};
use crate::se3::{pose_from_vector, so3_exp, so3_log, Pose};
use crate::Real;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;
use frame::{ArmFrame, FrameData, Model};
use heapless::Vec;
use lanes::{Block, Rigid};
use layout::{part, Layout};
use nalgebra::Vector3;
use rand_core::Rng;
#[cfg(feature = "guide")]
use motion::NoiseProposal;
use update::{Job, Proposal};

/// The least precision a tool's frame must add to a camera reading's noise,
/// in prior precisions, for it to count: where the posterior is barely
/// narrower than the prior, `posterior / prior` divides two nearly equal
/// precisions estimated from a finite cloud, and its mean is a ratio of
/// noise (measured: means of 5 prior deviations from an ECM roll the tool
/// hardly sees).
pub const MIN_SHAKE_GAIN: f64 = 1.0;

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

fn empty_estimate<T: Real, const S: usize>() -> Estimate<T, S> {
    let zero = T::zero();
    Estimate { lumped: [zero; 6], errors: [zero; S], error_count: 0, best_lumped: [zero; 6], best_errors: [zero; S] }
}

impl<T: Real, K: Kinematics<T> + Sync, const N: usize, const S: usize> Tracker<T, K, N, S> {
    const CAPACITY_OK: () = assert!(N > 0 && N <= 1 << 31, "1 <= N <= 2^31 particles");

    /// Sets up a tracker with all `N` particles and draws them from the
    /// initial distribution.
    pub fn new<R: Rng + ?Sized>(scene: Scene<T, K>, config: Config<T>, rng: &mut R) -> Result<Self, SetupError> {
        Self::with_particles(scene, config, N, rng)
    }

    /// As [`Tracker::new`] with `particles <= N` in use: one build (one
    /// capacity) serves every particle count a caller picks at run time.
    pub fn with_particles<R: Rng + ?Sized>(
        scene: Scene<T, K>,
        config: Config<T>,
        particles: usize,
        rng: &mut R,
    ) -> Result<Self, SetupError> {
        let mut slot = MaybeUninit::uninit();
        Self::init_in(&mut slot, scene, config, particles, rng)?;
        // SAFETY: `init_in` returned Ok, so it initialised `slot` in full.
        #[allow(unsafe_code)]
        Ok(unsafe { slot.assume_init() })
    }

    /// As [`Tracker::with_particles`], built where it will live: in `slot`
    /// (a `static`, a caller's buffer) rather than on the stack and then
    /// moved. A tracker is tens of kilobytes, and built by value it passes
    /// through the stack two or three times on its way, which on a Cortex-M
    /// costs more RAM than the tracker itself. On error `slot` is left as
    /// it was (nothing is written before the scene and settings pass).
    #[allow(unsafe_code)]
    pub fn init_in<'a, R: Rng + ?Sized>(
        slot: &'a mut MaybeUninit<Self>,
        scene: Scene<T, K>,
        config: Config<T>,
        particles: usize,
        rng: &mut R,
    ) -> Result<&'a mut Self, SetupError> {
        #[allow(clippy::let_unit_value)]
        let () = Self::CAPACITY_OK;
        if particles == 0 || particles > N {
            return Err(SetupError::ParticleCount);
        }
        let layout = Layout::check(&scene, &config, S)?;
        let zero = T::zero();
        let state = Particle { pose: [zero; 7], errors: [zero; S] };
        let p = slot.as_mut_ptr();
        // SAFETY: `p` points to memory for one `Self` (it comes from `slot`).
        // Each field is written once through a raw field pointer, the
        // particle arrays element by element, so no reference to
        // uninitialised memory is ever made and no array is built on the
        // stack; nothing can fail or unwind between the first write and
        // the last, so a half-written value is never observed or dropped.
        unsafe {
            addr_of_mut!((*p).n).write(particles);
            addr_of_mut!((*p).scene).write(scene);
            addr_of_mut!((*p).config).write(config);
            addr_of_mut!((*p).layout).write(layout);
            let store = addr_of_mut!((*p).particles);
            let states = addr_of_mut!((*store).states).cast::<Particle<T, S>>();
            let log_w = addr_of_mut!((*store).log_w).cast::<T>();
            let log_l = addr_of_mut!((*store).log_l).cast::<T>();
            let ancestor = addr_of_mut!((*store).ancestor).cast::<u32>();
            for i in 0..N {
                states.add(i).write(state);
                log_w.add(i).write(zero);
                log_l.add(i).write(zero);
                ancestor.add(i).write(0);
            }
            addr_of_mut!((*p).estimate).write(empty_estimate());
            addr_of_mut!((*p).fresh).write(true);
            addr_of_mut!((*p).lost_frames).write(0);
            addr_of_mut!((*p).fit_average).write(T::one());
            addr_of_mut!((*p).outlier_frames).write(0);
            addr_of_mut!((*p).own_frame_only).write(false);
            addr_of_mut!((*p).last_joints).write(Vec::new());
            addr_of_mut!((*p).last_camera_joints).write(Vec::new());
            addr_of_mut!((*p).last_time).write(None);
        }
        // SAFETY: every field of `*p` was written above.
        let t = unsafe { slot.assume_init_mut() };
        // Exhaustive on purpose: a new field stops this from compiling until
        // it is written above too.
        let Self {
            n: _,
            scene: _,
            config: _,
            layout: _,
            particles: Fixed { states: _, log_w: _, log_l: _, ancestor: _ },
            estimate: _,
            fresh: _,
            lost_frames: _,
            fit_average: _,
            outlier_frames: _,
            own_frame_only: _,
            last_joints: _,
            last_camera_joints: _,
            last_time: _,
        } = t;
        t.reinitialize(rng);
        Ok(t)
    }
}

#[cfg(feature = "alloc")]
impl<T: Real + Default, K: Kinematics<T> + Sync, const S: usize> HeapTracker<T, K, S> {
    /// The most particles a heap tracker takes (re-sampling marks slots in
    /// bit 31 of a `u32`).
    pub const MAX_PARTICLES: usize = 1 << 31;

    /// Sets up a tracker with `particles` particles on the heap and draws
    /// them from the initial distribution.
    pub fn on_heap<R: Rng + ?Sized>(
        scene: Scene<T, K>,
        config: Config<T>,
        particles: usize,
        rng: &mut R,
    ) -> Result<Self, SetupError> {
        if particles == 0 || particles > Self::MAX_PARTICLES {
            return Err(SetupError::ParticleCount);
        }
        let layout = Layout::check(&scene, &config, S)?;
        let mut t = Self {
            n: particles,
            scene,
            config,
            layout,
            particles: Heap::new(particles),
            estimate: empty_estimate(),
            fresh: true,
            lost_frames: 0,
            fit_average: T::one(),
            outlier_frames: 0,
            own_frame_only: false,
            last_joints: Vec::new(),
            last_camera_joints: Vec::new(),
            last_time: None,
        };
        t.reinitialize(rng);
        Ok(t)
    }
}

impl<T: Real, K: Kinematics<T> + Sync, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    fn model(&self) -> Model<'_, T, K> {
        Model { scene: &self.scene, config: &self.config, layout: self.layout }
    }

    /// Particles in use; `n <= capacity` holds from setup on.
    fn live(&self) -> usize {
        self.n.min(self.particles.capacity())
    }

    /// Draws fresh particles from the initial distribution (after the tool
    /// was lost, say). The scene and configuration stay.
    pub fn reinitialize<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let live = self.live();
        let st = Stream::new(rng);
        let m = Model { scene: &self.scene, config: &self.config, layout: self.layout };
        let parts = self.particles.parts();
        let mut at = 0;
        for chunk in parts.states[..live].chunks_mut(lanes::L) {
            let mut b = Block::load(chunk);
            m.draw_initial(st, at, &mut b);
            b.store(chunk);
            at += chunk.len();
        }
        for w in parts.log_w[..live].iter_mut() {
            *w = T::zero();
        }
        self.fresh = true;
        self.own_frame_only = false;
        self.lost_frames = 0;
        self.fit_average = T::one();
        self.compute_estimate();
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

    /// One frame: predict with the motion model, weight by the observation
    /// models, re-sample if needed, update the estimate.
    ///
    /// A refused frame (`Err`) leaves the tracker exactly as it was.
    pub fn step<R: Rng + ?Sized>(&mut self, frame: &Frame<'_, T>, rng: &mut R) -> Result<Diagnostics<T>, StepError> {
        let mut data = self.model().prepare(frame)?;
        let periods = self.periods_since(frame.time)?;
        let outlier = self.jumps(frame, periods);
        let (last, held);
        let frame = if outlier {
            // Predict from the last accepted readings, weigh by nothing.
            last = (self.last_joints.clone(), self.last_camera_joints.clone());
            held = Frame { joints: &last.0, camera_joints: &last.1, cameras: &[], time: frame.time };
            data = self.model().prepare(&held)?;
            self.outlier_frames = self.outlier_frames.saturating_add(1);
            &held
        } else {
            self.outlier_frames = 0;
            frame
        };
        // How far the tracked tool readings moved since the last frame, for
        // the walk (`motion`): nothing on a fresh tracker or an outlier.
        if !self.last_joints.is_empty() {
            let (now, before) = (self.layout.tool_readings(frame.joints), self.layout.tool_readings(&self.last_joints));
            for ((d, q), p) in data.moved.iter_mut().zip(now).zip(before) {
                *d = *q - *p;
            }
        }
        let mut diag = Diagnostics::empty(data.skipped);
        diag.outlier_readings = outlier;
        // The walk's standard deviations grow with the square root of the
        // time since the last frame (its variance with the time).
        let walk = T::of(periods).sqrt();
        self.own_frame_only = data.any;
        if data.any {
            self.update(&data, walk, &mut diag, rng);
        } else if !self.fresh {
            // Nothing to weigh by: predict only. (A fresh tracker keeps its
            // initial draw for the first frame that shows the tool.)
            let st = Stream::new(rng);
            let live = self.live();
            let m = Model { scene: &self.scene, config: &self.config, layout: self.layout };
            update::predict(&m, &Rigid::of(&data.fk_nb), walk, &data.moved, st, &mut self.particles.parts().states[..live]);
        }
        self.last_joints = config::per_reading(frame.joints);
        self.last_camera_joints = config::per_reading(frame.camera_joints);
        // A frame without a time keeps the last one's: times must still
        // increase across it (else one untimed frame would let the next go
        // back in time).
        if frame.time.is_some() {
            self.last_time = frame.time;
        }
        let (ess, resampled) = self.settle(data.any.then_some(&data.fk_nb), rng);
        diag.effective_particles = ess;
        diag.resampled |= resampled;
        if data.any {
            let seen = diag.points_associated + diag.edges_associated + diag.keypoints_used;
            // Nothing associated, or a converged wrong mode: the estimate's
            // fit, averaged over about `lost_after` frames (one frame's fit
            // is noisy: misses, clutter, a wrong match under the gate),
            // below `fit::FIT_LOST` (see `fit`).
            let fit = self.estimate_fit(&data);
            if let Some(f) = fit {
                let span = T::of(f64::from(self.config.lost_after.max(1)));
                self.fit_average += (f - self.fit_average) / span;
            }
            diag.fit = fit.unwrap_or_else(T::one);
            diag.poor_fit = self.fit_average < T::of(fit::FIT_LOST);
            self.lost_frames = if seen == 0 { self.lost_frames.saturating_add(1) } else { 0 };
        }
        diag.lost = self.is_lost();
        Ok(diag)
    }

    /// The settings' camera-reading noise prior, `N(0,
    /// diag(camera_joint_noise_std^2))`; `None` when the tracker draws no
    /// such noise (a stationary camera, or no `camera_joint_noise_std`).
    pub fn noise_prior(&self) -> Option<CameraNoise<T>> {
        let count = self.layout.noise_count;
        (count > 0).then(|| CameraNoise::centred(self.config.camera_joint_noise_std.get(..count).unwrap_or(&[])))
    }

    /// The camera-reading noise the particles carry after the last step
    /// (this frame's shake, `motion`), as its weighted mean and standard
    /// deviation per camera-arm reading: the posterior marginal of the
    /// noise. `None` when the tracker draws no such noise or has not yet
    /// stepped on a frame that showed the tool.
    pub fn camera_noise(&self) -> Option<CameraNoise<T>> {
        let count = self.layout.noise_count;
        if count == 0 || self.fresh {
            return None;
        }
        let live = self.live();
        let (states, log_w) = (&self.particles.states()[..live], &self.particles.log_w()[..live]);
        let max = log_w.iter().copied().fold(log_w.first().copied()?, |a, b| if b > a { b } else { a });
        let mut out = CameraNoise::centred(&[]);
        out.count = count;
        let (mut sum, mut second) = (T::zero(), [T::zero(); MAX_READINGS]);
        for (s, w) in states.iter().zip(log_w) {
            let w = (*w - max).exp();
            sum += w;
            for ((m, s2), n) in out.mean.iter_mut().zip(second.iter_mut()).zip(self.layout.noise(&s.errors)) {
                *m += w * *n;
                *s2 += w * *n * *n;
            }
        }
        for ((m, sd), s2) in out.mean.iter_mut().zip(out.std.iter_mut()).zip(&second).take(count) {
            *m /= sum;
            let var = *s2 / sum - *m * *m;
            *sd = if var > T::zero() { var.sqrt() } else { T::zero() };
        }
        Some(out)
    }

    /// What the last frame's image said of the camera's shake, as a
    /// Gaussian likelihood per camera-arm reading: the particles' noise
    /// after the step ([`Self::camera_noise`], the posterior marginal over
    /// the slow state) divided by the prior ([`Self::noise_prior`]), in
    /// information form (`1 / s^2 = 1 / s_post^2 - 1 / s_prior^2`, `mu /
    /// s^2 = mu_post / s_post^2`); a reading where the image added less than
    /// [`MIN_SHAKE_GAIN`] prior precisions gets an infinite deviation. For
    /// other tools under the same camera arm (`multi`): read it from every
    /// tool after its step and before any [`Self::weigh_by_noise`]. `None`
    /// where it would not be one shake seen by this tool alone: no
    /// camera-reading noise, a tracker that is fresh or lost, a last frame
    /// that did not weigh the particles (nothing seen, or outlier
    /// readings), particles already weighed by other tools since
    /// ([`Self::weigh_by_noise`]: their information would come back), and
    /// All Unknowns (its camera-arm errors are its own and its noise their
    /// residual).
    pub fn shake_likelihood(&self) -> Option<CameraNoise<T>> {
        if !self.own_frame_only || self.is_lost() || self.layout.camera_count > 0 {
            return None;
        }
        let (post, prior) = (self.camera_noise()?, self.noise_prior()?);
        let mut out = post;
        let readings = out.mean.iter_mut().zip(out.std.iter_mut()).zip(prior.deviations());
        for ((m, s), p0) in readings.take(post.count) {
            let (p_post, p_prior) = (T::one() / (*s * *s), T::one() / (*p0 * *p0));
            let gain = p_post - p_prior;
            (*m, *s) = if gain > p_prior * T::of(MIN_SHAKE_GAIN) && p_post.is_finite() {
                (*m * p_post / gain, T::one() / gain.sqrt())
            } else {
                (T::zero(), T::of(f64::INFINITY))
            };
        }
        Some(out)
    }

    /// Weighs the particles, after [`Self::step`], by `likelihood`: what
    /// the frames of other tools under the same camera arm say of this
    /// frame's shake (`multi::shake_of_others`), a Gaussian per camera-arm
    /// reading (an infinite deviation for a reading it says nothing of).
    /// Each particle's weight is multiplied by `prod_j N(n_ij; mean_j,
    /// std_j^2)`, `n_i` its camera-reading noise, so its slow state (Lumped
    /// Error, joint errors) gains what the other tools saw through the
    /// noise it was drawn with; then, as at the end of a step, the
    /// particles are re-sampled when the effective sample size falls below
    /// `resample_threshold N` (and moved apart by the regularisation
    /// kernel, `regularize`), and the estimate is made again. Returns the
    /// effective sample size after the weighing.
    ///
    /// Once per frame: `StepError::InvalidNoiseLikelihood`, the tracker
    /// unchanged, when it draws no camera-reading noise, its last step did
    /// not weigh the particles by a frame (nothing seen, outlier readings,
    /// no step yet: its noise is then the prior's and no slow state would
    /// gain), they were weighed by this call since (the other tools'
    /// frames would count twice), or `likelihood` does not fit (its count;
    /// a mean that is not finite; a deviation that is not positive).
    pub fn weigh_by_noise<R: Rng + ?Sized>(&mut self, likelihood: &CameraNoise<T>, rng: &mut R) -> Result<T, StepError> {
        let count = self.layout.noise_count;
        let fits = likelihood.count == count
            && count > 0
            && self.own_frame_only
            && likelihood.means().iter().all(|m| m.is_finite())
            && likelihood.deviations().iter().all(|s| *s > T::zero());
        if !fits {
            return Err(StepError::InvalidNoiseLikelihood);
        }
        let live = self.live();
        let layout = self.layout;
        let parts = self.particles.parts();
        let half = T::of(0.5);
        for (s, w) in parts.states[..live].iter().zip(parts.log_w[..live].iter_mut()) {
            for ((n, m), sd) in layout.noise(&s.errors).iter().zip(likelihood.means()).zip(likelihood.deviations()) {
                // An infinite deviation adds nothing (z = 0).
                let z = (*n - *m) / *sd;
                *w -= z * z * half;
            }
        }
        // The copies move apart as after a step's re-sampling, in the
        // weighed frame's chart (without it the orientation's spread
        // collapsed: measured, results.md). That frame's readings are the
        // last accepted ones.
        let chart = self.scene.robot.chain(0, self.layout.n_b, &self.last_joints);
        let (ess, _) = self.settle(Some(&chart), rng);
        self.own_frame_only = false;
        Ok(ess)
    }

    /// The end of a weighing: normalises the weights, re-samples when the
    /// effective sample size is below `resample_threshold N` (moving the
    /// copies apart by the regularisation kernel in `chart`, a frame's
    /// `FK_{n_b}(q~)`, if given) and makes the estimate. Returns the
    /// effective sample size before any re-sampling, and whether it
    /// re-sampled.
    fn settle<R: Rng + ?Sized>(&mut self, chart: Option<&Pose<T>>, rng: &mut R) -> (T, bool) {
        let live = self.live();
        let nf = T::of(live as f64);
        let parts = self.particles.parts();
        let (sum, ess) = resample::normalize(&mut parts.log_w[..live]).unwrap_or((nf, nf));
        let resampled = ess < self.config.resample_threshold * nf;
        if resampled {
            self.resample(sum, rng);
            if let Some(chart) = chart {
                self.regularize(chart, rng);
            }
        }
        self.compute_estimate();
        (ess, resampled)
    }

    /// Frame periods since the last accepted frame (`Config::frame_period`;
    /// at most [`MAX_WALK_PERIODS`]): 1 when this frame or the last has no
    /// time. A time that is not after the last one refuses the frame.
    fn periods_since(&self, time: Option<f64>) -> Result<f64, StepError> {
        let Some(t) = time else { return Ok(1.0) };
        if !t.is_finite() {
            return Err(StepError::TimeNotIncreasing);
        }
        let Some(last) = self.last_time else { return Ok(1.0) };
        if !(t > last) {
            return Err(StepError::TimeNotIncreasing);
        }
        Ok(((t - last) / self.config.frame_period.to_f64()).min(MAX_WALK_PERIODS))
    }

    /// Whether `frame`'s readings jump from the last accepted ones by more
    /// than `Config::reading_jump` per frame period (`periods` of them have
    /// passed, at least one is allowed; and fewer than `OUTLIER_PATIENCE`
    /// frames in a row were set aside already). A fresh tracker has nothing
    /// to compare with.
    fn jumps(&self, frame: &Frame<'_, T>, periods: f64) -> bool {
        if self.last_joints.is_empty() || self.outlier_frames >= config::OUTLIER_PATIENCE {
            return false;
        }
        let reach = T::of(periods.max(1.0));
        let [rev, pri] = self.config.reading_jump.map(|x| x * reach);
        // Any reading of `robot` farther from its last accepted value than
        // the bound of its kind; branch readings (the jaw) are angles.
        let far = |robot: &K, now: &[T], before: &[T]| {
            now.iter().zip(before).enumerate().any(|(k, (q, p))| {
                let d = (*q - *p).abs();
                match (k < robot.joint_count()).then(|| robot.joint_kind(k)) {
                    Some(JointKind::Prismatic) => d > pri,
                    _ => d > rev,
                }
            })
        };
        let arm = match &self.scene.mount {
            crate::lumped::Mount::OnArm(a) => far(&a.arm, frame.camera_joints, &self.last_camera_joints),
            crate::lumped::Mount::Stationary { .. } => false,
        };
        far(&self.scene.robot, frame.joints, &self.last_joints) || arm
    }

    /// One weighing pass over every particle (see `update::weigh`).
    fn weigh<R: Rng + ?Sized>(&mut self, data: &FrameData<T>, proposal: Proposal<T>, tries: usize, rng: &mut R) -> update::Best<T> {
        let live = self.live();
        let m = Model { scene: &self.scene, config: &self.config, layout: self.layout };
        let parts = self.particles.parts();
        let guided = cfg!(feature = "guide") && tries == 1 && self.config.guided_walk;
        // The particle with the highest weight (the first of equals): the
        // reference of the frame's noise fit and guided walk, where either
        // is used.
        let reference = match proposal {
            Proposal::Frame(_) if guided || m.has_camera_noise() => {
                let mut best: Option<(usize, T)> = None;
                for (i, w) in parts.log_w[..live].iter().enumerate() {
                    if best.is_none_or(|(_, b)| *w > b) {
                        best = Some((i, *w));
                    }
                }
                best.and_then(|(i, _)| parts.states.get(i))
            }
            _ => None,
        };
        let chart = Rigid::of(&data.fk_nb);
        // The tracked errors' steps, the same for every particle of the pass.
        let steps = match proposal {
            Proposal::Frame(scale) => m.error_steps(scale, Some(&data.moved)),
            Proposal::Jitter(scale) => m.error_steps(scale, None),
            Proposal::Initial => m.error_steps(T::zero(), None),
        };
        let mut noise = m.noise_prior();
        // The guided walk (`guide`) for a frame's single candidate per slot;
        // it draws the camera-reading noise too, linearised at zero noise
        // or, where the reference pairs too few features there (a large
        // camera shake), at the noise fitted to the frame
        // (`motion::noise_proposal`), which is the noise's proposal when
        // there is no guide.
        #[cfg(feature = "guide")]
        let guide = {
            let try_guide = |noise: &NoiseProposal<T>| match (reference, proposal) {
                (Some(r), Proposal::Frame(_)) if guided => m.guide(data, r, noise, &chart, &steps),
                _ => None,
            };
            let mut guide = try_guide(&noise);
            if let Some(r) = reference.filter(|_| guide.is_none() && m.has_camera_noise()) {
                noise = m.noise_proposal(r, data, Stream::new(rng));
                guide = try_guide(&noise);
            }
            guide
        };
        #[cfg(not(feature = "guide"))]
        if let Some(r) = reference.filter(|_| m.has_camera_noise()) {
            noise = m.noise_proposal(r, data, Stream::new(rng));
        }
        let job = Job {
            proposal,
            tries,
            stream: Stream::new(rng),
            noise,
            chart,
            steps,
            #[cfg(feature = "guide")]
            guide: guide.as_ref(),
            #[cfg(not(feature = "guide"))]
            guide: core::marker::PhantomData,
        };
        let threads = self.config.threads;
        update::weigh(&m, data, &job, threads, &mut parts.states[..live], &parts.log_w[..live], &mut parts.log_l[..live])
            .unwrap_or(update::Best { index: 0, log_weight: T::zero(), points: 0, edges: 0, keypoints: 0 })
    }

    /// Effective sample size of `log_w + a log_l`.
    fn ess_with(&mut self, a: T) -> T {
        let live = self.live();
        let parts = self.particles.parts();
        let (lw, ll) = (&parts.log_w[..live], &parts.log_l[..live]);
        let plus = Some((ll, a));
        let max = lanes::max_of(lw, plus);
        let (s, s2) = lanes::exp_sums(lw, plus, max);
        s * s / s2
    }

    /// Predicts and weighs the particles by a frame that shows the tool.
    ///
    /// When applying the whole frame at once would leave fewer than
    /// `resample_threshold * N` effective particles, the frame is applied in
    /// stages (progressive correction, up to [`Config::max_stages`]): each
    /// stage applies the largest fraction `a` of the remaining log-likelihood
    /// that keeps the effective sample size at that level, re-samples, moves
    /// the copies apart with a motion step scaled by [`Config::stage_jitter`],
    /// and evaluates the frame afresh. The fractions add up to 1, so the
    /// frame counts exactly once.
    fn update<R: Rng + ?Sized>(&mut self, data: &FrameData<T>, walk: T, diag: &mut Diagnostics<T>, rng: &mut R) {
        let (first, tries) = if self.fresh {
            (Proposal::Initial, self.config.init_tries)
        } else {
            (Proposal::Frame(walk), self.config.step_tries)
        };
        self.fresh = false;
        let live = self.live();
        let target = self.config.resample_threshold * T::of(live as f64);
        let mut remaining = T::one();
        let mut stage = 1;
        let mut best = self.weigh(data, first, tries, rng);
        loop {
            let a = if stage < self.config.max_stages { self.stage_fraction(remaining, target) } else { remaining };
            let parts = self.particles.parts();
            let (lw, ll) = (&mut parts.log_w[..live], &parts.log_l[..live]);
            let before = log_sum_exp(lw);
            for (w, l) in lw.iter_mut().zip(ll) {
                *w += a * *l;
            }
            diag.log_likelihood += log_sum_exp(lw) - before;
            remaining -= a;
            if !(remaining > T::EPSILON) {
                break;
            }
            let n = T::of(live as f64);
            let (sum, _) = resample::normalize(lw).unwrap_or((n, n));
            self.resample(sum, rng);
            diag.resampled = true;
            // The copies move apart by the cloud's own kernel; where it
            // cannot (a state too large, no spread), by the walk.
            let moved = self.regularize(&data.fk_nb, rng);
            let walk = if moved { T::zero() } else { self.config.stage_jitter };
            best = self.weigh(data, Proposal::Jitter(walk), 1, rng);
            stage += 1;
        }
        diag.points_associated = best.points;
        diag.edges_associated = best.edges;
        diag.keypoints_used = best.keypoints;
        diag.stages = stage as u8;
        diag.updated = true;
    }

    /// The largest fraction `a` of the `remaining` log-likelihood that keeps
    /// the effective sample size of `log_w + a log_l` at `target` (all of
    /// it when that does not fall below the target), and at least 5% of it.
    ///
    /// Each evaluation is a pass with an `exp` per particle, so the search
    /// is a safeguarded secant method rather than bisection: for weights
    /// whose log-likelihood spread is Gaussian, `ln ESS(a)` falls as `-a^2`
    /// (the weights are log-normal), so `g = ln ESS - ln target` is close
    /// to linear in `a^2` and a secant step in `a^2` lands near the root;
    /// the bracket `[lo, hi]` always holds it, and the step is kept inside
    /// it (Illinois rule against one-sided stalls). It stops once the ESS
    /// is within 1% above the target: on the sample sequences 5.4 to 6.6
    /// passes per search on average, the two ends included, where the
    /// 12-step bisection took 13.
    fn stage_fraction(&mut self, remaining: T, target: T) -> T {
        let ln_target = target.ln();
        let g = |s: &mut Self, a: T| s.ess_with(a).ln() - ln_target;
        let g_hi0 = g(self, remaining);
        if !(g_hi0 < T::zero()) {
            return remaining;
        }
        let least = remaining * T::of(0.05);
        let g_lo0 = g(self, T::zero());
        if !(g_lo0 > T::zero()) {
            return least;
        }
        // Bracket in b = a^2: g(lo) > 0 > g(hi).
        let (mut lo, mut hi) = (T::zero(), remaining * remaining);
        let (mut g_lo, mut g_hi) = (g_lo0, g_hi0);
        let tolerance = T::of(0.01);
        let width = hi;
        // Which end the last step replaced (Illinois: an end kept twice
        // has its value halved, so the secant cannot stall against it).
        let mut side = 0i8;
        for _ in 0..12 {
            // Secant in b, kept 1% of the bracket away from its ends.
            let mut b = hi - g_hi * (hi - lo) / (g_hi - g_lo);
            let margin = (hi - lo) * T::of(0.01);
            b = if b < lo + margin { lo + margin } else if b > hi - margin { hi - margin } else { b };
            let gb = g(self, b.sqrt());
            if !(gb < T::zero()) {
                lo = b;
                g_lo = gb;
                if gb <= tolerance {
                    break;
                }
                if side == 1 {
                    g_hi *= T::of(0.5);
                }
                side = 1;
            } else {
                hi = b;
                g_hi = gb;
                if side == -1 {
                    g_lo *= T::of(0.5);
                }
                side = -1;
            }
            if hi - lo < width * T::of(1e-6) {
                break;
            }
        }
        let a = lo.sqrt();
        if a > least { a } else { least }
    }

    /// Moves the just re-sampled particles apart by the regularisation
    /// kernel (`regularize`); false if it could not.
    fn regularize<R: Rng + ?Sized>(&mut self, chart: &Pose<T>, rng: &mut R) -> bool {
        let live = self.live();
        let errors = self.layout.tool_count + self.layout.camera_count;
        let st = Stream::new(rng);
        regularize::regularize(&mut self.particles.parts().states[..live], errors, chart, self.config.stage_jitter, st)
    }

    fn resample<R: Rng + ?Sized>(&mut self, sum: T, rng: &mut R) {
        let u: T = rng::unit(rng);
        let n = self.live();
        let parts = self.particles.parts();
        resample::systematic(&parts.log_w[..n], sum, u, &mut parts.ancestor[..n]);
        for i in 0..n {
            // `systematic` only names particles below n.
            let a = parts.ancestor[i] as usize;
            if a != i && a < n {
                parts.states[i] = parts.states[a];
            }
            parts.log_w[i] = T::zero();
        }
    }

    /// The estimate of the current particles (see `estimate`).
    fn compute_estimate(&mut self) {
        let live = self.live();
        let m = self.model();
        let arm = if self.layout.noise_count > 0 { ArmFrame::new(&self.scene.mount, &self.last_camera_joints) } else { None };
        let arm = arm.filter(|_| self.last_camera_joints.len() == self.layout.noise_count);
        let e = estimate::compute(&m, arm.as_ref(), &self.particles.states()[..live], &self.particles.log_w()[..live]);
        self.estimate = e;
    }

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
    fn estimate_fit(&self, data: &FrameData<T>) -> Option<T> {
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

/// `ln sum exp(x)` without overflow.
fn log_sum_exp<T: Real>(x: &[T]) -> T {
    let max = x.iter().copied().fold(-T::of(f64::INFINITY), |a, b| if b > a { b } else { a });
    if !max.is_finite() {
        // Empty (-inf) or NaN / +inf: nothing to add.
        return max;
    }
    max + lanes::exp_sums(x, None, max).0.fast_ln()
}
