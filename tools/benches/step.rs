//! Time of one tracker step (predict + update + estimate) on the sample
//! sequences' frames, per configuration and precision.
//!
//! `cargo bench -p lumped-tools --bench step`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lumped::filter::{CameraObservations, Frame};
use lumped::{DhChain, Mode, Real, Tracker};
use lumped_tools::format::Sequence;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::path::PathBuf;

fn load(stem: &str) -> Sequence {
    let dir = std::env::var("LUMPED_DATA").map(PathBuf::from).unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    Sequence::load(&dir.join("sequences").join(format!("{stem}.jsonl"))).expect("sample sequence")
}

struct Frames<T> {
    joints: Vec<Vec<T>>,
    camera_joints: Vec<Vec<T>>,
    points: Vec<Vec<Vec<[T; 2]>>>,
    edges: Vec<Vec<Vec<[T; 2]>>>,
}

fn frames<T: Real>(seq: &Sequence) -> Frames<T> {
    let c = |v: &Vec<Vec<[f64; 2]>>| v.iter().map(|l| l.iter().map(|p| [T::of(p[0]), T::of(p[1])]).collect()).collect();
    Frames {
        joints: seq.frames.iter().map(|f| f.joints.iter().map(|&x| T::of(x)).collect()).collect(),
        camera_joints: seq.frames.iter().map(|f| f.camera_joints.iter().map(|&x| T::of(x)).collect()).collect(),
        points: seq.frames.iter().map(|f| c(&f.points)).collect(),
        edges: seq.frames.iter().map(|f| c(&f.edges)).collect(),
    }
}

fn bench_one<T: Real, const N: usize>(c: &mut Criterion, group: &str, stem: &str, mode: Mode) {
    let seq = load(stem);
    let data = frames::<T>(&seq);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut tracker = Box::new(Tracker::<T, DhChain<T>, N, 16>::new(seq.scene().unwrap(), seq.config(mode).unwrap(), &mut rng).unwrap());
    let mut g = c.benchmark_group(group);
    g.sample_size(20);
    let mut i = 0;
    g.bench_function(BenchmarkId::new(format!("{mode:?}"), format!("{stem}/N={N}")), |b| {
        b.iter(|| {
            // Cycle through the sequence (converged after the first pass).
            let k = i % data.joints.len();
            i += 1;
            let obs: Vec<_> = (0..data.points[k].len())
                .map(|cam| CameraObservations { points: &data.points[k][cam], edges: &data.edges[k][cam], keypoints: &[] })
                .collect();
            let frame = Frame { joints: &data.joints[k], camera_joints: &data.camera_joints[k], cameras: &obs };
            tracker.step(&frame, &mut rng).unwrap()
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

criterion_group!(benches, steps);
criterion_main!(benches);
