//! Features on the robot's links that a camera can detect: unlabelled points
//! (markers), cylinders (the insertion shaft, seen as two edges) and labelled
//! keypoints (from a keypoint network), each fixed in a link frame.

use crate::kinematics::{Kinematics, Link};
use crate::Real;
use heapless::Vec;
use nalgebra::Vector3;

/// The most unlabelled point features a model holds.
pub const MAX_POINTS: usize = 16;
/// The most cylinders a model holds.
pub const MAX_CYLINDERS: usize = 2;
/// The most labelled keypoints a model holds.
pub const MAX_KEYPOINTS: usize = 24;

/// An unlabelled point feature (a marker) on a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointFeature<T: Real> {
    /// The link the point is fixed to.
    pub link: Link,
    /// Position in the link frame (m).
    pub position: Vector3<T>,
}

/// A cylinder on a link (Appendix "Camera Projection Equation for Cylinder").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder<T: Real> {
    /// The link the cylinder is fixed to.
    pub link: Link,
    /// A point on the axis, in the link frame (m).
    pub point: Vector3<T>,
    /// Unit axis direction in the link frame.
    pub direction: Vector3<T>,
    /// Radius (m).
    pub radius: T,
}

/// A labelled keypoint, matched to detections by `id`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint<T: Real> {
    /// The label a detector reports.
    pub id: u32,
    /// The link the keypoint is fixed to.
    pub link: Link,
    /// Position in the link frame (m).
    pub position: Vector3<T>,
}

/// Why a feature was not added to a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureError {
    /// The model is full for this kind of feature.
    Full,
    /// A coordinate or radius is NaN, infinite, or (radius, direction) not positive.
    Invalid,
    /// The link does not exist on the robot.
    UnknownLink,
    /// Two keypoints share an id.
    DuplicateId,
}

/// The features of one robot, in fixed capacity.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolModel<T: Real> {
    /// Unlabelled point features.
    pub points: Vec<PointFeature<T>, MAX_POINTS>,
    /// Cylinders.
    pub cylinders: Vec<Cylinder<T>, MAX_CYLINDERS>,
    /// Labelled keypoints.
    pub keypoints: Vec<Keypoint<T>, MAX_KEYPOINTS>,
}

impl<T: Real> Default for ToolModel<T> {
    fn default() -> Self {
        Self::new()
    }
}

fn finite3<T: Real>(v: &Vector3<T>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Whether `link` exists on robot `k`.
pub fn link_exists<T: Real, K: Kinematics<T> + ?Sized>(k: &K, link: Link) -> bool {
    match link {
        Link::Frame(f) => (f as usize) <= k.joint_count(),
        Link::Branch(b) => (b as usize) < k.branch_count(),
    }
}

impl<T: Real> ToolModel<T> {
    /// An empty model.
    pub const fn new() -> Self {
        Self { points: Vec::new(), cylinders: Vec::new(), keypoints: Vec::new() }
    }

    /// Adds a point feature.
    pub fn add_point(&mut self, p: PointFeature<T>) -> Result<(), FeatureError> {
        if !finite3(&p.position) {
            return Err(FeatureError::Invalid);
        }
        self.points.push(p).map_err(|_| FeatureError::Full)
    }

    /// Adds a cylinder; its direction is normalised.
    pub fn add_cylinder(&mut self, mut c: Cylinder<T>) -> Result<(), FeatureError> {
        let n = c.direction.norm();
        let ok = finite3(&c.point)
            && finite3(&c.direction)
            && c.radius.is_finite()
            && c.radius > T::zero()
            && n > T::EPSILON.sqrt();
        if !ok {
            return Err(FeatureError::Invalid);
        }
        c.direction /= n;
        self.cylinders.push(c).map_err(|_| FeatureError::Full)
    }

    /// Adds a labelled keypoint.
    pub fn add_keypoint(&mut self, k: Keypoint<T>) -> Result<(), FeatureError> {
        if !finite3(&k.position) {
            return Err(FeatureError::Invalid);
        }
        if self.keypoints.iter().any(|o| o.id == k.id) {
            return Err(FeatureError::DuplicateId);
        }
        self.keypoints.push(k).map_err(|_| FeatureError::Full)
    }

    /// Checks every feature's link against a robot.
    pub fn check_links<K: Kinematics<T> + ?Sized>(&self, k: &K) -> Result<(), FeatureError> {
        let links = self
            .points
            .iter()
            .map(|p| p.link)
            .chain(self.cylinders.iter().map(|c| c.link))
            .chain(self.keypoints.iter().map(|c| c.link));
        for l in links {
            if !link_exists(k, l) {
                return Err(FeatureError::UnknownLink);
            }
        }
        Ok(())
    }

    /// The earliest serial frame any feature sits on (the number of joints
    /// that no feature depends on). Branch links count as the last frame.
    pub fn first_visible_frame<K: Kinematics<T> + ?Sized>(&self, k: &K) -> usize {
        let frame = |l: Link| match l {
            Link::Frame(f) => f as usize,
            Link::Branch(_) => k.joint_count(),
        };
        self.points
            .iter()
            .map(|p| frame(p.link))
            .chain(self.cylinders.iter().map(|c| frame(c.link)))
            .chain(self.keypoints.iter().map(|c| frame(c.link)))
            .min()
            .unwrap_or(k.joint_count())
    }
}
