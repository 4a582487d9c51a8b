//! Frame times (`Frame::time`): the random walk is a Wiener process in
//! time, and the reading-jump bound grows with the time between frames.
//! (Times that do not increase are refused: `robustness::bad_frames_...`.)

use lumped::filter::{CameraObservations, Frame, MAX_WALK_PERIODS};
use lumped::{DhChain, HeapTracker, Mode};
use lumped_tests::sequence;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const N: usize = 20_000;

/// The variance over particles of each particle's change of translation
/// (m^2, summed over x, y, z) across predict-only frames at `times`.
///
/// The tracker's first frame has one detection per camera in an image
/// corner, far from (almost) every particle's projection: the particles
/// stay equally likely (effective particles within 0.1% of N), nothing is
/// re-sampled (both checked), and each particle's change is its own walk.
fn spread(times: &[Option<f64>]) -> f64 {
    let seq = sequence("psm_stationary_seed1");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let config = seq.config::<f64>(Mode::Lumped).unwrap();
    let mut t = HeapTracker::<f64, DhChain<f64>, 16>::on_heap(seq.scene().unwrap(), config, N, &mut rng).unwrap();
    let first = seq.frames[0].owned::<f64>(seq.header.cameras.len()).unwrap();
    let corner = [[2.0, 2.0]];
    let cams = [CameraObservations { points: &corner, ..Default::default() }; 2];
    let d = t.step(&Frame { joints: &first.joints, cameras: &cams, time: Some(0.0), ..Default::default() }, &mut rng).unwrap();
    assert!(d.updated && !d.resampled && d.effective_particles > 0.999 * N as f64, "{d:?}");
    let translation = |t: &HeapTracker<f64, DhChain<f64>, 16>| -> Vec<[f64; 3]> {
        (0..N).map(|i| t.particle(i).map(|(l, _, _)| [l[3], l[4], l[5]]).unwrap()).collect()
    };
    let before = translation(&t);
    for time in times {
        let d = t.step(&Frame { joints: &first.joints, time: *time, ..Default::default() }, &mut rng).unwrap();
        assert!(!d.updated && !d.resampled, "{d:?}");
    }
    let after = translation(&t);
    (0..3)
        .map(|k| {
            let d: Vec<f64> = before.iter().zip(&after).map(|(b, a)| a[k] - b[k]).collect();
            let mean = d.iter().sum::<f64>() / N as f64;
            d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (N - 1) as f64
        })
        .sum()
}

#[test]
fn the_walk_spreads_with_the_time_since_the_last_frame() {
    let p = lumped::Config::<f64>::paper_dvrk(Mode::Lumped).frame_period;
    let one = spread(&[Some(p)]);
    let ratio = |x: f64| x / one;
    // A frame without a time is one period; a gap of four periods spreads
    // as four frames one period apart (independent increments), four times
    // one period's variance (a Wiener process); a gap beyond the cap
    // spreads as the cap.
    let untimed = ratio(spread(&[None]));
    let gap = ratio(spread(&[Some(4.0 * p)]));
    let steps = ratio(spread(&[Some(p), Some(2.0 * p), Some(3.0 * p), Some(4.0 * p)]));
    let half = ratio(spread(&[Some(0.5 * p)]));
    let capped = ratio(spread(&[Some(1e4 * p)]));
    eprintln!("variance ratios: untimed {untimed:.3}, gap of 4 {gap:.3}, 4 steps {steps:.3}, half {half:.3}, capped {capped:.1}");
    // Every run starts from the same seed, so a single frame's walk takes
    // the same draws at any gap: its variance must scale exactly as the
    // gap (to the walk's slight non-linearity: its rotation moves the
    // translation by about w x t). Four frames draw four independent
    // increments, whose variances add: equal to the one gap within what
    // N = 20,000 particles can tell (about 1%).
    let exact = |x: f64, want: f64| (x / want - 1.0).abs() < 0.01;
    assert!(exact(untimed, 1.0), "{untimed}");
    assert!(exact(gap, 4.0), "{gap}");
    assert!(exact(half, 0.5), "{half}");
    assert!(exact(capped, MAX_WALK_PERIODS), "{capped}");
    assert!((steps / 4.0 - 1.0).abs() < 0.05, "{steps}");
}

#[test]
fn readings_may_move_farther_after_a_longer_gap() {
    let seq = sequence("psm_stationary_seed1");
    let cameras = seq.header.cameras.len();
    let config = seq.config::<f64>(Mode::Lumped).unwrap();
    let [rev, _] = config.reading_jump;
    let p = config.frame_period;
    let f0 = seq.frames[0].owned::<f64>(cameras).unwrap();
    let mut moved = f0.joints.clone();
    // The first joint turns 1.6 times the per-period bound.
    moved[0] += 1.6 * rev;
    let outlier_after = |dt: f64| {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut t = lumped::Tracker::<f64, DhChain<f64>, 64, 16>::new(seq.scene().unwrap(), config.clone(), &mut rng).unwrap();
        let obs = f0.observations();
        t.step(&Frame { joints: &f0.joints, cameras: &obs, time: Some(0.0), ..Default::default() }, &mut rng).unwrap();
        let d = t.step(&Frame { joints: &moved, time: Some(dt), ..Default::default() }, &mut rng).unwrap();
        d.outlier_readings
    };
    assert!(outlier_after(p), "1.6 bounds in one period is a glitch");
    assert!(!outlier_after(2.0 * p), "1.6 bounds in two periods is motion");
}

#[test]
fn dropped_frames_are_tracked_with_their_times() {
    // The stationary scene with three of every four frames after the 20th
    // dropped: with its times the walk spans each gap; read as one period
    // per frame (what a tracker without times does) it is four times too
    // narrow for the motion between kept frames. (Measured over seeds 0-4:
    // 0.16 mm against 0.53 mm median.)
    use lumped_tests::{converged_error, median, replay_poses};
    use lumped_tools::replay::{replay, Options};
    let mut seq = sequence("psm_stationary_seed1");
    let kept: Vec<_> = seq.frames.iter().enumerate().filter(|(i, _)| *i < 20 || i % 4 == 0).map(|(_, f)| f.clone()).collect();
    seq.frames = kept;
    let n = seq.frames.len();
    let mut untimed = seq.clone();
    for (i, f) in untimed.frames.iter_mut().enumerate() {
        f.t = i as f64 / 30.0;
    }
    let error = |s: &lumped_tools::format::Sequence| {
        let runs = (0..3).map(|seed| {
            let r = replay(s, Options { mode: Mode::LumpedJoints, particles: None, seed, single_precision: false, threads: 1 }).unwrap();
            assert!(r.refused.is_empty());
            converged_error(&seq, &replay_poses(&r), n - 10..n).0
        });
        median(runs.collect())
    };
    let (with, without) = (error(&seq), error(&untimed));
    eprintln!("dropped frames: {:.2} mm with times, {:.2} mm one period per frame", with * 1e3, without * 1e3);
    assert!(with < 0.7 * without, "{with} m with times vs {without} m without");
}

/// A frame without a time does not reset the clock: a later frame must
/// still come after the last timed one.
#[test]
fn an_untimed_frame_does_not_let_time_go_back() {
    let seq = sequence("psm_stationary_seed1");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let config = seq.config::<f64>(Mode::LumpedJoints).unwrap();
    let mut t = lumped::Tracker::<f64, DhChain<f64>, 64, 16>::new(seq.scene().unwrap(), config, &mut rng).unwrap();
    let cameras = seq.header.cameras.len();
    let step = |t: &mut lumped::Tracker<f64, DhChain<f64>, 64, 16>, i: usize, time: Option<f64>, rng: &mut Xoshiro256PlusPlus| {
        let f = seq.frames[i].owned::<f64>(cameras).unwrap();
        let obs = f.observations();
        t.step(&Frame { joints: &f.joints, camera_joints: &f.camera_joints, cameras: &obs, time }, rng)
    };
    step(&mut t, 0, Some(1.0), &mut rng).unwrap();
    step(&mut t, 1, None, &mut rng).unwrap();
    let before = t.clone();
    assert_eq!(step(&mut t, 2, Some(0.5), &mut rng), Err(lumped::StepError::TimeNotIncreasing));
    assert_eq!(t, before, "a refused frame changed the tracker");
    step(&mut t, 2, Some(1.1), &mut rng).unwrap();
}
