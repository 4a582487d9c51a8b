//! The firmware (firmware/device) on QEMU's Cortex-M4F board gives the
//! host's f32 estimates bit for bit: both decode the same flash blob and use
//! the same libm (lumped's `libm-force`), and f32 arithmetic is IEEE on both.
//! One build runs both scenes: the blob is written to the firmware's blob
//! region at run time, as a flash tool would. It is built with `panic-never`, so it links only if no panic path is
//! reachable in it. The build has feature `guide` (the firmware's default,
//! named so that the test does not depend on it), so each scene runs twice, with the
//! plain walk (the default blob) and with the guided walk
//! (`lumped::filter::guide`, `encode_guided`), against a twin with the
//! same feature: the guide is panic-free and bit-exact on the device too.
//! (One build: a second, without the feature, would double the test's
//! time; the C firmware's test links the core without it, panic-free.)

use lumped::Mode;
use lumped_tests::firmware::{self, run_on_qemu, succeeded};
use lumped_tests::sequence;
use std::path::{Path, PathBuf};

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware")
}

/// Cargo in the firmware workspace.
fn cargo(args: &[&str]) -> std::process::Output {
    firmware::cargo().current_dir(firmware_dir()).args(args).output().unwrap()
}

/// Builds the firmware once (it reads its blob from its own flash region,
/// so one build runs every scene).
fn build() -> PathBuf {
    let build = cargo(&["build", "--release", "-p", "lumped-firmware", "--features", "panic-never,guide", "--target", "thumbv7em-none-eabihf"]);
    assert!(
        !String::from_utf8_lossy(&build.stderr).contains("lumped_panic_is_reachable"),
        "a panic path is reachable in the firmware (the same check for the C firmware: scripts/panic_sites.sh):\n{}",
        String::from_utf8_lossy(&build.stderr)
    );
    succeeded(&build, "firmware build");
    firmware_dir().join("target/thumbv7em-none-eabihf/release/lumped-firmware")
}

/// Runs the firmware on QEMU with the blob of `stem`'s first 12 frames in
/// its blob region (with the header's guided walk if `guided`), and
/// requires the host twin's output bit for bit.
fn matches_the_host(elf: &Path, stem: &str, guided: bool) {
    // (The twin has feature `guide` too: a plain-walk blob runs the same
    // code with it as without, the guide being off.)
    let seq = sequence(stem);
    let frames = 12;
    let encode = if guided { lumped_tools::blob::encode_guided } else { lumped_tools::blob::encode };
    let bytes = encode(&seq, Mode::LumpedJoints, 64, 11, frames).unwrap();
    let dir = std::env::temp_dir().join(format!("lumped-firmware-{stem}-{guided}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let blob = dir.join("sequence.bin");
    std::fs::write(&blob, &bytes).unwrap();

    let device = run_on_qemu(elf, Some(&blob));
    // The host package builds for the host (the firmware workspace sets no default target).
    let twin = ["run", "--profile", "twin", "-q", "-p", "lumped-firmware-host", "--features", "guide", "--", blob.to_str().unwrap()];
    let host = succeeded(&cargo(&twin), "host replay");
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

/// One test: one build for both scenes and both walks.
#[test]
fn firmware_on_qemu_matches_the_host_bit_for_bit() {
    let elf = build();
    // Without a blob in its region the firmware says so and fails.
    let empty = firmware::qemu_output(&elf, None);
    assert!(!empty.status.success() && String::from_utf8_lossy(&empty.stdout).contains("bad sequence blob"), "{empty:?}");
    // A stationary camera, then the camera on the ECM with its reading
    // noise; the plain walk, then the guided walk.
    for guided in [false, true] {
        matches_the_host(&elf, "psm_stationary_seed1", guided);
        matches_the_host(&elf, "psm_eye_in_hand_seed1", guided);
    }
}
