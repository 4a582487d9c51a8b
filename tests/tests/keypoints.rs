//! Labelled keypoints weighted by confidence (eq:pf_observation_model_markers_DNN):
//! detections synthesised from a sample sequence's true poses.

use lumped::features::Keypoint;
use lumped::filter::{CameraObservations, Frame, KeypointDetection};
use lumped::kinematics::Kinematics;
use lumped::nalgebra::Point3;
use lumped::camera::ProjectionError;
use lumped::{Camera, DhChain, Mode, PointFeature, Scene, Tracker};
use lumped_tools::format::{FrameDesc, Sequence};
use lumped_tests::{calibration_only, converged_error, rows, sequence, CONVERGED};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The sample's scene with its markers turned into labelled keypoints (a
/// keypoint network's output), ids from `first_id`; and the markers.
fn keypoint_scene(seq: &Sequence, first_id: u32) -> (Scene<f64, DhChain<f64>>, Vec<PointFeature<f64>>) {
    let mut scene = seq.scene::<f64>().unwrap();
    let markers: Vec<_> = scene.model.points.iter().copied().collect();
    scene.model.points.clear();
    scene.model.cylinders.clear();
    for (i, m) in markers.iter().enumerate() {
        scene.model.add_keypoint(Keypoint { id: first_id + i as u32, link: m.link, position: m.position }).unwrap();
    }
    (scene, markers)
}

/// Each marker's true pixel in camera `cam` at frame `f` (from the
/// sequence's truth), or why it has none.
fn true_pixels(scene: &Scene<f64, DhChain<f64>>, markers: &[PointFeature<f64>], f: &FrameDesc, cam: &Camera<f64>) -> Vec<Result<[f64; 2], ProjectionError>> {
    let t = f.truth.as_ref().unwrap();
    let q = t.joints.as_ref().unwrap();
    let rig_from_base = rows(t.camera_from_end_effector.as_ref().unwrap()) * scene.robot.end_effector_pose(0, q).inverse();
    markers
        .iter()
        .map(|m| cam.intrinsics.project(&(cam.camera_from_rig * rig_from_base * scene.robot.link_pose(0, m.link, q).unwrap() * Point3::from(m.position))))
        .collect()
}

#[test]
fn keypoints_with_confidences_track_the_tool() {
    let seq = sequence("psm_stationary_seed1");
    let (scene, markers) = keypoint_scene(&seq, 10);
    let mut config = seq.config::<f64>(Mode::LumpedJoints).unwrap();
    config.keypoint_gamma = 1.0; // 1/px: a detector with about 1 px spread
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut noise = Xoshiro256PlusPlus::seed_from_u64(99);
    let mut tracker = Box::new(Tracker::<f64, DhChain<f64>, 1000, 16>::new(scene.clone(), config, &mut rng).unwrap());
    let mut poses = Vec::new();
    let unit = |r: &mut Xoshiro256PlusPlus| (r.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    for f in &seq.frames {
        let mut per_cam = Vec::new();
        for cam in scene.rig.cameras() {
            let mut dets = Vec::new();
            for (i, uv) in true_pixels(&scene, &markers, f, cam).into_iter().enumerate() {
                let uv = uv.unwrap();
                let id = 10 + i as u32;
                if unit(&mut noise) < 0.15 {
                    // A confident-looking miss: the detector put the label far away, with low confidence.
                    dets.push(KeypointDetection { id, uv: [unit(&mut noise) * 540.0, unit(&mut noise) * 432.0], confidence: 0.05 });
                } else {
                    let jitter = [unit(&mut noise) - 0.5, unit(&mut noise) - 0.5];
                    dets.push(KeypointDetection { id, uv: [uv[0] + jitter[0], uv[1] + jitter[1]], confidence: 0.6 + 0.4 * unit(&mut noise) });
                }
            }
            // An id the model does not have is skipped and counted.
            dets.push(KeypointDetection { id: 999, uv: [100.0, 100.0], confidence: 1.0 });
            per_cam.push(dets);
        }
        let obs: Vec<_> = per_cam.iter().map(|k| CameraObservations { keypoints: k, ..Default::default() }).collect();
        let d = tracker.step(&Frame { joints: &f.joints, camera_joints: &[], cameras: &obs, time: Some(f.t) }, &mut rng).unwrap();
        assert!(d.skipped_detections >= 2 && d.keypoints_used > 0);
        poses.push(tracker.camera_from_end_effector().unwrap());
    }
    let (t, r) = converged_error(&seq, &poses, CONVERGED);
    let (ct, cr) = converged_error(&seq, &calibration_only(&seq), CONVERGED);
    assert!(t < 0.5e-3 && r < 1f64.to_radians(), "{t} m {r} rad (calibration only {ct} m {cr} rad)");
}

/// A detector reports each id once per image: a second detection of an id
/// is skipped and counted, and the frame weighs as if it were not there
/// (the same estimates, bit for bit, as the frame without it).
#[test]
fn a_second_detection_of_one_keypoint_id_is_skipped_and_counted() {
    let seq = sequence("psm_stationary_seed1");
    let (scene, markers) = keypoint_scene(&seq, 0);
    let config = seq.config::<f64>(Mode::LumpedJoints).unwrap();
    let run = |duplicate: bool| {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let mut tracker = Box::new(Tracker::<f64, DhChain<f64>, 64, 16>::new(scene.clone(), config.clone(), &mut rng).unwrap());
        let mut out = Vec::new();
        for f in seq.frames.iter().take(10) {
            let per_cam: Vec<Vec<KeypointDetection<f64>>> = scene
                .rig
                .cameras()
                .iter()
                .map(|cam| {
                    let mut dets: Vec<_> = true_pixels(&scene, &markers, f, cam)
                        .into_iter()
                        .enumerate()
                        .filter_map(|(i, uv)| Some(KeypointDetection { id: i as u32, uv: uv.ok()?, confidence: 0.9 }))
                        .collect();
                    if duplicate {
                        // The first keypoint again, 40 px off.
                        let first = dets[0];
                        dets.push(KeypointDetection { uv: [first.uv[0] + 40.0, first.uv[1]], ..first });
                    }
                    dets
                })
                .collect();
            let obs: Vec<_> = per_cam.iter().map(|k| CameraObservations { keypoints: k, ..Default::default() }).collect();
            let d = tracker.step(&Frame { joints: &f.joints, camera_joints: &[], cameras: &obs, time: Some(f.t) }, &mut rng).unwrap();
            out.push((d.skipped_detections, d.keypoints_used, tracker.estimate().lumped));
        }
        out
    };
    let (clean, doubled) = (run(false), run(true));
    for ((s0, k0, l0), (s1, k1, l1)) in clean.iter().zip(&doubled) {
        assert_eq!((*s1, *k1), (s0 + scene.rig.cameras().len() as u16, *k0), "one skip per camera, the same keypoints used");
        assert_eq!(l0, l1, "the duplicate changed the estimate");
    }
}
