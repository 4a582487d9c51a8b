//! The observation log-likelihood of a block of particle states: the
//! paper's observation models (`observation`) evaluated for [`L`]
//! hypotheses at once.
//!
//! For each lane: the Lumped Error's pose, the camera pose (per lane when
//! the camera arm's readings carry tracked errors or noise), the features
//! in the tool's base frame (per lane when joint errors move them: the
//! frame's joint transforms times each lane's `R_z(e)`), then per camera the
//! projected points, the cylinder's two edges and the keypoints. All of that
//! is lane-wise arithmetic that vectorises; only the greedy association runs
//! lane by lane, on the few pairs under the gate.
//!
//! Edges are compared as the paper's `(rho, phi)` lines; `phi` of a
//! projected line comes from [`FastMath::fast_atan2`](crate::fastmath::FastMath)
//! (libm's `atan2` was 7% of a step).

use super::config::{FeatureCombination, KeypointCombination, MAX_READINGS};
use super::frame::{frame_slot, ArmFrame, ErrorChain, FrameData, Model, SharedFeatures};
use super::lanes::{and, or, splat, Block, Mask, Points, Poses, Rigid, L, SIMD_LANES, V};
use crate::fastmath::LaneMath;
use super::observation::{clipped_gaussian_sum, greedy_gated, greedy_scan, Gated, GATED};
use crate::camera::{HoughLine, Intrinsics, MIN_DEPTH};
use crate::features::{ToolModel, MAX_CYLINDERS, MAX_KEYPOINTS, MAX_POINTS};
use crate::kinematics::{JointKind, Kinematics, Link};
use crate::Real;

/// One block's observation results, per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scores<T> {
    pub log_likelihood: V<T>,
    pub points: [u16; L],
    pub edges: [u16; L],
    pub keypoints: [u16; L],
}

/// What [`run_chain`] hands each frame to. A trait with an
/// `#[inline(always)]` method rather than a closure: a closure called from
/// the chain's three places would stay a function of its own, compiled
/// without the pass's AVX2 (see [`fastest`](super::lanes::fastest)).
pub(super) trait Visit<T> {
    /// Frame `slot` (in the order of [`frame_slot`]) of every lane.
    fn visit(&mut self, slot: usize, frame: &Poses<T>);
}

/// Visits nothing.
impl<T> Visit<T> for () {
    #[inline(always)]
    fn visit(&mut self, _: usize, _: &Poses<T>) {}
}

/// Runs a chain with per-lane errors `errors[j]` on joint `first + j` (the
/// branch reading's error after the serial joints) and hands every frame
/// to `visit` in the order of [`frame_slot`]. Returns the last serial
/// frame.
#[inline(always)]
pub(super) fn run_chain<T: Real, K: Kinematics<T>>(
    chain: &ErrorChain<T>,
    robot: &K,
    errors: &[V<T>],
    visit: &mut impl Visit<T>,
) -> Poses<T> {
    let mut f = Poses::splat(&chain.base);
    visit.visit(0, &f);
    let zero = splat(T::zero());
    for (j, (joint, kind)) in chain.joints.iter().enumerate() {
        let e = errors.get(j).unwrap_or(&zero);
        if chain.own_z {
            // Joint 0's entry already includes the base (`ErrorChain::joints`).
            f = if j == 0 { Poses::splat(joint) } else { f.then(joint) };
            match kind {
                JointKind::Revolute => {
                    let (s, c) = e.sin_cos_small();
                    f.turn_z(&c, &s);
                }
                JointKind::Prismatic => f.slide_z(e),
            }
        } else {
            // Any other kinematics: its own transform at each lane's reading.
            let k = chain.first + j;
            let q = chain.readings.get(k).copied().unwrap_or_else(T::zero);
            let mut p = Poses::splat(joint);
            for l in 0..L {
                p.set_lane(l, &Rigid::of(&robot.joint_transform(k, q + e.at(l))));
            }
            f = f.then_each(&p);
        }
        visit.visit(j + 1, &f);
    }
    let n_joints = chain.joints.len();
    let jaw = errors.get(n_joints).unwrap_or(&zero);
    for (b, (branch, gain)) in chain.branches.iter().enumerate() {
        let mut g = f.then(branch);
        match gain {
            Some(gain) if chain.own_z => {
                let (s, c) = (*jaw * *gain).sin_cos_small();
                g.turn_z(&c, &s);
            }
            _ => {
                let n = chain.first + n_joints;
                let r = chain.readings.get(n..).unwrap_or(&[]);
                let mut p = Poses::splat(branch);
                for l in 0..L {
                    let mut rl = [T::zero(); 2];
                    for (o, x) in rl.iter_mut().zip(r) {
                        *o = *x;
                    }
                    rl[0] += jaw.at(l);
                    p.set_lane(l, &Rigid::of(&robot.branch_transform(b, &rl[..r.len().min(2)])));
                }
                g = f.then_each(&p);
            }
        }
        visit.visit(n_joints + 1 + b, &g);
    }
    f
}

/// Each lane's camera (rig) from tool base when the camera-arm readings
/// carry per-lane offsets (tracked errors, noise): `camera_from_last_link
/// FK_c(q~_c + o)^-1 camera_base_from_base`.
#[inline(always)]
pub(super) fn arm_fk_inverse<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    arm: &ArmFrame<T>,
    b: &Block<T, S>,
) -> Option<Poses<T>> {
    let crate::lumped::Mount::OnArm(a) = &m.scene.mount else { return None };
    let lay = m.layout;
    let count = m.camera_readings().min(MAX_READINGS);
    let mut offsets = [splat(T::zero()); MAX_READINGS];
    let tracked = lay.camera(&b.e);
    let noise = lay.noise(&b.e);
    let zero = splat(T::zero());
    for (j, o) in offsets.iter_mut().enumerate().take(count) {
        *o = *tracked.get(j).unwrap_or(&zero) + *noise.get(j).unwrap_or(&zero);
    }
    Some(run_chain(&arm.chain, &a.arm, &offsets[..count], &mut ()).inverse())
}

/// Features of every lane in the tool's base frame, when joint errors move
/// them (else they are `FrameData::shared`).
pub(super) struct Moved<T> {
    points: [Points<T>; MAX_POINTS],
    cylinders: [(Points<T>, Points<T>); MAX_CYLINDERS],
    keypoints: [Points<T>; MAX_KEYPOINTS],
}

/// The features of a block on their way to the cameras: in the tool's base
/// frame when joint errors move them, and the points and cylinders in the
/// rig's frame (computed once for every camera of the rig).
///
/// 7.5 KiB at f64: a caller that evaluates many blocks keeps one (see
/// [`evaluate_in`]) instead of zeroing and returning a new one per block,
/// which cost 6% of a step in `memset` and `memmove`. Every entry the model
/// has is written on every call (the model does not change between
/// blocks), and the rest are never read.
pub(super) struct Features<T> {
    moved: Moved<T>,
    rig_points: [Points<T>; MAX_POINTS],
    rig_cylinders: [(Points<T>, Points<T>); MAX_CYLINDERS],
    /// One camera's pixels of the points and where they are in front of it.
    pixels: [(V<T>, V<T>, Mask<T>); MAX_POINTS],
}

impl<T: Real> Features<T> {
    pub(super) fn new() -> Self {
        let z = [splat(T::zero()); 3];
        Features {
            moved: Moved { points: [z; MAX_POINTS], cylinders: [(z, z); MAX_CYLINDERS], keypoints: [z; MAX_KEYPOINTS] },
            rig_points: [z; MAX_POINTS],
            rig_cylinders: [(z, z); MAX_CYLINDERS],
            pixels: [(splat(T::zero()), splat(T::zero()), Mask::splat(false)); MAX_POINTS],
        }
    }
}

/// Places each model feature in the frame of its link, as [`run_chain`]
/// passes that frame.
struct Attach<'a, T: Real> {
    model: &'a ToolModel<T>,
    out: &'a mut Moved<T>,
    n_b: usize,
    n: usize,
}

impl<T: Real> Visit<T> for Attach<'_, T> {
    #[inline(always)]
    fn visit(&mut self, slot: usize, f: &Poses<T>) {
        let v = |x: &nalgebra::Vector3<T>| [x.x, x.y, x.z];
        let (n_b, n) = (self.n_b, self.n);
        let on = |link: Link| frame_slot(link, n_b, n) == Some(slot);
        for (o, p) in self.out.points.iter_mut().zip(self.model.points.iter()) {
            if on(p.link) {
                *o = f.apply(&v(&p.position));
            }
        }
        for (o, c) in self.out.cylinders.iter_mut().zip(self.model.cylinders.iter()) {
            if on(c.link) {
                *o = (f.apply(&v(&c.point)), f.rotate(&v(&c.direction)));
            }
        }
        for (o, k) in self.out.keypoints.iter_mut().zip(self.model.keypoints.iter()) {
            if on(k.link) {
                *o = f.apply(&v(&k.position));
            }
        }
    }
}

#[inline(always)]
fn features<T: Real, K: Kinematics<T>, const S: usize>(m: &Model<'_, T, K>, d: &FrameData<T>, b: &Block<T, S>, out: &mut Moved<T>) {
    let Some(chain) = &d.tool_chain else { return };
    let robot = &m.scene.robot;
    let mut attach = Attach { model: &m.scene.model, out, n_b: m.layout.n_b, n: robot.joint_count() };
    run_chain(chain, robot, m.layout.tool(&b.e), &mut attach);
}

/// The model's features in the tool's base frame: the frame's, the same
/// for every lane (`shared`), or each lane's own (`own`, when joint errors
/// move them).
struct Placed<'a, T> {
    shared: Option<&'a SharedFeatures<T>>,
    own: Option<&'a Moved<T>>,
}

impl<T: Real> Placed<'_, T> {
    /// Entry `i` of a list of points (the shared one or the lanes' own, as
    /// this frame has them) in frame `x` (camera from base), every lane.
    #[inline(always)]
    fn placed(&self, x: &Poses<T>, i: usize, shared: impl Fn(&SharedFeatures<T>) -> &[[T; 3]], own: impl Fn(&Moved<T>) -> &[Points<T>]) -> Points<T> {
        // Matches, not `Option::map_or`: that was not inlined into the AVX2
        // pass (5% of a host step's instructions as SSE2 calls).
        match (self.shared, self.own) {
            (Some(s), _) => match shared(s).get(i) {
                Some(p) => x.apply(p),
                None => [splat(T::zero()); 3],
            },
            (_, Some(f)) => match own(f).get(i) {
                Some(p) => x.apply_each(p),
                None => [splat(T::zero()); 3],
            },
            _ => [splat(T::zero()); 3],
        }
    }
    /// Point `i` in frame `x`.
    #[inline(always)]
    fn point(&self, x: &Poses<T>, i: usize) -> Points<T> {
        self.placed(x, i, |s| &s.points, |f| &f.points)
    }
    /// Keypoint `i` in frame `x`.
    #[inline(always)]
    fn keypoint(&self, x: &Poses<T>, i: usize) -> Points<T> {
        self.placed(x, i, |s| &s.keypoints, |f| &f.keypoints)
    }
    /// Cylinder `i`'s axis point and direction in frame `x`.
    #[inline(always)]
    fn cylinder(&self, x: &Poses<T>, i: usize) -> (Points<T>, Points<T>) {
        let z3 = [splat(T::zero()); 3];
        match (self.shared, self.own) {
            (Some(s), _) => match s.cylinders.get(i) {
                Some((p, dir)) => (x.apply(p), x.rotate(dir)),
                None => (z3, z3),
            },
            (_, Some(f)) => match f.cylinders.get(i) {
                Some((p, dir)) => (x.apply_each(p), x.rotate_each(dir)),
                None => (z3, z3),
            },
            _ => (z3, z3),
        }
    }
}

/// Pixels of points given in a camera's frame; `valid` where in front of it.
#[inline(always)]
fn project<T: Real>(k: &Intrinsics<T>, p: &Points<T>) -> (V<T>, V<T>, Mask<T>) {
    let one = splat(T::one());
    let ok = splat(T::of(MIN_DEPTH)).le(p[2]);
    let iz = one / V::select(ok, p[2], one);
    (p[0] * iz * k.fx + k.cx, p[1] * iz * k.fy + k.cy, ok)
}

/// A cylinder's two edges in one camera (see [`Intrinsics::cylinder_edges`],
/// which this computes lane by lane), with `phi` folded into `[0, pi)`.
#[inline(always)]
fn cylinder_edges<T: Real>(k: &Intrinsics<T>, p: &Points<T>, d: &Points<T>, r: T) -> [(V<T>, V<T>, Mask<T>); 2] {
    let (zero, one) = (splat(T::zero()), splat(T::one()));
    let [px, py, pz] = *p;
    let [dx, dy, dz] = *d;
    let along = dx * px + dy * py + dz * pz;
    let (qx, qy, qz) = (px - dx * along, py - dy * along, pz - dz * along);
    let h = (qx * qx + qy * qy + qz * qz).sqrt();
    let front = and(splat(T::of(MIN_DEPTH)).le(pz), splat(r).lt(h));
    let ih = one / V::select(front, h, one);
    let (u1x, u1y, u1z) = (qx * ih, qy * ih, qz * ih);
    // u2 = d x u1.
    let (u2x, u2y, u2z) = (dy * u1z - dz * u1y, dz * u1x - dx * u1z, dx * u1y - dy * u1x);
    let c = ih * r;
    let s = (one - c * c).max(zero).sqrt();
    // The two edges written out, not `array::from_fn`: that was not inlined
    // into the AVX2 pass and ran as baseline SSE2 code of its own (11% of a
    // host step's instructions).
    let u1 = [u1x, u1y, u1z];
    let u2 = [u2x, u2y, u2z];
    [edge_line(k, front, &u1, &u2, c, s), edge_line(k, front, &u1, &u2, c, -s)]
}

/// The image line `(rho, phi, valid)` of the edge whose plane through the
/// camera has normal `n = u1 c + u2 s` ([`cylinder_edges`]).
#[inline(always)]
fn edge_line<T: Real>(k: &Intrinsics<T>, front: Mask<T>, u1: &Points<T>, u2: &Points<T>, c: V<T>, s: V<T>) -> (V<T>, V<T>, Mask<T>) {
    let (zero, one, pi) = (splat(T::zero()), splat(T::one()), splat(T::pi()));
    let (nx, ny, nz) = (u1[0] * c + u2[0] * s, u1[1] * c + u2[1] * s, u1[2] * c + u2[2] * s);
    // n_x (u - cx)/fx + n_y (v - cy)/fy + n_z = 0  =>  a u + b v = rhs.
    let a = nx / k.fx;
    let b = ny / k.fy;
    let rhs = a * k.cx + b * k.cy - nz;
    let norm = (a * a + b * b).sqrt();
    let ok = and(front, ((a.abs() + b.abs() + rhs.abs()) * splat(T::EPSILON)).lt(norm));
    let rho = rhs / V::select(ok, norm, one);
    let phi = b.atan2(a);
    // (rho, phi) and (-rho, phi + pi) name one line: fold phi into [0, pi).
    let below = phi.lt(zero);
    let above = pi.le(phi);
    let phi = V::select(below, phi + pi, V::select(above, phi - pi, phi));
    let flip = or(below, above);
    let rho = V::select(flip, -rho, rho);
    let bad = or(phi.lt(zero), pi.le(phi));
    (rho, V::select(bad, zero, phi), ok)
}

/// Rig from tool base, times each lane's Lumped Error
/// (eq:final_estimation_equation), the camera pose per lane when the
/// camera arm's readings carry per-particle errors or noise.
#[inline(always)]
fn rig_from_lumped<T: Real, K: Kinematics<T>, const S: usize>(m: &Model<'_, T, K>, d: &FrameData<T>, b: &Block<T, S>) -> Poses<T> {
    let lumped = Poses::from_quaternions(&b.q, &b.t);
    let per_lane = d.arm.as_ref().and_then(|arm| Some((arm, arm_fk_inverse(m, arm, b)?)));
    match per_lane {
        Some((arm, inv)) => inv.after(&arm.camera_from_last_link).then(&arm.camera_base_from_base).then_each(&lumped),
        None => lumped.after(&d.camera_from_base),
    }
}

/// Whether the point association first bounds each model point's pixels
/// over a block's lanes and skips the detections outside (by the gate's
/// radius). Where the lanes are SIMD registers (x86, Arm64) the bounds and
/// their scalar tests cost more than the vector costs they skip (4-6% of a
/// host step's instructions); where each lane operation is its own scalar
/// instruction (the Cortex-M build) they save more than they cost. The
/// boxes are padded so that a skipped pair is one no lane has under the
/// gate, rounding included: the same pairs and bits either way.
const PIXEL_BOXES: bool = !SIMD_LANES;

/// Which list a pixel of [`pixels_in`] belongs to.
#[cfg(feature = "guide")]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PixelOf {
    /// Model point `i`.
    Point(usize),
    /// The camera's keypoint detection `i` (its model keypoint's image).
    Keypoint(usize),
}

/// The block's images of the model points and of the detected keypoints'
/// model points, per camera, handed to `out(camera, which, u, v, in_front)`:
/// what [`evaluate_in`] compares with the detections, for a caller that
/// needs the pixels themselves (the guided walk's pilot, `guide`).
#[cfg(feature = "guide")]
pub(super) fn pixels_in<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    d: &FrameData<T>,
    b: &Block<T, S>,
    scratch: &mut Features<T>,
    mut out: impl FnMut(usize, PixelOf, V<T>, V<T>, Mask<T>),
) {
    let rig_from_lumped = rig_from_lumped(m, d, b);
    let own = if d.shared.is_none() {
        features(m, d, b, &mut scratch.moved);
        Some(&scratch.moved)
    } else {
        None
    };
    let placed = Placed { shared: d.shared.as_ref(), own };
    let n_points = m.scene.model.points.len().min(MAX_POINTS);
    let lists = d.points.iter().zip(&d.keypoints).zip(&d.cameras);
    for (j, (cam, ((points, keypoints), camera_from_rig))) in m.scene.rig.cameras().iter().zip(lists).enumerate() {
        let x = *camera_from_rig;
        let k = &cam.intrinsics;
        if !points.is_empty() {
            for i in 0..n_points {
                let (u, v, ok) = project(k, &x.point(&placed.point(&rig_from_lumped, i)));
                out(j, PixelOf::Point(i), u, v, ok);
            }
        }
        for (n, &(i, _, _)) in keypoints.iter().enumerate() {
            let (u, v, ok) = project(k, &x.point(&placed.keypoint(&rig_from_lumped, i as usize)));
            out(j, PixelOf::Keypoint(n), u, v, ok);
        }
    }
}

/// The block's log-likelihoods for a prepared frame.
#[inline(always)]
pub(super) fn evaluate<T: Real, K: Kinematics<T>, const S: usize>(m: &Model<'_, T, K>, d: &FrameData<T>, b: &Block<T, S>) -> Scores<T> {
    evaluate_in(m, d, b, &mut Features::new(), false)
}

/// [`evaluate`] with the caller's scratch space for the moved features.
/// `kept`: the block's tool joint errors are those of the last call with
/// this scratch space, whose features placed by them are reused (the
/// camera-noise fit varies only the noise: on the device its 256
/// evaluations a frame placed the same features each time).
#[cfg_attr(simd_lanes, inline(always))]
#[cfg_attr(not(simd_lanes), inline(never))]
pub(super) fn evaluate_in<T: Real, K: Kinematics<T>, const S: usize>(
    m: &Model<'_, T, K>,
    d: &FrameData<T>,
    b: &Block<T, S>,
    scratch: &mut Features<T>,
    kept: bool,
) -> Scores<T> {
    let c = m.config;
    let model = &m.scene.model;
    let rig_from_lumped = rig_from_lumped(m, d, b);
    let Features { moved, rig_points, rig_cylinders, pixels } = scratch;
    let own = if d.shared.is_none() {
        if !kept {
            features(m, d, b, moved);
        }
        Some(&*moved)
    } else {
        None
    };
    let placed = Placed { shared: d.shared.as_ref(), own };
    // The points and cylinders in the rig's frame, once for all cameras
    // (each camera then shifts or turns them by a constant transform: for
    // a stereo pair, the rig's own camera leaves them and the other one
    // shifts them).
    let cameras = m.scene.rig.cameras().len().min(d.points.len());
    let (n_points, n_cylinders) = (model.points.len().min(MAX_POINTS), model.cylinders.len().min(MAX_CYLINDERS));
    if d.points.iter().take(cameras).any(|p| !p.is_empty()) {
        for (i, o) in rig_points.iter_mut().enumerate().take(n_points) {
            *o = placed.point(&rig_from_lumped, i);
        }
    }
    if d.edges.iter().take(cameras).any(|e| !e.is_empty()) {
        for (i, o) in rig_cylinders.iter_mut().enumerate().take(n_cylinders) {
            *o = placed.cylinder(&rig_from_lumped, i);
        }
    }
    let mut s = Scores { log_likelihood: splat(T::zero()), points: [0; L], edges: [0; L], keypoints: [0; L] };
    let lists = d.points.iter().zip(&d.edges).zip(&d.keypoints).zip(&d.cameras);
    for (cam, (((points, edges), keypoints), camera_from_rig)) in m.scene.rig.cameras().iter().zip(lists) {
        let use_points = !points.is_empty() && n_points > 0;
        let use_edges = !edges.is_empty() && n_cylinders > 0;
        if !(use_points || use_edges || !keypoints.is_empty()) {
            continue;
        }
        let x = *camera_from_rig;
        let k = &cam.intrinsics;
        if use_points {
            // Into the pass's scratch space (a list made per call, zeroed
            // or pushed onto, cost 3% of a step's instructions).
            for (o, p) in pixels.iter_mut().zip(rig_points.iter()).take(n_points) {
                *o = project(k, &x.point(p));
            }
            let proj = pixels.get(..n_points).unwrap_or(&[]);
            let gamma = c.point_gamma;
            let cost = |det: &[T; 2], (u, v, ok): &(V<T>, V<T>, Mask<T>)| {
                let (du, dv) = (splat(det[0]) - *u, splat(det[1]) - *v);
                ((du * du + dv * dv) * gamma, *ok)
            };
            // Without SIMD, each model point's pixels over the block's lanes,
            // widened by the gate's radius: a detection outside cannot pair
            // with it, and its cost is skipped (see [`PIXEL_BOXES`]).
            let mut boxes: heapless::Vec<[T; 4], MAX_POINTS> = heapless::Vec::new();
            if PIXEL_BOXES {
                // Padded beyond the radius by far more than the rounding of
                // a cost or a box edge (0.01 px, and a millionth of the
                // coordinate: f32 rounds at 1.2e-7 of it), so no pair under
                // the gate is ever skipped: the firmware pairs and weighs
                // exactly as its host twin, which has no boxes.
                let pad = |x: T| d.point_reach + x.abs() * T::of(1e-6);
                for (u, v, ok) in proj.iter() {
                    let far = splat(T::of(1e30));
                    let (lo_u, hi_u) = (V::select(*ok, *u, far), V::select(*ok, *u, -far));
                    let (lo_v, hi_v) = (V::select(*ok, *v, far), V::select(*ok, *v, -far));
                    let fold = |x: V<T>, f: fn(T, T) -> T| x.0.iter().skip(1).fold(x.0[0], |a, b| f(a, *b));
                    let min = |a: T, b: T| if b < a { b } else { a };
                    let max = |a: T, b: T| if b > a { b } else { a };
                    // At most MAX_POINTS entries, as `proj`.
                    let (lo_u, hi_u, lo_v, hi_v) = (fold(lo_u, min), fold(hi_u, max), fold(lo_v, min), fold(hi_v, max));
                    let _ = boxes.push([lo_u - pad(lo_u), hi_u + pad(hi_u), lo_v - pad(lo_v), hi_v + pad(hi_v)]);
                }
            }
            let reach = |det: &[T; 2], i: usize| {
                !PIXEL_BOXES || boxes.get(i).is_some_and(|b| det[0] >= b[0] && det[0] <= b[1] && det[1] >= b[2] && det[1] <= b[3])
            };
            let rule = Rule { gate: c.point_max_cost, combination: c.feature_combination };
            associate::<_, _, _, MAX_POINTS>(points, proj, rule, cost, reach, &mut s.log_likelihood, &mut s.points);
        }
        if use_edges {
            let n = n_cylinders;
            let zero = (splat(T::zero()), splat(T::zero()), Mask::splat(false));
            let mut proj = [zero; 2 * MAX_CYLINDERS];
            for ((pair, cyl), (p0, dir)) in proj.chunks_exact_mut(2).zip(model.cylinders.iter()).zip(rig_cylinders.iter()).take(n) {
                let e = cylinder_edges(k, &x.point(p0), &x.direction(dir), cyl.radius);
                pair[0] = e[0];
                pair[1] = e[1];
            }
            let (gr, gp) = (c.edge_gamma_rho, c.edge_gamma_phi);
            let pi = splat(T::pi());
            let cost = |det: &HoughLine<T>, (rho, phi, ok): &(V<T>, V<T>, Mask<T>)| {
                // observation::edge_cost, every lane.
                let dphi = (splat(det.phi) - *phi).abs();
                let same = (splat(det.rho) - *rho).abs() * gr + dphi * gp;
                let flipped = (splat(det.rho) + *rho).abs() * gr + (pi - dphi) * gp;
                (flipped.min(same), *ok)
            };
            let rule = Rule { gate: c.edge_max_cost, combination: c.feature_combination };
            associate::<_, _, _, { 2 * MAX_CYLINDERS }>(edges, &proj[..2 * n], rule, cost, |_, _| true, &mut s.log_likelihood, &mut s.edges);
        }
        if !keypoints.is_empty() {
            // Each keypoint's squared pixel residual per lane, and where its
            // model point has an image.
            let mut residuals: heapless::Vec<(V<T>, Mask<T>), { crate::filter::MAX_DETECTIONS }> = heapless::Vec::new();
            for &(i, uv, _) in keypoints.iter() {
                let (u, v, ok) = project(k, &x.point(&placed.keypoint(&rig_from_lumped, i as usize)));
                let (du, dv) = (splat(uv[0]) - u, splat(uv[1]) - v);
                // At most MAX_DETECTIONS, as `keypoints`.
                let _ = residuals.push((du * du + dv * dv, ok));
                for (l, n) in s.keypoints.iter_mut().enumerate() {
                    *n += u16::from(ok.get(l));
                }
            }
            if c.keypoint_combination == KeypointCombination::Detector {
                detector_keypoints(k, c.keypoint_std, keypoints, &residuals, &mut s.log_likelihood);
            } else {
                let (gamma, clip) = (c.keypoint_gamma, splat(c.keypoint_max_cost));
                let mut costs = [clip; crate::filter::MAX_DETECTIONS];
                let mut cmin = clip;
                for (kc, ((r2, ok), _)) in costs.iter_mut().zip(residuals.iter().zip(keypoints.iter())) {
                    let cl = r2.sqrt() * gamma;
                    *kc = V::select(and(*ok, cl.lt(clip)), cl, clip);
                    cmin = cmin.min(*kc);
                }
                // eq:pf_observation_model_markers_DNN (Sum) or its product (see
                // `observation::keypoints`), relative to the smallest cost.
                let weighted = costs.iter().zip(keypoints.iter());
                if c.keypoint_combination == KeypointCombination::Product {
                    for (kc, kp) in weighted {
                        s.log_likelihood -= *kc * kp.2;
                    }
                } else {
                    let mut sum = splat(T::zero());
                    for (kc, kp) in weighted {
                        sum += (cmin - *kc).exp() * kp.2;
                    }
                    s.log_likelihood += sum.ln() - cmin;
                }
            }
        }
    }
    // Cannot happen with finite inputs; never let it poison the weights.
    s.log_likelihood = V::select(s.log_likelihood.finite(), s.log_likelihood, splat(-T::of(1e30)));
    s
}

/// Labelled keypoints as a learned detector reports them
/// ([`KeypointCombination::Detector`]): detection k is right with
/// probability `c_k` (its confidence), and then off by Gaussian noise whose
/// standard deviation grows as the confidence falls, `sigma_k = s / c_k`;
/// otherwise it is anywhere in the image. Per keypoint
/// `ln( c_k / (2 pi sigma_k^2) exp(-r^2 / (2 sigma_k^2)) + (1 - c_k) / A )`,
/// summed over keypoints (independent detections), evaluated as a
/// log-sum-exp so that nothing underflows. A keypoint whose model point has
/// no image must be a wrong detection. `residuals[k]` is detection k's
/// squared pixel residual per lane and where its model point has an image.
#[inline(always)]
fn detector_keypoints<T: Real>(
    k: &Intrinsics<T>,
    std: T,
    keypoints: &[(u8, [T; 2], T)],
    residuals: &[(V<T>, Mask<T>)],
    log_likelihood: &mut V<T>,
) {
    for (&(_, _, conf), &(r2, ok)) in keypoints.iter().zip(residuals) {
        let t = DetectorTerms::of(k, std, conf);
        let wrong = splat(t.wrong);
        let a = splat(t.right) - r2 * (t.inv_var * T::of(0.5));
        let a = V::select(ok, a, wrong);
        let (hi, lo) = (a.max(wrong), a.min(wrong));
        *log_likelihood += hi + ((lo - hi).exp() + splat(T::one())).ln();
    }
}

/// One detection's terms of the detector model ([`detector_keypoints`]):
/// `ln p = right - r^2 inv_var / 2` if it is right, `wrong` if not.
#[derive(Debug, Clone, Copy)]
pub(super) struct DetectorTerms<T> {
    /// `1 / sigma^2`, `sigma = std / c`.
    pub inv_var: T,
    /// `ln(c / (2 pi sigma^2))`.
    pub right: T,
    /// `ln((1 - c) / A)`, `A` the image's area.
    pub wrong: T,
}

impl<T: Real> DetectorTerms<T> {
    /// The terms for confidence `conf` at pixel deviation `std` in a camera
    /// of intrinsics `k`.
    #[inline(always)]
    pub(super) fn of(k: &Intrinsics<T>, std: T, conf: T) -> Self {
        // Confidences of exactly 0 or 1 would make one branch -inf.
        let c = conf.max(T::of(1e-3)).min(T::of(1.0 - 1e-3));
        let sigma = std / c;
        let inv_var = T::one() / (sigma * sigma);
        let right = (c * inv_var / T::of(2.0 * core::f64::consts::PI)).ln();
        let wrong = ((T::one() - c) / (k.width * k.height)).ln();
        Self { inv_var, right, wrong }
    }
}

/// How [`associate`] gates pairs and combines them.
#[derive(Clone, Copy)]
struct Rule<T> {
    /// The association gate C_max.
    gate: T,
    combination: FeatureCombination,
}

/// Most pairs one association can make (detections and model features are
/// matched one to one; model features are at most this many).
const MAX_PAIRS: usize = if MAX_POINTS > 2 * MAX_CYLINDERS { MAX_POINTS } else { 2 * MAX_CYLINDERS };

/// Greedy association and the clipped Gaussian sum (`observation`) for
/// every lane: `cost(detection, projection)` gives the pair's cost per lane
/// and where the model feature has an image.
///
/// The gate (a few pixels) is far narrower than the spacing of the
/// features, so a lane usually has no conflict: no detection and no model
/// feature in more than one pair under the gate. Greedy association then
/// takes every gated pair, and the association and the sum run on all lanes
/// at once. A lane with a conflict is redone exactly, on its own, by the
/// greedy rule. `reach(detection, i)` may rule out pairs that no lane can
/// have under the gate, before their costs are computed. `M`: most model
/// features of the kind (the per-feature counts are cleared for each call:
/// sized for the points, 256 bytes at f32, they were the edges' largest
/// clear on the device).
#[inline(always)]
fn associate<T: Real, D, P, const M: usize>(
    detections: &[D],
    projected: &[P],
    rule: Rule<T>,
    cost: impl Fn(&D, &P) -> (V<T>, Mask<T>),
    reach: impl Fn(&D, usize) -> bool,
    log_likelihood: &mut V<T>,
    counts: &mut [u16; L],
) {
    let (zero, one) = (splat(T::zero()), splat(T::one()));
    let (gate, product) = (rule.gate, rule.combination == FeatureCombination::Product);
    let gate_v = splat(gate);
    // Pairs under the gate in any lane: cost, hit (1 or 0 per lane), indexes.
    let mut hits: heapless::Vec<(V<T>, V<T>, u8, u8), GATED> = heapless::Vec::new();
    let mut overflow = false;
    // Pairs per model feature, per lane (for the conflict test), in a
    // plain array: 16 vector stores, where pushing each entry onto a
    // `heapless::Vec` (with its length and capacity checks) was about 2% of
    // a step's instructions.
    let mut per_model = [zero; M];
    // Most pairs of one detection or one model feature, per lane: a lane
    // with more than one has a conflict.
    let mut most = zero;
    for (k, det) in detections.iter().enumerate().take(crate::filter::MAX_DETECTIONS) {
        // This detection's pairs, per lane, kept in a register.
        let mut dn = zero;
        for ((i, p), mn) in projected.iter().enumerate().zip(per_model.iter_mut()) {
            if !reach(det, i) {
                continue;
            }
            let (c, ok) = cost(det, p);
            let hit = and(ok, c.le(gate_v));
            if hit.any() {
                let h = hit.0;
                dn += h;
                *mn += h;
                overflow |= hits.push((c, h, k as u8, i as u8)).is_err();
            }
        }
        most = most.max(dn);
    }
    if overflow {
        most = most.max(splat(T::of(2.0)));
    }
    for x in per_model.iter().take(projected.len()) {
        most = most.max(*x);
    }
    let conflict = one.lt(most);
    // No conflict: every gated pair is associated.
    let mut matched = zero;
    for (_, h, _, _) in hits.iter() {
        matched += *h;
    }
    let mut ll = if product {
        // Independent detections: each associated pair credits its margin
        // under the gate (`-sum_k min(C_k, C_max)` up to a constant).
        let mut credit = zero;
        for (c, h, _, _) in hits.iter() {
            credit += V::select(zero.lt(*h), gate_v - *c, zero);
        }
        credit
    } else {
        let mut cmin = gate_v;
        for (c, h, _, _) in hits.iter() {
            cmin = V::select(zero.lt(*h), c.min(cmin), cmin);
        }
        let mut sum = zero;
        for (c, h, _, _) in hits.iter() {
            sum += V::select(zero.lt(*h), (cmin - *c).exp(), zero);
        }
        // ln( (n - |A|) e^{-C_max} + sum_A e^{-C} ), relative to the smallest cost.
        let n_model = T::of(projected.len() as f64);
        (sum + (splat(n_model) - matched).max(zero) * (cmin - gate_v).exp()).ln() - cmin
    };
    // Lanes with a conflict: by the greedy rule, with SIMD lanes all of them
    // at once where they are several (a far camera puts the jaw's two
    // markers inside each other's gate in most lanes: the lane-by-lane
    // greedy was a sixth of the fast-wrist sample's instructions), else
    // lane by lane (on the device, where lanes are scalar, always: the
    // all-lane rounds cost it more than they save).
    let all_at_once = SIMD_LANES && product && !overflow && (0..L).filter(|&l| conflict.get(l)).count() > 1;
    if all_at_once {
        let (credit, n) = greedy_credit(&mut hits, gate_v);
        ll = V::select(conflict, credit, ll);
        matched = V::select(conflict, n, matched);
    }
    for l in 0..L {
        if conflict.get(l) && !all_at_once {
            let (c, n) = greedy_lane(detections, projected, &hits, overflow, gate, &cost, l);
            let c = &c[..n.min(MAX_PAIRS)];
            ll.0[l] =
                if product { c.iter().fold(T::zero(), |s, &x| s + (gate - x)) } else { clipped_gaussian_sum(projected.len(), c, gate) };
            matched.0[l] = T::of(n as f64);
        }
    }
    *log_likelihood += ll;
    for (o, m) in counts.iter_mut().zip(matched.0) {
        *o = o.saturating_add(m.to_u16());
    }
}

/// The greedy association of every lane at once, from the pairs under the
/// gate (`hits`: cost, 1 or 0 per lane, detection, model feature), for
/// independent detections: each round, every lane takes its cheapest pair
/// whose detection and model feature are both still free (the first of
/// equal costs, as [`greedy_gated`]'s stable sort does) and credits `gate -
/// cost`, in the order [`greedy_lane`] takes them: the same pairs and the
/// same sums, bit for bit. Returns the credit and the pair count per lane;
/// clears the hits' lanes as it goes.
#[inline(always)]
fn greedy_credit<T: Real>(hits: &mut [(V<T>, V<T>, u8, u8)], gate: V<T>) -> (V<T>, V<T>) {
    let (zero, one, half) = (splat(T::zero()), splat(T::one()), splat(T::of(0.5)));
    let none = gate + one;
    let (mut credit, mut count) = (zero, zero);
    for _ in 0..hits.len() {
        let (mut best, mut bk, mut bi) = (none, splat(-T::one()), splat(-T::one()));
        for (c, h, k, i) in hits.iter() {
            let take = and(zero.lt(*h), c.lt(best));
            best = V::select(take, *c, best);
            bk = V::select(take, splat(T::of(f64::from(*k))), bk);
            bi = V::select(take, splat(T::of(f64::from(*i))), bi);
        }
        let found = best.lt(none);
        if !found.any() {
            break;
        }
        credit += V::select(found, gate - best, zero);
        count += V::select(found, one, zero);
        // The taken pairs' detections and model features are no longer free.
        for (_, h, k, i) in hits.iter_mut() {
            let same_k = (splat(T::of(f64::from(*k))) - bk).abs().lt(half);
            let same_i = (splat(T::of(f64::from(*i))) - bi).abs().lt(half);
            *h = V::select(or(same_k, same_i), zero, *h);
        }
    }
    (credit, count)
}

/// The greedy association of one lane: its associated costs and their count.
#[inline(never)]
fn greedy_lane<T: Real, D, P>(
    detections: &[D],
    projected: &[P],
    hits: &[(V<T>, V<T>, u8, u8)],
    overflow: bool,
    gate: T,
    cost: &impl Fn(&D, &P) -> (V<T>, Mask<T>),
    l: usize,
) -> ([T; MAX_PAIRS], usize) {
    let mut costs = [T::zero(); MAX_PAIRS];
    let mut n = 0;
    let mut take = |c: T| {
        if let Some(slot) = costs.get_mut(n) {
            *slot = c;
            n += 1;
        }
    };
    if overflow {
        let over = gate + gate + T::one();
        let full = |k: usize, i: usize| match (detections.get(k), projected.get(i)) {
            (Some(det), Some(p)) => match cost(det, p) {
                (c, ok) if ok.get(l) => c.at(l),
                _ => over,
            },
            _ => over,
        };
        greedy_scan(detections.len(), projected.len(), full, gate, &mut take);
    } else {
        let mut gated: Gated<T> = heapless::Vec::new();
        for (c, h, k, i) in hits {
            if h.at(l) > T::zero() {
                let _ = gated.push((c.at(l), *k, *i));
            }
        }
        greedy_gated(&mut gated, &mut take);
    }
    (costs, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The greedy rule for one lane, written out plainly: round by round the
    /// cheapest pair (the first listed among equal costs) whose detection
    /// and model feature are both free; the credits summed in that order.
    fn greedy_reference(pairs: &[(f64, u8, u8)], gate: f64) -> (f64, usize) {
        let (mut det, mut model, mut credit, mut n) = ([false; 64], [false; 64], 0.0, 0);
        loop {
            let mut best: Option<(f64, u8, u8)> = None;
            for &(c, k, i) in pairs {
                if !det[k as usize] && !model[i as usize] && best.is_none_or(|b| c < b.0) {
                    best = Some((c, k, i));
                }
            }
            let Some((c, k, i)) = best else { return (credit, n) };
            det[k as usize] = true;
            model[i as usize] = true;
            credit += gate - c;
            n += 1;
        }
    }

    #[test]
    fn greedy_of_all_lanes_at_once_is_each_lanes_greedy() {
        let gate = 3.75;
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = |m: u64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state % m
        };
        let mut conflicts = 0;
        for _ in 0..2000 {
            // A few detections and model features crowded together; costs
            // from a coarse grid so that equal costs are common.
            let (dets, feats) = (1 + next(4) as u8, 1 + next(4) as u8);
            let mut hits = Vec::new();
            for k in 0..dets {
                for i in 0..feats {
                    let mut c = [0.0; L];
                    let mut h = [0.0; L];
                    for l in 0..L {
                        c[l] = next(9) as f64 * 0.5;
                        h[l] = if c[l] <= gate && next(4) != 0 { 1.0 } else { 0.0 };
                    }
                    if h.iter().any(|&x| x > 0.0) {
                        hits.push((V(c), V(h), k, i));
                    }
                }
            }
            let mut lanes = hits.clone();
            let (credit, count) = greedy_credit(&mut lanes, splat(gate));
            for l in 0..L {
                let pairs: Vec<_> = hits.iter().filter(|p| p.1.at(l) > 0.0).map(|p| (p.0.at(l), p.2, p.3)).collect();
                let (want, n) = greedy_reference(&pairs, gate);
                conflicts += usize::from(n < pairs.len());
                assert_eq!(credit.at(l).to_bits(), want.to_bits(), "lane {l} of {hits:?}");
                assert_eq!(count.at(l), n as f64, "lane {l} of {hits:?}");
            }
        }
        // The draws must have made the rule choose (pairs left out).
        assert!(conflicts > 1000, "only {conflicts} lanes with a conflict");
    }
}
