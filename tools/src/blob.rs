//! Writes the compact binary form of `lumped::blob` from a FORMATS.md
//! sequence (stationary camera), for firmware to keep in flash.

use crate::format::{FormatError, LinkRef, Rows, Sequence};
use lumped::{JointKind, Mode};

fn err(field: &str, message: &str) -> FormatError {
    FormatError { line: 1, field: field.into(), message: message.into() }
}

struct Out(Vec<u8>);

impl Out {
    fn u8(&mut self, x: usize, field: &str) -> Result<(), FormatError> {
        let v = u8::try_from(x).map_err(|_| err(field, "more than 255 entries"))?;
        self.0.push(v);
        Ok(())
    }
    fn f(&mut self, x: f64) {
        self.0.extend_from_slice(&(x as f32).to_le_bytes());
    }
    fn fs(&mut self, xs: &[f64]) {
        for &x in xs {
            self.f(x);
        }
    }
    fn rows(&mut self, m: &Rows) {
        for r in m {
            self.fs(r);
        }
    }
    fn list(&mut self, xs: &[f64], field: &str) -> Result<(), FormatError> {
        self.u8(xs.len(), field)?;
        self.fs(xs);
        Ok(())
    }
    fn pairs(&mut self, xs: &[[f64; 2]], field: &str) -> Result<(), FormatError> {
        self.u8(xs.len(), field)?;
        for p in xs {
            self.fs(p);
        }
        Ok(())
    }
    fn link(&mut self, l: &LinkRef, field: &str) -> Result<(), FormatError> {
        let code: i8 = match l {
            LinkRef::Index(k) => i8::try_from(*k).map_err(|_| err(field, "link out of range"))?,
            LinkRef::Name(n) if n == "jaw_left" => -1,
            LinkRef::Name(n) if n == "jaw_right" => -2,
            LinkRef::Name(n) => return Err(err(field, &format!("unknown link {n:?}"))),
        };
        self.0.push(code as u8);
        Ok(())
    }
}

/// The blob of the first `frames` frames of a stationary-camera sequence,
/// run in `mode` with `particles` particles and `seed`.
pub fn encode(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<Vec<u8>, FormatError> {
    let h = &seq.header;
    let camera_from_base = h.camera_from_base.as_ref().ok_or_else(|| err("camera_from_base", "the blob holds stationary-camera scenes only"))?;
    let config = seq.config::<f64>(mode)?;
    // Validate the scene as the tracker will see it.
    seq.scene::<f64>()?;
    let mut o = Out(b"LMPD".to_vec());
    o.0.extend_from_slice(&1u16.to_le_bytes());
    o.0.push(match mode {
        Mode::Lumped => 0,
        Mode::LumpedJoints => 1,
        Mode::AllUnknowns => 2,
    });
    o.u8(h.n_b, "n_b")?;
    o.0.extend_from_slice(&particles.to_le_bytes());
    o.0.extend_from_slice(&seed.to_le_bytes());
    let robot = h.robot.chain::<f64>(1, "robot")?;
    o.u8(robot.rows().len(), "robot.joints")?;
    for r in robot.rows() {
        o.0.push(u8::from(r.kind == JointKind::Prismatic));
        o.fs(&[r.alpha, r.a, r.theta, r.d, r.offset]);
    }
    o.0.push(u8::from(h.robot.gripper.is_some()));
    let identity = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    o.rows(h.robot.end_effector.as_ref().map_or(&identity, |e| &e.offset));
    o.u8(h.robot.points.len(), "robot.points")?;
    for p in &h.robot.points {
        o.link(&p.link, "robot.points.link")?;
        o.fs(&p.position);
    }
    o.u8(h.robot.cylinders.len(), "robot.cylinders")?;
    for c in &h.robot.cylinders {
        o.link(&c.link, "robot.cylinders.link")?;
        o.fs(&c.point);
        o.fs(&c.direction);
        o.f(c.radius);
    }
    o.u8(h.cameras.len(), "cameras")?;
    for c in &h.cameras {
        o.fs(&[c.width, c.height, c.fx, c.fy, c.cx, c.cy]);
        o.rows(&c.camera_from_rig);
    }
    o.rows(camera_from_base);
    o.f(config.resample_threshold);
    o.fs(&config.lumped_init_std);
    o.fs(&config.lumped_walk_std);
    o.list(&config.joint_init_halfwidth, "filter.joint_init_halfwidth")?;
    o.list(&config.joint_walk_std, "filter.joint_walk_std")?;
    o.fs(&[
        config.point_gamma,
        config.point_max_cost,
        config.edge_gamma_rho,
        config.edge_gamma_phi,
        config.edge_max_cost,
        config.keypoint_gamma,
        config.keypoint_max_cost,
    ]);
    o.0.extend_from_slice(&config.lost_after.to_le_bytes());
    o.u8(config.max_stages, "max_stages")?;
    o.f(config.stage_jitter);
    o.u8(config.init_tries, "init_tries")?;
    o.u8(config.step_tries, "step_tries")?;
    let n = frames.min(seq.frames.len());
    o.0.extend_from_slice(&u16::try_from(n).map_err(|_| err("frames", "more than 65535 frames"))?.to_le_bytes());
    for f in &seq.frames[..n] {
        o.list(&f.joints, "joints")?;
        for c in 0..h.cameras.len() {
            o.pairs(f.points.get(c).map_or(&[][..], |v| v), "points")?;
            o.pairs(f.edges.get(c).map_or(&[][..], |v| v), "edges")?;
        }
    }
    Ok(o.0)
}
