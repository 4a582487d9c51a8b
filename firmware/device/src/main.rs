//! The tracker on a Cortex-M4F: decodes the sequence blob kept in flash,
//! tracks it in f32 in fixed memory (the tracker is one stack value), and
//! prints each frame's Lumped Error as the bits of its six f32s over
//! semihosting, the same lines the host replay prints.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use lumped::blob::Blob;
use lumped::{DhChain, Frame, Tracker};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

static SEQUENCE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/sequence.bin"));

/// Particle capacity (the blob's count may be less) and joint-error capacity.
const N: usize = 256;
const S: usize = 4;

#[entry]
fn main() -> ! {
    let code = match run() {
        Ok(()) => debug::EXIT_SUCCESS,
        Err(e) => {
            hprintln!("error: {}", e);
            debug::EXIT_FAILURE
        }
    };
    debug::exit(code);
    loop {}
}

fn run() -> Result<(), &'static str> {
    let blob = Blob::parse(SEQUENCE).map_err(|_| "bad sequence blob")?;
    let scene = blob.scene::<f32>().map_err(|_| "bad scene")?;
    let config = blob.config::<f32>().map_err(|_| "bad settings")?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(blob.seed);
    let mut tracker = Tracker::<f32, DhChain<f32>, N, S>::with_particles(scene, config, blob.particles, &mut rng)
        .map_err(|_| "the tracker rejected the scene")?;
    for (i, frame) in blob.frames::<f32>().enumerate() {
        let f = frame.map_err(|_| "bad frame")?;
        let obs = f.observations();
        tracker
            .step(&Frame { joints: &f.joints, camera_joints: &[], cameras: &obs }, &mut rng)
            .map_err(|_| "frame refused")?;
        let l = tracker.estimate().lumped.map(f32::to_bits);
        hprintln!("frame {} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x}", i, l[0], l[1], l[2], l[3], l[4], l[5]);
    }
    Ok(())
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    hprintln!("panic");
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
