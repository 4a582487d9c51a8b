//! Replaying a version 2 sequence (several tools under one rig): one
//! tracker per tool, the unlabelled detections routed between them by
//! their estimates before each step (`lumped::multi`).

use crate::format::{FormatError, Sequence};
use crate::multi::{MultiEstimateLine, MultiSequence};
use crate::replay::{particle_count, FrameResult, Options, ReplayError, ToolRun};
use lumped::multi::{expected_of, Routes};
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

/// How the unlabelled detections reach the tools' filters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Routing {
    /// By the tools' estimates (`lumped::multi`).
    ByEstimates,
    /// Every unlabelled detection to every tool: each tool tracked alone by
    /// its own filter, the other tools' detections false ones to it (what
    /// a user without multi-tool support would run; the baseline).
    Everything,
}

/// The seed of tool `k`'s tracker: tool 0 takes the replay's seed, so a
/// version 2 file with one tool replays as its version 1 view does.
pub fn tool_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_add((k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Runs a version 2 sequence, each tool at the particle count `opts`
/// gives or its header suggests.
pub fn replay_multi(seq: &MultiSequence, opts: Options, routing: Routing) -> Result<MultiReplay, ReplayError> {
    if opts.single_precision {
        run::<f32>(seq, opts, routing)
    } else {
        run::<f64>(seq, opts, routing)
    }
}

fn run<T: Real + Default>(seq: &MultiSequence, opts: Options, routing: Routing) -> Result<MultiReplay, ReplayError> {
    let h = &seq.header;
    let views: Vec<Sequence> = (0..h.tools.len()).filter_map(|k| h.tool_header(k)).map(Sequence::of_header).collect();
    let mut tools = Vec::new();
    for (k, view) in views.iter().enumerate() {
        let n = particle_count(view, opts)?;
        tools.push(ToolRun::<T>::new(view, None, opts, n, tool_seed(opts.seed, k)).map_err(|e| in_tool(e, k))?);
    }
    let correctors: Vec<_> = tools.iter().map(|t| t.tracker.corrector()).collect();
    let cameras: Vec<_> = tools.first().map(|t| t.tracker.scene().rig.cameras().to_vec()).unwrap_or_default();
    let of = |x: &[f64]| x.iter().map(|v| T::of(*v)).collect::<Vec<T>>();
    let pairs = |l: Option<&Vec<[f64; 2]>>| l.map_or(&[][..], |l| l).iter().map(|p| [T::of(p[0]), T::of(p[1])]).collect::<Vec<_>>();
    let mut out = MultiReplay { lines: Vec::new(), results: Vec::new() };
    for (i, f) in seq.frames.iter().enumerate() {
        let start = Instant::now();
        let lists: Vec<_> = (0..f.points.len().max(f.edges.len())).map(|c| (pairs(f.points.get(c)), pairs(f.edges.get(c)))).collect();
        let shared: Vec<_> = lists.iter().map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
        let routes = match routing {
            Routing::Everything => Routes::everything(&shared, tools.len()),
            Routing::ByEstimates => {
                let (camera_joints, joints): (Vec<T>, Vec<Vec<T>>) = (of(&f.camera_joints), f.tools.iter().map(|t| of(&t.joints)).collect());
                let corrections: Vec<_> = tools.iter().map(|t| t.tracker.correction()).collect();
                Routes::by_estimates(&shared, tools.len(), |c, k| {
                    let tr = &tools.get(k)?.tracker;
                    expected_of(correctors.get(k)?, corrections.get(k)?, tr.is_lost(), &tr.scene().model, tr.config(), cameras.get(c)?, joints.get(k)?, &camera_joints)
                })
            }
        };
        let route_us = start.elapsed().as_secs_f64() * 1e6;
        let mut results = Vec::new();
        for (k, t) in tools.iter_mut().enumerate() {
            let Some(frame) = f.tool_frame(k, |c, kind, d| routes.takes(c, kind, d, k)) else { continue };
            results.push(t.step(i, &frame));
        }
        let step_us = route_us + results.iter().map(|r| r.estimate.step_us).sum::<f64>();
        out.lines.push(MultiEstimateLine { t: f.t, tools: results.iter().map(|r| r.estimate.clone()).collect(), step_us });
        out.results.push(results);
    }
    Ok(out)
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
/// calibration only, then per configuration the tool tracked with routing
/// and alone (every unlabelled detection to every tool), over seeds.
#[derive(Debug, Clone)]
pub struct ToolRows {
    /// The tool's name.
    pub name: String,
    /// Calibration only, then `"<configuration>, routed"` and `"<configuration>, alone"`.
    pub rows: Vec<crate::evaluate::Row>,
}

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
            rows.push(row(format!("{name}, routed")));
            rows.push(row(format!("{name}, alone")));
        }
        out.push(ToolRows { name: seq.header.tool_name(k), rows });
    }
    let mut column = 1;
    for (_, mode) in CONFIGURATIONS.into_iter().filter(|(_, m)| modes.contains(m)) {
        for (j, routing) in [Routing::ByEstimates, Routing::Everything].into_iter().enumerate() {
            let mut us: Vec<Vec<f64>> = vec![Vec::new(); out.len()];
            for seed in seeds.clone() {
                let r = replay_multi(seq, Options { mode, particles, seed, single_precision: false, threads: 1 }, routing)?;
                for (k, (e, tool)) in errors_against(&truths, &r, CONVERGED).into_iter().zip(out.iter_mut()).enumerate() {
                    let (t, o) = e.unwrap_or((f64::NAN, f64::NAN));
                    let row = &mut tool.rows[column + j];
                    row.position_mm.push(t * 1e3);
                    row.orientation_deg.push(o.to_degrees());
                    us[k].extend(r.lines.iter().filter_map(|l| l.tools.get(k)).map(|e| e.step_us));
                }
                tick();
            }
            for (tool, u) in out.iter_mut().zip(us) {
                tool.rows[column + j].step_us = u.iter().sum::<f64>() / u.len().max(1) as f64;
            }
        }
        column += 2;
    }
    Ok(out)
}
