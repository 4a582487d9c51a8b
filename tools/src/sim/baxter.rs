//! A Baxter-like experiment (paper, "Tracking Lumped Error on Baxter"): the
//! 7-DoF right arm of data/robots/baxter_right_arm.json, of which
//! only the links after joint n_b = 6 are seen, by one RGB camera, through
//! labelled keypoints with confidences (the paper's DeepLabCut detections);
//! the joints have backlash.
//!
//! The paper's Baxter data is a recording; this scene stands in for it with
//! ground truth. What is chosen here and why:
//! - keypoints: three on the wrist link (frame 6) and six on the hand and
//!   gripper (frame 7, up to 8 cm off the hand's roll axis), so that both
//!   links the camera sees carry features;
//! - reading errors: a bias ~ U(-0.004, 0.004) rad plus backlash, the
//!   reading following the joint through a dead band (a play operator), so
//!   the error flips sign when a joint reverses. The pitch joints s1, e1, w1
//!   hold the arm against gravity, which keeps their gears on one flank: no
//!   band there. The yaw and roll joints s0, e0, w0 get a half-width
//!   ~ U(0.002, 0.004) rad, and w2, the hand's roll, ~ U(0.008, 0.012) rad:
//!   the largest error sits on the joint the camera sees, whose 8 cm lever
//!   to the gripper's keypoints the Lumped Error alone cannot absorb;
//! - the calibration: the paper starts from solvePnP on the first frame; here
//!   the calibration error is drawn from the filter's own initial spread
//!   Sigma_{w,b,0} (0.01 rad, 2.5 mm per axis).

use super::detect::{project, KeypointNoise};
use super::{calibration_error, look_at, rows, trial_rng, uniform};
use crate::format::{parse_json, CameraDesc, FilterDesc, FrameDesc, Header, KeypointDesc, LinkRef, RobotDescription, Sequence, Truth};
use lumped::kinematics::Kinematics;
use lumped::lumped::lumped_error_from_truth;
use lumped::nalgebra::{Point3, Vector3};
use lumped::se3::vector_from_pose;
use lumped::{Link, Pose};
use std::f64::consts::TAU;

/// The arm (a copy of data/robots/baxter_right_arm.json).
pub const BAXTER_JSON: &str = include_str!("../../data/robots/baxter_right_arm.json");

/// Keypoints `(frame, position in that frame, m)`, labelled by index.
pub const KEYPOINTS: [(u8, [f64; 3]); 9] = [
    (6, [0.05, 0.0, 0.0]),
    (6, [0.0, 0.0, 0.05]),
    (6, [0.0, 0.0, -0.05]),
    (7, [0.0, 0.08, 0.08]),
    (7, [0.0, -0.08, 0.08]),
    (7, [0.08, 0.0, 0.13]),
    (7, [0.08, 0.0, 0.21]),
    (7, [-0.08, 0.0, 0.21]),
    (7, [0.0, 0.0, 0.2295]),
];

/// The arm with its keypoints.
pub fn robot() -> RobotDescription {
    let mut r: RobotDescription = parse_json(BAXTER_JSON, 0).expect("the built-in Baxter description parses (tested)");
    r.keypoints = KEYPOINTS
        .iter()
        .enumerate()
        .map(|(i, (frame, p))| KeypointDesc { id: i as u32, link: LinkRef::Index(*frame), position: *p })
        .collect();
    r
}

/// The scene's parameters (rad, m).
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Half-width of the uniform reading bias.
    pub bias: f64,
    /// Range of each joint's backlash dead-band half-width.
    pub backlash: [[f64; 2]; 7],
    /// Variances of the calibration error (rad^2, m^2).
    pub calibration_variance: [f64; 6],
    /// The keypoint network.
    pub detector: KeypointNoise,
}

impl Default for Params {
    fn default() -> Self {
        let (w, b) = (0.01f64, 0.0025f64);
        Self {
            bias: 0.004,
            // s0, e0, w0: a dead band; s1, e1, w1 carry the arm against
            // gravity, which holds their gears on one flank: no band;
            // w2, the hand's roll, the smallest gearbox: the widest band.
            backlash: [[0.002, 0.004], [0.0; 2], [0.002, 0.004], [0.0; 2], [0.002, 0.004], [0.0; 2], [0.008, 0.012]],
            calibration_variance: [w * w, w * w, w * w, b * b, b * b, b * b],
            detector: KeypointNoise::default(),
        }
    }
}

/// One RGB camera (1280x720, about 93 degrees horizontal field of view,
/// as an Azure Kinect's colour camera in that mode).
pub fn camera() -> CameraDesc {
    CameraDesc {
        name: "rgb".into(),
        width: 1280.0,
        height: 720.0,
        fx: 610.0,
        fy: 610.0,
        cx: 640.0,
        cy: 360.0,
        camera_from_rig: rows(&Pose::identity()),
    }
}

/// The arm's home readings (the middle of the trajectory).
pub const HOME: [f64; 7] = [0.2, -0.4, 0.3, 1.3, -0.2, 0.8, 0.3];
/// Cycle amplitudes (rad) and periods (frames) of each joint.
const AMPLITUDE: [f64; 7] = [0.15, 0.12, 0.2, 0.2, 0.3, 0.25, 0.5];
const PERIOD: [f64; 7] = [280.0, 200.0, 240.0, 180.0, 160.0, 140.0, 120.0];

/// Distance from the camera to the hand at HOME (m): close enough that
/// only the wrist and hand are in view, a partially visible arm.
const CAMERA_DISTANCE: f64 = 0.5;

/// The suggested filter: Table "Parameters used for particle filter to track
/// Baxter robot" in SI, its entries read as standard deviations as for the
/// da Vinci table (`lumped::Config::paper_dvrk`), Sigma_0 = 10 Sigma_t; the
/// keypoints read as a learned detector's (the default, `"detector"`, see
/// `lumped::KeypointCombination`): with the paper's sum and gamma = 5 / px a
/// frame hardly constrains the pose, and the reproduction shows both.
pub fn filter() -> FilterDesc {
    let (w, b) = (0.001, 0.25e-3);
    FilterDesc {
        particles: Some(200),
        resample_threshold: Some(0.5),
        lumped_init_std: Some([10.0 * w, 10.0 * w, 10.0 * w, 10.0 * b, 10.0 * b, 10.0 * b]),
        lumped_walk_std: Some([w, w, w, b, b, b]),
        joint_init_halfwidth: Some(vec![0.01; 7]),
        joint_walk_std: Some(vec![0.001; 7]),
        keypoint_gamma: Some(5.0),
        ..FilterDesc::default()
    }
}

/// The dead band: the reading follows the joint only once the joint has
/// moved `h` past it.
fn play(reading: f64, q: f64, h: f64) -> f64 {
    reading.clamp(q - h, q + h)
}

/// One trial.
pub fn simulate(p: &Params, seed: u64, steps: usize) -> Sequence {
    let mut out = super::Collect::default();
    simulate_to(p, seed, steps, &mut out).expect("collecting in memory does not fail");
    out.0.expect("a simulation writes its header")
}

/// [`simulate`] into `sink`, frame by frame.
pub fn simulate_to(p: &Params, seed: u64, steps: usize, sink: &mut dyn super::Sink) -> std::io::Result<()> {
    let mut rng = trial_rng(3, seed);
    let robot = robot();
    let chain = robot.chain::<f64>(0, "robot").expect("built-in Baxter chain");
    let cam = camera();
    let n_b = 6;

    // The camera in front of and beside the arm, looking at the hand.
    let ee = chain.end_effector_pose(0, &HOME).translation.vector;
    let eye = ee + Vector3::new(0.85, -0.45, 0.55).normalize() * CAMERA_DISTANCE;
    let view = (ee - eye).normalize();
    let camera_from_base_true = look_at(&eye, &ee, &view.cross(&Vector3::z())).inverse();
    let base_error = calibration_error(&mut rng, &p.calibration_variance);

    let header = Header {
        format: "lumped-sequence".into(),
        version: 1,
        robot: robot.clone(),
        n_b,
        cameras: vec![cam.clone()],
        camera_from_base: Some(rows(&(camera_from_base_true * base_error.inverse()))),
        camera_arm: None,
        camera_base_from_base: None,
        filter: Some(filter()),
    };
    let calibrated = camera_from_base_true * base_error.inverse();
    sink.header(&header)?;

    let phase: Vec<f64> = (0..7).map(|_| uniform(&mut rng, 0.0, TAU)).collect();
    let bias: Vec<f64> = (0..7).map(|_| uniform(&mut rng, -p.bias, p.bias)).collect();
    let band: Vec<f64> = p.backlash.iter().map(|r| uniform(&mut rng, r[0], r[1])).collect();
    let path = |t: f64| -> Vec<f64> { (0..7).map(|i| HOME[i] + AMPLITUDE[i] * (TAU * t / PERIOD[i] + phase[i]).sin()).collect() };
    let q0 = path(0.0);
    let mut play_state: Vec<f64> = (0..7).map(|i| q0[i] + uniform(&mut rng, -band[i], band[i])).collect();

    for t in 0..steps {
        let q = path(t as f64);
        for i in 0..7 {
            play_state[i] = play(play_state[i], q[i], band[i]);
        }
        let readings: Vec<f64> = (0..7).map(|i| play_state[i] + bias[i]).collect();
        let truth_px: Vec<(u32, [f64; 2])> = KEYPOINTS
            .iter()
            .enumerate()
            .filter_map(|(i, (frame, pos))| {
                let base_from_link = chain.link_pose(0, Link::Frame(*frame), &q)?;
                let pc = camera_from_base_true * base_from_link * Point3::from(Vector3::from(*pos));
                project(&cam, &pc.coords).map(|uv| (i as u32, uv))
            })
            .collect();
        let keypoints = p.detector.detect(&mut rng, &cam, &truth_px);
        let ee_true = camera_from_base_true * chain.end_effector_pose(0, &q);
        let lumped = lumped_error_from_truth(&calibrated, &camera_from_base_true, &chain.chain(0, n_b, &q), &chain.chain(0, n_b, &readings));
        sink.frame(FrameDesc {
            t: t as f64 * super::DT,
            joints: readings,
            keypoints: vec![keypoints],
            points: vec![vec![]],
            edges: vec![vec![]],
            truth: Some(Truth {
                camera_from_end_effector: Some(rows(&ee_true)),
                joints: Some(q),
                camera_joints: None,
                lumped: Some(vector_from_pose(&lumped)),
            }),
            ..FrameDesc::default()
        })?;
    }
    Ok(())
}
