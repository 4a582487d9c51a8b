//! Several tools under one camera rig (`lumped::multi`): one call steps
//! every tool's tracker on a frame, routing the unlabelled detections
//! between them by their estimates first.

use crate::convert::frame_from_c;
use crate::{guard, handle, out_slice, slice, Engine, LumpedCameraFrame, LumpedDiagnostics, LumpedFrame, LumpedStatus, LumpedTracker, Scalar};
use lumped::multi::{all_tools, in_mask, share_shake, step_tools, Expected, ToolFilter, ToolFrames, ToolsError, MAX_ROUTED_TOOLS};
use lumped::Real;

/// The most tools one `lumped_tools_step` call takes.
pub const LUMPED_MAX_TOOLS: usize = MAX_ROUTED_TOOLS;

/// Steps the trackers of several tools seen by one camera rig on one
/// frame. `trackers[0..tool_count]` (distinct trackers, every one set up
/// with the same cameras) and `frames[0..tool_count]`: each tool's
/// readings, time and the detections known to be its own (labelled:
/// coloured markers, its keypoints). `unlabelled[0..camera_count]`: the
/// points and edges the detector could not attribute (no keypoints: those
/// are labelled by their ids). Before the steps, each unlabelled detection
/// is routed: withheld from a tool when another tool that is tracking
/// explains it (under its association gate at its estimate) and this one
/// does not; every other detection goes to every tool. Then each tool's
/// tracker steps on its own detections and those routed to it. (With the
/// camera on an arm, `lumped_tools_share_shake` may follow.)
///
/// Returns `LUMPED_STATUS_OK` when every step succeeded, else the first
/// failing tool's status; `out_statuses[0..tool_count]` (may be NULL) gets
/// every tool's, `out_diagnostics[0..tool_count]` (may be NULL) the
/// diagnostics of the tools whose step succeeded. A call whose arguments
/// are wrong (counts, pointers, the same tracker twice, rigs that differ)
/// steps no tracker.
#[no_mangle]
pub extern "C" fn lumped_tools_step(
    trackers: *const *mut LumpedTracker,
    tool_count: usize,
    frames: *const LumpedFrame,
    unlabelled: *const LumpedCameraFrame,
    camera_count: usize,
    out_diagnostics: *mut LumpedDiagnostics,
    out_statuses: *mut i32,
) -> LumpedStatus {
    guard(|| {
        let handles = tool_list(trackers, tool_count)?;
        let frames = slice(frames, tool_count)?;
        let mut diag_out = if out_diagnostics.is_null() { None } else { Some(out_slice(out_diagnostics, tool_count)?) };
        let mut status_out = if out_statuses.is_null() { None } else { Some(out_slice(out_statuses, tool_count)?) };
        // The unlabelled lists, checked and copied as a frame's cameras.
        let shared_frame = LumpedFrame {
            joints: core::ptr::null(),
            joint_count: 0,
            camera_joints: core::ptr::null(),
            camera_joint_count: 0,
            cameras: unlabelled,
            camera_count,
            has_time: 0,
            time: 0.0,
        };
        let shared = frame_from_c(&shared_frame)?;
        if shared.cameras.iter().any(|c| !c.keypoints.is_empty()) {
            crate::last_error::within(&format_args!("unlabelled: keypoints are labelled (give them in the tool's frame)"), LumpedStatus::InvalidArgument);
            return Err(LumpedStatus::InvalidArgument);
        }
        let mut tools = engines(handles)?;
        let mut first_failure = None;
        let stepped = step_tools(&mut tools, &CFrames(frames), &shared.observations(), true, |k, result| {
            let status = match result {
                Ok(d) => {
                    if let Some(o) = diag_out.as_deref_mut().and_then(|o| o.get_mut(k)) {
                        *o = LumpedDiagnostics::from_core(&d);
                    }
                    LumpedStatus::Ok
                }
                Err(s) => {
                    first_failure.get_or_insert(s);
                    s
                }
            };
            if let Some(o) = status_out.as_deref_mut().and_then(|o| o.get_mut(k)) {
                *o = status as i32;
            }
        });
        if let Err(e) = stepped {
            // Rigs that differ (the counts were checked by `tool_list`).
            match e {
                ToolsError::Cameras { tool, cameras, first } => {
                    crate::last_error::within(&format_args!("trackers[{tool}]: {cameras} cameras, trackers[0] has {first}"), LumpedStatus::InvalidArgument)
                }
                other => crate::last_error::within(&format_args!("trackers: {other}"), LumpedStatus::InvalidArgument),
            }
            return Err(LumpedStatus::InvalidArgument);
        }
        first_failure.map_or(Ok(()), Err)
    })
}

/// With the camera on an arm, after `lumped_tools_step` on a frame: weighs
/// each tool's tracker by what the other tools' images said of the
/// camera's shake (the arm's reading noise, the same for every tool), so
/// that the shake is tracked from every tool's image (`lumped::multi`,
/// docs/c.md: the shake is then tracked better, the tools' poses not, so
/// it is a choice). Pass the trackers whose `lumped_tools_step` status was
/// `LUMPED_STATUS_OK`: a tracker that refused the frame still holds an
/// older frame's shake. Every tool's likelihood is read before any tracker
/// is weighed; a tracker whose last step did not weigh its frame, that is
/// lost, or runs All Unknowns gives none, and one whose last step did not
/// weigh its frame is not weighed. `out_weighed[0..tool_count]` (may be
/// NULL) gets 1 for each tracker weighed, else 0. Stationary cameras:
/// nothing to do, `LUMPED_STATUS_OK`. Wrong arguments (counts, pointers,
/// the same tracker twice) weigh no tracker.
#[no_mangle]
pub extern "C" fn lumped_tools_share_shake(trackers: *const *mut LumpedTracker, tool_count: usize, out_weighed: *mut i32) -> LumpedStatus {
    guard(|| {
        let handles = tool_list(trackers, tool_count)?;
        let mut weighed_out = if out_weighed.is_null() { None } else { Some(out_slice(out_weighed, tool_count)?) };
        let weighed = share_shake(&mut engines(handles)?, all_tools(tool_count));
        for (k, o) in weighed_out.iter_mut().flat_map(|o| o.iter_mut()).enumerate() {
            *o = i32::from(in_mask(weighed, k));
        }
        Ok(())
    })
}

/// The trackers of a checked tool list, each as a several-tools call
/// drives it; a handle that is not a live tracker fails the call before
/// any is touched.
fn engines(handles: &[*mut LumpedTracker]) -> Result<heapless::Vec<Tool<'_>, LUMPED_MAX_TOOLS>, LumpedStatus> {
    let mut out = heapless::Vec::new();
    for t in handles {
        // (`tool_list` keeps the count within the capacity.)
        let _ = out.push(Tool(handle(*t)?));
    }
    Ok(out)
}

/// A tracker behind a handle, as `lumped::multi` drives a tool.
struct Tool<'a>(&'a mut dyn Engine);

impl ToolFilter for Tool<'_> {
    type Scalar = Scalar;
    fn cameras(&self) -> usize {
        self.0.scene().rig.cameras().len()
    }
    fn expected(&self, camera: usize, joints: &[Scalar], camera_joints: &[Scalar]) -> Option<Expected<Scalar>> {
        self.0.expected(camera, joints, camera_joints)
    }
    fn step(&mut self, frame: &lumped::Frame<'_, Scalar>) -> Result<lumped::Diagnostics<Scalar>, lumped::StepError> {
        self.0.step(frame)
    }
    fn shake_likelihood(&self) -> Option<lumped::CameraNoise<Scalar>> {
        self.0.shake_likelihood()
    }
    fn weigh_by_noise(&mut self, likelihood: &lumped::CameraNoise<Scalar>) -> Result<Scalar, lumped::StepError> {
        self.0.weigh_by_noise(likelihood)
    }
}

/// The callers' per-tool frames, read one at a time (the stack holds one
/// tool's frame, not every tool's).
struct CFrames<'a>(&'a [LumpedFrame]);

impl ToolFrames<Scalar> for CFrames<'_> {
    type Error = LumpedStatus;
    fn count(&self) -> usize {
        self.0.len()
    }
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[Scalar], &[Scalar]) -> R) -> Option<R> {
        let of = |p: *const f64, n: usize| -> Option<heapless::Vec<Scalar, { lumped::filter::MAX_READINGS }>> {
            slice(p, n).ok().map(|s| lumped::bounded::collect(s.iter().map(|x| Scalar::of(*x))))
        };
        let frame = self.0.get(k)?;
        Some(f(&of(frame.joints, frame.joint_count)?, &of(frame.camera_joints, frame.camera_joint_count)?))
    }
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&lumped::Frame<'_, Scalar>) -> R) -> Result<R, LumpedStatus> {
        Ok(frame_from_c(self.0.get(k).ok_or(LumpedStatus::InvalidLength)?)?.with(f))
    }
}

/// The tool list of a several-tools call: 1 to `LUMPED_MAX_TOOLS`
/// trackers, none named twice (it would be stepped or weighed twice,
/// through two mutable references).
fn tool_list<'a>(trackers: *const *mut LumpedTracker, tool_count: usize) -> Result<&'a [*mut LumpedTracker], LumpedStatus> {
    if tool_count == 0 || tool_count > LUMPED_MAX_TOOLS {
        crate::last_error::within(&format_args!("tool_count: {tool_count} (1 to {LUMPED_MAX_TOOLS})"), LumpedStatus::InvalidLength);
        return Err(LumpedStatus::InvalidLength);
    }
    let handles = slice(trackers, tool_count)?;
    for (i, a) in handles.iter().enumerate() {
        if handles.iter().take(i).any(|b| b == a) {
            crate::last_error::within(&format_args!("trackers[{i}]: the same tracker as an earlier entry"), LumpedStatus::InvalidArgument);
            return Err(LumpedStatus::InvalidArgument);
        }
    }
    Ok(handles)
}
