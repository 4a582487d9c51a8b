//! Sets the `simd_lanes` cfg where a lane operation is one SIMD instruction
//! for all lanes (x86, Arm64) rather than one scalar instruction per lane
//! (the Cortex-M build): the one definition behind `filter::lanes::SIMD_LANES`,
//! the block width `filter::lanes::L` (8 particles, else 4) and the inlining
//! attributes that depend on it (an attribute cannot read a constant, only a
//! cfg).
fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rustc-check-cfg=cfg(simd_lanes)");
    let arch = std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    if matches!(arch.as_str(), "x86_64" | "x86" | "aarch64") {
        println!("cargo::rustc-cfg=simd_lanes");
    }
}
