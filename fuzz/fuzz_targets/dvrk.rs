//! Any text as a dVRK kinematics file (arm or tool) and as a tool index:
//! the loader never panics, and a file it reads gives a chain or a
//! `FormatError`, alone and as the tool of itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lumped_formats::dvrk;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(f) = dvrk::parse(text, "fuzz.json") {
        let _ = dvrk::chain::<f64>(&f, None);
        let _ = dvrk::chain::<f32>(&f, Some(&f));
    }
    if let Ok(name) = dvrk::ToolName::parse("LARGE_NEEDLE_DRIVER:400006") {
        let _ = dvrk::find_tool(text, &name, "index.json");
    }
});
