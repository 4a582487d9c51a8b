//! Helpers for the integration tests: where the sample data lives, loading
//! it, and the paper's error metrics.

use lumped::{DhChain, Pose};
use lumped_tools::format::{RobotDescription, Sequence};
use std::path::PathBuf;

/// The sample data folder (`lumped_tools::data_dir`: `$LUMPED_DATA` or the
/// repository's `data/`). Panics with a clear message when missing, so a
/// test never passes by skipping its fixtures.
pub fn data_dir() -> PathBuf {
    let d = lumped_tools::data_dir();
    assert!(d.is_dir(), "sample data not found at {} (LUMPED_DATA must name a folder with robots/ and sequences/)", d.display());
    d
}

/// The sample sequences' file stems.
pub const SEQUENCES: [&str; 3] = ["psm_stationary_seed1", "psm_stationary_seed2", "psm_eye_in_hand_seed1"];

/// Loads a sample sequence by stem.
pub fn sequence(stem: &str) -> Sequence {
    let p = data_dir().join("sequences").join(format!("{stem}.jsonl"));
    Sequence::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Loads a robot description JSON (with its extra fields as a raw value).
pub fn robot(stem: &str) -> (RobotDescription, serde_json::Value) {
    let p = data_dir().join("robots").join(format!("{stem}.json"));
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let d = lumped_tools::format::parse_json(&text, 0).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (d, serde_json::from_str(&text).unwrap())
}

/// The robot's chain in f64.
pub fn chain(d: &RobotDescription) -> DhChain<f64> {
    d.chain(0, "robot").unwrap()
}

/// A pose from file rows (or from an f32 run's rows, rigid to f32 precision).
pub fn rows(m: &[[f64; 4]; 4]) -> Pose<f64> {
    lumped_tools::evaluate::pose_of_rows(m).expect("rigid rows")
}

pub use lumped_tools::evaluate::{median, pose_error, replay_poses, worst, CONVERGED};

/// Median end-effector (position m, orientation rad) errors over `frames`
/// of a list of estimated poses against the sequence's truth.
pub fn converged_error(seq: &Sequence, estimates: &[Pose<f64>], frames: std::ops::Range<usize>) -> (f64, f64) {
    let truth = lumped_tools::evaluate::truth_poses(seq).expect("sample sequences carry truth");
    lumped_tools::evaluate::converged_error(&truth, estimates, frames)
}

/// Calibration only: the header calibration and the raw readings.
pub fn calibration_only(seq: &Sequence) -> Vec<Pose<f64>> {
    lumped_tools::evaluate::calibration_only(seq).unwrap()
}

/// Helpers of the firmware tests: building outside this test's cargo, and
/// running an ELF on QEMU's Cortex-M4F board.
pub mod firmware {
    use std::path::Path;
    use std::process::{Command, Output};

    /// Cargo, free of this test's own cargo environment (which would point
    /// a build of another workspace or target at this one).
    pub fn cargo() -> Command {
        let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        for (k, _) in std::env::vars() {
            if k.starts_with("CARGO_") && k != "CARGO_HOME" {
                c.env_remove(k);
            }
        }
        c
    }

    /// The standard output of a command that must have succeeded; else
    /// fails with `what` and both streams.
    pub fn succeeded(o: &Output, what: &str) -> String {
        assert!(o.status.success(), "{what} failed:\n{}\n{}", String::from_utf8_lossy(&o.stderr), String::from_utf8_lossy(&o.stdout));
        String::from_utf8(o.stdout.clone()).unwrap()
    }

    /// Where the Rust firmware reads its blob (the `BLOB` region of
    /// firmware/device/memory.x) and how large it may be.
    pub const BLOB_ADDRESS: u32 = 0x0030_0000;
    pub const BLOB_CAPACITY: usize = 1 << 20;

    /// Runs `elf` on QEMU's mps2-an386 (Cortex-M4F) with semihosting, for at
    /// most 300 s, and returns its standard output; `blob`, if given, is
    /// written to [`BLOB_ADDRESS`] first, as a flash tool would.
    pub fn run_on_qemu(elf: &Path, blob: Option<&Path>) -> String {
        succeeded(&qemu_output(elf, blob), "qemu")
    }

    /// [`run_on_qemu`]'s run, whatever its outcome.
    pub fn qemu_output(elf: &Path, blob: Option<&Path>) -> Output {
        let mut c = Command::new("timeout");
        c.args(["300", "qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic"])
            .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
            .arg(elf);
        if let Some(blob) = blob {
            let size = std::fs::metadata(blob).unwrap().len();
            assert!(size as usize <= BLOB_CAPACITY, "a {size}-byte blob does not fit the firmware's blob region");
            c.arg("-device").arg(format!("loader,file={},addr={BLOB_ADDRESS:#x}", blob.display()));
        }
        c.output().unwrap()
    }
}
