//! The paper's simulated da Vinci scene (Experiments, "Simulated da Vinci";
//! Appendix "da Vinci Simulation Details"; Table "Parameters used for
//! simulated experiments"): a PSM with the large needle driver, markers near
//! the gripper and the insertion shaft, watched by a 540x432 stereo
//! endoscope (60 degree field of view, 5 mm baseline) that is stationary or
//! held by the ECM.
//!
//! Per trial: a calibration error T^{b-}_b ~ N(0, Sigma^{b-})
//! (eq:simulated_hand_eye_noise_1, 2); PSM reading errors
//! `e_t = e_b + e_c q_t` with `e_b ~ U(-a^b_e, a^b_e)` (eq:simulated_joint_noise_1);
//! ECM reading errors `e_b + e_l,t`, `e_l,t ~ N(0, sigma_c,l^2)` every frame
//! (eq:simulated_joint_noise_2). The end effector follows a cyclical
//! position path with 1 mm Gaussian noise and an orientation random walk,
//! set through inverse kinematics; the jaw and (eye-in-hand) the ECM's
//! joints cycle.

use super::detect::{cylinder_contours, project, DetectorNoise};
use super::{calibration_error, ik, look_at, rotation_step, rows, trial_rng, uniform};
use crate::format::{
    parse_json, CameraArmDesc, CameraDesc, FilterDesc, FrameDesc, Header, RobotDescription, Sequence, Truth,
};
use lumped::kinematics::Kinematics;
use lumped::lumped::lumped_error_from_truth;
use lumped::nalgebra::{Point3, Vector3};
use lumped::rng::normal;
use lumped::se3::vector_from_pose;
use lumped::{DhChain, Link, Pose};
use std::f64::consts::TAU;

/// The PSM with the large needle driver (a copy of
/// data/robots/psm_large_needle_driver.json, built in so the
/// simulator needs no input files).
pub const PSM_JSON: &str = include_str!("../../data/robots/psm_large_needle_driver.json");
/// The ECM (a copy of data/robots/ecm.json).
pub const ECM_JSON: &str = include_str!("../../data/robots/ecm.json");

/// The built-in PSM description.
pub fn psm() -> RobotDescription {
    parse_json(PSM_JSON, 0).expect("the built-in PSM description parses (tested)")
}

/// The built-in ECM description.
pub fn ecm() -> RobotDescription {
    parse_json(ECM_JSON, 0).expect("the built-in ECM description parses (tested)")
}

/// The scene's parameters, in SI (rad, m), converted from the paper's
/// Table "Parameters used for simulated experiments" here, once.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Sigma^{b-}: variances of the calibration error's axis-angle (rad^2)
    /// and translation (m^2). The table's `diag(0.005.., 5..)` in rad and mm
    /// is read as variances, as the sample data does.
    pub calibration_variance: [f64; 6],
    /// a^b_e: half-widths of the PSM reading biases (jaw last; insertion in m).
    pub psm_bias: [f64; 7],
    /// e_c: the PSM's linear cable-stretch coefficients (unitless).
    pub psm_stretch: [f64; 7],
    /// a^c_e: half-widths of the ECM reading biases.
    pub ecm_bias: [f64; 4],
    /// sigma_c,l: white noise on the ECM readings.
    pub ecm_noise: [f64; 4],
    /// Gaussian noise added to the cyclical position path (m).
    pub position_noise: f64,
    /// Largest angle of one orientation random-walk step (rad).
    pub orientation_step: f64,
    /// Marker and line detector.
    pub detector: DetectorNoise,
}

impl Params {
    /// The paper's values.
    pub fn paper() -> Self {
        let mm = 1e-3;
        Self {
            calibration_variance: [0.005, 0.005, 0.005, 5.0 * mm * mm, 5.0 * mm * mm, 5.0 * mm * mm],
            psm_bias: [0.004, 0.004, 2.0 * mm, 0.004, 0.004, 0.004, 0.01],
            psm_stretch: [0.02, 0.02, 0.0025, 0.02, 0.02, 0.02, 0.05],
            ecm_bias: [0.004, 0.004, 2.0 * mm, 0.004],
            ecm_noise: [0.0075, 0.0075, 0.75 * mm, 0.0075],
            position_noise: 1.0 * mm,
            orientation_step: 0.07,
            detector: DetectorNoise::default(),
        }
    }
}

/// The stereo endoscope (Appendix: 540x432, 60 degree field of view, 5 mm
/// baseline); the rig frame is the left camera's.
pub fn endoscope() -> Vec<CameraDesc> {
    let (w, h) = (540.0, 432.0);
    let f = 0.5 * w / (30.0f64).to_radians().tan();
    let cam = |name: &str, x: f64| CameraDesc {
        name: name.into(),
        width: w,
        height: h,
        fx: f,
        fy: f,
        cx: 0.5 * w,
        cy: 0.5 * h,
        camera_from_rig: rows(&Pose::translation(x, 0.0, 0.0)),
    };
    vec![cam("left", 0.0), cam("right", -0.005)]
}

/// The PSM's nominal readings (the middle of the trajectory), jaw last.
pub const PSM_HOME: [f64; 7] = [0.0, 0.07, 0.115, 0.03, 0.18, -0.20, 0.225];
/// The ECM's nominal readings.
pub const ECM_HOME: [f64; 4] = [0.0, 0.025, 0.1, 0.0];
/// Distance from the camera to the end effector at the nominal pose (m).
const VIEW_DISTANCE: f64 = 0.08;
/// Angle between the optical axis and the shaft (rad): the endoscope and
/// the instrument enter through different ports.
const VIEW_ANGLE: f64 = 0.9;

/// The true rig-camera-from-PSM-base transform: the camera `VIEW_DISTANCE`
/// from the end effector at [`PSM_HOME`], looking at it at `VIEW_ANGLE` to
/// the shaft, from the side the markers face (their mean outward normal).
pub fn nominal_camera_from_base(robot: &RobotDescription, chain: &DhChain<f64>) -> Pose<f64> {
    let ee = chain.end_effector_pose(0, &PSM_HOME).translation.vector;
    // The PSM's base frame sits at its remote centre of motion, so the shaft
    // points along the end effector's position.
    let shaft = ee.normalize();
    let mut normal = Vector3::zeros();
    for m in robot.points.iter().filter(|m| on_shaft(robot, m)) {
        if let Some(base_from_link) = chain.link_pose(0, link_of(&m.link), &PSM_HOME) {
            let radial = Vector3::new(m.position[0], m.position[1], 0.0);
            if radial.norm() > 1e-9 {
                normal += base_from_link.rotation * radial.normalize();
            }
        }
    }
    let side = (normal - shaft * normal.dot(&shaft)).normalize();
    let view = (shaft * VIEW_ANGLE.cos() - side * VIEW_ANGLE.sin()).normalize();
    let eye = ee - view * VIEW_DISTANCE;
    look_at(&eye, &ee, &view.cross(&shaft)).inverse()
}

/// The cyclical part of the end effector's position, in the camera frame (m),
/// at frame `t`.
fn position_cycle(t: f64) -> Vector3<f64> {
    Vector3::new(
        0.012 * (TAU * t / 70.0).sin(),
        0.008 * (TAU * t / 47.0 + 1.0).sin(),
        0.010 * (TAU * t / 35.0).sin(),
    )
}

/// The jaw's opening at frame `t` (rad): 0.05 to 0.4.
pub(super) fn jaw_cycle(t: f64) -> f64 {
    0.225 + 0.175 * (TAU * t / 40.0).sin()
}

/// The ECM's joints at frame `t`.
fn ecm_cycle(t: f64) -> [f64; 4] {
    let c = |amp: f64, period: f64, phase: f64| amp * (TAU * t / period + phase).sin();
    [
        ECM_HOME[0] + c(0.03, 90.0, 0.0),
        ECM_HOME[1] + c(0.03, 60.0, 0.5),
        ECM_HOME[2] + c(0.005, 75.0, 1.0),
        ECM_HOME[3] + c(0.05, 50.0, 2.0),
    ]
}

/// Whether a marker sits on a cylinder's surface (the shaft): those on its
/// far side are hidden (sample data README); other markers are always seen
/// when in the image.
pub(super) fn on_shaft(robot: &RobotDescription, m: &crate::format::PointDesc) -> bool {
    robot.cylinders.iter().any(|c| {
        let (p, d, x) = (Vector3::from(c.point), Vector3::from(c.direction).normalize(), Vector3::from(m.position));
        let radial = (x - p) - d * (x - p).dot(&d);
        c.link == m.link && (radial.norm() - c.radius).abs() < 1e-4
    })
}

/// Whether a shaft marker faces the camera: its outward normal is its
/// offset from the link's z axis (the shaft's axis).
pub(super) fn faces(camera_from_link: &Pose<f64>, position: &Vector3<f64>) -> bool {
    let radial = Vector3::new(position.x, position.y, 0.0);
    let p = camera_from_link * Point3::from(*position);
    let n = camera_from_link.rotation * radial.normalize();
    // The camera sits at the origin: visible when the normal points towards it.
    n.dot(&(-p.coords).normalize()) > 0.1
}

/// A built-in feature's link (the built-in descriptions name known links).
pub(super) fn link_of(l: &crate::format::LinkRef) -> Link {
    crate::format::link(l, 0, "robot").expect("the built-in PSM names known links")
}

/// The hidden joints of the PSM scenes (the paper's n_b: the arm's four).
pub(super) const N_B: usize = 4;

/// What every da Vinci scene starts from: the built-in PSM and ECM, the
/// endoscope, and the poses the scene is placed by.
pub(super) struct Setup {
    pub robot: RobotDescription,
    pub chain: DhChain<f64>,
    pub cameras: Vec<CameraDesc>,
    /// Each camera from the rig, as poses.
    pub cams_from_rig: Vec<Pose<f64>>,
    /// The markers ([`markers_and_shafts`]) and the cylinders' links.
    pub markers: Markers,
    pub shaft_links: Vec<Link>,
    pub ecm_robot: RobotDescription,
    pub ecm_chain: DhChain<f64>,
    /// T^c_{c_n}: the camera at the ECM's last frame.
    pub camera_from_last: Pose<f64>,
    /// The ECM's base from the camera at [`ECM_HOME`].
    pub camera_base_from_camera: Pose<f64>,
    /// [`nominal_camera_from_base`].
    pub nominal: Pose<f64>,
    /// The PSM's end effector at [`PSM_HOME`].
    pub home: Pose<f64>,
}

impl Setup {
    pub(super) fn new() -> Self {
        let robot = psm();
        let chain = robot.chain::<f64>(0, "robot").expect("built-in PSM chain");
        let cameras = endoscope();
        let cams_from_rig =
            cameras.iter().map(|c| crate::format::pose::<f64>(&c.camera_from_rig, 0, "").expect("rigid built-in rig")).collect();
        let (markers, shaft_links) = markers_and_shafts(&robot);
        let ecm_robot = ecm();
        let ecm_chain = ecm_robot.chain::<f64>(0, "camera_arm").expect("built-in ECM chain");
        let camera_from_last = Pose::identity();
        let camera_base_from_camera = ecm_chain.chain(0, 4, &ECM_HOME) * camera_from_last.inverse();
        let nominal = nominal_camera_from_base(&robot, &chain);
        let home = chain.end_effector_pose(0, &PSM_HOME);
        Setup { robot, chain, cameras, cams_from_rig, markers, shaft_links, ecm_robot, ecm_chain, camera_from_last, camera_base_from_camera, nominal, home }
    }
}

/// The ECM's true joints at frame `t` and their readings (bias plus the
/// frame's white noise, eq:simulated_joint_noise_2); both empty with a
/// stationary camera, which draws nothing.
pub(super) fn ecm_readings(p: &Params, bias: &[f64], eye_in_hand: bool, t: f64, rng: &mut super::SimRng) -> (Vec<f64>, Vec<f64>) {
    if !eye_in_hand {
        return (Vec::new(), Vec::new());
    }
    let qc = ecm_cycle(t);
    let read = (0..4).map(|i| qc[i] + bias[i] + normal(rng, 0.0, p.ecm_noise[i])).collect();
    (qc.to_vec(), read)
}

/// A PSM's markers in `robot`'s order: link, position, whether on the shaft.
pub(super) type Markers = Vec<(Link, Vector3<f64>, bool)>;

/// The built-in PSM's markers and its cylinders' links.
pub(super) fn markers_and_shafts(robot: &RobotDescription) -> (Markers, Vec<Link>) {
    let markers = robot.points.iter().map(|m| (link_of(&m.link), Vector3::from(m.position), on_shaft(robot, m))).collect();
    (markers, robot.cylinders.iter().map(|c| link_of(&c.link)).collect())
}

/// What camera `cam` (at `cam_from_base` from the PSM's base) sees of the
/// PSM at joints `q`, before the detector's noise: the pixels of the
/// markers that face it, and the shaft's two occluding contours when a
/// stretch of the shaft is in the image.
pub(super) fn tool_images(
    robot: &RobotDescription,
    chain: &DhChain<f64>,
    markers: &[(Link, Vector3<f64>, bool)],
    shaft_links: &[Link],
    cam: &CameraDesc,
    cam_from_base: &Pose<f64>,
    q: &[f64],
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut pixels = Vec::new();
    for &(link, pos, shaft) in markers {
        let Some(base_from_link) = chain.link_pose(0, link, q) else { continue };
        let cam_from_link = cam_from_base * base_from_link;
        if shaft && !faces(&cam_from_link, &pos) {
            continue;
        }
        pixels.extend(project(cam, &(cam_from_link * Point3::from(pos)).coords));
    }
    let mut lines = Vec::new();
    for (c, &link) in robot.cylinders.iter().zip(shaft_links) {
        let Some(base_from_link) = chain.link_pose(0, link, q) else { continue };
        let cam_from_link = cam_from_base * base_from_link;
        let p0 = cam_from_link * Point3::from(Vector3::from(c.point));
        let d = cam_from_link.rotation * Vector3::from(c.direction);
        // A line detector sees the shaft only if a stretch of it is in
        // the image: test the axis point next to the link's origin,
        // where the shaft ends at the wrist.
        let origin = cam_from_link.translation.vector;
        let end = p0.coords + d * (origin - p0.coords).dot(&d);
        if project(cam, &end).is_some() {
            if let Some(pair) = cylinder_contours(cam, &p0.coords, &d, c.radius) {
                lines.extend(pair);
            }
        }
    }
    (pixels, lines)
}

/// One trial of the scene: `eye_in_hand` puts the endoscope on the ECM.
pub fn simulate(p: &Params, eye_in_hand: bool, seed: u64, steps: usize) -> Sequence {
    let mut out = super::Collect::default();
    simulate_to(p, eye_in_hand, seed, steps, &mut out).expect("collecting in memory does not fail");
    out.0.expect("a simulation writes its header")
}

/// [`simulate`] into `sink`, frame by frame.
pub fn simulate_to(p: &Params, eye_in_hand: bool, seed: u64, steps: usize, sink: &mut dyn super::Sink) -> std::io::Result<()> {
    let mut rng = trial_rng(if eye_in_hand { 2 } else { 1 }, seed);
    let Setup { robot, chain, cameras, cams_from_rig, markers, shaft_links, ecm_robot, ecm_chain, camera_from_last, camera_base_from_camera, nominal, home } =
        Setup::new();
    let n_b = N_B;

    // The world: the true camera (at the ECM's home pose when on the arm).
    let camera_from_base_home = nominal;
    // T^{c_b}_b with the camera where the stationary one is at ECM_HOME.
    let camera_base_from_base = camera_base_from_camera * camera_from_base_home;

    // Per-trial errors.
    let base_error = calibration_error(&mut rng, &p.calibration_variance); // T^{b-}_b
    let psm_bias: Vec<f64> = p.psm_bias.iter().map(|&a| uniform(&mut rng, -a, a)).collect();
    let ecm_bias: Vec<f64> = p.ecm_bias.iter().map(|&a| uniform(&mut rng, -a, a)).collect();

    // eq:simulated_hand_eye_noise_2: the calibration the filter is given.
    let (camera_from_base_hdr, camera_arm, camera_base_from_base_hdr) = if eye_in_hand {
        let arm = CameraArmDesc { robot: ecm_robot.clone(), camera_from_last_link: rows(&camera_from_last) };
        (None, Some(arm), Some(rows(&(camera_base_from_base * base_error.inverse()))))
    } else {
        (Some(rows(&(camera_from_base_home * base_error.inverse()))), None, None)
    };
    let header = Header {
        format: "lumped-sequence".into(),
        version: 1,
        robot: robot.clone(),
        n_b,
        cameras: cameras.clone(),
        camera_from_base: camera_from_base_hdr,
        camera_arm,
        camera_base_from_base: camera_base_from_base_hdr,
        // The paper's filter (Table "Parameters used for particle filter to
        // track da Vinci tools") is the replay default; only N is suggested.
        filter: Some(FilterDesc { particles: Some(1000), ..FilterDesc::default() }),
    };
    sink.header(&header)?;
    let scene = Sequence::of_header(header).scene::<f64>().expect("the simulated header describes a scene");

    let base_from_camera = camera_from_base_home.inverse();
    let mut q = PSM_HOME.to_vec();
    let mut orientation = home.rotation;
    for t in 0..steps {
        let tf = t as f64;
        // Target pose: cyclical position (+ 1 mm noise), random-walk orientation.
        let noise = Vector3::from_fn(|_, _| normal(&mut rng, 0.0, p.position_noise));
        let position = home.translation.vector + base_from_camera.rotation * position_cycle(tf) + noise;
        if t > 0 {
            orientation *= rotation_step(&mut rng, p.orientation_step);
        }
        let target = Pose::from_parts(position.into(), orientation);
        ik::solve(&chain, &mut q, &target);
        q[6] = jaw_cycle(tf);
        let readings: Vec<f64> = (0..7).map(|i| q[i] + psm_bias[i] + p.psm_stretch[i] * q[i]).collect();

        let (qc, qc_read) = ecm_readings(p, &ecm_bias, eye_in_hand, tf, &mut rng);
        let camera_from_base_true = if eye_in_hand {
            camera_from_last * ecm_chain.chain(0, 4, &qc).inverse() * camera_base_from_base
        } else {
            camera_from_base_home
        };

        let mut frame = FrameDesc { t: tf * super::DT, joints: readings.clone(), camera_joints: qc_read.clone(), ..FrameDesc::default() };
        for (cam, cam_from_rig) in cameras.iter().zip(&cams_from_rig) {
            let (pixels, lines) = tool_images(&robot, &chain, &markers, &shaft_links, cam, &(cam_from_rig * camera_from_base_true), &q);
            frame.points.push(p.detector.points(&mut rng, cam, &pixels));
            frame.edges.push(p.detector.edges(&mut rng, cam, &lines));
        }

        // Ground truth, and the Lumped Error it implies for this header's
        // n_b (T_L = (T^c_{b-})^-1 T^c_b FK_nb(q) FK_nb(q~)^-1).
        let ee_true = camera_from_base_true * chain.end_effector_pose(0, &q);
        let calibrated = scene.mount.camera_from_base(&qc_read);
        let lumped = lumped_error_from_truth(&calibrated, &camera_from_base_true, &chain.chain(0, n_b, &q), &chain.chain(0, n_b, &readings));
        frame.truth = Some(Truth {
            camera_from_end_effector: Some(rows(&ee_true)),
            joints: Some(q.clone()),
            camera_joints: eye_in_hand.then(|| qc.clone()),
            lumped: Some(vector_from_pose(&lumped)),
        });
        sink.frame(frame)?;
    }
    Ok(())
}

