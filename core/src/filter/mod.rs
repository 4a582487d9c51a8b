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
//! - The rotation estimate is the Karcher mean on SO(3), not the mean of
//!   axis-angle vectors (see `estimate`).
//! - The first frame after (re-)initialisation weights the initial
//!   distribution directly; later frames predict, then update.
//! - Three additions, each off when set to 1 / empty: several proposals per
//!   particle slot (`init_tries`, `step_tries`), progressive correction for
//!   frames far sharper than the prediction (`max_stages`), and the white
//!   noise of camera-arm readings (`camera_joint_noise_std`, see [`motion`]).
//!
//! Module map: [`types`] (inputs, outputs), `likelihood` (a frame against one
//! state), [`motion`] (initial draw, random walk), [`observation`] (the
//! paper's observation models), [`resample`], `estimate`.

pub mod config;
mod estimate;
mod likelihood;
pub mod motion;
pub mod observation;
pub mod resample;
pub mod types;

pub use config::{Config, ConfigError, KeypointCombination, Mode, PerReading, MAX_READINGS};
pub use types::{
    CameraObservations, Diagnostics, Estimate, Frame, KeypointDetection, Scene, SetupError,
    StepError, MAX_DETECTIONS,
};

use crate::kinematics::{Kinematics, Link, MAX_JOINTS};
use crate::rng;
use crate::se3::{pose_from_vector, so3_log, Pose};
use crate::Real;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;
use heapless::Vec;
use likelihood::{FrameData, Score};
use nalgebra::Vector3;
use rand_core::Rng;

/// Which readings carry tracked errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    /// The n_b the model is evaluated at (0 under All Unknowns).
    n_b: usize,
    /// Tool readings tracked: `n_b..n_b + tool_count` (all from n_b on, or none).
    tool_count: usize,
    /// Camera-arm readings tracked (All Unknowns on an arm), all or none.
    camera_count: usize,
    /// Camera-arm readings whose white noise each particle carries (see
    /// [`motion`]); stored after the tracked errors.
    noise_count: usize,
}

/// `x[at..at + len]`, or empty if that is out of range.
///
/// Every list the tracker indexes by its layout has been checked against it
/// at setup (`Tracker::check`, `Config::validate`), so this never cuts
/// anything short. It exists because the compiler cannot see those checks:
/// plain indexing would leave a panic path in the firmware build (see the
/// `panic-never` feature of lumped-ffi).
fn part<X>(x: &[X], at: usize, len: usize) -> &[X] {
    x.get(at..at.saturating_add(len)).unwrap_or(&[])
}

/// [`part`], mutable.
fn part_mut<X>(x: &mut [X], at: usize, len: usize) -> &mut [X] {
    x.get_mut(at..at.saturating_add(len)).unwrap_or(&mut [])
}

impl Layout {
    /// A state's tracked tool errors (or a per-state list in that order).
    fn tool<X>(self, e: &[X]) -> &[X] {
        part(e, 0, self.tool_count)
    }
    fn tool_mut<X>(self, e: &mut [X]) -> &mut [X] {
        part_mut(e, 0, self.tool_count)
    }
    /// A state's tracked camera-arm errors.
    fn camera<X>(self, e: &[X]) -> &[X] {
        part(e, self.tool_count, self.camera_count)
    }
    fn camera_mut<X>(self, e: &mut [X]) -> &mut [X] {
        part_mut(e, self.tool_count, self.camera_count)
    }
    /// A state's camera-reading noise.
    fn noise<X>(self, e: &[X]) -> &[X] {
        part(e, self.tool_count + self.camera_count, self.noise_count)
    }
    fn noise_mut<X>(self, e: &mut [X]) -> &mut [X] {
        part_mut(e, self.tool_count + self.camera_count, self.noise_count)
    }
    /// The tracked tool readings' entries of a per-reading list (readings
    /// n_b.., or the settings for them).
    fn tool_readings<X>(self, x: &[X]) -> &[X] {
        part(x, self.n_b, self.tool_count)
    }
    fn tool_readings_mut<X>(self, x: &mut [X]) -> &mut [X] {
        part_mut(x, self.n_b, self.tool_count)
    }
}

/// One particle's state: the Lumped Error `[w; b]` and the joint errors
/// (tracked tool readings, tracked camera readings, camera-reading noise).
#[derive(Debug, Clone, Copy, PartialEq)]
struct State<T, const S: usize> {
    lumped: [T; 6],
    errors: [T; S],
}

/// Where a particle's candidates come from in [`Tracker::weigh`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Proposal<T> {
    /// The current state, then fresh draws from the initial distribution.
    Initial,
    /// A frame's motion step. With camera-reading noise the tries share one
    /// walk and differ in the noise (so a slot's weight estimates the
    /// likelihood of its slow state with the noise averaged out); without,
    /// each try is a walk of its own.
    Frame,
    /// A jitter between update stages: a walk scaled by the value, noise kept.
    Jitter(T),
}

/// The Lumped Error tracker with capacity for `N` particles and `S` joint errors.
///
/// Owns everything it needs; no allocation. `size_of::<Tracker<..>>()` is its
/// whole memory (the README lists it per configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct Tracker<T: Real, K, const N: usize, const S: usize> {
    /// Particles in use (`<= N`; read it through `live()`).
    n: usize,
    scene: Scene<T, K>,
    config: Config<T>,
    layout: Layout,
    states: [State<T, S>; N],
    log_w: [T; N],
    /// The current frame's log-likelihood per particle (scratch).
    log_l: [T; N],
    /// Re-sampling scratch.
    ancestor: [u16; N],
    estimate: Estimate<T, S>,
    /// No frame has updated the particles since the initial draw.
    fresh: bool,
    lost_frames: u16,
    last_joints: PerReading<T>,
    last_camera_joints: PerReading<T>,
}

impl<T: Real, K: Kinematics<T>, const N: usize, const S: usize> Tracker<T, K, N, S> {
    const CAPACITY_OK: () = assert!(N > 0 && N <= 32768, "1 <= N <= 32768 particles");

    /// Sets up a tracker with all `N` particles and draws them from the
    /// initial distribution.
    pub fn new<R: Rng + ?Sized>(
        scene: Scene<T, K>,
        config: Config<T>,
        rng: &mut R,
    ) -> Result<Self, SetupError> {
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
        let layout = Self::check(&scene, &config)?;
        let zero = T::zero();
        let state = State { lumped: [zero; 6], errors: [zero; S] };
        let estimate = Estimate {
            lumped: [zero; 6],
            errors: [zero; S],
            error_count: 0,
            best_lumped: [zero; 6],
            best_errors: [zero; S],
        };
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
            let states = addr_of_mut!((*p).states).cast::<State<T, S>>();
            let log_w = addr_of_mut!((*p).log_w).cast::<T>();
            let log_l = addr_of_mut!((*p).log_l).cast::<T>();
            let ancestor = addr_of_mut!((*p).ancestor).cast::<u16>();
            for i in 0..N {
                states.add(i).write(state);
                log_w.add(i).write(zero);
                log_l.add(i).write(zero);
                ancestor.add(i).write(0);
            }
            addr_of_mut!((*p).estimate).write(estimate);
            addr_of_mut!((*p).fresh).write(true);
            addr_of_mut!((*p).lost_frames).write(0);
            addr_of_mut!((*p).last_joints).write(Vec::new());
            addr_of_mut!((*p).last_camera_joints).write(Vec::new());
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
            states: _,
            log_w: _,
            log_l: _,
            ancestor: _,
            estimate: _,
            fresh: _,
            lost_frames: _,
            last_joints: _,
            last_camera_joints: _,
        } = t;
        t.reinitialize(rng);
        Ok(t)
    }

    fn check(scene: &Scene<T, K>, config: &Config<T>) -> Result<Layout, SetupError> {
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
        config.validate(readings, cam_readings).map_err(SetupError::Config)?;
        let noise_count = if config.camera_joint_noise_std.is_empty() { 0 } else { cam_readings };
        let (n_b, tool_count, camera_count) = match config.mode {
            Mode::Lumped => (scene.n_b, 0, 0),
            Mode::LumpedJoints => (scene.n_b, readings - scene.n_b, 0),
            Mode::AllUnknowns => (0, readings, cam_readings),
        };
        let layout = Layout { n_b, tool_count, camera_count, noise_count };
        if tool_count + camera_count + noise_count > S {
            return Err(SetupError::StateCapacity);
        }
        Ok(layout)
    }

    /// Draws fresh particles from the initial distribution (after the tool
    /// was lost, say). The scene and configuration stay.
    pub fn reinitialize<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        for p in 0..self.live() {
            self.states[p] = self.draw_initial(rng);
            self.log_w[p] = T::zero();
        }
        self.fresh = true;
        self.lost_frames = 0;
        self.compute_estimate();
    }

    /// Particles in use. `n <= N` holds from setup on; the `min` shows it
    /// to the compiler, so indexing the particle arrays below it cannot panic.
    fn live(&self) -> usize {
        self.n.min(N)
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

    /// Particle `i`'s Lumped Error, tracked joint errors and log-weight (for
    /// plots and tests).
    pub fn particle(&self, i: usize) -> Option<(&[T; 6], &[T], T)> {
        let k = self.estimate.error_count;
        let s = self.states.get(i).filter(|_| i < self.n)?;
        Some((&s.lumped, part(&s.errors, 0, k), self.log_w[i]))
    }

    /// Whether the tracker currently reports the tool as lost.
    pub fn is_lost(&self) -> bool {
        self.lost_frames >= self.config.lost_after
    }

    /// One frame: predict with the motion model, weight by the observation
    /// models, re-sample if needed, update the estimate.
    ///
    /// A refused frame (`Err`) leaves the tracker exactly as it was.
    pub fn step<R: Rng + ?Sized>(
        &mut self,
        frame: &Frame<'_, T>,
        rng: &mut R,
    ) -> Result<Diagnostics<T>, StepError> {
        let data = self.prepare(frame)?;
        let mut diag = Diagnostics::empty(data.skipped);
        if data.any {
            self.update(frame, &data, &mut diag, rng);
        } else if !self.fresh {
            // Nothing to weigh by: predict only. (A fresh tracker keeps its
            // initial draw for the first frame that shows the tool.)
            let m = self.scene.robot.chain(0, self.layout.n_b, frame.joints);
            let prior = self.noise_prior();
            for p in 0..self.live() {
                let mut s = self.draw_walk(&self.states[p], &m, T::one(), rng);
                self.draw_noise(&mut s, &prior, rng);
                self.states[p] = s;
            }
        }
        self.last_joints = config::per_reading(frame.joints);
        self.last_camera_joints = config::per_reading(frame.camera_joints);
        let live = self.live();
        let n = T::of(live as f64);
        let (sum, ess) = resample::normalize(&mut self.log_w[..live]).unwrap_or((n, n));
        diag.effective_particles = ess;
        if ess < self.config.resample_threshold * n {
            self.resample(sum, rng);
            diag.resampled = true;
        }
        self.compute_estimate();
        if data.any {
            let seen = diag.points_associated + diag.edges_associated + diag.keypoints_used;
            self.lost_frames = if seen == 0 { self.lost_frames.saturating_add(1) } else { 0 };
        }
        diag.lost = self.is_lost();
        Ok(diag)
    }

    /// Replaces every particle by one of `tries` candidates and fills `log_l`;
    /// returns the score of the particle with the highest weight.
    ///
    /// Each slot draws `tries` candidates, keeps one with probability
    /// proportional to its likelihood, and is weighted by the candidates'
    /// mean likelihood: an unbiased estimate of the slot's marginal
    /// likelihood, so the weighted particles still represent the posterior
    /// (with one try this is the plain bootstrap filter). Several tries buy
    /// a better proposal where memory is scarce: N slots, K-fold work.
    fn weigh<R: Rng + ?Sized>(
        &mut self,
        frame: &Frame<'_, T>,
        data: &FrameData<T>,
        proposal: Proposal<T>,
        tries: usize,
        rng: &mut R,
    ) -> Score<T> {
        let ln_tries = T::of(tries as f64).ln();
        let noise = if proposal == Proposal::Frame && self.has_camera_noise() {
            let best = (0..self.live()).fold(0, |b, i| if self.log_w[i] > self.log_w[b] { i } else { b });
            let reference = self.states[best];
            self.noise_proposal(&reference, frame, data, rng)
        } else {
            self.noise_prior()
        };
        let mut best: Option<(T, Score<T>)> = None;
        for p in 0..self.live() {
            let base = self.states[p];
            let mut kept = None;
            let mut lse = T::zero();
            let mut walked = base;
            for k in 0..tries {
                let mut log_ratio = T::zero();
                let cand = match proposal {
                    Proposal::Initial if k == 0 => base,
                    Proposal::Initial => self.draw_initial(rng),
                    Proposal::Frame => {
                        if k == 0 || !self.has_camera_noise() {
                            walked = self.draw_walk(&base, &data.fk_nb, T::one(), rng);
                        }
                        let mut c = walked;
                        log_ratio = self.draw_noise(&mut c, &noise, rng);
                        c
                    }
                    Proposal::Jitter(scale) => self.draw_walk(&base, &data.fk_nb, scale, rng),
                };
                let s = self.evaluate_state(&cand, frame, data);
                let lw = s.log_likelihood + log_ratio;
                lse = if k == 0 { lw } else { log_add_exp(lse, lw) };
                // Keep candidate k with probability w_k / sum_{j<=k} w_j.
                if k == 0 || rng::unit::<T, R>(rng) < (lw - lse).exp() {
                    kept = Some((cand, s));
                }
            }
            // `tries >= 1` (validated), so a candidate was kept.
            let Some((state, score)) = kept else { continue };
            self.states[p] = state;
            self.log_l[p] = lse - ln_tries;
            let lw = self.log_w[p] + self.log_l[p];
            if best.is_none_or(|(b, _)| lw > b) {
                best = Some((lw, score));
            }
        }
        // At least one particle (checked at setup), so `best` is set.
        best.map_or(Score { log_likelihood: T::zero(), points: 0, edges: 0, keypoints: 0 }, |b| b.1)
    }

    /// Effective sample size of `log_w + a log_l`.
    fn ess_with(&self, a: T) -> T {
        let x = |i: usize| self.log_w[i] + a * self.log_l[i];
        let live = self.live();
        let max = (1..live).map(x).fold(x(0), |m, v| if v > m { v } else { m });
        let (mut s, mut s2) = (T::zero(), T::zero());
        for i in 0..live {
            let w = (x(i) - max).exp();
            s += w;
            s2 += w * w;
        }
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
    fn update<R: Rng + ?Sized>(
        &mut self,
        frame: &Frame<'_, T>,
        data: &FrameData<T>,
        diag: &mut Diagnostics<T>,
        rng: &mut R,
    ) {
        let (first, tries) = if self.fresh {
            (Proposal::Initial, self.config.init_tries)
        } else {
            (Proposal::Frame, self.config.step_tries)
        };
        self.fresh = false;
        let live = self.live();
        let target = self.config.resample_threshold * T::of(live as f64);
        let mut remaining = T::one();
        let mut stage = 1;
        let mut best = self.weigh(frame, data, first, tries, rng);
        loop {
            let mut a = remaining;
            if stage < self.config.max_stages && self.ess_with(a) < target {
                // ESS falls (roughly monotonically) with a: bisect for the
                // largest fraction that keeps it at the target, and always
                // make some progress.
                let (mut lo, mut hi) = (T::zero(), remaining);
                for _ in 0..12 {
                    let mid = (lo + hi) * T::of(0.5);
                    if self.ess_with(mid) >= target {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let least = remaining * T::of(0.05);
                a = if lo > least { lo } else { least };
            }
            let before = log_sum_exp(&self.log_w[..live]);
            for (w, l) in self.log_w[..live].iter_mut().zip(&self.log_l) {
                *w += a * *l;
            }
            diag.log_likelihood += log_sum_exp(&self.log_w[..live]) - before;
            remaining -= a;
            if !(remaining > T::EPSILON) {
                break;
            }
            let n = T::of(live as f64);
            let (sum, _) = resample::normalize(&mut self.log_w[..live]).unwrap_or((n, n));
            self.resample(sum, rng);
            diag.resampled = true;
            best = self.weigh(frame, data, Proposal::Jitter(self.config.stage_jitter), 1, rng);
            stage += 1;
        }
        diag.points_associated = best.points;
        diag.edges_associated = best.edges;
        diag.keypoints_used = best.keypoints;
        diag.stages = stage as u8;
        diag.updated = true;
    }

    fn resample<R: Rng + ?Sized>(&mut self, sum: T, rng: &mut R) {
        let u: T = rng::unit(rng);
        let n = self.live();
        resample::systematic(&self.log_w[..n], sum, u, &mut self.ancestor[..n]);
        for i in 0..n {
            // `systematic` only names particles below n; `a < N` shows the
            // compiler that the index is in bounds.
            let a = self.ancestor[i] as usize;
            if a != i && a < N {
                self.states[i] = self.states[a];
            }
            self.log_w[i] = T::zero();
        }
    }

    /// Readings `joints` with the tracked tool errors `errors` (the mode's
    /// order) added to the joints from n_b on.
    fn with_tool_errors(&self, joints: &[T], errors: &[T]) -> PerReading<T> {
        let l = self.layout;
        let mut q = config::per_reading(joints);
        for (x, e) in l.tool_readings_mut(&mut q).iter_mut().zip(errors) {
            *x += *e;
        }
        q
    }

    /// A state's joint errors as reported: tool errors, then camera-arm
    /// errors with the reading noise included.
    fn reported_errors(&self, s: &State<T, S>) -> [T; S] {
        let l = self.layout;
        let mut e = [T::zero(); S];
        for (o, x) in l.tool_mut(&mut e).iter_mut().zip(l.tool(&s.errors)) {
            *o = *x;
        }
        self.camera_offsets(s, l.camera_mut(&mut e));
        e
    }

    /// Weighted means; the rotation by the Karcher mean (see `estimate`).
    fn compute_estimate(&mut self) {
        let live = self.live();
        let log_w = &self.log_w[..live];
        let max = max_of(log_w).unwrap_or_else(T::zero);
        let best = log_w.iter().position(|&w| w == max).unwrap_or(0);
        let total: T = log_w.iter().fold(T::zero(), |s, &l| s + (l - max).exp());
        let w = |i: usize| (self.log_w[i] - max).exp() / total;
        let k = self.layout.tool_count + self.layout.camera_count;
        let mut lumped = [T::zero(); 6];
        let mut errors = [T::zero(); S];
        let nf = self.noise_frame(&self.last_camera_joints);
        let nf = nf.as_ref();
        let effective = |s: &State<T, S>| crate::se3::vector_from_pose(&self.effective_lumped(s, nf));
        for (i, s) in self.states[..live].iter().enumerate() {
            let wi = w(i);
            let eff = effective(s);
            for (o, x) in lumped.iter_mut().zip(&eff).skip(3) {
                *o += wi * *x;
            }
            let e = self.reported_errors(s);
            for (o, x) in errors.iter_mut().zip(&e).take(k) {
                *o += wi * *x;
            }
        }
        let axis = |i: usize| {
            let eff = effective(&self.states[i]);
            Vector3::new(eff[0], eff[1], eff[2])
        };
        let r = estimate::rotation_mean(live, axis, w, axis(best));
        lumped[..3].copy_from_slice(so3_log(&r).as_slice());
        let best_errors = self.reported_errors(&self.states[best]);
        self.estimate = Estimate {
            lumped,
            errors,
            error_count: k,
            best_lumped: effective(&self.states[best]),
            best_errors,
        };
    }

    /// The observation log-likelihood a frame gives one hypothesis: a
    /// Lumped Error `[w; b]` and the tracked joint errors in the mode's order.
    /// For diagnostics (is the truth more likely than the estimate?); the
    /// tracker is not changed.
    pub fn log_likelihood_of(
        &self,
        frame: &Frame<'_, T>,
        lumped: &[T; 6],
        errors: &[T],
    ) -> Result<T, StepError> {
        let l = self.layout;
        if errors.len() != l.tool_count + l.camera_count {
            return Err(StepError::WrongReadingCount);
        }
        let data = self.prepare(frame)?;
        let mut s = State { lumped: *lumped, errors: [T::zero(); S] };
        s.errors[..errors.len()].copy_from_slice(errors);
        Ok(self.evaluate_state(&s, frame, &data).log_likelihood)
    }

    /// The corrected readings and camera-from-base transform of the last
    /// frame, with the estimated errors applied.
    fn corrected(&self) -> Option<(PerReading<T>, Pose<T>)> {
        let robot = &self.scene.robot;
        if self.last_joints.len() != robot.reading_count() {
            return None;
        }
        let l = self.layout;
        let e = &self.estimate.errors;
        let q = self.with_tool_errors(&self.last_joints, e);
        let mut qc = self.last_camera_joints.clone();
        for (x, d) in qc.iter_mut().zip(l.camera(e)) {
            *x += *d;
        }
        let c = self.scene.mount.camera_from_base(&qc);
        Some((q, c))
    }

    /// The tracked camera-from-end-effector pose for the last frame's readings
    /// (rig frame); `None` before the first frame.
    pub fn camera_from_end_effector(&self) -> Option<Pose<T>> {
        let (q, c) = self.corrected()?;
        let robot = &self.scene.robot;
        let n_b = self.layout.n_b;
        Some(
            c * pose_from_vector(&self.estimate.lumped)
                * robot.chain(0, n_b, &q)
                * robot.end_effector_pose(n_b, &q),
        )
    }

    /// The tracked camera-from-link pose for the last frame's readings;
    /// `None` before the first frame or for a link before frame n_b.
    pub fn camera_from_link(&self, link: Link) -> Option<Pose<T>> {
        let (q, c) = self.corrected()?;
        crate::lumped::camera_from_link(
            &c,
            &pose_from_vector(&self.estimate.lumped),
            &self.scene.robot,
            self.layout.n_b,
            &q,
            link,
        )
    }

    /// The tracked Lumped Error as a pose.
    pub fn lumped_pose(&self) -> Pose<T> {
        pose_from_vector(&self.estimate.lumped)
    }

    /// The calibrated camera-from-base transform of the last frame, with the
    /// estimated Lumped Error: the virtual base `T^c_{b-} T_L` the control
    /// helpers of Appendix "Previous Works" work in.
    pub fn camera_from_virtual_base(&self) -> Option<Pose<T>> {
        let (_, c) = self.corrected()?;
        Some(c * self.lumped_pose())
    }
}

/// The largest of `x` (the first of equals; a NaN first stays), or `None`
/// for an empty slice.
fn max_of<T: Real>(x: &[T]) -> Option<T> {
    let (&first, rest) = x.split_first()?;
    Some(rest.iter().copied().fold(first, |a, b| if b > a { b } else { a }))
}

/// `ln sum exp(x)` without overflow.
fn log_sum_exp<T: Real>(x: &[T]) -> T {
    // ln of an empty sum: -inf.
    let Some(max) = max_of(x) else { return -T::of(f64::INFINITY) };
    if !max.is_finite() {
        return max;
    }
    max + x.iter().fold(T::zero(), |s, &v| s + (v - max).exp()).ln()
}

/// `ln(e^a + e^b)` without overflow.
fn log_add_exp<T: Real>(a: T, b: T) -> T {
    let (hi, lo) = if a > b { (a, b) } else { (b, a) };
    hi + (lo - hi).exp().ln_1p()
}
