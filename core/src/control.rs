//! Camera-frame controllers built on the Lumped Error (Appendix "Previous
//! Works using Lumped Error Tracking for Surgical Robotic Control").
//!
//! A goal given in the camera frame is turned into an end-effector target in
//! the *virtual base* `T^c_{b-} T_L` (the calibrated base corrected by the
//! tracked Lumped Error), to be reached by the robot's own inverse
//! kinematics and joint servos, which work with the raw readings q~. On a
//! camera arm the virtual base is `C(q~^c) T_L` ([`crate::Tracker::camera_from_virtual_base`]).

use crate::se3::Pose;
use crate::Real;
use nalgebra::{Point3, UnitQuaternion, Vector3};

/// Why a control step was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlError {
    /// An input is NaN or infinite.
    NotFinite,
    /// The maximum step is not positive.
    InvalidStep,
}

/// One step of the position controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionStep<T: Real> {
    /// The end-effector target `b^e_{t+1}` in the robot's (raw-reading) base frame.
    pub target: Point3<T>,
    /// `|d^e_t|`, the remaining distance before this step (m).
    pub error: T,
}

/// eq:position_controller_error and eq:position_controller:
/// `d = (T^c_{b-} T_L)^-1 p^c_g - b^e_t`, then a step of at most `max_step`
/// (gamma_s) along `d`.
///
/// `camera_from_virtual_base` is `T^c_{b-} T_L`; `goal` is p^c_g in the camera
/// frame; `end_effector` is b^e_t, the end-effector position from forward
/// kinematics of the raw readings, in the base frame.
pub fn position_step<T: Real>(
    camera_from_virtual_base: &Pose<T>,
    goal: &Point3<T>,
    end_effector: &Point3<T>,
    max_step: T,
) -> Result<PositionStep<T>, ControlError> {
    let finite = |p: &Point3<T>| p.coords.iter().all(|x| x.is_finite());
    if !finite(goal) || !finite(end_effector) || !max_step.is_finite() {
        return Err(ControlError::NotFinite);
    }
    if !(max_step > T::zero()) {
        return Err(ControlError::InvalidStep);
    }
    let d: Vector3<T> = camera_from_virtual_base.inverse_transform_point(goal) - end_effector;
    let n = d.norm();
    let step = if n > max_step { d * (max_step / n) } else { d };
    Ok(PositionStep { target: end_effector + step, error: n })
}

/// The orientation controller: `R^e = (R^c_{b-} R_L)^-1 R^c_g`, the
/// end-effector orientation to command in the base frame so that the tool
/// reaches the camera-frame goal orientation `R^c_g`.
pub fn orientation_target<T: Real>(
    camera_from_virtual_base: &Pose<T>,
    goal: &UnitQuaternion<T>,
) -> UnitQuaternion<T> {
    camera_from_virtual_base.rotation.inverse() * goal
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3::pose_from_vector;

    #[test]
    fn steps_are_limited_and_land_on_the_goal() {
        let base = pose_from_vector(&[0.1, -0.2, 0.3, 0.01, 0.02, 0.1]);
        let goal = Point3::new(0.01, -0.02, 0.09);
        let mut ee = Point3::new(0.05, 0.05, 0.05);
        let mut steps = 0;
        loop {
            let s = position_step(&base, &goal, &ee, 0.01).unwrap();
            // gamma_s bounds every step.
            assert!((s.target - ee).norm() <= 0.01 + 1e-15);
            ee = s.target;
            steps += 1;
            if s.error <= 0.01 {
                break;
            }
        }
        // The goal seen through the virtual base is where the end effector ends.
        assert!((base * ee - goal).norm() < 1e-15);
        // Distance / step, rounded up.
        let d0: f64 = (base.inverse_transform_point(&goal) - Point3::new(0.05, 0.05, 0.05)).norm();
        assert_eq!(steps, (d0 / 0.01).ceil() as usize);
    }

    #[test]
    fn bad_input_is_refused() {
        let b = Pose::<f64>::identity();
        let p = Point3::origin();
        assert_eq!(position_step(&b, &p, &p, 0.0), Err(ControlError::InvalidStep));
        assert_eq!(position_step(&b, &Point3::new(f64::NAN, 0.0, 0.0), &p, 0.1), Err(ControlError::NotFinite));
    }

    #[test]
    fn orientation_target_reaches_the_goal_in_the_camera() {
        let base = pose_from_vector(&[0.4, -0.1, 0.2, 0.0, 0.0, 0.0]);
        let goal = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 1.0, 0.5));
        let r = orientation_target(&base, &goal);
        assert!((base.rotation * r).angle_to(&goal) < 1e-12);
    }
}
