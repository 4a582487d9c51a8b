//! Calls through the C ABI in any order with any frame contents (NaN,
//! infinities, huge counts with short arrays are not made: C owns its
//! arrays, so counts here always match them): no call panics or touches
//! freed memory (the fuzz build runs under AddressSanitizer), a handle
//! stays refused after it is freed, a step that returns OK leaves finite
//! results, and a refused step leaves them as they were. A corrector made
//! at the start serves pose calls with any readings and any (possibly
//! tampered) correction, before and after its tracker is freed: a pose
//! returned OK is finite, a refused one writes nothing.
#![no_main]

use libfuzzer_sys::arbitrary::{self, Arbitrary};
use libfuzzer_sys::fuzz_target;
use lumped_ffi::*;
use std::sync::OnceLock;

const SAMPLE: &str = include_str!("../../data/sequences/psm_stationary_seed1.jsonl");

#[derive(Debug, Arbitrary)]
struct Camera {
    points: Vec<[f64; 2]>,
    edges: Vec<[f64; 2]>,
    keypoints: Vec<(u32, f64, f64, f64)>,
}

#[derive(Debug, Arbitrary)]
enum Op {
    /// A frame near the sample's first readings, perturbed, or raw values.
    Step { offsets: Vec<f64>, raw: bool, cameras: Vec<Camera>, time: Option<f64>, camera_joints: Vec<f64> },
    Reinitialize,
    Query,
    Free,
    /// The tracker's correction now (if live), tampered with or not, applied
    /// to readings near the sample's or raw ones.
    Pose { offsets: Vec<f64>, raw: bool, camera_joints: Vec<f64>, link: Option<i32>, tamper: Option<(u32, u32, usize, f64)> },
}

fn first_readings() -> &'static Vec<f64> {
    static Q: OnceLock<Vec<f64>> = OnceLock::new();
    Q.get_or_init(|| {
        let seq = lumped_formats::format::Sequence::parse(SAMPLE).expect("sample");
        seq.frames[0].joints.clone()
    })
}

fn results(t: *mut LumpedTracker) -> Option<[f64; 22]> {
    let mut out = [0.0; 22];
    let mut lumped = [0.0; 6];
    let mut pose = [0.0; 16];
    if lumped_tracker_lumped_error(t, lumped.as_mut_ptr()) != LumpedStatus::Ok {
        return None;
    }
    let s = lumped_tracker_camera_from_end_effector(t, pose.as_mut_ptr());
    out[..6].copy_from_slice(&lumped);
    if s == LumpedStatus::Ok {
        out[6..].copy_from_slice(&pose);
    }
    Some(out)
}

fuzz_target!(|ops: Vec<Op>| {
    let header = SAMPLE.lines().next().unwrap_or_default();
    let mut t: *mut LumpedTracker = std::ptr::null_mut();
    let s = lumped_tracker_new_from_json(header.as_ptr().cast(), header.len(), 1, 32, 7, &mut t);
    assert_eq!(s, LumpedStatus::Ok);
    let mut freed = false;
    let (size, align) = (lumped_corrector_size(), lumped_corrector_align());
    let layout = std::alloc::Layout::from_size_align(size, align).expect("corrector layout");
    // SAFETY: a non-zero size; freed at the end with the same layout.
    let mem = unsafe { std::alloc::alloc(layout) };
    assert!(!mem.is_null());
    let mut k: *mut LumpedCorrector = std::ptr::null_mut();
    assert_eq!(lumped_corrector_init(t, mem.cast(), size, &mut k), LumpedStatus::Ok);
    let mut correction = std::mem::MaybeUninit::<LumpedCorrection>::uninit();
    assert_eq!(lumped_tracker_correction(t, correction.as_mut_ptr()), LumpedStatus::Ok);
    // SAFETY: written by lumped_tracker_correction.
    let mut correction = unsafe { correction.assume_init() };
    for op in ops.into_iter().take(12) {
        match op {
            Op::Step { offsets, raw, cameras, time, camera_joints } => {
                let q: Vec<f64> = if raw {
                    offsets
                } else {
                    first_readings().iter().zip(offsets.iter().chain(std::iter::repeat(&0.0))).map(|(q, d)| q + d.clamp(-0.05, 0.05)).collect()
                };
                let kps: Vec<Vec<LumpedKeypointDetection>> = cameras
                    .iter()
                    .map(|c| c.keypoints.iter().map(|&(id, u, v, confidence)| LumpedKeypointDetection { id, u, v, confidence }).collect())
                    .collect();
                let flat: Vec<(Vec<f64>, Vec<f64>)> =
                    cameras.iter().map(|c| (c.points.concat(), c.edges.concat())).collect();
                let cams: Vec<LumpedCameraFrame> = cameras
                    .iter()
                    .zip(&flat)
                    .zip(&kps)
                    .map(|((c, (p, e)), k)| LumpedCameraFrame {
                        points: p.as_ptr(),
                        point_count: c.points.len(),
                        edges: e.as_ptr(),
                        edge_count: c.edges.len(),
                        keypoints: k.as_ptr(),
                        keypoint_count: k.len(),
                    })
                    .collect();
                let frame = LumpedFrame {
                    joints: q.as_ptr(),
                    joint_count: q.len(),
                    camera_joints: camera_joints.as_ptr(),
                    camera_joint_count: camera_joints.len(),
                    cameras: cams.as_ptr(),
                    camera_count: cams.len(),
                    has_time: u32::from(time.is_some()),
                    time: time.unwrap_or(0.0),
                };
                let before = results(t);
                let s = lumped_tracker_step(t, &frame, std::ptr::null_mut());
                if freed {
                    assert_eq!(s, LumpedStatus::InvalidHandle);
                } else if s == LumpedStatus::Ok {
                    let r = results(t).expect("results after a step");
                    assert!(r.iter().all(|x| x.is_finite()), "{r:?}");
                } else {
                    let after = results(t);
                    assert_eq!(before.map(|r| r.map(f64::to_bits)), after.map(|r| r.map(f64::to_bits)), "status {s:?}");
                }
            }
            Op::Reinitialize => {
                let s = lumped_tracker_reinitialize(t);
                assert_eq!(s == LumpedStatus::Ok, !freed, "{s:?}");
            }
            Op::Query => {
                let r = results(t);
                assert_eq!(r.is_some(), !freed);
            }
            Op::Free => {
                let s = lumped_tracker_free(t);
                assert_eq!(s == LumpedStatus::Ok, !freed, "{s:?}");
                freed = true;
            }
            Op::Pose { offsets, raw, camera_joints, link, tamper } => {
                let mut c = correction;
                let s = lumped_tracker_correction(t, &mut c);
                assert_eq!(s == LumpedStatus::Ok, !freed, "{s:?}");
                if s == LumpedStatus::Ok {
                    correction = c;
                }
                if let Some((errors, cameras, at, value)) = tamper {
                    c.error_count = errors;
                    c.camera_count = cameras;
                    let mut all = c.lumped.iter_mut().chain(c.errors.iter_mut()).chain(c.camera_joints.iter_mut());
                    if let Some(x) = all.nth(at % (6 + LUMPED_MAX_STATE + LUMPED_MAX_READINGS)) {
                        *x = value;
                    }
                }
                let q: Vec<f64> = if raw { offsets } else { first_readings().iter().zip(offsets.iter().chain(std::iter::repeat(&0.0))).map(|(a, b)| a + b).collect() };
                let mut pose = [7.0; 16];
                let s = match link {
                    None => lumped_corrector_camera_from_end_effector(k, &c, q.as_ptr(), q.len(), camera_joints.as_ptr(), camera_joints.len(), pose.as_mut_ptr()),
                    Some(l) => lumped_corrector_camera_from_link(k, &c, q.as_ptr(), q.len(), camera_joints.as_ptr(), camera_joints.len(), l, pose.as_mut_ptr()),
                };
                if s == LumpedStatus::Ok {
                    assert!(pose.iter().all(|x| x.is_finite()), "{pose:?}");
                } else {
                    assert!(pose.iter().all(|&x| x == 7.0), "{s:?} wrote {pose:?}");
                }
            }
        }
    }
    if !freed {
        assert_eq!(lumped_tracker_free(t), LumpedStatus::Ok);
    }
    // SAFETY: allocated above with this layout; the corrector is not used again.
    unsafe { std::alloc::dealloc(mem, layout) };
});
