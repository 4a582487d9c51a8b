//! Writing a blob from the core's scene, settings and frames (the layout is
//! in the module above), into any byte sink, without allocating.

use super::{Crc, PREAMBLE, VERSION};
use crate::filter::{Config, OwnedFrame, Scene};
use crate::kinematics::{DhChain, JointKind, Kinematics, Link};
use crate::lumped::Mount;
use crate::se3::Pose;
use crate::Real;

/// Why a run could not be encoded; the `&str` names the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// More entries than the format's count holds (255 per list, 65535
    /// frames or particles, a seed is any `u64`), or a number of cameras
    /// that is not the rig's.
    TooMany(&'static str),
    /// A value the format cannot hold: NaN, a finite value beyond `f32`'s
    /// range, an infinite one where only a bound may be, a link past frame 127.
    NotRepresentable(&'static str),
    /// The sink has no room left.
    Full,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooMany(field) => write!(f, "{field}: more entries than the blob holds"),
            Self::NotRepresentable(field) => write!(f, "{field}: a value the blob cannot hold (f32, finite)"),
            Self::Full => f.write_str("the output buffer is full"),
        }
    }
}

/// Where the bytes go.
pub trait Sink {
    /// Appends `bytes`, or [`EncodeError::Full`].
    fn put(&mut self, bytes: &[u8]) -> Result<(), EncodeError>;
}

/// A fixed buffer filled from its start.
#[derive(Debug)]
pub struct SliceSink<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> SliceSink<'a> {
    /// An empty sink over `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, len: 0 }
    }

    /// The bytes written.
    pub fn written(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }
}

impl Sink for SliceSink<'_> {
    fn put(&mut self, bytes: &[u8]) -> Result<(), EncodeError> {
        let end = self.len.checked_add(bytes.len()).ok_or(EncodeError::Full)?;
        let dst = self.buf.get_mut(self.len..end).ok_or(EncodeError::Full)?;
        dst.copy_from_slice(bytes);
        self.len = end;
        Ok(())
    }
}

#[cfg(feature = "alloc")]
impl Sink for alloc::vec::Vec<u8> {
    fn put(&mut self, bytes: &[u8]) -> Result<(), EncodeError> {
        self.extend_from_slice(bytes);
        Ok(())
    }
}

/// Counts the bytes (the first of [`encode`]'s two passes) or forwards them
/// with their checksum.
struct Out<'s, S> {
    sink: Option<&'s mut S>,
    len: usize,
    crc: Crc,
    /// Reals as `f64` (else `f32`).
    wide: bool,
}

impl<S: Sink> Out<'_, S> {
    fn put(&mut self, bytes: &[u8]) -> Result<(), EncodeError> {
        self.len += bytes.len();
        self.crc.update(bytes);
        match &mut self.sink {
            Some(s) => s.put(bytes),
            None => Ok(()),
        }
    }
    fn u8(&mut self, x: u8) -> Result<(), EncodeError> {
        self.put(&[x])
    }
    fn count(&mut self, n: usize, field: &'static str) -> Result<(), EncodeError> {
        self.u8(u8::try_from(n).map_err(|_| EncodeError::TooMany(field))?)
    }
    fn u16(&mut self, n: usize, field: &'static str) -> Result<(), EncodeError> {
        self.put(&u16::try_from(n).map_err(|_| EncodeError::TooMany(field))?.to_le_bytes())
    }
    /// A real that may be infinite (a bound), never NaN (nor beyond f32's
    /// range when finite, in an f32 blob).
    fn bound<T: Real>(&mut self, x: T, field: &'static str) -> Result<(), EncodeError> {
        let (x64, x32) = (x.to_f64(), x.to_f64() as f32);
        if x64.is_nan() || (!self.wide && x64.is_finite() && !x32.is_finite()) {
            return Err(EncodeError::NotRepresentable(field));
        }
        if self.wide {
            self.put(&x64.to_le_bytes())
        } else {
            self.put(&x32.to_le_bytes())
        }
    }
    fn real<T: Real>(&mut self, x: T, field: &'static str) -> Result<(), EncodeError> {
        if !x.is_finite() {
            return Err(EncodeError::NotRepresentable(field));
        }
        self.bound(x, field)
    }
    fn reals<T: Real>(&mut self, xs: &[T], field: &'static str) -> Result<(), EncodeError> {
        xs.iter().try_for_each(|&x| self.real(x, field))
    }
    fn list<T: Real>(&mut self, xs: &[T], field: &'static str) -> Result<(), EncodeError> {
        self.count(xs.len(), field)?;
        self.reals(xs, field)
    }
    fn pairs<T: Real>(&mut self, xs: &[[T; 2]], field: &'static str) -> Result<(), EncodeError> {
        self.count(xs.len(), field)?;
        xs.iter().try_for_each(|p| self.reals(p, field))
    }
    fn pose<T: Real>(&mut self, p: &Pose<T>, field: &'static str) -> Result<(), EncodeError> {
        let q = p.rotation.quaternion();
        self.reals(p.translation.vector.as_slice(), field)?;
        self.reals(&[q.w, q.i, q.j, q.k], field)
    }
    fn link(&mut self, l: Link, field: &'static str) -> Result<(), EncodeError> {
        let code = i8::try_from(l.code()).map_err(|_| EncodeError::NotRepresentable(field))?;
        self.put(&code.to_le_bytes())
    }
    fn chain<T: Real>(&mut self, c: &DhChain<T>, field: &'static str) -> Result<(), EncodeError> {
        self.count(c.rows().len(), field)?;
        for r in c.rows() {
            self.u8(u8::from(r.kind == JointKind::Prismatic))?;
            self.reals(&[r.alpha, r.a, r.theta, r.d, r.offset], field)?;
        }
        self.u8(u8::from(c.has_symmetric_jaw()))?;
        let limited = (0..c.reading_count()).any(|k| c.reading_limits(k).is_some());
        self.u8(u8::from(limited))?;
        if limited {
            for k in 0..c.reading_count() {
                let inf = T::of(f64::INFINITY);
                let (lo, hi) = c.reading_limits(k).unwrap_or((-inf, inf));
                self.bound(lo, field)?;
                self.bound(hi, field)?;
            }
        }
        self.pose(&c.end_effector_offset(), field)
    }

    fn scene<T: Real>(&mut self, s: &Scene<T, DhChain<T>>) -> Result<(), EncodeError> {
        self.chain(&s.robot, "robot")?;
        self.count(s.n_b, "n_b")?;
        let m = &s.model;
        self.count(m.points.len(), "points")?;
        for p in &m.points {
            self.link(p.link, "points.link")?;
            self.reals(p.position.as_slice(), "points.position")?;
        }
        self.count(m.cylinders.len(), "cylinders")?;
        for c in &m.cylinders {
            self.link(c.link, "cylinders.link")?;
            self.reals(c.point.as_slice(), "cylinders.point")?;
            self.reals(c.direction.as_slice(), "cylinders.direction")?;
            self.real(c.radius, "cylinders.radius")?;
        }
        self.count(m.keypoints.len(), "keypoints")?;
        for k in &m.keypoints {
            self.put(&k.id.to_le_bytes())?;
            self.link(k.link, "keypoints.link")?;
            self.reals(k.position.as_slice(), "keypoints.position")?;
        }
        self.count(s.rig.cameras().len(), "cameras")?;
        for c in s.rig.cameras() {
            let i = &c.intrinsics;
            self.reals(&[i.width, i.height, i.fx, i.fy, i.cx, i.cy], "cameras.intrinsics")?;
            self.pose(&c.camera_from_rig, "cameras.camera_from_rig")?;
        }
        match &s.mount {
            Mount::Stationary { camera_from_base } => {
                self.u8(0)?;
                self.pose(camera_from_base, "camera_from_base")
            }
            Mount::OnArm(a) => {
                self.u8(1)?;
                self.chain(&a.arm, "camera_arm")?;
                self.pose(&a.camera_from_last_link, "camera_arm.camera_from_last_link")?;
                self.pose(&a.camera_base_from_base, "camera_base_from_base")
            }
        }
    }

    fn config<T: Real>(&mut self, c: &Config<T>) -> Result<(), EncodeError> {
        self.u8(c.mode.code())?;
        self.real(c.resample_threshold, "resample_threshold")?;
        self.reals(&c.lumped_init_std, "lumped_init_std")?;
        self.reals(&c.lumped_walk_std, "lumped_walk_std")?;
        self.list(&c.joint_init_halfwidth, "joint_init_halfwidth")?;
        self.list(&c.joint_walk_std, "joint_walk_std")?;
        self.list(&c.camera_joint_init_halfwidth, "camera_joint_init_halfwidth")?;
        self.list(&c.camera_joint_walk_std, "camera_joint_walk_std")?;
        self.list(&c.camera_joint_noise_std, "camera_joint_noise_std")?;
        let gains = [
            c.point_gamma,
            c.point_max_cost,
            c.edge_gamma_rho,
            c.edge_gamma_phi,
            c.edge_max_cost,
            c.keypoint_gamma,
            c.keypoint_max_cost,
            c.keypoint_std,
        ];
        self.reals(&gains, "gains")?;
        self.u8(c.keypoint_combination.code())?;
        self.u8(c.feature_combination.code())?;
        self.put(&c.lost_after.to_le_bytes())?;
        self.count(c.max_stages, "max_stages")?;
        self.real(c.stage_jitter, "stage_jitter")?;
        self.count(c.init_tries, "init_tries")?;
        self.count(c.step_tries, "step_tries")?;
        self.u16(c.noise_search, "noise_search")?;
        self.bound(c.reading_jump[0], "reading_jump")?;
        self.bound(c.reading_jump[1], "reading_jump")?;
        self.real(c.frame_period, "frame_period")?;
        self.real(c.joint_motion_walk, "joint_motion_walk")?;
        self.u8(u8::from(c.guided_walk))?;
        self.real(c.joint_error_spread, "joint_error_spread")?;
        self.real(c.lumped_motion_walk, "lumped_motion_walk")
    }

    fn frame<T: Real>(&mut self, f: &OwnedFrame<T>, cameras: usize) -> Result<(), EncodeError> {
        let t = f.time.ok_or(EncodeError::NotRepresentable("t"))?;
        if !t.is_finite() {
            return Err(EncodeError::NotRepresentable("t"));
        }
        self.put(&t.to_le_bytes())?;
        self.list(&f.joints, "joints")?;
        self.list(&f.camera_joints, "camera_joints")?;
        // One list set per camera of the rig: a frame with fewer saw
        // nothing in the rest (as a step reads it), one with more is refused.
        if f.cameras.len() > cameras {
            return Err(EncodeError::TooMany("frame cameras"));
        }
        for c in 0..cameras {
            let d = f.cameras.get(c);
            self.pairs(d.map_or(&[][..], |d| &d.points), "points")?;
            self.pairs(d.map_or(&[][..], |d| &d.edges), "edges")?;
            let k = d.map_or(&[][..], |d| &d.keypoints);
            self.count(k.len(), "keypoints")?;
            for k in k {
                self.put(&k.id.to_le_bytes())?;
                self.reals(&[k.uv[0], k.uv[1], k.confidence], "keypoints")?;
            }
        }
        Ok(())
    }

    /// Everything after the length, in order.
    fn body<'f, T: Real + 'f>(
        &mut self,
        scene: &Scene<T, DhChain<T>>,
        config: &Config<T>,
        particles: usize,
        seed: u64,
        frames: impl Iterator<Item = &'f OwnedFrame<T>>,
        frame_count: usize,
    ) -> Result<(), EncodeError> {
        self.u16(particles, "particles")?;
        self.put(&seed.to_le_bytes())?;
        self.scene(scene)?;
        self.config(config)?;
        self.u16(frame_count, "frames")?;
        let cameras = scene.rig.cameras().len();
        frames.into_iter().try_for_each(|f| self.frame(f, cameras))
    }
}

/// Writes the blob of a run: `scene`, `config` (its `threads` is not
/// carried), `particles` and `seed`, and `frames` (each with a time), to
/// `sink`; returns the blob's length. Reals are written in `T`'s width, so
/// the scene, configuration and frames decode to themselves bit for bit in
/// `T` (`Blob::scene::<T>`, `Blob::config::<T>`, with `threads` 1); an
/// `f32` blob is half the size, for firmware that tracks in `f32`.
/// Nothing is checked that a tracker checks at set-up: encode what a
/// tracker accepted. Two passes over `frames` (the length comes first).
pub fn encode<'f, T: Real + 'f, I>(
    scene: &Scene<T, DhChain<T>>,
    config: &Config<T>,
    particles: usize,
    seed: u64,
    frames: I,
    sink: &mut impl Sink,
) -> Result<usize, EncodeError>
where
    I: Iterator<Item = &'f OwnedFrame<T>> + Clone,
{
    let frame_count = frames.clone().count();
    let wide = core::mem::size_of::<T>() > 4;
    let mut count = Out::<SliceSink<'_>> { sink: None, len: PREAMBLE, crc: Crc::new(), wide };
    count.body(scene, config, particles, seed, frames.clone(), frame_count)?;
    let length = count.len + 4;
    let mut out = Out { sink: Some(sink), len: 0, crc: Crc::new(), wide };
    out.put(b"LMPD")?;
    out.put(&VERSION.to_le_bytes())?;
    out.u8(if wide { 8 } else { 4 })?;
    out.put(&u32::try_from(length).map_err(|_| EncodeError::TooMany("blob length"))?.to_le_bytes())?;
    out.body(scene, config, particles, seed, frames, frame_count)?;
    let crc = out.crc.value();
    out.put(&crc.to_le_bytes())?;
    Ok(out.len)
}
