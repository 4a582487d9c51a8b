//! Two PSMs under one endoscope (issue 16): the paper's simulated da Vinci
//! scene ([`super::dvrk`]) with a second instrument, written as a version 2
//! sequence (docs/FORMATS.md, "Several tools").
//!
//! Both PSMs carry the large needle driver with its markers and shaft and
//! enter through different ports (the second's base turned by
//! [`SECOND_PORT_TURN`] about the optical axis). Their end effectors sweep
//! across the view in opposite directions, so their images cross twice per
//! sweep, and the second's sweep takes it past the image's right edge, part
//! of the tool leaving the view. The detector does not know which tool a
//! marker or an edge belongs to: every detection is unlabelled.
//!
//! Each PSM has its own calibration error and reading errors, drawn as in
//! [`super::dvrk`]; with the endoscope on the ECM the ECM's reading errors
//! are common to both.

use super::dvrk::{ecm_readings, jaw_cycle, tool_images, Params, Setup, N_B, PSM_HOME};
use super::{calibration_error, ik, rotation_step, rows, trial_rng, uniform, DT};
use crate::format::{CameraArmDesc, FilterDesc, Sequence, Truth};
use crate::multi::{MultiFrame, MultiHeader, MultiSequence, ToolFrame, ToolHeader};
use lumped::kinematics::Kinematics;
use lumped::lumped::lumped_error_from_truth;
use lumped::nalgebra::{UnitQuaternion, Vector3};
use lumped::rng::normal;
use lumped::se3::vector_from_pose;
use lumped::Pose;
use std::f64::consts::TAU;

/// The second PSM's port: its whole arm turned about the endoscope's
/// optical axis by this angle (rad) from the first's.
pub const SECOND_PORT_TURN: f64 = 2.2;

/// Frames per sweep across the view.
const SWEEP: f64 = 70.0;

/// Each tool's place in the camera frame at the middle of its sweep (m),
/// how far it sweeps along the image's x axis (m) and in which phase.
const TOOLS: [([f64; 3], f64, f64); 2] = [([-0.010, 0.0, 0.0], 0.016, 0.0), ([0.012, 0.003, 0.008], -0.043, 0.0)];

/// One trial of the two-PSM scene: `eye_in_hand` puts the endoscope on
/// the ECM.
pub fn simulate(p: &Params, eye_in_hand: bool, seed: u64, steps: usize) -> MultiSequence {
    let mut rng = trial_rng(if eye_in_hand { 12 } else { 11 }, seed);
    let Setup { robot, chain, cameras, cams_from_rig, markers, shaft_links, ecm_robot, ecm_chain, camera_from_last, camera_base_from_camera, nominal, home } =
        Setup::new();
    let n_b = N_B;

    // Each tool's true camera-from-base at the ECM's home (the stationary
    // camera's): the nominal view shifted in the camera frame, the second
    // turned about the optical axis.
    let turn = |a: f64| Pose::from_parts(Default::default(), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a));
    let shift = |x: [f64; 3]| Pose::translation(x[0], x[1], x[2]);
    let camera_from_base: Vec<Pose<f64>> =
        vec![shift(TOOLS[0].0) * nominal, shift(TOOLS[1].0) * turn(SECOND_PORT_TURN) * nominal];

    let mut tool_headers = Vec::new();
    let mut errors = Vec::new();
    for (k, c) in camera_from_base.iter().enumerate() {
        let base_error = calibration_error(&mut rng, &p.calibration_variance);
        let bias: Vec<f64> = p.psm_bias.iter().map(|&a| uniform(&mut rng, -a, a)).collect();
        let (cfb, cbfb) = if eye_in_hand {
            (None, Some(rows(&(camera_base_from_camera * c * base_error.inverse()))))
        } else {
            (Some(rows(&(c * base_error.inverse()))), None)
        };
        tool_headers.push(ToolHeader {
            name: format!("psm{}", k + 1),
            robot: robot.clone(),
            n_b,
            camera_from_base: cfb,
            camera_base_from_base: cbfb,
            filter: Some(FilterDesc { particles: Some(1000), ..FilterDesc::default() }),
        });
        errors.push(bias);
    }
    let ecm_bias: Vec<f64> = p.ecm_bias.iter().map(|&a| uniform(&mut rng, -a, a)).collect();
    let header = MultiHeader {
        format: "lumped-sequence".into(),
        version: 2,
        cameras: cameras.clone(),
        camera_arm: eye_in_hand.then(|| CameraArmDesc { robot: ecm_robot.clone(), camera_from_last_link: rows(&camera_from_last) }),
        tools: tool_headers,
    };
    let scenes: Vec<_> = (0..2)
        .map(|k| Sequence::of_header(header.tool_header(k).expect("two tools")).scene::<f64>().expect("the simulated header describes a scene"))
        .collect();
    let mut q = [PSM_HOME.to_vec(), PSM_HOME.to_vec()];
    let mut orientation = [home.rotation; 2];

    let mut frames = Vec::new();
    for t in 0..steps {
        let tf = t as f64;
        let (qc, qc_read) = ecm_readings(p, &ecm_bias, eye_in_hand, tf, &mut rng);
        // The camera's motion on the ECM, common to both tools.
        let camera_motion = if eye_in_hand { camera_from_last * ecm_chain.chain(0, 4, &qc).inverse() * camera_base_from_camera } else { Pose::identity() };
        let mut frame = MultiFrame { t: tf * DT, camera_joints: qc_read.clone(), ..MultiFrame::default() };
        let mut truths = Vec::new();
        for k in 0..2 {
            let (_, amplitude, phase) = TOOLS[k];
            let base_from_camera = camera_from_base[k].inverse();
            // The sweep in the camera frame (plus the paper's 1 mm noise), a
            // random walk in orientation, set through inverse kinematics.
            let sweep = Vector3::new(
                amplitude * (TAU * tf / SWEEP + phase).sin(),
                0.004 * (TAU * tf / 47.0 + 1.0 + k as f64).sin(),
                0.006 * (TAU * tf / 35.0 + 2.0 * k as f64).sin(),
            );
            let noise = Vector3::from_fn(|_, _| normal(&mut rng, 0.0, p.position_noise));
            let position = home.translation.vector + base_from_camera.rotation * sweep + noise;
            if t > 0 {
                orientation[k] *= rotation_step(&mut rng, p.orientation_step);
            }
            ik::solve(&chain, &mut q[k], &Pose::from_parts(position.into(), orientation[k]));
            q[k][6] = jaw_cycle(tf + 13.0 * k as f64);
            let readings: Vec<f64> = (0..7).map(|i| q[k][i] + errors[k][i] + p.psm_stretch[i] * q[k][i]).collect();
            let camera_from_base_true = camera_motion * camera_from_base[k];
            let calibrated = scenes[k].mount.camera_from_base(&qc_read);
            let lumped = lumped_error_from_truth(&calibrated, &camera_from_base_true, &chain.chain(0, n_b, &q[k]), &chain.chain(0, n_b, &readings));
            truths.push(camera_from_base_true);
            frame.tools.push(ToolFrame {
                joints: readings,
                truth: Some(Truth {
                    camera_from_end_effector: Some(rows(&(camera_from_base_true * chain.end_effector_pose(0, &q[k])))),
                    joints: Some(q[k].clone()),
                    camera_joints: eye_in_hand.then(|| qc.clone()),
                    lumped: Some(vector_from_pose(&lumped)),
                }),
                ..ToolFrame::default()
            });
        }
        // One detector over both tools: it does not know whose a marker is.
        for (cam, cam_from_rig) in cameras.iter().zip(&cams_from_rig) {
            let (mut pixels, mut lines) = (Vec::new(), Vec::new());
            for k in 0..2 {
                let (p_k, l_k) = tool_images(&robot, &chain, &markers, &shaft_links, cam, &(cam_from_rig * truths[k]), &q[k]);
                pixels.extend(p_k);
                lines.extend(l_k);
            }
            frame.points.push(p.detector.points(&mut rng, cam, &pixels));
            frame.edges.push(p.detector.edges(&mut rng, cam, &lines));
        }
        frames.push(frame);
    }
    MultiSequence { header, frames }
}
