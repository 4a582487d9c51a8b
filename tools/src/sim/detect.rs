//! The image side of the simulator: what a marker detector, a Hough line
//! detector and a keypoint network report for a known scene.
//!
//! The geometry here is written from first principles, not with the
//! filter's `lumped::camera` code, so that a reproduction also checks the
//! filter's projection: points by the pinhole model, the shaft's occluding
//! contours as the two planes through the optical centre tangent to the
//! cylinder.

use super::{uniform, SimRng};
use crate::format::{CameraDesc, KeypointDet};
use lumped::nalgebra::{Matrix3, Vector3};
use lumped::rng::normal;
use std::f64::consts::PI;

/// Pixel of a camera-frame point, if in front of the camera and inside the image.
pub fn project(cam: &CameraDesc, p: &Vector3<f64>) -> Option<[f64; 2]> {
    if p.z < 1e-3 {
        return None;
    }
    let uv = [cam.fx * p.x / p.z + cam.cx, cam.fy * p.y / p.z + cam.cy];
    inside(cam, uv).then_some(uv)
}

/// Whether a pixel is inside the image.
pub fn inside(cam: &CameraDesc, uv: [f64; 2]) -> bool {
    uv[0] >= 0.0 && uv[0] < cam.width && uv[1] >= 0.0 && uv[1] < cam.height
}

/// A Hough line `(rho, phi)`, phi in [0, pi), of the image line `a u + b v + c = 0`.
pub fn hough(a: f64, b: f64, c: f64) -> Option<[f64; 2]> {
    let n = a.hypot(b);
    if n < 1e-12 {
        return None;
    }
    let (mut rho, mut phi) = (-c / n, b.atan2(a));
    // (rho, phi) and (-rho, phi + pi) name one line: keep phi in [0, pi).
    if phi < 0.0 {
        phi += PI;
        rho = -rho;
    }
    if phi >= PI {
        phi -= PI;
        rho = -rho;
    }
    Some([rho, phi])
}

/// The two occluding contours of a cylinder (axis through `p0` along `d`,
/// radius `r`, camera frame) as Hough lines. A contour is the image of a
/// plane through the optical centre tangent to the cylinder: its normal n is
/// perpendicular to d, and the axis lies at distance r from it. With `h` the
/// axis's distance from the centre and `e1` the unit vector towards the
/// axis's nearest point, `n = (r/h) e1 +- sqrt(1 - r^2/h^2) (d x e1)`.
/// The image line of the plane `n . X = 0` is `K^-T n`. `None` when the
/// camera is inside the cylinder.
pub fn cylinder_contours(cam: &CameraDesc, p0: &Vector3<f64>, d: &Vector3<f64>, r: f64) -> Option<[[f64; 2]; 2]> {
    let d = d.normalize();
    let near = p0 - d * p0.dot(&d);
    let h = near.norm();
    if h <= r * (1.0 + 1e-9) {
        return None;
    }
    let e1 = near / h;
    let e2 = d.cross(&e1);
    let (c, s) = (r / h, (1.0 - (r / h).powi(2)).sqrt());
    let k = Matrix3::new(cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0);
    let kinv_t = k.try_inverse()?.transpose();
    let line = |n: Vector3<f64>| {
        let l = kinv_t * n;
        hough(l.x, l.y, l.z)
    };
    Some([line(e1 * c + e2 * s)?, line(e1 * c - e2 * s)?])
}

/// The marker and line detector's errors (sample data README: 0.75 px
/// noise, 10% misses, a few false detections, occasional missed and false lines).
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorNoise {
    /// Pixel noise of a detected point (px, per axis).
    pub pixel_std: f64,
    /// Probability that a visible marker is not detected.
    pub miss: f64,
    /// Probability of one false point detection per image.
    pub false_point: f64,
    /// Noise on a line's rho (px).
    pub rho_std: f64,
    /// Noise on a line's phi (rad).
    pub phi_std: f64,
    /// Probability that an edge is not detected.
    pub edge_miss: f64,
    /// Probability of one false line per image.
    pub false_edge: f64,
}

impl Default for DetectorNoise {
    fn default() -> Self {
        Self { pixel_std: 0.75, miss: 0.1, false_point: 0.3, rho_std: 1.0, phi_std: 0.005, edge_miss: 0.1, false_edge: 0.05 }
    }
}

impl DetectorNoise {
    /// The detections of points whose true pixels are `truth`, in shuffled
    /// order (a detector does not know which marker it saw).
    pub fn points(&self, rng: &mut SimRng, cam: &CameraDesc, truth: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        for uv in truth {
            if uniform(rng, 0.0, 1.0) < self.miss {
                continue;
            }
            let d = [normal(rng, uv[0], self.pixel_std), normal(rng, uv[1], self.pixel_std)];
            if inside(cam, d) {
                out.push(d);
            }
        }
        if uniform(rng, 0.0, 1.0) < self.false_point {
            out.push([uniform(rng, 0.0, cam.width), uniform(rng, 0.0, cam.height)]);
        }
        shuffle(rng, &mut out);
        out
    }

    /// The detected lines of true contours `truth`.
    pub fn edges(&self, rng: &mut SimRng, cam: &CameraDesc, truth: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        for l in truth {
            if uniform(rng, 0.0, 1.0) < self.edge_miss {
                continue;
            }
            let phi = normal(rng, l[1], self.phi_std);
            let rho = normal(rng, l[0], self.rho_std);
            // Re-normalise: noise may push phi out of [0, pi).
            let (c, s) = (phi.cos(), phi.sin());
            out.extend(hough(c, s, -rho));
        }
        if uniform(rng, 0.0, 1.0) < self.false_edge {
            let phi = uniform(rng, 0.0, PI);
            let diag = cam.width.hypot(cam.height);
            out.push([uniform(rng, -diag, diag), phi]);
        }
        out
    }
}

/// A keypoint network's errors (paper, "Tracking Lumped Error on Baxter":
/// labelled detections with a confidence; poor detections come with low
/// confidence).
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointNoise {
    /// Pixel noise of a good detection (px, per axis).
    pub pixel_std: f64,
    /// Probability that a keypoint in view is not reported.
    pub miss: f64,
    /// Probability that a reported keypoint is a poor one, off by
    /// `outlier_px` in a random direction.
    pub outlier: f64,
    /// How far a poor detection is off (px).
    pub outlier_px: [f64; 2],
    /// Confidence range of good detections.
    pub good_confidence: [f64; 2],
    /// Confidence range of poor detections.
    pub poor_confidence: [f64; 2],
}

impl Default for KeypointNoise {
    fn default() -> Self {
        Self {
            pixel_std: 0.7,
            miss: 0.1,
            outlier: 0.05,
            outlier_px: [15.0, 40.0],
            good_confidence: [0.6, 1.0],
            poor_confidence: [0.05, 0.4],
        }
    }
}

impl KeypointNoise {
    /// Detections of keypoints `(id, true pixel)`.
    pub fn detect(&self, rng: &mut SimRng, cam: &CameraDesc, truth: &[(u32, [f64; 2])]) -> Vec<KeypointDet> {
        let mut out = Vec::new();
        for (id, uv) in truth {
            if uniform(rng, 0.0, 1.0) < self.miss {
                continue;
            }
            let (mut u, mut v) = (normal(rng, uv[0], self.pixel_std), normal(rng, uv[1], self.pixel_std));
            let mut conf = uniform(rng, self.good_confidence[0], self.good_confidence[1]);
            if uniform(rng, 0.0, 1.0) < self.outlier {
                let a = uniform(rng, 0.0, 2.0 * PI);
                let r = uniform(rng, self.outlier_px[0], self.outlier_px[1]);
                u += r * a.cos();
                v += r * a.sin();
                conf = uniform(rng, self.poor_confidence[0], self.poor_confidence[1]);
            }
            if inside(cam, [u, v]) {
                out.push(KeypointDet { id: *id, u, v, confidence: conf });
            }
        }
        out
    }
}

/// Fisher-Yates.
fn shuffle<X>(rng: &mut SimRng, v: &mut [X]) {
    for i in (1..v.len()).rev() {
        let j = ((uniform(rng, 0.0, 1.0) * (i + 1) as f64) as usize).min(i);
        v.swap(i, j);
    }
}
