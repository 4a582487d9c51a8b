//! Cylinder edges (Appendix "Camera Projection Equation for Cylinder")
//! against an independent construction and against the sample sequences.

use lumped::camera::{HoughLine, Intrinsics, ProjectionError};
use lumped::kinematics::Kinematics;
use lumped::nalgebra::{Point3, Vector3};
use lumped_tests::{rows, sequence, SEQUENCES};

fn intrinsics() -> Intrinsics<f64> {
    Intrinsics { width: 540.0, height: 432.0, fx: 467.65, fy: 480.0, cx: 270.0, cy: 216.0 }
}

/// Silhouette points by brute force: on the circle at axial position `lambda`,
/// the points where the surface normal is perpendicular to the line of sight,
/// `(p0 + lambda d + r n(theta)) . n(theta) = 0`, found by scanning theta and
/// bisecting each sign change.
fn silhouette(p0: &Vector3<f64>, d: &Vector3<f64>, r: f64, lambda: f64) -> Vec<Vector3<f64>> {
    let e1 = d.cross(&Vector3::new(0.3, 1.0, 0.2)).normalize();
    let e2 = d.cross(&e1);
    let n = |t: f64| e1 * t.cos() + e2 * t.sin();
    let f = |t: f64| (p0 + d * lambda + n(t) * r).dot(&n(t));
    let steps = 3600;
    let mut out = Vec::new();
    for i in 0..steps {
        let (mut a, mut b) = (i as f64 * std::f64::consts::TAU / steps as f64, (i + 1) as f64 * std::f64::consts::TAU / steps as f64);
        if f(a).signum() == f(b).signum() {
            continue;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if f(a).signum() == f(m).signum() { a = m } else { b = m }
        }
        out.push(p0 + d * lambda + n(a) * r);
    }
    out
}

#[test]
fn sampled_silhouette_points_lie_on_the_returned_lines() {
    let k = intrinsics();
    let cases = [
        (Vector3::new(0.01, -0.005, 0.08), Vector3::new(0.2, 0.9, 0.4), 0.0042),
        (Vector3::new(-0.02, 0.01, 0.12), Vector3::new(1.0, 0.1, -0.3), 0.004),
        (Vector3::new(0.0, 0.0, 0.05), Vector3::new(0.0, 1.0, 0.0), 0.005),
        (Vector3::new(0.005, 0.02, 0.2), Vector3::new(-0.5, 0.3, 0.8), 0.01),
    ];
    for (p0, d, r) in cases {
        let d = d.normalize();
        let lines = k.cylinder_edges(&Point3::from(p0), &d, r).unwrap();
        for lambda in [-0.03, -0.01, 0.0, 0.015, 0.03] {
            let pts = silhouette(&p0, &d, r, lambda);
            assert_eq!(pts.len(), 2, "two silhouette points per cross-section");
            for p in pts {
                if p.z < 1e-3 {
                    continue;
                }
                let uv = k.project(&Point3::from(p)).unwrap();
                let dist = lines.iter().map(|l| l.distance(uv[0], uv[1]).abs()).fold(f64::MAX, f64::min);
                assert!(dist < 1e-6, "pixel {uv:?} is {dist} px from both edges");
            }
        }
    }
}

#[test]
fn no_edges_from_inside_or_behind() {
    let k = intrinsics();
    let d = Vector3::new(0.0, 1.0, 0.0);
    // The camera centre 3 mm from the axis of a 4.2 mm shaft (axis point ahead of it).
    assert_eq!(k.cylinder_edges(&Point3::new(0.0, 0.0, 0.003), &d, 0.0042), Err(ProjectionError::InsideCylinder));
    assert_eq!(k.cylinder_edges(&Point3::new(0.0, 0.0, -0.1), &d, 0.0042), Err(ProjectionError::BehindCamera));
    assert_eq!(k.cylinder_edges(&Point3::new(0.0, 0.0, f64::NAN), &d, 0.0042), Err(ProjectionError::BehindCamera));
}

#[test]
fn true_poses_explain_the_recorded_edges() {
    // Every recorded line that is not a false detection lies within its
    // noise of an edge projected from the true pose: we require 85 % of all
    // lines within 4 px and 0.03 rad (the sequences add an occasional false line).
    for stem in SEQUENCES {
        let seq = sequence(stem);
        let scene = seq.scene::<f64>().unwrap();
        let k = &scene.robot;
        let cyl = &scene.model.cylinders[0];
        let (mut near, mut total, mut rho_err) = (0usize, 0usize, Vec::new());
        for f in &seq.frames {
            let t = f.truth.as_ref().unwrap();
            let q = t.joints.as_ref().unwrap();
            let rig_from_ee = rows(t.camera_from_end_effector.as_ref().unwrap());
            let lumped::Link::Frame(link) = cyl.link else { panic!("shaft on a frame") };
            let rig_from_link = rig_from_ee * k.end_effector_pose(link as usize, q).inverse();
            for (c, cam) in scene.rig.cameras().iter().enumerate() {
                let pose = cam.camera_from_rig * rig_from_link;
                let lines = cam
                    .intrinsics
                    .cylinder_edges(&(pose * Point3::from(cyl.point)), &(pose.rotation * cyl.direction), cyl.radius)
                    .unwrap();
                for e in f.edges.get(c).into_iter().flatten() {
                    let m = HoughLine::normalized(e[0], e[1]);
                    total += 1;
                    // (|d rho|, |d phi|) to the nearest edge, under the closer of
                    // the two names (rho, phi) ~ (-rho, phi + pi) of each line.
                    let best = lines
                        .iter()
                        .flat_map(|l| {
                            let dphi = (m.phi - l.phi).abs();
                            [((m.rho - l.rho).abs(), dphi), ((m.rho + l.rho).abs(), std::f64::consts::PI - dphi)]
                        })
                        .fold((f64::MAX, f64::MAX), |a, b| if b.0 + 100.0 * b.1 < a.0 + 100.0 * a.1 { b } else { a });
                    if best.0 < 4.0 && best.1 < 0.03 {
                        near += 1;
                        rho_err.push(best.0);
                    }
                }
            }
        }
        assert!(total > 400, "{stem}: {total} lines");
        assert!(near as f64 >= 0.85 * total as f64, "{stem}: only {near} of {total} lines near a true edge");
        let median = lumped_tests::median(rho_err);
        assert!(median < 1.5, "{stem}: median rho error {median} px");
    }
}
