//! The fast step's structural promises: the estimates do not depend on the
//! thread count, nor on where the particles live (inside the tracker or on
//! the heap), and the heap tracker runs particle counts beyond any fixed
//! capacity the host used to compile in (8192).

use lumped::filter::{Estimate, Frame};
use lumped::{DhChain, HeapTracker, Mode, OwnedFrame, Tracker};
use lumped_tests::sequence;
use lumped_tools::replay::{replay, Options, HOST_STATE};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// One frame's estimate: Lumped Error, joint errors, end-effector pose.
type Line = (Vec<f64>, Vec<f64>, [[f64; 4]; 4]);

/// Every estimate field of every frame (step times aside).
fn estimates(stem: &str, mode: Mode, particles: usize, threads: usize) -> Vec<Line> {
    let seq = sequence(stem);
    let r = replay(&seq, Options { mode, particles: Some(particles), seed: 5, single_precision: false, threads }).unwrap();
    r.estimates.iter().map(|e| (e.lumped.to_vec(), e.joint_errors.clone(), e.camera_from_end_effector)).collect()
}

#[test]
fn estimates_do_not_depend_on_the_thread_count() {
    // 4500 particles: above the 256 per thread below which a pass stays on
    // one thread, so 2 and 3 threads really split the particles (3 gives
    // ranges that are not a multiple of anything in particular), and five
    // chunks of the sums over particles (1024 each), so a thread sums
    // several and a sum that depended on where the threads' ranges end
    // would show.
    for (stem, mode) in [("psm_stationary_seed1", Mode::LumpedJoints), ("psm_eye_in_hand_seed1", Mode::AllUnknowns)] {
        let one = estimates(stem, mode, 4500, 1);
        for threads in [2, 3] {
            let many = estimates(stem, mode, 4500, threads);
            assert_eq!(one.len(), many.len());
            for (i, (a, b)) in one.iter().zip(&many).enumerate() {
                assert!(a == b, "{stem} {mode:?}: frame {i} differs with {threads} threads: {a:?} vs {b:?}");
            }
        }
    }
}

fn run_frames<P: lumped::filter::Particles<f64, HOST_STATE>>(
    tracker: &mut lumped::TrackerIn<f64, DhChain<f64>, P, HOST_STATE>,
    inputs: &[OwnedFrame<f64>],
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<Estimate<f64, HOST_STATE>> {
    inputs
        .iter()
        .map(|f| {
            let obs = f.observations();
            tracker.step(&Frame { joints: &f.joints, camera_joints: &f.camera_joints, cameras: &obs, time: f.time }, rng).unwrap();
            *tracker.estimate()
        })
        .collect()
}

#[test]
fn heap_and_fixed_storage_track_alike() {
    let seq = sequence("psm_stationary_seed2");
    let inputs: Vec<OwnedFrame<f64>> = seq.frames.iter().take(40).map(|f| f.owned(seq.header.cameras.len()).unwrap()).collect();
    let config = seq.config::<f64>(Mode::LumpedJoints).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    let mut fixed = Box::new(Tracker::<f64, DhChain<f64>, 512, HOST_STATE>::with_particles(seq.scene().unwrap(), config.clone(), 300, &mut rng).unwrap());
    let a = run_frames(&mut fixed, &inputs, &mut rng);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    let mut heap = HeapTracker::<f64, DhChain<f64>, HOST_STATE>::on_heap(seq.scene().unwrap(), config, 300, &mut rng).unwrap();
    let b = run_frames(&mut heap, &inputs, &mut rng);
    assert_eq!(a, b);
}

#[test]
fn heap_tracker_runs_beyond_the_old_host_capacity() {
    // 20,000 particles (the host's largest compiled capacity was 8192), a
    // few frames: the tracker runs, and its estimate moves from the initial
    // guess (zero) toward the sample's true Lumped Error.
    let seq = sequence("psm_stationary_seed1");
    let inputs: Vec<OwnedFrame<f64>> = seq.frames.iter().take(12).map(|f| f.owned(seq.header.cameras.len()).unwrap()).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut t = HeapTracker::<f64, DhChain<f64>, HOST_STATE>::on_heap(seq.scene().unwrap(), seq.config(Mode::Lumped).unwrap(), 20_000, &mut rng).unwrap();
    assert_eq!(t.particle_count(), 20_000);
    let est = run_frames(&mut t, &inputs, &mut rng);
    let truth = seq.frames[11].truth.as_ref().and_then(|t| t.lumped).expect("truth");
    let err = |e: &Estimate<f64, HOST_STATE>| (0..3).map(|k| (e.lumped[3 + k] - truth[3 + k]).powi(2)).sum::<f64>().sqrt();
    let before = (0..3).map(|k| truth[3 + k].powi(2)).sum::<f64>().sqrt();
    assert!(err(&est[11]) < 0.3 * before, "translation error {} m vs {} m before tracking", err(&est[11]), before);
}
