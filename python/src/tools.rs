//! Several tools under one camera rig (`lumped::multi`): `step_tools`
//! routes a frame's unlabelled detections between the tools' trackers and
//! steps each; `replay_tools` runs a version 2 sequence.

use crate::convert::{self, is_ndarray};
use crate::errors::{self, InputError};
use crate::sequence::{replay_object, Replay};
use crate::tracker::{Diagnostics, Tracker};
use lumped::multi::{self, Tool, MAX_ROUTED_TOOLS};
use lumped::CameraObservations;
use lumped_tools::multi_replay::{replay_multi, Together};
use lumped_tools::replay::Options;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// step_tools(trackers, frames, *, points=None, edges=None, share_shake=False) -> list[Diagnostics]
///
/// Steps the trackers of several tools seen by one camera rig on one
/// frame. `frames[k]` holds tool k's `Tracker.step` keywords (its
/// readings, `t`, and the detections known to be its own: coloured
/// markers, its keypoints); `points` and `edges` (per camera, as in
/// `Tracker.step`) are the detections the detector could not attribute.
/// Each unlabelled detection is withheld from a tool when another tool
/// that is tracking explains it (under its association gate at its
/// estimate) and this one does not; every other one goes to every tool.
/// With the camera on an arm, `share_shake=True` then weighs each tool
/// that stepped by what the others that stepped saw of the camera's shake
/// (as share_shake does, a tool that refused its frame left out).
/// Every tool is stepped; if any refused its frame, FrameRefused names the
/// first (the others stepped, that one unchanged). The trackers must be
/// distinct and have the same cameras. The GIL is released during the steps.
#[pyfunction]
#[pyo3(signature = (trackers, frames, *, points = None, edges = None, share_shake = false))]
pub fn step_tools(
    py: Python<'_>,
    trackers: Vec<Bound<'_, Tracker>>,
    frames: Vec<Bound<'_, PyDict>>,
    points: Option<&Bound<'_, PyAny>>,
    edges: Option<&Bound<'_, PyAny>>,
    share_shake: bool,
) -> PyResult<Vec<Diagnostics>> {
    if trackers.is_empty() || trackers.len() > MAX_ROUTED_TOOLS || frames.len() != trackers.len() {
        return Err(InputError::new_err(format!(
            "{} trackers and {} frames: give one frame per tracker, 1 to {MAX_ROUTED_TOOLS} tools",
            trackers.len(),
            frames.len()
        )));
    }
    let mut tools = borrow_all(&trackers)?;
    let cams = tools[0].core().scene().rig.cameras().len();
    let mut own = Vec::new();
    for (k, (t, f)) in tools.iter().zip(&frames).enumerate() {
        let n = t.core().scene().rig.cameras().len();
        if n != cams {
            return Err(InputError::new_err(format!("trackers[{k}]: {n} cameras, trackers[0] has {cams}")));
        }
        let get = |key: &str| f.get_item(key).ok().flatten().filter(|v| !v.is_none());
        let joints = get("joints").ok_or_else(|| InputError::new_err(format!("frames[{k}]: no joints")))?;
        let t_value = get("t").map(|v| v.extract::<f64>()).transpose()?;
        own.push(t.frame_of(py, &joints, get("points").as_ref(), get("edges").as_ref(), get("keypoints").as_ref(), get("camera_joints").as_ref(), t_value)?);
    }
    let points = convert::per_camera(points, cams, "points", is_ndarray, convert::pairs)?;
    let edges = convert::per_camera(edges, cams, "edges", is_ndarray, convert::pairs)?;
    let shared: Vec<CameraObservations<'_, f64>> =
        points.iter().zip(&edges).map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
    let mut outcomes = Vec::new();
    {
        let mut each: Vec<_> = tools.iter_mut().map(|t| t.parts_mut()).map(|(tracker, rng)| Tool { tracker, rng }).collect();
        py.detach(|| {
            let stepped = multi::step_tools(&mut each, &own[..], &shared, true, |_, r| outcomes.push(r))?;
            if share_shake {
                multi::share_shake(&mut each, stepped);
            }
            Ok::<_, multi::ToolsError>(())
        })
        .map_err(|e| InputError::new_err(format!("trackers: {e}")))?;
    }
    let mut out = Vec::new();
    let mut refused = None;
    for (k, (t, r)) in tools.iter_mut().zip(outcomes).enumerate() {
        match r {
            Ok(d) => out.push(t.record(d)),
            Err(e) => {
                refused.get_or_insert((k, e));
            }
        }
    }
    match refused {
        Some((k, e)) => Err(errors::FrameRefused::new_err(format!("tool {k}: frame refused: {e}"))),
        None => Ok(out),
    }
}

/// Every tracker borrowed for a several-tools call; one named twice (or
/// in use elsewhere) is refused.
fn borrow_all<'py>(trackers: &[Bound<'py, Tracker>]) -> PyResult<Vec<PyRefMut<'py, Tracker>>> {
    trackers
        .iter()
        .enumerate()
        .map(|(k, t)| t.try_borrow_mut().map_err(|_| InputError::new_err(format!("trackers[{k}]: the same tracker as an earlier entry, or in use"))))
        .collect()
}

/// share_shake(trackers) -> list[bool]
///
/// With the camera on an arm, after step_tools on a frame: weighs each
/// tool's tracker by what the other tools' images said of the camera's
/// shake (the arm's reading noise, the same for every tool), so that the
/// shake is tracked from every tool's image (as lumped_tools_share_shake
/// in C). Pass the trackers whose step succeeded (step_tools raised
/// FrameRefused naming any other: a tracker that refused the frame still
/// holds an older frame's shake). True for each tracker weighed; a tracker
/// whose last step did not weigh its frame, that is lost or runs All
/// Unknowns gives nothing, and one whose last step did not weigh its frame
/// is not weighed.
#[pyfunction]
pub fn share_shake(trackers: Vec<Bound<'_, Tracker>>) -> PyResult<Vec<bool>> {
    if trackers.is_empty() || trackers.len() > MAX_ROUTED_TOOLS {
        return Err(InputError::new_err(format!("{} trackers: 1 to {MAX_ROUTED_TOOLS} tools", trackers.len())));
    }
    let mut tools = borrow_all(&trackers)?;
    let mut each: Vec<_> = tools.iter_mut().map(|t| t.parts_mut()).map(|(tracker, rng)| Tool { tracker, rng }).collect();
    let all = multi::all_tools(each.len());
    let weighed = multi::share_shake(&mut each, all);
    Ok((0..each.len()).map(|k| multi::in_mask(weighed, k)).collect())
}

/// replay_tools(path, *, mode="lumped", particles=None, seed=0, single_precision=False, route=True, share_shake=False) -> list[Replay]
///
/// Runs a version 2 sequence (several tools) as `lumped replay` does: one
/// Replay per tool, in the header's order. `route=False` gives every
/// unlabelled detection to every tool (each tracked as if alone);
/// `share_shake=True` (camera on an arm, with routing) weighs each tool by
/// what the others saw of the camera's shake after each frame. Tool k's
/// tracker is seeded `seed + k * 0x9E3779B97F4A7C15` (wrapping), so tool 0
/// replays as its version 1 view with `seed` would.
#[pyfunction]
#[pyo3(signature = (path, *, mode = "lumped", particles = None, seed = 0, single_precision = false, route = true, share_shake = false))]
#[allow(clippy::too_many_arguments)] // the Python signature's keywords
pub fn replay_tools(
    py: Python<'_>,
    path: std::path::PathBuf,
    mode: &str,
    particles: Option<usize>,
    seed: u64,
    single_precision: bool,
    route: bool,
    share_shake: bool,
) -> PyResult<Vec<Replay>> {
    let seq = lumped_formats::multi::MultiSequence::load(&path).map_err(|e| errors::FormatError::new_err(format!("{}: {e}", path.display())))?;
    if particles == Some(0) {
        return Err(InputError::new_err("particles: 0; a tracker takes at least 1"));
    }
    let opts = Options { mode: crate::mode(mode)?, particles, seed, single_precision, threads: 1 };
    let together = Together { route, share_noise: route && share_shake };
    let r = py.detach(|| replay_multi(&seq, opts, together)).map_err(errors::replay)?;
    (0..seq.header.tools.len())
        .map(|k| {
            let lines: Vec<_> = r.lines.iter().filter_map(|l| l.tools.get(k).cloned()).collect();
            let refused = r.results.iter().filter_map(|fr| fr.get(k)).filter_map(|x| x.refused.map(|e| (x.index, format!("frame refused: {e}")))).collect();
            replay_object(py, &lines, refused)
        })
        .collect()
}
