//! The Lumped Error against the sample sequences' ground truth, which an
//! independent simulator wrote: `truth.lumped` must follow from
//! `truth.joints`, the readings and the header calibration.

use lumped::kinematics::Kinematics;
use lumped::lumped::{camera_from_end_effector, lumped_error_from_truth};
use lumped::se3::{pose_from_vector, vector_from_pose};
use lumped_tests::{pose_error, rows, sequence, SEQUENCES};

#[test]
fn truth_lumped_follows_from_truth_joints_and_calibration() {
    for stem in SEQUENCES {
        let seq = sequence(stem);
        let scene = seq.scene::<f64>().unwrap();
        let k = &scene.robot;
        let n_b = scene.n_b;
        for (i, f) in seq.frames.iter().enumerate() {
            let t = f.truth.as_ref().expect("sample sequences carry truth");
            let q = t.joints.as_ref().unwrap();
            let cam_from_ee_true = rows(t.camera_from_end_effector.as_ref().unwrap());
            // The true camera-from-base from the true pose and true joints.
            let cam_from_base_true = cam_from_ee_true * k.end_effector_pose(0, q).inverse();
            let calibrated = scene.mount.camera_from_base(&f.camera_joints);
            let lumped = lumped_error_from_truth(
                &calibrated,
                &cam_from_base_true,
                &k.chain(0, n_b, q),
                &k.chain(0, n_b, &f.joints),
            );
            let v = vector_from_pose(&lumped);
            let want = t.lumped.unwrap();
            for j in 0..6 {
                assert!((v[j] - want[j]).abs() < 2e-7, "{stem} frame {i} entry {j}: {} vs {}", v[j], want[j]);
            }
            // And the recorded truth.lumped, with the readings beyond n_b
            // corrected to the truth, puts the end effector where the truth says.
            let mut corrected = f.joints.clone();
            corrected[n_b..].copy_from_slice(&q[n_b..]);
            let ee = camera_from_end_effector(&calibrated, &pose_from_vector(&want), k, n_b, &corrected);
            let (dt, dr) = pose_error(&cam_from_ee_true, &ee);
            assert!(dt < 1e-6 && dr < 1e-6, "{stem} frame {i}: {dt} m, {dr} rad");
        }
    }
}
