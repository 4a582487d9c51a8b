//! The Lumped Error algebra of the paper's Methods section.
//!
//! Notation in code: `camera_from_base` is the calibration T^c_{b-},
//! `lumped` the Lumped Error T^{b-}_{n_b}(w, b), `fk_nb` the chain of the
//! first `n_b` joints at the raw readings, prod_{i<=n_b} T_i(q~_i).
//!
//! A point on link j >= n_b reaches the camera as (eq:final_estimation_equation)
//! `o^c = T^c_{b-} T_L prod_{i<=n_b} T_i(q~_i) prod_{i>n_b} T_i(q~_i + e_i) o^j`.

use crate::kinematics::{Kinematics, Link};
use crate::se3::Pose;
use crate::Real;

/// The lump transform T^{n_b} of eq:analyical_lump for a split `beta`:
///
/// `T^{n_b} = prod_{k=1}^{n_b} P_{k-1} T_k((1 - beta_k) e_k) P_{k-1}^{-1}`, with
/// `P_{k-1} = prod_{i<k} T_i(q~_i + beta_i e_i)`. (The paper prints
/// `(1 - beta_i)` inside the product over k; the induction step shows it is `beta_k`.)
///
/// Then eq:result_of_lump_proof holds:
/// `prod_{i<=n_b} T_i(q~_i + e_i) = T^{n_b} prod_{i<=n_b} T_i(q~_i + beta_i e_i)`.
/// `readings`, `errors` and `beta` need at least `n_b` entries.
pub fn lump_transform<T: Real, K: Kinematics<T> + ?Sized>(
    k: &K,
    n_b: usize,
    readings: &[T],
    errors: &[T],
    beta: &[T],
) -> Pose<T> {
    let mut lump = Pose::identity();
    let mut prefix = Pose::identity(); // P_{k-1}
    for i in 0..n_b {
        let moved = k.error_transform(i, (T::one() - beta[i]) * errors[i]);
        lump *= prefix * moved * prefix.inverse();
        prefix *= k.joint_transform(i, readings[i] + beta[i] * errors[i]);
    }
    lump
}

/// The analytical Lumped Error with the whole joint error lumped (beta = 0):
/// `T^{b-}_{n_b} = T^{b-}_b T^{n_b}` (after eq:final_estimation_equation).
///
/// `base_error` is T^{b-}_b, the calibration error (true base in the calibrated base).
pub fn analytical_lumped_error<T: Real, K: Kinematics<T> + ?Sized>(
    k: &K,
    n_b: usize,
    readings: &[T],
    errors: &[T],
    base_error: &Pose<T>,
) -> Pose<T> {
    let zeros = [T::zero(); crate::kinematics::MAX_JOINTS];
    base_error * lump_transform(k, n_b, readings, errors, &zeros[..n_b.min(zeros.len())])
}

/// The Lumped Error from the true and calibrated camera poses:
/// `T_L = (T^c_{b-})^-1 T^c_b FK_{n_b}(q) FK_{n_b}(q~)^-1`.
///
/// Equal to [`analytical_lumped_error`]; this form needs only the true chain,
/// so it serves as the independent check and as the ground-truth generator.
pub fn lumped_error_from_truth<T: Real>(
    camera_from_base_calibrated: &Pose<T>,
    camera_from_base_true: &Pose<T>,
    fk_nb_true: &Pose<T>,
    fk_nb_readings: &Pose<T>,
) -> Pose<T> {
    camera_from_base_calibrated.inverse() * camera_from_base_true * fk_nb_true * fk_nb_readings.inverse()
}

/// The right-hand Lumped Error at link n_b (eq:right_hand_lumped_analytical):
/// `T_R = FK_{n_b}(q~)^-1 T_L FK_{n_b}(q~)`, so that
/// `T^c_{b-} FK_{n_b}(q~) T_R = T^c_{b-} T_L FK_{n_b}(q~)` (eq:right_handed_lumped_error).
pub fn right_from_left<T: Real>(lumped: &Pose<T>, fk_nb_readings: &Pose<T>) -> Pose<T> {
    fk_nb_readings.inverse() * lumped * fk_nb_readings
}

/// The left (base) Lumped Error of a right-hand one (inverse of [`right_from_left`]).
pub fn left_from_right<T: Real>(right: &Pose<T>, fk_nb_readings: &Pose<T>) -> Pose<T> {
    fk_nb_readings * right * fk_nb_readings.inverse()
}

/// The eye-in-hand Lumped Error (eq:explicit_endoscope_lumped_error):
/// `T^{c_n}_{n_b} = (T^{c_b}_{b-})^-1 (T^{c_b}_{c_n})^-1 T^{c_b}_{b-} T^{b-}_{n_b}`,
/// from the calibrated base-to-base transform, the camera arm's own lump
/// T^{c_b}_{c_n} (its joint errors, eq:result_of_lump_proof with beta = 0) and
/// the tool's Lumped Error T^{b-}_{n_b} (which holds the base-to-base error).
pub fn eye_in_hand_lumped_error<T: Real>(
    camera_base_from_base: &Pose<T>,
    camera_arm_lump: &Pose<T>,
    tool_lumped: &Pose<T>,
) -> Pose<T> {
    camera_base_from_base.inverse() * camera_arm_lump.inverse() * camera_base_from_base * tool_lumped
}

/// A camera on a robot arm (eye-in-hand).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraArm<T: Real, K> {
    /// The arm's kinematics.
    pub arm: K,
    /// The camera (rig) frame in the arm's last frame, T^c_{c_n}, as the camera from it.
    pub camera_from_last_link: Pose<T>,
    /// The calibrated base-to-base transform T^{c_b}_{b-}: camera-arm base from tool base.
    pub camera_base_from_base: Pose<T>,
}

/// Where the camera is.
#[derive(Debug, Clone, PartialEq)]
pub enum Mount<T: Real, K> {
    /// A stationary camera with calibration T^c_{b-}.
    Stationary {
        /// Camera (rig) from tool base.
        camera_from_base: Pose<T>,
    },
    /// A camera held by a robot arm (eq:lumped_error_endoscopic_case).
    OnArm(CameraArm<T, K>),
}

impl<T: Real, K: Kinematics<T>> Mount<T, K> {
    /// The calibrated camera-from-tool-base transform for this frame: T^c_{b-},
    /// or `T^c_{c_n} (prod T^{c_{i-1}}_{c_i}(q~^c))^-1 T^{c_b}_{b-}` on an arm.
    pub fn camera_from_base(&self, camera_readings: &[T]) -> Pose<T> {
        match self {
            Mount::Stationary { camera_from_base } => *camera_from_base,
            Mount::OnArm(a) => {
                let fk = a.arm.chain(0, a.arm.joint_count(), camera_readings);
                a.camera_from_last_link * fk.inverse() * a.camera_base_from_base
            }
        }
    }

    /// Number of camera-arm readings a frame must carry (0 when stationary).
    pub fn camera_reading_count(&self) -> usize {
        match self {
            Mount::Stationary { .. } => 0,
            Mount::OnArm(a) => a.arm.reading_count(),
        }
    }
}

/// Camera from `link` under the left Lumped Error (eq:final_estimation_equation).
///
/// `readings` are the joint values the chain is evaluated at: the raw readings
/// for joints `<= n_b` and the corrected ones (`q~ + e`) beyond. Returns `None`
/// for a link before frame `n_b` (the Lumped Error says nothing about it) or
/// not on the robot.
pub fn camera_from_link<T: Real, K: Kinematics<T> + ?Sized>(
    camera_from_base: &Pose<T>,
    lumped: &Pose<T>,
    k: &K,
    n_b: usize,
    readings: &[T],
    link: Link,
) -> Option<Pose<T>> {
    let tail = k.link_pose(n_b, link, readings)?;
    Some(camera_from_base * lumped * k.chain(0, n_b, readings) * tail)
}

/// Camera from the end effector under the left Lumped Error.
pub fn camera_from_end_effector<T: Real, K: Kinematics<T> + ?Sized>(
    camera_from_base: &Pose<T>,
    lumped: &Pose<T>,
    k: &K,
    n_b: usize,
    readings: &[T],
) -> Pose<T> {
    camera_from_base * lumped * k.chain(0, n_b, readings) * k.end_effector_pose(n_b, readings)
}
