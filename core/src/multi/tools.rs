//! The several-tools frame in one place: route the unlabelled detections,
//! step every tool, and (camera on an arm, by choice) share the shake.
//!
//! [`step_tools`] and [`share_shake`] run the frame over any tool filters
//! ([`ToolFilter`]: a tracker with its random source, wherever it lives:
//! the [`Tools`] value below, the C ABI's handles, Python's objects, the
//! replay's runs) and any frame source ([`ToolFrames`]), so the rule of
//! the module's text is written once. [`Tools`] holds up to `M` tools in
//! fixed memory (no allocation: three instruments of a dVRK under its
//! endoscope fit a `Tools<.., 3>`), `HeapTools` (feature `alloc`) any
//! number.

use super::{shake_of_others, tool_frame, Expected, Routes, ToolMask, MAX_ROUTED_TOOLS};
use crate::filter::{CameraNoise, CameraObservations, Diagnostics, Frame, OwnedFrame, Particles, StepError, TrackerIn};
use crate::kinematics::Kinematics;
use crate::Real;
use rand_core::Rng;

/// What the tools' filters share in a several-tools frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Together {
    /// The unlabelled detections routed by the tools' estimates; else every
    /// one goes to every tool (to the others' filters, false detections).
    pub route: bool,
    /// With the camera on an arm, each tool weighed after the steps by what
    /// the other tools saw of the camera's shake ([`share_shake`]); else
    /// each tool tracks the shake from its own image alone.
    pub share_noise: bool,
}

impl Together {
    /// Routed, the shake each tool's own (the default everywhere).
    pub const ROUTED: Self = Together { route: true, share_noise: false };
    /// Routed, and the camera's shake shared.
    pub const SHARED: Self = Together { route: true, share_noise: true };
    /// Each tool tracked as if alone (the baseline of the evaluation).
    pub const ALONE: Self = Together { route: false, share_noise: false };
}

impl Default for Together {
    fn default() -> Self {
        Self::ROUTED
    }
}

/// One tool's filter as a several-tools frame drives it: a tracker and the
/// random source its steps draw from.
pub trait ToolFilter {
    /// Its precision.
    type Scalar: Real;
    /// Cameras in its rig (every tool of a frame must have as many).
    fn cameras(&self) -> usize;
    /// What it expects in `camera` for these readings
    /// ([`TrackerIn::expected`]); `None` when it is not tracking.
    fn expected(&self, camera: usize, joints: &[Self::Scalar], camera_joints: &[Self::Scalar]) -> Option<Expected<Self::Scalar>>;
    /// [`Tracker::step`](crate::Tracker::step).
    fn step(&mut self, frame: &Frame<'_, Self::Scalar>) -> Result<Diagnostics<Self::Scalar>, StepError>;
    /// [`Tracker::shake_likelihood`](crate::Tracker::shake_likelihood).
    fn shake_likelihood(&self) -> Option<CameraNoise<Self::Scalar>>;
    /// [`Tracker::weigh_by_noise`](crate::Tracker::weigh_by_noise).
    fn weigh_by_noise(&mut self, likelihood: &CameraNoise<Self::Scalar>) -> Result<Self::Scalar, StepError>;
}

/// The tools' own parts of a frame (each tool's readings, time and
/// labelled detections), wherever they are kept: a slice of [`Frame`]s or
/// [`OwnedFrame`]s, or a caller's (the C ABI reads its callers' structs
/// one tool at a time, so its stack holds one frame, not one per tool).
pub trait ToolFrames<T> {
    /// Why a tool's own frame cannot be read (that tool's outcome; the
    /// others still step).
    type Error: From<StepError>;
    /// Frames given (one per tool).
    fn count(&self) -> usize;
    /// `f(joints, camera_joints)` of tool `k`, for the routing; `None` if
    /// they cannot be read (the tool then explains nothing).
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[T], &[T]) -> R) -> Option<R>;
    /// `f(frame)` on tool `k`'s own frame.
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&Frame<'_, T>) -> R) -> Result<R, Self::Error>;
}

impl<T> ToolFrames<T> for [Frame<'_, T>] {
    type Error = StepError;
    fn count(&self) -> usize {
        self.len()
    }
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[T], &[T]) -> R) -> Option<R> {
        self.get(k).map(|x| f(x.joints, x.camera_joints))
    }
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&Frame<'_, T>) -> R) -> Result<R, StepError> {
        // (`step_tools` checked the count: every k has a frame.)
        self.get(k).map(f).ok_or(StepError::WrongReadingCount)
    }
}

impl<T: Copy> ToolFrames<T> for [OwnedFrame<T>] {
    type Error = StepError;
    fn count(&self) -> usize {
        self.len()
    }
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[T], &[T]) -> R) -> Option<R> {
        self.get(k).map(|x| f(&x.joints, &x.camera_joints))
    }
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&Frame<'_, T>) -> R) -> Result<R, StepError> {
        self.get(k).map(|x| x.with(f)).ok_or(StepError::WrongReadingCount)
    }
}

impl<T, const M: usize> ToolFrames<T> for [Frame<'_, T>; M] {
    type Error = StepError;
    fn count(&self) -> usize {
        M
    }
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[T], &[T]) -> R) -> Option<R> {
        self[..].readings(k, f)
    }
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&Frame<'_, T>) -> R) -> Result<R, StepError> {
        self[..].with_own(k, f)
    }
}

#[cfg(feature = "alloc")]
impl<T> ToolFrames<T> for alloc::vec::Vec<Frame<'_, T>> {
    type Error = StepError;
    fn count(&self) -> usize {
        self.len()
    }
    fn readings<R>(&self, k: usize, f: impl FnOnce(&[T], &[T]) -> R) -> Option<R> {
        self[..].readings(k, f)
    }
    fn with_own<R>(&self, k: usize, f: impl FnOnce(&Frame<'_, T>) -> R) -> Result<R, StepError> {
        self[..].with_own(k, f)
    }
}

/// Why a several-tools call stepped no tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToolsError {
    /// No tools, or frames for a different number of tools than given.
    Count {
        /// Tools given.
        tools: usize,
        /// Frames given.
        frames: usize,
    },
    /// A tool's rig has another camera count than the first tool's: the
    /// tools must be seen by the same cameras. Nothing was stepped.
    Cameras {
        /// The tool.
        tool: usize,
        /// Its cameras.
        cameras: usize,
        /// The first tool's.
        first: usize,
    },
}

impl core::fmt::Display for ToolsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ToolsError::Count { tools, frames } => write!(f, "{tools} tools and {frames} frames: give one frame per tool, at least one tool"),
            ToolsError::Cameras { tool, cameras, first } => write!(f, "tool {tool}: {cameras} cameras, tool 0 has {first}"),
        }
    }
}

/// Steps every tool of `tools` on one frame: tool k's own part from
/// `frames`, and the unlabelled detections (`unlabelled`, per camera:
/// points and edges; keypoints are labelled by their ids and not read
/// there) routed by the tools' estimates first when `route` (the rule of
/// the module's text; else every one to every tool). `outcome(k, result)`
/// gets each tool's result in order: its diagnostics, or why its frame was
/// refused (that tool is left as it was, the others step). Returns the
/// tools that stepped (bit k: tool k, see [`in_mask`]), what
/// [`share_shake`] takes; an `Err` is a call that stepped no tool: counts
/// that do not match, rigs that differ.
pub fn step_tools<F: ToolFilter, Fr: ToolFrames<F::Scalar> + ?Sized>(
    tools: &mut [F],
    frames: &Fr,
    unlabelled: &[CameraObservations<'_, F::Scalar>],
    route: bool,
    mut outcome: impl FnMut(usize, Result<Diagnostics<F::Scalar>, Fr::Error>),
) -> Result<ToolMask, ToolsError> {
    if tools.is_empty() || frames.count() != tools.len() {
        return Err(ToolsError::Count { tools: tools.len(), frames: frames.count() });
    }
    let first = tools[0].cameras();
    if let Some((tool, t)) = tools.iter().enumerate().find(|(_, t)| t.cameras() != first) {
        return Err(ToolsError::Cameras { tool, cameras: t.cameras(), first });
    }
    let routes = if route {
        Routes::by_estimates(unlabelled, tools.len(), |c, k| frames.readings(k, |q, qc| tools.get(k)?.expected(c, q, qc)).flatten())
    } else {
        Routes::everything(unlabelled, tools.len())
    };
    let mut stepped = 0;
    for (k, t) in tools.iter_mut().enumerate() {
        let result = frames.with_own(k, |own| tool_frame(own, unlabelled, &routes, k).and_then(|mine| mine.with(|frame| t.step(frame))));
        let result = result.and_then(|r| r.map_err(Into::into));
        if result.is_ok() && k < MAX_ROUTED_TOOLS {
            stepped |= 1 << k;
        }
        outcome(k, result);
    }
    Ok(stepped)
}

/// Whether tool `k` is in `mask` (false past [`MAX_ROUTED_TOOLS`]).
pub fn in_mask(mask: ToolMask, k: usize) -> bool {
    k < MAX_ROUTED_TOOLS && mask & (1 << k) != 0
}

/// With the camera on an arm, after [`step_tools`]: weighs each tool of
/// `among` (the tools that stepped on this frame: what `step_tools`
/// returned) by what the others of `among` said of the camera's shake
/// (every tool's [`ToolFilter::shake_likelihood`] read before any is
/// weighed, then [`shake_of_others`]). A tool that refused the frame is
/// left out: its likelihood, if it has one, is an older frame's. Returns
/// the tools weighed. Of `among`, a tool that is lost, runs All Unknowns
/// or whose step weighed nothing (no detection, outlier readings) gives
/// nothing and is still weighed by the others; one whose step weighed
/// nothing, or that was weighed for this frame already, is not weighed.
/// Tools past [`MAX_ROUTED_TOOLS`] neither give nor get. With a stationary
/// camera nothing is weighed.
pub fn share_shake<F: ToolFilter>(tools: &mut [F], among: ToolMask) -> ToolMask {
    // A few kilobytes of stack: one Gaussian per camera reading per tool.
    let mut seen: heapless::Vec<Option<CameraNoise<F::Scalar>>, MAX_ROUTED_TOOLS> = heapless::Vec::new();
    for (k, t) in tools.iter().enumerate().take(MAX_ROUTED_TOOLS) {
        let _ = seen.push(if in_mask(among, k) { t.shake_likelihood() } else { None });
    }
    let mut weighed = 0;
    for (k, t) in tools.iter_mut().enumerate().take(seen.len()) {
        if in_mask(among, k) && shake_of_others(&seen, k).is_some_and(|l| t.weigh_by_noise(&l).is_ok()) {
            weighed |= 1 << k;
        }
    }
    weighed
}

/// What a [`Tools`] frame did, bit k for tool k ([`in_mask`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stepped {
    /// The tools that stepped (the others refused their frame).
    pub stepped: ToolMask,
    /// The tools weighed by the others' shake.
    pub weighed: ToolMask,
}

/// A tool of a [`Tools`]: its tracker and its random source.
#[derive(Debug, Clone, PartialEq)]
pub struct Tool<Tr, R> {
    /// The tool's tracker.
    pub tracker: Tr,
    /// The random source of its steps (one per tool, so a tool's run does
    /// not depend on how many others there are).
    pub rng: R,
}

/// [`ToolFilter`] for a [`Tool`] that owns its tracker and for one that
/// borrows it (a caller that keeps its trackers elsewhere, e.g. Python's
/// objects, steps them together through `Tool { tracker: &mut t, rng: &mut r }`).
macro_rules! tool_filter {
    ($($tracker:ty),*) => {$(
        impl<T, K, P, R, const S: usize> ToolFilter for Tool<$tracker, R>
        where
            T: Real,
            K: Kinematics<T> + Sync + Clone,
            P: Particles<T, S>,
            R: Rng,
        {
            type Scalar = T;
            fn cameras(&self) -> usize {
                self.tracker.scene().rig.cameras().len()
            }
            fn expected(&self, camera: usize, joints: &[T], camera_joints: &[T]) -> Option<Expected<T>> {
                self.tracker.expected(camera, joints, camera_joints)
            }
            fn step(&mut self, frame: &Frame<'_, T>) -> Result<Diagnostics<T>, StepError> {
                self.tracker.step(frame, &mut self.rng)
            }
            fn shake_likelihood(&self) -> Option<CameraNoise<T>> {
                self.tracker.shake_likelihood()
            }
            fn weigh_by_noise(&mut self, likelihood: &CameraNoise<T>) -> Result<T, StepError> {
                self.tracker.weigh_by_noise(likelihood, &mut self.rng)
            }
        }
    )*};
}

tool_filter!(TrackerIn<T, K, P, S>, &mut TrackerIn<T, K, P, S>);

/// Where a [`ToolsIn`] keeps its tools.
pub trait ToolStore {
    /// A tool.
    type Tool: ToolFilter;
    /// The tools, in the order they were added.
    fn tools(&self) -> &[Self::Tool];
    /// The same, mutable.
    fn tools_mut(&mut self) -> &mut [Self::Tool];
    /// Adds one, or gives it back when full.
    fn add(&mut self, tool: Self::Tool) -> Result<(), Self::Tool>;
}

impl<F: ToolFilter, const M: usize> ToolStore for heapless::Vec<F, M> {
    type Tool = F;
    fn tools(&self) -> &[F] {
        self
    }
    fn tools_mut(&mut self) -> &mut [F] {
        self
    }
    fn add(&mut self, tool: F) -> Result<(), F> {
        self.push(tool)
    }
}

#[cfg(feature = "alloc")]
impl<F: ToolFilter> ToolStore for alloc::vec::Vec<F> {
    type Tool = F;
    fn tools(&self) -> &[F] {
        self
    }
    fn tools_mut(&mut self) -> &mut [F] {
        self
    }
    fn add(&mut self, tool: F) -> Result<(), F> {
        self.push(tool);
        Ok(())
    }
}

/// A tracker for several tools under one camera rig, its tools in store
/// `St`: each frame [`step_tools`] then, if chosen, [`share_shake`].
///
/// Use [`Tools`] (up to `M` tools inside the value, no allocation) or,
/// with the `alloc` feature, `HeapTools` (any number; routing and the
/// shared shake cover the first [`MAX_ROUTED_TOOLS`]).
///
/// ## Example
/// Two arms under one stereo pair, their markers unlabelled (the detector
/// does not know whose they are), each calibration 5 mm off.
/// ```
/// use lumped::multi::{Tool, Together, Tools};
/// use lumped::nalgebra::{Point3, Vector3};
/// use lumped::{Camera, CameraObservations, Config, DhChain, DhJoint, Frame, Intrinsics, JointKind,
///              Kinematics, Link, Mode, Mount, PointFeature, Pose, Rig, Scene, ToolModel, Tracker};
/// # struct Lcg(u64);
/// # impl rand_core::TryRng for Lcg {
/// #     type Error = core::convert::Infallible;
/// #     fn try_next_u32(&mut self) -> Result<u32, Self::Error> { Ok((self.try_next_u64()? >> 32) as u32) }
/// #     fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
/// #         self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
/// #         Ok(self.0)
/// #     }
/// #     fn try_fill_bytes(&mut self, d: &mut [u8]) -> Result<(), Self::Error> {
/// #         for b in d { *b = self.try_next_u64()? as u8 } Ok(())
/// #     }
/// # }
/// let row = |alpha, a| DhJoint { kind: JointKind::Revolute, alpha, a, theta: 0.0, d: 0.0, offset: 0.0 };
/// let robot = DhChain::<f64>::new(&[row(0.0, 0.0), row(1.5708, 0.05)]).unwrap();
/// let markers = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.01, 0.01, 0.005]];
/// let mut model = ToolModel::new();
/// for p in markers {
///     model.add_point(PointFeature { link: Link::Frame(2), position: Vector3::from(p) }).unwrap();
/// }
/// let k = Intrinsics { width: 640.0, height: 480.0, fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
/// let cams = [Pose::identity(), Pose::translation(-0.02, 0.0, 0.0)];
/// let mut rig = Rig::new();
/// for c in cams {
///     rig.add(Camera { intrinsics: k, camera_from_rig: c }).unwrap();
/// }
/// // The arms' bases 8 cm apart, 0.2 m in front of the cameras.
/// let truths = [Pose::translation(-0.08, 0.0, 0.2), Pose::translation(0.0, 0.0, 0.2)];
/// let mut tools: Box<Tools<Tracker<f64, DhChain<f64>, 500, 0>, Lcg, 3>> = Box::new(Tools::new(Together::ROUTED));
/// for (i, truth) in truths.iter().enumerate() {
///     let calibration = Pose::translation(0.005, 0.0, 0.0) * *truth;
///     let mount = Mount::Stationary { camera_from_base: calibration };
///     let scene = Scene { robot: robot.clone(), model: model.clone(), rig: rig.clone(), mount, n_b: 1 };
///     let mut config = Config::paper_dvrk(Mode::Lumped);
///     config.lumped_init_std = [0.02, 0.02, 0.02, 0.005, 0.005, 0.005];
///     let mut rng = Lcg(7 + i as u64);
///     let tracker = Tracker::new(scene, config, &mut rng).unwrap();
///     assert!(tools.add(Tool { tracker, rng }).is_ok());
/// }
/// let readings = |t: usize, i: usize| [0.1 * (t as f64 * 0.1 + i as f64).sin(), 0.3];
/// for t in 0..30 {
///     let q = [readings(t, 0), readings(t, 1)];
///     // Every marker of both arms in each camera, whose is not said.
///     let seen: Vec<Vec<[f64; 2]>> = cams
///         .iter()
///         .map(|cam| {
///             let mut pixels = Vec::new();
///             for (q, truth) in q.iter().zip(&truths) {
///                 let link = robot.link_pose(0, Link::Frame(2), q).unwrap();
///                 for p in markers {
///                     pixels.push(k.project(&(*cam * *truth * link * Point3::from(p))).unwrap());
///                 }
///             }
///             pixels
///         })
///         .collect();
///     let unlabelled: Vec<_> = seen.iter().map(|p| CameraObservations { points: p, ..Default::default() }).collect();
///     let own = [0, 1].map(|i| Frame { joints: &q[i], camera_joints: &[], cameras: &[], time: None });
///     let done = tools.step(&own, &unlabelled, |_, r| assert!(r.is_ok())).unwrap();
///     assert_eq!(done.stepped, 0b11);
/// }
/// for (i, tool) in tools.tools().iter().enumerate() {
///     let true_ee = truths[i] * robot.end_effector_pose(0, &readings(29, i));
///     let tracked = tool.tracker.camera_from_end_effector().unwrap();
///     let error = (true_ee.translation.vector - tracked.translation.vector).norm();
///     assert!(error < 1e-3, "tool {i}: {error}"); // calibration alone is 5 mm off
/// }
/// ```
///
/// On a microcontroller, where a tracker moved by value costs its size in
/// stack on the way, build each tracker where it lives
/// ([`Tracker::init_in`](crate::Tracker::init_in), in a `static`) and
/// give the `Tools` borrowed trackers: `Tools<&mut Tracker<..>, R, 3>`
/// with `Tool { tracker: &mut t, rng }` (a [`Tool`] may own or borrow its
/// tracker).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolsIn<St> {
    store: St,
    together: Together,
}

/// Up to `M` tools, each a [`Tool`] of tracker `Tr` and random source `R`,
/// inside the value.
pub type Tools<Tr, R, const M: usize> = ToolsIn<heapless::Vec<Tool<Tr, R>, M>>;

/// Any number of tools on the heap.
#[cfg(feature = "alloc")]
pub type HeapTools<Tr, R> = ToolsIn<alloc::vec::Vec<Tool<Tr, R>>>;

impl<St: ToolStore + Default> ToolsIn<St> {
    /// No tools yet; `together` says what they share.
    pub fn new(together: Together) -> Self {
        ToolsIn { store: St::default(), together }
    }
}

impl<St: ToolStore> ToolsIn<St> {
    /// Adds a tool (its index is the count before), or gives it back when
    /// there is no room. Every tool must be seen by the same cameras
    /// (checked at each step).
    pub fn add(&mut self, tool: St::Tool) -> Result<usize, St::Tool> {
        let k = self.store.tools().len();
        self.store.add(tool).map(|()| k)
    }

    /// The tools, in the order they were added.
    pub fn tools(&self) -> &[St::Tool] {
        self.store.tools()
    }

    /// The same, mutable (a tool's tracker reinitialised, say).
    pub fn tools_mut(&mut self) -> &mut [St::Tool] {
        self.store.tools_mut()
    }

    /// What the tools share.
    pub fn together(&self) -> Together {
        self.together
    }

    /// One frame: `frames[k]` tool k's own part (its readings, time and
    /// labelled detections), `unlabelled` the detections of no known tool,
    /// per camera. Routes and steps ([`step_tools`], `outcome(k, result)`
    /// for each tool: a tool that refuses its frame is left as it was, the
    /// others step) and, if chosen, shares the shake among the tools that
    /// stepped ([`share_shake`]). An `Err` stepped no tool.
    pub fn step<Fr: ToolFrames<<St::Tool as ToolFilter>::Scalar, Error = StepError> + ?Sized>(
        &mut self,
        frames: &Fr,
        unlabelled: &[CameraObservations<'_, <St::Tool as ToolFilter>::Scalar>],
        outcome: impl FnMut(usize, Result<Diagnostics<<St::Tool as ToolFilter>::Scalar>, StepError>),
    ) -> Result<Stepped, ToolsError> {
        let stepped = step_tools(self.store.tools_mut(), frames, unlabelled, self.together.route, outcome)?;
        let weighed = if self.together.share_noise { share_shake(self.store.tools_mut(), stepped) } else { 0 };
        Ok(Stepped { stepped, weighed })
    }
}
