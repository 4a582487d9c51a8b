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
//! that exists nowhere, and every C ABI function is kept in the link, so the
//! firmware links only if no panic path survives anywhere in the C ABI.
//!
//! Two builds: the library's f64 arithmetic with the plain walk (against
//! the twin in f64), and the firmware variant (feature `embedded`: f32, 256
//! particles, the guided walk) against the twin in f32.

use lumped::Mode;
use lumped_tests::firmware::{self, run_on_qemu, succeeded};
use lumped_tests::sequence;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The C firmware's build: the library's features and the C define that
/// selects the matching header constants.
#[derive(Clone, Copy)]
enum Variant {
    /// f64, capacity 2048 (the hosted library's arithmetic).
    Double,
    /// f32, capacity 256 (feature `embedded`, `LUMPED_EMBEDDED`).
    Embedded,
}

/// Builds and runs the C firmware; returns its output and the host twin's
/// estimates as the bits of doubles.
fn run(variant: Variant) -> (String, Vec<String>) {
    let seq = sequence("psm_stationary_seed1");
    let (frames, particles, seed) = (12, 64, 11);
    let name = match variant {
        Variant::Double => "double",
        Variant::Embedded => "embedded",
    };
    let dir = std::env::temp_dir().join(format!("lumped-c-firmware-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let blob = dir.join("sequence.bin");
    // The twin's blob in the C library's precision (the C source carries
    // the sequence's doubles, which the library converts as the blob's
    // encoder does).
    // The embedded variant has the guided walk (feature `guide`, part of
    // `embedded`) and runs the header's; the f64 one the plain walk.
    let (bytes, source) = match variant {
        Variant::Double => (
            lumped_tools::blob::encode_in::<f64>(&seq, Mode::LumpedJoints, particles, seed, frames),
            lumped_tools::blob::c_source(&seq, Mode::LumpedJoints, particles, seed, frames),
        ),
        Variant::Embedded => (
            lumped_tools::blob::encode_guided(&seq, Mode::LumpedJoints, particles, seed, frames),
            lumped_tools::blob::c_source_guided(&seq, Mode::LumpedJoints, particles, seed, frames),
        ),
    };
    std::fs::write(&blob, bytes.unwrap()).unwrap();
    let source = source.unwrap();
    assert_eq!(source.contains("c->guided_walk = 1;"), matches!(variant, Variant::Embedded));
    std::fs::write(dir.join("sequence.h"), source).unwrap();

    let (features, define) = match variant {
        Variant::Double => ("panic-never", None),
        Variant::Embedded => ("panic-never,embedded", Some("-DLUMPED_EMBEDDED")),
    };
    // The workspace's own target directory, whose thumbv7em dependencies
    // scripts/test.sh has built already (the f64 variant itself too: its
    // build here then does nothing); the features change only lumped-ffi,
    // so the other variant rebuilds that crate alone. One test runs both
    // variants in turn, each linked right after its build.
    succeeded(
        &firmware::cargo()
            .current_dir(root())
            .args(["build", "-p", "lumped-ffi", "--release", "--no-default-features", "--features", features])
            .args(["--target", "thumbv7em-none-eabihf"])
            .output()
            .unwrap(),
        "no_std liblumped_ffi.a build",
    );
    let lib = root().join("target/thumbv7em-none-eabihf/release/liblumped_ffi.a");
    let elf = dir.join("c-firmware.elf");
    // Every function of the C ABI stays in the link (-u), so the
    // panic-never check covers all of it, not only what main.c calls.
    let header = std::fs::read_to_string(root().join("include/lumped.h")).unwrap();
    let exports: Vec<String> = header
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| w.starts_with("lumped_"))
        .map(|w| format!("-Wl,-u,{w}"))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert!(exports.len() > 20, "{exports:?}");
    let link = Command::new("arm-none-eabi-gcc")
        .args(["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-O2", "-std=c11"])
        .args(["-Wall", "-Wextra", "-Werror", "-ffreestanding", "-nostdlib", "-Wl,--gc-sections"])
        .args(define)
        .args(&exports)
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
    succeeded(&link, "arm-none-eabi-gcc");
    let device = run_on_qemu(&elf, None);
    // The twin with feature `guide`, as the Rust firmware's test builds it
    // (one twin build for both tests): a blob with the plain walk runs the
    // same code with it as without (that test checks it on the device).
    let mut twin = firmware::cargo();
    twin.current_dir(root().join("firmware")).args(["run", "--profile", "twin", "-q", "-p", "lumped-firmware-host", "--features", "guide", "--"]);
    if let Variant::Double = variant {
        twin.arg("--f64");
    }
    let host = succeeded(&twin.arg(&blob).output().unwrap(), "host twin");
    // The twin prints f32 bits in f32; the C ABI hands out doubles, the same
    // values widened exactly.
    let widen = |line: &str| -> String {
        let mut w = line.split(' ');
        let head = format!("{} {}", w.next().unwrap(), w.next().unwrap());
        let bits = w.map(|h| {
            let x = u64::from_str_radix(h, 16).unwrap();
            let d = if h.len() == 8 { f32::from_bits(x as u32) as f64 } else { f64::from_bits(x) };
            format!("{:016x}", d.to_bits())
        });
        std::iter::once(head).chain(bits).collect::<Vec<_>>().join(" ")
    };
    let host: Vec<String> = host.lines().map(widen).collect();
    assert_eq!(host.len(), frames);
    (device, host)
}

fn matches_the_host(variant: Variant) -> String {
    let (device, host) = run(variant);
    assert!(device.lines().any(|l| l.ends_with(" tracker bytes")), "{device}");
    assert!(device.lines().any(|l| l.starts_with("stack_peak_bytes ")), "{device}");
    assert_eq!(device.lines().filter(|l| l.starts_with("ticks ")).count(), host.len(), "{device}");
    let estimates: Vec<&str> = device.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(estimates.len(), host.len(), "{device}");
    for (d, h) in estimates.iter().zip(&host) {
        assert_eq!(*d, h.as_str(), "C firmware and host differ");
    }
    device
}

/// Both builds, one after the other (they share one liblumped_ffi.a path);
/// the firmware variant (f32, 256 particles) fits its 32 KiB buffer.
#[test]
fn c_firmware_on_qemu_matches_the_host_bit_for_bit_in_f64_and_embedded_f32() {
    matches_the_host(Variant::Double);
    let device = matches_the_host(Variant::Embedded);
    let bytes: usize = device.lines().find_map(|l| l.strip_suffix(" tracker bytes")).unwrap().parse().unwrap();
    assert!(bytes <= 32 * 1024, "{bytes}");
}
