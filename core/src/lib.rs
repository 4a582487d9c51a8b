//! # lumped
//!
//! Tracking of a partially visible robot from camera images with the Lumped
//! Error of Richter, Lu, Orosco and Yip, "Robotic Tool Tracking under
//! Partially Visible Kinematic Chain: A Unified Approach", IEEE T-RO 2021.
//!
//! When a camera sees only the tool (an endoscope, a wrist camera), the
//! base-to-camera calibration error and the errors of the joints whose links
//! are out of view cannot be told apart (Claim 1). They are lumped into one
//! SE(3) transform, the Lumped Error, which a particle filter tracks together
//! with the errors of the joints that are seen.
//!
//! ## Why fixed capacity
//! The same filter runs in a C++ controller on a workstation and on a
//! Cortex-M co-processor with no heap. Every container has a capacity known
//! at compile time: particles are `const N: usize`, tracked joint errors
//! `const S: usize`, and features, cameras and detections have crate-wide
//! limits ([`features::MAX_POINTS`], [`camera::MAX_CAMERAS`], ...). A filter
//! is a plain value: it can live in a `static`, and its size is `size_of`.
//!
//! ## Map
//! - [`se3`]: axis-angle exp/log, poses, the rigid-transform check.
//! - [`kinematics`]: the [`Kinematics`] trait and modified-DH chains.
//! - [`features`]: points, cylinders and keypoints on links.
//! - [`camera`]: pinhole cameras, rigs, point and cylinder-edge projection.
//! - [`lumped`]: the Lumped Error algebra (analytical value, placements, eye-in-hand).
//! - [`filter`]: the particle filter of Algorithm 1, in three configurations.
//! - [`control`]: the camera-frame controllers of Appendix "Previous Works".
//!
//! Everything is generic over [`Real`] (`f32`, `f64`) and takes randomness
//! from a caller-provided [`rand_core::Rng`], so a seed reproduces a run.

#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![forbid(unsafe_code)]
// `!(x > y)` is deliberate throughout: it is also true when x is NaN, which
// is how degenerate input is caught before it reaches the filter state.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod camera;
pub mod control;
pub mod features;
pub mod filter;
pub mod kinematics;
pub mod lumped;
pub mod rng;
mod scalar;
pub mod se3;

pub use camera::{Camera, HoughLine, Intrinsics, Rig};
pub use features::{Cylinder, Keypoint, PointFeature, ToolModel};
pub use filter::{
    CameraObservations, Config, Diagnostics, Estimate, Frame, KeypointDetection, Mode, Scene,
    SetupError, StepError, Tracker,
};
pub use kinematics::{DhChain, DhJoint, JointKind, Kinematics, Link};
pub use lumped::{CameraArm, Mount};
pub use scalar::Real;
pub use se3::Pose;

/// Re-exported so users name the same nalgebra types the library uses.
pub use nalgebra;
