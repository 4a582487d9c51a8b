//! Handle lifetimes through the C ABI, small enough for Miri
//! (`cargo +nightly miri test -p lumped-ffi --test lifetimes`, run by the
//! test command): a heap tracker steps, frees once, and is refused after
//! (step, query, second free) without its memory being read; a tracker in
//! caller memory steps like a heap one and refuses to be freed; the caller
//! memory is checked for size and alignment. Miri reports any use after
//! free, uninitialised read or misaligned access on these paths.

use lumped_ffi::*;

const IDENTITY: [f64; 16] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
const CALIBRATION: [f64; 16] = [1.0, 0.0, 0.0, -0.045, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.2, 0.0, 0.0, 0.0, 1.0];

/// Two joints, three markers, one camera (the core crate's example scene),
/// four particles.
fn with_setup<R>(f: impl FnOnce(&LumpedSetup, &LumpedConfig) -> R) -> R {
    let rows = [
        LumpedDhRow { kind: 0, alpha: 0.0, a: 0.0, theta: 0.0, d: 0.0, offset: 0.0 },
        LumpedDhRow { kind: 0, alpha: std::f64::consts::FRAC_PI_2, a: 0.05, theta: 0.0, d: 0.0, offset: 0.0 },
    ];
    let points = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005]].map(|position| LumpedPointFeature { link: 2, position });
    let camera = LumpedCamera { width: 640.0, height: 480.0, fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0, camera_from_rig: IDENTITY };
    let setup = LumpedSetup {
        robot: LumpedRobot {
            rows: rows.as_ptr(),
            row_count: 2,
            symmetric_jaw: 0,
            end_effector: IDENTITY.as_ptr(),
            points: points.as_ptr(),
            point_count: 3,
            cylinders: std::ptr::null(),
            cylinder_count: 0,
            keypoints: std::ptr::null(),
            keypoint_count: 0,
        },
        cameras: &camera,
        camera_count: 1,
        n_b: 1,
        camera_from_base: CALIBRATION.as_ptr(),
        camera_arm: std::ptr::null(),
        camera_from_last_link: std::ptr::null(),
        camera_base_from_base: std::ptr::null(),
    };
    let mut config = std::mem::MaybeUninit::<LumpedConfig>::uninit();
    assert_eq!(lumped_config_default(0, config.as_mut_ptr()), LumpedStatus::Ok);
    // SAFETY: written by lumped_config_default.
    let mut config = unsafe { config.assume_init() };
    config.particles = 4;
    config.init_tries = 2;
    f(&setup, &config)
}

/// A frame: the markers where the true calibration (5 mm from the
/// tracker's) puts them, computed by hand for q = (0, 0): on the last link
/// the marker (x, y, z) sits at (0.05 + x, -z, y) in the base.
fn step(t: *mut LumpedTracker) -> LumpedStatus {
    let q = [0.0, 0.0];
    let mut uv = Vec::new();
    for [x, y, z] in [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005]] {
        let p = [0.05 + x - 0.05, -z, y + 0.2];
        uv.extend([320.0 + 500.0 * p[0] / p[2], 240.0 + 500.0 * p[1] / p[2]]);
    }
    let cam = LumpedCameraFrame {
        points: uv.as_ptr(),
        point_count: 3,
        edges: std::ptr::null(),
        edge_count: 0,
        keypoints: std::ptr::null(),
        keypoint_count: 0,
    };
    let frame = LumpedFrame {
        joints: q.as_ptr(),
        joint_count: 2,
        camera_joints: std::ptr::null(),
        camera_joint_count: 0,
        cameras: &cam,
        camera_count: 1,
        has_time: 0,
        time: 0.0,
    };
    lumped_tracker_step(t, &frame, std::ptr::null_mut())
}

fn lumped(t: *mut LumpedTracker) -> Result<[f64; 6], LumpedStatus> {
    let mut out = [0.0; 6];
    match lumped_tracker_lumped_error(t, out.as_mut_ptr()) {
        LumpedStatus::Ok => Ok(out),
        s => Err(s),
    }
}

#[test]
fn heap_tracker_is_refused_after_free() {
    with_setup(|setup, config| {
        let mut t = std::ptr::null_mut();
        assert_eq!(lumped_tracker_new(setup, config, &mut t), LumpedStatus::Ok);
        assert_eq!(step(t), LumpedStatus::Ok);
        assert!(lumped(t).unwrap().iter().all(|x| x.is_finite()));
        assert_eq!(lumped_tracker_free(t), LumpedStatus::Ok);
        assert_eq!(step(t), LumpedStatus::InvalidHandle);
        assert_eq!(lumped(t), Err(LumpedStatus::InvalidHandle));
        assert_eq!(lumped_tracker_free(t), LumpedStatus::InvalidHandle);
        assert_eq!(lumped_tracker_free(std::ptr::null_mut()), LumpedStatus::Ok);
    });
}

#[test]
fn caller_memory_tracker_steps_like_a_heap_one_and_is_not_freed() {
    with_setup(|setup, config| {
        let (size, align) = (lumped_tracker_size(), lumped_tracker_align());
        let layout = std::alloc::Layout::from_size_align(size + align, align).unwrap();
        // SAFETY: a non-zero size; freed below with the same layout.
        let mem = unsafe { std::alloc::alloc(layout) };
        assert!(!mem.is_null());
        let mut t = std::ptr::null_mut();
        assert_eq!(lumped_tracker_init(mem.cast(), size - 1, setup, config, &mut t), LumpedStatus::BufferTooSmall);
        // SAFETY: one byte into the allocation, still `size` bytes before its end.
        let odd = unsafe { mem.add(1) };
        assert_eq!(lumped_tracker_init(odd.cast(), size, setup, config, &mut t), LumpedStatus::Misaligned);
        assert!(t.is_null());
        assert_eq!(lumped_tracker_init(mem.cast(), size, setup, config, &mut t), LumpedStatus::Ok);
        let mut h = std::ptr::null_mut();
        assert_eq!(lumped_tracker_new(setup, config, &mut h), LumpedStatus::Ok);
        for _ in 0..2 {
            assert_eq!(step(t), LumpedStatus::Ok);
            assert_eq!(step(h), LumpedStatus::Ok);
            assert_eq!(lumped(t).unwrap().map(f64::to_bits), lumped(h).unwrap().map(f64::to_bits));
        }
        assert_eq!(lumped_tracker_free(t), LumpedStatus::CallerMemory);
        assert_eq!(step(t), LumpedStatus::Ok);
        assert_eq!(lumped_tracker_free(h), LumpedStatus::Ok);
        // SAFETY: allocated above with this layout; the tracker in it is not used again.
        unsafe { std::alloc::dealloc(mem, layout) };
    });
}

#[test]
fn corrector_in_caller_memory_outlives_the_tracker_and_serves_another_thread() {
    // A corrector copies what it needs: it gives the same pose after its
    // tracker is freed, from another thread, and refuses memory that holds
    // no corrector (zeroed) without a reference to it being made.
    with_setup(|setup, config| {
        let (size, align) = (lumped_corrector_size(), lumped_corrector_align());
        let layout = std::alloc::Layout::from_size_align(size, align).unwrap();
        // SAFETY: a non-zero size; freed below with the same layout.
        let mem = unsafe { std::alloc::alloc_zeroed(layout) };
        assert!(!mem.is_null());
        let mut t = std::ptr::null_mut();
        assert_eq!(lumped_tracker_new(setup, config, &mut t), LumpedStatus::Ok);
        assert_eq!(step(t), LumpedStatus::Ok);
        let mut c = std::mem::MaybeUninit::<LumpedCorrection>::uninit();
        assert_eq!(lumped_tracker_correction(t, c.as_mut_ptr()), LumpedStatus::Ok);
        // SAFETY: written by lumped_tracker_correction.
        let c = unsafe { c.assume_init() };
        assert_eq!((c.started, c.error_count, c.camera_count), (1, 0, 0));
        let q = [0.0, 0.0];
        let pose = |k: *const LumpedCorrector| {
            let mut p = [0.0; 16];
            match lumped_corrector_camera_from_end_effector(k, &c, q.as_ptr(), 2, std::ptr::null(), 0, p.as_mut_ptr()) {
                LumpedStatus::Ok => Ok(p),
                s => Err(s),
            }
        };
        assert_eq!(pose(mem.cast()), Err(LumpedStatus::InvalidHandle));
        let mut k = std::ptr::null_mut();
        assert_eq!(lumped_corrector_init(t, mem.cast(), size - 1, &mut k), LumpedStatus::BufferTooSmall);
        assert_eq!(lumped_corrector_init(t, mem.cast(), size, &mut k), LumpedStatus::Ok);
        let mut own = [0.0; 16];
        assert_eq!(lumped_tracker_camera_from_end_effector(t, own.as_mut_ptr()), LumpedStatus::Ok);
        assert_eq!(pose(k).unwrap(), own);
        assert_eq!(lumped_tracker_free(t), LumpedStatus::Ok);
        /// The corrector's pointer, handed to another thread (a corrector
        /// never changes, so sharing it is what the C ABI promises).
        struct Shared(*const LumpedCorrector);
        // SAFETY: see above; the memory outlives the thread (joined below).
        unsafe impl Send for Shared {}
        let shared = Shared(k);
        let other = std::thread::spawn(move || {
            let shared = shared;
            let mut p = [0.0; 16];
            let s = lumped_corrector_camera_from_end_effector(shared.0, &c, q.as_ptr(), 2, std::ptr::null(), 0, p.as_mut_ptr());
            (s, p)
        })
        .join()
        .unwrap();
        assert_eq!(other, (LumpedStatus::Ok, own));
        // SAFETY: allocated above with this layout; the corrector in it is not used again.
        unsafe { std::alloc::dealloc(mem, layout) };
    });
}
