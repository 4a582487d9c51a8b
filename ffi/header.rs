// Shared by examples/gen_header.rs and tests/header.rs: include/lumped.h as
// cbindgen (pinned in Cargo.toml) generates it from this crate.

/// The header text for the crate in `crate_dir`.
pub fn generate(crate_dir: &std::path::Path) -> String {
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut buf = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen")
        .write(&mut buf);
    String::from_utf8(buf).expect("utf-8 header")
}
