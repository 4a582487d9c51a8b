//! Claim 1 of the paper, numerically, and the Lumped Error algebra around it.
//!
//! Values come from the dVRK PSM and ECM parameters and from random draws;
//! every expectation is a property the paper proves, checked against an
//! independent evaluation of the kinematic chain.

use lumped::camera::Intrinsics;
use lumped::kinematics::Kinematics;
use lumped::lumped::{
    analytical_lumped_error, camera_from_link, eye_in_hand_lumped_error, left_from_right,
    lump_transform, lumped_error_from_truth, right_from_left,
};
use lumped::se3::{pose_from_vector, Pose};
use lumped::{DhChain, Link};
use lumped_tests::{chain, robot};
use lumped::nalgebra::{self, Point3};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn uniform(rng: &mut Xoshiro256PlusPlus, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
}

fn random_pose(rng: &mut Xoshiro256PlusPlus, rot: f64, trans: f64) -> Pose<f64> {
    let v = [(); 6].map(|_| 0.0);
    let mut x = v;
    for (i, e) in x.iter_mut().enumerate() {
        let s = if i < 3 { rot } else { trans };
        *e = uniform(rng, -s, s);
    }
    pose_from_vector(&x)
}

fn assert_pose_eq(a: &Pose<f64>, b: &Pose<f64>, tol: f64, what: &str) {
    let d = (a.to_homogeneous() - b.to_homogeneous()).abs().max();
    assert!(d < tol, "{what}: differ by {d}");
}

/// A PSM with readings, errors (jaw included) and a stereo pair 0.1 m from the tool.
struct Setup {
    k: DhChain<f64>,
    q: Vec<f64>,
    e: Vec<f64>,
    camera_from_base: Pose<f64>,
    base_error: Pose<f64>,
}

fn setup(rng: &mut Xoshiro256PlusPlus) -> Setup {
    let (desc, _) = robot("psm_large_needle_driver");
    let k = chain(&desc);
    let q = vec![
        uniform(rng, -0.5, 0.5),
        uniform(rng, -0.5, 0.5),
        uniform(rng, 0.08, 0.2),
        uniform(rng, -1.0, 1.0),
        uniform(rng, -0.8, 0.8),
        uniform(rng, -0.8, 0.8),
        uniform(rng, 0.1, 0.8),
    ];
    let e = (0..7).map(|i| if i == 2 { uniform(rng, -0.002, 0.002) } else { uniform(rng, -0.02, 0.02) }).collect();
    // Put the camera 0.1 m in front of the wrist, looking at it.
    let wrist = k.chain(0, 5, &q).translation.vector;
    let look = Pose::face_towards(&Point3::from(wrist - nalgebra::Vector3::new(0.0, 0.0, 0.1)), &Point3::from(wrist), &nalgebra::Vector3::y());
    Setup { k, q, e, camera_from_base: look.inverse(), base_error: random_pose(rng, 0.05, 0.005) }
}

fn corrected(s: &Setup, beta: &[f64], n_b: usize) -> Vec<f64> {
    (0..s.q.len()).map(|i| if i < n_b { s.q[i] + beta[i] * s.e[i] } else { s.q[i] + s.e[i] }).collect()
}

fn pixels(s: &Setup, base: &Pose<f64>, readings: &[f64]) -> Vec<[f64; 2]> {
    // Two cameras 5 mm apart; features on links 4, 5, 6 and both jaws.
    let k = Intrinsics { width: 540.0, height: 432.0, fx: 467.65, fy: 467.65, cx: 270.0, cy: 216.0 };
    let right = Pose::translation(-0.005, 0.0, 0.0);
    let feats = [
        (Link::Frame(4), Point3::new(0.0042, 0.0, -0.004)),
        (Link::Frame(5), Point3::new(0.0045, 0.0, 0.0025)),
        (Link::Frame(6), Point3::new(0.0, 0.003, 0.0025)),
        (Link::JAW_LEFT, Point3::new(0.0, 0.008, 0.001)),
        (Link::JAW_RIGHT, Point3::new(0.0, 0.008, -0.001)),
    ];
    let mut out = Vec::new();
    for cam in [Pose::identity(), right] {
        for (link, p) in feats {
            let world = s.camera_from_base * base * s.k.link_pose(0, link, readings).unwrap();
            out.push(k.project(&(cam * world * p)).expect("in front of the camera"));
        }
    }
    out
}

#[test]
fn split_beta_leaves_every_visible_feature_in_place() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2021);
    let n_b = 4;
    for trial in 0..50 {
        let s = setup(&mut rng);
        // The truth: all of the joint error in the joints, base error T^{b-}_b.
        let truth = pixels(&s, &s.base_error, &corrected(&s, &[1.0; 4], n_b));
        let mut bases = Vec::new();
        for _ in 0..4 {
            let beta: Vec<f64> = (0..n_b).map(|_| uniform(&mut rng, -1.0, 2.0)).collect();
            // eq:result_of_lump_proof: prod T(q~ + e) = T^{n_b} prod T(q~ + beta e).
            let lump = lump_transform(&s.k, n_b, &s.q, &s.e, &beta);
            let lhs = s.k.chain(0, n_b, &corrected(&s, &[1.0; 4], n_b));
            let rhs = lump * s.k.chain(0, n_b, &corrected(&s, &beta, n_b));
            assert_pose_eq(&lhs, &rhs, 1e-12, "eq:result_of_lump_proof");
            // Observational equivalence: base error T^{b-}_b T^{n_b}(beta) with
            // joint errors beta e gives the same pixels for every feature beyond n_b.
            let base = s.base_error * lump;
            let px = pixels(&s, &base, &corrected(&s, &beta, n_b));
            for (a, b) in truth.iter().zip(&px) {
                assert!((a[0] - b[0]).abs() < 1e-7 && (a[1] - b[1]).abs() < 1e-7, "trial {trial}: {a:?} vs {b:?}");
            }
            bases.push((base, beta));
        }
        // ... while the parameters themselves differ: not identifiable.
        for w in bases.windows(2) {
            let (b0, beta0) = &w[0];
            let (b1, beta1) = &w[1];
            let dt = (b0.translation.vector - b1.translation.vector).norm();
            let dr = (b0.rotation.inverse() * b1.rotation).angle();
            assert!(dt > 1e-6 || dr > 1e-6, "trial {trial}: base errors coincide");
            let de: f64 = (0..n_b).map(|i| ((beta0[i] - beta1[i]) * s.e[i]).abs()).sum();
            assert!(de > 1e-6, "trial {trial}: joint errors coincide");
        }
    }
}

#[test]
fn analytical_lumped_error_matches_the_camera_form_and_both_placements() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let n_b = 4;
    for _ in 0..50 {
        let s = setup(&mut rng);
        let q_true = corrected(&s, &[1.0; 4], n_b);
        let analytical = analytical_lumped_error(&s.k, n_b, &s.q, &s.e, &s.base_error);
        // (T^c_{b-})^-1 T^c_b FK_{n_b}(q) FK_{n_b}(q~)^-1 with T^c_b = T^c_{b-} T^{b-}_b.
        let from_truth = lumped_error_from_truth(
            &s.camera_from_base,
            &(s.camera_from_base * s.base_error),
            &s.k.chain(0, n_b, &q_true),
            &s.k.chain(0, n_b, &s.q),
        );
        assert_pose_eq(&analytical, &from_truth, 1e-12, "analytical vs camera form");
        // eq:final_estimation_equation reproduces the true camera-frame poses
        // of every link from n_b on, with raw readings before n_b.
        let mut readings = s.q.clone();
        readings[n_b..].copy_from_slice(&q_true[n_b..]);
        let fk_nb = s.k.chain(0, n_b, &s.q);
        let right = right_from_left(&analytical, &fk_nb);
        assert_pose_eq(&left_from_right(&right, &fk_nb), &analytical, 1e-12, "placements invert");
        for link in [Link::Frame(4), Link::Frame(5), Link::Frame(6), Link::JAW_LEFT] {
            let want = s.camera_from_base * s.base_error * s.k.link_pose(0, link, &q_true).unwrap();
            let left = camera_from_link(&s.camera_from_base, &analytical, &s.k, n_b, &readings, link).unwrap();
            assert_pose_eq(&left, &want, 1e-12, "left placement");
            // eq:right_handed_lumped_error: T^c_{b-} FK_{n_b}(q~) T_R (rest of the chain).
            let right_pose = s.camera_from_base * fk_nb * right * s.k.link_pose(n_b, link, &readings).unwrap();
            assert_pose_eq(&right_pose, &want, 1e-12, "right placement");
        }
        // A link before n_b has no place under the Lumped Error.
        assert!(camera_from_link(&s.camera_from_base, &analytical, &s.k, n_b, &readings, Link::Frame(2)).is_none());
    }
}

#[test]
fn eye_in_hand_lumped_error_absorbs_camera_arm_errors() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let (ecm, _) = robot("ecm");
    let arm = chain(&ecm);
    let n_b = 4;
    for _ in 0..50 {
        let s = setup(&mut rng);
        let qc: Vec<f64> = vec![uniform(&mut rng, -0.3, 0.3), uniform(&mut rng, -0.3, 0.3), uniform(&mut rng, 0.05, 0.15), uniform(&mut rng, -0.5, 0.5)];
        let ec: Vec<f64> = (0..4).map(|_| uniform(&mut rng, -0.01, 0.01)).collect();
        let qc_true: Vec<f64> = qc.iter().zip(&ec).map(|(a, b)| a + b).collect();
        let base_to_base = random_pose(&mut rng, 1.0, 0.2); // T^{c_b}_{b-}
        let camera_from_last = random_pose(&mut rng, 0.1, 0.01);
        let q_true = corrected(&s, &[1.0; 4], n_b);
        // eq:not_perfect_fk_with_robotic_camera, with the true readings.
        let camera_from = |qcam: &[f64]| camera_from_last * arm.chain(0, 4, qcam).inverse() * base_to_base;
        let want = camera_from(&qc_true) * s.base_error * s.k.link_pose(0, Link::Frame(6), &q_true).unwrap();
        // eq:explicit_endoscope_lumped_error with the camera arm's own lump (beta = 0).
        let arm_lump = lump_transform(&arm, 4, &qc, &ec, &[0.0; 4]);
        let tool_lump = analytical_lumped_error(&s.k, n_b, &s.q, &s.e, &s.base_error);
        let lumped = eye_in_hand_lumped_error(&base_to_base, &arm_lump, &tool_lump);
        let mut readings = s.q.clone();
        readings[n_b..].copy_from_slice(&q_true[n_b..]);
        // eq:lumped_error_endoscopic_case with the measured camera readings.
        let got = camera_from_link(&camera_from(&qc), &lumped, &s.k, n_b, &readings, Link::Frame(6)).unwrap();
        assert_pose_eq(&got, &want, 1e-11, "eye-in-hand");
    }
}
