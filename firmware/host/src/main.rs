//! `lumped-firmware-host [--f64] BLOB`: the firmware's loop on the host,
//! with the same libm (lumped's `libm-force`), printing the same lines.
//! Default f32, as the Rust firmware and the C firmware's embedded build
//! run; `--f64` as the C firmware's f64 build runs: lines `frame i` and the
//! bits of the six Lumped Error entries.

use lumped::blob::Blob;
use lumped::{DhChain, Real, Tracker};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const N: usize = 256;
/// As the device's capacity (room for the eye-in-hand scenes).
const S: usize = 8;

fn run<T: Real>(blob: &Blob<'_>, bits: impl Fn(T) -> String) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(blob.seed);
    let mut tracker = Box::new(
        Tracker::<T, DhChain<T>, N, S>::with_particles(blob.scene().unwrap(), blob.config().unwrap(), blob.particles, &mut rng)
            .expect("setup"),
    );
    for (i, frame) in blob.frames::<T>().enumerate() {
        let f = frame.expect("bad frame");
        f.with(|frame| tracker.step(frame, &mut rng)).expect("frame refused");
        let l: Vec<String> = tracker.estimate().lumped.iter().map(|&x| bits(x)).collect();
        println!("frame {} {}", i, l.join(" "));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let wide = args.iter().any(|a| a == "--f64");
    let path = args.iter().find(|a| !a.starts_with("--")).expect("usage: lumped-firmware-host [--f64] BLOB");
    let bytes = std::fs::read(path).expect("read blob");
    let blob = Blob::parse(&bytes).expect("bad sequence blob");
    if wide {
        run::<f64>(&blob, |x| format!("{:016x}", x.to_bits()));
    } else {
        run::<f32>(&blob, |x| format!("{:08x}", x.to_bits()));
    }
}
