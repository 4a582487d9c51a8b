//! The observation side of the filter: a frame's detections checked and
//! prepared once, and the log-likelihood of one particle's state, built on
//! the models in [`super::observation`].

use super::types::{Frame, StepError, MAX_DETECTIONS};
use super::motion::NoiseFrame;
use super::{observation, State, Tracker};
use crate::camera::{HoughLine, MAX_CAMERAS};
use crate::features::{MAX_CYLINDERS, MAX_KEYPOINTS, MAX_POINTS};
use crate::filter::config::PerReading;
use crate::kinematics::{Kinematics, Link, MAX_JOINTS};
use crate::se3::Pose;
use crate::Real;
use heapless::Vec;
use nalgebra::{Point3, Vector3};

/// Link frames a particle needs: frames n_b..=n_j and two branches.
const MAX_LINK_FRAMES: usize = MAX_JOINTS + 3;

/// Per-frame data that does not depend on the particle: checked detections,
/// the calibrated camera pose, the chain up to n_b at the readings.
pub(super) struct FrameData<T: Real> {
    pub camera_from_base: Pose<T>,
    pub fk_nb: Pose<T>,
    pub points: [Vec<[T; 2], MAX_DETECTIONS>; MAX_CAMERAS],
    pub edges: [Vec<HoughLine<T>, MAX_DETECTIONS>; MAX_CAMERAS],
    /// (model keypoint index, pixel, confidence).
    pub keypoints: [Vec<(u8, [T; 2], T), MAX_DETECTIONS>; MAX_CAMERAS],
    /// Features in frame n_b when they are the same for every particle.
    pub features: Option<FeaturesNb<T>>,
    /// The camera arm's part of the camera-noise model.
    pub noise: Option<NoiseFrame<T>>,
    pub skipped: u16,
    /// Whether anything in the frame can update the weights.
    pub any: bool,
}

/// Features expressed in frame n_b.
pub(super) struct FeaturesNb<T: Real> {
    points: [Point3<T>; MAX_POINTS],
    cylinders: [(Point3<T>, Vector3<T>); MAX_CYLINDERS],
    keypoints: [Point3<T>; MAX_KEYPOINTS],
}

impl<T: Real> FeaturesNb<T> {
    fn new() -> Self {
        Self {
            points: [Point3::origin(); MAX_POINTS],
            cylinders: [(Point3::origin(), Vector3::zeros()); MAX_CYLINDERS],
            keypoints: [Point3::origin(); MAX_KEYPOINTS],
        }
    }
}

/// One state's observation result.
#[derive(Debug, Clone, Copy)]
pub(super) struct Score<T> {
    pub log_likelihood: T,
    pub points: u16,
    pub edges: u16,
    pub keypoints: u16,
}

impl<T: Real, K: Kinematics<T>, const N: usize, const S: usize> Tracker<T, K, N, S> {
    /// Validates a frame and filters its detections, or refuses it.
    pub(super) fn prepare(&self, frame: &Frame<'_, T>) -> Result<FrameData<T>, StepError> {
        let robot = &self.scene.robot;
        if frame.joints.len() != robot.reading_count() {
            return Err(StepError::WrongReadingCount);
        }
        if frame.camera_joints.len() != self.scene.mount.camera_reading_count() {
            return Err(StepError::WrongCameraReadingCount);
        }
        if frame.joints.iter().chain(frame.camera_joints).any(|x| !x.is_finite()) {
            return Err(StepError::NotFinite);
        }
        let cams = self.scene.rig.cameras();
        if frame.cameras.len() > cams.len() {
            return Err(StepError::TooManyCameras);
        }
        let mut d = FrameData {
            camera_from_base: self.scene.mount.camera_from_base(frame.camera_joints),
            fk_nb: robot.chain(0, self.layout.n_b, frame.joints),
            points: Default::default(),
            edges: Default::default(),
            keypoints: Default::default(),
            features: None,
            noise: self.noise_frame(frame.camera_joints),
            skipped: 0,
            any: false,
        };
        if self.layout.tool_count == 0 {
            // No joint error is tracked: every particle sees the same features in frame n_b.
            d.features = Some(self.features_in_nb(frame.joints));
        }
        let model = &self.scene.model;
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
            for kp in obs.keypoints {
                let idx = model.keypoints.iter().position(|m| m.id == kp.id);
                match idx {
                    Some(i) if k.contains(kp.uv) && kp.confidence > T::zero() => {
                        let _ = keypoints.push((i as u8, kp.uv, kp.confidence));
                    }
                    _ => d.skipped += 1,
                }
            }
            d.any |= (!points.is_empty() && !model.points.is_empty())
                || (!edges.is_empty() && !model.cylinders.is_empty())
                || !keypoints.is_empty();
        }
        Ok(d)
    }

    /// The observation log-likelihood of one state for a prepared frame.
    pub(super) fn evaluate_state(&self, s: &State<T, S>, frame: &Frame<'_, T>, d: &FrameData<T>) -> Score<T> {
        let l = self.layout;
        let own;
        let feats = match &d.features {
            Some(f) => f,
            None => {
                own = self.features_in_nb(&self.with_tool_errors(frame.joints, &s.errors));
                &own
            }
        };
        let camera_from_base = if l.camera_count > 0 {
            let mut qc: PerReading<T> = super::config::per_reading(frame.camera_joints);
            let mut offsets = [T::zero(); crate::filter::MAX_READINGS];
            self.camera_offsets(s, super::part_mut(&mut offsets, 0, qc.len()));
            for (q, o) in qc.iter_mut().zip(offsets.iter()) {
                *q += *o;
            }
            self.scene.mount.camera_from_base(&qc)
        } else {
            d.camera_from_base
        };
        let lumped = self.effective_lumped(s, d.noise.as_ref());
        let rig_from_nb = camera_from_base * lumped * d.fk_nb;
        let mut score = self.score(&rig_from_nb, feats, d);
        if !score.log_likelihood.is_finite() {
            // Cannot happen with finite inputs; never let it poison the weights.
            score.log_likelihood = -T::of(1e30);
        }
        score
    }

    /// Every feature in frame n_b for the given (corrected) readings.
    pub(super) fn features_in_nb(&self, readings: &[T]) -> FeaturesNb<T> {
        let mut out = FeaturesNb::new();
        let robot = &self.scene.robot;
        let n_b = self.layout.n_b;
        let n = robot.joint_count();
        // Link frames from n_b: frames n_b..=n, then the branches.
        // (Setup checked n_b <= n <= MAX_JOINTS, the readings' count and
        // every feature's link, so the iterators below stop where the
        // indexes they replace would end.)
        let mut frames = [Pose::identity(); MAX_LINK_FRAMES];
        let mut last = Pose::identity();
        let serial = readings.iter().enumerate().take(n).skip(n_b);
        for (slot, (k, q)) in frames.iter_mut().skip(1).zip(serial) {
            last *= robot.joint_transform(k, *q);
            *slot = last;
        }
        let branch_readings = readings.get(n..).unwrap_or(&[]);
        let branch_slots = frames.iter_mut().skip(n - n_b + 1).take(robot.branch_count());
        for (b, slot) in branch_slots.enumerate() {
            *slot = last * robot.branch_transform(b, branch_readings);
        }
        let identity = Pose::identity();
        let frame_of = |link: Link| {
            let slot = match link {
                Link::Frame(k) => (k as usize).checked_sub(n_b),
                Link::Branch(b) => Some(n - n_b + 1 + b as usize),
            };
            slot.and_then(|i| frames.get(i)).unwrap_or(&identity)
        };
        let m = &self.scene.model;
        for (o, f) in out.points.iter_mut().zip(m.points.iter()) {
            *o = frame_of(f.link) * Point3::from(f.position);
        }
        for (o, f) in out.cylinders.iter_mut().zip(m.cylinders.iter()) {
            let fr = frame_of(f.link);
            *o = (fr * Point3::from(f.point), fr.rotation * f.direction);
        }
        for (o, f) in out.keypoints.iter_mut().zip(m.keypoints.iter()) {
            *o = frame_of(f.link) * Point3::from(f.position);
        }
        out
    }

    /// The observation log-likelihood of one particle, over all cameras.
    fn score(&self, rig_from_nb: &Pose<T>, f: &FeaturesNb<T>, d: &FrameData<T>) -> Score<T> {
        let c = &self.config;
        let m = &self.scene.model;
        let mut s = Score { log_likelihood: T::zero(), points: 0, edges: 0, keypoints: 0 };
        let lists = d.points.iter().zip(&d.edges).zip(&d.keypoints);
        for (cam, ((points, edges), keypoints)) in self.scene.rig.cameras().iter().zip(lists) {
            let cam_from_nb = cam.camera_from_rig * rig_from_nb;
            let k = &cam.intrinsics;
            if !points.is_empty() && !m.points.is_empty() {
                let mut proj = [None; MAX_POINTS];
                for (o, p) in proj.iter_mut().zip(f.points.iter()).take(m.points.len()) {
                    *o = k.project(&(cam_from_nb * p)).ok();
                }
                let a = observation::points(
                    c.point_gamma,
                    c.point_max_cost,
                    points,
                    super::part(&proj, 0, m.points.len()),
                );
                s.log_likelihood += a.log_likelihood;
                s.points += a.associated as u16;
            }
            if !edges.is_empty() && !m.cylinders.is_empty() {
                let mut proj = [None; 2 * MAX_CYLINDERS];
                for ((pair, (p0, dir)), cyl) in proj.chunks_exact_mut(2).zip(&f.cylinders).zip(&m.cylinders) {
                    let lines = k.cylinder_edges(&(cam_from_nb * p0), &(cam_from_nb.rotation * dir), cyl.radius);
                    if let (Ok([a, b]), [pa, pb]) = (lines, pair) {
                        *pa = Some(a);
                        *pb = Some(b);
                    }
                }
                let a = observation::edges(
                    c.edge_gamma_rho,
                    c.edge_gamma_phi,
                    c.edge_max_cost,
                    edges,
                    super::part(&proj, 0, 2 * m.cylinders.len()),
                );
                s.log_likelihood += a.log_likelihood;
                s.edges += a.associated as u16;
            }
            if !keypoints.is_empty() {
                let pairs = keypoints.iter().map(|&(i, uv, eta)| {
                    let at = f.keypoints.get(i as usize);
                    (uv, eta, at.and_then(|p| k.project(&(cam_from_nb * p)).ok()))
                });
                let a = observation::keypoints(c.keypoint_gamma, c.keypoint_max_cost, c.keypoint_combination, pairs);
                s.log_likelihood += a.log_likelihood;
                s.keypoints += a.associated as u16;
            }
        }
        s
    }
}
