//! include/lumped.h is generated and committed: it must match what cbindgen
//! makes of the current source.

#[path = "../header.rs"]
mod header;

#[test]
fn committed_header_is_up_to_date() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let committed = std::fs::read_to_string(dir.join("../include/lumped.h")).expect("include/lumped.h");
    let fresh = header::generate(dir);
    assert!(
        committed == fresh,
        "include/lumped.h is out of date: run `cargo run -p lumped-ffi --example gen_header` and commit it"
    );
}
