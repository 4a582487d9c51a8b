//! Hosted builds only: trackers on the heap, trackers from FORMATS.md JSON,
//! and recorded sequence files for C replays.

use crate::types::*;
use crate::last_error::told;
use crate::registry::{self, Kind};
use crate::{engine, guard, out, parts, parts_with, slice, LumpedTracker, Parts, Scalar, MAGIC_HEAP};
use core::ffi::c_char;
use lumped::Mode;
use rand_core::SeedableRng;
use lumped_formats::format::Sequence;

/// Writes this thread's message about the last `lumped_*` call that
/// failed on it (what its status cannot say: the line and field of a file
/// error, the setting out of range, the rule a frame broke; else the
/// status's own message) into `buf`: UTF-8, NUL-terminated, cut to fit
/// `len` bytes. Returns the message's whole length in bytes without the
/// NUL (0 after a call that succeeded: every call that returns a status
/// clears it first),
/// like `snprintf`: a result of `len` or more means it was cut. `buf` may
/// be NULL with `len` 0 to ask for the length. Hosted builds.
#[no_mangle]
pub extern "C" fn lumped_last_error(buf: *mut c_char, len: usize) -> usize {
    crate::last_error::copy_to(buf.cast(), len)
}

/// Creates a tracker on the heap; free it with `lumped_tracker_free`.
#[no_mangle]
pub extern "C" fn lumped_tracker_new(
    setup: *const LumpedSetup,
    config: *const LumpedConfig,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let o = out(out_tracker)?;
        *o = heap_handle(boxed(parts(setup, config)?)?);
        Ok(())
    })
}

/// A NUL-terminated UTF-8 string from C: `NullPointer` for NULL, `Parse`
/// for bytes that are not UTF-8.
fn c_str<'a>(p: *const c_char) -> Result<&'a str, LumpedStatus> {
    if p.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    // SAFETY: non-null; C promises a NUL-terminated string that outlives the call.
    unsafe { core::ffi::CStr::from_ptr(p) }.to_str().map_err(told(LumpedStatus::Parse))
}

/// `c_str`, with NULL meaning "not given".
fn c_str_or_null<'a>(p: *const c_char) -> Result<Option<&'a str>, LumpedStatus> {
    if p.is_null() {
        Ok(None)
    } else {
        c_str(p).map(Some)
    }
}

/// The tracker behind a heap `LumpedTracker*`: its particles on the heap,
/// as many as the caller asks for (at most `LUMPED_MAX_HEAP_PARTICLES`).
type HeapCore = lumped::HeapTracker<Scalar, lumped::DhChain<Scalar>, LUMPED_MAX_STATE>;

/// A heap tracker: C holds it as a `LumpedTracker*`, and the registry
/// records which of the two it is (see `crate::check`).
pub(crate) struct HeapHandle {
    magic: u64,
    tracker: HeapCore,
    rng: rand_xoshiro::Xoshiro256PlusPlus,
}

engine!(HeapHandle);

// `crate::check` tests a pointer's alignment as a `LumpedTracker`'s before it
// knows which value is behind it: a heap handle, aligned for itself by its
// `Box`, must pass that test.
const _: () = assert!(core::mem::align_of::<HeapHandle>() >= core::mem::align_of::<LumpedTracker>());

/// The magic of a heap handle, read without making a reference.
///
/// # Safety
/// `h` is a live heap handle (the registry says so).
#[allow(unsafe_code)]
pub(crate) unsafe fn magic_of(h: *const HeapHandle) -> u64 {
    // SAFETY: by the contract, `h` points to a live, aligned `HeapHandle`.
    unsafe { core::ptr::addr_of!((*h).magic).read_volatile() }
}

/// A heap tracker handed to C: recorded as live (see `registry`).
fn heap_handle(b: Box<HeapHandle>) -> *mut LumpedTracker {
    let p = Box::into_raw(b).cast::<LumpedTracker>();
    registry::add(p, Kind::HeapTracker);
    p
}

/// Frees a heap tracker (from any `lumped_tracker_new*` function or
/// `lumped_sequence_new_tracker`). NULL is fine (`LUMPED_STATUS_OK`). A
/// pointer that is not a live heap tracker is left alone and gets a status,
/// without its memory being read: `LUMPED_STATUS_CALLER_MEMORY` for a
/// tracker from `lumped_tracker_init` (its memory is the caller's),
/// `LUMPED_STATUS_INVALID_HANDLE` for anything else, a second free included.
#[no_mangle]
pub extern "C" fn lumped_tracker_free(tracker: *mut LumpedTracker) -> LumpedStatus {
    guard(|| {
        if tracker.is_null() {
            return Ok(());
        }
        match registry::kind(tracker) {
            Some(Kind::HeapTracker) => {}
            Some(Kind::CallerTracker) => return Err(LumpedStatus::CallerMemory),
            _ => return Err(LumpedStatus::InvalidHandle),
        }
        registry::remove(tracker, Kind::HeapTracker);
        // SAFETY: a live heap tracker (the registry says so) from
        // `Box::<HeapHandle>::into_raw`; it is no longer recorded, so no
        // later call reads it. The magic is cleared with a write the
        // optimiser keeps, for a stale pointer that reaches a build without
        // the registry's check.
        unsafe {
            let h = tracker.cast::<HeapHandle>();
            core::ptr::addr_of_mut!((*h).magic).write_volatile(0);
            drop(Box::from_raw(h));
        }
        Ok(())
    })
}

fn tracker_from_sequence(
    seq: &Sequence,
    mode: i32,
    particles: u32,
    seed: u64,
) -> Result<Box<HeapHandle>, LumpedStatus> {
    let m: Mode = crate::convert::mode(mode)?;
    let scene = seq.scene::<Scalar>().map_err(told(LumpedStatus::Parse))?;
    let config = seq.config::<Scalar>(m).map_err(told(LumpedStatus::Parse))?;
    let n = match particles {
        0 => seq.suggested_particles(),
        n => n as usize,
    };
    boxed(Parts { scene, config, particles: n, seed })
}

/// A heap tracker: any particle count up to `LUMPED_MAX_HEAP_PARTICLES`,
/// the particles in an allocation of their own, sized for the count.
fn boxed(p: Parts) -> Result<Box<HeapHandle>, LumpedStatus> {
    if p.particles == 0 || p.particles > LUMPED_MAX_HEAP_PARTICLES {
        return Err(LumpedStatus::InvalidArgument);
    }
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(p.seed);
    let tracker = HeapCore::on_heap(p.scene, p.config, p.particles, &mut rng).map_err(crate::convert::setup_status)?;
    Ok(Box::new(HeapHandle { magic: MAGIC_HEAP, tracker, rng }))
}

/// Creates a heap tracker from a FORMATS.md sequence header (the JSON object
/// of a sequence's first line: robot, cameras, mount, optional `filter`
/// settings), `len` bytes of UTF-8 at `header_json` (no NUL needed).
/// `mode` is a `LumpedMode`; `particles` 0 takes the header's suggestion
/// (else 1000). `LUMPED_STATUS_PARSE` for text that is not such a header.
#[no_mangle]
pub extern "C" fn lumped_tracker_new_from_json(
    header_json: *const c_char,
    len: usize,
    mode: i32,
    particles: u32,
    seed: u64,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let o = out(out_tracker)?;
        let bytes = slice(header_json.cast::<u8>(), len)?;
        let text = core::str::from_utf8(bytes).map_err(told(LumpedStatus::Parse))?;
        let seq = Sequence::parse(text).map_err(told(LumpedStatus::Parse))?;
        *o = heap_handle(tracker_from_sequence(&seq, mode, particles, seed)?);
        Ok(())
    })
}

/// Creates a heap tracker for a robot given as a FORMATS.md robot
/// description (`len` bytes of JSON at `robot_json`: DH rows, gripper, end
/// effector, features) with the cameras and mount of `setup`, whose `robot`
/// field is ignored. `LUMPED_STATUS_PARSE` for a bad description.
#[no_mangle]
pub extern "C" fn lumped_tracker_new_with_robot_json(
    robot_json: *const c_char,
    len: usize,
    setup: *const LumpedSetup,
    config: *const LumpedConfig,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let o = out(out_tracker)?;
        let bytes = slice(robot_json.cast::<u8>(), len)?;
        let text = core::str::from_utf8(bytes).map_err(told(LumpedStatus::Parse))?;
        let desc: lumped_formats::format::RobotDescription =
            lumped_formats::format::parse_json(text, 0).map_err(told(LumpedStatus::Parse))?;
        let robot = desc.chain::<Scalar>(0, "robot").map_err(told(LumpedStatus::Parse))?;
        let model = desc.model::<Scalar>(0, "robot").map_err(told(LumpedStatus::Parse))?;
        *o = heap_handle(boxed(parts_with(setup, config, Some(robot), Some(model))?)?);
        Ok(())
    })
}

/// Creates a heap tracker whose kinematics come from dVRK kinematics files
/// (sawIntuitiveResearchKit's JSON with comments: `arm_path`, and optionally
/// `tool_path`, NUL-terminated; the arm is cut to 3 rows and the tool's rows,
/// tooltip offset and jaw are appended, as the dVRK does) and whose features,
/// cameras and mount come from `setup` (the rows and jaw of `setup->robot`
/// are ignored; its features are used). `tool_path` may be NULL. The
/// files' joint limits (`qmin`, `qmax`) reach the tracker; a snake-like
/// tool takes 8 kinematic joint values (see
/// `lumped_tracker_new_with_dvrk_arm`). Keys the loader
/// does not know are skipped without a report here: use
/// `lumped_tracker_new_with_dvrk_arm`, which counts them.
/// `LUMPED_STATUS_PARSE` for a missing or malformed file.
#[no_mangle]
pub extern "C" fn lumped_tracker_new_with_dvrk_files(
    arm_path: *const c_char,
    tool_path: *const c_char,
    setup: *const LumpedSetup,
    config: *const LumpedConfig,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let o = out(out_tracker)?;
        let arm = std::path::Path::new(c_str(arm_path)?);
        let tool = c_str_or_null(tool_path)?.map(std::path::Path::new);
        let robot = lumped_formats::dvrk::load::<Scalar>(arm, tool).map_err(told(LumpedStatus::Parse))?;
        *o = heap_handle(boxed(parts_with(setup, config, Some(robot), None)?)?);
        Ok(())
    })
}

/// Creates a heap tracker from a dVRK arm configuration file
/// (`share/arm/*.json` of sawIntuitiveResearchKit: its `kinematic` file under
/// `share_dir`, its `tool` (`NAME:MODEL[version]`) through
/// `share_dir/tool/index.json`, an ECM's `endoscope` tip), with the
/// features, cameras and mount of `setup` (as
/// `lumped_tracker_new_with_dvrk_files`). `tool` (may be NULL) names the
/// tool instead of the file's `tool` key: needed for `MANUAL` or
/// `AUTOMATIC` tool detection. `*out_skipped_keys` (may be NULL) receives
/// the number of keys in the files the loader neither uses nor knows as
/// control-only: anything but 0 deserves a look (`lumped dvrk` names them).
/// A snake-like (5 mm) instrument's chain has 8 rows: its readings are the
/// dVRK's kinematic joint positions (`measured_js`: 8 values, then the
/// jaw), in which each wrist joint is already split in halves over two
/// rows. `LUMPED_STATUS_PARSE` for a missing or malformed file or an
/// unknown tool.
#[no_mangle]
pub extern "C" fn lumped_tracker_new_with_dvrk_arm(
    share_dir: *const c_char,
    arm_config_path: *const c_char,
    tool: *const c_char,
    setup: *const LumpedSetup,
    config: *const LumpedConfig,
    out_skipped_keys: *mut u32,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let o = out(out_tracker)?;
        let share = std::path::Path::new(c_str(share_dir)?);
        let arm = std::path::Path::new(c_str(arm_config_path)?);
        let tool = c_str_or_null(tool)?;
        let robot = lumped_formats::dvrk::load_arm::<Scalar>(share, arm, tool).map_err(told(LumpedStatus::Parse))?;
        let skipped = u32::try_from(robot.skipped.len()).unwrap_or(u32::MAX);
        *o = heap_handle(boxed(parts_with(setup, config, Some(robot.chain), None)?)?);
        if !out_skipped_keys.is_null() {
            // SAFETY: non-null; C passes a writable u32.
            unsafe { *out_skipped_keys = skipped };
        }
        Ok(())
    })
}

/// One frame of a sequence, owned so that `LumpedFrame` can point into it.
struct StoredFrame {
    t: f64,
    joints: Vec<f64>,
    camera_joints: Vec<f64>,
    points: Vec<Vec<f64>>,
    edges: Vec<Vec<f64>>,
    keypoints: Vec<Vec<LumpedKeypointDetection>>,
    cameras: Vec<LumpedCameraFrame>,
    truth: Option<[f64; 16]>,
    truth_joints: Vec<f64>,
}

/// A recorded FORMATS.md sequence, read by `lumped_sequence_open`.
pub struct LumpedSequence {
    magic: u64,
    seq: Sequence,
    frames: Vec<StoredFrame>,
}

const SEQUENCE_MAGIC: u64 = 0x4c55_4d50_5345_5101;

fn sequence<'a>(s: *mut LumpedSequence) -> Result<&'a mut LumpedSequence, LumpedStatus> {
    if s.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    // Live sequences are recorded (see `registry`): a freed one is refused
    // before its memory is read.
    if registry::kind(s) != Some(Kind::Sequence) {
        return Err(LumpedStatus::InvalidHandle);
    }
    let h = out(s)?;
    if h.magic != SEQUENCE_MAGIC {
        return Err(LumpedStatus::InvalidHandle);
    }
    Ok(h)
}

/// Opens and checks a sequence file (`path` NUL-terminated). Free it with
/// `lumped_sequence_free`. `LUMPED_STATUS_PARSE` for a missing or bad file;
/// `lumped replay` prints the line and field.
#[no_mangle]
pub extern "C" fn lumped_sequence_open(path: *const c_char, out_sequence: *mut *mut LumpedSequence) -> LumpedStatus {
    guard(|| {
        let o = out(out_sequence)?;
        let seq = Sequence::load(std::path::Path::new(c_str(path)?)).map_err(told(LumpedStatus::Parse))?;
        let cams = seq.header.cameras.len();
        let frames = seq
            .frames
            .iter()
            .map(|f| {
                let flat = |v: &Vec<Vec<[f64; 2]>>, c: usize| v.get(c).map_or(Vec::new(), |l| l.iter().flatten().copied().collect());
                let mut o = StoredFrame {
                    t: f.t,
                    joints: f.joints.clone(),
                    camera_joints: f.camera_joints.clone(),
                    points: (0..cams).map(|c| flat(&f.points, c)).collect(),
                    edges: (0..cams).map(|c| flat(&f.edges, c)).collect(),
                    keypoints: (0..cams)
                        .map(|c| {
                            f.keypoints.get(c).map_or(Vec::new(), |l| {
                                l.iter().map(|k| LumpedKeypointDetection { id: k.id, u: k.u, v: k.v, confidence: k.confidence }).collect()
                            })
                        })
                        .collect(),
                    cameras: Vec::new(),
                    truth_joints: f.truth.as_ref().and_then(|t| t.joints.clone()).unwrap_or_default(),
                    truth: f.truth.as_ref().and_then(|t| t.camera_from_end_effector).map(|m| {
                        let mut r = [0.0; 16];
                        for (i, x) in r.iter_mut().enumerate() {
                            *x = m[i / 4][i % 4];
                        }
                        r
                    }),
                };
                // Pointers into the vectors' heap buffers, which stay put when `o` moves.
                o.cameras = (0..cams)
                    .map(|c| LumpedCameraFrame {
                        points: o.points[c].as_ptr(),
                        point_count: o.points[c].len() / 2,
                        edges: o.edges[c].as_ptr(),
                        edge_count: o.edges[c].len() / 2,
                        keypoints: o.keypoints[c].as_ptr(),
                        keypoint_count: o.keypoints[c].len(),
                    })
                    .collect();
                o
            })
            .collect();
        let p = Box::into_raw(Box::new(LumpedSequence { magic: SEQUENCE_MAGIC, seq, frames }));
        registry::add(p, Kind::Sequence);
        *o = p;
        Ok(())
    })
}

/// Writes the number of frames to `*out_count`.
#[no_mangle]
pub extern "C" fn lumped_sequence_frame_count(s: *mut LumpedSequence, out_count: *mut usize) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        *out(out_count)? = h.frames.len();
        Ok(())
    })
}

/// Writes frame `index` to `*out_frame` (its pointers stay valid until the
/// sequence is freed), its time to `*out_time` and, when the file has ground
/// truth, the true camera-from-end-effector pose to `out_truth[16]` with
/// `*out_has_truth` = 1 (else 0). `out_time`, `out_truth` and
/// `out_has_truth` may be NULL. `LUMPED_STATUS_INVALID_ARGUMENT` for an index past the end.
#[no_mangle]
pub extern "C" fn lumped_sequence_frame(
    s: *mut LumpedSequence,
    index: usize,
    out_frame: *mut LumpedFrame,
    out_time: *mut f64,
    out_truth: *mut f64,
    out_has_truth: *mut i32,
) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        let f = h.frames.get(index).ok_or(LumpedStatus::InvalidArgument)?;
        let of = out(out_frame)?;
        *of = LumpedFrame {
            joints: f.joints.as_ptr(),
            joint_count: f.joints.len(),
            camera_joints: f.camera_joints.as_ptr(),
            camera_joint_count: f.camera_joints.len(),
            cameras: f.cameras.as_ptr(),
            camera_count: f.cameras.len(),
            has_time: 1,
            time: f.t,
        };
        if !out_time.is_null() {
            *out(out_time)? = f.t;
        }
        if !out_has_truth.is_null() {
            *out(out_has_truth)? = i32::from(f.truth.is_some());
        }
        if let (Some(t), false) = (f.truth, out_truth.is_null()) {
            *out(out_truth.cast::<[f64; 16]>())? = t;
        }
        Ok(())
    })
}

/// Writes frame `index`'s true joint values (simulated files) to
/// `out_joints[0..capacity]` and their number to `*out_count` (0: none
/// recorded). `LUMPED_STATUS_BUFFER_TOO_SMALL` when `capacity` is less.
#[no_mangle]
pub extern "C" fn lumped_sequence_truth_joints(
    s: *mut LumpedSequence,
    index: usize,
    out_joints: *mut f64,
    capacity: usize,
    out_count: *mut usize,
) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        let f = h.frames.get(index).ok_or(LumpedStatus::InvalidArgument)?;
        *out(out_count)? = f.truth_joints.len();
        if capacity < f.truth_joints.len() {
            return Err(LumpedStatus::BufferTooSmall);
        }
        crate::out_slice(out_joints, f.truth_joints.len())?.copy_from_slice(&f.truth_joints);
        Ok(())
    })
}

/// Writes the number of cameras in the sequence's header to `*out_count`.
#[no_mangle]
pub extern "C" fn lumped_sequence_camera_count(s: *mut LumpedSequence, out_count: *mut usize) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        *out(out_count)? = h.seq.header.cameras.len();
        Ok(())
    })
}

/// Writes camera `index` of the sequence's header to `*out_camera`.
#[no_mangle]
pub extern "C" fn lumped_sequence_camera(s: *mut LumpedSequence, index: usize, out_camera: *mut LumpedCamera) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        let c = h.seq.header.cameras.get(index).ok_or(LumpedStatus::InvalidArgument)?;
        let mut m = [0.0; 16];
        for (i, x) in m.iter_mut().enumerate() {
            *x = c.camera_from_rig[i / 4][i % 4];
        }
        *out(out_camera)? = LumpedCamera { width: c.width, height: c.height, fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy, camera_from_rig: m };
        Ok(())
    })
}

/// Writes the stationary calibration T^c_{b-} of the sequence's header to
/// `out_pose[16]`; `LUMPED_STATUS_INVALID_ARGUMENT` for an eye-in-hand sequence.
#[no_mangle]
pub extern "C" fn lumped_sequence_camera_from_base(s: *mut LumpedSequence, out_pose: *mut f64) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        let m = h.seq.header.camera_from_base.ok_or(LumpedStatus::InvalidArgument)?;
        let o = out(out_pose.cast::<[f64; 16]>())?;
        for (i, x) in o.iter_mut().enumerate() {
            *x = m[i / 4][i % 4];
        }
        Ok(())
    })
}

/// Creates a heap tracker for this sequence's scene and header settings
/// (see `lumped_tracker_new_from_json` for `mode`, `particles`, `seed`).
#[no_mangle]
pub extern "C" fn lumped_sequence_new_tracker(
    s: *mut LumpedSequence,
    mode: i32,
    particles: u32,
    seed: u64,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let h = sequence(s)?;
        let o = out(out_tracker)?;
        *o = heap_handle(tracker_from_sequence(&h.seq, mode, particles, seed)?);
        Ok(())
    })
}

/// Frees a sequence; NULL is fine. Frames taken from it become invalid. A
/// second free (or any pointer that is not a live sequence) gets
/// `LUMPED_STATUS_INVALID_HANDLE` and its memory is not read.
#[no_mangle]
pub extern "C" fn lumped_sequence_free(s: *mut LumpedSequence) -> LumpedStatus {
    guard(|| {
        if s.is_null() {
            return Ok(());
        }
        sequence(s)?;
        registry::remove(s, Kind::Sequence);
        // SAFETY: a live handle from `Box::into_raw` in `lumped_sequence_open`
        // (the registry says so), no longer recorded.
        unsafe {
            core::ptr::addr_of_mut!((*s).magic).write_volatile(0);
            drop(Box::from_raw(s));
        }
        Ok(())
    })
}
