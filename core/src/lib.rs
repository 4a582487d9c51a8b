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
//! is a plain value: it can live in a `static` (built there in place by
//! [`Tracker::init_in`]), and its size is `size_of`. No code path panics
//! (the firmware build links only if none is reachable; see the README).
//!
//! ## Map
//! - [`se3`]: axis-angle exp/log, poses, the rigid-transform check.
//! - [`kinematics`]: the [`Kinematics`] trait and modified-DH chains.
//! - [`features`]: points, cylinders and keypoints on links.
//! - [`camera`]: pinhole cameras, rigs, point and cylinder-edge projection.
//! - [`lumped`]: the Lumped Error algebra (analytical value, placements, eye-in-hand).
//! - [`filter`]: the particle filter of Algorithm 1, in three configurations;
//!   [`Corrector`] applies a step's [`Correction`] to newer readings at the
//!   controller's rate.
//! - [`control`]: the camera-frame controllers of Appendix "Previous Works".
//! - [`blob`]: the compact flash encoding of a sequence for the firmware.
//! - [`bounded`]: filling fixed-capacity lists without a panic path.
//! - `trig`: the f32 sine and cosine ([`Real::sincos`]).
//!
//! Everything is generic over [`Real`] (`f32`, `f64`) and takes randomness
//! from a caller-provided [`rand_core::Rng`], so a seed reproduces a run.
//!
//! ## Example
//! A two-joint arm whose second link carries three markers, seen by a
//! stereo pair; the tracker corrects a 5 mm calibration error.
//! ```
//! use lumped::nalgebra::{Point3, Vector3};
//! use lumped::{Camera, CameraObservations, Config, DhChain, DhJoint, Frame, Intrinsics,
//!              JointKind, Link, Mode, Mount, PointFeature, Pose, Rig, Scene, ToolModel, Tracker};
//!
//! # struct Lcg(u64);
//! # impl rand_core::TryRng for Lcg {
//! #     type Error = core::convert::Infallible;
//! #     fn try_next_u32(&mut self) -> Result<u32, Self::Error> { Ok((self.try_next_u64()? >> 32) as u32) }
//! #     fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
//! #         self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//! #         Ok(self.0)
//! #     }
//! #     fn try_fill_bytes(&mut self, d: &mut [u8]) -> Result<(), Self::Error> {
//! #         for b in d { *b = self.try_next_u64()? as u8 } Ok(())
//! #     }
//! # }
//! # let mut rng = Lcg(7); // any rand_core RNG, e.g. rand_xoshiro
//! let row = |alpha, a, d| DhJoint { kind: JointKind::Revolute, alpha, a, theta: 0.0, d, offset: 0.0 };
//! let robot = DhChain::<f64>::new(&[row(0.0, 0.0, 0.0), row(1.5708, 0.05, 0.0)]).unwrap();
//! let mut model = ToolModel::new();
//! for p in [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005]] {
//!     model.add_point(PointFeature { link: Link::Frame(2), position: Vector3::from(p) }).unwrap();
//! }
//! let mut rig = Rig::new();
//! let k = Intrinsics { width: 640.0, height: 480.0, fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
//! let right = Pose::translation(-0.02, 0.0, 0.0);
//! rig.add(Camera { intrinsics: k, camera_from_rig: Pose::identity() }).unwrap();
//! rig.add(Camera { intrinsics: k, camera_from_rig: right }).unwrap();
//! // The camera 0.2 m in front of the arm; the calibration is 5 mm off.
//! let truth = Pose::translation(-0.05, 0.0, 0.2);
//! let calibration = Pose::translation(-0.045, 0.0, 0.2);
//! let scene = Scene { robot: robot.clone(), model, rig, mount: Mount::Stationary { camera_from_base: calibration }, n_b: 1 };
//! let mut config = Config::paper_dvrk(Mode::Lumped);
//! config.lumped_init_std = [0.02, 0.02, 0.02, 0.005, 0.005, 0.005];
//! let mut tracker = Tracker::<f64, DhChain<f64>, 500, 0>::new(scene, config, &mut rng).unwrap();
//! for t in 0..30 {
//!     let q = [0.1 * (t as f64 * 0.1).sin(), 0.3];
//!     // What the camera detects: the markers through the true calibration.
//!     use lumped::Kinematics;
//!     let link = robot.link_pose(0, Link::Frame(2), &q).unwrap();
//!     let seen = |cam: Pose<f64>| -> Vec<[f64; 2]> {
//!         [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005]]
//!             .iter()
//!             .map(|p| k.project(&(cam * truth * link * Point3::from(*p))).unwrap())
//!             .collect()
//!     };
//!     let (left_pts, right_pts) = (seen(Pose::identity()), seen(right));
//!     let cams = [
//!         CameraObservations { points: &left_pts, ..Default::default() },
//!         CameraObservations { points: &right_pts, ..Default::default() },
//!     ];
//!     tracker.step(&Frame { joints: &q, camera_joints: &[], cameras: &cams, time: None }, &mut rng).unwrap();
//! }
//! let q = [0.1 * (2.9f64).sin(), 0.3];
//! use lumped::Kinematics;
//! let true_ee = truth * robot.end_effector_pose(0, &q);
//! let tracked = tracker.camera_from_end_effector().unwrap();
//! let error = (true_ee.translation.vector - tracked.translation.vector).norm();
//! assert!(error < 1e-3, "{error}"); // calibration alone is 5 mm off
//! ```

#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
// One function writes a tracker in place (`Tracker::init_in`), and the
// host build calls its SIMD versions of the particle loop after checking
// the processor (`filter::update`), and a hard-float ARM build takes the
// FPU's square root (`fastmath`); nothing else may use unsafe code.
#![deny(unsafe_code)]
// `!(x > y)` is deliberate throughout: it is also true when x is NaN, which
// is how degenerate input is caught before it reaches the filter state.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Lane and matrix loops index several arrays in step (rows, columns,
// lanes); iterator chains would hide the arithmetic they spell out.
#![allow(clippy::needless_range_loop)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod blob;
pub mod bounded;
pub mod camera;
pub mod control;
pub mod features;
pub mod filter;
pub mod kinematics;
pub mod lumped;
pub mod multi;
pub mod rng;
pub mod fastmath;
pub mod flops;
mod scalar;
pub mod se3;
mod trig;

pub use camera::{Camera, HoughLine, Intrinsics, Rig};
pub use features::{Cylinder, Keypoint, PointFeature, ToolModel};
pub use filter::{
    CameraDetections, CameraNoise, CameraObservations, Config, Correction, Corrector, Diagnostics, Estimate, FeatureCombination, Frame, KeypointCombination,
    KeypointDetection, Mode, OwnedFrame, PoseError, Scene, SetupError, StepError, Tracker, TrackerIn,
};
#[cfg(feature = "alloc")]
pub use filter::HeapTracker;
pub use kinematics::{DhChain, DhJoint, JointKind, Kinematics, Link};
pub use lumped::{CameraArm, Mount};
pub use scalar::Real;
pub use se3::Pose;

/// Re-exported so users name the same nalgebra types the library uses.
pub use nalgebra;
