//! SO(3) and SE(3): the axis-angle exponential and logarithm, the 6-vector
//! form of a pose the paper tracks (`[w, b]`: axis-angle, translation), and
//! the check that a matrix handed in from outside is a rigid transform.
//!
//! Poses are [`nalgebra::Isometry3`]: a unit quaternion and a translation, so
//! a composition can never drift away from SE(3).

use crate::Real;
use nalgebra::{
    Isometry3, Matrix3, Matrix4, Quaternion, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};

/// A rigid transform `a_from_b` (maps coordinates in frame b to frame a).
pub type Pose<T> = Isometry3<T>;

/// Rotation exponential: the unit quaternion of the axis-angle vector `w`.
///
/// Uses `sin(t/2)/t` with a Taylor series below `t = 1e-4` (f64) so that tiny
/// rotations keep full relative precision.
pub fn so3_exp<T: Real>(w: &Vector3<T>) -> UnitQuaternion<T> {
    let theta2 = w.norm_squared();
    let half = T::of(0.5);
    let (s, c) = if theta2 < T::EPSILON.sqrt() * T::of(1e-2) {
        // sin(t/2)/t = 1/2 - t^2/48 + ..., cos(t/2) = 1 - t^2/8 + ...
        (half - theta2 / T::of(48.0), T::one() - theta2 / T::of(8.0))
    } else {
        let theta = theta2.sqrt();
        let (s, c) = (theta * half).sincos();
        (s / theta, c)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(c, w.x * s, w.y * s, w.z * s))
}

/// The rotation by `angle` about a unit `axis`: nalgebra's
/// `UnitQuaternion::from_axis_angle`, with the library's sine and cosine
/// ([`Real::sincos`], single precision in f32).
pub fn rotation_about<T: Real>(axis: &Unit<Vector3<T>>, angle: T) -> UnitQuaternion<T> {
    let (s, c) = (angle * T::of(0.5)).sincos();
    UnitQuaternion::new_unchecked(Quaternion::from_parts(c, axis.into_inner() * s))
}

/// Rotation logarithm: the axis-angle vector of `q`, with angle in [0, pi].
///
/// Computed as `2 atan2(|v|, w)` on the quaternion (never `acos` of the
/// trace), which is well conditioned both near 0 and near pi.
pub fn so3_log<T: Real>(q: &UnitQuaternion<T>) -> Vector3<T> {
    let (mut w, mut v) = (q.w, q.imag());
    if w < T::zero() {
        // q and -q are the same rotation; pick the one with angle <= pi.
        w = -w;
        v = -v;
    }
    let n = v.norm();
    let two = T::one() + T::one();
    let scale = if n < T::EPSILON.sqrt() * T::of(1e-2) {
        // 2 atan2(n, w)/n = 2/w (1 - n^2/(3 w^2)) for small n; w ~ 1 here.
        two / w * (T::one() - n * n / (T::of(3.0) * w * w))
    } else {
        two * n.atan2(w) / n
    };
    v * scale
}

/// The pose `[exp(w) | b]` of a 6-vector `[wx, wy, wz, bx, by, bz]`: the
/// paper's parameterisation of the Lumped Error T(w, b).
pub fn pose_from_vector<T: Real>(x: &[T; 6]) -> Pose<T> {
    Isometry3::from_parts(
        Translation3::new(x[3], x[4], x[5]),
        so3_exp(&Vector3::new(x[0], x[1], x[2])),
    )
}

/// The 6-vector `[w, b]` of a pose (inverse of [`pose_from_vector`]).
pub fn vector_from_pose<T: Real>(p: &Pose<T>) -> [T; 6] {
    let w = so3_log(&p.rotation);
    let b = p.translation.vector;
    [w.x, w.y, w.z, b.x, b.y, b.z]
}

/// Why a matrix is not accepted as a rigid transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigidError {
    /// An entry is NaN or infinite.
    NotFinite,
    /// The last row is not `[0, 0, 0, 1]`.
    NotAffine,
    /// `R^T R` differs from the identity by more than the tolerance.
    NotOrthonormal,
    /// `det R < 0`: a reflection, not a rotation.
    Reflection,
}

/// Tolerance on `|R^T R - I|` (largest entry) for matrices from outside:
/// 1e-6 in f64 (data files carry 9 significant digits, i.e. errors ~1e-9) and
/// 100 machine epsilons (1.2e-5) in f32.
pub fn rigid_tolerance<T: Real>() -> T {
    T::of(1e-6).max(T::EPSILON * T::of(100.0))
}

/// Accepts a row-major 4x4 matrix as a rigid transform if it is one to within
/// [`rigid_tolerance`], and returns it with its rotation re-orthonormalised.
pub fn pose_from_rows<T: Real>(m: &[[T; 4]; 4]) -> Result<Pose<T>, RigidError> {
    if m.iter().flatten().any(|x| !x.is_finite()) {
        return Err(RigidError::NotFinite);
    }
    let tol = rigid_tolerance::<T>();
    let last = [T::zero(), T::zero(), T::zero(), T::one()];
    if m[3].iter().zip(last.iter()).any(|(a, b)| (*a - *b).abs() > tol) {
        return Err(RigidError::NotAffine);
    }
    let r = Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    );
    let defect = r.transpose() * r - Matrix3::identity();
    if defect.iter().any(|x| x.abs() > tol) {
        return Err(RigidError::NotOrthonormal);
    }
    if r.determinant() < T::zero() {
        return Err(RigidError::Reflection);
    }
    // Shepperd's closed form gives a start within the tolerance; a few rounds
    // of nalgebra's polar iteration then make it the nearest rotation to `r`.
    let guess = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let q = UnitQuaternion::from_matrix_eps(&r, T::EPSILON, 8, guess);
    Ok(Isometry3::from_parts(Translation3::new(m[0][3], m[1][3], m[2][3]), q))
}

/// The row-major 4x4 matrix of a pose.
pub fn rows_from_pose<T: Real>(p: &Pose<T>) -> [[T; 4]; 4] {
    let h: Matrix4<T> = p.to_homogeneous();
    let mut out = [[T::zero(); 4]; 4];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = h[(i, j)];
        }
    }
    out
}

/// The angle of the rotation between two poses, `|log(R_a R_b^-1)|` (the
/// paper's orientation error).
pub fn rotation_distance<T: Real>(a: &Pose<T>, b: &Pose<T>) -> T {
    so3_log(&(a.rotation * b.rotation.inverse())).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(i: usize) -> Vector3<f64> {
        let a = [
            Vector3::new(1.0, 2.0, -0.5),
            Vector3::new(-0.3, 0.1, 0.9),
            Vector3::new(0.0, 0.0, 1.0),
        ][i % 3];
        a.normalize()
    }

    #[test]
    fn exp_matches_rodrigues_matrix() {
        // Independent construction: R = I + sin t K + (1 - cos t) K^2.
        for (i, t) in [1e-9f64, 1e-5, 0.3, 2.0, 3.1].iter().enumerate() {
            let a = axis(i);
            let k = a.cross_matrix();
            let r = Matrix3::identity() + k * t.sin() + k * k * (1.0 - t.cos());
            let q = so3_exp(&(a * *t));
            let diff = (q.to_rotation_matrix().matrix() - r).abs().max();
            assert!(diff < 1e-15, "t={t} diff={diff}");
        }
    }

    #[test]
    fn log_inverts_exp_near_zero_and_pi() {
        let pi = core::f64::consts::PI;
        for (i, t) in [0.0, 1e-12, 1e-8, 1e-4, 1.0, pi - 1e-4, pi - 1e-8, pi - 1e-12]
            .iter()
            .enumerate()
        {
            let w = axis(i) * *t;
            let back = so3_log(&so3_exp(&w));
            assert!((back - w).norm() <= 1e-12 * (1.0 + t), "t={t}: {back:?} vs {w:?}");
        }
    }

    #[test]
    fn log_of_matrix_near_pi_is_accurate() {
        // A rotation matrix built by nalgebra from an angle close to pi; the
        // log must give back the angle (acos-of-trace would lose ~1e-8 here).
        let pi = core::f64::consts::PI;
        let a = axis(0);
        let t = pi - 1e-7;
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), t);
        let p = pose_from_rows(&rows_from_pose(&Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&r),
        )))
        .unwrap();
        let w = so3_log(&p.rotation);
        assert!((w.norm() - t).abs() < 1e-12);
        assert!((w.normalize() - a).norm() < 1e-6);
    }

    #[test]
    fn f32_agrees_with_f64_to_f32_precision() {
        for (i, t) in [1e-6, 0.01, 0.5, 2.5, 3.1].iter().enumerate() {
            let w = axis(i) * *t;
            let q64 = so3_exp(&w);
            let q32 = so3_exp(&w.cast::<f32>());
            let d = (q64.coords.cast::<f32>() - q32.coords).norm();
            assert!(d < 4.0 * f32::EPSILON, "exp t={t}: {d}");
            let l64 = so3_log(&q64);
            let l32 = so3_log(&q32);
            let d = (l64.cast::<f32>() - l32).norm();
            assert!(d < 8.0 * f32::EPSILON * (1.0 + *t as f32), "log t={t}: {d}");
        }
    }

    #[test]
    fn rigid_check_rejects_bad_matrices() {
        let id = rows_from_pose(&Pose::<f64>::identity());
        assert!(pose_from_rows(&id).is_ok());
        let mut m = id;
        m[0][1] = f64::NAN;
        assert_eq!(pose_from_rows(&m), Err(RigidError::NotFinite));
        let mut m = id;
        m[0][0] = 1.01;
        assert_eq!(pose_from_rows(&m), Err(RigidError::NotOrthonormal));
        let mut m = id;
        m[2][2] = -1.0;
        assert_eq!(pose_from_rows(&m), Err(RigidError::Reflection));
        let mut m = id;
        m[3][0] = 0.5;
        assert_eq!(pose_from_rows(&m), Err(RigidError::NotAffine));
    }

    #[test]
    fn vector_round_trip() {
        let x: [f64; 6] = [0.1, -0.2, 0.05, 0.01, -0.02, 0.3];
        let y = vector_from_pose(&pose_from_vector(&x));
        for k in 0..6 {
            assert!((x[k] - y[k]).abs() < 1e-15);
        }
    }
}
