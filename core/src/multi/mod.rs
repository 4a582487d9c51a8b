//! Several tools under one camera rig: which unlabelled detection each
//! tool's filter weighs, and the tools stepped together.
//!
//! [`Tools`] is the tracker for several tools (up to `M` inside the value,
//! no allocation; `HeapTools` with the `alloc` feature, any number): each
//! frame it routes the unlabelled detections, steps every tool
//! ([`step_tools`]) and, if chosen, shares the camera's shake
//! ([`share_shake`]). Those two functions run over any [`ToolFilter`] (the
//! C ABI's handles, Python's objects and the replay use them too), so the
//! rule below is written once.
//!
//! Each tool keeps its own filter (its robot, features, n_b, Lumped Error
//! and joint errors: the paper's model, once per tool). Detections the
//! detector labels with their tool (coloured markers, a tool's keypoint ids)
//! go to that tool's filter. Unlabelled ones (shaft edges, anonymous
//! markers) are routed before the step by the tools' estimates:
//!
//! > a detection is withheld from a tool when another tool that is
//! > tracking explains it and this one does not.
//!
//! "Explains" is the filter's own association gate at the estimate: a
//! model point whose expected pixel is within `point_max_cost` of the
//! detection (`point_gamma |m - m^|^2`), a cylinder edge within
//! `edge_max_cost` (the paper's edge cost), with the estimate applied to
//! the frame's readings ([`Corrector`]: the same prediction a control loop
//! makes between frames). A detection no tracking tool explains goes to
//! every tool (a tool still converging, or lost, may need it; to the
//! others it is one more false detection, which the clipped likelihood
//! bounds), and one that several explain (two tools crossing) goes to each
//! of them. A tool that is not tracking (before its first frame, or
//! reported lost by the fit check, `filter::fit`) explains nothing, so a
//! filter that has not converged never takes detections from one that has.
//!
//! ## A camera on an arm: its shake, shared
//!
//! With the camera on an arm (the ECM) the camera readings carry white
//! noise `n_t`, fresh each frame (eq:simulated_joint_noise_2): one
//! physical shake of the one camera, the same for every tool it sees.
//! What each filter keeps as its own and what is shared:
//!
//! - per tool, slow: its Lumped Error (which absorbs the camera arm's
//!   static errors, its bias and calibration, together with the tool's:
//!   eq:explicit_endoscope_lumped_error) and its observable joints' errors.
//!   These stay apart: Claim 1 holds per tool, each Lumped Error is only
//!   identifiable as the product of the base-to-camera path and that
//!   tool's hidden joints, and the two products differ.
//! - shared, fast: this frame's `n_t`. It moves the camera, and so every
//!   tool's image, through the same `C(q~ + n_t)`, while the Lumped Errors
//!   move slowly (a random walk): a frame-to-frame jump common to all
//!   tools' images is `n_t`, a slow drift of one tool's image is its
//!   Lumped Error. That is what keeps `n_t` apart from the slow states (by
//!   its time behaviour, as with one tool), and two tools see it twice.
//!
//! So each tool's frame weighs the shake once for every tool: after every
//! tool has stepped on its own frame, tool j's particles carry the
//! posterior of this frame's `n` given its image, marginal over its slow
//! state (their weighted noise values); over the prior that is the
//! likelihood of its image as a function of `n`, `L_j(n)`
//! ([`Tracker::shake_likelihood`](crate::Tracker::shake_likelihood)). Each
//! tool k then weighs its particles by `prod_{j != k} L_j(n_i)`
//! ([`shake_of_others`], [`Tracker::weigh_by_noise`](crate::Tracker::weigh_by_noise)):
//! its posterior becomes `p(x_k, n | every tool's image)`, and a particle
//! whose slow state needed a shake the other tools did not see loses
//! weight. Approximations: `L_j` is a Gaussian per reading (a reading the
//! image barely constrains, its posterior less than twice the prior's
//! precision, counts as unseen: see [`MIN_SHAKE_GAIN`](crate::filter::MIN_SHAKE_GAIN)); and what tool k's
//! slow state gained from tool j at one frame comes back into `L_k` at the
//! next (the tools' slow states are independent a priori, and only the
//! shake links them, so this echo is of one frame's shake).
//! Under All Unknowns nothing is shared: there each tool tracks the camera
//! arm's joint errors itself and its noise is its own model's residual.
//! Measured on the two-PSM scene with the camera on the ECM (results.md,
//! "The camera's shake, shared"): the shake is tracked better than by each
//! tool alone, the tools' poses are not (their worst seeds' orientation is
//! worse), so the replay, the C ABI and Python leave it to the caller
//! (`lumped replay --share-shake`, `lumped_tools_share_shake`, `share_shake`).
//!
//! Why not one filter over every tool's state: the tools' errors are
//! independent (each arm's own calibration and readings, Claim 1 per
//! tool), so a joint state would multiply the particles a given accuracy
//! needs, where routing keeps each filter at its single-tool cost. The
//! router is O(tools x detections x features) per frame, about what one
//! particle's evaluation costs.

mod tools;

#[cfg(feature = "alloc")]
pub use tools::HeapTools;
pub use tools::{in_mask, share_shake, step_tools, Stepped, Together, Tool, ToolFilter, ToolFrames, ToolStore, Tools, ToolsError, ToolsIn};

use crate::camera::{Camera, HoughLine, MAX_CAMERAS};
use crate::features::{ToolModel, MAX_CYLINDERS, MAX_POINTS};
use crate::filter::observation::{edge_cost, point_cost};
use crate::filter::{CameraNoise, CameraObservations, Config, Correction, Corrector, Frame, OwnedFrame, Particles, StepError, TrackerIn, MAX_DETECTIONS};
use crate::kinematics::Kinematics;
use crate::Real;
use heapless::Vec;
use nalgebra::{Point3, Vector3};

/// The most tools [`Routes`] tells apart (one bit each of a [`ToolMask`]).
pub const MAX_ROUTED_TOOLS: usize = 32;

/// Tools by bit: bit k is tool k.
pub type ToolMask = u32;

/// Every tool of `tools` (at most [`MAX_ROUTED_TOOLS`]).
pub fn all_tools(tools: usize) -> ToolMask {
    if tools >= MAX_ROUTED_TOOLS {
        ToolMask::MAX
    } else {
        (1 << tools) - 1
    }
}

/// A tool filter's association gates (its [`Config`]'s), what
/// "explains" means for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate<T> {
    /// `point_gamma` (1/px^2).
    pub point_gamma: T,
    /// `point_max_cost`.
    pub point_max_cost: T,
    /// `edge_gamma_rho` (1/px).
    pub edge_gamma_rho: T,
    /// `edge_gamma_phi` (1/rad).
    pub edge_gamma_phi: T,
    /// `edge_max_cost`.
    pub edge_max_cost: T,
}

impl<T: Real> Gate<T> {
    /// The gates of a filter's settings.
    pub fn of(c: &Config<T>) -> Self {
        Gate {
            point_gamma: c.point_gamma,
            point_max_cost: c.point_max_cost,
            edge_gamma_rho: c.edge_gamma_rho,
            edge_gamma_phi: c.edge_gamma_phi,
            edge_max_cost: c.edge_max_cost,
        }
    }
}

/// One tool's features where its estimate puts them in one camera: the
/// pixels of its model points and the lines of its cylinders' edges.
#[derive(Debug, Clone, PartialEq)]
pub struct Expected<T> {
    /// Model points with a pixel inside the image.
    pub points: Vec<[T; 2], MAX_POINTS>,
    /// Cylinder edges whose axis point is in front of the camera.
    pub edges: Vec<HoughLine<T>, { 2 * MAX_CYLINDERS }>,
    /// The tool's gates.
    pub gate: Gate<T>,
}

impl<T: Real> Expected<T> {
    /// Nothing expected: a tool that explains no detection (not tracking).
    pub fn nothing(gate: Gate<T>) -> Self {
        Expected { points: Vec::new(), edges: Vec::new(), gate }
    }

    /// Where `correction` (a tool filter's estimate) puts the tool's
    /// features in `camera` for readings `joints` / `camera_joints`. A
    /// feature whose pose cannot be made (a link before n_b, readings that
    /// do not fit) or that has no image is left out.
    pub fn at<K: Kinematics<T>, const S: usize>(
        corrector: &Corrector<T, K>,
        correction: &Correction<T, S>,
        model: &ToolModel<T>,
        camera: &Camera<T>,
        joints: &[T],
        camera_joints: &[T],
        gate: Gate<T>,
    ) -> Self {
        let mut out = Self::nothing(gate);
        let k = &camera.intrinsics;
        let pose = |link| corrector.camera_from_link(correction, joints, camera_joints, link).ok().map(|p| camera.camera_from_rig * p);
        for p in model.points.iter() {
            let Some(x) = pose(p.link) else { continue };
            if let Ok(uv) = k.project(&(x * Point3::from(p.position))) {
                if k.contains(uv) {
                    let _ = out.points.push(uv);
                }
            }
        }
        for c in model.cylinders.iter() {
            let Some(x) = pose(c.link) else { continue };
            let d: Vector3<T> = x.rotation * c.direction;
            if let Ok(pair) = k.cylinder_edges(&(x * Point3::from(c.point)), &d, c.radius) {
                for e in pair {
                    let _ = out.edges.push(e);
                }
            }
        }
        out
    }

    /// Whether a model point's expected pixel is under the gate of `det`.
    pub fn explains_point(&self, det: &[T; 2]) -> bool {
        let g = &self.gate;
        self.points.iter().any(|p| point_cost(g.point_gamma, det, p) <= g.point_max_cost)
    }

    /// Whether an expected edge is under the gate of `det` (rho, phi).
    pub fn explains_edge(&self, det: &[T; 2]) -> bool {
        let g = &self.gate;
        let line = HoughLine { rho: det[0], phi: det[1] };
        self.edges.iter().any(|e| edge_cost(g.edge_gamma_rho, g.edge_gamma_phi, &line, e) <= g.edge_max_cost)
    }
}

/// Sets tool `t`'s bit in `out[i]` for each detection it explains.
fn mark<D>(t: usize, detections: &[D], explains: impl Fn(&D) -> bool, out: &mut [ToolMask]) {
    for (d, o) in detections.iter().zip(out.iter_mut()) {
        if explains(d) {
            *o |= 1 << t;
        }
    }
}

/// A detection no tool explains goes to every tool.
fn unexplained_to_all<'a>(tools: usize, out: impl Iterator<Item = &'a mut ToolMask>) {
    let all = all_tools(tools);
    for o in out.filter(|o| **o == 0) {
        *o = all;
    }
}

/// What a tool filter expects in `camera` for readings `joints` /
/// `camera_joints`: its features at its estimate (`correction`, applied by
/// `corrector`) when it is tracking, `None` when it is not (no frame yet,
/// or `lost`): then it explains no detection.
#[allow(clippy::too_many_arguments)]
pub fn expected_of<T: Real, K: Kinematics<T>, const S: usize>(
    corrector: &Corrector<T, K>,
    correction: &Correction<T, S>,
    lost: bool,
    model: &ToolModel<T>,
    config: &Config<T>,
    camera: &Camera<T>,
    joints: &[T],
    camera_joints: &[T],
) -> Option<Expected<T>> {
    (correction.started && !lost).then(|| Expected::at(corrector, correction, model, camera, joints, camera_joints, Gate::of(config)))
}

impl<T: Real, K: Kinematics<T> + Sync + Clone, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    /// What this tool's filter expects in camera `camera` of its rig for
    /// readings `joints` / `camera_joints` ([`expected_of`] at its
    /// estimate); `None` when it is not tracking or has no such camera.
    pub fn expected(&self, camera: usize, joints: &[T], camera_joints: &[T]) -> Option<Expected<T>> {
        let scene = self.scene();
        expected_of(&self.corrector(), &self.correction(), self.is_lost(), &scene.model, self.config(), scene.rig.cameras().get(camera)?, joints, camera_joints)
    }
}

/// Where a frame's unlabelled detections go: per camera, per detection of
/// each kind, the tools that weigh it.
#[derive(Debug, Clone, PartialEq)]
pub struct Routes {
    /// `cameras[c] = (points, edges)`.
    cameras: Vec<(Vec<ToolMask, MAX_DETECTIONS>, Vec<ToolMask, MAX_DETECTIONS>), MAX_CAMERAS>,
}

impl Routes {
    /// Every detection to every one of `tools` (each tool as if alone).
    pub fn everything<T>(shared: &[CameraObservations<'_, T>], tools: usize) -> Self {
        Self::filled(shared, all_tools(tools))
    }

    /// Every detection of `shared` marked `mask`.
    fn filled<T>(shared: &[CameraObservations<'_, T>], mask: ToolMask) -> Self {
        let mut r = Routes { cameras: Vec::new() };
        for cam in shared.iter().take(MAX_CAMERAS) {
            let fill = |n: usize| crate::bounded::collect((0..n.min(MAX_DETECTIONS)).map(|_| mask));
            let _ = r.cameras.push((fill(cam.points.len()), fill(cam.edges.len())));
        }
        r
    }

    /// By the tools' estimates (the rule of the module's text):
    /// `expected(camera, tool)` is what tool `tool` expects in camera
    /// `camera` ([`expected_of`]; `None`: nothing, it explains no
    /// detection). Tools past [`MAX_ROUTED_TOOLS`] are not routed (they get
    /// every detection).
    pub fn by_estimates<T: Real>(shared: &[CameraObservations<'_, T>], tools: usize, expected: impl Fn(usize, usize) -> Option<Expected<T>>) -> Self {
        let mut r = Self::filled(shared, 0);
        for (c, (cam, (points, edges))) in shared.iter().zip(r.cameras.iter_mut()).enumerate() {
            // One tool's expectation at a time (a few hundred bytes), not
            // every tool's at once: the C ABI's stack stays small.
            for t in 0..tools.min(MAX_ROUTED_TOOLS) {
                if let Some(e) = expected(c, t) {
                    mark(t, cam.points, |d| e.explains_point(d), points);
                    mark(t, cam.edges, |d| e.explains_edge(d), edges);
                }
            }
            unexplained_to_all(tools, points.iter_mut());
            unexplained_to_all(tools, edges.iter_mut());
        }
        r
    }

    /// Whether tool `tool` takes unlabelled detection `index` of `kind` (0
    /// points, 1 edges) in `camera`. Tools past [`MAX_ROUTED_TOOLS`] take
    /// every detection.
    pub fn takes(&self, camera: usize, kind: usize, index: usize, tool: usize) -> bool {
        let Some((points, edges)) = self.cameras.get(camera) else { return true };
        let list = if kind == 0 { points } else { edges };
        tool >= MAX_ROUTED_TOOLS || list.get(index).is_none_or(|m| m & (1 << tool) != 0)
    }
}

/// Tool `k`'s frame: its own (`own`: its readings, time and labelled
/// detections) with the unlabelled detections (`shared`, points and edges;
/// keypoints are labelled by nature and not read there) that `routes`
/// gives it appended per camera. Fails as a step would refuse the merged
/// frame (too many detections).
pub fn tool_frame<T: Copy>(own: &Frame<'_, T>, shared: &[CameraObservations<'_, T>], routes: &Routes, k: usize) -> Result<OwnedFrame<T>, StepError> {
    let mut f = OwnedFrame::new(own.joints.iter().copied(), own.camera_joints.iter().copied(), own.time)?;
    let none = CameraObservations::default();
    for c in 0..own.cameras.len().max(shared.len()) {
        let (mine, theirs) = (own.cameras.get(c).unwrap_or(&none), shared.get(c).unwrap_or(&none));
        f.add_camera(
            mine.points.iter().copied().chain(routed(theirs.points, routes, c, 0, k)),
            mine.edges.iter().copied().chain(routed(theirs.edges, routes, c, 1, k)),
            mine.keypoints.iter().copied(),
        )?;
    }
    Ok(f)
}

/// The entries of `list` (camera `c`'s unlabelled detections of `kind`)
/// that `routes` gives tool `k`.
fn routed<'a, T: Copy>(list: &'a [[T; 2]], routes: &'a Routes, c: usize, kind: usize, k: usize) -> impl Iterator<Item = [T; 2]> + 'a {
    list.iter().enumerate().filter(move |(i, _)| routes.takes(c, kind, *i, k)).map(|(_, x)| *x)
}

/// What the frames of every tool but `k` say of the camera's shake: the
/// product of their likelihoods (`likelihoods[j]`, each tool's
/// [`Tracker::shake_likelihood`](crate::Tracker::shake_likelihood), read
/// from every tool after its step and before any tool is weighed by
/// another's), Gaussians independent per reading, in information form:
/// `P = sum_j 1 / s_j^2`, `P mu = sum_j mu_j / s_j^2` (an infinite
/// deviation adds nothing). `None` when no other tool says anything (no
/// weighing then).
pub fn shake_of_others<T: Real>(likelihoods: &[Option<CameraNoise<T>>], k: usize) -> Option<CameraNoise<T>> {
    let mut others = likelihoods.iter().enumerate().filter(|(j, _)| *j != k).filter_map(|(_, l)| l.as_ref());
    let first = others.next()?;
    let count = first.count;
    let mut precision = [T::zero(); crate::filter::MAX_READINGS];
    let mut info = [T::zero(); crate::filter::MAX_READINGS];
    for l in core::iter::once(first).chain(others).filter(|l| l.count == count) {
        for ((p, i), (m, s)) in precision.iter_mut().zip(info.iter_mut()).zip(l.means().iter().zip(l.deviations())) {
            let q = T::one() / (*s * *s);
            if q > T::zero() && q.is_finite() {
                *p += q;
                *i += q * *m;
            }
        }
    }
    let mut out = CameraNoise::centred(&[]);
    out.count = count;
    for ((m, s), (p, i)) in out.mean.iter_mut().zip(out.std.iter_mut()).zip(precision.iter().zip(&info)).take(count) {
        (*m, *s) = if *p > T::zero() { (*i / *p, T::one() / p.sqrt()) } else { (T::zero(), T::of(f64::INFINITY)) };
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate() -> Gate<f64> {
        Gate::of(&Config::<f64>::paper_dvrk(crate::Mode::Lumped))
    }

    /// Each detection's tools as a mask (bit t: tool t takes it), points
    /// then edges, from `Routes::takes`.
    fn masks(tools: &[Expected<f64>], points: &[[f64; 2]], edges: &[[f64; 2]]) -> (std::vec::Vec<ToolMask>, std::vec::Vec<ToolMask>) {
        let shared = [CameraObservations { points, edges, keypoints: &[] }];
        let r = Routes::by_estimates(&shared, tools.len(), |_, t| tools.get(t).cloned());
        let of = |kind, n| (0..n).map(|i| (0..tools.len()).filter(|&t| r.takes(0, kind, i, t)).fold(0, |m, t| m | 1 << t)).collect();
        (of(0, points.len()), of(1, edges.len()))
    }

    fn expecting(points: &[[f64; 2]]) -> Expected<f64> {
        let mut e = Expected::nothing(gate());
        for p in points {
            e.points.push(*p).unwrap();
        }
        e
    }

    #[test]
    fn a_detection_goes_to_the_tool_that_explains_it() {
        // Gate radius: sqrt(point_max_cost / point_gamma) = 5 px.
        let tools = [expecting(&[[100.0, 100.0]]), expecting(&[[300.0, 100.0]])];
        let dets = [[103.0, 100.0], [300.0, 96.0], [200.0, 200.0]];
        assert_eq!(masks(&tools, &dets, &[]).0, [0b01, 0b10, 0b11], "explained by tool 0, by tool 1, by neither");
    }

    #[test]
    fn crossing_tools_share_and_a_tool_expecting_nothing_takes_the_rest() {
        let tools = [expecting(&[[100.0, 100.0]]), expecting(&[[102.0, 101.0]]), Expected::nothing(gate())];
        // Both crossing tools explain the first; the lost third gets neither
        // the explained detection nor is it starved of the unexplained one.
        assert_eq!(masks(&tools, &[[101.0, 100.0], [400.0, 10.0]], &[]).0, [0b011, 0b111]);
    }

    #[test]
    fn edges_use_the_papers_cost_with_both_names_of_a_line() {
        let mut e = Expected::nothing(gate());
        e.edges.push(HoughLine { rho: 50.0, phi: 0.02 }).unwrap();
        let other = expecting(&[]);
        let tools = [e, other];
        // (-50, pi - 0.01) names nearly the same line as (50, 0.02): cost
        // 0.1 * 0 + 40 * 0.01 = 0.4 under the gate 6.5; (50, 1.0) is 39 rad-costs away.
        assert_eq!(masks(&tools, &[], &[[-50.0, core::f64::consts::PI - 0.01], [50.0, 1.0]]).1, [0b01, 0b11]);
    }

    #[test]
    fn the_shake_of_the_others_is_the_product_of_their_gaussians() {
        // Tool 0 says N(1, 2^2) of reading 0 and nothing of reading 1, tool
        // 1 N(3, 1^2) and N(-1, 0.5^2), tool 2 nothing yet. For tool 2 the
        // product (the textbook Gaussian product): reading 0 precision 1/4 +
        // 1 = 1.25, mean (1/4 + 3) / 1.25 = 2.6; reading 1 tool 1's alone.
        // Tool 1 hears only tool 0; tool 0 only tool 1; nobody, nothing.
        let inf = f64::INFINITY;
        let mut a = CameraNoise::centred(&[2.0, inf]);
        a.mean[0] = 1.0;
        let mut b = CameraNoise::centred(&[1.0, 0.5]);
        (b.mean[0], b.mean[1]) = (3.0, -1.0);
        let seen = [Some(a), Some(b), None];
        let c = shake_of_others(&seen, 2).unwrap();
        assert!((c.mean[0] - 2.6).abs() < 1e-12 && (c.std[0] - 1.25f64.powf(-0.5)).abs() < 1e-12, "{c:?}");
        assert!((c.mean[1] + 1.0).abs() < 1e-12 && (c.std[1] - 0.5).abs() < 1e-12, "{c:?}");
        let to_1 = shake_of_others(&seen, 1).unwrap();
        assert_eq!((to_1.mean[0], to_1.std[0], to_1.std[1]), (1.0, 2.0, inf));
        assert_eq!(shake_of_others(&seen, 0).unwrap().means(), b.means());
        assert!(shake_of_others(&[Some(a)], 0).is_none() && shake_of_others::<f64>(&[None, None], 0).is_none());
    }
}
