//! The simulator (`lumped_tools::sim`) against the paper's stated scene:
//! Table "Parameters used for simulated experiments", Appendix "da Vinci
//! Simulation Details", and against the filter's own camera code (the
//! simulator's projection is written separately, so each checks the other).

use lumped::kinematics::Kinematics;
use lumped::lumped::camera_from_end_effector;
use lumped::nalgebra::{Point3, Vector3};
use lumped::se3::{pose_from_vector, rotation_distance};
use lumped_tests::{pose_error, rows};
use lumped_tools::format::Sequence;
use lumped_tools::sim::{uniform_axis, Scenario, STEPS};

fn truth_joints(seq: &Sequence, f: usize) -> Vec<f64> {
    seq.frames[f].truth.as_ref().unwrap().joints.clone().unwrap()
}

#[test]
fn simulated_sequences_are_formats_sequences() {
    for sc in Scenario::ALL {
        let seq = sc.simulate(4, 30);
        let back = Sequence::parse(&seq.to_jsonl()).unwrap_or_else(|e| panic!("{}: {e}", sc.name()));
        assert_eq!(back.frames.len(), 30);
        assert_eq!(back.header.n_b, seq.header.n_b);
        // JSON keeps f64 exactly (shortest round-trip printing).
        assert_eq!(back.frames[17].joints, seq.frames[17].joints);
        assert!(back.scene::<f64>().is_ok() && back.config::<f64>(lumped::Mode::LumpedJoints).is_ok());
    }
}

#[test]
fn truth_lumped_places_the_end_effector_where_the_truth_says() {
    // eq:final_estimation_equation with the recorded Lumped Error and the
    // readings beyond n_b corrected to the truth reproduces the true pose.
    for sc in [Scenario::Stationary, Scenario::EyeInHand, Scenario::Baxter] {
        let seq = sc.simulate(2, 40);
        let scene = seq.scene::<f64>().unwrap();
        let n_b = scene.n_b;
        for (i, f) in seq.frames.iter().enumerate() {
            let t = f.truth.as_ref().unwrap();
            let q = t.joints.as_ref().unwrap();
            let mut corrected = f.joints.clone();
            corrected[n_b..].copy_from_slice(&q[n_b..]);
            let calibrated = scene.mount.camera_from_base(&f.camera_joints);
            let ee = camera_from_end_effector(&calibrated, &pose_from_vector(&t.lumped.unwrap()), &scene.robot, n_b, &corrected);
            let (dt, dr) = pose_error(&rows(t.camera_from_end_effector.as_ref().unwrap()), &ee);
            assert!(dt < 1e-9 && dr < 1e-9, "{} frame {i}: {dt} m, {dr} rad", sc.name());
        }
    }
}

#[test]
fn psm_reading_errors_are_bias_plus_linear_cable_stretch() {
    // eq:simulated_joint_noise_1: q~ - q = e_b + e_c q with e_b ~ U(-a, a);
    // fit a line through (q, q~ - q) per joint: slope e_c, intercept within a.
    let a = [0.004, 0.004, 0.002, 0.004, 0.004, 0.004, 0.01];
    let e_c = [0.02, 0.02, 0.0025, 0.02, 0.02, 0.02, 0.05];
    for seed in 1..4 {
        let seq = Scenario::Stationary.simulate(seed, 60);
        for j in 0..7 {
            let pts: Vec<(f64, f64)> = (0..60).map(|f| {
                let q = truth_joints(&seq, f)[j];
                (q, seq.frames[f].joints[j] - q)
            }).collect();
            let n = pts.len() as f64;
            let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
            let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let slope = sxy / sxx;
            let intercept = my - slope * mx;
            assert!((slope - e_c[j]).abs() < 1e-9, "seed {seed} joint {j}: slope {slope}");
            assert!(intercept.abs() <= a[j], "seed {seed} joint {j}: bias {intercept}");
        }
    }
}

#[test]
fn ecm_reading_errors_are_bias_plus_white_noise() {
    // eq:simulated_joint_noise_2 with sigma_c,l = [0.0075, 0.0075, 0.75 mm, 0.0075].
    let sigma = [0.0075, 0.0075, 0.00075, 0.0075];
    let a = [0.004, 0.004, 0.002, 0.004];
    let mut var = [0.0; 4];
    let mut count = 0.0;
    for seed in 1..6 {
        let seq = Scenario::EyeInHand.simulate(seed, STEPS);
        for j in 0..4 {
            let e: Vec<f64> = seq.frames.iter().map(|f| f.camera_joints[j] - f.truth.as_ref().unwrap().camera_joints.as_ref().unwrap()[j]).collect();
            let mean = e.iter().sum::<f64>() / e.len() as f64;
            // The bias is within a; the mean of 140 noisy samples within a + 4 standard errors.
            assert!(mean.abs() < a[j] + 4.0 * sigma[j] / (e.len() as f64).sqrt(), "seed {seed} camera joint {j}: mean {mean}");
            var[j] += e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (e.len() - 1) as f64;
        }
        count += 1.0;
    }
    for j in 0..4 {
        let std = (var[j] / count).sqrt();
        // 5 x 139 degrees of freedom: the standard error of a std is ~3%.
        assert!((std / sigma[j] - 1.0).abs() < 0.12, "camera joint {j}: std {std} vs {}", sigma[j]);
    }
}

#[test]
fn calibration_error_spread_is_sigma_b() {
    // eq:simulated_hand_eye_noise_1 with Sigma^{b-} = diag(0.005 rad^2 x3, 5 mm^2 x3),
    // recovered from header and truth: T^{b-}_b = (T^c_{b-})^-1 T^c_b.
    let n = 300;
    let (mut w2, mut b2) = (0.0, 0.0);
    for seed in 0..n {
        let seq = Scenario::Stationary.simulate(seed, 1);
        let scene = seq.scene::<f64>().unwrap();
        let t = seq.frames[0].truth.as_ref().unwrap();
        let cam_from_base = rows(t.camera_from_end_effector.as_ref().unwrap()) * scene.robot.end_effector_pose(0, &truth_joints(&seq, 0)).inverse();
        let err = scene.mount.camera_from_base(&[]).inverse() * cam_from_base;
        w2 += err.rotation.scaled_axis().norm_squared();
        b2 += err.translation.vector.norm_squared();
    }
    let (w_var, b_var) = (w2 / (3.0 * n as f64), b2 / (3.0 * n as f64));
    // 900 squared normals per estimate: standard error ~5%.
    assert!((w_var / 0.005 - 1.0).abs() < 0.2, "rotation variance {w_var}");
    assert!((b_var / 5e-6 - 1.0).abs() < 0.2, "translation variance {b_var}");
}

#[test]
fn orientation_walk_steps_are_uniform_up_to_0_07_rad() {
    // Appendix: each step rotates by an angle ~ U(0, 0.07) rad; the inverse
    // kinematics reach the target, so consecutive true poses differ by it.
    let mut steps = Vec::new();
    for seed in 1..4 {
        let seq = Scenario::Stationary.simulate(seed, 80);
        let poses: Vec<_> = seq.frames.iter().map(|f| rows(f.truth.as_ref().unwrap().camera_from_end_effector.as_ref().unwrap())).collect();
        steps.extend(poses.windows(2).map(|w| rotation_distance(&w[0], &w[1])));
    }
    let max = steps.iter().cloned().fold(0.0, f64::max);
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    assert!(max <= 0.07 + 1e-6, "largest step {max}");
    // Mean of U(0, 0.07) is 0.035; 237 steps give a standard error of 0.0013.
    assert!((mean - 0.035).abs() < 0.005, "mean step {mean}");
}

#[test]
fn random_axes_are_uniform_on_the_sphere() {
    // Uniform: E[z] = 0, E[z^2] = 1/3. The Appendix's formula as printed
    // (theta and phi swapped) would give E[z^2] = E[cos^2 phi] = 1/2.
    let mut rng = lumped_tools::sim::trial_rng(9, 9);
    let n = 50_000;
    let (mut z, mut z2) = (0.0, 0.0);
    for _ in 0..n {
        let a: Vector3<f64> = uniform_axis(&mut rng);
        assert!((a.norm() - 1.0).abs() < 1e-12);
        z += a.z;
        z2 += a.z * a.z;
    }
    assert!((z / n as f64).abs() < 0.01);
    assert!((z2 / n as f64 - 1.0 / 3.0).abs() < 0.01, "E[z^2] = {}", z2 / n as f64);
}

#[test]
fn endoscope_is_the_papers() {
    // 540 x 432, 60 degree horizontal field of view, 5 mm baseline.
    let seq = Scenario::Stationary.simulate(1, 1);
    let c = &seq.header.cameras;
    assert_eq!(c.len(), 2);
    assert_eq!((c[0].width, c[0].height), (540.0, 432.0));
    let fov = 2.0 * (0.5 * c[0].width / c[0].fx).atan();
    assert!((fov.to_degrees() - 60.0).abs() < 1e-9);
    let centre = |k: usize| rows(&c[k].camera_from_rig).inverse().translation.vector;
    let baseline = (centre(1) - centre(0)).norm();
    assert!((baseline - 0.005).abs() < 1e-12, "baseline {baseline}");
}

#[test]
fn detections_carry_the_stated_noise_around_the_filters_projection() {
    // Markers: 0.75 px per axis, 10% misses, some false detections; the
    // shaft's edges: the filter's own cylinder projection within noise.
    let (mut res, mut misses, mut seen, mut false_dets) = (Vec::new(), 0usize, 0usize, 0usize);
    let (mut rho_res, mut edge_frames) = (Vec::new(), 0usize);
    for seed in 1..4 {
        let seq = Scenario::Stationary.simulate(seed, 60);
        // The filter's own cameras and features, as it reads the header.
        let scene = seq.scene::<f64>().unwrap();
        for f in &seq.frames {
            let t = f.truth.as_ref().unwrap();
            let q = t.joints.as_ref().unwrap();
            let cam_from_base = rows(t.camera_from_end_effector.as_ref().unwrap()) * scene.robot.end_effector_pose(0, q).inverse();
            for (ci, cam) in scene.rig.cameras().iter().enumerate() {
                let cam_from_base = cam.camera_from_rig * cam_from_base;
                let dets = &f.points[ci];
                let mut used = vec![false; dets.len()];
                for m in &scene.model.points {
                    let p = cam_from_base * scene.robot.link_pose(0, m.link, q).unwrap() * Point3::from(m.position);
                    let Ok(uv) = cam.intrinsics.project(&p) else { continue };
                    if !cam.intrinsics.contains(uv) {
                        continue;
                    }
                    // The nearest detection within 4 px (0.75 px noise: 5 sigma).
                    let best = dets.iter().enumerate().filter(|(k, _)| !used[*k]).map(|(k, d)| (k, (d[0] - uv[0]).hypot(d[1] - uv[1]))).min_by(|a, b| a.1.total_cmp(&b.1));
                    match best {
                        Some((k, d)) if d < 4.0 => {
                            used[k] = true;
                            res.push([dets[k][0] - uv[0], dets[k][1] - uv[1]]);
                            seen += 1;
                        }
                        // Hidden on the shaft's far side, or missed.
                        _ => misses += 1,
                    }
                }
                false_dets += used.iter().filter(|u| !**u).count();
                let shaft = &scene.model.cylinders[0];
                let w = cam_from_base * scene.robot.link_pose(0, shaft.link, q).unwrap();
                let p0 = w * Point3::from(shaft.point);
                let d = w.rotation * shaft.direction;
                if let Ok(lines) = cam.intrinsics.cylinder_edges(&p0, &d, shaft.radius) {
                    if !f.edges[ci].is_empty() {
                        edge_frames += 1;
                    }
                    for e in &f.edges[ci] {
                        let r = lines.iter().map(|l| {
                            let dphi = (e[1] - l.phi).abs();
                            if dphi < 0.05 { (e[0] - l.rho).abs() } else if std::f64::consts::PI - dphi < 0.05 { (e[0] + l.rho).abs() } else { f64::INFINITY }
                        }).fold(f64::INFINITY, f64::min);
                        if r < 6.0 {
                            rho_res.push(r);
                        }
                    }
                }
            }
        }
    }
    let n = res.len() as f64;
    let std = (res.iter().map(|r| r[0] * r[0] + r[1] * r[1]).sum::<f64>() / (2.0 * n)).sqrt();
    assert!((std / 0.75 - 1.0).abs() < 0.1, "pixel noise {std} px over {n} detections");
    let miss_rate = misses as f64 / (misses + seen) as f64;
    // 10% misses plus the markers hidden on the far side of the shaft.
    assert!(miss_rate > 0.1 && miss_rate < 0.5, "miss rate {miss_rate}");
    assert!(false_dets > 0, "some false detections");
    // Lines: rho noise 1 px, so the mean |residual| is sqrt(2/pi) = 0.8 px.
    let mean_rho = rho_res.iter().sum::<f64>() / rho_res.len() as f64;
    assert!(rho_res.len() > 100 && (mean_rho - 0.8).abs() < 0.2, "{} lines, mean |rho residual| {mean_rho}", rho_res.len());
    assert!(edge_frames > 200, "the shaft is seen in most images ({edge_frames})");
}

#[test]
fn baxter_backlash_flips_the_error_when_a_joint_reverses() {
    // Between reversals the dead band holds the reading still or follows
    // the joint at a constant offset; the gravity-loaded pitch joints
    // (s1, e1, w1) carry a constant bias only.
    let seq = Scenario::Baxter.simulate(5, STEPS);
    let err = |f: usize, j: usize| seq.frames[f].joints[j] - truth_joints(&seq, f)[j];
    for j in [1, 3, 5] {
        let e0 = err(0, j);
        assert!((0..STEPS).all(|f| (err(f, j) - e0).abs() < 1e-12), "joint {j} error changes");
        assert!(e0.abs() <= 0.004);
    }
    // w2: the error spans (nearly) its whole band over a trial and stays within bias + 0.012.
    let e: Vec<f64> = (0..STEPS).map(|f| err(f, 6)).collect();
    let (lo, hi) = e.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(hi - lo > 0.012, "w2 error range {}", hi - lo);
    assert!(lo > -0.016 && hi < 0.016);
}
