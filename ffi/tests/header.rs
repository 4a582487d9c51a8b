//! include/lumped.h is generated and committed: it must match what cbindgen
//! makes of the current source, and its numbers must be the core's.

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

/// The header's numbers are a contract with compiled C code: `LumpedMode`,
/// the link codes and the combination numbers must be the core's codes
/// (`Mode::code`, `Link::code`, ...), in both directions.
#[test]
fn the_headers_codes_are_the_cores() {
    use lumped::{Config, Link, Mode};
    use lumped_ffi::*;
    for (c, m) in [(LumpedMode::Lumped, Mode::Lumped), (LumpedMode::LumpedJoints, Mode::LumpedJoints), (LumpedMode::AllUnknowns, Mode::AllUnknowns)] {
        assert_eq!(c as i32, i32::from(m.code()));
        let mut out = std::mem::MaybeUninit::<LumpedConfig>::zeroed();
        assert_eq!(lumped_config_default(c as i32, out.as_mut_ptr()), LumpedStatus::Ok);
        // SAFETY: written in full by the call that returned Ok.
        let out = unsafe { out.assume_init() };
        let core = Config::<f64>::paper_dvrk(m);
        assert_eq!(out.mode, c as i32);
        assert_eq!(out.keypoint_combination, u32::from(core.keypoint_combination.code()));
        assert_eq!(out.feature_combination, u32::from(core.feature_combination.code()));
    }
    let mut out = std::mem::MaybeUninit::<LumpedConfig>::zeroed();
    for bad in [3, -1, 256] {
        assert_eq!(lumped_config_default(bad, out.as_mut_ptr()), LumpedStatus::InvalidArgument);
    }
    assert_eq!(Link::JAW_LEFT.code(), LUMPED_LINK_JAW_LEFT);
    assert_eq!(Link::JAW_RIGHT.code(), LUMPED_LINK_JAW_RIGHT);
    assert_eq!(Link::from_code(LUMPED_LINK_JAW_RIGHT), Some(Link::JAW_RIGHT));
    // The end effector is a C-only code, never a link.
    assert_eq!(Link::from_code(LUMPED_LINK_END_EFFECTOR), None);
}
