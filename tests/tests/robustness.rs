//! Determinism, precision and bad input: the filter's guarantees beyond accuracy.

use lumped::filter::{CameraObservations, Frame, KeypointDetection, StepError};
use lumped::{DhChain, Mode, OwnedFrame, Real, Tracker};
use lumped_tests::{converged_error, replay_poses, sequence, CONVERGED};
use lumped_tools::format::{FrameDesc, Sequence};
use lumped_tools::replay::{replay, Options};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

type Small<T> = Tracker<T, DhChain<T>, 64, 16>;

fn tracker<T: Real>(seq: &Sequence, mode: Mode, seed: u64) -> (Box<Small<T>>, Xoshiro256PlusPlus) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let t = Small::<T>::new(seq.scene().unwrap(), seq.config(mode).unwrap(), &mut rng).unwrap();
    (Box::new(t), rng)
}

/// Frame `f` of `seq` as owned input in `T`.
fn owned<T: Real>(seq: &Sequence, f: &FrameDesc) -> OwnedFrame<T> {
    f.owned(seq.header.cameras.len()).unwrap()
}

#[test]
fn the_same_seed_gives_bit_identical_estimates() {
    let seq = sequence("psm_eye_in_hand_seed1");
    for mode in [Mode::Lumped, Mode::AllUnknowns] {
        let opts = Options { mode, particles: Some(300), seed: 42, single_precision: false, threads: 1 };
        let a = replay(&seq, opts).unwrap();
        let b = replay(&seq, opts).unwrap();
        for (x, y) in a.estimates.iter().zip(&b.estimates) {
            let bits = |e: &lumped_tools::format::EstimateLine| {
                let mut v: Vec<u64> = e.lumped.iter().chain(e.joint_errors.iter()).map(|x| x.to_bits()).collect();
                v.extend(e.camera_from_end_effector.iter().flatten().map(|x| x.to_bits()));
                v.push(e.effective_particles.to_bits());
                v
            };
            assert_eq!(bits(x), bits(y));
        }
        let c = replay(&seq, Options { seed: 43, ..opts }).unwrap();
        assert_ne!(a.estimates[50].lumped, c.estimates[50].lumped, "another seed, another run");
    }
}

#[test]
fn f32_and_f64_agree() {
    let seq = sequence("psm_stationary_seed1");
    // The same hypothesis scores the same in both precisions.
    let (t64, _) = tracker::<f64>(&seq, Mode::LumpedJoints, 1);
    let (t32, _) = tracker::<f32>(&seq, Mode::LumpedJoints, 1);
    for f in seq.frames.iter().step_by(10) {
        let tr = f.truth.as_ref().unwrap();
        let q = tr.joints.as_ref().unwrap();
        let lumped = tr.lumped.unwrap();
        let e: Vec<f64> = (4..7).map(|j| q[j] - f.joints[j]).collect();
        let d64 = owned::<f64>(&seq, f);
        let d32 = owned::<f32>(&seq, f);
        let (o64, o32) = (d64.observations(), d32.observations());
        let fr64 = Frame { joints: &d64.joints, camera_joints: &d64.camera_joints, cameras: &o64, time: d64.time };
        let fr32 = Frame { joints: &d32.joints, camera_joints: &d32.camera_joints, cameras: &o32, time: d32.time };
        let a = t64.log_likelihood_of(&fr64, &lumped, &e).unwrap();
        let b = t32.log_likelihood_of(&fr32, &lumped.map(|x| x as f32), &e.iter().map(|&x| x as f32).collect::<Vec<_>>()).unwrap();
        assert!((a - b as f64).abs() < 2e-3 * (1.0 + a.abs()), "{a} vs {b}");
    }
    // Whole runs in f32 converge like f64 runs and to the same poses.
    let run = |single| replay(&seq, Options { mode: Mode::Lumped, particles: None, seed: 3, single_precision: single, threads: 1 }).unwrap();
    let (r64, r32) = (run(false), run(true));
    let (p64, p32) = (replay_poses(&r64), replay_poses(&r32));
    let (t, r) = converged_error(&seq, &p32, CONVERGED);
    assert!(t < 1e-3 && r < 1.5f64.to_radians(), "f32: {t} m {r} rad");
    let (mut dt, mut dr) = (Vec::new(), Vec::new());
    for i in CONVERGED {
        let (a, b) = lumped_tests::pose_error(&p64[i], &p32[i]);
        dt.push(a);
        dr.push(b);
    }
    let (dt, dr) = (lumped_tests::median(dt), lumped_tests::median(dr));
    assert!(dt < 0.5e-3 && dr < 1f64.to_radians(), "f32 vs f64: {dt} m {dr} rad");
}

#[test]
fn a_million_f32_steps_stay_finite() {
    let seq = sequence("psm_stationary_seed1");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut c = seq.config::<f32>(Mode::LumpedJoints).unwrap();
    c.max_stages = 1;
    let mut t = Tracker::<f32, DhChain<f32>, 2, 16>::new(seq.scene().unwrap(), c, &mut rng).unwrap();
    let frames: Vec<OwnedFrame<f32>> = seq.frames.iter().take(20).map(|f| owned(&seq, f)).collect();
    for i in 0..1_000_000usize {
        let d = &frames[i % frames.len()];
        let obs = d.observations();
        // Every third frame sees nothing: prediction only, the walk keeps going.
        let cams = if i % 3 == 0 { &obs[..0] } else { &obs[..] };
        // Times at 30 frames/s on, while the frames cycle.
        let time = Some(i as f64 / 30.0);
        let diag = t.step(&Frame { joints: &d.joints, camera_joints: &d.camera_joints, cameras: cams, time }, &mut rng).unwrap();
        assert!(diag.effective_particles.is_finite() && diag.log_likelihood.is_finite(), "step {i}");
        if i % 100_000 == 0 || i == 999_999 {
            let e = t.estimate();
            assert!(e.lumped.iter().chain(e.joint_errors()).all(|x| x.is_finite()), "step {i}: {e:?}");
            let p = t.camera_from_end_effector().unwrap();
            assert!(p.translation.vector.iter().all(|x| x.is_finite()));
        }
    }
}

#[test]
fn bad_frames_are_refused_and_leave_the_tracker_untouched() {
    let seq = sequence("psm_stationary_seed1");
    let (mut t, mut rng) = tracker::<f64>(&seq, Mode::LumpedJoints, 9);
    let good = owned::<f64>(&seq, &seq.frames[0]);
    let obs = good.observations();
    t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &obs, time: good.time }, &mut rng).unwrap();
    let before = t.clone();
    let check = |t: &Small<f64>, r: Result<_, StepError>, want: StepError| {
        assert_eq!(r.map(|_| ()), Err(want));
        assert!(*t == *before, "{want:?} changed the tracker");
    };
    let mut nan = good.joints.clone();
    nan[3] = f64::NAN;
    let r = t.step(&Frame { joints: &nan, camera_joints: &[], cameras: &obs, time: None }, &mut rng);
    check(&t, r, StepError::NotFinite);
    let r = t.step(&Frame { joints: &good.joints[..6], camera_joints: &[], cameras: &obs, time: good.time }, &mut rng);
    check(&t, r, StepError::WrongReadingCount);
    let r = t.step(&Frame { joints: &good.joints, camera_joints: &[0.0], cameras: &obs, time: good.time }, &mut rng);
    check(&t, r, StepError::WrongCameraReadingCount);
    let many = vec![[100.0, 100.0]; 33];
    let crowd = [CameraObservations { points: &many, ..Default::default() }];
    let r = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &crowd, time: good.time }, &mut rng);
    check(&t, r, StepError::TooManyDetections);
    let inf = [[f64::INFINITY, 3.0]];
    let bad_edge = [CameraObservations { edges: &inf, ..Default::default() }];
    let r = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &bad_edge, time: good.time }, &mut rng);
    check(&t, r, StepError::NotFinite);
    let kp = [KeypointDetection { id: 0, uv: [10.0, 10.0], confidence: 1.5 }];
    let bad_kp = [CameraObservations { keypoints: &kp, ..Default::default() }];
    let r = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &bad_kp, time: good.time }, &mut rng);
    check(&t, r, StepError::InvalidConfidence);
    let three = [obs[0], obs[1], obs[0]];
    let r = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &three, time: good.time }, &mut rng);
    check(&t, r, StepError::TooManyCameras);
    // Times: not after the last accepted frame's, or not finite.
    let t0 = good.time.unwrap();
    for bad in [t0, t0 - 1.0, f64::NAN, f64::INFINITY, -f64::INFINITY] {
        let r = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &obs, time: Some(bad) }, &mut rng);
        check(&t, r, StepError::TimeNotIncreasing);
    }

    // An empty frame is not an error: it predicts and carries on.
    let period = t.config().frame_period;
    let d = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &[], time: Some(t0 + period) }, &mut rng).unwrap();
    assert!(!d.updated && d.stages == 0);
    // Detections outside the image are skipped and counted, the rest used.
    let mut pts = good.cameras[0].points.to_vec();
    pts.push([-5.0, 10.0]);
    pts.push([10.0, 900.0]);
    let mixed = [CameraObservations { points: &pts, edges: &good.cameras[0].edges, keypoints: &[] }];
    let d = t.step(&Frame { joints: &good.joints, camera_joints: &[], cameras: &mixed, time: Some(t0 + 2.0 * period) }, &mut rng).unwrap();
    assert_eq!(d.skipped_detections, 2);
    assert!(d.updated && d.points_associated > 0);
}

#[test]
fn tracking_survives_bad_frames_in_a_sequence() {
    // Every seventh frame is corrupted (NaN reading, or 40 detections in a
    // camera); the replay refuses exactly those and still converges.
    let mut seq = sequence("psm_stationary_seed1");
    for (i, f) in seq.frames.iter_mut().enumerate() {
        if i % 7 == 3 {
            if i % 2 == 0 {
                f.joints[1] = f64::NAN;
            } else {
                f.points[0] = vec![[200.0, 200.0]; 40];
            }
        }
    }
    let r = replay(&seq, Options { mode: Mode::LumpedJoints, ..Default::default() }).unwrap();
    let refused: Vec<usize> = r.refused.iter().map(|(i, _)| *i).collect();
    let want: Vec<usize> = (0..seq.frames.len()).filter(|i| i % 7 == 3).collect();
    assert_eq!(refused, want);
    let (t, rot) = converged_error(&seq, &replay_poses(&r), CONVERGED);
    assert!(t < 1e-3 && rot < 1.5f64.to_radians(), "{t} m {rot} rad");
}

#[test]
fn a_lost_tool_is_reported_and_reinitialisation_recovers() {
    let seq = sequence("psm_stationary_seed1");
    let (mut t, mut rng) = tracker::<f64>(&seq, Mode::Lumped, 4);
    let lost_after = t.config().lost_after as usize;
    // Detections far from where the tool can be (a corner of the image).
    let decoys = [[2.0, 2.0], [5.0, 3.0], [3.0, 7.0]];
    let far = [CameraObservations { points: &decoys, ..Default::default() }];
    let joints = &seq.frames[0].joints;
    let mut lost_at = None;
    for i in 0..lost_after + 5 {
        let d = t.step(&Frame { joints, camera_joints: &[], cameras: &far, time: None }, &mut rng).unwrap();
        assert_eq!(d.points_associated, 0);
        if d.lost && lost_at.is_none() {
            lost_at = Some(i + 1);
        }
    }
    assert_eq!(lost_at, Some(lost_after));
    assert!(t.is_lost());
    t.reinitialize(&mut rng);
    assert!(!t.is_lost());
    // Real frames afterwards track again.
    for f in seq.frames.iter().take(30) {
        let d = owned::<f64>(&seq, f);
        let o = d.observations();
        let diag = t.step(&Frame { joints: &d.joints, camera_joints: &[], cameras: &o, time: d.time }, &mut rng).unwrap();
        assert!(!diag.lost);
    }
}

#[test]
fn non_rigid_calibration_is_rejected_with_its_field() {
    let path = lumped_tests::data_dir().join("sequences/psm_stationary_seed1.jsonl");
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut h: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    h["camera_from_base"][0][0] = serde_json::json!(1.5);
    lines[0] = h.to_string();
    let seq = Sequence::parse(&lines.join("\n")).unwrap();
    let e = seq.scene::<f64>().unwrap_err();
    assert_eq!(e.line, 1);
    assert_eq!(e.field, "camera_from_base");
    assert!(e.message.contains("rigid"), "{e}");
}

/// `Tracker::init_in` writes every field: built over memory full of a
/// byte pattern it equals a tracker built by value (`PartialEq` compares
/// all of it, scratch included), and tracks the same bits; a refused set-up
/// leaves the memory untouched.
#[test]
#[allow(unsafe_code)]
fn a_tracker_built_in_place_over_garbage_equals_one_built_by_value() {
    use std::mem::MaybeUninit;
    let seq = sequence("psm_stationary_seed1");
    let (mut by_value, mut rng_a) = tracker::<f64>(&seq, Mode::LumpedJoints, 5);
    let mut slot: Box<MaybeUninit<Small<f64>>> = Box::new_uninit();
    // SAFETY: writes bytes into the slot's own allocation; no value is read.
    unsafe { std::ptr::write_bytes(slot.as_mut_ptr().cast::<u8>(), 0xA5, std::mem::size_of::<Small<f64>>()) };
    let bytes = |s: &MaybeUninit<Small<f64>>| -> Vec<u8> {
        // SAFETY: every byte was written just above.
        unsafe { std::slice::from_raw_parts(s.as_ptr().cast::<u8>(), 64).to_vec() }
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let refused = Small::<f64>::init_in(&mut slot, seq.scene().unwrap(), seq.config(Mode::LumpedJoints).unwrap(), 0, &mut rng);
    assert!(refused.is_err());
    assert!(bytes(&slot).iter().all(|&b| b == 0xA5), "a refused set-up wrote to the slot");

    let mut rng_b = Xoshiro256PlusPlus::seed_from_u64(5);
    let in_place =
        Small::<f64>::init_in(&mut slot, seq.scene().unwrap(), seq.config(Mode::LumpedJoints).unwrap(), 64, &mut rng_b).unwrap();
    assert!(*in_place == *by_value, "a field was left as the pattern");
    for f in seq.frames.iter().take(20) {
        let input = owned::<f64>(&seq, f);
        let obs = input.observations();
        let frame = Frame { joints: &input.joints, camera_joints: &input.camera_joints, cameras: &obs, time: input.time };
        by_value.step(&frame, &mut rng_a).unwrap();
        in_place.step(&frame, &mut rng_b).unwrap();
        assert_eq!(in_place.estimate().lumped.map(f64::to_bits), by_value.estimate().lumped.map(f64::to_bits));
    }
}

/// One implausible reading (issue 15's cases: the insertion in the wrong
/// unit, 0.2 m too far, 1e308; a revolute reading 3 rad off) does not ruin
/// the run: the frame's readings are set aside (`outlier_readings`), and the
/// run goes on exactly as if that frame had come without detections at the
/// last accepted readings: every later estimate is the same, bit for bit,
/// so nothing of the glitch reaches the particles. (How far a frame without
/// detections moves the estimate from a run that weighed it is seed noise:
/// on this scene 0.5-2x for a single seed, so it is not compared here.)
#[test]
fn a_single_glitched_reading_is_set_aside() {
    let seq = sequence("psm_stationary_seed1");
    let truth = lumped_tools::evaluate::truth_poses(&seq).unwrap();
    let at = 100;
    type Glitch = (&'static str, usize, fn(f64) -> f64);
    let glitches: [Glitch; 4] = [
        ("insertion in mm", 2, |q| q * 1000.0),
        ("insertion +0.2 m", 2, |q| q + 0.2),
        ("insertion 1e308", 2, |_| 1e308),
        ("roll 3 rad off", 3, |q| q + 3.0),
    ];
    let mut short = seq.clone();
    short.frames.truncate(at + 11);
    for mode in [Mode::Lumped, Mode::LumpedJoints, Mode::AllUnknowns] {
        let opts = Options { mode, particles: Some(500), seed: 3, single_precision: false, threads: 1 };
        let mut blind = short.clone();
        blind.frames[at].joints = short.frames[at - 1].joints.clone();
        let f = &mut blind.frames[at];
        f.points.iter_mut().chain(f.edges.iter_mut()).for_each(Vec::clear);
        f.keypoints.iter_mut().for_each(Vec::clear);
        let held = replay_poses(&replay(&blind, opts).unwrap());
        let (held_mm, _) = lumped_tools::evaluate::converged_error(&truth, &held, at + 5..at + 11);
        assert!(held_mm < 1e-3, "{mode:?}: {held_mm} m without the frame");
        for (name, k, f) in glitches {
            let mut bad = short.clone();
            bad.frames[at].joints[k] = f(bad.frames[at].joints[k]);
            let r = replay(&bad, opts).unwrap();
            if name == "insertion 1e308" {
                // Beyond MAX_LENGTH: refused outright (the tracker unchanged),
                // and tracking goes on as well as without the frame.
                assert_eq!(r.refused, vec![(at, StepError::OutsideLimits)], "{mode:?} {name}");
                let (mm, _) = lumped_tools::evaluate::converged_error(&truth, &replay_poses(&r), at + 5..at + 11);
                assert!(mm < 1.5 * held_mm.max(2e-4), "{mode:?} {name}: {mm} m against {held_mm} m without the frame");
                continue;
            }
            let d = r.diagnostics[at].expect("the glitched frame is accepted, its readings set aside");
            assert!(d.outlier_readings && !d.updated, "{mode:?} {name}: {d:?}");
            assert!(r.diagnostics.iter().enumerate().all(|(i, d)| i == at || !d.unwrap().outlier_readings), "{mode:?} {name}: only that frame");
            let poses = replay_poses(&r);
            for (i, (p, h)) in poses.iter().zip(&held).enumerate().skip(at) {
                assert!(p.to_homogeneous() == h.to_homogeneous(), "{mode:?} {name}: frame {i} differs from the run without the frame");
            }
        }
    }
}

/// A glitch on the very first frame has nothing to be compared with: only
/// joint limits catch it. Limits written in the sequence's robot
/// description (`qmin`/`qmax`, the dVRK PSM's insertion range 0-0.24 m of
/// its files) refuse a first frame whose insertion is read in millimetres;
/// without them that frame is taken as the truth.
#[test]
fn limits_in_the_robot_description_catch_a_first_frame_glitch() {
    let seq = sequence("psm_stationary_seed1");
    let truth = lumped_tools::evaluate::truth_poses(&seq).unwrap();
    let mut glitched = seq.clone();
    glitched.frames.truncate(60);
    glitched.frames[0].joints[2] *= 1000.0;
    let mut limited = glitched.clone();
    limited.header.robot.joints[2].qmin = Some(0.0);
    limited.header.robot.joints[2].qmax = Some(0.24);
    // Through the text format, as a user's file would carry them.
    let limited = Sequence::parse(&limited.to_jsonl()).unwrap();
    assert_eq!(limited.header.robot.joints[2].qmax, Some(0.24));
    let opts = Options { mode: Mode::LumpedJoints, particles: Some(500), seed: 2, single_precision: false, threads: 1 };
    let r = replay(&limited, opts).unwrap();
    assert_eq!(r.refused, vec![(0, StepError::OutsideLimits)]);
    let (mm, _) = lumped_tools::evaluate::converged_error(&truth, &replay_poses(&r), 50..60);
    assert!(mm < 1e-3, "{mm} m after the refused first frame");
    assert!(replay(&glitched, opts).unwrap().refused.is_empty(), "without limits the first frame is taken");
    // A range the wrong way round is refused with its field.
    let mut wrong = seq.clone();
    wrong.header.robot.joints[2].qmin = Some(0.3);
    wrong.header.robot.joints[2].qmax = Some(0.1);
    let e = Sequence::parse(&wrong.to_jsonl()).and_then(|s| s.header.robot.chain::<f64>(1, "robot")).unwrap_err();
    assert_eq!(e.field, "robot.joints[2].qmin", "{e}");
}

/// A real jump is taken after `OUTLIER_PATIENCE` frames: readings that stay
/// where they jumped to are the arm's motion, not a glitch.
#[test]
fn a_lasting_jump_is_taken_after_the_patience() {
    let seq = sequence("psm_stationary_seed1");
    let mut moved = seq.clone();
    for f in moved.frames.iter_mut().skip(50) {
        f.joints[3] += 0.8; // roll: every later frame, 0.8 rad on
    }
    let opts = Options { mode: Mode::LumpedJoints, particles: Some(200), seed: 1, single_precision: false, threads: 1 };
    let r = replay(&moved, opts).unwrap();
    let outliers: Vec<usize> = (0..r.diagnostics.len()).filter(|&i| r.diagnostics[i].unwrap().outlier_readings).collect();
    let patience = lumped::filter::OUTLIER_PATIENCE as usize;
    assert_eq!(outliers, (50..50 + patience).collect::<Vec<_>>());
}

/// The check above can fail: with the jump bound off (a sequence's filter
/// settings may set it), the same one-frame glitch is folded into the
/// particles and ruins the run, as it did before the bound existed: the
/// walk's chart at frame n_b is 115 m out, so one frame's rotation steps
/// throw the cloud decimetres wide. How far a run recovers by frame 105 is
/// luck (0.3-29 mm over seeds 1-6), so the medians over seeds 1-5 are
/// compared.
#[test]
fn without_the_jump_bound_one_glitch_ruins_the_run() {
    let mut seq = sequence("psm_stationary_seed1");
    seq.frames.truncate(111);
    let truth = lumped_tools::evaluate::truth_poses(&seq).unwrap();
    let mut bad = seq.clone();
    bad.frames[100].joints[2] *= 1000.0;
    let mut filter = bad.header.filter.clone().unwrap_or_default();
    filter.reading_jump = Some([f64::INFINITY; 2]);
    bad.header.filter = Some(filter);
    let (mut clean, mut glitched) = (Vec::new(), Vec::new());
    for seed in 1..=5 {
        let opts = Options { mode: Mode::LumpedJoints, particles: Some(500), seed, single_precision: false, threads: 1 };
        let good = replay(&seq, opts).unwrap();
        let r = replay(&bad, opts).unwrap();
        assert!(!r.diagnostics[100].unwrap().outlier_readings);
        clean.push(lumped_tools::evaluate::converged_error(&truth, &replay_poses(&good), 105..111).0);
        let mm = lumped_tools::evaluate::converged_error(&truth, &replay_poses(&r), 105..111).0;
        glitched.push(if mm.is_nan() { f64::INFINITY } else { mm });
    }
    let (clean_mm, mm) = (lumped_tests::median(clean), lumped_tests::median(glitched));
    assert!(mm >= 5.0 * clean_mm, "median {mm} m vs clean {clean_mm} m: the glitch should have been folded in");
}

#[test]
fn every_setting_has_a_bound_and_a_bad_one_is_named() {
    use lumped::filter::{ConfigError, MAX_NOISE_SEARCH, MAX_STAGES, MAX_TRIES};
    use lumped::Config;
    let base = Config::<f64>::paper_dvrk(Mode::LumpedJoints);
    assert_eq!(base.validate(7, 0), Ok(()));
    type Edit = fn(&mut Config<f64>);
    // The unbounded cases (10^9 tries, 1e300 deviations, 1e308 and
    // 1e-300 gains), and the rest of the settings past their ranges.
    let cases: [(&str, Edit); 26] = [
        ("init_tries", |c| c.init_tries = 1_000_000_000),
        ("step_tries", |c| c.step_tries = u32::MAX as usize),
        ("max_stages", |c| c.max_stages = 1_000_000_000),
        ("noise_search", |c| c.noise_search = 1_000_000_000),
        ("threads", |c| c.threads = 1000),
        ("lumped_init_std", |c| c.lumped_init_std[0] = 1e300),
        ("lumped_walk_std", |c| c.lumped_walk_std[5] = 1e300),
        ("joint_walk_std", |c| c.joint_walk_std[2] = 1e300),
        ("joint_init_halfwidth", |c| c.joint_init_halfwidth[0] = -1.0),
        ("camera_joint_noise_std", |c| c.camera_joint_noise_std[0] = f64::NAN),
        ("point_gamma", |c| c.point_gamma = 1e308),
        ("point_max_cost", |c| c.point_max_cost = 0.0),
        ("edge_gamma_phi", |c| c.edge_gamma_phi = f64::INFINITY),
        ("keypoint_gamma", |c| c.keypoint_gamma = -5.0),
        ("stage_jitter", |c| c.stage_jitter = 1e300),
        ("resample_threshold", |c| c.resample_threshold = 1.5),
        ("frame_period", |c| c.frame_period = 1e-300),
        ("reading_jump", |c| c.reading_jump[1] = f64::NAN),
        ("joint_motion_walk", |c| c.joint_motion_walk = -0.05),
        ("joint_motion_walk", |c| c.joint_motion_walk = f64::NAN),
        ("joint_error_spread", |c| c.joint_error_spread = -0.5),
        ("joint_error_spread", |c| c.joint_error_spread = f64::INFINITY),
        ("joint_error_spread", |c| c.joint_error_spread = 101.0),
        ("lumped_motion_walk", |c| c.lumped_motion_walk = -0.15),
        ("lumped_motion_walk", |c| c.lumped_motion_walk = 1.5),
        ("lumped_motion_walk", |c| c.lumped_motion_walk = f64::NAN),
    ];
    for (name, edit) in cases {
        let mut c = base.clone();
        edit(&mut c);
        assert_eq!(c.validate(7, 0), Err(ConfigError::Invalid(name)), "{name}");
    }
    let mut c = base.clone();
    c.joint_walk_std.pop();
    assert_eq!(c.validate(7, 0), Err(ConfigError::WrongLength("joint_walk_std")));
    // The bounds themselves are allowed.
    let mut c = base;
    (c.init_tries, c.step_tries, c.max_stages, c.noise_search) = (MAX_TRIES, MAX_TRIES, MAX_STAGES, MAX_NOISE_SEARCH);
    c.joint_motion_walk = lumped::filter::MAX_MOTION_WALK;
    c.joint_error_spread = lumped::filter::MAX_ERROR_SPREAD;
    c.lumped_motion_walk = lumped::filter::MAX_MOTION_WALK;
    assert_eq!(c.validate(7, 0), Ok(()));

    // From a file, the message names the line and the field.
    let mut seq = sequence("psm_stationary_seed1");
    seq.header.filter.get_or_insert_with(Default::default).init_tries = Some(1_000_000_000);
    let e = seq.config::<f64>(Mode::Lumped).unwrap_err().to_string();
    assert!(e.contains("line 1") && e.contains("filter.init_tries"), "{e}");
}

#[test]
fn replay_output_is_never_null_and_says_what_each_frame_did() {
    // The first frame's readings are NaN (refused before anything was
    // tracked), frame 10's time goes back (refused), frame 20 shows nothing.
    let mut seq = sequence("psm_stationary_seed1");
    seq.frames.truncate(30);
    seq.frames[0].joints[2] = f64::NAN;
    seq.frames[10].t = seq.frames[9].t - 0.01;
    let blind = &mut seq.frames[20];
    blind.points.clear();
    blind.edges.clear();
    let r = replay(&seq, Options { mode: Mode::LumpedJoints, particles: Some(200), seed: 1, single_precision: false, threads: 1 }).unwrap();
    let refused: Vec<usize> = r.refused.iter().map(|(i, _)| *i).collect();
    assert_eq!(refused, [0, 10]);
    assert_eq!(r.refused[1].1, StepError::TimeNotIncreasing);
    for (i, e) in r.estimates.iter().enumerate() {
        let line = serde_json::to_string(e).unwrap();
        assert!(!line.contains("null"), "frame {i}: {line}");
        assert_eq!(e.updated, !matches!(i, 0 | 10 | 20), "frame {i}");
    }
    // Before the first accepted frame: lost, at the calibration's pose
    // (identity here: the readings are NaN). Frame 10 keeps frame 9's ESS.
    assert!(r.estimates[0].lost && r.estimates[0].effective_particles == 200.0);
    assert!(!r.estimates[1].lost && !r.estimates[29].lost);
    assert_eq!(r.estimates[10].effective_particles, r.estimates[9].effective_particles);
}

/// Lengths beyond `MAX_LENGTH` (1 km) are refused, naming their part: the
/// fuzzer's blob with a camera-base translation of -1.96e38 m (finite in
/// f32) set up a tracker whose estimate went infinite on the first frame
/// (fuzz/seeds/blob/regression_translation_2e38.bin is that blob, its
/// checksum sealed as the fuzz target seals it, kept in the fuzz corpus). A prismatic reading beyond it is outside any joint's range.
#[test]
fn lengths_beyond_a_kilometre_are_refused() {
    use lumped::filter::{SetupError, MAX_LENGTH};
    let seq = sequence("psm_eye_in_hand_seed1");
    let config = seq.config::<f32>(Mode::Lumped).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut far = seq.scene::<f32>().unwrap();
    let lumped::Mount::OnArm(a) = &mut far.mount else { panic!("an ECM scene") };
    a.camera_base_from_base.translation.vector.y = -1.9588285e38;
    let r = Small::<f32>::with_particles(far, config.clone(), 16, &mut rng).map(|_| ());
    assert_eq!(r, Err(SetupError::TooLarge("camera_base_from_base")));
    // The same blob as the fuzzer's, decoded: refused at set-up too.
    let bytes = std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/seeds/blob/regression_translation_2e38.bin")).unwrap();
    let blob = lumped::blob::Blob::parse(&bytes).expect("the fuzzer's blob parses");
    let r = Small::<f32>::with_particles(blob.scene().unwrap(), blob.config().unwrap(), 8, &mut rng).map(|_| ());
    assert_eq!(r, Err(SetupError::TooLarge("camera_base_from_base")));
    // A feature 2 km out, in f64.
    let mut wide = seq.scene::<f64>().unwrap();
    wide.model.points[0].position.x = 2.0 * MAX_LENGTH;
    let r = Small::<f64>::with_particles(wide, seq.config(Mode::Lumped).unwrap(), 16, &mut rng).map(|_| ());
    assert_eq!(r, Err(SetupError::TooLarge("features")));
    // An insertion reading of 1e30 m (finite, no limits given) is refused,
    // the tracker unchanged; 0.2 m is a reading.
    let (mut t, mut rng) = tracker::<f64>(&seq, Mode::Lumped, 3);
    let f = owned::<f64>(&seq, &seq.frames[0]);
    let mut q = f.joints.to_vec();
    q[2] = 1e30;
    let before = t.clone();
    let obs = f.observations();
    let r = t.step(&Frame { joints: &q, camera_joints: &f.camera_joints, cameras: &obs, time: f.time }, &mut rng);
    assert_eq!(r.map(|_| ()), Err(StepError::OutsideLimits));
    assert!(*t == *before);
    q[2] = 0.2;
    assert!(t.step(&Frame { joints: &q, camera_joints: &f.camera_joints, cameras: &obs, time: f.time }, &mut rng).is_ok());
}

/// docs/bad_input.md cites a C check as `api_checks.c #N`, N its row, and
/// that check in ffi/tests/c/api_checks.c carries `/* bad input #N */`
/// (`#N, #M` for several rows): tags, because the line numbers cited before
/// went stale as the file grew. Every tag cited must be on a check and every
/// check's tag cited, so neither file can drift from the other unseen.
#[test]
fn bad_input_tags_in_the_doc_and_the_c_checks_agree() {
    use std::collections::BTreeSet;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let doc = std::fs::read_to_string(root.join("docs/bad_input.md")).unwrap();
    let c = std::fs::read_to_string(root.join("ffi/tests/c/api_checks.c")).unwrap();
    let tag = |s: &str| s.chars().take_while(|ch| ch.is_ascii_alphanumeric() || *ch == '-').collect::<String>();
    // Cited in the table's rows.
    let cited: BTreeSet<String> =
        doc.lines().filter(|l| l.starts_with('|')).flat_map(|l| l.split("api_checks.c #").skip(1).map(tag)).collect();
    // On the checks, each entry of a comment's list a whole tag (`#1` is not `#12`).
    let mut tagged = BTreeSet::new();
    for comment in c.split("/* bad input ").skip(1) {
        for entry in comment.split("*/").next().unwrap().split(',') {
            let t = entry.trim().strip_prefix('#').unwrap_or_else(|| panic!("not a tag: {entry:?}"));
            assert!(!t.is_empty() && tag(t) == t, "not a tag: {entry:?}");
            tagged.insert(t.to_string());
        }
    }
    assert!(!doc.contains("api_checks.c:"), "docs/bad_input.md cites a line of api_checks.c: cite its tag");
    assert!(cited.len() >= 20, "only {} tags cited: {cited:?}", cited.len());
    let missing: Vec<_> = cited.difference(&tagged).collect();
    assert!(missing.is_empty(), "cited in docs/bad_input.md but on no check in api_checks.c: {missing:?}");
    let uncited: Vec<_> = tagged.difference(&cited).collect();
    assert!(uncited.is_empty(), "on a check in api_checks.c but cited in no row of docs/bad_input.md: {uncited:?}");
}
