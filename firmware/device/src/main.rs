//! The tracker on a Cortex-M4F: decodes the sequence blob kept in its own
//! flash region (`BLOB` in memory.x, written apart from the program, so one
//! build runs any blob),
//! tracks it in f32 in fixed memory (the tracker is a static, built in
//! place by `Tracker::init_in`, so it lives in `.bss` and never on the
//! stack), and
//! prints each frame's Lumped Error as the bits of its six f32s over
//! semihosting, the same lines the host replay prints.
#![no_std]
#![no_main]

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use lumped::blob::Blob;
use core::mem::MaybeUninit;
use lumped::{DhChain, Tracker};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

extern "C" {
    /// The blob region's bounds (memory.x). The blob says its own length;
    /// what follows it in the region is never read.
    static __lumped_blob_start: u8;
    static __lumped_blob_end: u8;
}

/// The blob region as bytes.
fn sequence() -> &'static [u8] {
    // SAFETY: the two symbols bound one region of readable memory (memory.x),
    // which nothing writes while the firmware runs. The compiler knows
    // nothing of its contents: they come from outside the program.
    unsafe {
        let start = core::ptr::addr_of!(__lumped_blob_start);
        let end = core::ptr::addr_of!(__lumped_blob_end);
        core::slice::from_raw_parts(start, (end as usize).saturating_sub(start as usize))
    }
}

// Particle capacity `N` (the blob's count may be less), set at build time.
include!(concat!(env!("OUT_DIR"), "/capacity.rs"));
/// Joint-error capacity: Lumped Error + Observable Joints on the PSM needs
/// 3, and 7 with the camera on the ECM (its 4 reading-noise states).
const S: usize = 8;

type Tracker32 = Tracker<f32, DhChain<f32>, N, S>;

/// Stack measured by painting: this far below the entry stack pointer is
/// filled with a pattern before the run, and the deepest overwritten word
/// after it gives the peak. Far more than the firmware uses, far less than
/// the board's 4 MiB of RAM.
const PAINT: usize = 512 * 1024;
const PATTERN: u32 = 0xDEAD_BEEF;

/// Paints the unused stack below the current stack pointer.
#[inline(never)]
fn paint_stack() -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    // Leave this function's own frame (and some margin) alone.
    let top = sp - 256;
    for a in (top - PAINT..top).step_by(4) {
        // SAFETY: below the live stack, inside the board's RAM (stack at the
        // top of 4 MiB, `.bss`/`.data` at the bottom); nothing lives there yet.
        unsafe { core::ptr::write_volatile(a as *mut u32, PATTERN) };
    }
    top
}

/// Bytes of stack used since `paint_stack` returned `top`.
fn stack_peak(top: usize) -> usize {
    let mut a = top - PAINT;
    // SAFETY: the region painted above, read back.
    while a < top && unsafe { core::ptr::read_volatile(a as *const u32) } == PATTERN {
        a += 4;
    }
    top - a
}

#[entry]
fn main() -> ! {
    // cortex-m-rt hands the entry's `static mut`s over as `&'static mut`.
    static mut TRACKER: MaybeUninit<Tracker32> = MaybeUninit::uninit();
    let top = paint_stack();
    let result = run(TRACKER);
    hprintln!("stack_peak_bytes {}", stack_peak(top));
    let code = match result {
        Ok(()) => debug::EXIT_SUCCESS,
        Err(e) => {
            hprintln!("error: {}", e);
            debug::EXIT_FAILURE
        }
    };
    debug::exit(code);
    loop {}
}

/// The whole run, in a frame of its own below `main`'s, so that the
/// painted region sees all of it.
#[inline(never)]
fn run(slot: &'static mut MaybeUninit<Tracker32>) -> Result<(), &'static str> {
    // SysTick as a free-running 24-bit down-counter on the core clock. Under
    // QEMU with `-icount shift=0` virtual time advances one nanosecond per
    // instruction, so its ticks count instructions (calibrated below against
    // a loop of known length); on hardware they count cycles.
    let mut p = cortex_m::Peripherals::take().ok_or("peripherals taken")?;
    p.SYST.set_clock_source(SystClkSource::Core);
    p.SYST.set_reload(0x00FF_FFFF);
    p.SYST.clear_current();
    p.SYST.enable_counter();
    let loops = 1_000_000u32;
    let t0 = SYST::get_current();
    count_down(loops);
    let t1 = SYST::get_current();
    hprintln!("calibration {} instructions {} ticks", 3 * loops, t0.wrapping_sub(t1) & 0x00FF_FFFF);
    let blob = Blob::parse_prefix(sequence()).map_err(|_| "bad sequence blob")?;
    let scene = blob.scene::<f32>().map_err(|_| "bad scene")?;
    let config = blob.config::<f32>().map_err(|_| "bad settings")?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(blob.seed);
    let tracker = Tracker32::init_in(slot, scene, config, blob.particles, &mut rng)
        .map_err(|_| "the tracker rejected the scene")?;
    for (i, frame) in blob.frames::<f32>().enumerate() {
        let f = frame.map_err(|_| "bad frame")?;
        let (stepped, t0, t1) = f.with(|frame| {
            let t0 = SYST::get_current();
            let stepped = tracker.step(frame, &mut rng);
            (stepped, t0, SYST::get_current())
        });
        stepped.map_err(|_| "frame refused")?;
        hprintln!("ticks {}", t0.wrapping_sub(t1) & 0x00FF_FFFF);
        let l = tracker.estimate().lumped.map(f32::to_bits);
        hprintln!("frame {} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x}", i, l[0], l[1], l[2], l[3], l[4], l[5]);
    }
    Ok(())
}

/// Exactly three instructions per iteration (nop, subs, bne).
#[inline(never)]
fn count_down(n: u32) {
    // SAFETY: a register-only loop; no memory is touched.
    unsafe {
        core::arch::asm!("2:", "nop", "subs {0}, {0}, #1", "bne 2b", inout(reg) n => _, options(nomem, nostack));
    }
}

#[cfg(not(feature = "panic-never"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    hprintln!("panic");
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}

/// The no-panic proof (feature `panic-never`): the handler calls a function
/// that exists nowhere, so the link fails while any panic path survives the
/// optimiser.
#[cfg(feature = "panic-never")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    extern "Rust" {
        fn lumped_panic_is_reachable() -> !;
    }
    // SAFETY: never called in a build that links.
    unsafe { lumped_panic_is_reachable() }
}
