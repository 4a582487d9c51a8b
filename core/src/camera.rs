//! Calibrated pinhole cameras in a rig, point projection, and the two
//! occluding edges of a cylinder as Hough lines (Appendix "Camera Projection
//! Equation for Cylinder").
//!
//! Pixels are undistorted/rectified; `(u, v)` with `u` to the right and `v`
//! down, the camera's z axis forward. Lines follow OpenCV's `HoughLines`:
//! `rho = u cos(phi) + v sin(phi)` with `phi` in `[0, pi)` and `rho` signed.

use crate::se3::Pose;
use crate::Real;
use heapless::Vec;
use nalgebra::{Point3, Vector3};

/// The most cameras a rig holds (the paper uses a stereo pair).
pub const MAX_CAMERAS: usize = 4;

/// Points closer to the camera plane than this (m) are not projected: their
/// pixels would be meaningless or infinite.
pub const MIN_DEPTH: f64 = 1e-3;

/// Largest image side (px) a camera may have.
pub const MAX_IMAGE_PX: f64 = 65536.0;

/// Focal lengths (px) a camera may have: from a fisheye's on a tiny sensor to
/// a long telephoto's on a large one. Outside this, a projection loses its
/// precision (f32 overflows near 1e38 / f) and is a unit mistake, not a lens.
pub const FOCAL_RANGE_PX: (f64, f64) = (1.0, 1.0e6);

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics<T> {
    /// Image width (px).
    pub width: T,
    /// Image height (px).
    pub height: T,
    /// Focal length along u (px).
    pub fx: T,
    /// Focal length along v (px).
    pub fy: T,
    /// Principal point u (px).
    pub cx: T,
    /// Principal point v (px).
    pub cy: T,
}

/// One camera of a rig: intrinsics and its pose in the rig frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera<T: Real> {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics<T>,
    /// This camera from the rig frame (the "camera frame" of every pose).
    pub camera_from_rig: Pose<T>,
}

/// Why a feature has no image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProjectionError {
    /// The point (or the cylinder's reference point) is behind or too close
    /// to the camera plane (depth below [`MIN_DEPTH`]).
    BehindCamera,
    /// The camera centre is inside (or on) the cylinder: no occluding edges.
    InsideCylinder,
    /// The edge's image line is at infinity (its plane is parallel to the image).
    Degenerate,
}

/// Why a camera or rig was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraError {
    /// Intrinsics are not finite or outside their bounds ([`Intrinsics::validate`]).
    InvalidIntrinsics,
    /// The rig is full.
    TooManyCameras,
}

/// A line in OpenCV's Hough form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoughLine<T> {
    /// Signed distance from the image origin (px).
    pub rho: T,
    /// Angle of the normal, in `[0, pi)` (rad).
    pub phi: T,
}

impl<T: Real> HoughLine<T> {
    /// The line `a u + b v = c` in Hough form; `None` if `(a, b)` is zero.
    pub fn from_implicit(a: T, b: T, c: T) -> Option<Self> {
        let k = (a * a + b * b).sqrt();
        if !(k > T::EPSILON * (a.abs() + b.abs() + c.abs())) {
            return None;
        }
        Some(Self::normalized(c / k, b.atan2(a)))
    }

    /// The same line with `phi` folded into `[0, pi)`: `(rho, phi)` and
    /// `(-rho, phi + pi)` name one line.
    pub fn normalized(mut rho: T, mut phi: T) -> Self {
        let pi = T::pi();
        phi %= T::two_pi();
        if phi < T::zero() {
            phi += T::two_pi();
        }
        if phi >= pi {
            phi -= pi;
            rho = -rho;
        }
        // Rounding can leave phi a hair below 0 or at pi.
        if phi < T::zero() || phi >= pi {
            phi = T::zero();
        }
        Self { rho, phi }
    }

    /// Signed distance (px) of pixel `(u, v)` from the line.
    pub fn distance(&self, u: T, v: T) -> T {
        u * self.phi.cos() + v * self.phi.sin() - self.rho
    }
}

impl<T: Real> Intrinsics<T> {
    /// Checks that every value is finite, the image size in
    /// `(0, MAX_IMAGE_PX]`, the focal lengths in [`FOCAL_RANGE_PX`] and the
    /// principal point within one image size of the image (a cropped or
    /// shifted sensor may put it outside, never further).
    pub fn validate(&self) -> Result<(), CameraError> {
        let v = [self.width, self.height, self.fx, self.fy, self.cx, self.cy];
        let (f_lo, f_hi) = (T::of(FOCAL_RANGE_PX.0), T::of(FOCAL_RANGE_PX.1));
        let size = |x: T| x > T::zero() && x <= T::of(MAX_IMAGE_PX);
        let focal = |f: T| f >= f_lo && f <= f_hi;
        let centre = |c: T, side: T| c >= -side && c <= side + side;
        let ok = v.iter().all(|x| x.is_finite())
            && size(self.width)
            && size(self.height)
            && focal(self.fx)
            && focal(self.fy)
            && centre(self.cx, self.width)
            && centre(self.cy, self.height);
        if ok {
            Ok(())
        } else {
            Err(CameraError::InvalidIntrinsics)
        }
    }

    /// The pixel of a point in this camera's frame.
    #[inline]
    pub fn project(&self, p: &Point3<T>) -> Result<[T; 2], ProjectionError> {
        if !(p.z >= T::of(MIN_DEPTH)) {
            return Err(ProjectionError::BehindCamera);
        }
        let iz = T::one() / p.z;
        Ok([self.fx * p.x * iz + self.cx, self.fy * p.y * iz + self.cy])
    }

    /// Whether a pixel lies inside the image.
    #[inline]
    pub fn contains(&self, uv: [T; 2]) -> bool {
        uv[0] >= T::zero() && uv[1] >= T::zero() && uv[0] <= self.width && uv[1] <= self.height
    }

    /// The two occluding edges of a cylinder given in this camera's frame
    /// (axis point `p0`, unit direction `d`, radius `r`).
    ///
    /// The tangent planes through the camera centre have normals
    /// `n = (r/h) u1 +- sqrt(1 - r^2/h^2) u2`, with `h` the distance of the
    /// axis from the centre, `u1` the unit vector to the axis's closest point
    /// and `u2 = d x u1`. These are the paper's two lines (its `sqrt(C)` is
    /// `sqrt(h^2 - r^2)`, so "no answer" is `h <= r`: the camera inside the
    /// cylinder). The image line of plane `n` is `n . (X, Y, 1) = 0` in
    /// normalised coordinates, converted to pixels with eq:convert_unit_camera_to_other_camera.
    pub fn cylinder_edges(
        &self,
        p0: &Point3<T>,
        d: &Vector3<T>,
        r: T,
    ) -> Result<[HoughLine<T>; 2], ProjectionError> {
        if !(p0.z >= T::of(MIN_DEPTH)) {
            return Err(ProjectionError::BehindCamera);
        }
        let p = p0.coords;
        let perp = p - d * d.dot(&p);
        let h = perp.norm();
        if !(h > r) {
            return Err(ProjectionError::InsideCylinder);
        }
        let u1 = perp / h;
        let u2 = d.cross(&u1);
        let c = r / h;
        let s = (T::one() - c * c).sqrt();
        let mut out = [HoughLine { rho: T::zero(), phi: T::zero() }; 2];
        for (k, sign) in [T::one(), -T::one()].into_iter().enumerate() {
            let n = u1 * c + u2 * (s * sign);
            // n_x (u - cx)/fx + n_y (v - cy)/fy + n_z = 0  =>  a u + b v = c.
            let a = n.x / self.fx;
            let b = n.y / self.fy;
            let rhs = a * self.cx + b * self.cy - n.z;
            out[k] = HoughLine::from_implicit(a, b, rhs).ok_or(ProjectionError::Degenerate)?;
        }
        Ok(out)
    }
}

/// Calibrated cameras sharing one rig frame, at most [`MAX_CAMERAS`].
#[derive(Debug, Clone, PartialEq)]
pub struct Rig<T: Real> {
    cameras: Vec<Camera<T>, MAX_CAMERAS>,
}

impl<T: Real> Default for Rig<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Rig<T> {
    /// An empty rig.
    pub const fn new() -> Self {
        Self { cameras: Vec::new() }
    }

    /// Adds a camera after checking its intrinsics.
    pub fn add(&mut self, camera: Camera<T>) -> Result<(), CameraError> {
        camera.intrinsics.validate()?;
        self.cameras.push(camera).map_err(|_| CameraError::TooManyCameras)
    }

    /// The cameras in order.
    pub fn cameras(&self) -> &[Camera<T>] {
        &self.cameras
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intrinsics_outside_their_bounds_are_refused() {
        // The da Vinci endoscope's (the sample sequences').
        let good = Intrinsics { width: 540.0, height: 432.0, fx: 467.65, fy: 467.65, cx: 270.0, cy: 216.0 };
        assert_eq!(good.validate(), Ok(()));
        let bad: [fn(&mut Intrinsics<f64>); 11] = [
            |k| k.fx = 1e308,
            |k| k.fx = 1e-300,
            |k| k.fy = 0.0,
            |k| k.fy = -467.65,
            |k| k.width = 1e9,
            |k| k.height = 0.0,
            |k| k.cx = -600.0,
            |k| k.cy = 900.0,
            |k| k.cx = f64::NAN,
            |k| k.fx = 2.0e6,
            |k| k.width = f64::INFINITY,
        ];
        for (i, spoil) in bad.iter().enumerate() {
            let mut k = good;
            spoil(&mut k);
            assert_eq!(k.validate(), Err(CameraError::InvalidIntrinsics), "case {i}: {k:?}");
        }
        // A principal point off the image (a cropped sensor) is a camera.
        assert_eq!(Intrinsics { cx: -100.0, cy: 500.0, ..good }.validate(), Ok(()));
        // f32 takes the same bounds.
        let f = Intrinsics { width: 540.0f32, height: 432.0, fx: 1e30, fy: 467.65, cx: 270.0, cy: 216.0 };
        assert_eq!(f.validate(), Err(CameraError::InvalidIntrinsics));
    }

    #[test]
    fn hough_normalisation_names_one_line() {
        for (rho, phi) in [(10.0, -0.3), (-5.0, 3.5), (7.0, 6.5), (3.0, core::f64::consts::PI)] {
            let l = HoughLine::normalized(rho, phi);
            assert!((0.0..core::f64::consts::PI).contains(&l.phi));
            // Any point on the original line lies on the normalised one.
            let (u, v) = (rho * phi.cos() - 4.0 * phi.sin(), rho * phi.sin() + 4.0 * phi.cos());
            assert!(l.distance(u, v).abs() < 1e-12);
        }
    }

    #[test]
    fn projection_reports_points_behind() {
        let k = Intrinsics { width: 540.0, height: 432.0, fx: 500.0, fy: 500.0, cx: 270.0, cy: 216.0 };
        assert_eq!(k.project(&Point3::new(0.0, 0.0, -0.1)), Err(ProjectionError::BehindCamera));
        assert_eq!(k.project(&Point3::new(0.0, 0.0, f64::NAN)), Err(ProjectionError::BehindCamera));
        assert_eq!(k.project(&Point3::new(0.01, 0.0, 0.1)).unwrap(), [320.0, 216.0]);
    }
}
