//! A converged wrong mode is reported lost (issue 15): the estimate's fit to
//! the image (`lumped::filter::fit`), not its confidence, tells it apart.

use lumped::filter::{Diagnostics, Frame};
use lumped::{Config, DhChain, HeapTracker, Mode};
use lumped_tests::sequence;
use lumped_tools::format::Sequence;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Steps `seq` with its header's scene and `config`, the roll reading
/// (joint 4) read `roll_bias` rad off from frame `from` on, and returns each
/// frame's diagnostics and the end effector's orientation error (rad)
/// against the sequence's truth.
fn run(seq: &Sequence, config: Config<f64>, roll_bias: f64, from: usize, particles: usize, seed: u64) -> Vec<(Diagnostics<f64>, f64)> {
    let scene = seq.scene::<f64>().unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut t = HeapTracker::<f64, DhChain<f64>, 16>::on_heap(scene, config, particles, &mut rng).unwrap();
    let cameras = seq.header.cameras.len();
    seq.frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let input = f.owned::<f64>(cameras).unwrap();
            let obs = input.observations();
            let mut q = input.joints.clone();
            if i >= from {
                q[3] += roll_bias;
            }
            let d = t.step(&Frame { joints: &q, camera_joints: &input.camera_joints, cameras: &obs, time: None }, &mut rng).unwrap();
            let truth = f.truth.as_ref().and_then(|t| t.camera_from_end_effector).map(|r| lumped_tests::rows(&r));
            let err = match (truth, t.camera_from_end_effector()) {
                (Some(a), Some(b)) => a.rotation.angle_to(&b.rotation),
                _ => f64::NAN,
            };
            (d, err)
        })
        .collect()
}

/// A tracker with no random walk (a model that says the Lumped Error does
/// not move, so it cannot follow a change) whose roll reading slips by 0.45
/// rad at frame 40 (an encoder offset, a cable that jumped a tooth; below
/// the per-frame glitch bound, so the reading is taken): the estimate is
/// then confidently wrong by that roll. The shaft's edges do not see a roll
/// about the shaft, so they stay associated and the old test (nothing
/// associated for `lost_after` frames) stays quiet; the markers no longer
/// fit, and the tool is reported lost within twice `lost_after` frames. On
/// one seed of three the walk-less filter converges on a wrong mode from the
/// start, and that is reported too. The frames reported lost are the wrong
/// ones: their end-effector orientation error against the truth is
/// several times that of the others. (With the header's walk the filter follows the slip
/// within about 35 frames instead, its fit never below 0.55 on these seeds.)
#[test]
fn a_slipped_roll_that_only_the_shaft_edges_fit_is_reported_lost() {
    let seq = sequence("psm_stationary_seed1");
    let mut config = seq.config::<f64>(Mode::Lumped).unwrap();
    config.lumped_walk_std = [0.0; 6];
    let lost_after = usize::from(config.lost_after);
    let (mut lost_err, mut kept_err) = (Vec::new(), Vec::new());
    for seed in 0..3 {
        let r = run(&seq, config.clone(), 0.45, 40, 500, seed);
        let fit: Vec<String> = r.iter().map(|(d, _)| format!("{:.2}{}", d.fit, if d.lost { "L" } else { "" })).collect();
        let quiet = r[40..].iter().filter(|(d, _)| d.poor_fit && d.edges_associated > 0).count();
        assert!(quiet >= lost_after, "seed {seed}: {quiet} poorly fitting frames with edges associated: {fit:?}");
        assert!(r[40..40 + 2 * lost_after].iter().any(|(d, _)| d.lost), "seed {seed}: not reported lost after the slip: {fit:?}");
        for (d, e) in &r[20..] {
            if d.lost { lost_err.push(*e) } else { kept_err.push(*e) }
        }
    }
    let (lost_med, kept_med) = (lumped_tests::median(lost_err), lumped_tests::median(kept_err));
    let deg = f64::to_degrees;
    assert!(lost_med > 3.0 * kept_med, "median error {:.2} deg when reported lost, {:.2} deg otherwise", deg(lost_med), deg(kept_med));
}

/// No sample sequence, tracked at its header's settings, is reported lost
/// once the filter has converged (frame 20 on), for several seeds and
/// every configuration: the check does not fire on misses, clutter, a
/// camera on an arm or keypoints.
#[test]
fn tracked_sample_sequences_are_never_reported_lost() {
    let dir = lumped_tests::data_dir().join("sequences");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    for path in names {
        let seq = Sequence::load(&path).unwrap();
        for (mode, seed) in [(Mode::Lumped, 0), (Mode::LumpedJoints, 1), (Mode::LumpedJoints, 2), (Mode::AllUnknowns, 3)] {
            let r = run(&seq, seq.config::<f64>(mode).unwrap(), 0.0, 0, 300, seed);
            let lost: Vec<usize> = r.iter().enumerate().skip(20).filter(|(_, (d, _))| d.lost).map(|(i, _)| i).collect();
            assert!(lost.is_empty(), "{} {mode:?} seed {seed}: lost at frames {lost:?}", path.display());
        }
    }
}
