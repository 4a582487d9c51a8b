//! Forward kinematics against published parameters and independently
//! computed poses (data/robots), in f64 and f32.

use lumped::kinematics::Kinematics;
use lumped::{DhChain, Link};
use lumped_tests::{chain, robot, rows};

#[test]
fn psm_reproduces_reference_fk_to_a_nanometre() {
    let (desc, raw) = robot("psm_large_needle_driver");
    let k = chain(&desc);
    let cases = raw["reference_fk"]["cases"].as_array().expect("reference_fk.cases");
    assert!(cases.len() >= 3);
    for case in cases {
        let q: Vec<f64> = serde_json::from_value(case["q"].clone()).unwrap();
        let want: [[f64; 4]; 4] = serde_json::from_value(case["base_from_frame6"].clone()).unwrap();
        let got = k.chain(0, 6, &q).to_homogeneous();
        for i in 0..3 {
            // The file carries 9 decimals: rounding is below 5e-10.
            assert!((got[(i, 3)] - want[i][3]).abs() < 1e-9, "q={q:?} translation {i}: {} vs {}", got[(i, 3)], want[i][3]);
            for j in 0..3 {
                assert!((got[(i, j)] - want[i][j]).abs() < 1e-9, "q={q:?} R[{i}][{j}]");
            }
        }
    }
}

#[test]
fn f32_agrees_with_f64_to_f32_precision() {
    let (desc, _) = robot("psm_large_needle_driver");
    let k64 = chain(&desc);
    let k32: DhChain<f32> = desc.chain(0, "robot").unwrap();
    let q = [0.1, -0.2, 0.15, 0.3, -0.4, 0.5, 0.6];
    let q32 = q.map(|x| x as f32);
    for link in [Link::Frame(4), Link::Frame(6), Link::JAW_LEFT, Link::JAW_RIGHT] {
        let a = k64.link_pose(0, link, &q).unwrap().to_homogeneous();
        let b = k32.link_pose(0, link, &q32).unwrap().to_homogeneous();
        // Entries are O(1) and lengths O(0.5 m): a few f32 ulps (1.2e-7 each).
        let d = (a.map(|x| x as f32) - b).abs().max();
        assert!(d < 2e-6, "{link:?}: {d}");
    }
}

#[test]
fn jaws_turn_by_half_the_opening_each() {
    // FORMATS.md: jaw_left = frame 6 * R_z(+g/2), jaw_right = frame 6 * R_z(-g/2).
    let (desc, _) = robot("psm_large_needle_driver");
    let k = chain(&desc);
    let q = [0.0, 0.1, 0.12, 0.2, 0.1, -0.3, 0.8];
    let f6 = k.link_pose(0, Link::Frame(6), &q).unwrap();
    let l = k.link_pose(0, Link::JAW_LEFT, &q).unwrap();
    let r = k.link_pose(0, Link::JAW_RIGHT, &q).unwrap();
    let rel_l = f6.inverse() * l;
    let rel_r = f6.inverse() * r;
    assert!((rel_l.rotation.angle() - 0.4).abs() < 1e-12 && rel_l.rotation.axis().unwrap().z > 0.999);
    assert!((rel_r.rotation.angle() - 0.4).abs() < 1e-12 && rel_r.rotation.axis().unwrap().z < -0.999);
    assert!(rel_l.translation.vector.norm() < 1e-15);
}

#[test]
fn end_effector_offset_is_applied_in_the_last_frame() {
    let (desc, _) = robot("psm_large_needle_driver");
    let k = chain(&desc);
    let q = [0.1, -0.2, 0.15, 0.3, -0.4, 0.5, 0.0];
    let f6 = k.chain(0, 6, &q);
    let ee = k.end_effector_pose(0, &q);
    let offset = rows(&desc.end_effector.as_ref().unwrap().offset);
    assert!(((f6 * offset).to_homogeneous() - ee.to_homogeneous()).abs().max() < 1e-15);
    assert!(((f6.inverse() * ee).translation.vector.y - 0.0102).abs() < 1e-15);
}

#[test]
fn baxter_and_ecm_load_with_published_lengths() {
    // The elbow offset d = 0.36442 m is the URDF's (data README).
    let (b, _) = robot("baxter_right_arm");
    let kb = chain(&b);
    assert_eq!(kb.joint_count(), 7);
    assert_eq!(kb.rows()[2].d, 0.36442);
    let (e, _) = robot("ecm");
    let ke = chain(&e);
    assert_eq!(ke.reading_count(), 4);
    // With all joints at zero the ECM's tip lies on its insertion axis at
    // d_4 - offset_3 = 0.3829 - 0.3822 = 0.0007 m from the remote centre.
    let tip = ke.chain(0, 4, &[0.0; 4]);
    assert!((tip.translation.vector.norm() - 0.0007).abs() < 1e-12);
}

/// A robot a user writes against the trait: the PSM's rows as the paper's
/// explicit T_x and T_z matrices, with the provided `error_transform`.
struct MatrixPsm {
    rows: Vec<(bool, f64, f64, f64, f64)>, // (prismatic, alpha, a, d, offset)
}

impl Kinematics<f64> for MatrixPsm {
    fn joint_count(&self) -> usize {
        self.rows.len()
    }
    fn joint_kind(&self, i: usize) -> lumped::JointKind {
        if self.rows[i].0 { lumped::JointKind::Prismatic } else { lumped::JointKind::Revolute }
    }
    fn joint_transform(&self, i: usize, q: f64) -> lumped::Pose<f64> {
        use lumped::nalgebra::Matrix4;
        let (prismatic, alpha, a, d, offset) = self.rows[i];
        let (theta, d) = if prismatic { (0.0, d + offset + q) } else { (offset + q, d) };
        let (ca, sa, ct, st) = (alpha.cos(), alpha.sin(), theta.cos(), theta.sin());
        #[rustfmt::skip]
        let tx = Matrix4::new(1.0, 0.0, 0.0, a,  0.0, ca, -sa, 0.0,  0.0, sa, ca, 0.0,  0.0, 0.0, 0.0, 1.0);
        #[rustfmt::skip]
        let tz = Matrix4::new(ct, -st, 0.0, 0.0,  st, ct, 0.0, 0.0,  0.0, 0.0, 1.0, d,  0.0, 0.0, 0.0, 1.0);
        let m = tx * tz;
        let rows = [0, 1, 2, 3].map(|r| [0, 1, 2, 3].map(|c| m[(r, c)]));
        lumped::se3::pose_from_rows(&rows).unwrap()
    }
    fn reading_count(&self) -> usize {
        self.rows.len()
    }
}

#[test]
fn a_user_robot_through_the_trait_matches_the_dh_table() {
    let (desc, _) = robot("psm_large_needle_driver");
    let k = chain(&desc);
    let user = MatrixPsm {
        rows: desc.joints.iter().map(|j| (j.kind == "prismatic", j.alpha, j.a, j.d, j.offset)).collect(),
    };
    for q in [[0.0; 6], [0.1, -0.2, 0.15, 0.3, -0.4, 0.5], [-0.7, 0.4, 0.05, 2.0, 1.0, -1.2]] {
        let a = k.chain(0, 6, &q).to_homogeneous();
        let b = user.chain(0, 6, &q).to_homogeneous();
        assert!((a - b).abs().max() < 1e-12);
        // The provided error_transform has the split property of Claim 1's proof.
        for (i, &qi) in q.iter().enumerate() {
            let lhs = user.joint_transform(i, qi + 0.03);
            let rhs = user.error_transform(i, 0.03) * user.joint_transform(i, qi);
            assert!((lhs.to_homogeneous() - rhs.to_homogeneous()).abs().max() < 1e-12, "joint {i}");
            let closed = k.error_transform(i, 0.03).to_homogeneous();
            assert!((closed - user.error_transform(i, 0.03).to_homogeneous()).abs().max() < 1e-12);
        }
    }
}
