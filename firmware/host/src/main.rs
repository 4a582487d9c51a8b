//! `lumped-firmware-host BLOB`: the firmware's loop on the host, with the
//! same libm (lumped's `libm-force`), printing the same lines.

use lumped::blob::Blob;
use lumped::{DhChain, Frame, Tracker};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const N: usize = 256;
const S: usize = 4;

fn main() {
    let path = std::env::args().nth(1).expect("usage: lumped-firmware-host BLOB");
    let bytes = std::fs::read(&path).expect("read blob");
    let blob = Blob::parse(&bytes).expect("bad sequence blob");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(blob.seed);
    let mut tracker = Box::new(
        Tracker::<f32, DhChain<f32>, N, S>::with_particles(blob.scene().unwrap(), blob.config().unwrap(), blob.particles, &mut rng)
            .expect("setup"),
    );
    for (i, frame) in blob.frames::<f32>().enumerate() {
        let f = frame.expect("bad frame");
        let obs = f.observations();
        tracker.step(&Frame { joints: &f.joints, camera_joints: &[], cameras: &obs }, &mut rng).expect("frame refused");
        let l = tracker.estimate().lumped.map(f32::to_bits);
        println!("frame {} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x}", i, l[0], l[1], l[2], l[3], l[4], l[5]);
    }
}
