//! Puts memory.x (with the blob's flash region) where cortex-m-rt's link.x
//! finds it, and the particle capacity into the firmware.
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    std::fs::copy("memory.x", out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    // Particle capacity, a compile-time constant: LUMPED_CAPACITY (default 256).
    println!("cargo:rerun-if-env-changed=LUMPED_CAPACITY");
    let n: usize = std::env::var("LUMPED_CAPACITY").map_or(256, |v| v.parse().expect("LUMPED_CAPACITY: a number"));
    std::fs::write(out.join("capacity.rs"), format!("const N: usize = {n};\n")).unwrap();
}
