//! Poses at the controller's rate: a step's `Correction` applied by a
//! `Corrector` to readings newer than the frame it came from, against the
//! sample sequences' truth.

use lumped::filter::Frame;
use lumped::{Correction, DhChain, HeapTracker, Link, Mode, OwnedFrame, PoseError};
use lumped_tests::{calibration_only, rows, sequence};
use lumped_tools::replay::HOST_STATE;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn position_error(a: &lumped::Pose<f64>, b: &lumped::Pose<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Tracks `stem` and, from frame 60 on, takes each frame's correction to the
/// *next* frame's readings (as a control loop does until the next image
/// arrives): the pose must match that frame's truth about as well as the
/// tracker does at its own frames, and better than holding the last
/// tracked pose while the robot moves.
fn newer_readings(stem: &str, mode: Mode) {
    let seq = sequence(stem);
    let cams = seq.header.cameras.len();
    let inputs: Vec<OwnedFrame<f64>> = seq.frames.iter().map(|f| f.owned(cams).unwrap()).collect();
    let truth: Vec<lumped::Pose<f64>> =
        seq.frames.iter().map(|f| rows(f.truth.as_ref().unwrap().camera_from_end_effector.as_ref().unwrap())).collect();
    let calib = calibration_only(&seq);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut t = HeapTracker::<f64, DhChain<f64>, HOST_STATE>::on_heap(seq.scene().unwrap(), seq.config(mode).unwrap(), 1000, &mut rng).unwrap();
    // Taken before any frame: calibration only.
    let corrector = t.corrector();
    let first = t.correction();
    assert!(!first.started);
    let p0 = corrector.camera_from_end_effector(&first, &inputs[0].joints, &inputs[0].camera_joints).unwrap();
    assert!(position_error(&p0, &calib[0]) < 1e-12, "{stem}: an unstarted correction is not calibration only");
    let (mut ahead, mut held, mut own, mut calibrated) = (vec![], vec![], vec![], vec![]);
    for k in 0..inputs.len() - 1 {
        let f = &inputs[k];
        let obs = f.observations();
        t.step(&Frame { joints: &f.joints, camera_joints: &f.camera_joints, cameras: &obs, time: f.time }, &mut rng).unwrap();
        let c = t.correction();
        assert!(c.started && c.error_count == corrector.error_count());
        if k < 60 {
            continue;
        }
        let next = &inputs[k + 1];
        // The camera where the frame's image put it (its readings carry
        // white noise: see `Correction::camera_joints`), the tool at its
        // newer readings.
        assert_eq!(c.camera_joints(), &f.camera_joints[..]);
        let p = corrector.camera_from_end_effector(&c, &next.joints, c.camera_joints()).unwrap();
        ahead.push(position_error(&p, &truth[k + 1]));
        held.push(position_error(&t.camera_from_end_effector().unwrap(), &truth[k + 1]));
        own.push(position_error(&t.camera_from_end_effector().unwrap(), &truth[k]));
        calibrated.push(position_error(&calib[k + 1], &truth[k + 1]));
    }
    let (ahead, held, own, calibrated) = (mean(&ahead), mean(&held), mean(&own), mean(&calibrated));
    eprintln!("{stem} {mode:?}: next frame's readings {:.3} mm, last pose held {:.3} mm, own frame {:.3} mm, calibration {:.2} mm",
        ahead * 1e3, held * 1e3, own * 1e3, calibrated * 1e3);
    // The correction carries over to the next readings: near the tracker's
    // own accuracy at its frames (measured 0.16 vs 0.14 mm stationary; 0.80
    // vs 0.46 mm on the camera arm, whose readings' white noise at the next
    // frame no estimate of this one knows: it adds a fixed part, not a
    // ratio), a fraction of calibration only's error, and well under the
    // held pose's (the tool moves between frames: 2.7 and 3.1 mm).
    assert!(ahead < own + 0.5e-3, "{stem}: {ahead} m at the next readings vs {own} m at the frame's own");
    assert!(ahead < 0.25 * calibrated, "{stem}: {ahead} m vs calibration only {calibrated} m");
    assert!(ahead < 0.5 * held, "{stem}: applying the correction to newer readings ({ahead} m) is not much better than holding the last pose ({held} m)");
}

#[test]
fn corrections_carry_to_newer_readings_stationary() {
    newer_readings("psm_stationary_seed1", Mode::LumpedJoints);
}

#[test]
fn corrections_carry_to_newer_readings_on_a_camera_arm() {
    // The camera arm's readings move too: the corrector takes them.
    newer_readings("psm_eye_in_hand_seed1", Mode::LumpedJoints);
}

#[test]
fn bad_readings_and_foreign_corrections_are_refused() {
    let seq = sequence("psm_stationary_seed1");
    let f = seq.frames[0].owned::<f64>(seq.header.cameras.len()).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let t = HeapTracker::<f64, DhChain<f64>, HOST_STATE>::on_heap(seq.scene().unwrap(), seq.config(Mode::LumpedJoints).unwrap(), 100, &mut rng).unwrap();
    let k = t.corrector();
    let c = t.correction();
    let q = &f.joints;
    assert_eq!(k.camera_from_end_effector(&c, &q[..q.len() - 1], &[]), Err(PoseError::WrongReadingCount));
    assert_eq!(k.camera_from_end_effector(&c, q, &[0.0]), Err(PoseError::WrongCameraReadingCount));
    let mut nan = q.to_vec();
    nan[2] = f64::NAN;
    assert_eq!(k.camera_from_end_effector(&c, &nan, &[]), Err(PoseError::NotFinite));
    let mut far = q.to_vec();
    far[2] = 1e308;
    assert_eq!(k.camera_from_end_effector(&c, &far, &[]), Err(PoseError::NotFinite));
    let mut bad = c;
    bad.lumped[0] = f64::INFINITY;
    assert_eq!(k.camera_from_end_effector(&bad, q, &[]), Err(PoseError::NotFinite));
    // A correction from a Lumped Error tracker tracks no joint errors.
    let foreign: Correction<f64, HOST_STATE> = Correction::none(0);
    assert_eq!(k.camera_from_end_effector(&foreign, q, &[]), Err(PoseError::WrongCorrection));
    // Frame 0 is the base, before n_b.
    assert_eq!(k.camera_from_link(&c, q, &[], Link::Frame(0)), Err(PoseError::NoSuchLink));
    assert!(k.camera_from_link(&c, q, &[], Link::Frame(seq.header.n_b as u8)).is_ok());
}
