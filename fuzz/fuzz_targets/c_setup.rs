//! The C ABI's constructors with arbitrary structs (robot rows, features,
//! cameras, calibration, a configuration with arbitrary bytes in it), on
//! the heap and in caller memory: every call returns a status, never
//! panics or reads outside the arrays it was given (AddressSanitizer); a
//! tracker it makes steps a frame with nothing seen to finite results, and
//! frees once.
#![no_main]

use libfuzzer_sys::arbitrary::{self, Arbitrary};
use libfuzzer_sys::fuzz_target;
use lumped_ffi::*;

const IDENTITY: [f64; 16] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];

/// A pose: the identity moved by a translation (usually rigid), or raw values.
#[derive(Debug, Arbitrary)]
enum Pose {
    Moved([f64; 3]),
    Raw([f64; 16]),
}

impl Pose {
    fn rows(&self) -> [f64; 16] {
        match self {
            Pose::Moved(t) => {
                let mut m = IDENTITY;
                (m[3], m[7], m[11]) = (t[0], t[1], t[2]);
                m
            }
            Pose::Raw(m) => *m,
        }
    }
}

#[derive(Debug, Arbitrary)]
struct Input {
    rows: Vec<(i32, [f64; 5])>,
    jaw: i32,
    end_effector: Pose,
    points: Vec<(i32, [f64; 3])>,
    cylinders: Vec<(i32, [f64; 3], [f64; 3], f64)>,
    keypoints: Vec<(u32, i32, [f64; 3])>,
    cameras: Vec<([f64; 6], Pose)>,
    n_b: u8,
    camera_from_base: Pose,
    mode: i32,
    /// Byte patches into the default configuration: (offset, value).
    config_patches: Vec<(u16, u8)>,
    in_caller_memory: bool,
}

fuzz_target!(|input: Input| {
    let rows: Vec<LumpedDhRow> =
        input.rows.iter().take(12).map(|&(kind, [alpha, a, theta, d, offset])| LumpedDhRow { kind, alpha, a, theta, d, offset }).collect();
    let ee = input.end_effector.rows();
    let points: Vec<LumpedPointFeature> = input.points.iter().map(|&(link, position)| LumpedPointFeature { link, position }).collect();
    let cylinders: Vec<LumpedCylinderFeature> =
        input.cylinders.iter().map(|&(link, point, direction, radius)| LumpedCylinderFeature { link, point, direction, radius }).collect();
    let keypoints: Vec<LumpedKeypointFeature> =
        input.keypoints.iter().map(|&(id, link, position)| LumpedKeypointFeature { id, link, position }).collect();
    let cameras: Vec<LumpedCamera> = input
        .cameras
        .iter()
        .map(|(k, p)| LumpedCamera { width: k[0], height: k[1], fx: k[2], fy: k[3], cx: k[4], cy: k[5], camera_from_rig: p.rows() })
        .collect();
    let calibration = input.camera_from_base.rows();
    let setup = LumpedSetup {
        robot: LumpedRobot {
            rows: rows.as_ptr(),
            row_count: rows.len(),
            symmetric_jaw: input.jaw,
            end_effector: ee.as_ptr(),
            points: points.as_ptr(),
            point_count: points.len(),
            cylinders: cylinders.as_ptr(),
            cylinder_count: cylinders.len(),
            keypoints: keypoints.as_ptr(),
            keypoint_count: keypoints.len(),
        },
        cameras: cameras.as_ptr(),
        camera_count: cameras.len(),
        n_b: usize::from(input.n_b),
        camera_from_base: calibration.as_ptr(),
        camera_arm: std::ptr::null(),
        camera_from_last_link: std::ptr::null(),
        camera_base_from_base: std::ptr::null(),
    };
    let mut config = std::mem::MaybeUninit::<LumpedConfig>::zeroed();
    if lumped_config_default(input.mode, config.as_mut_ptr()) != LumpedStatus::Ok {
        return;
    }
    // SAFETY: written by lumped_config_default.
    let mut config = unsafe { config.assume_init() };
    {
        // Every field is an integer or a double, so any bytes are a value.
        let n = std::mem::size_of::<LumpedConfig>();
        // SAFETY: `config` is a plain repr(C) value of `n` bytes, borrowed mutably.
        let bytes = unsafe { std::slice::from_raw_parts_mut((&mut config as *mut LumpedConfig).cast::<u8>(), n) };
        for &(at, v) in input.config_patches.iter().take(16) {
            bytes[usize::from(at) % n] = v;
        }
    }
    // Bounded work per input: the step's own bounds allow far more.
    config.particles = config.particles.clamp(1, 32);
    config.init_tries = config.init_tries.min(2);
    config.max_stages = config.max_stages.min(2);
    config.noise_search = config.noise_search.min(4);

    let mut t: *mut LumpedTracker = std::ptr::null_mut();
    let mut memory: Vec<u64> = Vec::new();
    let s = if input.in_caller_memory {
        memory = vec![0u64; lumped_tracker_size() / 8 + 1];
        lumped_tracker_init(memory.as_mut_ptr().cast(), memory.len() * 8, &setup, &config, &mut t)
    } else {
        lumped_tracker_new(&setup, &config, &mut t)
    };
    if s != LumpedStatus::Ok {
        assert!(t.is_null(), "{s:?} with a tracker written");
        return;
    }
    let q = vec![0.0; rows.len() + usize::from(input.jaw == 1)];
    let frame = LumpedFrame {
        joints: q.as_ptr(),
        joint_count: q.len(),
        camera_joints: std::ptr::null(),
        camera_joint_count: 0,
        cameras: std::ptr::null(),
        camera_count: 0,
        has_time: 0,
        time: 0.0,
    };
    if lumped_tracker_step(t, &frame, std::ptr::null_mut()) == LumpedStatus::Ok {
        let mut lumped = [0.0; 6];
        assert_eq!(lumped_tracker_lumped_error(t, lumped.as_mut_ptr()), LumpedStatus::Ok);
        assert!(lumped.iter().all(|x| x.is_finite()), "{lumped:?}");
    }
    let freed = lumped_tracker_free(t);
    if input.in_caller_memory {
        // The memory is the caller's: freeing it is refused.
        assert_ne!(freed, LumpedStatus::Ok);
    } else {
        assert_eq!(freed, LumpedStatus::Ok);
        assert_eq!(lumped_tracker_free(t), LumpedStatus::InvalidHandle);
    }
    drop(memory);
});
