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
