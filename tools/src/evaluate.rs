//! The paper's error metrics against a sequence's ground truth, and the
//! comparison of configurations that `lumped evaluate` prints.

use crate::format::{pose, FrameDesc, Sequence};
use crate::replay::{replay, Options, Replay, ReplayError};
use lumped::kinematics::Kinematics;
use lumped::se3::rotation_distance;
use lumped::{Mode, Pose};
use std::ops::Range;

/// The frames the convergence criterion looks at (the paper's 40 frames after 100).
pub const CONVERGED: Range<usize> = 100..140;

/// The paper's end-effector errors: `(|b - b^| in m, |log(R R^-1)| in rad)`.
pub fn pose_error(truth: &Pose<f64>, est: &Pose<f64>) -> (f64, f64) {
    ((truth.translation.vector - est.translation.vector).norm(), rotation_distance(truth, est))
}

/// Median of a list (NaN-free).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The largest value (the worst seed's error); NaN for none.
pub fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

/// A pose from rows, rigid to f64 or (for f32 runs) to f32 precision.
pub fn pose_of_rows(m: &[[f64; 4]; 4]) -> Option<Pose<f64>> {
    pose::<f64>(m, 0, "").ok().or_else(|| pose::<f32>(m, 0, "").ok().map(|p| p.cast::<f64>()))
}

/// The true end-effector poses of a sequence (`None` without truth).
pub fn truth_poses(seq: &Sequence) -> Option<Vec<Pose<f64>>> {
    seq.frames
        .iter()
        .map(|f| f.truth.as_ref()?.camera_from_end_effector.as_ref().and_then(pose_of_rows))
        .collect()
}

/// Median end-effector errors over `frames` (position m, orientation rad).
pub fn converged_error(truth: &[Pose<f64>], estimates: &[Pose<f64>], frames: Range<usize>) -> (f64, f64) {
    let (mut dt, mut dr) = (Vec::new(), Vec::new());
    for i in frames.filter(|&i| i < truth.len() && i < estimates.len()) {
        let (a, b) = pose_error(&truth[i], &estimates[i]);
        dt.push(a);
        dr.push(b);
    }
    (median(dt), median(dr))
}

/// The end-effector poses a replay wrote.
pub fn replay_poses(r: &Replay) -> Vec<Pose<f64>> {
    r.estimates
        .iter()
        .map(|e| pose_of_rows(&e.camera_from_end_effector).unwrap_or_else(|| Pose::translation(f64::NAN, f64::NAN, f64::NAN)))
        .collect()
}

/// Calibration only: the header calibration and the raw readings, no tracking.
pub fn calibration_only(seq: &Sequence) -> Result<Vec<Pose<f64>>, ReplayError> {
    let scene = seq.scene::<f64>()?;
    Ok(seq.frames.iter().map(|f| calibration_pose(&scene, f)).collect())
}

/// The end effector in the rig camera by the calibration and frame `f`'s
/// raw readings (which must fit the scene's robots).
pub fn calibration_pose(scene: &lumped::Scene<f64, lumped::DhChain<f64>>, f: &FrameDesc) -> Pose<f64> {
    scene.mount.camera_from_base(&f.camera_joints) * scene.robot.end_effector_pose(0, &f.joints)
}

/// One row of the comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// What was run.
    pub name: String,
    /// Median converged position error per seed (mm).
    pub position_mm: Vec<f64>,
    /// Median converged orientation error per seed (degrees).
    pub orientation_deg: Vec<f64>,
    /// Mean time per frame (us), over all seeds.
    pub step_us: f64,
}

/// `seq` with its filter settings (the header's over the defaults) scaled
/// for a sensitivity study: every gain by `gammas` (`point_gamma`,
/// `edge_gamma_rho`, `edge_gamma_phi`, `keypoint_gamma`, and
/// `keypoint_std` by `1 / sqrt(gammas)`, its equivalent for the detector
/// model), every walk deviation by `walk` (`lumped_walk_std`,
/// `joint_walk_std`, `camera_joint_walk_std`).
pub fn with_scaled_settings(seq: &Sequence, gammas: f64, walk: f64) -> Result<Sequence, ReplayError> {
    let c = seq.config::<f64>(Mode::Lumped)?;
    let mut out = seq.clone();
    let f = out.header.filter.get_or_insert_with(Default::default);
    f.point_gamma = Some(c.point_gamma * gammas);
    f.edge_gamma_rho = Some(c.edge_gamma_rho * gammas);
    f.edge_gamma_phi = Some(c.edge_gamma_phi * gammas);
    f.keypoint_gamma = Some(c.keypoint_gamma * gammas);
    f.keypoint_std = Some(c.keypoint_std / gammas.sqrt());
    f.lumped_walk_std = Some(c.lumped_walk_std.map(|x| x * walk));
    f.joint_walk_std = Some(c.joint_walk_std.iter().map(|x| x * walk).collect());
    f.camera_joint_walk_std = Some(c.camera_joint_walk_std.iter().map(|x| x * walk).collect());
    Ok(out)
}

/// The settings a sensitivity study runs: the tuned ones, then each
/// group halved and doubled, `(name, gammas, walk)`.
pub const SENSITIVITY: [(&str, f64, f64); 5] = [
    ("tuned", 1.0, 1.0),
    ("gammas x 0.5", 0.5, 1.0),
    ("gammas x 2", 2.0, 1.0),
    ("walk x 0.5", 1.0, 0.5),
    ("walk x 2", 1.0, 2.0),
];

/// The paper's three configurations, in the order `compare` runs them.
pub const CONFIGURATIONS: [(&str, Mode); 3] = [
    ("All Unknowns", Mode::AllUnknowns),
    ("Lumped Error", Mode::Lumped),
    ("Lumped Error + Observable Joints", Mode::LumpedJoints),
];

impl Row {
    /// The table cells `position median / worst | orientation median / worst`
    /// (mm, deg) over the row's seeds.
    pub fn summary(&self) -> String {
        let (p, o) = (&self.position_mm, &self.orientation_deg);
        format!("{:.2} / {:.2} | {:.2} / {:.2}", median(p.clone()), worst(p), median(o.clone()), worst(o))
    }
}

/// Calibration only, then each of `modes` (in [`CONFIGURATIONS`] order)
/// over `seeds`.
pub fn compare(seq: &Sequence, seeds: Range<u64>, particles: Option<usize>, modes: &[Mode]) -> Result<Vec<Row>, ReplayError> {
    compare_with_progress(seq, seeds, particles, modes, &|| {})
}

/// [`compare`], calling `tick` after each replay (one per seed and
/// configuration: the CLI's progress bar).
pub fn compare_with_progress(
    seq: &Sequence,
    seeds: Range<u64>,
    particles: Option<usize>,
    modes: &[Mode],
    tick: &dyn Fn(),
) -> Result<Vec<Row>, ReplayError> {
    let truth = truth_poses(seq).ok_or_else(|| {
        ReplayError::Format(crate::format::FormatError {
            line: 0,
            field: "truth.camera_from_end_effector".into(),
            message: "evaluation needs ground truth in every frame".into(),
        })
    })?;
    let (t, r) = converged_error(&truth, &calibration_only(seq)?, CONVERGED);
    let mut rows = vec![Row {
        name: "calibration only".into(),
        position_mm: vec![t * 1e3],
        orientation_deg: vec![r.to_degrees()],
        step_us: 0.0,
    }];
    for (name, mode) in CONFIGURATIONS.into_iter().filter(|(_, m)| modes.contains(m)) {
        let mut row = Row { name: name.into(), position_mm: vec![], orientation_deg: vec![], step_us: 0.0 };
        let mut us = Vec::new();
        for seed in seeds.clone() {
            let out = replay(seq, Options { mode, particles, seed, single_precision: false, threads: 1 })?;
            let (t, r) = converged_error(&truth, &replay_poses(&out), CONVERGED);
            row.position_mm.push(t * 1e3);
            row.orientation_deg.push(r.to_degrees());
            us.extend(out.estimates.iter().map(|e| e.step_us));
            tick();
        }
        row.step_us = us.iter().sum::<f64>() / us.len().max(1) as f64;
        rows.push(row);
    }
    Ok(rows)
}
