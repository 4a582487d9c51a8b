//! A frame checked and prepared once, before any particle is looked at:
//! the detections that can count, and every transform that is the same for
//! all particles (the calibrated camera pose, the chain up to n_b, each
//! joint's transform at its reading, the features in the Lumped Error's
//! frame when no joint error moves them).

use super::config::{per_reading, Config, PerReading, MAX_READINGS};
use super::lanes::{Constant, Poses, Rigid};
use super::layout::Layout;
use super::types::{Frame, Scene, StepError, MAX_DETECTIONS, MAX_LENGTH};
use crate::camera::{HoughLine, MAX_CAMERAS};
use crate::features::{MAX_CYLINDERS, MAX_KEYPOINTS, MAX_POINTS};
use crate::kinematics::{JointKind, Kinematics, Link, MAX_JOINTS};
use crate::lumped::Mount;
use crate::se3::Pose;
use crate::Real;
use heapless::Vec;

/// What a step needs besides the particles: the scene, the settings and the
/// layout, borrowed together.
pub(super) struct Model<'a, T: Real, K> {
    pub scene: &'a Scene<T, K>,
    pub config: &'a Config<T>,
    pub layout: Layout,
}

// Hand-written: a derive would ask `T: Copy` and `K: Copy` of the fields'
// targets, not of the references.
impl<T: Real, K> Clone for Model<'_, T, K> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T: Real, K> Copy for Model<'_, T, K> {}

/// A chain whose joints each carry a per-particle error, at this frame's
/// readings: frame `k + 1` is `frame_k J_k R_z(e_k)` (or `T_z(e_k)`), where
/// `J_k = joint_transform(k, q~_k)` is computed here once (see
/// [`Kinematics::errors_about_own_z`]).
#[derive(Debug, Clone)]
pub(super) struct ErrorChain<T: Real> {
    /// The first frame of the chain (frame `first`), in the frame the
    /// particles' poses act on.
    pub base: Rigid<T>,
    /// The first joint with an error.
    pub first: usize,
    /// `J_k` for joints `first..`; with the own-z form, entry 0 is `base
    /// J_first` instead: every lane's first step before its error, the
    /// same for all of them, so it is made once per frame here (by the
    /// lanes' own arithmetic, `Poses::then`, so the same bits as per lane)
    /// instead of in every block.
    pub joints: Vec<(Rigid<T>, JointKind), MAX_JOINTS>,
    /// `branch_transform(b, r~)` and the branch's error gain.
    pub branches: Vec<(Rigid<T>, Option<T>), 2>,
    /// The readings (for kinematics without the own-z form).
    pub readings: PerReading<T>,
    /// Whether the kinematics has the own-z form.
    pub own_z: bool,
}

impl<T: Real> ErrorChain<T> {
    fn new<K: Kinematics<T>>(robot: &K, base: Rigid<T>, first: usize, readings: &[T]) -> Self {
        let n = robot.joint_count();
        let mut joints = Vec::new();
        for (k, q) in readings.iter().enumerate().take(n).skip(first) {
            let _ = joints.push((Rigid::of(&robot.joint_transform(k, *q)), robot.joint_kind(k)));
        }
        let branch_readings = readings.get(n..).unwrap_or(&[]);
        let mut branches = Vec::new();
        for b in 0..robot.branch_count().min(2) {
            let _ = branches.push((Rigid::of(&robot.branch_transform(b, branch_readings)), robot.branch_error_gain(b)));
        }
        let own_z = robot.errors_about_own_z();
        if let (true, Some((j, _))) = (own_z, joints.first_mut()) {
            *j = Poses::splat(&base).then(j).lane(0);
        }
        Self { base, first, joints, branches, readings: per_reading(readings), own_z }
    }
}

/// The camera arm's part of a frame: the calibrated camera pose is
/// `camera_from_last_link FK_c(q~_c)^-1 camera_base_from_base`; with
/// per-particle offsets `o` on the readings, `FK_c(q~_c + o)` is an
/// [`ErrorChain`] from the arm's base.
#[derive(Debug, Clone)]
pub(super) struct ArmFrame<T: Real> {
    pub chain: ErrorChain<T>,
    pub camera_from_last_link: Rigid<T>,
    pub camera_base_from_base: Rigid<T>,
    /// `camera_base_from_base^-1 FK_c(q~_c)`: the Lumped Error a particle
    /// reports with camera noise `n` is this `FK_c(q~_c + n)^-1
    /// camera_base_from_base T_slow` (`motion`'s documentation).
    pub base_inv_fk: Rigid<T>,
}

impl<T: Real> ArmFrame<T> {
    /// The arm's part at `camera_joints`, if the camera is on an arm.
    pub fn new<K: Kinematics<T>>(mount: &Mount<T, K>, camera_joints: &[T]) -> Option<Self> {
        let Mount::OnArm(a) = mount else { return None };
        let fk = a.arm.chain(0, a.arm.joint_count(), camera_joints);
        Some(Self {
            chain: ErrorChain::new(&a.arm, Rigid::of(&Pose::identity()), 0, camera_joints),
            camera_from_last_link: Rigid::of(&a.camera_from_last_link),
            camera_base_from_base: Rigid::of(&a.camera_base_from_base),
            base_inv_fk: Rigid::of(&(a.camera_base_from_base.inverse() * fk)),
        })
    }
}

/// Features in the frame the Lumped Error acts on (the tool's base), for
/// the scenes where they are the same for every particle.
#[derive(Debug, Clone)]
pub(super) struct SharedFeatures<T> {
    pub points: [[T; 3]; MAX_POINTS],
    /// Axis point and direction.
    pub cylinders: [([T; 3], [T; 3]); MAX_CYLINDERS],
    pub keypoints: [[T; 3]; MAX_KEYPOINTS],
}

/// A checked frame and its per-frame constants.
pub(super) struct FrameData<T: Real> {
    /// The calibrated camera (rig) from tool base at this frame's readings.
    pub camera_from_base: Rigid<T>,
    /// `FK_{n_b}(q~)`: the random walk's chart (`motion`).
    pub fk_nb: Pose<T>,
    /// Each camera from the rig, classified once per frame (the identity,
    /// a shift, or general) rather than once per block and camera.
    pub cameras: [Constant<T>; MAX_CAMERAS],
    /// The tool chain beyond n_b, when joint errors are tracked.
    pub tool_chain: Option<ErrorChain<T>>,
    /// Features when no particle moves them.
    pub shared: Option<SharedFeatures<T>>,
    /// The camera arm, when each particle has its own camera pose.
    pub arm: Option<ArmFrame<T>>,
    pub points: [Vec<[T; 2], MAX_DETECTIONS>; MAX_CAMERAS],
    pub edges: [Vec<HoughLine<T>, MAX_DETECTIONS>; MAX_CAMERAS],
    /// (model keypoint index, pixel, confidence).
    pub keypoints: [Vec<(u8, [T; 2], T), MAX_DETECTIONS>; MAX_CAMERAS],
    /// How far each tracked tool reading moved since the last frame (zero
    /// unless the tracker sets it: `prepare` sees one frame).
    pub moved: [T; MAX_READINGS],
    /// The variance the hidden joints' motion adds to the Lumped Error
    /// walk's translation, per axis (`Model::lumped_motion`); zero unless
    /// the tracker sets it.
    pub lumped_motion: [T; 3],
    /// The pixel distance of a point pair at the gate's cost,
    /// `sqrt(point_max_cost / point_gamma)`, padded by 0.01 px: the pixel
    /// boxes' radius (`kernel::PIXEL_BOXES`), once per frame rather than a
    /// software square root per block and camera.
    pub point_reach: T,
    pub skipped: u16,
    /// Whether anything in the frame can update the weights.
    pub any: bool,
}

impl<T: Real> FrameData<T> {
    /// A frame with nothing in it, for [`Model::prepare_into`] to fill.
    pub fn empty() -> Self {
        let id = Pose::identity();
        FrameData {
            camera_from_base: Rigid::of(&id),
            fk_nb: id,
            cameras: [Constant::Identity; MAX_CAMERAS],
            tool_chain: None,
            shared: None,
            arm: None,
            points: Default::default(),
            edges: Default::default(),
            keypoints: Default::default(),
            moved: [T::zero(); MAX_READINGS],
            lumped_motion: [T::zero(); 3],
            point_reach: T::zero(),
            skipped: 0,
            any: false,
        }
    }
}

/// The slot of a link among the frames a particle's chain produces:
/// frames n_b..=n, then the branches.
pub(super) fn frame_slot(link: Link, n_b: usize, n: usize) -> Option<usize> {
    match link {
        Link::Frame(k) => (k as usize).checked_sub(n_b),
        Link::Branch(b) => Some(n - n_b + 1 + b as usize),
    }
}

/// Whether a prismatic reading of `k` is beyond [`MAX_LENGTH`]: outside
/// any joint's range, limits given or not.
fn beyond_reach<T: Real, K: Kinematics<T>>(k: &K, readings: &[T]) -> bool {
    let far = |(j, q): (usize, &T)| k.joint_kind(j) == JointKind::Prismatic && q.abs() > T::of(MAX_LENGTH);
    readings.iter().take(k.joint_count()).enumerate().any(far)
}

impl<T: Real, K: Kinematics<T>> Model<'_, T, K> {
    /// Validates a frame and filters its detections, or refuses it.
    pub fn prepare(&self, frame: &Frame<'_, T>) -> Result<FrameData<T>, StepError> {
        let mut d = FrameData::empty();
        self.prepare_into(frame, &mut d)?;
        Ok(d)
    }

    /// [`Self::prepare`] into `d` (every field written; on a refusal `d`
    /// is left partly written). For a caller that keeps one frame's data
    /// and may prepare it twice (`step`, whose outlier path prepares the
    /// held readings): a `FrameData` returned by value was a second copy
    /// of 7 KB on the step's stack (f32; docs/firmware.md).
    pub fn prepare_into(&self, frame: &Frame<'_, T>, d: &mut FrameData<T>) -> Result<(), StepError> {
        let scene = self.scene;
        let robot = &scene.robot;
        let l = self.layout;
        if frame.joints.len() != robot.reading_count() {
            return Err(StepError::WrongReadingCount);
        }
        if frame.camera_joints.len() != scene.mount.camera_reading_count() {
            return Err(StepError::WrongCameraReadingCount);
        }
        if frame.joints.iter().chain(frame.camera_joints).any(|x| !x.is_finite()) {
            return Err(StepError::NotFinite);
        }
        let outside = |limits: &dyn Fn(usize) -> Option<(T, T)>, readings: &[T]| {
            readings.iter().enumerate().any(|(k, q)| match limits(k) {
                Some((lo, hi)) => {
                    let width = hi - lo;
                    let margin = if width.is_finite() { width * T::of(crate::kinematics::LIMIT_MARGIN) } else { T::zero() };
                    *q < lo - margin || *q > hi + margin
                }
                None => false,
            })
        };
        let arm_outside = match &scene.mount {
            crate::lumped::Mount::OnArm(a) => {
                outside(&|k| a.arm.reading_limits(k), frame.camera_joints) || beyond_reach(&a.arm, frame.camera_joints)
            }
            crate::lumped::Mount::Stationary { .. } => false,
        };
        if outside(&|k| robot.reading_limits(k), frame.joints) || beyond_reach(robot, frame.joints) || arm_outside {
            return Err(StepError::OutsideLimits);
        }
        let cams = scene.rig.cameras();
        if frame.cameras.len() > cams.len() {
            return Err(StepError::TooManyCameras);
        }
        let fk_nb = robot.chain(0, l.n_b, frame.joints);
        // From empty (the detection lists, counts and motion), then this
        // frame's poses.
        *d = FrameData::empty();
        for (o, c) in d.cameras.iter_mut().zip(cams) {
            *o = Constant::of(&Rigid::of(&c.camera_from_rig));
        }
        d.camera_from_base = Rigid::of(&scene.mount.camera_from_base(frame.camera_joints));
        d.fk_nb = fk_nb;
        let c = self.config;
        d.point_reach = (c.point_max_cost / c.point_gamma).sqrt() + T::of(0.01);
        d.arm = if l.camera_per_particle() { ArmFrame::new(&scene.mount, frame.camera_joints) } else { None };
        if l.tool_count == 0 {
            d.shared = Some(self.shared_features(frame.joints, &fk_nb));
        } else {
            d.tool_chain = Some(ErrorChain::new(robot, Rigid::of(&fk_nb), l.n_b, frame.joints));
        }
        let model = &scene.model;
        let lists = d.points.iter_mut().zip(d.edges.iter_mut()).zip(d.keypoints.iter_mut());
        for ((obs, cam), ((points, edges), keypoints)) in frame.cameras.iter().zip(cams).zip(lists) {
            let k = &cam.intrinsics;
            if obs.points.len() > MAX_DETECTIONS
                || obs.edges.len() > MAX_DETECTIONS
                || obs.keypoints.len() > MAX_DETECTIONS
            {
                return Err(StepError::TooManyDetections);
            }
            let finite2 = |p: &[T; 2]| p[0].is_finite() && p[1].is_finite();
            if !obs.points.iter().all(finite2)
                || !obs.edges.iter().all(finite2)
                || !obs.keypoints.iter().all(|k| finite2(&k.uv) && k.confidence.is_finite())
            {
                return Err(StepError::NotFinite);
            }
            if obs.keypoints.iter().any(|k| k.confidence < T::zero() || k.confidence > T::one()) {
                return Err(StepError::InvalidConfidence);
            }
            for p in obs.points {
                if k.contains(*p) {
                    // Capacity equals the checked input length: cannot fail.
                    let _ = points.push(*p);
                } else {
                    d.skipped += 1;
                }
            }
            for e in obs.edges {
                let _ = edges.push(HoughLine::normalized(e[0], e[1]));
            }
            // A detector reports each keypoint id at most once per image; a
            // second detection of an id (a detector or transport fault) is
            // skipped and counted, the first one kept, rather than letting
            // one model point weigh twice.
            let mut seen = [false; MAX_KEYPOINTS];
            for kp in obs.keypoints {
                let idx = model.keypoints.iter().position(|m| m.id == kp.id);
                match idx {
                    Some(i) if k.contains(kp.uv) && kp.confidence > T::zero() && !seen.get(i).copied().unwrap_or(true) => {
                        seen[i] = true;
                        let _ = keypoints.push((i as u8, kp.uv, kp.confidence));
                    }
                    _ => d.skipped += 1,
                }
            }
            d.any |= (!points.is_empty() && !model.points.is_empty())
                || (!edges.is_empty() && !model.cylinders.is_empty())
                || !keypoints.is_empty();
        }
        Ok(())
    }

    /// Every feature in the tool's base frame for readings that carry no
    /// tracked error: `FK_{n_b}(q~)` times the link's pose from n_b.
    fn shared_features(&self, readings: &[T], fk_nb: &Pose<T>) -> SharedFeatures<T> {
        let robot = &self.scene.robot;
        let n_b = self.layout.n_b;
        let n = robot.joint_count();
        // Link frames from the base: frames n_b..=n, then the branches.
        // (Setup checked n_b <= n <= MAX_JOINTS, the readings' count and
        // every feature's link, so the iterators below stop where the
        // indexes they replace would end.)
        let mut frames = [Rigid::of(fk_nb); MAX_JOINTS + 3];
        let mut last = *fk_nb;
        let serial = readings.iter().enumerate().take(n).skip(n_b);
        for (slot, (k, q)) in frames.iter_mut().skip(1).zip(serial) {
            last *= robot.joint_transform(k, *q);
            *slot = Rigid::of(&last);
        }
        let branch_readings = readings.get(n..).unwrap_or(&[]);
        let branch_slots = frames.iter_mut().skip(n - n_b + 1).take(robot.branch_count());
        for (b, slot) in branch_slots.enumerate() {
            *slot = Rigid::of(&(last * robot.branch_transform(b, branch_readings)));
        }
        let base = Rigid::of(fk_nb);
        let frame_of = |link: Link| frame_slot(link, n_b, n).and_then(|i| frames.get(i)).unwrap_or(&base);
        let m = &self.scene.model;
        let v = |x: &nalgebra::Vector3<T>| [x.x, x.y, x.z];
        let mut out = SharedFeatures {
            points: [[T::zero(); 3]; MAX_POINTS],
            cylinders: [([T::zero(); 3], [T::zero(); 3]); MAX_CYLINDERS],
            keypoints: [[T::zero(); 3]; MAX_KEYPOINTS],
        };
        for (o, f) in out.points.iter_mut().zip(m.points.iter()) {
            *o = frame_of(f.link).apply(&v(&f.position));
        }
        for (o, f) in out.cylinders.iter_mut().zip(m.cylinders.iter()) {
            let fr = frame_of(f.link);
            *o = (fr.apply(&v(&f.point)), fr.rotate(&v(&f.direction)));
        }
        for (o, f) in out.keypoints.iter_mut().zip(m.keypoints.iter()) {
            *o = frame_of(f.link).apply(&v(&f.position));
        }
        out
    }

    /// A state's offsets to the camera-arm readings: tracked errors plus
    /// noise under All Unknowns; the noise alone in the Lumped Error modes.
    pub fn camera_offsets(&self, errors: &[T], out: &mut [T]) {
        let l = self.layout;
        let (tracked, noise) = (l.camera(errors), l.noise(errors));
        for (j, o) in out.iter_mut().enumerate() {
            let at = |x: &[T]| x.get(j).copied().unwrap_or_else(T::zero);
            *o = at(tracked) + at(noise);
        }
    }

    /// The camera-arm readings' count (0 when stationary).
    pub fn camera_readings(&self) -> usize {
        self.scene.mount.camera_reading_count()
    }

    /// The settings for the tracked tool readings.
    pub fn tool_settings<'b>(&self, x: &'b [T]) -> &'b [T] {
        self.layout.tool_readings(x)
    }
}
