//! The step's speed, as `lumped bench` reports it: time per frame and per
//! particle on the sample sequences, for every configuration, camera case,
//! precision and particle count, with the spread over frames; two threads
//! against one; and the *limit ratio*: the measured time against the time
//! the step's floating-point operations (counted by construction, see
//! `lumped::flops`) would take at one core's measured vector throughput.
//!
//! Timing is wall-clock per step on a machine that may be shared: each case
//! reports the median over its timed frames and the 10th-90th percentile
//! range. Compare builds in one run, not against numbers from another day.

use crate::format::Sequence;
use crate::replay::{FrameInput, HOST_STATE};
use lumped::filter::Frame;
use lumped::{DhChain, HeapTracker, Mode, Real};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::time::Instant;

/// One measured case.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Seconds per timed frame.
    pub frames: Vec<f64>,
    /// Floating-point operations per frame, if this build counts them
    /// (`flops` feature), averaged over the timed frames.
    pub flops_per_frame: Option<f64>,
}

impl Timing {
    /// The `q`-quantile of the frame times (seconds).
    pub fn quantile(&self, q: f64) -> f64 {
        let mut v = self.frames.clone();
        v.sort_by(|a, b| a.total_cmp(b));
        if v.is_empty() {
            return f64::NAN;
        }
        let at = (q * (v.len() - 1) as f64).round() as usize;
        v[at.min(v.len() - 1)]
    }
}

/// Frames to run before timing (the filter converges; the first frame,
/// with its several tries per particle, is not a typical step), and frames
/// to time, for `n` particles: fewer at large `n` so a case takes seconds.
pub fn frame_counts(n: usize) -> (usize, usize) {
    match n {
        0..=2000 => (30, 60),
        2001..=20000 => (10, 20),
        _ => (3, 6),
    }
}

/// Times `steps` of a tracker with `n` particles on `seq` (in f32 when
/// `single`, else f64), after `warm` untimed frames; frames repeat from the
/// start if the sequence is short. Not generic on purpose: the program
/// calling it would otherwise compile the whole filter again.
pub fn time_steps(seq: &Sequence, mode: Mode, single: bool, n: usize, threads: usize, warm: usize, steps: usize) -> Result<Timing, String> {
    if single {
        time_steps_in::<f32>(seq, mode, n, threads, warm, steps)
    } else {
        time_steps_in::<f64>(seq, mode, n, threads, warm, steps)
    }
}

fn time_steps_in<T: Real + Default>(seq: &Sequence, mode: Mode, n: usize, threads: usize, warm: usize, steps: usize) -> Result<Timing, String> {
    let scene = seq.scene::<T>().map_err(|e| e.to_string())?;
    let mut config = seq.config::<T>(mode).map_err(|e| e.to_string())?;
    config.threads = threads;
    let cameras = seq.header.cameras.len();
    let inputs: Vec<FrameInput<T>> = seq.frames.iter().map(|f| FrameInput::of(f, cameras)).collect();
    if inputs.is_empty() {
        return Err("the sequence has no frames".into());
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut tracker = HeapTracker::<T, DhChain<T>, HOST_STATE>::on_heap(scene, config, n, &mut rng).map_err(|e| format!("{e:?}"))?;
    let mut frames = Vec::with_capacity(steps);
    let mut flops = 0usize;
    for i in 0..warm + steps {
        let f = &inputs[i % inputs.len()];
        let obs = f.observations();
        let frame = Frame { joints: &f.joints, camera_joints: &f.camera_joints, cameras: &obs };
        let before = lumped::flops::count();
        let start = Instant::now();
        tracker.step(&frame, &mut rng).map_err(|e| format!("frame {i}: {e:?}"))?;
        let dt = start.elapsed().as_secs_f64();
        if i >= warm {
            frames.push(dt);
            flops += lumped::flops::count() - before;
        }
    }
    let flops_per_frame = lumped::flops::ENABLED.then(|| flops as f64 / steps.max(1) as f64);
    Ok(Timing { frames, flops_per_frame })
}

/// One core's vector floating-point throughput (operations per second):
/// independent chains of fused multiply-adds on lane vectors, in the widest
/// SIMD this processor has (the same run-time choice the step makes), two
/// operations per multiply-add. A ceiling the step's code, which has no
/// fused operations and must also load, compare and branch, cannot reach.
pub fn fma_throughput() -> f64 {
    const CHAINS: usize = 8;
    const LANES: usize = 8;
    const ROUNDS: usize = 20_000_000;
    #[inline(always)]
    fn kernel(seed: f64) -> f64 {
        let mut acc = [[seed; LANES]; CHAINS];
        let (a, b) = (std::hint::black_box(0.999_999_9), std::hint::black_box(1e-7));
        for _ in 0..ROUNDS / LANES / CHAINS {
            for c in acc.iter_mut() {
                for x in c.iter_mut() {
                    *x = x.mul_add(a, b);
                }
            }
        }
        acc.iter().flatten().sum()
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,fma")]
    fn avx512(seed: f64) -> f64 {
        kernel(seed)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn avx2(seed: f64) -> f64 {
        kernel(seed)
    }
    let run = |seed: f64| -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the processor has the features.
                return unsafe { avx512(seed) };
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the processor has the features.
                return unsafe { avx2(seed) };
            }
        }
        kernel(seed)
    };
    // Best of five (the machine is shared; the peak is what it can do).
    let mut best = 0.0f64;
    for k in 0..5 {
        let start = Instant::now();
        std::hint::black_box(run(std::hint::black_box(1.0 + k as f64)));
        let s = start.elapsed().as_secs_f64();
        best = best.max(2.0 * (ROUNDS / LANES / CHAINS * LANES * CHAINS) as f64 / s);
    }
    best
}
