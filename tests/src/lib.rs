//! Shared helpers for the integration tests: where the shared data lives,
//! loading it, and the paper's error metrics.

use lumped::se3::rotation_distance;
use lumped::{DhChain, Pose};
use lumped_tools::format::{pose, RobotDescription, Sequence};
use std::path::PathBuf;

/// The shared data folder: `$LUMPED_DATA` or `../shared/data` beside the
/// repository. Panics with a clear message when missing, so a test never
/// passes by skipping its fixtures.
pub fn data_dir() -> PathBuf {
    if let Ok(d) = std::env::var("LUMPED_DATA") {
        return PathBuf::from(d);
    }
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = here.join("../../shared/data");
    assert!(
        d.is_dir(),
        "shared data not found at {} (set LUMPED_DATA to the folder with robots/ and sequences/)",
        d.display()
    );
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
    pose(m, 0, "test").unwrap_or_else(|_| pose::<f32>(m, 0, "test").unwrap().cast::<f64>())
}

/// The paper's end-effector errors: `(|b - b^| in m, |log(R R^-1)| in rad)`.
pub fn pose_error(truth: &Pose<f64>, est: &Pose<f64>) -> (f64, f64) {
    ((truth.translation.vector - est.translation.vector).norm(), rotation_distance(truth, est))
}

/// Median of a list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The frames the convergence criterion looks at.
pub const CONVERGED: std::ops::Range<usize> = 100..140;

/// Median end-effector (position m, orientation rad) errors over `frames`
/// of a list of estimated poses against the sequence's truth.
pub fn converged_error(seq: &Sequence, estimates: &[Pose<f64>], frames: std::ops::Range<usize>) -> (f64, f64) {
    let (mut dt, mut dr) = (Vec::new(), Vec::new());
    for i in frames {
        let t = rows(seq.frames[i].truth.as_ref().unwrap().camera_from_end_effector.as_ref().unwrap());
        let (a, b) = pose_error(&t, &estimates[i]);
        dt.push(a);
        dr.push(b);
    }
    (median(dt), median(dr))
}

/// The end-effector poses a replay wrote.
pub fn replay_poses(r: &lumped_tools::replay::Replay) -> Vec<Pose<f64>> {
    r.estimates.iter().map(|e| rows(&e.camera_from_end_effector)).collect()
}

/// Calibration only: the header calibration and the raw readings.
pub fn calibration_only(seq: &Sequence) -> Vec<Pose<f64>> {
    use lumped::kinematics::Kinematics;
    let scene = seq.scene::<f64>().unwrap();
    seq.frames
        .iter()
        .map(|f| scene.mount.camera_from_base(&f.camera_joints) * scene.robot.end_effector_pose(0, &f.joints))
        .collect()
}
