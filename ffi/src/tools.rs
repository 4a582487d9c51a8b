//! Several tools under one camera rig (`lumped::multi`): one call steps
//! every tool's tracker on a frame, routing the unlabelled detections
//! between them by their estimates first.

use crate::convert::{frame_from_c, step_status};
use crate::{guard, Engine, handle, handle_ref, out_slice, slice, LumpedCameraFrame, LumpedDiagnostics, LumpedFrame, LumpedStatus, LumpedTracker, Scalar};
use lumped::multi::{expected_of, shake_of_others, Routes, MAX_ROUTED_TOOLS};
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
        let shared_obs = shared.observations();
        let readings = |p: *const f64, n: usize| -> heapless::Vec<Scalar, { lumped::filter::MAX_READINGS }> {
            slice(p, n).map(|s| lumped::bounded::collect(s.iter().map(|x| Scalar::of(*x)))).unwrap_or_default()
        };
        let routes = {
            // Every tracker checked, every rig the first's size, before any step.
            let mut engines: heapless::Vec<&dyn Engine, LUMPED_MAX_TOOLS> = heapless::Vec::new();
            for (i, t) in handles.iter().enumerate() {
                let h = handle_ref(*t)?;
                let (n, first) = (h.scene().rig.cameras().len(), engines.first().map_or(0, |e| e.scene().rig.cameras().len()));
                if !engines.is_empty() && n != first {
                    crate::last_error::within(&format_args!("trackers[{i}]: {n} cameras, trackers[0] has {first}"), LumpedStatus::InvalidArgument);
                    return Err(LumpedStatus::InvalidArgument);
                }
                let _ = engines.push(h);
            }
            Routes::by_estimates(&shared_obs, tool_count, |c, k| {
                let (h, f) = (engines.get(k)?, frames.get(k)?);
                let scene = h.scene();
                let (q, qc) = (readings(f.joints, f.joint_count), readings(f.camera_joints, f.camera_joint_count));
                expected_of(&h.corrector(), &h.correction(), h.is_lost(), &scene.model, h.config(), scene.rig.cameras().get(c)?, &q, &qc)
            })
        };
        let mut first_failure = None;
        for (k, (t, f)) in handles.iter().zip(frames).enumerate() {
            let stepped = frame_from_c(f).and_then(|own| {
                let mine = own.with(|own| lumped::multi::tool_frame(own, &shared_obs, &routes, k)).map_err(step_status)?;
                mine.with(|frame| handle(*t)?.step(frame).map_err(step_status))
            });
            let status = match stepped {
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
        }
        first_failure.map_or(Ok(()), Err)
    })
}

/// With the camera on an arm, after `lumped_tools_step` on a frame: weighs
/// each tool's tracker by what the other tools' images said of the
/// camera's shake (the arm's reading noise, the same for every tool), so
/// that the shake is tracked from every tool's image (`lumped::multi`,
/// docs/c.md: the shake is then tracked better, the tools' poses not, so
/// it is a choice). Every tool's likelihood is read before any tracker is
/// weighed; a tracker whose last step did not weigh its frame, that is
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
        let mut seen: heapless::Vec<Option<lumped::CameraNoise<Scalar>>, LUMPED_MAX_TOOLS> = heapless::Vec::new();
        for t in handles {
            let _ = seen.push(handle_ref(*t)?.shake_likelihood());
        }
        for (k, t) in handles.iter().enumerate() {
            // A tracker that did not weigh its last frame refuses: unchanged.
            let weighed = shake_of_others(&seen, k).is_some_and(|l| handle(*t).is_ok_and(|h| h.weigh_by_noise(&l).is_ok()));
            if let Some(o) = weighed_out.as_deref_mut().and_then(|o| o.get_mut(k)) {
                *o = i32::from(weighed);
            }
        }
        Ok(())
    })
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
