//! Replaying a version 2 sequence (several tools under one rig): one
//! tracker per tool, the unlabelled detections routed between them by
//! their estimates before each step (`lumped::multi`).

use crate::format::{FormatError, Sequence};
use crate::multi::{MultiEstimateLine, MultiSequence};
use crate::replay::{particle_count, FrameResult, Options, ReplayError, ToolRun};
use lumped::filter::{OwnedFrame, StepError};
use lumped::multi::{share_shake, step_tools, ToolFrames};
use lumped::CameraObservations;
use lumped::Real;
use std::time::Instant;

/// What a version 2 replay produced: per frame, the estimate line and
/// each tool's frame result.
#[derive(Debug, Clone)]
pub struct MultiReplay {
    /// One line per frame.
    pub lines: Vec<MultiEstimateLine>,
    /// Per frame, per tool.
    pub results: Vec<Vec<FrameResult>>,
}

/// What the tools' filters share (`lumped::multi`): `ROUTED` is the
/// default of `lumped replay`, `SHARED` its `--share-shake`, `ALONE`
/// (every tool as if alone: what a user without multi-tool support runs)
/// the evaluation's baseline.
pub use lumped::multi::Together;

/// The seed of tool `k`'s tracker: tool 0 takes the replay's seed, so a
/// version 2 file with one tool replays as its version 1 view does.
pub fn tool_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_add((k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Runs a version 2 sequence, each tool at the particle count `opts`
/// gives or its header suggests.
pub fn replay_multi(seq: &MultiSequence, opts: Options, together: Together) -> Result<MultiReplay, ReplayError> {
    if opts.single_precision {
        run::<f32>(seq, opts, together)
    } else {
        run::<f64>(seq, opts, together)
    }
}

fn run<T: Real + Default>(seq: &MultiSequence, opts: Options, together: Together) -> Result<MultiReplay, ReplayError> {
    let h = &seq.header;
    let views: Vec<Sequence> = (0..h.tools.len()).filter_map(|k| h.tool_header(k)).map(Sequence::of_header).collect();
    let mut tools = Vec::new();
    for (k, view) in views.iter().enumerate() {
        let n = particle_count(view, opts)?;
        tools.push(ToolRun::<T>::new(view, None, opts, n, tool_seed(opts.seed, k)).map_err(|e| in_tool(e, k))?);
    }
    let cameras = views.first().map_or(0, |v| v.header.cameras.len());
    let pairs = |l: Option<&Vec<[f64; 2]>>| l.map_or(&[][..], |l| l).iter().map(|p| [T::of(p[0]), T::of(p[1])]).collect::<Vec<_>>();
    let mut out = MultiReplay { lines: Vec::new(), results: Vec::new() };
    for (i, f) in seq.frames.iter().enumerate() {
        let start = Instant::now();
        // Each tool's own part (its readings and labelled detections), and
        // the unlabelled lists of the rig's cameras.
        let own: Vec<_> = (0..tools.len()).filter_map(|k| f.tool_frame(k, |_, _, _| false)).collect();
        let of = |x: &[f64]| x.iter().map(|v| T::of(*v)).collect::<Vec<T>>();
        let frames = OwnFrames {
            frames: own.iter().map(|d| d.owned::<T>(cameras)).collect(),
            readings: own.iter().map(|d| (of(&d.joints), of(&d.camera_joints))).collect(),
        };
        let lists: Vec<_> = (0..f.points.len().max(f.edges.len()).min(cameras)).map(|c| (pairs(f.points.get(c)), pairs(f.edges.get(c)))).collect();
        let shared: Vec<_> = lists.iter().map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
        let mut outcomes = Vec::new();
        let stepped = step_tools(&mut tools, &frames, &shared, together.route, |_, r| outcomes.push(r)).map_err(|e| {
            // (Not from a checked file: every tool has a frame and the rig's cameras.)
            ReplayError::Format(FormatError { line: i + 2, field: "tools".into(), message: e.to_string() })
        })?;
        if together.share_noise {
            share_shake(&mut tools, stepped);
        }
        let step_us = start.elapsed().as_secs_f64() * 1e6;
        // Each tool's line from its tracker as the frame left it (weighed by
        // the others' shake where it was).
        let results: Vec<FrameResult> = tools
            .iter_mut()
            .zip(outcomes)
            .zip(&own)
            .map(|((t, r), d)| {
                let us = std::mem::take(&mut t.timed_us);
                let mut result = t.result(i, d, r, us);
                result.camera_noise = t.tracker.camera_noise().map(|n| n.means().iter().map(|x| x.to_f64()).collect());
                result
            })
            .collect();
        out.lines.push(MultiEstimateLine { t: f.t, tools: results.iter().map(|r| r.estimate.clone()).collect(), step_us });
        out.results.push(results);
    }
    Ok(out)
}

/// Each tool's own part of a frame, converted (or why it cannot be: that
/// tool's frame is refused), and its readings for the routing (which
/// routes by a tool's readings even when its frame is refused, as the C
/// ABI does).
struct OwnFrames<T> {
    frames: Vec<Result<OwnedFrame<T>, StepError>>,
    readings: Vec<(Vec<T>, Vec<T>)>,
}

impl<T: Copy> ToolFrames<T> for OwnFrames<T> {
    type Error = StepError;
    fn count(&self) -> usize {
        self.frames.len()
    }
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[T], &[T]) -> R) -> Option<R> {
        let (q, qc) = self.readings.get(k)?;
        Some(f(q, qc))
    }
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&lumped::Frame<'_, T>) -> R) -> Result<R, StepError> {
        // (`step_tools` checked the count: every k has a frame.)
        let own = self.frames.get(k).ok_or(StepError::WrongReadingCount)?.as_ref().map_err(|e| *e)?;
        Ok(own.with(f))
    }
}

/// A tool's setup error, its fields named inside the tool.
fn in_tool(e: ReplayError, k: usize) -> ReplayError {
    match e {
        ReplayError::Format(f) => ReplayError::Format(FormatError { field: format!("tools[{k}].{}", f.field), ..f }),
        other => other,
    }
}

/// Tool `k`'s version 1 view of a whole sequence (every unlabelled
/// detection kept): its truth, calibration only, or a replay of it alone.
pub fn tool_sequence(seq: &MultiSequence, k: usize) -> Option<Sequence> {
    let header = seq.header.tool_header(k)?;
    let frames = seq.frames.iter().map(|f| f.tool_frame(k, |_, _, _| true)).collect::<Option<Vec<_>>>()?;
    Some(Sequence { header, frames })
}

/// Each tool's true end-effector poses (`None` for a tool without truth).
pub fn tool_truths(seq: &MultiSequence) -> Vec<Option<Vec<lumped::Pose<f64>>>> {
    (0..seq.header.tools.len()).map(|k| crate::evaluate::truth_poses(&tool_sequence(seq, k)?)).collect()
}

/// Each tool's median end-effector errors over `frames` (m, rad) against
/// the file's truth; `None` for a tool without truth.
pub fn tool_errors(seq: &MultiSequence, r: &MultiReplay, frames: std::ops::Range<usize>) -> Vec<Option<(f64, f64)>> {
    errors_against(&tool_truths(seq), r, frames)
}

/// How well each tool tracked the camera's shake over `frames`: the rms of
/// its tracked camera-reading noise (`FrameResult::camera_noise`) less the
/// truth's ([`ShakeTruth`]), each reading in units of its prior deviation
/// (`camera_joint_noise_std`): 1 is what knowing nothing (a zero estimate)
/// scores, 0 the shake exactly. `None` for a tool without the camera arm's
/// truth or tracked noise.
pub fn shake_errors(seq: &MultiSequence, r: &MultiReplay, frames: std::ops::Range<usize>) -> Vec<Option<f64>> {
    shake_errors_against(&shake_truths(seq), r, frames)
}

/// One tool's camera shake as the file's truth has it.
#[derive(Debug, Clone)]
pub struct ShakeTruth {
    /// Per frame, per camera-arm reading, the noise in the filter's sense
    /// (the true camera pose is the calibrated one at `readings + noise`):
    /// `true joints - readings`, less its mean over the whole sequence (the
    /// arm's constant bias, which the Lumped Error holds).
    pub noise: Vec<Vec<f64>>,
    /// The tool's `camera_joint_noise_std`.
    pub prior: Vec<f64>,
}

/// Each tool's [`ShakeTruth`] (`None` without the camera arm's truth or a
/// noise setting).
pub fn shake_truths(seq: &MultiSequence) -> Vec<Option<ShakeTruth>> {
    (0..seq.header.tools.len())
        .map(|k| {
            let view = tool_sequence(seq, k)?;
            let prior = view.config::<f64>(lumped::Mode::Lumped).ok()?.camera_joint_noise_std;
            let mut noise: Vec<Vec<f64>> = view
                .frames
                .iter()
                .map(|f| Some(f.camera_joints.iter().zip(f.truth.as_ref()?.camera_joints.as_ref()?).map(|(read, truth)| truth - read).collect()))
                .collect::<Option<_>>()?;
            let n = prior.len();
            if n == 0 || noise.iter().any(|o: &Vec<f64>| o.len() != n) {
                return None;
            }
            let bias: Vec<f64> = (0..n).map(|j| noise.iter().map(|o| o[j]).sum::<f64>() / noise.len() as f64).collect();
            for o in noise.iter_mut() {
                for (x, b) in o.iter_mut().zip(&bias) {
                    *x -= b;
                }
            }
            Some(ShakeTruth { noise, prior: prior.to_vec() })
        })
        .collect()
}

/// [`shake_errors`] against truths made once ([`shake_truths`]).
fn shake_errors_against(truths: &[Option<ShakeTruth>], r: &MultiReplay, frames: std::ops::Range<usize>) -> Vec<Option<f64>> {
    truths
        .iter()
        .enumerate()
        .map(|(k, truth)| {
            let truth = truth.as_ref()?;
            let (mut sum, mut count) = (0.0, 0);
            // (The frames of the window the sequence has.)
            for i in frames.clone().take_while(|i| *i < r.results.len()) {
                let tracked = r.results.get(i)?.get(k)?.camera_noise.as_ref().filter(|t| t.len() == truth.prior.len())?;
                for ((x, n), sd) in tracked.iter().zip(truth.noise.get(i)?).zip(&truth.prior) {
                    let e = (x - n) / sd;
                    sum += e * e;
                    count += 1;
                }
            }
            (count > 0).then(|| (sum / count as f64).sqrt())
        })
        .collect()
}

/// [`tool_errors`] against truths made once ([`tool_truths`]).
fn errors_against(truths: &[Option<Vec<lumped::Pose<f64>>>], r: &MultiReplay, frames: std::ops::Range<usize>) -> Vec<Option<(f64, f64)>> {
    use crate::evaluate::{converged_error, pose_of_rows};
    let nan = || lumped::Pose::translation(f64::NAN, f64::NAN, f64::NAN);
    truths
        .iter()
        .enumerate()
        .map(|(k, truth)| {
            let est: Vec<_> = r.lines.iter().map(|l| l.tools.get(k).and_then(|e| pose_of_rows(&e.camera_from_end_effector)).unwrap_or_else(nan)).collect();
            Some(converged_error(truth.as_ref()?, &est, frames.clone()))
        })
        .collect()
}

/// One tool's rows of a version 2 evaluation (`lumped evaluate`): its
/// calibration only, then per configuration the tool tracked with the
/// unlabelled detections routed, alone (every unlabelled detection to
/// every tool) and, with the camera on an arm, routed with the camera's
/// shake shared, over seeds.
#[derive(Debug, Clone)]
pub struct ToolRows {
    /// The tool's name.
    pub name: String,
    /// Calibration only, then `"<configuration>, <way>"` for each way of [`WAYS`].
    pub rows: Vec<crate::evaluate::Row>,
    /// Per row, per seed: the tracked shake's error ([`shake_errors`]);
    /// empty where there is none (calibration only, a stationary camera).
    pub shake: Vec<Vec<f64>>,
}

/// The ways a version 2 evaluation runs each configuration: routed,
/// alone, and (camera on an arm only) routed with the shake shared.
pub const WAYS: [(&str, Together); 3] = [("routed", Together::ROUTED), ("alone", Together::ALONE), ("routed, shake shared", Together::SHARED)];

/// [`ToolRows`] for every tool of `seq` (which needs truth) over `seeds`
/// and the configurations `modes`, over frames
/// [`CONVERGED`](crate::evaluate::CONVERGED); `tick` after each replay.
pub fn compare_tools(
    seq: &MultiSequence,
    seeds: std::ops::Range<u64>,
    particles: Option<usize>,
    modes: &[lumped::Mode],
    tick: &dyn Fn(),
) -> Result<Vec<ToolRows>, ReplayError> {
    use crate::evaluate::{calibration_only, converged_error, truth_poses, Row, CONFIGURATIONS, CONVERGED};
    // The third way differs from the first only with a camera on an arm.
    let ways = if seq.header.camera_arm.is_some() { &WAYS[..] } else { &WAYS[..2] };
    let shake_truth = shake_truths(seq);
    let mut out = Vec::new();
    let mut truths = Vec::new();
    for k in 0..seq.header.tools.len() {
        let view = tool_sequence(seq, k).ok_or_else(|| ReplayError::Format(FormatError { line: 0, field: format!("tools[{k}]"), message: "missing".into() }))?;
        let truth = truth_poses(&view).ok_or_else(|| {
            ReplayError::Format(FormatError { line: 0, field: format!("tools[{k}].truth"), message: "evaluation needs ground truth in every frame".into() })
        })?;
        let (t, r) = converged_error(&truth, &calibration_only(&view)?, CONVERGED);
        truths.push(Some(truth));
        let row = |name: String| Row { name, position_mm: vec![], orientation_deg: vec![], step_us: 0.0 };
        let mut rows = vec![Row { position_mm: vec![t * 1e3], orientation_deg: vec![r.to_degrees()], ..row("calibration only".into()) }];
        for (name, _) in CONFIGURATIONS.into_iter().filter(|(_, m)| modes.contains(m)) {
            rows.extend(ways.iter().map(|(way, _)| row(format!("{name}, {way}"))));
        }
        let shake = vec![Vec::new(); rows.len()];
        out.push(ToolRows { name: seq.header.tool_name(k), rows, shake });
    }
    let mut column = 1;
    for (_, mode) in CONFIGURATIONS.into_iter().filter(|(_, m)| modes.contains(m)) {
        for (j, (_, together)) in ways.iter().enumerate() {
            let mut us: Vec<Vec<f64>> = vec![Vec::new(); out.len()];
            for seed in seeds.clone() {
                let r = replay_multi(seq, Options { mode, particles, seed, single_precision: false, threads: 1 }, *together)?;
                let shakes = shake_errors_against(&shake_truth, &r, CONVERGED);
                for (k, ((e, tool), shake)) in errors_against(&truths, &r, CONVERGED).into_iter().zip(out.iter_mut()).zip(shakes).enumerate() {
                    let (t, o) = e.unwrap_or((f64::NAN, f64::NAN));
                    let row = &mut tool.rows[column + j];
                    row.position_mm.push(t * 1e3);
                    row.orientation_deg.push(o.to_degrees());
                    us[k].extend(r.lines.iter().filter_map(|l| l.tools.get(k)).map(|e| e.step_us));
                    tool.shake[column + j].extend(shake);
                }
                tick();
            }
            for (tool, u) in out.iter_mut().zip(us) {
                tool.rows[column + j].step_us = u.iter().sum::<f64>() / u.len().max(1) as f64;
            }
        }
        column += ways.len();
    }
    Ok(out)
}
