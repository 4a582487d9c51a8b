//! Host tools for `lumped`: the replay of a recorded sequence, the
//! evaluation, the simulator and the reproduction of the paper, the firmware
//! blob, and the `lumped` command-line program. The file formats are
//! `lumped-formats`, re-exported here as `format` and `dvrk`.

pub use lumped_formats::{dvrk, format, multi};

pub mod bench;
pub mod blob;
pub mod evaluate;
pub mod plot;
pub mod multi_replay;
pub mod replay;
pub mod reproduce;
pub mod reproduce_tools;
pub mod sim;

/// The sample data (robot descriptions and sequences with ground truth):
/// `$LUMPED_DATA` when set, else the repository's `data/` folder (with
/// `robots/` and `sequences/`; see data/README.md).
pub fn data_dir() -> std::path::PathBuf {
    std::env::var_os("LUMPED_DATA").map(std::path::PathBuf::from).unwrap_or_else(|| {
        let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
        d.canonicalize().unwrap_or(d)
    })
}
