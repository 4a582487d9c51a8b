//! Robot kinematics: the [`Kinematics`] trait the tracker works through, and
//! [`DhChain`], a fixed-capacity modified Denavit-Hartenberg implementation
//! with the semantics of FORMATS.md "Robot description".
//!
//! Frames are numbered as in the paper: frame 0 is the base and frame `k` is
//! the frame after joint `k`, so `joint_transform(i, q)` is
//! `T_{i+1}^{i}(q)` with 0-based `i`.

mod dh;

pub use dh::{DhChain, DhJoint, DhError, MAX_JOINTS};

use crate::se3::Pose;
use crate::Real;

/// How a joint's reading enters its transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// The reading is an angle about the joint's z axis (rad).
    Revolute,
    /// The reading is a displacement along the joint's z axis (m).
    Prismatic,
}

/// A rigid body of the robot that features can sit on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// Frame `k` of the serial chain: 0 is the base, `k` the frame after joint `k`.
    Frame(u8),
    /// A branch after the last serial frame, driven by the readings after the
    /// serial joints: for a symmetric gripper 0 is `jaw_left`, 1 `jaw_right`.
    Branch(u8),
}

impl Link {
    /// The left jaw of a symmetric gripper.
    pub const JAW_LEFT: Link = Link::Branch(0);
    /// The right jaw of a symmetric gripper.
    pub const JAW_RIGHT: Link = Link::Branch(1);

    /// The number the blob and the C ABI give a link: `k` for frame k, -1
    /// for the left jaw, -2 for the right (`LUMPED_LINK_JAW_*`).
    pub const fn code(self) -> i32 {
        match self {
            Link::Frame(k) => k as i32,
            Link::Branch(b) => -1 - b as i32,
        }
    }

    /// The link of a [`code`](Self::code): frames 0 to 255 and the two jaws.
    pub const fn from_code(code: i32) -> Option<Link> {
        match code {
            -1 => Some(Link::JAW_LEFT),
            -2 => Some(Link::JAW_RIGHT),
            0..=255 => Some(Link::Frame(code as u8)),
            _ => None,
        }
    }

    /// The link a file names by word: `"jaw_left"` or `"jaw_right"` (frames
    /// are named by their number).
    pub fn from_name(name: &str) -> Option<Link> {
        match name {
            "jaw_left" => Some(Link::JAW_LEFT),
            "jaw_right" => Some(Link::JAW_RIGHT),
            _ => None,
        }
    }
}

/// How far outside its [`Kinematics::reading_limits`] a reading may be, as
/// a fraction of the range's width, before a frame is refused: measured
/// positions overshoot the limits a controller enforces (tracking error,
/// encoder noise), a glitch (metres read as millimetres, a stale word) does
/// not stay this close.
pub const LIMIT_MARGIN: f64 = 0.05;

/// A serial robot as the tracker sees it.
///
/// Implement the four required methods for your own robot; the chain
/// products and the error split of Claim 1 are provided. Readings are in
/// chain order: one per serial joint, then the branch readings (e.g. the jaw).
pub trait Kinematics<T: Real> {
    /// Number of serial joints `n_j` (DH rows).
    fn joint_count(&self) -> usize;

    /// What kind joint `i` (0-based) is.
    fn joint_kind(&self, i: usize) -> JointKind;

    /// The transform of joint `i` (0-based) for reading `q`: frame `i` from frame `i+1`.
    fn joint_transform(&self, i: usize, q: T) -> Pose<T>;

    /// Number of readings: the serial joints plus the branch readings.
    fn reading_count(&self) -> usize;

    /// The range `(min, max)` of reading `k` (serial joints, then branch
    /// readings), if the robot has one: the tracker refuses a frame with a
    /// reading farther outside it than [`LIMIT_MARGIN`] of its width
    /// (`StepError::OutsideLimits`). Unbounded by default.
    fn reading_limits(&self, _k: usize) -> Option<(T, T)> {
        None
    }

    /// Number of branch links after the last serial frame.
    fn branch_count(&self) -> usize {
        0
    }

    /// Last serial frame from branch `b`, for the branch readings (the readings
    /// after the serial joints). Only called with `b < branch_count()`.
    fn branch_transform(&self, _b: usize, _branch_readings: &[T]) -> Pose<T> {
        Pose::identity()
    }

    /// The end-effector frame in the last serial frame.
    fn end_effector_offset(&self) -> Pose<T> {
        Pose::identity()
    }

    /// `T_i(w)` of the proof of Claim 1: the transform with
    /// `joint_transform(i, w + p) = error_transform(i, w) * joint_transform(i, p)`
    /// for every `p` (eq:start_of_error_extraction .. eq:end_of_error_extraction).
    ///
    /// The default derives it from `joint_transform` at `p = 0`, which is exact
    /// for any joint that has the split property; [`DhChain`] uses the closed form.
    fn error_transform(&self, i: usize, w: T) -> Pose<T> {
        self.joint_transform(i, w) * self.joint_transform(i, T::zero()).inverse()
    }

    /// Whether a reading error moves every joint about (revolute) or along
    /// (prismatic) the z axis of the joint's own frame:
    /// `joint_transform(i, q + w) = joint_transform(i, q) * R_z(w)` (or
    /// `* T_z(w)`) for all `q`, `w`. True for modified DH rows. The tracker
    /// then applies each particle's joint errors as that one cheap factor
    /// to the frame's transforms; otherwise it calls `joint_transform` per
    /// particle.
    fn errors_about_own_z(&self) -> bool {
        false
    }

    /// `g` with `branch_transform(b, r + w) = branch_transform(b, r) * R_z(g w)`
    /// for an error `w` of the first branch reading, if branch `b` has that form.
    fn branch_error_gain(&self, _b: usize) -> Option<T> {
        None
    }

    /// Frame `from` from frame `to` (`from <= to <= joint_count()`), the
    /// product of joint transforms `from+1 ..= to` for the given readings.
    fn chain(&self, from: usize, to: usize, readings: &[T]) -> Pose<T> {
        let mut p = Pose::identity();
        for (i, q) in readings.iter().enumerate().take(to).skip(from) {
            p *= self.joint_transform(i, *q);
        }
        p
    }

    /// Frame `from` from `link`, or `None` if the link is not part of this
    /// robot or lies before `from` in the chain.
    fn link_pose(&self, from: usize, link: Link, readings: &[T]) -> Option<Pose<T>> {
        let n = self.joint_count();
        match link {
            Link::Frame(k) => {
                let k = k as usize;
                (from <= k && k <= n).then(|| self.chain(from, k, readings))
            }
            Link::Branch(b) => {
                let b = b as usize;
                (from <= n && b < self.branch_count()).then(|| {
                    let branch_readings = readings.get(n..).unwrap_or(&[]);
                    self.chain(from, n, readings) * self.branch_transform(b, branch_readings)
                })
            }
        }
    }

    /// Frame `from` from the end effector.
    fn end_effector_pose(&self, from: usize, readings: &[T]) -> Pose<T> {
        self.chain(from, self.joint_count(), readings) * self.end_effector_offset()
    }
}

impl<T: Real, K: Kinematics<T> + ?Sized> Kinematics<T> for &K {
    fn joint_count(&self) -> usize {
        (**self).joint_count()
    }
    fn joint_kind(&self, i: usize) -> JointKind {
        (**self).joint_kind(i)
    }
    fn joint_transform(&self, i: usize, q: T) -> Pose<T> {
        (**self).joint_transform(i, q)
    }
    fn reading_count(&self) -> usize {
        (**self).reading_count()
    }
    fn branch_count(&self) -> usize {
        (**self).branch_count()
    }
    fn branch_transform(&self, b: usize, r: &[T]) -> Pose<T> {
        (**self).branch_transform(b, r)
    }
    fn end_effector_offset(&self) -> Pose<T> {
        (**self).end_effector_offset()
    }
    fn error_transform(&self, i: usize, w: T) -> Pose<T> {
        (**self).error_transform(i, w)
    }
    fn errors_about_own_z(&self) -> bool {
        (**self).errors_about_own_z()
    }
    fn branch_error_gain(&self, b: usize) -> Option<T> {
        (**self).branch_error_gain(b)
    }
}
