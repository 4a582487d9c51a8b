//! dVRK kinematics files (arm + tool, comments, `joints` or `links`,
//! 1.5708) load into the same chains as the FORMATS.md descriptions.

use lumped::kinematics::Kinematics;
use lumped::Link;
use lumped_tests::{chain, robot};
use lumped_tools::dvrk;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/dvrk").join(name)
}

#[test]
fn psm_arm_plus_tool_matches_the_robot_description() {
    let loaded = dvrk::load::<f64>(&fixture("psm_arm.json"), Some(&fixture("large_needle_driver.json"))).unwrap();
    let (desc, raw) = robot("psm_large_needle_driver");
    let reference = chain(&desc);
    assert_eq!(loaded.joint_count(), 6);
    assert_eq!(loaded.reading_count(), 7, "the tool's jaw adds a reading");
    for q in [[0.0; 7], [0.1, -0.2, 0.15, 0.3, -0.4, 0.5, 0.6], [-0.7, 0.4, 0.05, 2.0, 1.0, -1.2, 0.1]] {
        for link in [Link::Frame(3), Link::Frame(6), Link::JAW_LEFT, Link::JAW_RIGHT] {
            let a = loaded.link_pose(0, link, &q).unwrap().to_homogeneous();
            let b = reference.link_pose(0, link, &q).unwrap().to_homogeneous();
            assert!((a - b).abs().max() < 1e-12, "{link:?} at {q:?}");
        }
        let a = loaded.end_effector_pose(0, &q).to_homogeneous();
        let b = reference.end_effector_pose(0, &q).to_homogeneous();
        assert!((a - b).abs().max() < 1e-12, "tool's tooltip-offset, not the arm's");
    }
    // And the published reference poses, to 1e-9 m (1.5708 snapped to pi/2).
    for case in raw["reference_fk"]["cases"].as_array().unwrap() {
        let mut q: Vec<f64> = serde_json::from_value(case["q"].clone()).unwrap();
        q.push(0.0);
        let want: [[f64; 4]; 4] = serde_json::from_value(case["base_from_frame6"].clone()).unwrap();
        let got = loaded.chain(0, 6, &q).to_homogeneous();
        for i in 0..3 {
            assert!((got[(i, 3)] - want[i][3]).abs() < 1e-9);
        }
    }
}

#[test]
fn ecm_links_format_matches_the_robot_description() {
    let loaded = dvrk::load::<f64>(&fixture("ecm.json"), None).unwrap();
    let (desc, _) = robot("ecm");
    let reference = chain(&desc);
    let q = [0.2, -0.1, 0.08, 0.4];
    let d = (loaded.chain(0, 4, &q).to_homogeneous() - reference.chain(0, 4, &q).to_homogeneous()).abs().max();
    assert!(d < 1e-12);
    assert_eq!(loaded.reading_count(), 4);
}

#[test]
fn broken_files_name_the_field() {
    let e = dvrk::parse("{ \"DH\": { \"joints\": [ { \"alpha\": 0, \"A\": 0, \"theta\": 0, \"D\": 0, \"type\": \"spherical\" } ] } }", "x.json").unwrap_err();
    assert_eq!(e.field, "DH.joints[0].type");
    let e = dvrk::parse("{ \"DH\": { \"convention\": \"standard\", \"joints\": [ { \"alpha\": 0, \"A\": 0, \"theta\": 0, \"D\": 0, \"type\": \"revolute\" } ] } }", "x.json").unwrap_err();
    assert!(e.message.contains("only modified"), "{e}");
    let e = dvrk::parse("{ \"DH\": { \"links\": [ { \"alpha\": 0, \"theta\": 0, \"D\": 0, \"type\": \"revolute\" } ] } }", "x.json").unwrap_err();
    assert_eq!(e.field, "DH.links[0].A");
    assert!(dvrk::parse("// just a comment", "x.json").is_err());
}

/// Errors give the line of the field in the file (its comments counted),
/// or of the innermost enclosing value that exists when the field is
/// missing; the expected lines are found here by searching the text.
#[test]
fn broken_files_give_the_line_of_the_field() {
    let text = std::fs::read_to_string(share().join("tool/LARGE_NEEDLE_DRIVER_400006.json")).unwrap();
    let line_with = |t: &str, needle: &str| t.lines().position(|l| l.contains(needle)).unwrap() + 1;
    // A limit out of order: the line of the second row's qmin.
    let second = text.replacen("\"qmin\": -1.39626", "\"qmin\": 3.0", 1);
    let e = dvrk::parse(&second, "x.json").unwrap_err();
    assert_eq!((e.field.as_str(), e.line), ("DH.joints[1].qmin", line_with(&second, "\"qmin\": 3.0")), "{e}");
    assert!(e.to_string().starts_with(&format!("line {}: ", e.line)), "{e}");
    // A missing field: the line where its row begins.
    let missing = text.replacen("\"type\"", "\"kind\"", 1);
    let e = dvrk::parse(&missing, "x.json").unwrap_err();
    assert_eq!(e.field, "DH.joints[0].type", "{e}");
    assert_eq!(e.line, line_with(&missing, "\"name\": \"roll\"") - 1, "{e}");
    // The jaw's limits, after a comment on the line before.
    let jaw = text.replacen("\"qmin\": -0.698132", "\"qmin\": \"-40 deg\"", 1);
    let e = dvrk::parse(&jaw, "x.json").unwrap_err();
    assert_eq!((e.field.as_str(), e.line), ("jaw.qmin", line_with(&jaw, "-40 deg")), "{e}");
    // Not JSON: the parser's line.
    let broken = text.replacen("\"qmax\": 1.39626,", "\"qmax\": 1.39626,,", 1);
    assert_eq!(dvrk::parse(&broken, "x.json").unwrap_err().line, line_with(&broken, ",,"));
    // An arm configuration naming a kinematics file that does not exist.
    let dir = std::env::temp_dir().join(format!("lumped-dvrk-lines-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("ECM_NOWHERE.json");
    let ecm = std::fs::read_to_string(share().join("arm/ECM_UP.json")).unwrap().replace("kinematic/ECM.json", "kinematic/NOWHERE.json");
    std::fs::write(&config, &ecm).unwrap();
    let e = dvrk::load_arm::<f64>(&share(), &config, None).unwrap_err();
    assert_eq!((e.field.as_str(), e.line), ("kinematic", line_with(&ecm, "NOWHERE")), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

// ---- The dVRK's current layout: share folder, arm configurations, tool index.

fn share() -> PathBuf {
    fixture("share")
}

/// One modified-DH row, built from its definition (Craig): `R_x(alpha)
/// T_x(a) R_z(theta) T_z(d)` as 4x4 matrices, independently of the core.
fn craig(alpha: f64, a: f64, theta: f64, d: f64) -> lumped::nalgebra::Matrix4<f64> {
    let (sa, ca) = alpha.sin_cos();
    let (st, ct) = theta.sin_cos();
    lumped::nalgebra::Matrix4::new(
        ct, -st, 0.0, a, //
        st * ca, ct * ca, -sa, -sa * d, //
        st * sa, ct * sa, ca, ca * d, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// The PSM with the large needle driver from the fixtures' numbers, by hand:
/// (alpha, a, joint offset, d, prismatic) per row, then the tooltip.
fn psm_by_hand(q: &[f64], roll_d: f64, tooltip: [[f64; 4]; 4]) -> lumped::nalgebra::Matrix4<f64> {
    use std::f64::consts::FRAC_PI_2 as H;
    let rows = [(H, 0.0, H, 0.0, false), (-H, 0.0, -H, 0.0, false), (H, 0.0, -0.4318, 0.0, true), (0.0, 0.0, 0.0, roll_d, false), (-H, 0.0, -H, 0.0, false), (-H, 0.0091, -H, 0.0, false)];
    let mut m = lumped::nalgebra::Matrix4::<f64>::identity();
    for ((alpha, a, offset, d, prismatic), q) in rows.into_iter().zip(q) {
        m *= if prismatic { craig(alpha, a, 0.0, d + offset + q) } else { craig(alpha, a, offset + q, d) };
    }
    m * lumped::nalgebra::Matrix4::from_fn(|i, j| tooltip[i][j])
}

const ISI_TIP: [[f64; 4]; 4] = [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0102], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

fn qs() -> [[f64; 7]; 3] {
    [[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.3], [0.1, -0.2, 0.15, 0.3, -0.4, 0.5, 0.6], [-0.7, 0.4, 0.05, 2.0, 1.0, -1.2, 0.1]]
}

fn max_diff(a: &lumped::nalgebra::Matrix4<f64>, b: &lumped::nalgebra::Matrix4<f64>) -> f64 {
    (a - b).abs().max()
}

/// The current spelling `tooltip_offset` gives the end effector (a loader
/// that reads only `tooltip-offset` leaves it at the last DH frame, 90 and
/// more degrees off); the arm configuration resolves its tool through the
/// index; nothing in the dVRK's own keys is reported as skipped.
#[test]
fn current_layout_arm_configuration_with_tooltip_offset() {
    let arm = share().join("arm/PSM_LARGE_NEEDLE_DRIVER_400006.json");
    let r = dvrk::load_arm::<f64>(&share(), &arm, None).unwrap();
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    assert_eq!(r.chain.reading_count(), 7);
    for q in qs() {
        let got = r.chain.end_effector_pose(0, &q).to_homogeneous();
        let want = psm_by_hand(&q, 0.4162, ISI_TIP);
        assert!(max_diff(&got, &want) < 1e-12, "{q:?}: {got} vs {want}");
    }
    // The same files by path give the same chain.
    let direct = dvrk::load_robot::<f64>(&share().join("kinematic/PSM.json"), Some(&share().join("tool/LARGE_NEEDLE_DRIVER_400006.json"))).unwrap();
    assert_eq!(direct.chain, r.chain);
}

#[test]
fn older_layout_hyphenated_tooltip_links_lower_case() {
    let r = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("OLD_NEEDLE_DRIVER:400199")).unwrap();
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    assert_eq!(r.chain.reading_count(), 6, "no jaw in this file");
    for q in qs() {
        let got = r.chain.end_effector_pose(0, &q[..6]).to_homogeneous();
        assert!(max_diff(&got, &psm_by_hand(&q, 0.4162, ISI_TIP)) < 1e-12);
    }
    // A second name of the same entry, and the model alone, find it too.
    for name in ["NEEDLE_DRIVER_OLD:400199", ":400199"] {
        assert_eq!(dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some(name)).unwrap().chain, r.chain);
    }
}

#[test]
fn several_index_entries_are_told_apart_by_version() {
    let geared = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_S_GEARED.json"), None).unwrap();
    let q = qs()[1];
    let got = geared.chain.end_effector_pose(0, &q).to_homogeneous();
    assert!(max_diff(&got, &psm_by_hand(&q, 0.4200, ISI_TIP)) < 1e-12, "version 14 is the geared file");
    let old = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("LARGE_NEEDLE_DRIVER:420006[3]")).unwrap();
    assert!(max_diff(&old.chain.end_effector_pose(0, &q).to_homogeneous(), &psm_by_hand(&q, 0.4100, ISI_TIP)) < 1e-12);
    let e = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("LARGE_NEEDLE_DRIVER:420006")).unwrap_err();
    assert!(e.message.contains("give a version"), "{e}");
    let e = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), None).unwrap_err();
    assert!(e.message.contains("MANUAL") && e.field == "tool", "{e}");
    let e = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("NO_SUCH_TOOL:999999")).unwrap_err();
    assert!(e.message.contains("no tool"), "{e}");
}

/// The ECM's `endoscope` sets its tip as the dVRK does: a fixed frame
/// change, then -30 degrees about x for an `_UP` scope.
#[test]
fn ecm_configuration_with_an_angled_endoscope() {
    let r = dvrk::load_arm::<f64>(&share(), &share().join("arm/ECM_UP.json"), None).unwrap();
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    let (desc, _) = robot("ecm");
    let q = [0.2, -0.1, 0.08, 0.4];
    let last = chain(&desc).chain(0, 4, &q).to_homogeneous();
    let c = (30f64).to_radians().cos();
    let s = (30f64).to_radians().sin();
    // [[0,1,0],[-1,0,0],[0,0,1]] R_x(-30 deg), written out.
    let tip = lumped::nalgebra::Matrix4::new(0.0, c, s, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -s, c, 0.0, 0.0, 0.0, 0.0, 1.0);
    assert!(max_diff(&r.chain.end_effector_pose(0, &q).to_homogeneous(), &(last * tip)) < 1e-12);
}

/// A snake-like (5 mm) instrument as the dVRK builds it, by hand: the PSM's
/// first 3 rows, the tool's 5 (roll, two bending disks of two rows), the
/// joint values split as the dVRK's `UpdateStateJointKinematics` does
/// (rows 4 and 7 take half of joint 4, rows 5 and 6 half of joint 5), then
/// the tooltip with its 0.7071 entries as the exact 1/sqrt(2).
fn snake_by_hand(q: &[f64]) -> lumped::nalgebra::Matrix4<f64> {
    use std::f64::consts::FRAC_PI_2 as H;
    let rows = [
        (H, 0.0, H, 0.0, false),
        (-H, 0.0, -H, 0.0, false),
        (H, 0.0, -0.4318, 0.0, true),
        (0.0, 0.0, 0.0, 0.4024, false),
        (-H, 0.0, -H, 0.0, false),
        (-H, 0.0034, 0.0, 0.0, false),
        (0.0, 0.0034, 0.0, 0.0, false),
        (H, 0.0034, H, 0.0, false),
    ];
    let values = [q[0], q[1], q[2], q[3], q[4] / 2.0, q[5] / 2.0, q[5] / 2.0, q[4] / 2.0];
    let mut m = lumped::nalgebra::Matrix4::<f64>::identity();
    for ((alpha, a, offset, d, prismatic), q) in rows.into_iter().zip(values) {
        m *= if prismatic { craig(alpha, a, 0.0, d + offset + q) } else { craig(alpha, a, offset + q, d) };
    }
    let s = 0.5f64.sqrt();
    m * lumped::nalgebra::Matrix4::new(s, s, 0.0, 0.0, 0.0, 0.0, -1.0, -0.0171, -s, s, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
}

/// A snake-like tool loads as 8 rows and the jaw; its readings are the
/// dVRK's 8 kinematic joint values, which `kinematic_readings` makes from
/// the 6 joint values as the dVRK does; the end effector matches the
/// construction by hand. A tool file with the wrong number of rows for its
/// kind is refused, as the dVRK refuses it.
#[test]
fn snake_like_instruments_have_eight_rows_from_six_joints() {
    let r = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("NEEDLE_DRIVER:400117")).unwrap();
    assert!(r.snake_like && r.skipped.is_empty(), "{:?}", r.skipped);
    assert_eq!((r.chain.joint_count(), r.chain.reading_count()), (8, 9));
    for q in qs().into_iter().chain([[0.3, 0.2, 0.12, -1.0, 0.7, -0.6, 0.4]]) {
        let kin = r.kinematic_readings(&q).unwrap();
        assert_eq!(kin.len(), 9);
        assert_eq!(kin[8], q[6], "the jaw stays the last reading");
        let got = r.chain.end_effector_pose(0, &kin).to_homogeneous();
        let want = snake_by_hand(&q);
        assert!(max_diff(&got, &want) < 1e-9, "{q:?}: {got} vs {want}");
    }
    assert_eq!(r.kinematic_readings(&[0.0; 9]), None, "the 8 kinematic values are not joint values");
    // A wrist row's limits are half a joint's: 22.5 degrees.
    let (lo, hi) = r.chain.reading_limits(4).unwrap();
    assert!(lo == -hi && (hi - std::f64::consts::FRAC_PI_8).abs() < 1e-7, "{lo} {hi}");
    // Another tool: the readings are its joint values as they are.
    let lnd = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_LARGE_NEEDLE_DRIVER_400006.json"), None).unwrap();
    assert!(!lnd.snake_like);
    assert_eq!(lnd.kinematic_readings(&qs()[1]).as_deref(), Some(&qs()[1][..]));
    // Row counts as the dVRK checks them.
    let text = std::fs::read_to_string(share().join("tool/NEEDLE_DRIVER_400117.json")).unwrap();
    let arm = dvrk::parse(&std::fs::read_to_string(share().join("kinematic/PSM.json")).unwrap(), "PSM.json").unwrap();
    let not_snake = dvrk::parse(&text.replacen("\"snake-like\" : true", "\"snake-like\" : false", 1), "t.json").unwrap();
    assert_eq!(dvrk::chain::<f64>(&arm, Some(&not_snake)).unwrap_err().field, "DH.joints");
    let lnd_text = std::fs::read_to_string(share().join("tool/LARGE_NEEDLE_DRIVER_400006.json")).unwrap();
    let three_rows_snake = dvrk::parse(&lnd_text.replacen("{", "{ \"snake-like\": true,", 1), "t.json").unwrap();
    assert_eq!(dvrk::chain::<f64>(&arm, Some(&three_rows_snake)).unwrap_err().field, "DH.joints");
    assert_eq!(dvrk::parse(&text.replacen("\"snake-like\" : true", "\"snake-like\" : 1", 1), "t.json").unwrap_err().field, "snake-like");
}

/// A snake-like instrument is tracked: a scene of its own (markers on the
/// shaft, on both bending disks and the jaws; the sample's stereo camera),
/// readings in the dVRK's 8 kinematic values with biased wrist joints and a
/// mis-calibrated camera, detections projected by hand from the truth. With
/// Lumped Error + Observable Joints the corrected end effector ends far
/// closer to the truth than calibration only.
#[test]
fn a_snake_like_instrument_is_tracked() {
    use lumped::features::{PointFeature, ToolModel};
    use lumped::filter::{CameraObservations, Frame};
    use lumped::nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
    use lumped::{Config, Mode, Pose, Tracker};
    use rand_core::SeedableRng;
    let r = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("NEEDLE_DRIVER:400117")).unwrap();
    let seq = lumped_tests::sequence("psm_stationary_seed1");
    let mut scene = seq.scene::<f64>().unwrap();
    let lumped::Mount::Stationary { camera_from_base: nominal } = scene.mount else { panic!("a stationary sample") };
    let mut model = ToolModel::default();
    let points = [
        (Link::Frame(4), [0.0025, 0.0, -0.004]),
        (Link::Frame(4), [-0.0025, 0.0, -0.008]),
        (Link::Frame(4), [0.0, 0.0025, -0.012]),
        (Link::Frame(6), [0.0025, 0.0, 0.0015]),
        (Link::Frame(8), [0.0, 0.0025, 0.0015]),
        (Link::JAW_LEFT, [0.0, 0.007, 0.001]),
        (Link::JAW_RIGHT, [0.0, 0.007, -0.001]),
    ];
    for (link, p) in points {
        model.add_point(PointFeature { link, position: Vector3::from(p) }).unwrap();
    }
    scene.robot = r.chain.clone();
    scene.model = model.clone();
    scene.n_b = 4;
    // The camera is 4 mm and 1.5 degrees off its calibration.
    let off = Pose::from_parts(Translation3::new(0.003, -0.002, 0.002), UnitQuaternion::from_euler_angles(0.015, -0.015, 0.01));
    let camera_from_base = nominal * off;
    // Joint values: the sample's, the wrist kept inside the 5 mm tool's
    // range; the truth has biased wrist joints and jaw, and an arm whose
    // yaw and insertion are off (absorbed by the Lumped Error).
    let bias = [0.01, 0.0, 0.002, 0.0, 0.04, -0.03, 0.05];
    let clamp = |q: &[f64]| -> Vec<f64> { q.iter().enumerate().map(|(k, x)| if (4..6).contains(&k) { x.clamp(-0.65, 0.65) } else { *x }).collect() };
    let cams = scene.rig.cameras().to_vec();
    let mut config = Config::paper_dvrk(Mode::LumpedJoints);
    let list = |v: &[f64]| v.iter().copied().collect();
    config.joint_init_halfwidth = list(&[0.004, 0.004, 0.002, 0.004, 0.03, 0.03, 0.03, 0.03, 0.06]);
    config.joint_walk_std = list(&[0.0025, 0.0025, 0.001, 0.0025, 0.0015, 0.0015, 0.0015, 0.0015, 0.005]);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
    let mut t = Box::new(Tracker::<f64, lumped::DhChain<f64>, 600, 16>::with_particles(scene, config, 600, &mut rng).unwrap());
    let (mut tracked, mut calibrated) = (Vec::new(), Vec::new());
    let mut seen = 0;
    for f in seq.frames.iter().take(80) {
        let q = clamp(&f.joints);
        let truth_q: Vec<f64> = q.iter().zip(bias).map(|(a, b)| a + b).collect();
        let (kin, truth) = (r.kinematic_readings(&q).unwrap(), r.kinematic_readings(&truth_q).unwrap());
        // Each camera's detections, projected by hand (pinhole) from the truth.
        let dets: Vec<Vec<[f64; 2]>> = cams
            .iter()
            .map(|c| {
                let k = &c.intrinsics;
                model
                    .points
                    .iter()
                    .filter_map(|p| {
                        let x = c.camera_from_rig * camera_from_base * r.chain.link_pose(0, p.link, &truth)? * Point3::from(p.position);
                        let uv = [k.fx * x.x / x.z + k.cx, k.fy * x.y / x.z + k.cy];
                        (x.z > 0.0 && (0.0..k.width).contains(&uv[0]) && (0.0..k.height).contains(&uv[1])).then_some(uv)
                    })
                    .collect()
            })
            .collect();
        seen += dets.iter().map(Vec::len).sum::<usize>();
        let obs: Vec<CameraObservations<f64>> = dets.iter().map(|d| CameraObservations { points: d, ..Default::default() }).collect();
        t.step(&Frame { joints: &kin, camera_joints: &[], cameras: &obs, time: None }, &mut rng).unwrap();
        let want = camera_from_base * r.chain.end_effector_pose(0, &truth);
        let dist = |p: &Pose<f64>| (p.translation.vector - want.translation.vector).norm();
        tracked.push(dist(&t.camera_from_end_effector().unwrap()));
        calibrated.push(dist(&(nominal * r.chain.end_effector_pose(0, &kin))));
    }
    assert!(seen > 80 * 7, "the camera sees the tool: {seen} detections over 80 frames, 2 cameras");
    let median = |x: &[f64]| {
        let mut v = x[60..].to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (got, before) = (median(&tracked), median(&calibrated));
    assert!(got < 0.25 * before && got < 1.5e-3, "end effector {:.2} mm tracked, {:.2} mm calibration only", got * 1e3, before * 1e3);
}

/// A key that is not the dVRK's is reported, never dropped silently; both
/// tooltip spellings must agree.
#[test]
fn unknown_keys_are_reported_and_conflicts_refused() {
    let text = std::fs::read_to_string(share().join("tool/LARGE_NEEDLE_DRIVER_400006.json")).unwrap();
    let odd = text.replacen("\"jaw\" : {", "\"tooltip_offset_v2\": 1, \"jaw\" : { \"qmid\": 0.1,", 1).replacen("\"name\": \"roll\",", "\"name\": \"roll\", \"theta_offset\": 0.2,", 1);
    let f = dvrk::parse(&odd, "odd.json").unwrap();
    assert_eq!(f.skipped, ["tooltip_offset_v2", "DH.joints[0].theta_offset", "jaw.qmid"]);
    let both = text.replacen("\"tooltip_offset\"", "\"tooltip-offset\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], \"tooltip_offset\"", 1);
    assert_eq!(dvrk::parse(&both, "both.json").unwrap_err().field, "tooltip_offset");
    let bad_limits = text.replacen("\"qmin\": -4.53786", "\"qmin\": 5.0", 1);
    assert_eq!(dvrk::parse(&bad_limits, "x.json").unwrap_err().field, "DH.joints[0].qmin");
}

/// The files' limits reach the tracker: a frame with the insertion read in
/// millimetres (or 0.2 m past its end) is refused, one just past the limit
/// (within the margin for overshoot) is tracked.
#[test]
fn readings_outside_the_files_limits_are_refused() {
    use lumped::filter::{Frame, StepError};
    use lumped::{Config, Mode, Tracker};
    use rand_core::SeedableRng;
    let seq = lumped_tests::sequence("psm_stationary_seed1");
    let mut scene = seq.scene::<f64>().unwrap();
    scene.robot = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_LARGE_NEEDLE_DRIVER_400006.json"), None).unwrap().chain;
    assert_eq!(scene.robot.reading_limits(2), Some((0.0, 0.24)));
    assert_eq!(scene.robot.reading_limits(6), Some((-0.698132, 1.39626)), "the jaw's limits");
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let mut t = Box::new(Tracker::<f64, lumped::DhChain<f64>, 64, 16>::with_particles(scene, Config::paper_dvrk(Mode::LumpedJoints), 64, &mut rng).unwrap());
    let input = seq.frames[0].owned::<f64>(seq.header.cameras.len()).unwrap();
    let obs = input.observations();
    let mut q = input.joints.clone();
    let step = |t: &mut Tracker<f64, lumped::DhChain<f64>, 64, 16>, q: &[f64], rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
        t.step(&Frame { joints: q, camera_joints: &[], cameras: &obs, time: None }, rng).map(|_| ())
    };
    for bad in [115.0, q[2] + 0.2, 0.24 + 0.02] {
        q[2] = bad;
        assert_eq!(step(&mut t, &q, &mut rng), Err(StepError::OutsideLimits), "insertion {bad}");
    }
    q[2] = 0.24 + 0.01; // 4% of the range past qmax: overshoot, tracked
    assert_eq!(step(&mut t, &q, &mut rng), Ok(()));
}

/// A `custom_tool_index` is searched before the share's index; the share's
/// tools stay reachable.
#[test]
fn custom_tool_index() {
    let arm = share().join("arm/PSM_CUSTOM_TOOL.json");
    let r = dvrk::load_arm::<f64>(&share(), &arm, None).unwrap();
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    let q = qs()[2];
    assert!(max_diff(&r.chain.end_effector_pose(0, &q[..6]).to_homogeneous(), &psm_by_hand(&q, 0.4162, ISI_TIP)) < 1e-12);
    let lnd = dvrk::load_arm::<f64>(&share(), &arm, Some("LARGE_NEEDLE_DRIVER:400006")).unwrap();
    assert_eq!(lnd.chain.reading_count(), 7);
}

/// `replay` with the tool's kinematics from dVRK files: the fixture's PSM
/// with the large needle driver has the sample's DH rows, so the particles
/// and the Lumped Error are the same bit for bit, and the end effector
/// differs by the dVRK's tooltip rotation alone (the sample's description
/// has the tooltip's translation without its rotation). A robot that takes
/// another number of readings is refused, naming `robot`.
#[test]
fn replay_takes_the_robot_from_dvrk_files() {
    use lumped_tools::replay::{replay, replay_stream_with_robot, Options};
    let seq = lumped_tests::sequence("psm_stationary_seed1");
    let seq = lumped_tools::format::Sequence { frames: seq.frames[..30].to_vec(), ..seq };
    let opts = Options { mode: lumped::Mode::LumpedJoints, particles: Some(200), seed: 4, ..Default::default() };
    let plain = replay(&seq, opts).unwrap();
    let lnd = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_LARGE_NEEDLE_DRIVER_400006.json"), None).unwrap();
    let mut with = Vec::new();
    let mut frames = seq.frames.iter().cloned().map(Ok);
    replay_stream_with_robot(&seq.header, Some(&lnd.chain), &mut frames, opts, &mut |r| {
        assert!(r.refused.is_none(), "frame {}: {:?}", r.index, r.refused);
        with.push(r.estimate);
        Ok(())
    })
    .unwrap();
    assert_eq!(with.len(), plain.estimates.len());
    let tip = lumped::nalgebra::Matrix3::from_fn(|i, j| ISI_TIP[i][j]);
    for (a, b) in plain.estimates.iter().zip(&with) {
        assert_eq!(a.lumped, b.lumped);
        let (pa, pb) = (lumped_tests::rows(&a.camera_from_end_effector), lumped_tests::rows(&b.camera_from_end_effector));
        assert!((pa.translation.vector - pb.translation.vector).norm() < 1e-12);
        let relative = pa.rotation.to_rotation_matrix().matrix().transpose() * pb.rotation.to_rotation_matrix().matrix();
        assert!((relative - tip).abs().max() < 1e-9, "{relative}");
    }
    let no_jaw = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("OLD_NEEDLE_DRIVER:400199")).unwrap();
    let mut frames = seq.frames.iter().cloned().map(Ok);
    let e = replay_stream_with_robot(&seq.header, Some(&no_jaw.chain), &mut frames, opts, &mut |_| Ok(())).unwrap_err();
    assert!(matches!(&e, lumped_tools::replay::ReplayError::Format(f) if f.field == "robot"), "{e}");
}
