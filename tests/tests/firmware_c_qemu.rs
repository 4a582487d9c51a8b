//! The C firmware (firmware/c): `liblumped_ffi.a` built `no_std` for
//! thumbv7em-none-eabihf, linked by arm-none-eabi-gcc with a C `main` that
//! runs the tracker through the C ABI in a static buffer, on QEMU's
//! Cortex-M4F board. Its estimates equal the host twin's f64 replay of the
//! same scene bit for bit: the C source and the blob hold the same
//! f32-rounded inputs (`lumped_tools::blob`), both sides use the libm crate
//! (the `no_std` build has no other; the host twin forces it), and f64
//! arithmetic is IEEE on both.
//!
//! The library is built with `panic-never`: its panic handler calls a symbol
//! that exists nowhere, so the firmware links only if no panic path survives
//! in the code the C `main` reaches (the whole C ABI it calls).

use lumped::Mode;
use lumped_tests::sequence;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A command free of this test's cargo environment.
fn clean(program: &str) -> Command {
    let mut c = Command::new(program);
    for (k, _) in std::env::vars() {
        if k.starts_with("CARGO_") && k != "CARGO_HOME" {
            c.env_remove(k);
        }
    }
    c
}

fn ok(o: std::process::Output, what: &str) -> String {
    assert!(o.status.success(), "{what} failed:\n{}\n{}", String::from_utf8_lossy(&o.stderr), String::from_utf8_lossy(&o.stdout));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn c_firmware_on_qemu_matches_the_host_bit_for_bit() {
    let seq = sequence("psm_stationary_seed1");
    let (frames, particles, seed) = (12, 64, 11);
    let dir = std::env::temp_dir().join(format!("lumped-c-firmware-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let blob = dir.join("sequence.bin");
    std::fs::write(&blob, lumped_tools::blob::encode(&seq, Mode::LumpedJoints, particles, seed, frames).unwrap()).unwrap();
    std::fs::write(dir.join("sequence.h"), lumped_tools::blob::c_source(&seq, Mode::LumpedJoints, particles, seed, frames).unwrap()).unwrap();

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    ok(
        clean(&cargo)
            .current_dir(root())
            .args(["build", "-p", "lumped-ffi", "--release", "--no-default-features", "--features", "panic-never"])
            .args(["--target", "thumbv7em-none-eabihf"])
            .output()
            .unwrap(),
        "no_std liblumped_ffi.a build",
    );
    let lib = root().join("target/thumbv7em-none-eabihf/release/liblumped_ffi.a");
    let elf = dir.join("c-firmware.elf");
    let link = Command::new("arm-none-eabi-gcc")
            .args(["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-O2", "-std=c11"])
            .args(["-Wall", "-Wextra", "-Werror", "-ffreestanding", "-nostdlib", "-Wl,--gc-sections"])
            .arg("-I")
            .arg(root().join("include"))
            .arg("-I")
            .arg(&dir)
            .arg("-T")
            .arg(root().join("firmware/c/link.ld"))
            .arg(root().join("firmware/c/startup.c"))
            .arg(root().join("firmware/c/main.c"))
            .arg(&lib)
            .args(["-lgcc", "-o"])
            .arg(&elf)
            .output()
            .unwrap();
    let stderr = String::from_utf8_lossy(&link.stderr);
    assert!(
        !stderr.contains("lumped_panic_is_reachable"),
        "a panic path is reachable from the C ABI (scripts/panic_sites.sh lists them by source line):\n{stderr}"
    );
    ok(link, "arm-none-eabi-gcc");
    let device = ok(
        Command::new("timeout")
            .args(["300", "qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic"])
            .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
            .arg(&elf)
            .output()
            .unwrap(),
        "qemu",
    );
    assert!(device.lines().any(|l| l.ends_with(" tracker bytes")), "{device}");
    let host = ok(
        clean(&cargo)
            .current_dir(root().join("firmware"))
            .args(["run", "--release", "-q", "-p", "lumped-firmware-host", "--", "--f64"])
            .arg(&blob)
            .env("LUMPED_BLOB", &blob)
            .output()
            .unwrap(),
        "host twin (f64)",
    );
    let estimates: Vec<&str> = device.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(estimates.len(), frames, "{device}");
    assert_eq!(host.lines().count(), frames);
    for (d, h) in estimates.iter().zip(host.lines()) {
        assert_eq!(*d, h, "C firmware and host differ");
    }
}
