//! Puts memory.x where cortex-m-rt's link.x finds it, and the sequence blob
//! named by LUMPED_BLOB (written by the host tools) into the firmware.
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    std::fs::copy("memory.x", out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=LUMPED_BLOB");
    let blob = std::env::var("LUMPED_BLOB").expect("set LUMPED_BLOB to a sequence blob (lumped_tools::blob::encode)");
    println!("cargo:rerun-if-changed={blob}");
    std::fs::copy(&blob, out.join("sequence.bin")).unwrap_or_else(|e| panic!("{blob}: {e}"));
    // Particle capacity, a compile-time constant: LUMPED_CAPACITY (default 256).
    println!("cargo:rerun-if-env-changed=LUMPED_CAPACITY");
    let n: usize = std::env::var("LUMPED_CAPACITY").map_or(256, |v| v.parse().expect("LUMPED_CAPACITY: a number"));
    std::fs::write(out.join("capacity.rs"), format!("const N: usize = {n};\n")).unwrap();
}
