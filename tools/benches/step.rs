//! Time of one tracker step (predict + update + estimate) on the sample
//! sequences' frames, per configuration and precision; and of one corrected
//! pose at the controller's rate (`Corrector`, no step).
//!
//! `cargo bench -p lumped-tools --bench step` (`-- pose` for the poses alone)

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lumped::OwnedFrame;
use lumped::{DhChain, Mode, Real, Tracker};
use lumped_tools::format::Sequence;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn load(stem: &str) -> Sequence {
    Sequence::load(&lumped_tools::data_dir().join("sequences").join(format!("{stem}.jsonl"))).expect("sample sequence")
}

fn bench_one<T: Real, const N: usize>(c: &mut Criterion, group: &str, stem: &str, mode: Mode) {
    let seq = load(stem);
    let cameras = seq.header.cameras.len();
    let data: Vec<OwnedFrame<T>> = seq.frames.iter().map(|f| f.owned(cameras).unwrap()).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut tracker = Box::new(Tracker::<T, DhChain<T>, N, 16>::new(seq.scene().unwrap(), seq.config(mode).unwrap(), &mut rng).unwrap());
    let mut g = c.benchmark_group(group);
    g.sample_size(20);
    let mut i = 0;
    g.bench_function(BenchmarkId::new(format!("{mode:?}"), format!("{stem}/N={N}")), |b| {
        b.iter(|| {
            // Cycle through the sequence (converged after the first pass).
            let f = &data[i % data.len()];
            i += 1;
            f.with(|frame| tracker.step(frame, &mut rng)).unwrap()
        })
    });
    g.finish();
}

fn steps(c: &mut Criterion) {
    for mode in [Mode::Lumped, Mode::LumpedJoints, Mode::AllUnknowns] {
        bench_one::<f64, 1000>(c, "step_f64", "psm_stationary_seed1", mode);
        bench_one::<f64, 1000>(c, "step_f64", "psm_eye_in_hand_seed1", mode);
        bench_one::<f32, 256>(c, "step_f32", "psm_stationary_seed1", mode);
    }
}

/// One corrected end-effector pose from a converged tracker's correction
/// at a frame's readings (cycling through the sequence): the call a
/// control loop makes every tick.
fn bench_pose<T: Real>(c: &mut Criterion, stem: &str, mode: Mode) {
    let seq = load(stem);
    let cameras = seq.header.cameras.len();
    let data: Vec<OwnedFrame<T>> = seq.frames.iter().map(|f| f.owned(cameras).unwrap()).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut tracker = Box::new(Tracker::<T, DhChain<T>, 256, 16>::new(seq.scene().unwrap(), seq.config(mode).unwrap(), &mut rng).unwrap());
    for f in &data {
        f.with(|frame| tracker.step(frame, &mut rng)).unwrap();
    }
    let (corrector, correction) = (tracker.corrector(), tracker.correction());
    let mut g = c.benchmark_group("pose");
    let mut i = 0;
    g.bench_function(BenchmarkId::new(format!("{mode:?}"), format!("{stem}/{}", core::any::type_name::<T>())), |b| {
        b.iter(|| {
            let f = &data[i % data.len()];
            i += 1;
            let cam = if correction.camera_joints().is_empty() { &f.camera_joints[..] } else { correction.camera_joints() };
            corrector.camera_from_end_effector(&correction, &f.joints, cam).unwrap()
        })
    });
    g.finish();
}

fn poses(c: &mut Criterion) {
    for stem in ["psm_stationary_seed1", "psm_eye_in_hand_seed1"] {
        bench_pose::<f64>(c, stem, Mode::LumpedJoints);
        bench_pose::<f32>(c, stem, Mode::LumpedJoints);
    }
}

criterion_group!(benches, steps, poses);
criterion_main!(benches);
