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

#[test]
fn snake_like_instruments_are_refused_by_name() {
    let e = dvrk::load_arm::<f64>(&share(), &share().join("arm/PSM_MANUAL.json"), Some("NEEDLE_DRIVER:400117")).unwrap_err();
    assert_eq!(e.field, "snake-like");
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
