//! Modified (Craig) Denavit-Hartenberg chains: row i is
//! `T_x(alpha, a) T_z(theta_i, d_i)` (FORMATS.md; the paper's joint transform).

use super::{JointKind, Kinematics};
use crate::se3::{rotation_about, Pose};
use crate::Real;
use heapless::Vec;
use nalgebra::{Translation3, Vector3};

/// The most serial joints a [`DhChain`] holds (a 7-DoF arm plus spares).
pub const MAX_JOINTS: usize = 12;

/// One modified-DH row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhJoint<T> {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Twist about the previous x axis (rad).
    pub alpha: T,
    /// Length along the previous x axis (m).
    pub a: T,
    /// Fixed angle about z (rad); a revolute joint adds `offset + q`.
    pub theta: T,
    /// Fixed offset along z (m); a prismatic joint adds `offset + q`.
    pub d: T,
    /// Offset added to the reading (rad or m).
    pub offset: T,
}

impl<T: Real> DhJoint<T> {
    /// `T_x(alpha, a)`: rotation about x by alpha, then translation a along x.
    fn tx(&self) -> Pose<T> {
        Pose::from_parts(
            Translation3::new(self.a, T::zero(), T::zero()),
            rotation_about(&Vector3::x_axis(), self.alpha),
        )
    }

    /// `T_z(theta, d)`.
    fn tz(theta: T, d: T) -> Pose<T> {
        Pose::from_parts(
            Translation3::new(T::zero(), T::zero(), d),
            rotation_about(&Vector3::z_axis(), theta),
        )
    }

    /// The row's transform for reading `q`.
    pub fn transform(&self, q: T) -> Pose<T> {
        match self.kind {
            JointKind::Revolute => self.tx() * Self::tz(self.theta + self.offset + q, self.d),
            JointKind::Prismatic => self.tx() * Self::tz(self.theta, self.d + self.offset + q),
        }
    }

    /// `T_i(w) = T_x T_z(w, 0) T_x^-1` (revolute) or `T_x T_z(0, w) T_x^-1`
    /// (prismatic): the proof of Claim 1.
    pub fn error_transform(&self, w: T) -> Pose<T> {
        let tx = self.tx();
        let tz = match self.kind {
            JointKind::Revolute => Self::tz(w, T::zero()),
            JointKind::Prismatic => Self::tz(T::zero(), w),
        };
        tx * tz * tx.inverse()
    }
}

/// Why a DH chain could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DhError {
    /// More rows than the chain's capacity.
    TooManyJoints,
    /// A parameter is NaN or infinite.
    NotFinite,
    /// [`DhChain::with_limits`] needs one range per reading.
    LimitCount,
    /// A range with `min > max` (or NaN).
    EmptyLimits,
}

/// A modified-DH serial chain with an optional symmetric two-jaw gripper and
/// an end-effector offset, holding at most `J` rows.
#[derive(Debug, Clone, PartialEq)]
pub struct DhChain<T: Real, const J: usize = MAX_JOINTS> {
    joints: Vec<DhJoint<T>, J>,
    /// `(min, max)` of each row's reading (unbounded: infinite).
    limits: Vec<(T, T), J>,
    symmetric_jaw: bool,
    jaw_limits: (T, T),
    end_effector: Pose<T>,
}

fn unbounded<T: Real>() -> (T, T) {
    (-T::of(f64::INFINITY), T::of(f64::INFINITY))
}

impl<T: Real, const J: usize> DhChain<T, J> {
    /// A chain of the given rows, without gripper, end effector at the last frame.
    pub fn new(rows: &[DhJoint<T>]) -> Result<Self, DhError> {
        let mut joints = Vec::new();
        let mut limits = Vec::new();
        for r in rows {
            let vals = [r.alpha, r.a, r.theta, r.d, r.offset];
            if vals.iter().any(|x| !x.is_finite()) {
                return Err(DhError::NotFinite);
            }
            joints.push(*r).map_err(|_| DhError::TooManyJoints)?;
            limits.push(unbounded()).map_err(|_| DhError::TooManyJoints)?;
        }
        Ok(Self { joints, limits, symmetric_jaw: false, jaw_limits: unbounded(), end_effector: Pose::identity() })
    }

    /// Sets the range `(min, max)` of every reading (rows, then the jaw;
    /// infinite ends for none), as a robot's files give them (the dVRK's
    /// `qmin` / `qmax`). See [`Kinematics::reading_limits`].
    pub fn with_limits(mut self, limits: &[(T, T)]) -> Result<Self, DhError> {
        if limits.len() != self.reading_count() {
            return Err(DhError::LimitCount);
        }
        // NaN fails `lo <= hi` too.
        if limits.iter().any(|(lo, hi)| !(lo <= hi)) {
            return Err(DhError::EmptyLimits);
        }
        for (o, l) in self.limits.iter_mut().zip(limits) {
            *o = *l;
        }
        if self.symmetric_jaw {
            self.jaw_limits = limits.last().copied().unwrap_or_else(unbounded);
        }
        Ok(self)
    }

    /// Adds a symmetric two-jaw gripper: one more reading, the full opening
    /// angle g; `jaw_left` is the last frame times `R_z(+g/2)`, `jaw_right` `R_z(-g/2)`.
    pub fn with_symmetric_jaw(mut self) -> Self {
        self.symmetric_jaw = true;
        self
    }

    /// Sets the end-effector frame in the last DH frame.
    pub fn with_end_effector(mut self, last_from_end_effector: Pose<T>) -> Self {
        self.end_effector = last_from_end_effector;
        self
    }

    /// The DH rows.
    pub fn rows(&self) -> &[DhJoint<T>] {
        &self.joints
    }

    /// Whether the chain ends in a symmetric two-jaw gripper.
    pub fn has_symmetric_jaw(&self) -> bool {
        self.symmetric_jaw
    }

    /// The same chain in another precision (each value rounded once, from
    /// its f64 value): a robot loaded once serves f32 and f64 trackers.
    pub fn cast<U: Real>(&self) -> DhChain<U, J> {
        let c = |x: T| U::of(x.to_f64());
        let row = |r: &DhJoint<T>| DhJoint { kind: r.kind, alpha: c(r.alpha), a: c(r.a), theta: c(r.theta), d: c(r.d), offset: c(r.offset) };
        let (t, q) = (&self.end_effector.translation.vector, self.end_effector.rotation.quaternion());
        let rotation = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(c(q.w), c(q.i), c(q.j), c(q.k)));
        DhChain {
            joints: self.joints.iter().map(row).collect(),
            limits: self.limits.iter().map(|&(lo, hi)| (c(lo), c(hi))).collect(),
            symmetric_jaw: self.symmetric_jaw,
            jaw_limits: (c(self.jaw_limits.0), c(self.jaw_limits.1)),
            end_effector: Pose::from_parts(Translation3::new(c(t.x), c(t.y), c(t.z)), rotation),
        }
    }

    /// Keeps the first `n` rows (the dVRK loader cuts the arm before appending a tool).
    pub fn truncate(&mut self, n: usize) {
        self.joints.truncate(n);
        self.limits.truncate(n);
    }

    /// Appends another chain's rows, gripper and end effector (arm + tool).
    pub fn append(&mut self, tool: &DhChain<T, J>) -> Result<(), DhError> {
        for (r, l) in tool.rows().iter().zip(&tool.limits) {
            self.joints.push(*r).map_err(|_| DhError::TooManyJoints)?;
            self.limits.push(*l).map_err(|_| DhError::TooManyJoints)?;
        }
        self.symmetric_jaw = tool.symmetric_jaw;
        self.jaw_limits = tool.jaw_limits;
        self.end_effector = tool.end_effector;
        Ok(())
    }
}

impl<T: Real, const J: usize> Kinematics<T> for DhChain<T, J> {
    fn joint_count(&self) -> usize {
        self.joints.len()
    }
    fn joint_kind(&self, i: usize) -> JointKind {
        // Callers keep i < joint_count(); no panic path otherwise.
        self.joints.get(i).map_or(JointKind::Revolute, |j| j.kind)
    }
    fn joint_transform(&self, i: usize, q: T) -> Pose<T> {
        // The trait's callers keep i < joint_count(); identity otherwise
        // rather than a panic path in the firmware build.
        self.joints.get(i).map_or_else(Pose::identity, |j| j.transform(q))
    }
    fn reading_count(&self) -> usize {
        self.joints.len() + usize::from(self.symmetric_jaw)
    }
    fn reading_limits(&self, k: usize) -> Option<(T, T)> {
        let l = match self.limits.get(k) {
            Some(l) => *l,
            None if self.symmetric_jaw && k == self.joints.len() => self.jaw_limits,
            None => return None,
        };
        (l.0.is_finite() || l.1.is_finite()).then_some(l)
    }
    fn branch_count(&self) -> usize {
        if self.symmetric_jaw {
            2
        } else {
            0
        }
    }
    fn branch_transform(&self, b: usize, r: &[T]) -> Pose<T> {
        let half = r.first().copied().unwrap_or_else(T::zero) * T::of(0.5);
        let angle = if b == 0 { half } else { -half };
        Pose::from_parts(
            Translation3::identity(),
            rotation_about(&Vector3::z_axis(), angle),
        )
    }
    fn end_effector_offset(&self) -> Pose<T> {
        self.end_effector
    }
    fn errors_about_own_z(&self) -> bool {
        // Row i is T_x(alpha, a) T_z(theta + q, d): R_z and T_z commute, so
        // T_z(theta + q + w, d) = T_z(theta + q, d) R_z(w); likewise T_z(w) for d.
        true
    }
    fn branch_error_gain(&self, b: usize) -> Option<T> {
        // jaw_left = R_z(g / 2), jaw_right = R_z(-g / 2).
        (self.symmetric_jaw && b < 2).then(|| if b == 0 { T::of(0.5) } else { T::of(-0.5) })
    }
    fn error_transform(&self, i: usize, w: T) -> Pose<T> {
        self.joints.get(i).map_or_else(Pose::identity, |j| j.error_transform(w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(kind: JointKind, alpha: f64, a: f64, d: f64, offset: f64) -> DhJoint<f64> {
        DhJoint { kind, alpha, a, theta: 0.0, d, offset }
    }

    #[test]
    fn closed_form_error_transform_matches_split() {
        // T(w + p) = T_i(w) T(p) for both kinds, many p (Claim 1's split).
        let rows = [
            row(JointKind::Revolute, 0.7, 0.03, 0.1, 0.2),
            row(JointKind::Prismatic, -1.2, 0.05, 0.02, -0.4),
        ];
        for r in rows {
            for (w, p) in [(0.01, 0.3), (-0.2, 1.1), (0.5, -0.7)] {
                let lhs = r.transform(w + p);
                let rhs = r.error_transform(w) * r.transform(p);
                assert!((lhs.to_homogeneous() - rhs.to_homogeneous()).abs().max() < 1e-14);
            }
        }
    }

    #[test]
    fn capacity_is_enforced() {
        let r = row(JointKind::Revolute, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(DhChain::<f64, 2>::new(&[r, r, r]), Err(DhError::TooManyJoints));
        let bad = row(JointKind::Revolute, f64::NAN, 0.0, 0.0, 0.0);
        assert_eq!(DhChain::<f64, 2>::new(&[bad]), Err(DhError::NotFinite));
    }
}
