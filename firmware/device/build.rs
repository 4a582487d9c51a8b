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
}
