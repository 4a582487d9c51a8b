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
//! - The first frame after (re-)initialisation updates the initial
//!   distribution directly; later frames predict, then update.

pub mod config;
mod estimate;
pub mod observation;
pub mod resample;

pub use config::{Config, ConfigError, Mode, PerReading, MAX_READINGS};

use crate::camera::{HoughLine, Rig, MAX_CAMERAS};
use crate::features::{FeatureError, ToolModel, MAX_CYLINDERS, MAX_KEYPOINTS, MAX_POINTS};
use crate::kinematics::{Kinematics, Link, MAX_JOINTS};
use crate::lumped::Mount;
use crate::rng;
use crate::se3::{pose_from_vector, so3_log, Pose};
use crate::Real;
use heapless::Vec;
use nalgebra::{Point3, Vector3};
use rand_core::Rng;

/// The most detections of one kind one camera may report in a frame.
pub const MAX_DETECTIONS: usize = 32;

/// Link frames a particle needs: frames n_b..=n_j and two branches.
const MAX_LINK_FRAMES: usize = MAX_JOINTS + 3;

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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame<'a, T> {
    /// The tool's readings q~ (jaw last).
    pub joints: &'a [T],
    /// The camera arm's readings (empty for a stationary camera).
    pub camera_joints: &'a [T],
    /// Detections per camera, in rig order; fewer lists than cameras means
    /// the rest saw nothing.
    pub cameras: &'a [CameraObservations<'a, T>],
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
    /// The robot has more readings than [`MAX_READINGS`].
    TooManyReadings,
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
    /// Whether any feature updated the weights (false: predicted only).
    pub updated: bool,
    /// Detections skipped: points/keypoints outside the image, unknown keypoint ids.
    pub skipped_detections: u16,
    /// Whether the tool is reported lost (see [`Config::lost_after`]).
    pub lost: bool,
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
}

impl<T: Real, const S: usize> Estimate<T, S> {
    /// The tracked joint errors.
    pub fn joint_errors(&self) -> &[T] {
        &self.errors[..self.error_count]
    }
}

/// Which readings carry tracked errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    /// The n_b the model is evaluated at (0 under All Unknowns).
    n_b: usize,
    /// Tool readings tracked: `n_b..n_b + tool_count` (all from n_b on, or none).
    tool_count: usize,
    /// Camera-arm readings tracked (All Unknowns on an arm), all or none.
    camera_count: usize,
}

/// Fixed-size particle storage, struct of arrays.
#[derive(Debug, Clone, PartialEq)]
struct Particles<T, const N: usize, const S: usize> {
    lumped: [[T; 6]; N],
    errors: [[T; S]; N],
    log_w: [T; N],
    ancestor: [u16; N],
}

/// Per-frame data that does not depend on the particle (item 6 of the filter issue).
struct FrameData<T: Real> {
    camera_from_base: Pose<T>,
    fk_nb: Pose<T>,
    points: [Vec<[T; 2], MAX_DETECTIONS>; MAX_CAMERAS],
    edges: [Vec<HoughLine<T>, MAX_DETECTIONS>; MAX_CAMERAS],
    /// (model keypoint index, pixel, confidence).
    keypoints: [Vec<(u8, [T; 2], T), MAX_DETECTIONS>; MAX_CAMERAS],
    skipped: u16,
    any: bool,
}

/// Features expressed in frame n_b.
struct FeaturesNb<T: Real> {
    points: [Point3<T>; MAX_POINTS],
    cylinders: [(Point3<T>, Vector3<T>); MAX_CYLINDERS],
    keypoints: [Point3<T>; MAX_KEYPOINTS],
}

/// One particle's observation result.
#[derive(Clone, Copy)]
struct Score<T> {
    log_likelihood: T,
    points: u16,
    edges: u16,
    keypoints: u16,
}

/// The Lumped Error tracker with `N` particles and room for `S` tracked joint errors.
///
/// Owns everything it needs; no allocation. `size_of::<Tracker<..>>()` is its
/// whole memory (the README lists it per configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct Tracker<T: Real, K, const N: usize, const S: usize> {
    scene: Scene<T, K>,
    config: Config<T>,
    layout: Layout,
    particles: Particles<T, N, S>,
    estimate: Estimate<T, S>,
    fresh: bool,
    lost_frames: u16,
    last_joints: PerReading<T>,
    last_camera_joints: PerReading<T>,
}

impl<T: Real, K: Kinematics<T>, const N: usize, const S: usize> Tracker<T, K, N, S> {
    const CAPACITY_OK: () = assert!(N > 0 && N <= 32768, "1 <= N <= 32768 particles");

    /// Sets up a tracker and draws its initial particles.
    pub fn new<R: Rng + ?Sized>(
        scene: Scene<T, K>,
        config: Config<T>,
        rng: &mut R,
    ) -> Result<Self, SetupError> {
        #[allow(clippy::let_unit_value)]
        let () = Self::CAPACITY_OK;
        let layout = Self::check(&scene, &config)?;
        let zero = T::zero();
        let mut t = Self {
            scene,
            config,
            layout,
            particles: Particles {
                lumped: [[zero; 6]; N],
                errors: [[zero; S]; N],
                log_w: [zero; N],
                ancestor: [0; N],
            },
            estimate: Estimate { lumped: [zero; 6], errors: [zero; S], error_count: 0 },
            fresh: true,
            lost_frames: 0,
            last_joints: Vec::new(),
            last_camera_joints: Vec::new(),
        };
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
        let layout = match config.mode {
            Mode::Lumped => Layout { n_b: scene.n_b, tool_count: 0, camera_count: 0 },
            Mode::LumpedJoints => {
                Layout { n_b: scene.n_b, tool_count: readings - scene.n_b, camera_count: 0 }
            }
            Mode::AllUnknowns => Layout { n_b: 0, tool_count: readings, camera_count: cam_readings },
        };
        if layout.tool_count + layout.camera_count > S {
            return Err(SetupError::StateCapacity);
        }
        Ok(layout)
    }

    /// Draws fresh particles from the initial distribution (after the tool
    /// was lost, say). The scene and configuration stay.
    pub fn reinitialize<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let c = &self.config;
        let l = self.layout;
        for p in 0..N {
            for (k, x) in self.particles.lumped[p].iter_mut().enumerate() {
                *x = rng::normal(rng, T::zero(), c.lumped_init_std[k]);
            }
            let e = &mut self.particles.errors[p];
            for j in 0..l.tool_count {
                e[j] = rng::uniform_symmetric(rng, c.joint_init_halfwidth[l.n_b + j]);
            }
            for j in 0..l.camera_count {
                e[l.tool_count + j] = rng::uniform_symmetric(rng, c.camera_joint_init_halfwidth[j]);
            }
            for x in e.iter_mut().skip(l.tool_count + l.camera_count) {
                *x = T::zero();
            }
            self.particles.log_w[p] = T::zero();
        }
        self.fresh = true;
        self.lost_frames = 0;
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

    /// Particle `i`'s Lumped Error and joint errors (for plots and tests).
    pub fn particle(&self, i: usize) -> Option<(&[T; 6], &[T])> {
        let n = self.estimate.error_count;
        (i < N).then(|| (&self.particles.lumped[i], &self.particles.errors[i][..n]))
    }

    /// Validates a frame and filters its detections, or refuses it.
    fn prepare(&self, frame: &Frame<'_, T>) -> Result<FrameData<T>, StepError> {
        let robot = &self.scene.robot;
        if frame.joints.len() != robot.reading_count() {
            return Err(StepError::WrongReadingCount);
        }
        if frame.camera_joints.len() != self.scene.mount.camera_reading_count() {
            return Err(StepError::WrongCameraReadingCount);
        }
        if frame.joints.iter().chain(frame.camera_joints).any(|x| !x.is_finite()) {
            return Err(StepError::NotFinite);
        }
        let cams = self.scene.rig.cameras();
        if frame.cameras.len() > cams.len() {
            return Err(StepError::TooManyCameras);
        }
        let mut d = FrameData {
            camera_from_base: self.scene.mount.camera_from_base(frame.camera_joints),
            fk_nb: robot.chain(0, self.layout.n_b, frame.joints),
            points: Default::default(),
            edges: Default::default(),
            keypoints: Default::default(),
            skipped: 0,
            any: false,
        };
        let model = &self.scene.model;
        for (c, obs) in frame.cameras.iter().enumerate() {
            let k = &cams[c].intrinsics;
            if obs.points.len() > MAX_DETECTIONS
                || obs.edges.len() > MAX_DETECTIONS
                || obs.keypoints.len() > MAX_DETECTIONS
            {
                return Err(StepError::TooManyDetections);
            }
            let finite2 = |p: &[T; 2]| p[0].is_finite() && p[1].is_finite();
            if !obs.points.iter().all(finite2)
                || !obs.edges.iter().all(finite2)
                || !obs.keypoints.iter().all(|k| finite2(&k.uv) && k.confidence.is_finite())
            {
                return Err(StepError::NotFinite);
            }
            if obs.keypoints.iter().any(|k| k.confidence < T::zero() || k.confidence > T::one()) {
                return Err(StepError::InvalidConfidence);
            }
            for p in obs.points {
                if k.contains(*p) {
                    // Capacity equals the checked input length: cannot fail.
                    let _ = d.points[c].push(*p);
                } else {
                    d.skipped += 1;
                }
            }
            for e in obs.edges {
                let _ = d.edges[c].push(HoughLine::normalized(e[0], e[1]));
            }
            for kp in obs.keypoints {
                let idx = model.keypoints.iter().position(|m| m.id == kp.id);
                match idx {
                    Some(i) if k.contains(kp.uv) && kp.confidence > T::zero() => {
                        let _ = d.keypoints[c].push((i as u8, kp.uv, kp.confidence));
                    }
                    _ => d.skipped += 1,
                }
            }
            d.any |= (!d.points[c].is_empty() && !model.points.is_empty())
                || (!d.edges[c].is_empty() && !model.cylinders.is_empty())
                || !d.keypoints[c].is_empty();
        }
        Ok(d)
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
        self.last_joints = frame.joints.iter().copied().collect();
        self.last_camera_joints = frame.camera_joints.iter().copied().collect();
        if !self.fresh {
            self.predict(rng);
        }
        self.fresh = false;
        let mut diag = Diagnostics {
            effective_particles: T::zero(),
            log_likelihood: T::zero(),
            points_associated: 0,
            edges_associated: 0,
            keypoints_used: 0,
            resampled: false,
            updated: false,
            skipped_detections: data.skipped,
            lost: false,
        };
        if data.any {
            self.update(frame, &data, &mut diag);
        }
        let (sum, ess) = resample::normalize(&mut self.particles.log_w)
            .unwrap_or((T::of(N as f64), T::of(N as f64)));
        diag.effective_particles = ess;
        if ess < self.config.resample_threshold * T::of(N as f64) {
            self.resample(sum, rng);
            diag.resampled = true;
        }
        self.compute_estimate();
        if data.any {
            let seen = diag.points_associated + diag.edges_associated + diag.keypoints_used;
            self.lost_frames = if seen == 0 { self.lost_frames.saturating_add(1) } else { 0 };
        }
        diag.lost = self.lost_frames >= self.config.lost_after;
        Ok(diag)
    }

    /// Whether the tracker currently reports the tool as lost.
    pub fn is_lost(&self) -> bool {
        self.lost_frames >= self.config.lost_after
    }

    /// The Wiener-process motion model on every tracked state.
    fn predict<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let c = &self.config;
        let l = self.layout;
        for p in 0..N {
            for (k, x) in self.particles.lumped[p].iter_mut().enumerate() {
                *x = rng::normal(rng, *x, c.lumped_walk_std[k]);
            }
            let e = &mut self.particles.errors[p];
            for j in 0..l.tool_count {
                e[j] = rng::normal(rng, e[j], c.joint_walk_std[l.n_b + j]);
            }
            for j in 0..l.camera_count {
                let i = l.tool_count + j;
                e[i] = rng::normal(rng, e[i], c.camera_joint_walk_std[j]);
            }
        }
    }

    fn update(&mut self, frame: &Frame<'_, T>, data: &FrameData<T>, diag: &mut Diagnostics<T>) {
        let l = self.layout;
        let mut readings: PerReading<T> = frame.joints.iter().copied().collect();
        let mut cam_readings: PerReading<T> = frame.camera_joints.iter().copied().collect();
        let mut feats = FeaturesNb {
            points: [Point3::origin(); MAX_POINTS],
            cylinders: [(Point3::origin(), Vector3::zeros()); MAX_CYLINDERS],
            keypoints: [Point3::origin(); MAX_KEYPOINTS],
        };
        if l.tool_count == 0 {
            self.features_in_nb(&readings, &mut feats);
        }
        let old_mass = log_sum_exp(&self.particles.log_w);
        let mut best = (T::zero(), Score { log_likelihood: T::zero(), points: 0, edges: 0, keypoints: 0 });
        let mut have_best = false;
        for p in 0..N {
            let e = &self.particles.errors[p];
            if l.tool_count > 0 {
                for j in 0..l.tool_count {
                    readings[l.n_b + j] = frame.joints[l.n_b + j] + e[j];
                }
                self.features_in_nb(&readings, &mut feats);
            }
            let camera_from_base = if l.camera_count > 0 {
                for j in 0..l.camera_count {
                    cam_readings[j] = frame.camera_joints[j] + e[l.tool_count + j];
                }
                self.scene.mount.camera_from_base(&cam_readings)
            } else {
                data.camera_from_base
            };
            let rig_from_nb =
                camera_from_base * pose_from_vector(&self.particles.lumped[p]) * data.fk_nb;
            let mut s = self.score(&rig_from_nb, &feats, data);
            if !s.log_likelihood.is_finite() {
                // Cannot happen with finite inputs; never let it poison the weights.
                s.log_likelihood = -T::of(1e30);
            }
            self.particles.log_w[p] += s.log_likelihood;
            let lw = self.particles.log_w[p];
            if !have_best || lw > best.0 {
                best = (lw, s);
                have_best = true;
            }
        }
        let new_mass = log_sum_exp(&self.particles.log_w);
        diag.log_likelihood = new_mass - old_mass;
        diag.points_associated = best.1.points;
        diag.edges_associated = best.1.edges;
        diag.keypoints_used = best.1.keypoints;
        diag.updated = true;
    }

    /// Every feature in frame n_b for the given (corrected) readings.
    fn features_in_nb(&self, readings: &[T], out: &mut FeaturesNb<T>) {
        let robot = &self.scene.robot;
        let n_b = self.layout.n_b;
        let n = robot.joint_count();
        // Link frames from n_b: frames n_b..=n, then the branches.
        let mut frames = [Pose::identity(); MAX_LINK_FRAMES];
        for k in n_b..n {
            frames[k + 1 - n_b] = frames[k - n_b] * robot.joint_transform(k, readings[k]);
        }
        let last = frames[n - n_b];
        for b in 0..robot.branch_count().min(MAX_LINK_FRAMES - (n - n_b + 1)) {
            frames[n - n_b + 1 + b] = last * robot.branch_transform(b, &readings[n..]);
        }
        let slot = |link: Link| match link {
            Link::Frame(k) => k as usize - n_b,
            Link::Branch(b) => n - n_b + 1 + b as usize,
        };
        let m = &self.scene.model;
        for (o, f) in out.points.iter_mut().zip(m.points.iter()) {
            *o = frames[slot(f.link)] * Point3::from(f.position);
        }
        for (o, f) in out.cylinders.iter_mut().zip(m.cylinders.iter()) {
            let fr = &frames[slot(f.link)];
            *o = (fr * Point3::from(f.point), fr.rotation * f.direction);
        }
        for (o, f) in out.keypoints.iter_mut().zip(m.keypoints.iter()) {
            *o = frames[slot(f.link)] * Point3::from(f.position);
        }
    }

    /// The observation log-likelihood of one particle, over all cameras.
    fn score(&self, rig_from_nb: &Pose<T>, f: &FeaturesNb<T>, d: &FrameData<T>) -> Score<T> {
        let c = &self.config;
        let m = &self.scene.model;
        let mut s = Score { log_likelihood: T::zero(), points: 0, edges: 0, keypoints: 0 };
        for (ci, cam) in self.scene.rig.cameras().iter().enumerate() {
            let cam_from_nb = cam.camera_from_rig * rig_from_nb;
            let k = &cam.intrinsics;
            if !d.points[ci].is_empty() && !m.points.is_empty() {
                let mut proj = [None; MAX_POINTS];
                for (o, p) in proj.iter_mut().zip(f.points.iter()).take(m.points.len()) {
                    *o = k.project(&(cam_from_nb * p)).ok();
                }
                let a = observation::points(
                    c.point_gamma,
                    c.point_max_cost,
                    &d.points[ci],
                    &proj[..m.points.len()],
                );
                s.log_likelihood += a.log_likelihood;
                s.points += a.associated as u16;
            }
            if !d.edges[ci].is_empty() && !m.cylinders.is_empty() {
                let mut proj = [None; 2 * MAX_CYLINDERS];
                for (i, (p0, dir)) in f.cylinders.iter().take(m.cylinders.len()).enumerate() {
                    let lines = k.cylinder_edges(
                        &(cam_from_nb * p0),
                        &(cam_from_nb.rotation * dir),
                        m.cylinders[i].radius,
                    );
                    if let Ok([a, b]) = lines {
                        proj[2 * i] = Some(a);
                        proj[2 * i + 1] = Some(b);
                    }
                }
                let a = observation::edges(
                    c.edge_gamma_rho,
                    c.edge_gamma_phi,
                    c.edge_max_cost,
                    &d.edges[ci],
                    &proj[..2 * m.cylinders.len()],
                );
                s.log_likelihood += a.log_likelihood;
                s.edges += a.associated as u16;
            }
            if !d.keypoints[ci].is_empty() {
                let pairs = d.keypoints[ci].iter().map(|&(i, uv, eta)| {
                    (uv, eta, k.project(&(cam_from_nb * f.keypoints[i as usize])).ok())
                });
                let a = observation::keypoints(c.keypoint_gamma, c.keypoint_max_cost, pairs);
                s.log_likelihood += a.log_likelihood;
                s.keypoints += a.associated as u16;
            }
        }
        s
    }

    fn resample<R: Rng + ?Sized>(&mut self, sum: T, rng: &mut R) {
        let u: T = rng::unit(rng);
        let p = &mut self.particles;
        resample::systematic(&p.log_w, sum, u, &mut p.ancestor);
        for i in 0..N {
            let a = p.ancestor[i] as usize;
            if a != i {
                p.lumped[i] = p.lumped[a];
                p.errors[i] = p.errors[a];
            }
            p.log_w[i] = T::zero();
        }
    }

    /// Weighted means; the rotation by the Karcher mean (see `estimate`).
    fn compute_estimate(&mut self) {
        let p = &self.particles;
        let max = p.log_w.iter().copied().fold(p.log_w[0], |a, b| if b > a { b } else { a });
        let best = p.log_w.iter().position(|&w| w == max).unwrap_or(0);
        let total: T = p.log_w.iter().fold(T::zero(), |s, &l| s + (l - max).exp());
        let w = |i: usize| (p.log_w[i] - max).exp() / total;
        let n = self.layout.tool_count + self.layout.camera_count;
        let mut lumped = [T::zero(); 6];
        let mut errors = [T::zero(); S];
        for i in 0..N {
            let wi = w(i);
            for k in 3..6 {
                lumped[k] += wi * p.lumped[i][k];
            }
            for k in 0..n {
                errors[k] += wi * p.errors[i][k];
            }
        }
        let axis = |i: usize| Vector3::new(p.lumped[i][0], p.lumped[i][1], p.lumped[i][2]);
        let r = estimate::rotation_mean(N, axis, w, axis(best));
        let v = so3_log(&r);
        lumped[..3].copy_from_slice(v.as_slice());
        self.estimate = Estimate { lumped, errors, error_count: n };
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
        let mut q = self.last_joints.clone();
        for j in 0..l.tool_count {
            q[l.n_b + j] += e[j];
        }
        let mut qc = self.last_camera_joints.clone();
        for j in 0..l.camera_count {
            qc[j] += e[l.tool_count + j];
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

/// `ln sum exp(x)` without overflow.
fn log_sum_exp<T: Real>(x: &[T]) -> T {
    let max = x.iter().copied().fold(x[0], |a, b| if b > a { b } else { a });
    if !max.is_finite() {
        return max;
    }
    max + x.iter().fold(T::zero(), |s, &v| s + (v - max).exp()).ln()
}
