//! A compact binary form of a scene (stationary camera or camera on an
//! arm), its filter settings and a few frames, for firmware that keeps a
//! sequence in flash. The host tools write it from a FORMATS.md sequence
//! (`lumped_tools::blob`). Keypoints are not carried.
//!
//! Little-endian; every real an `f32` (but frame times, `f64`). In order:
//! `"LMPD"`, version `u16` (4);
//! mode `u8` (0 Lumped, 1 Lumped + joints, 2 All Unknowns), n_b `u8`,
//! particles `u16`, seed `u64`; the robot as a *chain*: row count `u8`, per
//! row kind `u8` (0 revolute, 1 prismatic) and alpha, a, theta, d, offset;
//! jaw `u8`; end-effector offset (16, row-major); points: count `u8`, per
//! point link `i8` (k >= 0 frame k, -1 / -2 jaws) and position (3);
//! cylinders: count `u8`, per cylinder link `i8`, point (3), direction (3),
//! radius; cameras: count `u8`, per camera width, height, fx, fy, cx, cy and
//! camera_from_rig (16); the mount `u8`: 0 and camera_from_base (16), or 1
//! and the camera arm as a chain, camera_from_last_link (16) and
//! camera_base_from_base (16); the settings: resample threshold, lumped init
//! std (6), lumped walk std (6), then as *lists* (count `u8` + values) the
//! joint init half-widths, joint walk std, camera-joint init half-widths,
//! camera-joint walk std and camera-joint noise std, point gamma, point
//! gate, edge gamma rho, edge gamma phi, edge gate, keypoint gamma,
//! keypoint clip, lost-after `u16`, max stages `u8`, stage jitter, init
//! tries `u8`, step tries `u8`, noise search `u8`, frame period, feature
//! combination `u8` (0 the paper's sum, 1 independent detections); then the
//! frame count `u16` and per frame its time (`f64`, s), the readings and the
//! camera-arm readings (lists) and, per camera, points and edges (each
//! count `u8` + 2 values per item).

use crate::camera::{Camera, Intrinsics, Rig, MAX_CAMERAS};
use crate::features::{Cylinder, PointFeature, ToolModel};
use crate::filter::{CameraObservations, Config, Mode, PerReading, Scene, MAX_DETECTIONS};
use crate::kinematics::{DhChain, DhJoint, JointKind, Link, MAX_JOINTS};
use crate::lumped::{CameraArm, Mount};
use crate::se3::{pose_from_rows, Pose};
use crate::Real;
use heapless::Vec;
use nalgebra::Vector3;

/// Why a blob was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlobError {
    /// Not a lumped blob of version 4.
    Magic,
    /// It ends early, or a count exceeds a capacity.
    Truncated,
    /// A value is out of range (kind, link, mode, a setting) or a matrix is not rigid.
    Invalid,
}

/// A cursor over the bytes.
#[derive(Debug, Clone, Copy)]
struct Reader<'a> {
    b: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], BlobError> {
        if self.b.len() < n {
            return Err(BlobError::Truncated);
        }
        let (h, t) = self.b.split_at(n);
        self.b = t;
        Ok(h)
    }
    fn u8(&mut self) -> Result<u8, BlobError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, BlobError> {
        let s = self.take(2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    fn u64(&mut self) -> Result<u64, BlobError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    fn time(&mut self) -> Result<f64, BlobError> {
        let x = f64::from_bits(self.u64()?);
        if x.is_finite() {
            Ok(x)
        } else {
            Err(BlobError::Invalid)
        }
    }
    fn real<T: Real>(&mut self) -> Result<T, BlobError> {
        let s = self.take(4)?;
        let x = f32::from_le_bytes([s[0], s[1], s[2], s[3]]);
        if x.is_finite() {
            Ok(T::of(x as f64))
        } else {
            Err(BlobError::Invalid)
        }
    }
    fn reals<T: Real, const K: usize>(&mut self) -> Result<[T; K], BlobError> {
        let mut a = [T::zero(); K];
        for x in a.iter_mut() {
            *x = self.real()?;
        }
        Ok(a)
    }
    fn vec3<T: Real>(&mut self) -> Result<Vector3<T>, BlobError> {
        Ok(Vector3::from(self.reals::<T, 3>()?))
    }
    fn pose<T: Real>(&mut self) -> Result<Pose<T>, BlobError> {
        let v = self.reals::<T, 16>()?;
        let rows = [0, 1, 2, 3].map(|r| [v[4 * r], v[4 * r + 1], v[4 * r + 2], v[4 * r + 3]]);
        pose_from_rows(&rows).map_err(|_| BlobError::Invalid)
    }
    fn link(&mut self) -> Result<Link, BlobError> {
        // One signed byte: frames 0..=127 and the jaws (`Link::code`).
        Link::from_code(i32::from(self.u8()? as i8)).ok_or(BlobError::Invalid)
    }
    fn list<T: Real, const K: usize>(&mut self) -> Result<Vec<T, K>, BlobError> {
        let n = self.u8()? as usize;
        let mut v = Vec::new();
        for _ in 0..n {
            v.push(self.real()?).map_err(|_| BlobError::Truncated)?;
        }
        Ok(v)
    }
    fn pairs<T: Real>(&mut self) -> Result<Vec<[T; 2], MAX_DETECTIONS>, BlobError> {
        let n = self.u8()? as usize;
        let mut v = Vec::new();
        for _ in 0..n {
            v.push(self.reals::<T, 2>()?).map_err(|_| BlobError::Truncated)?;
        }
        Ok(v)
    }
}

/// A checked blob: its run settings, the scene and configuration (decoded
/// on demand, in any precision), and its frames.
#[derive(Debug, Clone, Copy)]
pub struct Blob<'a> {
    /// The configuration to run.
    pub mode: Mode,
    /// Particles to use.
    pub particles: usize,
    /// RNG seed.
    pub seed: u64,
    n_b: usize,
    scene: Reader<'a>,
    frames: Reader<'a>,
    frame_count: usize,
    cameras: usize,
}

impl<'a> Blob<'a> {
    /// Checks the whole blob once (scene, settings and every frame).
    pub fn parse(bytes: &'a [u8]) -> Result<Self, BlobError> {
        let mut r = Reader { b: bytes };
        if r.take(4)? != b"LMPD" || r.u16()? != 4 {
            return Err(BlobError::Magic);
        }
        let mode = Mode::from_code(r.u8()?).ok_or(BlobError::Invalid)?;
        let n_b = r.u8()? as usize;
        let particles = r.u16()? as usize;
        let seed = r.u64()?;
        let scene = r;
        let s = read_scene::<f32>(&mut r, n_b)?;
        read_config::<f32>(&mut r, mode)?;
        let frame_count = r.u16()? as usize;
        let blob = Self { mode, particles, seed, n_b, scene, frames: r, frame_count, cameras: s.rig.cameras().len() };
        for f in blob.frames::<f32>() {
            f?;
        }
        Ok(blob)
    }

    /// The scene in `T`.
    pub fn scene<T: Real>(&self) -> Result<Scene<T, DhChain<T>>, BlobError> {
        read_scene(&mut self.scene.clone(), self.n_b)
    }

    /// The filter configuration in `T`.
    pub fn config<T: Real>(&self) -> Result<Config<T>, BlobError> {
        let mut r = self.scene;
        read_scene::<T>(&mut r, self.n_b)?;
        read_config(&mut r, self.mode)
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frame_count
    }

    /// The frames, decoded one at a time into fixed-size buffers.
    pub fn frames<T: Real>(&self) -> Frames<'a, T> {
        Frames { r: self.frames, left: self.frame_count, cameras: self.cameras, _t: core::marker::PhantomData }
    }
}

fn read_scene<T: Real>(r: &mut Reader<'_>, n_b: usize) -> Result<Scene<T, DhChain<T>>, BlobError> {
    let robot = read_chain(r)?;
    let mut model = ToolModel::new();
    for _ in 0..r.u8()? {
        let p = PointFeature { link: r.link()?, position: r.vec3()? };
        model.add_point(p).map_err(|_| BlobError::Invalid)?;
    }
    for _ in 0..r.u8()? {
        let c = Cylinder { link: r.link()?, point: r.vec3()?, direction: r.vec3()?, radius: r.real()? };
        model.add_cylinder(c).map_err(|_| BlobError::Invalid)?;
    }
    let mut rig = Rig::new();
    for _ in 0..r.u8()? {
        let [width, height, fx, fy, cx, cy] = r.reals::<T, 6>()?;
        let cam = Camera { intrinsics: Intrinsics { width, height, fx, fy, cx, cy }, camera_from_rig: r.pose()? };
        rig.add(cam).map_err(|_| BlobError::Invalid)?;
    }
    let mount = match r.u8()? {
        0 => Mount::Stationary { camera_from_base: r.pose()? },
        1 => Mount::OnArm(CameraArm {
            arm: read_chain(r)?,
            camera_from_last_link: r.pose()?,
            camera_base_from_base: r.pose()?,
        }),
        _ => return Err(BlobError::Invalid),
    };
    Ok(Scene { robot, model, rig, mount, n_b })
}

/// A DH chain: rows, jaw, end-effector offset.
fn read_chain<T: Real>(r: &mut Reader<'_>) -> Result<DhChain<T>, BlobError> {
    let rows = r.u8()? as usize;
    if rows > MAX_JOINTS {
        return Err(BlobError::Truncated);
    }
    let mut dh: Vec<DhJoint<T>, MAX_JOINTS> = Vec::new();
    for _ in 0..rows {
        let kind = match r.u8()? {
            0 => JointKind::Revolute,
            1 => JointKind::Prismatic,
            _ => return Err(BlobError::Invalid),
        };
        let [alpha, a, theta, d, offset] = r.reals::<T, 5>()?;
        let _ = dh.push(DhJoint { kind, alpha, a, theta, d, offset });
    }
    let mut robot = DhChain::new(&dh).map_err(|_| BlobError::Invalid)?;
    if r.u8()? == 1 {
        robot = robot.with_symmetric_jaw();
    }
    Ok(robot.with_end_effector(r.pose()?))
}

fn read_config<T: Real>(r: &mut Reader<'_>, mode: Mode) -> Result<Config<T>, BlobError> {
    let mut c = Config::<T>::paper_dvrk(mode);
    c.resample_threshold = r.real()?;
    c.lumped_init_std = r.reals()?;
    c.lumped_walk_std = r.reals()?;
    c.joint_init_halfwidth = r.list()?;
    c.joint_walk_std = r.list()?;
    c.camera_joint_init_halfwidth = r.list()?;
    c.camera_joint_walk_std = r.list()?;
    c.camera_joint_noise_std = r.list()?;
    [c.point_gamma, c.point_max_cost, c.edge_gamma_rho, c.edge_gamma_phi, c.edge_max_cost, c.keypoint_gamma, c.keypoint_max_cost] =
        r.reals()?;
    c.lost_after = r.u16()?;
    c.max_stages = r.u8()? as usize;
    c.stage_jitter = r.real()?;
    c.init_tries = r.u8()? as usize;
    c.step_tries = r.u8()? as usize;
    c.noise_search = r.u8()? as usize;
    c.frame_period = r.real()?;
    c.feature_combination = crate::FeatureCombination::from_code(r.u8()?).ok_or(BlobError::Invalid)?;
    Ok(c)
}

/// One decoded frame.
#[derive(Debug, Clone)]
pub struct BlobFrame<T> {
    /// The readings.
    pub joints: PerReading<T>,
    /// The camera arm's readings (empty for a stationary camera).
    pub camera_joints: PerReading<T>,
    /// Point detections per camera.
    pub points: [Vec<[T; 2], MAX_DETECTIONS>; MAX_CAMERAS],
    /// Hough lines per camera.
    pub edges: [Vec<[T; 2], MAX_DETECTIONS>; MAX_CAMERAS],
    /// Cameras in use.
    pub cameras: usize,
    /// The frame's time (s).
    pub time: Option<f64>,
}

impl<T: Real> BlobFrame<T> {
    /// The observations for [`crate::Frame`].
    pub fn observations(&self) -> Vec<CameraObservations<'_, T>, MAX_CAMERAS> {
        let lists = self.points.iter().zip(&self.edges).take(self.cameras);
        crate::bounded::collect(lists.map(|(points, edges)| CameraObservations { points, edges, keypoints: &[] }))
    }
}

/// The frames of a blob.
#[derive(Debug, Clone)]
pub struct Frames<'a, T> {
    r: Reader<'a>,
    left: usize,
    cameras: usize,
    _t: core::marker::PhantomData<T>,
}

impl<T: Real> Iterator for Frames<'_, T> {
    type Item = Result<BlobFrame<T>, BlobError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let mut read = || -> Result<BlobFrame<T>, BlobError> {
            let time = Some(self.r.time()?);
            let joints = self.r.list()?;
            let camera_joints = self.r.list()?;
            let mut f =
                BlobFrame { joints, camera_joints, points: Default::default(), edges: Default::default(), cameras: self.cameras, time };
            // `cameras` is the rig's count, at most MAX_CAMERAS.
            for (points, edges) in f.points.iter_mut().zip(f.edges.iter_mut()).take(self.cameras) {
                *points = self.r.pairs()?;
                *edges = self.r.pairs()?;
            }
            Ok(f)
        };
        Some(read())
    }
}
