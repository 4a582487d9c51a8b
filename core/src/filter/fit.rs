//! How well the estimate explains a frame: the check that tells a filter
//! converged on a wrong mode from one that tracks.
//!
//! A particle filter that has collapsed on a wrong pose (a marker matched
//! to its neighbour's detection, a wrong roll, a calibration far outside
//! the initial spread) is as confident as one on the truth: its effective
//! sample size and its weights do not show it. What shows it is the image:
//! at the estimate, most of the features the cameras should see are not
//! where the detections are. So after each update the estimate is
//! projected, and
//!
//! for each kind of feature, `fit = explained / expected`:
//! - points: model points with a detection within half the association
//!   gate's radius, over `min(visible, detected)` per camera;
//! - edges: edges associated (the association's), over `min(visible,
//!   detected)`, a cylinder's two edges visible when its axis point is;
//! - keypoints: detections within 3 `sigma_k` of their model point, over the
//!   sum of their confidences (`sigma_k = keypoint_std / confidence`, the
//!   detector model's, `KeypointCombination::Detector`: a detection of
//!   confidence `c` is right with probability `c`, so about `sum c` of them
//!   should lie close);
//!
//! "visible" counting what projects inside the image at the estimate. The
//! frame's fit is the worst kind's with at least [`FIT_EVIDENCE`] expected
//! (1 if none has): one kind that fits (the shaft's edges under a wrong
//! roll) must not hide another that does not. On the tracked right mode
//! the fit is near 1, misses and false detections aside. The tracker
//! averages it over about `lost_after` frames and reports the tool lost
//! while the average is below [`FIT_LOST`].

use super::frame::{FrameData, Model};
use super::kernel;
use super::lanes::Block;
use super::storage::Particle;
use crate::kinematics::{Kinematics, Link};
use crate::se3::Pose;
use crate::Real;
use nalgebra::Point3;

/// The tool is reported lost while the average fit is below this. Measured
/// (tests/tests/wrong_mode.rs): on the sample sequences, tracked at their
/// header's settings in every configuration, the average never falls below
/// 0.44 from frame 20 on (0.52 but for one rough run with the camera on
/// the ECM); a tracker confidently wrong by a slipped roll falls to 0.24
/// and below within 15 frames, one converged on a wrong mode from its
/// start to 0.08.
pub const FIT_LOST: f64 = 0.35;

/// Expected features (associations and keypoint confidence) a frame must
/// offer before its fit is judged.
pub const FIT_EVIDENCE: f64 = 3.0;

/// Keypoint residuals within this many of their detector sigma count as
/// explained.
const KEYPOINT_SIGMAS: f64 = 3.0;

/// The fit of `state` (the estimate, as a particle) to a prepared frame:
/// `Some(fit)` in [0, 1], or `None` when the frame offers too little to
/// judge. `camera_from_link` gives the estimate's rig-from-link poses.
#[cfg_attr(not(simd_lanes), inline(never))]
pub(super) fn estimate_fit<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    d: &FrameData<T>,
    state: &Particle<T, S>,
    camera_from_link: impl Fn(Link) -> Option<Pose<T>>,
) -> Option<T> {
    let model = &m.scene.model;
    let scores = kernel::evaluate(m, d, &Block::load(core::slice::from_ref(state)));
    // (explained, expected) per kind: points, edges, keypoints.
    let mut kinds = [(T::zero(), T::zero()), (T::of(f64::from(scores.edges[0])), T::zero()), (T::zero(), T::zero())];
    let lists = d.points.iter().zip(&d.edges).zip(&d.keypoints);
    for (cam, ((points, edges), keypoints)) in m.scene.rig.cameras().iter().zip(lists) {
        let k = &cam.intrinsics;
        let pixel = |link: Link, p: &nalgebra::Vector3<T>| {
            let x = cam.camera_from_rig * camera_from_link(link)? * Point3::from(*p);
            k.project(&x).ok().filter(|uv| k.contains(*uv))
        };
        if !points.is_empty() {
            // A visible model point is explained when a detection lies
            // within half the association gate's radius of it (closer than
            // a wrong match under the gate usually comes).
            let radius = T::of(0.5) * (m.config.point_max_cost / m.config.point_gamma).sqrt();
            let (mut visible, mut near) = (0usize, 0usize);
            for p in model.points.iter() {
                let Some(at) = pixel(p.link, &p.position) else { continue };
                visible += 1;
                let close = |det: &[T; 2]| {
                    let (du, dv) = (det[0] - at[0], det[1] - at[1]);
                    du * du + dv * dv <= radius * radius
                };
                near += usize::from(points.iter().any(close));
            }
            kinds[0].0 += T::of(near.min(points.len()) as f64);
            kinds[0].1 += T::of(visible.min(points.len()) as f64);
        }
        if !edges.is_empty() {
            let visible = 2 * model.cylinders.iter().filter(|c| pixel(c.link, &c.point).is_some()).count();
            kinds[1].1 += T::of(visible.min(edges.len()) as f64);
        }
        for &(i, uv, conf) in keypoints.iter() {
            kinds[2].1 += conf;
            let Some(kp) = model.keypoints.get(usize::from(i)) else { continue };
            if let Some(at) = pixel(kp.link, &kp.position) {
                let (du, dv) = (at[0] - uv[0], at[1] - uv[1]);
                let sigma = m.config.keypoint_std / conf;
                if du * du + dv * dv <= T::of(KEYPOINT_SIGMAS * KEYPOINT_SIGMAS) * sigma * sigma {
                    kinds[2].0 += T::one();
                }
            }
        }
    }
    // The worst kind with enough evidence: one kind that fits (the shaft's
    // edges under a wrong roll) must not hide another that does not.
    let mut fit: Option<T> = None;
    for (explained, expected) in kinds {
        if expected >= T::of(FIT_EVIDENCE) {
            let f = explained / expected;
            let f = if f < T::one() { f } else { T::one() };
            fit = Some(fit.map_or(f, |g| if f < g { f } else { g }));
        }
    }
    fit
}
