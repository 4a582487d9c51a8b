//! Time of one tracker step (predict + update + estimate) on the sample
//! sequences' frames, per configuration and precision; and of one corrected
//! pose at the controller's rate (`Corrector`, no step).
//!
//! `cargo bench -p lumped-tools --bench step` (`-- pose` for the poses alone,
//! `-- tools` for two tools under one camera stepped together)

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

/// Two PSMs under one camera (the simulator's two-PSM scene, every
/// detection unlabelled), N = 1000 per tool: one frame of a `multi::Tools`
/// each tool as if alone (every detection to both), routed by the tools'
/// estimates, and routed with the camera's shake shared. Routed / alone is
/// what the routing costs.
fn bench_tools(c: &mut Criterion, eye_in_hand: bool) {
    use lumped::multi::{Tool, Together, Tools};
    use lumped::{CameraObservations, Frame};
    let seq = lumped_tools::sim::two_psm::simulate(&lumped_tools::sim::dvrk::Params::paper(), eye_in_hand, 1, 140);
    let scene = if eye_in_hand { "two_psm_eye_in_hand" } else { "two_psm" };
    let mut g = c.benchmark_group("tools");
    g.sample_size(20);
    for (name, together) in [("alone", Together::ALONE), ("routed", Together::ROUTED), ("shared", Together::SHARED)] {
        let mut tools: Box<Tools<Tracker<f64, DhChain<f64>, 1000, 16>, Xoshiro256PlusPlus, 3>> = Box::new(Tools::new(together));
        for k in 0..2 {
            let view = lumped_tools::multi_replay::tool_sequence(&seq, k).unwrap();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(lumped_tools::multi_replay::tool_seed(1, k));
            let tracker = Tracker::new(view.scene().unwrap(), view.config(Mode::LumpedJoints).unwrap(), &mut rng).unwrap();
            tools.add(Tool { tracker, rng }).ok().unwrap();
        }
        let mut i = 0;
        g.bench_function(BenchmarkId::new(name, scene), |b| {
            b.iter(|| {
                // Forwards then backwards through the sequence (no jump in
                // the readings when it starts again).
                let n = seq.frames.len();
                let j = i % (2 * n - 2);
                let f = &seq.frames[if j < n { j } else { 2 * n - 2 - j }];
                i += 1;
                let frames: Vec<Frame<f64>> = f.tools.iter().map(|t| Frame { joints: &t.joints, camera_joints: &f.camera_joints, cameras: &[], time: None }).collect();
                let unlabelled: Vec<_> = f.points.iter().zip(&f.edges).map(|(p, e)| CameraObservations { points: p, edges: e, keypoints: &[] }).collect();
                tools.step(&frames, &unlabelled, |_, r| assert!(r.is_ok())).unwrap()
            })
        });
    }
    g.finish();
}

fn several_tools(c: &mut Criterion) {
    bench_tools(c, false);
    bench_tools(c, true);
}

criterion_group!(benches, steps, poses, several_tools);
criterion_main!(benches);
