//! The firmware (firmware/device) on QEMU's Cortex-M4F board gives the
//! host's f32 estimates bit for bit: both decode the same flash blob and use
//! the same libm (lumped's `libm-force`), and f32 arithmetic is IEEE on both.
//! It is built with `panic-never`, so it links only if no panic path is
//! reachable in it.

use lumped::Mode;
use lumped_tests::firmware::{self, run_on_qemu, succeeded};
use lumped_tests::sequence;
use std::path::{Path, PathBuf};

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware")
}

/// Cargo in the firmware workspace, with the blob to build in.
fn cargo(args: &[&str], blob: &Path) -> std::process::Output {
    firmware::cargo().current_dir(firmware_dir()).args(args).env("LUMPED_BLOB", blob).output().unwrap()
}

/// Builds the firmware around the blob of `stem`'s first 12 frames, runs it
/// on QEMU, and requires the host twin's output bit for bit.
fn matches_the_host(stem: &str) {
    let seq = sequence(stem);
    let frames = 12;
    let bytes = lumped_tools::blob::encode(&seq, Mode::LumpedJoints, 64, 11, frames).unwrap();
    let dir = std::env::temp_dir().join(format!("lumped-firmware-{stem}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let blob = dir.join("sequence.bin");
    std::fs::write(&blob, &bytes).unwrap();

    let build = cargo(&["build", "--release", "-p", "lumped-firmware", "--features", "panic-never", "--target", "thumbv7em-none-eabihf"], &blob);
    assert!(
        !String::from_utf8_lossy(&build.stderr).contains("lumped_panic_is_reachable"),
        "a panic path is reachable in the firmware (the same check for the C firmware: scripts/panic_sites.sh):\n{}",
        String::from_utf8_lossy(&build.stderr)
    );
    succeeded(&build, "firmware build");
    let elf = firmware_dir().join("target/thumbv7em-none-eabihf/release/lumped-firmware");
    let device = run_on_qemu(&elf);
    // The host package builds for the host (the firmware workspace sets no default target).
    let host = succeeded(&cargo(&["run", "--release", "-q", "-p", "lumped-firmware-host", "--", blob.to_str().unwrap()], &blob), "host replay");
    assert_eq!(host.lines().count(), frames);
    let estimates: Vec<&str> = device.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(estimates.len(), frames, "{device}");
    for (d, h) in estimates.iter().zip(host.lines()) {
        assert_eq!(*d, h, "device and host differ ({stem})");
    }
    // The device also reports its stack and per-frame SysTick counts.
    assert!(device.lines().any(|l| l.starts_with("stack_peak_bytes ")), "{device}");
    assert_eq!(device.lines().filter(|l| l.starts_with("ticks ")).count(), frames);
}

/// One test, so that the two builds of the one firmware crate do not run at once.
#[test]
fn firmware_on_qemu_matches_the_host_bit_for_bit() {
    // A stationary camera, then the camera on the ECM with its reading noise.
    matches_the_host("psm_stationary_seed1");
    matches_the_host("psm_eye_in_hand_seed1");
}
