//! The point estimate from weighted particles.
//!
//! Translations and joint errors are weighted arithmetic means. Rotations
//! are not a vector space, so averaging axis-angle vectors is only an
//! approximation (SPEC trap): the rotation estimate is the weighted Karcher
//! (geodesic L2) mean on SO(3), found by Gauss-Newton from the best particle:
//! `R <- R exp( sum_i w_i log(R^T R_i) )`, a few rounds (it converges
//! quadratically for particle clouds spread over much less than pi).

use crate::se3::{so3_exp, so3_log};
use crate::Real;
use nalgebra::{UnitQuaternion, Vector3};

/// Gauss-Newton rounds of the rotation mean; the update after three rounds
/// is below 1e-12 rad for clouds of a few degrees.
const KARCHER_ROUNDS: usize = 4;

/// Weighted Karcher mean of rotations given as axis-angle vectors, starting
/// at `start`. `weight(i)` must be normalised (sum 1).
pub fn rotation_mean<T: Real>(
    count: usize,
    rotation: impl Fn(usize) -> Vector3<T>,
    weight: impl Fn(usize) -> T,
    start: Vector3<T>,
) -> UnitQuaternion<T> {
    let mut mean = so3_exp(&start);
    for _ in 0..KARCHER_ROUNDS {
        let inv = mean.inverse();
        let mut step = Vector3::zeros();
        for i in 0..count {
            let w = weight(i);
            if w > T::zero() {
                step += so3_log(&(inv * so3_exp(&rotation(i)))) * w;
            }
        }
        mean *= so3_exp(&step);
        if step.norm() < T::EPSILON {
            break;
        }
    }
    mean
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_of_symmetric_pair_is_the_midpoint_rotation() {
        // R0 = exp(a), R1 = exp(-a) about the same axis: the geodesic mean is the identity.
        let a = Vector3::new(0.3, -0.2, 0.1);
        let rs = [a, -a];
        let m = rotation_mean(2, |i| rs[i], |_| 0.5, a);
        assert!(so3_log(&m).norm() < 1e-12);
    }

    #[test]
    fn mean_is_not_the_axis_angle_average() {
        // Two rotations about different axes offset from a common rotation:
        // the Karcher mean satisfies sum log(M^T R_i) = 0, which the naive
        // average of axis-angle vectors does not.
        let base = Vector3::new(0.0, 2.5, 0.0);
        let qb = so3_exp(&base);
        let r0 = qb * so3_exp(&Vector3::new(0.2, 0.0, 0.0));
        let r1 = qb * so3_exp(&Vector3::new(0.0, 0.0, 0.2));
        let rs = [so3_log(&r0), so3_log(&r1)];
        let m = rotation_mean(2, |i| rs[i], |_| 0.5, rs[0]);
        let resid = so3_log(&(m.inverse() * r0)) + so3_log(&(m.inverse() * r1));
        assert!(resid.norm() < 1e-10);
        let naive = so3_exp(&((rs[0] + rs[1]) * 0.5));
        let resid_naive = so3_log(&(naive.inverse() * r0)) + so3_log(&(naive.inverse() * r1));
        assert!(resid_naive.norm() > 1e-4);
    }
}
