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
        for (c, obs) in frame.cameras.iter().enumerate() {
            let k = &cams[c].intrinsics;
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
                    let _ = d.points[c].push(*p);
                } else {
                    d.skipped += 1;
                }
            }
            for e in obs.edges {
                let _ = d.edges[c].push(HoughLine::normalized(e[0], e[1]));
            }
            for kp in obs.keypoints {
                let idx = model.keypoints.iter().position(|m| m.id == kp.id);
                match idx {
                    Some(i) if k.contains(kp.uv) && kp.confidence > T::zero() => {
                        let _ = d.keypoints[c].push((i as u8, kp.uv, kp.confidence));
                    }
                    _ => d.skipped += 1,
                }
            }
            d.any |= (!d.points[c].is_empty() && !model.points.is_empty())
                || (!d.edges[c].is_empty() && !model.cylinders.is_empty())
                || !d.keypoints[c].is_empty();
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
            let mut qc: PerReading<T> = frame.camera_joints.iter().copied().collect();
            let mut offsets = [T::zero(); crate::filter::MAX_READINGS];
            self.camera_offsets(s, &mut offsets[..qc.len()]);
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
        let mut frames = [Pose::identity(); MAX_LINK_FRAMES];
        for k in n_b..n {
            frames[k + 1 - n_b] = frames[k - n_b] * robot.joint_transform(k, readings[k]);
        }
        let last = frames[n - n_b];
        for b in 0..robot.branch_count().min(MAX_LINK_FRAMES - (n - n_b + 1)) {
            frames[n - n_b + 1 + b] = last * robot.branch_transform(b, &readings[n..]);
        }
        let slot = |link: Link| match link {
            Link::Frame(k) => k as usize - n_b,
            Link::Branch(b) => n - n_b + 1 + b as usize,
        };
        let m = &self.scene.model;
        for (o, f) in out.points.iter_mut().zip(m.points.iter()) {
            *o = frames[slot(f.link)] * Point3::from(f.position);
        }
        for (o, f) in out.cylinders.iter_mut().zip(m.cylinders.iter()) {
            let fr = &frames[slot(f.link)];
            *o = (fr * Point3::from(f.point), fr.rotation * f.direction);
        }
        for (o, f) in out.keypoints.iter_mut().zip(m.keypoints.iter()) {
            *o = frames[slot(f.link)] * Point3::from(f.position);
        }
        out
    }

    /// The observation log-likelihood of one particle, over all cameras.
    fn score(&self, rig_from_nb: &Pose<T>, f: &FeaturesNb<T>, d: &FrameData<T>) -> Score<T> {
        let c = &self.config;
        let m = &self.scene.model;
        let mut s = Score { log_likelihood: T::zero(), points: 0, edges: 0, keypoints: 0 };
        for (ci, cam) in self.scene.rig.cameras().iter().enumerate() {
            let cam_from_nb = cam.camera_from_rig * rig_from_nb;
            let k = &cam.intrinsics;
            if !d.points[ci].is_empty() && !m.points.is_empty() {
                let mut proj = [None; MAX_POINTS];
                for (o, p) in proj.iter_mut().zip(f.points.iter()).take(m.points.len()) {
                    *o = k.project(&(cam_from_nb * p)).ok();
                }
                let a = observation::points(
                    c.point_gamma,
                    c.point_max_cost,
                    &d.points[ci],
                    &proj[..m.points.len()],
                );
                s.log_likelihood += a.log_likelihood;
                s.points += a.associated as u16;
            }
            if !d.edges[ci].is_empty() && !m.cylinders.is_empty() {
                let mut proj = [None; 2 * MAX_CYLINDERS];
                for (i, (p0, dir)) in f.cylinders.iter().take(m.cylinders.len()).enumerate() {
                    let lines = k.cylinder_edges(
                        &(cam_from_nb * p0),
                        &(cam_from_nb.rotation * dir),
                        m.cylinders[i].radius,
                    );
                    if let Ok([a, b]) = lines {
                        proj[2 * i] = Some(a);
                        proj[2 * i + 1] = Some(b);
                    }
                }
                let a = observation::edges(
                    c.edge_gamma_rho,
                    c.edge_gamma_phi,
                    c.edge_max_cost,
                    &d.edges[ci],
                    &proj[..2 * m.cylinders.len()],
                );
                s.log_likelihood += a.log_likelihood;
                s.edges += a.associated as u16;
            }
            if !d.keypoints[ci].is_empty() {
                let pairs = d.keypoints[ci].iter().map(|&(i, uv, eta)| {
                    (uv, eta, k.project(&(cam_from_nb * f.keypoints[i as usize])).ok())
                });
                let a = observation::keypoints(c.keypoint_gamma, c.keypoint_max_cost, c.keypoint_combination, pairs);
                s.log_likelihood += a.log_likelihood;
                s.keypoints += a.associated as u16;
            }
        }
        s
    }
}
