//! Writes the compact binary form of `lumped::blob` from a FORMATS.md
//! sequence (stationary camera or camera on an arm; no keypoints), for
//! firmware to keep in flash.

use crate::format::{FormatError, LinkRef, RobotDescription, Rows, Sequence, IDENTITY};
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
        self.0.push(link_code(l, field)? as u8);
        Ok(())
    }
    /// A DH chain: rows, jaw, end-effector offset.
    fn chain(&mut self, d: &RobotDescription, field: &str) -> Result<(), FormatError> {
        let robot = d.chain::<f64>(1, field)?;
        self.u8(robot.rows().len(), field)?;
        for r in robot.rows() {
            self.0.push(u8::from(r.kind == JointKind::Prismatic));
            self.fs(&[r.alpha, r.a, r.theta, r.d, r.offset]);
        }
        self.0.push(u8::from(d.gripper.is_some()));
        self.rows(d.end_effector.as_ref().map_or(&IDENTITY, |e| &e.offset));
        Ok(())
    }
}

/// A link as the blob numbers it (`Link::code`, in one signed byte).
fn link_code(l: &LinkRef, field: &str) -> Result<i8, FormatError> {
    let link = lumped_formats::format::link(l, 1, field)?;
    i8::try_from(link.code()).map_err(|_| err(field, "link out of range"))
}

/// The blob of the first `frames` frames of a sequence without keypoints,
/// run in `mode` with `particles` particles and `seed`.
pub fn encode(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<Vec<u8>, FormatError> {
    let h = &seq.header;
    if !h.robot.keypoints.is_empty() {
        return Err(err("robot.keypoints", "the blob carries no keypoints"));
    }
    let config = seq.config::<f64>(mode)?;
    // Validate the scene as the tracker will see it.
    seq.scene::<f64>()?;
    let mut o = Out(b"LMPD".to_vec());
    o.0.extend_from_slice(&4u16.to_le_bytes());
    o.0.push(mode.code());
    o.u8(h.n_b, "n_b")?;
    o.0.extend_from_slice(&particles.to_le_bytes());
    o.0.extend_from_slice(&seed.to_le_bytes());
    o.chain(&h.robot, "robot")?;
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
    // `seq.scene` checked that exactly one mount is given.
    match (&h.camera_from_base, &h.camera_arm, &h.camera_base_from_base) {
        (Some(m), _, _) => {
            o.0.push(0);
            o.rows(m);
        }
        (None, Some(a), Some(b)) => {
            o.0.push(1);
            o.chain(&a.robot, "camera_arm.robot")?;
            o.rows(&a.camera_from_last_link);
            o.rows(b);
        }
        _ => return Err(err("camera_from_base", "no camera mount")),
    }
    o.f(config.resample_threshold);
    o.fs(&config.lumped_init_std);
    o.fs(&config.lumped_walk_std);
    o.list(&config.joint_init_halfwidth, "filter.joint_init_halfwidth")?;
    o.list(&config.joint_walk_std, "filter.joint_walk_std")?;
    o.list(&config.camera_joint_init_halfwidth, "filter.camera_joint_init_halfwidth")?;
    o.list(&config.camera_joint_walk_std, "filter.camera_joint_walk_std")?;
    o.list(&config.camera_joint_noise_std, "filter.camera_joint_noise_std")?;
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
    o.u8(config.noise_search, "noise_search")?;
    o.f(config.frame_period);
    o.0.push(config.feature_combination.code());
    let n = frames.min(seq.frames.len());
    o.0.extend_from_slice(&u16::try_from(n).map_err(|_| err("frames", "more than 65535 frames"))?.to_le_bytes());
    for f in &seq.frames[..n] {
        o.0.extend_from_slice(&f.t.to_le_bytes());
        o.list(&f.joints, "joints")?;
        o.list(&f.camera_joints, "camera_joints")?;
        for c in 0..h.cameras.len() {
            o.pairs(f.points.get(c).map_or(&[][..], |v| v), "points")?;
            o.pairs(f.edges.get(c).map_or(&[][..], |v| v), "edges")?;
        }
    }
    Ok(o.0)
}

/// A real as the blob stores it (f32), written as a C `double` literal that
/// parses back to exactly that value.
fn c_real(x: f64) -> String {
    format!("{:?}", x as f32 as f64)
}

/// A frame time as the blob stores it (f64), exactly.
fn c_time(t: f64) -> String {
    format!("{t:?}")
}

fn c_reals(xs: &[f64]) -> String {
    xs.iter().map(|&x| c_real(x)).collect::<Vec<_>>().join(", ")
}

fn c_rows(m: &Rows) -> String {
    c_reals(&m.iter().flatten().copied().collect::<Vec<_>>())
}

/// The same scene, settings and frames as [`encode`] writes, as C source
/// for firmware that links the C ABI (`lumped.h`): a `LumpedSetup`
/// (`seq_setup`), a `seq_config(LumpedConfig *)` that sets every setting
/// the blob carries, and `seq_frames[SEQ_FRAMES]`. Every real is rounded to
/// f32 as in the blob, so that both encodings give the tracker the same inputs.
pub fn c_source(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<String, FormatError> {
    use std::fmt::Write;
    let h = &seq.header;
    let camera_from_base = h.camera_from_base.as_ref().ok_or_else(|| err("camera_from_base", "stationary-camera scenes only"))?;
    // The same run as the blob's: refuse what `encode` refuses (it is
    // cheap, so it is simply run).
    encode(seq, mode, particles, seed, frames)?;
    let config = seq.config::<f64>(mode)?;
    let robot = h.robot.chain::<f64>(1, "robot")?;
    let n = frames.min(seq.frames.len());
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "/* Generated by lumped_tools::blob::c_source: the first {n} frames of a FORMATS.md sequence. */");
    let _ = writeln!(w, "#include \"lumped.h\"\n");
    let _ = writeln!(w, "#define SEQ_MODE {}\n#define SEQ_PARTICLES {particles}u\n#define SEQ_SEED {seed}ull\n#define SEQ_FRAMES {n}\n", mode.code());
    let _ = writeln!(w, "static const LumpedDhRow seq_rows[] = {{");
    for r in robot.rows() {
        let kind = u8::from(r.kind == JointKind::Prismatic);
        let _ = writeln!(w, "    {{{kind}, {}}},", c_reals(&[r.alpha, r.a, r.theta, r.d, r.offset]));
    }
    let _ = writeln!(w, "}};");
    let ee = h.robot.end_effector.as_ref().map_or(&IDENTITY, |e| &e.offset);
    let _ = writeln!(w, "static const double seq_end_effector[16] = {{{}}};", c_rows(ee));
    // A feature list that is empty is a null pointer with count 0 (C has no
    // empty initialisers before C23).
    let mut points = "0";
    if !h.robot.points.is_empty() {
        points = "seq_points";
        let _ = writeln!(w, "static const LumpedPointFeature seq_points[] = {{");
        for p in &h.robot.points {
            let _ = writeln!(w, "    {{{}, {{{}}}}},", link_code(&p.link, "robot.points.link")?, c_reals(&p.position));
        }
        let _ = writeln!(w, "}};");
    }
    let mut cylinders = "0";
    if !h.robot.cylinders.is_empty() {
        cylinders = "seq_cylinders";
        let _ = writeln!(w, "static const LumpedCylinderFeature seq_cylinders[] = {{");
        for c in &h.robot.cylinders {
            let _ = writeln!(w, "    {{{}, {{{}}}, {{{}}}, {}}},", link_code(&c.link, "robot.cylinders.link")?, c_reals(&c.point), c_reals(&c.direction), c_real(c.radius));
        }
        let _ = writeln!(w, "}};");
    }
    let _ = writeln!(w, "static const LumpedCamera seq_cameras[] = {{");
    for c in &h.cameras {
        let _ = writeln!(w, "    {{{}, {{{}}}}},", c_reals(&[c.width, c.height, c.fx, c.fy, c.cx, c.cy]), c_rows(&c.camera_from_rig));
    }
    let _ = writeln!(w, "}};\nstatic const double seq_camera_from_base[16] = {{{}}};\n", c_rows(camera_from_base));
    let _ = writeln!(
        w,
        "static const LumpedSetup seq_setup = {{\n    {{seq_rows, {}, {}, seq_end_effector, {points}, {}, {cylinders}, {}, 0, 0}},\n    seq_cameras, {}, {}, seq_camera_from_base, 0, 0, 0,\n}};\n",
        robot.rows().len(),
        i32::from(h.robot.gripper.is_some()),
        h.robot.points.len(),
        h.robot.cylinders.len(),
        h.cameras.len(),
        h.n_b
    );
    let _ = writeln!(w, "/* The settings the blob carries; the rest keep lumped_config_default's values. */");
    let _ = writeln!(w, "static void seq_config(LumpedConfig *c) {{");
    let _ = writeln!(w, "    c->particles = SEQ_PARTICLES;\n    c->seed = SEQ_SEED;");
    let _ = writeln!(w, "    c->resample_threshold = {};", c_real(config.resample_threshold));
    for k in 0..6 {
        let _ = writeln!(w, "    c->lumped_init_std[{k}] = {};", c_real(config.lumped_init_std[k]));
        let _ = writeln!(w, "    c->lumped_walk_std[{k}] = {};", c_real(config.lumped_walk_std[k]));
    }
    let _ = writeln!(w, "    c->joint_count = {};", config.joint_walk_std.len().max(config.joint_init_halfwidth.len()));
    for (k, x) in config.joint_init_halfwidth.iter().enumerate() {
        let _ = writeln!(w, "    c->joint_init_halfwidth[{k}] = {};", c_real(*x));
    }
    for (k, x) in config.joint_walk_std.iter().enumerate() {
        let _ = writeln!(w, "    c->joint_walk_std[{k}] = {};", c_real(*x));
    }
    for (name, x) in [
        ("point_gamma", config.point_gamma),
        ("point_max_cost", config.point_max_cost),
        ("edge_gamma_rho", config.edge_gamma_rho),
        ("edge_gamma_phi", config.edge_gamma_phi),
        ("edge_max_cost", config.edge_max_cost),
        ("keypoint_gamma", config.keypoint_gamma),
        ("keypoint_max_cost", config.keypoint_max_cost),
        ("stage_jitter", config.stage_jitter),
        ("frame_period", config.frame_period),
        ("keypoint_std", config.keypoint_std),
    ] {
        let _ = writeln!(w, "    c->{name} = {};", c_real(x));
    }
    let _ = writeln!(
        w,
        "    c->lost_after = {};\n    c->max_stages = {};\n    c->init_tries = {};\n    c->step_tries = {};\n    c->feature_combination = {};\n}}\n",
        config.lost_after, config.max_stages, config.init_tries, config.step_tries,
        config.feature_combination.code()
    );
    for (i, f) in seq.frames[..n].iter().enumerate() {
        let _ = writeln!(w, "static const double seq_joints_{i}[] = {{{}}};", c_reals(&f.joints));
        let mut cams = Vec::new();
        for c in 0..h.cameras.len() {
            let flat = |v: Option<&Vec<[f64; 2]>>| v.map_or(Vec::new(), |l| l.iter().flatten().copied().collect::<Vec<f64>>());
            let (p, e) = (flat(f.points.get(c)), flat(f.edges.get(c)));
            let mut arr = |name: &str, v: &[f64]| -> String {
                if v.is_empty() {
                    "0".into()
                } else {
                    let _ = writeln!(w, "static const double seq_{name}_{i}_{c}[] = {{{}}};", c_reals(v));
                    format!("seq_{name}_{i}_{c}")
                }
            };
            let (pn, en) = (arr("points", &p), arr("edges", &e));
            cams.push(format!("{{{pn}, {}, {en}, {}, 0, 0}}", p.len() / 2, e.len() / 2));
        }
        let _ = writeln!(w, "static const LumpedCameraFrame seq_cameras_{i}[] = {{{}}};", cams.join(", "));
    }
    let _ = writeln!(w, "\nstatic const LumpedFrame seq_frames[SEQ_FRAMES] = {{");
    for (i, f) in seq.frames[..n].iter().enumerate() {
        let _ = writeln!(w, "    {{seq_joints_{i}, {}, 0, 0, seq_cameras_{i}, {}, 1, {}}},", f.joints.len(), h.cameras.len(), c_time(f.t));
    }
    let _ = writeln!(w, "}};");
    Ok(s)
}
