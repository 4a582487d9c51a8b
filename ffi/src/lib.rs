//! C ABI of the `lumped` tracker.
//!
//! A thin adapter: every export goes through `guard`, which checks the
//! handle, each pointer and each length, converts, calls the core and maps
//! failures to a [`LumpedStatus`]; nothing unwinds into C. Outputs are written
//! only on success. C always passes `double`s and row-major 4x4 matrices
//! (`double[16]`); the tracker computes in [`Scalar`].
//!
//! Memory: `lumped_tracker_size()` / `_align()` and `lumped_tracker_init()`
//! put a tracker in memory the caller owns (no allocator needed); hosted
//! builds (feature `std`) also have `lumped_tracker_new()` / `_free()`, trackers
//! from FORMATS.md JSON, and sequence files.
//!
//! Threads: a tracker is not thread-safe; use each from one thread at a time.
//! Different trackers are independent.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod convert;
mod corrector;
mod last_error;
mod tools;
// Its functions are C entry points that check every pointer (NULL, the
// handle registry) before they read it; re-exported for Rust callers (the
// fuzz targets), which then see a safe `pub fn` taking raw pointers, as C
// does.
#[cfg(feature = "std")]
#[allow(clippy::not_unsafe_ptr_arg_deref)]
mod hosted;
#[cfg(feature = "std")]
mod registry;
mod types;

pub use corrector::*;
pub use tools::*;
pub use types::*;
// The hosted functions for Rust callers too (the fuzz targets call them
// as C does).
#[cfg(feature = "std")]
pub use hosted::*;

use convert::{config_from_c, frame_from_c, rows16};
use core::ffi::c_char;
use lumped::control::{orientation_target, position_step};
use lumped::nalgebra::{Point3, Rotation3, UnitQuaternion};
use lumped::{DhChain, Real, Tracker};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The scalar the tracker computes in: `f64`, or `f32` with feature
/// `embedded` (the C side always passes `double`s).
#[cfg(not(feature = "embedded"))]
pub type Scalar = f64;
/// The scalar the tracker computes in: `f32` (feature `embedded`; the C
/// side always passes `double`s).
#[cfg(feature = "embedded")]
pub type Scalar = f32;

/// The tracker behind a `LumpedTracker*` in caller memory: room for
/// `LUMPED_MAX_PARTICLES` inside the value.
type Core = Tracker<Scalar, DhChain<Scalar>, LUMPED_MAX_PARTICLES, LUMPED_MAX_STATE>;

/// The first word of a tracker in caller memory (`lumped_tracker_init`):
/// tells a live handle from garbage. Heap trackers carry [`MAGIC_HEAP`]; in
/// hosted builds the registry of live handles is checked first, so a freed
/// heap tracker's memory is never read.
const MAGIC_CALLER: u64 = 0x4c55_4d50_4544_0001;
/// The first word of a heap tracker (`lumped_tracker_new*`).
#[cfg(feature = "std")]
pub(crate) const MAGIC_HEAP: u64 = 0x4c55_4d50_4544_0002;

/// An opaque tracker. Create it with `lumped_tracker_init` (caller memory) or
/// `lumped_tracker_new` (heap, hosted builds).
//
// This is the tracker in caller memory; a heap tracker is another value
// (`hosted::HeapHandle`, its particles in their own allocation, any count)
// behind the same C type: `handle` tells them apart before it makes a
// reference, and the exports reach either through `Engine`.
pub struct LumpedTracker {
    magic: u64,
    tracker: Core,
    rng: Xoshiro256PlusPlus,
}

/// What the exports call on a tracker, whichever storage holds its
/// particles: the tracker with its random stream.
pub(crate) trait Engine {
    fn step(&mut self, frame: &lumped::Frame<'_, Scalar>) -> Result<lumped::Diagnostics<Scalar>, lumped::StepError>;
    fn reinitialize(&mut self);
    fn estimate(&self) -> &lumped::Estimate<Scalar, LUMPED_MAX_STATE>;
    fn camera_from_end_effector(&self) -> Option<lumped::Pose<Scalar>>;
    fn camera_from_link(&self, link: lumped::Link) -> Option<lumped::Pose<Scalar>>;
    fn camera_from_virtual_base(&self) -> Option<lumped::Pose<Scalar>>;
    fn is_lost(&self) -> bool;
    fn scene(&self) -> &lumped::Scene<Scalar, DhChain<Scalar>>;
    fn correction(&self) -> lumped::Correction<Scalar, LUMPED_MAX_STATE>;
    fn corrector(&self) -> lumped::Corrector<Scalar, DhChain<Scalar>>;
    fn shake_likelihood(&self) -> Option<lumped::CameraNoise<Scalar>>;
    fn weigh_by_noise(&mut self, likelihood: &lumped::CameraNoise<Scalar>) -> Result<Scalar, lumped::StepError>;
    fn expected(&self, camera: usize, joints: &[Scalar], camera_joints: &[Scalar]) -> Option<lumped::multi::Expected<Scalar>>;
}

/// [`Engine`] for a handle struct with fields `tracker` and `rng`.
macro_rules! engine {
    ($handle:ty) => {
        impl $crate::Engine for $handle {
            fn step(&mut self, frame: &lumped::Frame<'_, Scalar>) -> Result<lumped::Diagnostics<Scalar>, lumped::StepError> {
                self.tracker.step(frame, &mut self.rng)
            }
            fn reinitialize(&mut self) {
                self.tracker.reinitialize(&mut self.rng);
            }
            fn shake_likelihood(&self) -> Option<lumped::CameraNoise<Scalar>> {
                self.tracker.shake_likelihood()
            }
            fn weigh_by_noise(&mut self, likelihood: &lumped::CameraNoise<Scalar>) -> Result<Scalar, lumped::StepError> {
                self.tracker.weigh_by_noise(likelihood, &mut self.rng)
            }
            fn expected(&self, camera: usize, joints: &[Scalar], camera_joints: &[Scalar]) -> Option<lumped::multi::Expected<Scalar>> {
                self.tracker.expected(camera, joints, camera_joints)
            }
            fn estimate(&self) -> &lumped::Estimate<Scalar, LUMPED_MAX_STATE> {
                self.tracker.estimate()
            }
            fn camera_from_end_effector(&self) -> Option<lumped::Pose<Scalar>> {
                self.tracker.camera_from_end_effector()
            }
            fn camera_from_link(&self, link: lumped::Link) -> Option<lumped::Pose<Scalar>> {
                self.tracker.camera_from_link(link)
            }
            fn camera_from_virtual_base(&self) -> Option<lumped::Pose<Scalar>> {
                self.tracker.camera_from_virtual_base()
            }
            fn is_lost(&self) -> bool {
                self.tracker.is_lost()
            }
            fn scene(&self) -> &lumped::Scene<Scalar, lumped::DhChain<Scalar>> {
                self.tracker.scene()
            }
            fn correction(&self) -> lumped::Correction<Scalar, LUMPED_MAX_STATE> {
                self.tracker.correction()
            }
            fn corrector(&self) -> lumped::Corrector<Scalar, lumped::DhChain<Scalar>> {
                self.tracker.corrector()
            }
        }
    };
}
#[cfg(feature = "std")]
pub(crate) use engine;
engine!(LumpedTracker);

/// Without std (a firmware's static library) a panic cannot unwind: it
/// stops here. The core is written not to panic on any input; the embedded
/// issue adds a build that proves no panic path is reachable.
#[cfg(all(not(feature = "std"), not(feature = "panic-never"), not(test)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}

/// The no-panic proof (feature `panic-never`): the handler calls a function
/// that exists nowhere, so a firmware link with `--gc-sections` fails if
/// any code that can reach a panic survives.
#[cfg(all(not(feature = "std"), feature = "panic-never", not(test)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    extern "C" {
        fn lumped_panic_is_reachable() -> !;
    }
    // SAFETY: never runs; the symbol is undefined on purpose (see above).
    unsafe { lumped_panic_is_reachable() }
}

/// Runs `f`, turning errors, and on hosted builds panics, into a status.
fn guard(f: impl FnOnce() -> Result<(), LumpedStatus>) -> LumpedStatus {
    last_error::clear();
    #[cfg(feature = "std")]
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or(Err(LumpedStatus::Panic));
    #[cfg(not(feature = "std"))]
    let r = f();
    match r {
        Ok(()) => LumpedStatus::Ok,
        Err(s) => {
            last_error::failed(s);
            s
        }
    }
}

/// Where a live tracker's value is.
#[derive(Clone, Copy)]
enum Storage {
    /// A [`LumpedTracker`] in caller memory.
    Caller,
    /// A `hosted::HeapHandle` (hosted builds).
    #[cfg(feature = "std")]
    Heap,
}

/// Checks that `t` is a live tracker before any reference to it exists:
/// null and alignment, then (hosted builds) the registry of live handles,
/// then its magic, read through the raw pointer of its own type.
fn check(t: *const LumpedTracker) -> Result<Storage, LumpedStatus> {
    if t.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    if !t.is_aligned() {
        return Err(LumpedStatus::Misaligned);
    }
    #[cfg(feature = "std")]
    let storage = match registry::kind(t) {
        Some(registry::Kind::HeapTracker) => Storage::Heap,
        Some(registry::Kind::CallerTracker) => Storage::Caller,
        _ => return Err(LumpedStatus::InvalidHandle),
    };
    #[cfg(not(feature = "std"))]
    let storage = Storage::Caller;
    // SAFETY: non-null and aligned; the C contract is that `t` came from
    // init/new (hosted builds: the registry says it did, of which kind, and
    // that it is live; a heap handle is aligned for itself, which is at
    // least a `LumpedTracker`'s alignment: asserted in `hosted`). No
    // reference exists yet, and the read is volatile so it is never assumed
    // from an earlier one.
    let (magic, want) = match storage {
        Storage::Caller => (unsafe { core::ptr::addr_of!((*t).magic).read_volatile() }, MAGIC_CALLER),
        #[cfg(feature = "std")]
        Storage::Heap => (unsafe { hosted::magic_of(t.cast()) }, MAGIC_HEAP),
    };
    if magic != want {
        return Err(LumpedStatus::InvalidHandle);
    }
    Ok(storage)
}

/// A checked tracker from C, for the calls that change it.
fn handle<'a>(t: *mut LumpedTracker) -> Result<&'a mut dyn Engine, LumpedStatus> {
    // SAFETY: a live tracker of the kind `check` found, used from one
    // thread (the C contract).
    match check(t)? {
        Storage::Caller => Ok(unsafe { &mut *t }),
        #[cfg(feature = "std")]
        Storage::Heap => Ok(unsafe { &mut *t.cast::<hosted::HeapHandle>() }),
    }
}

/// A checked tracker from C, for the queries that only read.
fn handle_ref<'a>(t: *const LumpedTracker) -> Result<&'a dyn Engine, LumpedStatus> {
    // SAFETY: as in `handle`.
    match check(t)? {
        Storage::Caller => Ok(unsafe { &*t }),
        #[cfg(feature = "std")]
        Storage::Heap => Ok(unsafe { &*t.cast::<hosted::HeapHandle>() }),
    }
}

/// A checked `&mut T` output from C.
fn out<'a, T>(p: *mut T) -> Result<&'a mut T, LumpedStatus> {
    if p.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(LumpedStatus::Misaligned);
    }
    // SAFETY: non-null, aligned; C promises it points to a writable T.
    Ok(unsafe { &mut *p })
}

/// A checked `&T` input from C.
fn input<'a, T>(p: *const T) -> Result<&'a T, LumpedStatus> {
    if p.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(LumpedStatus::Misaligned);
    }
    // SAFETY: non-null, aligned; C promises it points to a readable T.
    Ok(unsafe { &*p })
}

/// A checked slice from a C pointer and length; NULL is fine for length 0.
fn slice<'a, T>(p: *const T, len: usize) -> Result<&'a [T], LumpedStatus> {
    if len == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(LumpedStatus::Misaligned);
    }
    if len > isize::MAX as usize / core::mem::size_of::<T>().max(1) {
        return Err(LumpedStatus::InvalidLength);
    }
    // SAFETY: non-null, aligned, length bounded; C promises `len` readable elements.
    Ok(unsafe { core::slice::from_raw_parts(p, len) })
}

/// Checked caller memory for one `T` (a tracker, a corrector): non-null, at
/// least `size_of::<T>()` bytes (what `lumped_*_size()` report), aligned.
fn caller_memory<T>(mem: *mut core::ffi::c_void, len: usize) -> Result<*mut T, LumpedStatus> {
    if mem.is_null() {
        return Err(LumpedStatus::NullPointer);
    }
    if len < core::mem::size_of::<T>() {
        return Err(LumpedStatus::BufferTooSmall);
    }
    let p = mem.cast::<T>();
    if !p.is_aligned() {
        return Err(LumpedStatus::Misaligned);
    }
    Ok(p)
}

/// A checked mutable slice from a C pointer and length; NULL is fine for length 0.
fn out_slice<'a, T>(p: *mut T, len: usize) -> Result<&'a mut [T], LumpedStatus> {
    if len == 0 {
        return Ok(&mut []);
    }
    slice(p.cast_const(), len)?;
    // SAFETY: `slice` checked non-null, alignment and the length bound; C
    // promises `len` writable elements not aliased during the call.
    Ok(unsafe { core::slice::from_raw_parts_mut(p, len) })
}

/// The library version, e.g. `"0.1.0"`: a static NUL-terminated string; do not free it.
#[no_mangle]
pub extern "C" fn lumped_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// A static NUL-terminated English message for a status code; unknown codes
/// get "unknown status". Never NULL; do not free it.
#[no_mangle]
pub extern "C" fn lumped_status_message(status: i32) -> *const c_char {
    let m: &'static str = match LumpedStatus::from_code(status) {
        Some(s) => s.message(),
        None => "unknown status\0",
    };
    m.as_ptr().cast()
}

/// Fills `out` with the paper's da Vinci settings (`lumped::Config::paper_dvrk`)
/// for a PSM with jaw (7 readings) and an ECM (4): edit it before creating a
/// tracker. `mode` is a `LumpedMode` value.
#[no_mangle]
pub extern "C" fn lumped_config_default(mode: i32, out_config: *mut LumpedConfig) -> LumpedStatus {
    guard(|| {
        let m = convert::mode(mode)?;
        let o = out(out_config)?;
        *o = LumpedConfig::from_core(&lumped::Config::paper_dvrk(m));
        Ok(())
    })
}

/// Bytes a tracker needs in caller memory.
#[no_mangle]
pub extern "C" fn lumped_tracker_size() -> usize {
    core::mem::size_of::<LumpedTracker>()
}

/// Alignment a tracker needs in caller memory.
#[no_mangle]
pub extern "C" fn lumped_tracker_align() -> usize {
    core::mem::align_of::<LumpedTracker>()
}

/// What a tracker is made from: the scene, settings, particles and seed.
pub(crate) struct Parts {
    scene: lumped::Scene<Scalar, DhChain<Scalar>>,
    config: lumped::Config<Scalar>,
    particles: usize,
    seed: u64,
}

/// Makes the tracker in place at `at`, so that it never passes through the
/// stack (which on a microcontroller would cost more than the tracker).
///
/// # Safety
/// `at` is valid for writes of one `LumpedTracker` and aligned. On error
/// the memory holds no tracker (and its magic is not written).
#[allow(unsafe_code)]
unsafe fn make_at(at: *mut LumpedTracker, p: Parts) -> Result<(), LumpedStatus> {
    // SAFETY: the field lies inside `*at` (valid and aligned, by the
    // contract). Memory reused for a new tracker stops looking live before
    // anything in it changes, so a failed set-up leaves no stale handle to
    // a half-written tracker.
    unsafe { core::ptr::addr_of_mut!((*at).magic).write_volatile(0) };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(p.seed);
    // SAFETY: the field lies inside `*at` (valid and aligned, by the
    // contract); `MaybeUninit` has no validity requirement.
    let slot = unsafe { &mut *core::ptr::addr_of_mut!((*at).tracker).cast::<core::mem::MaybeUninit<Core>>() };
    Core::init_in(slot, p.scene, p.config, p.particles, &mut rng).map_err(convert::setup_status)?;
    // SAFETY: as above; the magic goes last, so a tracker whose set-up
    // failed never looks live.
    unsafe {
        core::ptr::addr_of_mut!((*at).rng).write(rng);
        core::ptr::addr_of_mut!((*at).magic).write(MAGIC_CALLER);
    }
    Ok(())
}

/// Reads the C descriptions into [`Parts`]. `robot` (kinematics) replaces
/// the setup's DH rows and `model` its features, each when given.
pub(crate) fn parts_with(
    setup: *const LumpedSetup,
    config: *const LumpedConfig,
    robot: Option<DhChain<Scalar>>,
    model: Option<lumped::ToolModel<Scalar>>,
) -> Result<Parts, LumpedStatus> {
    let s = input(setup)?;
    let mut scene = convert::scene_without_robot(s)?;
    scene.robot = match robot {
        Some(r) => r,
        None => convert::chain(&s.robot, "setup.robot")?,
    };
    scene.model = match model {
        Some(m) => m,
        None => convert::model(&s.robot)?,
    };
    let (config, particles, seed) = config_from_c(input(config)?)?;
    Ok(Parts { scene, config, particles, seed })
}

/// Reads the C descriptions into [`Parts`].
pub(crate) fn parts(setup: *const LumpedSetup, config: *const LumpedConfig) -> Result<Parts, LumpedStatus> {
    parts_with(setup, config, None, None)
}

/// Creates a tracker in caller memory `mem` of `len` bytes (at least
/// `lumped_tracker_size()`, aligned to `lumped_tracker_align()`) and sets
/// `*out_tracker` to it. The memory stays the caller's: no free is needed;
/// to end a tracker just stop using it (or reuse the memory). On failure
/// `*out_tracker` is not written.
#[no_mangle]
pub extern "C" fn lumped_tracker_init(
    mem: *mut core::ffi::c_void,
    len: usize,
    setup: *const LumpedSetup,
    config: *const LumpedConfig,
    out_tracker: *mut *mut LumpedTracker,
) -> LumpedStatus {
    guard(|| {
        let o = out(out_tracker)?;
        let p = caller_memory::<LumpedTracker>(mem, len)?;
        // SAFETY: `mem` is non-null, aligned and large enough (checked above);
        // the caller hands it over for the tracker's lifetime.
        unsafe { make_at(p, parts(setup, config)?)? };
        #[cfg(feature = "std")]
        registry::add(p, registry::Kind::CallerTracker);
        *o = p;
        Ok(())
    })
}

/// Feeds one frame: joint readings and each camera's detections; writes the
/// step's diagnostics to `out_diagnostics` (may be NULL). A refused frame
/// (any status but `LUMPED_STATUS_OK`) leaves the tracker as it was.
#[no_mangle]
pub extern "C" fn lumped_tracker_step(
    tracker: *mut LumpedTracker,
    frame: *const LumpedFrame,
    out_diagnostics: *mut LumpedDiagnostics,
) -> LumpedStatus {
    guard(|| {
        let h = handle(tracker)?;
        let f = input(frame)?;
        let diag_out = if out_diagnostics.is_null() { None } else { Some(out(out_diagnostics)?) };
        let frame = frame_from_c(f)?;
        let d = frame.with(|core_frame| h.step(core_frame)).map_err(convert::step_status)?;
        if let Some(o) = diag_out {
            *o = LumpedDiagnostics::from_core(&d);
        }
        Ok(())
    })
}

/// Writes the tracked Lumped Error `[wx, wy, wz, bx, by, bz]` (axis-angle in
/// rad, translation in m) to `out_lumped[6]`.
#[no_mangle]
pub extern "C" fn lumped_tracker_lumped_error(tracker: *const LumpedTracker, out_lumped: *mut f64) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let o = out(out_lumped.cast::<[f64; 6]>())?;
        *o = h.estimate().lumped.map(Real::to_f64);
        Ok(())
    })
}

/// Writes the tracked joint errors (the mode's order: tracked tool readings,
/// then camera-arm readings) to `out_errors[0..capacity]` and their number
/// to `*out_count`. `LUMPED_STATUS_BUFFER_TOO_SMALL` (nothing written but the
/// count) when `capacity` is less. `out_errors` may be NULL when `capacity` is 0.
#[no_mangle]
pub extern "C" fn lumped_tracker_joint_errors(
    tracker: *const LumpedTracker,
    out_errors: *mut f64,
    capacity: usize,
    out_count: *mut usize,
) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let count = out(out_count)?;
        let e = h.estimate().joint_errors();
        *count = e.len();
        if capacity < e.len() {
            return Err(LumpedStatus::BufferTooSmall);
        }
        for (d, s) in out_slice(out_errors, e.len())?.iter_mut().zip(e) {
            *d = s.to_f64();
        }
        Ok(())
    })
}

/// Writes the corrected end-effector pose in the (rig) camera frame for the
/// last frame's readings, row-major, to `out_pose[16]`.
/// `LUMPED_STATUS_NO_FRAME_YET` before the first accepted frame.
#[no_mangle]
pub extern "C" fn lumped_tracker_camera_from_end_effector(tracker: *const LumpedTracker, out_pose: *mut f64) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let o = out(out_pose.cast::<[f64; 16]>())?;
        let p = h.camera_from_end_effector().ok_or(LumpedStatus::NoFrameYet)?;
        *o = rows16(&p);
        Ok(())
    })
}

/// Writes the corrected pose of link `link` (k >= 0: frame k; `LUMPED_LINK_JAW_LEFT`,
/// `LUMPED_LINK_JAW_RIGHT`) in the camera frame to `out_pose[16]`.
/// `LUMPED_STATUS_INVALID_ARGUMENT` for a link before frame n_b or not on the robot.
#[no_mangle]
pub extern "C" fn lumped_tracker_camera_from_link(tracker: *const LumpedTracker, link: i32, out_pose: *mut f64) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let o = out(out_pose.cast::<[f64; 16]>())?;
        let l = convert::link(link)?;
        if h.camera_from_end_effector().is_none() {
            return Err(LumpedStatus::NoFrameYet);
        }
        let p = h.camera_from_link(l).ok_or(LumpedStatus::InvalidArgument)?;
        *o = rows16(&p);
        Ok(())
    })
}

/// Writes the step's estimate quality and the loss flag: `*out_lost` is 1
/// when the tracker reports the tool lost, else 0.
#[no_mangle]
pub extern "C" fn lumped_tracker_is_lost(tracker: *const LumpedTracker, out_lost: *mut i32) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        *out(out_lost)? = i32::from(h.is_lost());
        Ok(())
    })
}

/// Forward kinematics of the tracker's robot, no correction: writes the pose
/// of `link` (k >= 0: frame k; `LUMPED_LINK_JAW_*`; `LUMPED_LINK_END_EFFECTOR`)
/// in the robot base for the `count` readings at `readings` (one per
/// reading, jaw last) to `out_pose[16]`. For rendering, simulation and checks.
#[no_mangle]
pub extern "C" fn lumped_tracker_forward_kinematics(
    tracker: *const LumpedTracker,
    link: i32,
    readings: *const f64,
    count: usize,
    out_pose: *mut f64,
) -> LumpedStatus {
    use lumped::Kinematics;
    guard(|| {
        let h = handle_ref(tracker)?;
        let q = slice(readings, count)?;
        let o = out(out_pose.cast::<[f64; 16]>())?;
        let robot = &h.scene().robot;
        if q.len() != robot.reading_count() {
            return Err(LumpedStatus::InvalidLength);
        }
        if q.iter().any(|x| !x.is_finite()) {
            return Err(LumpedStatus::NotFinite);
        }
        let q: heapless::Vec<Scalar, LUMPED_MAX_READINGS> = lumped::bounded::collect(q.iter().map(|&x| Scalar::of(x)));
        let p = if link == LUMPED_LINK_END_EFFECTOR {
            robot.end_effector_pose(0, &q)
        } else {
            robot.link_pose(0, convert::link(link)?, &q).ok_or(LumpedStatus::InvalidArgument)?
        };
        *o = rows16(&p);
        Ok(())
    })
}

/// Copies the robot's features: up to `point_capacity` point features to
/// `out_points` and up to `cylinder_capacity` cylinders to `out_cylinders`,
/// their numbers to `*out_point_count` and `*out_cylinder_count`.
/// `LUMPED_STATUS_BUFFER_TOO_SMALL` (counts written, nothing else) when a
/// capacity is less. Arrays may be NULL with capacity 0.
#[no_mangle]
pub extern "C" fn lumped_tracker_features(
    tracker: *const LumpedTracker,
    out_points: *mut LumpedPointFeature,
    point_capacity: usize,
    out_point_count: *mut usize,
    out_cylinders: *mut LumpedCylinderFeature,
    cylinder_capacity: usize,
    out_cylinder_count: *mut usize,
) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let m = &h.scene().model;
        let (np, nc) = (out(out_point_count)?, out(out_cylinder_count)?);
        *np = m.points.len();
        *nc = m.cylinders.len();
        if point_capacity < m.points.len() || cylinder_capacity < m.cylinders.len() {
            return Err(LumpedStatus::BufferTooSmall);
        }
        let code = lumped::Link::code;
        let v3 = |v: &lumped::nalgebra::Vector3<Scalar>| [v.x.to_f64(), v.y.to_f64(), v.z.to_f64()];
        for (o, p) in out_slice(out_points, m.points.len())?.iter_mut().zip(&m.points) {
            *o = LumpedPointFeature { link: code(p.link), position: v3(&p.position) };
        }
        for (o, c) in out_slice(out_cylinders, m.cylinders.len())?.iter_mut().zip(&m.cylinders) {
            *o = LumpedCylinderFeature { link: code(c.link), point: v3(&c.point), direction: v3(&c.direction), radius: c.radius.to_f64() };
        }
        Ok(())
    })
}

/// Draws fresh particles from the initial distribution (after the tool was
/// lost, say); the scene and settings stay.
#[no_mangle]
pub extern "C" fn lumped_tracker_reinitialize(tracker: *mut LumpedTracker) -> LumpedStatus {
    guard(|| {
        let h = handle(tracker)?;
        h.reinitialize();
        Ok(())
    })
}

/// The position controller (eq:position_controller_error, eq:position_controller):
/// from a camera-frame goal `goal[3]` and the end-effector position
/// `end_effector[3]` that forward kinematics of the raw readings gives in the
/// robot base, writes the next end-effector target in the base, at most
/// `max_step` m away, to `out_target[3]`, and the remaining distance to `*out_error`.
#[no_mangle]
pub extern "C" fn lumped_tracker_position_step(
    tracker: *const LumpedTracker,
    goal: *const f64,
    end_effector: *const f64,
    max_step: f64,
    out_target: *mut f64,
    out_error: *mut f64,
) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let g = input(goal.cast::<[f64; 3]>())?;
        let e = input(end_effector.cast::<[f64; 3]>())?;
        let ot = out(out_target.cast::<[f64; 3]>())?;
        let oe = out(out_error)?;
        let base = h.camera_from_virtual_base().ok_or(LumpedStatus::NoFrameYet)?;
        let p = |v: &[f64; 3]| Point3::new(Scalar::of(v[0]), Scalar::of(v[1]), Scalar::of(v[2]));
        let s = position_step(&base, &p(g), &p(e), Scalar::of(max_step)).map_err(|_| LumpedStatus::InvalidArgument)?;
        *ot = [s.target.x.to_f64(), s.target.y.to_f64(), s.target.z.to_f64()];
        *oe = s.error.to_f64();
        Ok(())
    })
}

/// The orientation controller: from a camera-frame goal rotation
/// `goal_rotation[9]` (row-major 3x3), writes the end-effector rotation to
/// command in the robot base, `(R^c_{b-} R_L)^-1 R^c_g`, to `out_rotation[9]`.
#[no_mangle]
pub extern "C" fn lumped_tracker_orientation_target(
    tracker: *const LumpedTracker,
    goal_rotation: *const f64,
    out_rotation: *mut f64,
) -> LumpedStatus {
    guard(|| {
        let h = handle_ref(tracker)?;
        let g = input(goal_rotation.cast::<[f64; 9]>())?;
        let o = out(out_rotation.cast::<[f64; 9]>())?;
        let base = h.camera_from_virtual_base().ok_or(LumpedStatus::NoFrameYet)?;
        let mut m = [[Scalar::of(0.0); 4]; 4];
        for (row, src) in m.iter_mut().zip(g.chunks_exact(3)) {
            for (x, v) in row.iter_mut().zip(src) {
                *x = Scalar::of(*v);
            }
        }
        m[3][3] = Scalar::of(1.0);
        let goal = lumped::se3::pose_from_rows(&m).map_err(|_| LumpedStatus::NotRigid)?;
        let q: UnitQuaternion<Scalar> = orientation_target(&base, &goal.rotation);
        let r: Rotation3<Scalar> = q.to_rotation_matrix();
        for (i, x) in o.iter_mut().enumerate() {
            *x = r[(i / 3, i % 3)].to_f64();
        }
        Ok(())
    })
}
