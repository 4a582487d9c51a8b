//! Corrected poses at the controller's rate (`lumped::Corrector`): a
//! control thread applies a step's `LumpedCorrection` to its newest joint
//! readings every tick, without touching the tracker another thread steps.
//!
//! A `LumpedCorrector` lives in caller memory (`lumped_corrector_size()` /
//! `_align()`, `lumped_corrector_init()`), in hosted and embedded builds
//! alike, and never changes after it is made: any number of threads may use
//! one at once. Its calls take no lock (it is not entered in the hosted
//! build's handle registry: its memory is the caller's and is never freed
//! by the library, so the magic word is the whole check), allocate nothing
//! and cost the same every time (one chain of forward kinematics).

use crate::convert::{link, rows16};
use crate::last_error;
use crate::{caller_memory, guard, handle_ref, input, out, slice, LumpedCorrection, LumpedStatus, LumpedTracker, Scalar, LUMPED_MAX_READINGS, LUMPED_MAX_STATE};
use lumped::{DhChain, PoseError, Real};

/// The first word of a live corrector.
const MAGIC_CORRECTOR: u64 = 0x4c55_4d50_4544_0003;

type Core = lumped::Corrector<Scalar, DhChain<Scalar>>;

/// An opaque corrector: a tracker's kinematics and camera mount, copied
/// once (`lumped_corrector_init`), for applying `LumpedCorrection`s.
pub struct LumpedCorrector {
    magic: u64,
    corrector: Core,
}

/// Bytes a corrector needs in caller memory.
#[no_mangle]
pub extern "C" fn lumped_corrector_size() -> usize {
    core::mem::size_of::<LumpedCorrector>()
}

/// Alignment a corrector needs in caller memory.
#[no_mangle]
pub extern "C" fn lumped_corrector_align() -> usize {
    core::mem::align_of::<LumpedCorrector>()
}

/// Makes a corrector for `tracker`'s robot and camera mount in caller memory
/// `mem` of `len` bytes (at least `lumped_corrector_size()`, aligned to
/// `lumped_corrector_align()`) and sets `*out_corrector` to it. Call it on
/// the thread that owns the tracker, once; the corrector then serves any
/// thread for as long as the memory lives (nothing to free). On failure
/// `*out_corrector` is not written.
#[no_mangle]
pub extern "C" fn lumped_corrector_init(
    tracker: *const LumpedTracker,
    mem: *mut core::ffi::c_void,
    len: usize,
    out_corrector: *mut *mut LumpedCorrector,
) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let o = out(out_corrector)?;
        let p = caller_memory::<LumpedCorrector>(mem, len)?;
        let corrector = h.corrector();
        // SAFETY: `mem` is non-null, aligned and large enough (checked
        // above); the caller hands it over. The magic goes last, so memory
        // reused for a corrector never looks live half-written.
        #[allow(unsafe_code)]
        unsafe {
            core::ptr::addr_of_mut!((*p).magic).write_volatile(0);
            core::ptr::addr_of_mut!((*p).corrector).write(corrector);
            core::ptr::addr_of_mut!((*p).magic).write_volatile(MAGIC_CORRECTOR);
        }
        *o = p;
        Ok(())
    })
}

/// Writes what the tracker's estimate corrects to `*out_correction`: the
/// value to hand to the control thread after each step (before the first
/// frame, a zero correction with `started` 0).
#[no_mangle]
pub extern "C" fn lumped_tracker_correction(tracker: *const LumpedTracker, out_correction: *mut LumpedCorrection) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        *out(out_correction)? = LumpedCorrection::from_core(&h.correction());
        Ok(())
    })
}

/// A checked corrector from C: non-null, aligned, its magic word.
fn corrector_ref<'a>(c: *const LumpedCorrector) -> Result<&'a Core, LumpedStatus> {
    if c.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    if !c.is_aligned() {
        return Err(LumpedStatus::Misaligned);
    }
    // SAFETY: non-null and aligned; the C contract is that `c` came from
    // `lumped_corrector_init` and its memory is still the corrector's. The
    // magic is read through the raw pointer, volatile, before any reference.
    #[allow(unsafe_code)]
    let magic = unsafe { core::ptr::addr_of!((*c).magic).read_volatile() };
    if magic != MAGIC_CORRECTOR {
        return Err(LumpedStatus::InvalidHandle);
    }
    // SAFETY: as above; a live corrector is never written again.
    #[allow(unsafe_code)]
    Ok(unsafe { &(*c).corrector })
}

/// The core's correction from C's (counts within their arrays).
fn correction(c: &LumpedCorrection) -> Result<lumped::Correction<Scalar, LUMPED_MAX_STATE>, LumpedStatus> {
    let (errors, cams) = (c.error_count as usize, c.camera_count as usize);
    if errors > LUMPED_MAX_STATE || cams > LUMPED_MAX_READINGS {
        last_error::record(&"correction: error_count or camera_count beyond its array");
        return Err(LumpedStatus::InvalidLength);
    }
    let mut out = lumped::Correction::none(errors);
    out.lumped = c.lumped.map(Scalar::of);
    out.errors = c.errors.map(Scalar::of);
    for (o, x) in out.camera_readings.iter_mut().zip(&c.camera_joints) {
        *o = Scalar::of(*x);
    }
    out.camera_count = cams;
    out.started = c.started != 0;
    Ok(out)
}

/// Readings from C, in the tracker's scalar.
fn readings(p: *const f64, n: usize, what: &str) -> Result<heapless::Vec<Scalar, LUMPED_MAX_READINGS>, LumpedStatus> {
    let q = slice(p, n)?;
    if q.len() > LUMPED_MAX_READINGS {
        last_error::record(&format_args!("{what}: {} readings, at most {LUMPED_MAX_READINGS}", q.len()));
        return Err(LumpedStatus::InvalidLength);
    }
    Ok(lumped::bounded::collect(q.iter().map(|&x| Scalar::of(x))))
}

/// The status (and message) of a refused pose.
fn pose_status(e: PoseError) -> LumpedStatus {
    let (status, message) = match e {
        PoseError::WrongReadingCount => (LumpedStatus::InvalidLength, "joints: not one per tool reading"),
        PoseError::WrongCameraReadingCount => (LumpedStatus::InvalidLength, "camera_joints: not one per camera-arm reading"),
        PoseError::WrongCorrection => (LumpedStatus::InvalidArgument, "correction: from a tracker in another configuration (error_count)"),
        PoseError::NotFinite => (LumpedStatus::NotFinite, "a reading or the correction is NaN or infinite, or the pose would be"),
        PoseError::NoSuchLink => (LumpedStatus::InvalidArgument, "link: before frame n_b or not on the robot"),
    };
    last_error::record(&message);
    status
}

/// Writes the corrected end-effector pose in the (rig) camera frame,
/// row-major, to `out_pose[16]`, for tool readings `joints[joint_count]` and
/// camera-arm readings `camera_joints[camera_count]` (none for a stationary
/// camera; see `LumpedCorrection::camera_joints`) under `correction`.
/// Constant time; no lock, no allocation.
#[no_mangle]
pub extern "C" fn lumped_corrector_camera_from_end_effector(
    corrector: *const LumpedCorrector,
    correction: *const LumpedCorrection,
    joints: *const f64,
    joint_count: usize,
    camera_joints: *const f64,
    camera_count: usize,
    out_pose: *mut f64,
) -> LumpedStatus {
    pose_call(corrector, correction, joints, joint_count, camera_joints, camera_count, out_pose, None)
}

/// As `lumped_corrector_camera_from_end_effector`, for link `link_code` (k >=
/// n_b: frame k; `LUMPED_LINK_JAW_LEFT`, `LUMPED_LINK_JAW_RIGHT`).
/// `LUMPED_STATUS_INVALID_ARGUMENT` for a link before frame n_b or not on
/// the robot.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn lumped_corrector_camera_from_link(
    corrector: *const LumpedCorrector,
    correction: *const LumpedCorrection,
    joints: *const f64,
    joint_count: usize,
    camera_joints: *const f64,
    camera_count: usize,
    link_code: i32,
    out_pose: *mut f64,
) -> LumpedStatus {
    pose_call(corrector, correction, joints, joint_count, camera_joints, camera_count, out_pose, Some(link_code))
}

/// Both pose calls: the end effector (`link_code` `None`) or a link.
#[allow(clippy::too_many_arguments)]
fn pose_call(
    corrector: *const LumpedCorrector,
    correction: *const LumpedCorrection,
    joints: *const f64,
    joint_count: usize,
    camera_joints: *const f64,
    camera_count: usize,
    out_pose: *mut f64,
    link_code: Option<i32>,
) -> LumpedStatus {
    guard(|| {
        let k = corrector_ref(corrector)?;
        let c = self::correction(input(correction)?)?;
        let o = out(out_pose.cast::<[f64; 16]>())?;
        let q = readings(joints, joint_count, "joints")?;
        let qc = readings(camera_joints, camera_count, "camera_joints")?;
        let pose = match link_code {
            None => k.camera_from_end_effector(&c, &q, &qc),
            Some(l) => k.camera_from_link(&c, &q, &qc, link(l)?),
        }
        .map_err(pose_status)?;
        *o = rows16(&pose);
        Ok(())
    })
}
