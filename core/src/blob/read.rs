//! Checking and decoding a blob (the layout is in the module above).

use super::{Crc, OLDEST_VERSION, PREAMBLE, VERSION};
use crate::camera::{Camera, Intrinsics, Rig};
use crate::features::{Cylinder, Keypoint, PointFeature, ToolModel};
use crate::filter::{
    CameraDetections, Config, FeatureCombination, KeypointCombination, KeypointDetection, Mode, OwnedFrame, PerReading, Scene,
};
use crate::kinematics::{DhChain, DhJoint, JointKind, Kinematics, Link, MAX_JOINTS};
use crate::lumped::{CameraArm, Mount};
use crate::se3::Pose;
use crate::Real;
use heapless::Vec;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Why a blob was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlobError {
    /// Not a lumped blob of this version.
    Magic,
    /// It ends before its length or its structure says, or a count exceeds a capacity.
    Truncated,
    /// Bytes follow the blob's end ([`Blob::parse`]; a flash region is read
    /// with [`Blob::parse_prefix`]).
    TrailingBytes,
    /// The checksum does not match: the bytes were damaged.
    Checksum,
    /// A value is out of range (kind, link, mode, a setting) or a rotation is not unit.
    Invalid,
}

impl core::fmt::Display for BlobError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Magic => "not a lumped blob of version 5 to 9",
            Self::Truncated => "the blob ends early or a count exceeds a capacity",
            Self::TrailingBytes => "bytes follow the blob's end",
            Self::Checksum => "the blob's checksum does not match (damaged bytes)",
            Self::Invalid => "a value in the blob is out of range",
        })
    }
}

/// How far a stored unit vector or quaternion may be from norm 1 (the
/// rounding of an f64 one to f32 is about 1e-7).
const UNIT_TOLERANCE: f64 = 1e-5;

/// A cursor over the bytes.
#[derive(Debug, Clone, Copy)]
struct Reader<'a> {
    b: &'a [u8],
    /// Reals are `f64` (else `f32`).
    wide: bool,
    /// The blob's format version ([`OLDEST_VERSION`] to [`VERSION`]).
    version: u16,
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
    fn bytes<const K: usize>(&mut self) -> Result<[u8; K], BlobError> {
        let mut a = [0u8; K];
        a.copy_from_slice(self.take(K)?);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, BlobError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, BlobError> {
        Ok(u16::from_le_bytes(self.bytes()?))
    }
    fn u32(&mut self) -> Result<u32, BlobError> {
        Ok(u32::from_le_bytes(self.bytes()?))
    }
    fn u64(&mut self) -> Result<u64, BlobError> {
        Ok(u64::from_le_bytes(self.bytes()?))
    }
    fn count(&mut self) -> Result<usize, BlobError> {
        Ok(usize::from(self.u8()?))
    }
    fn flag(&mut self) -> Result<bool, BlobError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(BlobError::Invalid),
        }
    }
    fn time(&mut self) -> Result<f64, BlobError> {
        let x = f64::from_bits(self.u64()?);
        x.is_finite().then_some(x).ok_or(BlobError::Invalid)
    }
    /// A real that may be infinite, never NaN.
    fn bound<T: Real>(&mut self) -> Result<T, BlobError> {
        let x = if self.wide { f64::from_le_bytes(self.bytes()?) } else { f64::from(f32::from_le_bytes(self.bytes()?)) };
        (!x.is_nan()).then(|| T::of(x)).ok_or(BlobError::Invalid)
    }
    fn real<T: Real>(&mut self) -> Result<T, BlobError> {
        let x: T = self.bound()?;
        x.is_finite().then_some(x).ok_or(BlobError::Invalid)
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
        let t = self.vec3()?;
        let [w, x, y, z] = self.reals::<T, 4>()?;
        let q = Quaternion::new(w, x, y, z);
        if !((q.norm_squared() - T::one()).abs().to_f64() <= UNIT_TOLERANCE) {
            return Err(BlobError::Invalid);
        }
        // Not renormalised: the stored quaternion is the encoded pose's own.
        Ok(Isometry3::from_parts(Translation3::from(t), UnitQuaternion::new_unchecked(q)))
    }
    fn link(&mut self) -> Result<Link, BlobError> {
        // One signed byte: frames 0..=127 and the jaws (`Link::code`).
        Link::from_code(i32::from(self.u8()? as i8)).ok_or(BlobError::Invalid)
    }
    fn list<T: Real, const K: usize>(&mut self) -> Result<Vec<T, K>, BlobError> {
        let mut v = Vec::new();
        for _ in 0..self.count()? {
            v.push(self.real()?).map_err(|_| BlobError::Truncated)?;
        }
        Ok(v)
    }
    fn pairs<T: Real, const K: usize>(&mut self) -> Result<Vec<[T; 2], K>, BlobError> {
        let mut v = Vec::new();
        for _ in 0..self.count()? {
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
    scene: Reader<'a>,
    frames: Reader<'a>,
    frame_count: usize,
    cameras: usize,
}

impl<'a> Blob<'a> {
    /// Checks a whole blob once (length, checksum, scene, settings and every
    /// frame); `bytes` must be exactly the blob.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, BlobError> {
        let length = Self::preamble(bytes)?.0;
        if bytes.len() > length {
            return Err(BlobError::TrailingBytes);
        }
        Self::parse_prefix(bytes)
    }

    /// As [`parse`](Self::parse), for a blob at the start of `region` (a
    /// flash partition): what follows the blob's length is never read.
    pub fn parse_prefix(region: &'a [u8]) -> Result<Self, BlobError> {
        let (length, wide, version) = Self::preamble(region)?;
        let bytes = region.get(..length).ok_or(BlobError::Truncated)?;
        let (body, sum) = bytes.split_at(length - 4);
        let mut crc = Crc::new();
        crc.update(body);
        if crc.value().to_le_bytes() != sum {
            return Err(BlobError::Checksum);
        }
        let mut r = Reader { b: body.get(PREAMBLE..).ok_or(BlobError::Truncated)?, wide, version };
        let particles = usize::from(r.u16()?);
        let seed = r.u64()?;
        let scene = r;
        let s = read_scene::<f32>(&mut r)?;
        let mode = read_config::<f32>(&mut r)?.mode;
        let frame_count = usize::from(r.u16()?);
        let blob = Self { mode, particles, seed, scene, frames: r, frame_count, cameras: s.rig.cameras().len() };
        let mut frames = blob.frames::<f32>();
        for f in frames.by_ref() {
            f?;
        }
        if !frames.r.b.is_empty() {
            return Err(BlobError::TrailingBytes);
        }
        Ok(blob)
    }

    /// The length, the width of reals and the version the preamble gives,
    /// checked against the magic and the versions read.
    fn preamble(bytes: &[u8]) -> Result<(usize, bool, u16), BlobError> {
        let mut r = Reader { b: bytes, wide: false, version: VERSION };
        if r.take(4)? != b"LMPD" {
            return Err(BlobError::Magic);
        }
        let version = r.u16()?;
        if !(OLDEST_VERSION..=VERSION).contains(&version) {
            return Err(BlobError::Magic);
        }
        let wide = match r.u8()? {
            4 => false,
            8 => true,
            _ => return Err(BlobError::Invalid),
        };
        let length = usize::try_from(r.u32()?).map_err(|_| BlobError::Truncated)?;
        if length < PREAMBLE + 4 {
            return Err(BlobError::Invalid);
        }
        Ok((length, wide, version))
    }

    /// Whether the blob's reals are `f64` (it was encoded from an `f64`
    /// scene); else `f32`.
    pub fn is_wide(&self) -> bool {
        self.scene.wide
    }

    /// The scene in `T`.
    pub fn scene<T: Real>(&self) -> Result<Scene<T, DhChain<T>>, BlobError> {
        read_scene(&mut self.scene.clone())
    }

    /// The filter configuration in `T`.
    pub fn config<T: Real>(&self) -> Result<Config<T>, BlobError> {
        let mut r = self.scene;
        read_scene::<T>(&mut r)?;
        read_config(&mut r)
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frame_count
    }

    /// The frames, decoded one at a time.
    pub fn frames<T: Real>(&self) -> Frames<'a, T> {
        Frames { r: self.frames, left: self.frame_count, cameras: self.cameras, _t: core::marker::PhantomData }
    }
}

fn read_scene<T: Real>(r: &mut Reader<'_>) -> Result<Scene<T, DhChain<T>>, BlobError> {
    let robot = read_chain(r)?;
    let n_b = r.count()?;
    let mut model = ToolModel::new();
    for _ in 0..r.count()? {
        let p = PointFeature { link: r.link()?, position: r.vec3()? };
        model.add_point(p).map_err(|_| BlobError::Invalid)?;
    }
    for _ in 0..r.count()? {
        let c: Cylinder<T> = Cylinder { link: r.link()?, point: r.vec3()?, direction: r.vec3()?, radius: r.real()? };
        // Stored unit, taken as stored (`add_cylinder` would normalise it
        // again and could move its last bit).
        let unit = (c.direction.norm_squared() - T::one()).abs().to_f64() <= UNIT_TOLERANCE;
        if !unit || !(c.radius > T::zero()) {
            return Err(BlobError::Invalid);
        }
        model.cylinders.push(c).map_err(|_| BlobError::Truncated)?;
    }
    for _ in 0..r.count()? {
        let k = Keypoint { id: r.u32()?, link: r.link()?, position: r.vec3()? };
        model.add_keypoint(k).map_err(|_| BlobError::Invalid)?;
    }
    let mut rig = Rig::new();
    for _ in 0..r.count()? {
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

/// A DH chain: rows, jaw, limits, end-effector offset.
fn read_chain<T: Real>(r: &mut Reader<'_>) -> Result<DhChain<T>, BlobError> {
    let rows = r.count()?;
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
    if r.flag()? {
        robot = robot.with_symmetric_jaw();
    }
    if r.flag()? {
        let mut limits: Vec<(T, T), { MAX_JOINTS + 1 }> = Vec::new();
        for _ in 0..robot.reading_count() {
            let _ = limits.push((r.bound()?, r.bound()?));
        }
        robot = robot.with_limits(&limits).map_err(|_| BlobError::Invalid)?;
    }
    Ok(robot.with_end_effector(r.pose()?))
}

fn read_config<T: Real>(r: &mut Reader<'_>) -> Result<Config<T>, BlobError> {
    let mode = Mode::from_code(r.u8()?).ok_or(BlobError::Invalid)?;
    let resample_threshold = r.real()?;
    let lumped_init_std = r.reals()?;
    let lumped_walk_std = r.reals()?;
    let lists: [PerReading<T>; 5] = [r.list()?, r.list()?, r.list()?, r.list()?, r.list()?];
    let [joint_init_halfwidth, joint_walk_std, camera_joint_init_halfwidth, camera_joint_walk_std, camera_joint_noise_std] = lists;
    let [point_gamma, point_max_cost, edge_gamma_rho, edge_gamma_phi, edge_max_cost, keypoint_gamma, keypoint_max_cost, keypoint_std] =
        r.reals()?;
    let keypoint_combination = KeypointCombination::from_code(r.u8()?).ok_or(BlobError::Invalid)?;
    let feature_combination = FeatureCombination::from_code(r.u8()?).ok_or(BlobError::Invalid)?;
    let lost_after = r.u16()?;
    let max_stages = r.count()?;
    let stage_jitter = r.real()?;
    let init_tries = r.count()?;
    let step_tries = r.count()?;
    let noise_search = usize::from(r.u16()?);
    let reading_jump = [r.bound()?, r.bound()?];
    let frame_period = r.real()?;
    // Version 5 had no motion walk: its runs walked as the paper's (0).
    let joint_motion_walk = if r.version >= 6 { r.real()? } else { T::zero() };
    // Before version 7 every run drew from the plain walk.
    let guided_walk = if r.version >= 7 { r.flag()? } else { false };
    // Before version 8 the errors walked without bound.
    let joint_error_spread = if r.version >= 8 { r.real()? } else { T::zero() };
    // Before version 9 the Lumped Error walked as the paper's.
    let lumped_motion_walk = if r.version >= 9 { r.real()? } else { T::zero() };
    Ok(Config {
        mode,
        resample_threshold,
        lumped_init_std,
        lumped_walk_std,
        joint_init_halfwidth,
        joint_walk_std,
        camera_joint_init_halfwidth,
        camera_joint_walk_std,
        camera_joint_noise_std,
        joint_motion_walk,
        lumped_motion_walk,
        joint_error_spread,
        point_gamma,
        point_max_cost,
        edge_gamma_rho,
        edge_gamma_phi,
        edge_max_cost,
        keypoint_gamma,
        keypoint_max_cost,
        keypoint_std,
        keypoint_combination,
        feature_combination,
        lost_after,
        max_stages,
        stage_jitter,
        init_tries,
        step_tries,
        noise_search,
        guided_walk,
        threads: 1,
        reading_jump,
        frame_period,
    })
}

/// The frames of a blob.
#[derive(Debug, Clone)]
pub struct Frames<'a, T> {
    r: Reader<'a>,
    left: usize,
    cameras: usize,
    _t: core::marker::PhantomData<T>,
}

impl<T: Real> Frames<'_, T> {
    fn read(&mut self) -> Result<OwnedFrame<T>, BlobError> {
        let r = &mut self.r;
        let time = Some(r.time()?);
        let (joints, camera_joints) = (r.list()?, r.list()?);
        let mut f = OwnedFrame { joints, camera_joints, time, ..OwnedFrame::default() };
        // `cameras` is the rig's count, at most MAX_CAMERAS.
        for _ in 0..self.cameras {
            let mut c = CameraDetections { points: r.pairs()?, edges: r.pairs()?, ..CameraDetections::default() };
            for _ in 0..r.count()? {
                let id = r.u32()?;
                let [u, v, confidence] = r.reals::<T, 3>()?;
                let k = KeypointDetection { id, uv: [u, v], confidence };
                c.keypoints.push(k).map_err(|_| BlobError::Truncated)?;
            }
            f.cameras.push(c).map_err(|_| BlobError::Truncated)?;
        }
        Ok(f)
    }
}

impl<T: Real> Iterator for Frames<'_, T> {
    type Item = Result<OwnedFrame<T>, BlobError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let f = self.read();
        if f.is_err() {
            // One error ends the frames (the rest cannot be located).
            self.left = 0;
        }
        Some(f)
    }
}
