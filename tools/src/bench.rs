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
use crate::replay::HOST_STATE;
use lumped::OwnedFrame;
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
    let inputs: Vec<OwnedFrame<T>> =
        seq.frames.iter().map(|f| f.owned(cameras)).collect::<Result<_, _>>().map_err(|e| e.to_string())?;
    if inputs.is_empty() {
        return Err("the sequence has no frames".into());
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut tracker = HeapTracker::<T, DhChain<T>, HOST_STATE>::on_heap(scene, config, n, &mut rng).map_err(|e| format!("{e:?}"))?;
    let mut frames = Vec::with_capacity(steps);
    let mut flops = 0usize;
    for i in 0..warm + steps {
        let f = &inputs[i % inputs.len()];
        let before = lumped::flops::count();
        let start = Instant::now();
        f.with(|frame| tracker.step(frame, &mut rng)).map_err(|e| format!("frame {i}: {e:?}"))?;
        let dt = start.elapsed().as_secs_f64();
        if i >= warm {
            frames.push(dt);
            flops += lumped::flops::count() - before;
        }
    }
    let flops_per_frame = lumped::flops::ENABLED.then(|| flops as f64 / steps.max(1) as f64);
    Ok(Timing { frames, flops_per_frame })
}

/// One core's vector floating-point throughput, per precision.
#[derive(Debug, Clone, Copy)]
pub struct Peak {
    /// f64 operations per second.
    pub f64: f64,
    /// f32 operations per second.
    pub f32: f64,
    /// The instruction set the kernel ran in.
    pub isa: &'static str,
}

/// One core's vector floating-point throughput (operations per second):
/// twelve independent chains of fused multiply-adds, written with the
/// processor's vector intrinsics in the widest SIMD it has (AVX-512, else
/// AVX2 with FMA), two operations per multiply-add and lane. Twelve chains
/// cover the multiply-add's latency on both ports, so this is the peak: a
/// ceiling the step's code, which must also load, compare and branch,
/// cannot reach. (A version in plain Rust lane loops was not vectorised by
/// the compiler and measured 5.4 Gflop/s, an eighth of the f64 peak.)
pub fn fma_throughput() -> Peak {
    // Multiply-adds per chain and run.
    const ROUNDS: usize = 2_000_000;
    #[cfg(target_arch = "x86_64")]
    mod x86 {
        use std::arch::x86_64::*;
        macro_rules! chains {
            ($name:ident, $feat:literal, $ty:ty, $set1:ident, $fma:ident, $add:ident, $store:ident, $el:ty, $lanes:expr) => {
                #[target_feature(enable = $feat)]
                pub fn $name(seed: $el, rounds: usize) -> $el {
                    let (a, b) = ($set1(std::hint::black_box(0.999_999 as $el)), $set1(std::hint::black_box(1e-7 as $el)));
                    let mut acc: [$ty; 12] = [$set1(seed); 12];
                    for _ in 0..rounds {
                        for x in acc.iter_mut() {
                            *x = $fma(*x, a, b);
                        }
                    }
                    let mut s = acc[0];
                    for x in &acc[1..] {
                        s = $add(s, *x);
                    }
                    let mut out = [0 as $el; $lanes];
                    // SAFETY: `out` has the vector's size.
                    unsafe { $store(out.as_mut_ptr(), s) };
                    out.iter().sum()
                }
            };
        }
        chains!(f64_512, "avx512f", __m512d, _mm512_set1_pd, _mm512_fmadd_pd, _mm512_add_pd, _mm512_storeu_pd, f64, 8);
        chains!(f32_512, "avx512f", __m512, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_add_ps, _mm512_storeu_ps, f32, 16);
        chains!(f64_256, "avx2,fma", __m256d, _mm256_set1_pd, _mm256_fmadd_pd, _mm256_add_pd, _mm256_storeu_pd, f64, 4);
        chains!(f32_256, "avx2,fma", __m256, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_add_ps, _mm256_storeu_ps, f32, 8);
    }
    // Operations per second of `run(seed)` doing `ops` operations: best of
    // five (the machine is shared; the peak is what it can do).
    let best = |ops: f64, run: &dyn Fn(f64)| {
        let mut best = 0.0f64;
        for k in 0..5 {
            let start = Instant::now();
            run(1.0 + k as f64);
            best = best.max(ops / start.elapsed().as_secs_f64());
        }
        best
    };
    let ops = |lanes: usize| (2 * 12 * lanes * ROUNDS) as f64;
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has the features (checked above).
            let f64 = best(ops(8), &|s| { std::hint::black_box(unsafe { x86::f64_512(s, ROUNDS) }); });
            let f32 = best(ops(16), &|s| { std::hint::black_box(unsafe { x86::f32_512(s as f32, ROUNDS) }); });
            return Peak { f64, f32, isa: "AVX-512" };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the processor has the features (checked above).
            let f64 = best(ops(4), &|s| { std::hint::black_box(unsafe { x86::f64_256(s, ROUNDS) }); });
            let f32 = best(ops(8), &|s| { std::hint::black_box(unsafe { x86::f32_256(s as f32, ROUNDS) }); });
            return Peak { f64, f32, isa: "AVX2+FMA" };
        }
    }
    // No vector kernel for this processor: scalar multiply-adds.
    let scalar = |s: f64| {
        let mut acc = [s; 12];
        for _ in 0..ROUNDS {
            for x in acc.iter_mut() {
                *x = x.mul_add(std::hint::black_box(0.999_999), 1e-7);
            }
        }
        std::hint::black_box(acc);
    };
    let f64 = best(ops(1), &scalar);
    Peak { f64, f32: f64, isa: "scalar" }
}
