//! Writes include/lumped.h from the ffi crate with cbindgen (pinned in
//! Cargo.toml): `cargo run -p lumped-ffi --example gen_header`.

#[path = "../header.rs"]
mod header;

fn main() {
    let crate_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = crate_dir.join("../include/lumped.h");
    std::fs::write(&out, header::generate(crate_dir)).expect("write include/lumped.h");
    println!("wrote {}", out.display());
}
