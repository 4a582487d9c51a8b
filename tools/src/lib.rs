//! Host tools for `lumped`: the FORMATS.md file formats, the replay of a
//! recorded sequence, and the `lumped` command-line program.

pub mod bench;
pub mod blob;
pub mod dvrk;
pub mod evaluate;
pub mod format;
pub mod plot;
pub mod replay;
pub mod reproduce;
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
