//! Replaying a sequence through the tracker (`lumped replay`).

use crate::format::{EstimateLine, FormatError, FrameDesc, Header, Rows, Sequence, IDENTITY};
use lumped::filter::{Diagnostics, StepError};
use lumped::se3::rows_from_pose;
use lumped::{CameraNoise, DhChain, HeapTracker, Kinematics, Mode, Mount, Real};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::time::Instant;

/// Room for tracked joint errors on the host: a 7-reading tool and a
/// 4-joint camera arm under All Unknowns need 11, plus 4 for the camera
/// readings' white noise.
pub const HOST_STATE: usize = 16;

/// The most particles a replay takes: the particles live on the heap
/// (`lumped::HeapTracker`), about 200 bytes each in f64.
pub const MAX_PARTICLES: usize = 2_000_000;

/// Replay settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The configuration.
    pub mode: Mode,
    /// Particle count; `None`: the header's suggestion, else 1000.
    pub particles: Option<usize>,
    /// RNG seed.
    pub seed: u64,
    /// Run in f32 instead of f64.
    pub single_precision: bool,
    /// Threads per step (`lumped::Config::threads`; the estimates do not
    /// depend on it).
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self { mode: Mode::Lumped, particles: None, seed: 0, single_precision: false, threads: 1 }
    }
}

/// What a replay produced.
#[derive(Debug, Clone)]
pub struct Replay {
    /// One estimate per frame.
    pub estimates: Vec<EstimateLine>,
    /// Per-frame diagnostics (`None` for a refused frame).
    pub diagnostics: Vec<Option<Diagnostics<f64>>>,
    /// Frames the tracker refused, by index, with the reason.
    pub refused: Vec<(usize, StepError)>,
}

/// Why a replay could not run.
#[derive(Debug)]
pub enum ReplayError {
    /// The sequence does not describe a usable scene.
    Format(FormatError),
    /// The tracker rejected the scene or settings.
    Setup(lumped::filter::SetupError),
    /// More particles than [`MAX_PARTICLES`].
    TooManyParticles(usize),
    /// The output could not be written (a streaming replay's sink).
    Output(std::io::Error),
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::Format(e) => write!(f, "{e}"),
            ReplayError::Setup(e) => write!(f, "the tracker rejected the scene: {e}"),
            ReplayError::TooManyParticles(n) => {
                write!(f, "{n} particles requested; a replay takes at most {MAX_PARTICLES}")
            }
            ReplayError::Output(e) => write!(f, "cannot write the estimates: {e}"),
        }
    }
}

impl std::error::Error for ReplayError {}

impl From<FormatError> for ReplayError {
    fn from(e: FormatError) -> Self {
        ReplayError::Format(e)
    }
}

/// Runs a sequence.
pub fn replay(seq: &Sequence, opts: Options) -> Result<Replay, ReplayError> {
    let mut out = Replay { estimates: Vec::new(), diagnostics: Vec::new(), refused: Vec::new() };
    replay_stream(&seq.header, &mut seq.frames.iter().cloned().map(Ok), opts, &mut |r| {
        if let Some(e) = r.refused {
            out.refused.push((r.index, e));
        }
        out.estimates.push(r.estimate);
        out.diagnostics.push(r.diagnostics);
        Ok(())
    })?;
    Ok(out)
}

/// One frame of a streaming replay.
#[derive(Debug, Clone)]
pub struct FrameResult {
    /// The frame's index (0 is line 2's).
    pub index: usize,
    /// Its estimate line.
    pub estimate: EstimateLine,
    /// Its diagnostics (`None` for a refused frame).
    pub diagnostics: Option<Diagnostics<f64>>,
    /// Why the tracker refused it.
    pub refused: Option<StepError>,
    /// With the camera on an arm: the camera-reading noise the particles
    /// carry after the frame, its weighted mean per reading
    /// (`Tracker::camera_noise`; filled by the version 2 replay, for its
    /// evaluation; not written to the estimate line).
    pub camera_noise: Option<Vec<f64>>,
}

/// Runs frames one at a time as they come (from a
/// [`SequenceReader`](crate::format::SequenceReader), say), handing each
/// result to `sink`: memory for the tracker and one frame, whatever the
/// sequence's length. A frame that fails to read ends the replay with its
/// error, after the frames before it went to `sink`. (Not generic: the
/// tracker is compiled once, here, for every caller.)
pub fn replay_stream(
    header: &Header,
    frames: &mut dyn Iterator<Item = Result<FrameDesc, FormatError>>,
    opts: Options,
    sink: &mut dyn FnMut(FrameResult) -> std::io::Result<()>,
) -> Result<(), ReplayError> {
    replay_stream_with_robot(header, None, frames, opts, sink)
}

/// [`replay_stream`] with the header's kinematics replaced by `robot` (the
/// features, cameras and settings stay the header's): a chain loaded from
/// the robot's own files (`lumped_formats::dvrk`), with their joint
/// limits. It must take as many readings as the header's robot, and the
/// header's features must sit on links it has.
pub fn replay_stream_with_robot(
    header: &Header,
    robot: Option<&DhChain<f64>>,
    frames: &mut dyn Iterator<Item = Result<FrameDesc, FormatError>>,
    opts: Options,
    sink: &mut dyn FnMut(FrameResult) -> std::io::Result<()>,
) -> Result<(), ReplayError> {
    let seq = Sequence::of_header(header.clone());
    if let Some(r) = robot {
        let want = header.robot.reading_count();
        if r.reading_count() != want {
            let message = format!("the given robot takes {} readings, the sequence's frames carry {want}", r.reading_count());
            return Err(ReplayError::Format(FormatError { line: 1, field: "robot".into(), message }));
        }
    }
    match particle_count(&seq, opts)? {
        n if opts.single_precision => run::<f32>(&seq, robot, frames, opts, n, sink),
        n => run::<f64>(&seq, robot, frames, opts, n, sink),
    }
}

/// The particle count `opts` gives or `seq`'s header suggests, refused
/// when 0 or past [`MAX_PARTICLES`].
pub(crate) fn particle_count(seq: &Sequence, opts: Options) -> Result<usize, ReplayError> {
    match opts.particles.unwrap_or_else(|| seq.suggested_particles()) {
        0 => Err(ReplayError::Setup(lumped::filter::SetupError::ParticleCount)),
        n if n > MAX_PARTICLES => Err(ReplayError::TooManyParticles(n)),
        n => Ok(n),
    }
}

fn to64<T: Real>(x: T) -> f64 {
    x.to_f64()
}

/// Calibration only at frame `f`'s readings, as rows; identity when the
/// readings give no finite pose.
fn calibration_rows(scene: &lumped::Scene<f64, DhChain<f64>>, f: &FrameDesc) -> Rows {
    let arm_readings = match &scene.mount {
        Mount::OnArm(a) => a.arm.reading_count(),
        Mount::Stationary { .. } => f.camera_joints.len(),
    };
    let finite = f.joints.len() == scene.robot.reading_count()
        && f.camera_joints.len() == arm_readings
        && f.joints.iter().chain(&f.camera_joints).all(|x| x.is_finite());
    let pose = finite.then(|| crate::evaluate::calibration_pose(scene, f));
    let rows = pose.map(|p| rows_from_pose(&p)).filter(|r| r.iter().flatten().all(|x| x.is_finite()));
    rows.unwrap_or(IDENTITY)
}

fn run<T: Real + Default>(
    seq: &Sequence,
    robot: Option<&DhChain<f64>>,
    frames: &mut dyn Iterator<Item = Result<FrameDesc, FormatError>>,
    opts: Options,
    n: usize,
    sink: &mut dyn FnMut(FrameResult) -> std::io::Result<()>,
) -> Result<(), ReplayError> {
    let mut tool = ToolRun::<T>::new(seq, robot, opts, n, opts.seed)?;
    for (i, f) in frames.enumerate() {
        sink(tool.step(i, &f?)).map_err(ReplayError::Output)?;
    }
    Ok(())
}

/// One tracker of a replay, with what its estimate lines need: the
/// single-tool replay runs one, a version 2 replay (`multi_replay`) one per
/// tool.
pub(crate) struct ToolRun<T: Real> {
    /// The tracker.
    pub tracker: HeapTracker<T, DhChain<T>, HOST_STATE>,
    /// Its random source (seeded for this tool).
    rng: Xoshiro256PlusPlus,
    /// The scene in f64, for calibration-only poses.
    scene64: lumped::Scene<f64, DhChain<f64>>,
    /// Cameras of the rig.
    cameras: usize,
    /// The last effective sample size (equal weights before the first frame).
    ess: f64,
    /// The time of this frame's step and weighing through
    /// `multi::ToolFilter`, taken by the version 2 replay once a frame.
    pub timed_us: f64,
}

impl<T: Real + Default> ToolRun<T> {
    /// The tracker of `seq`'s header (with `robot`'s kinematics if given),
    /// `n` particles, initialised from `seed`.
    pub fn new(seq: &Sequence, robot: Option<&DhChain<f64>>, opts: Options, n: usize, seed: u64) -> Result<Self, ReplayError> {
        let mut scene = seq.scene::<T>()?;
        let mut scene64 = seq.scene::<f64>()?;
        if let Some(r) = robot {
            scene.robot = r.cast();
            scene64.robot = r.clone();
        }
        let mut config = seq.config::<T>(opts.mode)?;
        config.threads = opts.threads;
        let cameras = seq.header.cameras.len();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let tracker = HeapTracker::<T, DhChain<T>, HOST_STATE>::on_heap(scene, config, n, &mut rng).map_err(ReplayError::Setup)?;
        Ok(Self { tracker, rng, scene64, cameras, ess: n as f64, timed_us: 0.0 })
    }

    /// `r`'s estimate from the tracker as it is now: the pose (where the
    /// tracker has one: else it stays the calibration's), the Lumped Error
    /// and the joint errors.
    fn estimate_into(&self, r: &mut FrameResult) {
        let tracker = &self.tracker;
        if let Some(p) = tracker.camera_from_end_effector() {
            r.estimate.camera_from_end_effector = rows_from_pose(&p).map(|r| r.map(to64));
        }
        let est = tracker.estimate();
        r.estimate.lumped = est.lumped.map(to64);
        r.estimate.joint_errors = est.joint_errors().iter().map(|&x| to64(x)).collect();
    }

    /// Steps frame `f` (index `i`) and makes its estimate line.
    pub fn step(&mut self, i: usize, f: &FrameDesc) -> FrameResult {
        let tracker = &mut self.tracker;
        // A list past the tracker's capacity is refused as a step refuses it.
        let input = f.owned::<T>(self.cameras);
        let start = Instant::now();
        let rng = &mut self.rng;
        let result = input.and_then(|input| input.with(|frame| tracker.step(frame, rng)));
        let step_us = start.elapsed().as_secs_f64() * 1e6;
        self.result(i, f, result, step_us)
    }

    /// Frame `f`'s (index `i`) estimate line after its step gave `result`
    /// in `step_us`.
    pub fn result(&mut self, i: usize, f: &FrameDesc, result: Result<lumped::Diagnostics<T>, StepError>, step_us: f64) -> FrameResult {
        let tracker = &self.tracker;
        let diag = match result {
            Ok(d) => Some(Diagnostics {
                effective_particles: to64(d.effective_particles),
                log_likelihood: to64(d.log_likelihood),
                points_associated: d.points_associated,
                edges_associated: d.edges_associated,
                keypoints_used: d.keypoints_used,
                resampled: d.resampled,
                stages: d.stages,
                updated: d.updated,
                skipped_detections: d.skipped_detections,
                lost: d.lost,
                fit: to64(d.fit),
                poor_fit: d.poor_fit,
                outlier_readings: d.outlier_readings,
            }),
            Err(_) => None,
        };
        // No output is NaN (JSON null): before the first accepted frame the
        // pose is the calibration's at this frame's readings (identity if
        // they are not finite either), reported lost.
        let started = tracker.camera_from_end_effector().is_some();
        if let Some(d) = &diag {
            self.ess = d.effective_particles;
        }
        let estimate = EstimateLine {
            t: f.t,
            // (Overwritten by `estimate_into` once the tracker has a pose.)
            camera_from_end_effector: if started { IDENTITY } else { calibration_rows(&self.scene64, f) },
            lumped: [0.0; 6],
            joint_errors: Vec::new(),
            effective_particles: self.ess,
            step_us,
            updated: diag.is_some_and(|d| d.updated),
            lost: !started || tracker.is_lost(),
        };
        let mut r = FrameResult { index: i, estimate, diagnostics: diag, refused: result.err(), camera_noise: None };
        self.estimate_into(&mut r);
        r
    }
}

/// A version 2 replay's tools step together (`multi::step_tools`); each
/// step and weighing is timed for its tool's `step_us`.
impl<T: Real + Default> lumped::multi::ToolFilter for ToolRun<T> {
    type Scalar = T;
    fn cameras(&self) -> usize {
        self.cameras
    }
    fn expected(&self, camera: usize, joints: &[T], camera_joints: &[T]) -> Option<lumped::multi::Expected<T>> {
        self.tracker.expected(camera, joints, camera_joints)
    }
    fn step(&mut self, frame: &lumped::Frame<'_, T>) -> Result<lumped::Diagnostics<T>, StepError> {
        let start = Instant::now();
        let r = self.tracker.step(frame, &mut self.rng);
        self.timed_us += start.elapsed().as_secs_f64() * 1e6;
        r
    }
    fn shake_likelihood(&self) -> Option<CameraNoise<T>> {
        self.tracker.shake_likelihood()
    }
    fn weigh_by_noise(&mut self, likelihood: &CameraNoise<T>) -> Result<T, StepError> {
        let start = Instant::now();
        let r = self.tracker.weigh_by_noise(likelihood, &mut self.rng);
        self.timed_us += start.elapsed().as_secs_f64() * 1e6;
        r
    }
}
