//! The compact binary form of `lumped::blob` for a FORMATS.md sequence (its
//! scene, settings and frames, keypoints included), for firmware to keep in
//! flash, and the same inputs as C source for firmware that links the C ABI.

use crate::format::{FormatError, LinkRef, Rows, Sequence, IDENTITY};
use lumped::{JointKind, Mode, Real};

fn err(field: &str, message: &str) -> FormatError {
    FormatError { line: 1, field: field.into(), message: message.into() }
}

/// A link as the blob numbers it (`Link::code`, in one signed byte).
fn link_code(l: &LinkRef, field: &str) -> Result<i8, FormatError> {
    let link = lumped_formats::format::link(l, 1, field)?;
    i8::try_from(link.code()).map_err(|_| err(field, "link out of range"))
}

/// The blob of the first `frames` frames of a sequence, run in `mode` with
/// `particles` particles and `seed`, in `f32` (as the firmware tracks).
pub fn encode(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<Vec<u8>, FormatError> {
    encode_in::<f32>(seq, mode, particles, seed, frames)
}

/// As [`encode`], with the header's walk: guided where it asks for the
/// guided walk (the host default), for a firmware built with feature
/// `guide` (`firmware/device`'s default; a build without it refuses such
/// a blob).
pub fn encode_guided(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<Vec<u8>, FormatError> {
    encode_walk::<f32>(seq, mode, particles, seed, frames, true)
}

/// The sequence's settings as the firmware runs them: the header's, with
/// the plain walk unless `guided` (a `no_std` build without feature
/// `guide` has no guided walk, see `lumped::Config::guided_walk`).
fn firmware_config<T: Real>(seq: &Sequence, mode: Mode, guided: bool) -> Result<lumped::Config<T>, FormatError> {
    let mut config = seq.config::<T>(mode)?;
    config.guided_walk &= guided;
    Ok(config)
}

/// As [`encode`], with the sequence's scene, settings and frames in `T`
/// (an `f64` blob decodes to the sequence's own `f64` values), written by
/// `lumped::blob::encode`.
pub fn encode_in<T: Real>(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<Vec<u8>, FormatError> {
    encode_walk::<T>(seq, mode, particles, seed, frames, false)
}

/// [`encode_in`], with the header's guided walk kept if `guided`.
fn encode_walk<T: Real>(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize, guided: bool) -> Result<Vec<u8>, FormatError> {
    let scene = seq.scene::<T>()?;
    let config = firmware_config::<T>(seq, mode, guided)?;
    let cameras = seq.header.cameras.len();
    let n = frames.min(seq.frames.len());
    let mut owned = Vec::with_capacity(n);
    for (i, f) in seq.frames[..n].iter().enumerate() {
        // Line numbers count the header as line 1.
        let frame = f.owned::<T>(cameras).map_err(|e| FormatError { line: i + 2, field: "frame".into(), message: e.to_string() })?;
        owned.push(frame);
    }
    let mut out = Vec::new();
    lumped::blob::encode(&scene, &config, usize::from(particles), seed, owned.iter(), &mut out)
        .map_err(|e| err("blob", &e.to_string()))?;
    Ok(out)
}

/// A real as a C `double` literal that parses back to exactly that value
/// (Rust's shortest round-trip form): the C ABI converts it to its own
/// precision as the formats crate does.
fn c_real(x: f64) -> String {
    format!("{x:?}")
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

/// The same scene, settings and frames as [`encode_in`] writes, as C source
/// for firmware that links the C ABI (`lumped.h`): a `LumpedSetup`
/// (`seq_setup`), a `seq_config(LumpedConfig *)` that sets every setting
/// the blob carries, and `seq_frames[SEQ_FRAMES]`. Every real is the
/// sequence's own double, so that a C ABI in f64 gets the inputs of an f64
/// blob ([`encode_in::<f64>`](encode_in)) and one in f32 those of an f32 blob.
pub fn c_source(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<String, FormatError> {
    c_source_walk(seq, mode, particles, seed, frames, false)
}

/// As [`c_source`], with the header's walk: guided where it asks for the
/// guided walk (as [`encode_guided`]), for a C ABI built with feature
/// `guide` (the `embedded` variant has it).
pub fn c_source_guided(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize) -> Result<String, FormatError> {
    c_source_walk(seq, mode, particles, seed, frames, true)
}

/// [`c_source`], with the header's guided walk kept if `guided`.
fn c_source_walk(seq: &Sequence, mode: Mode, particles: u16, seed: u64, frames: usize, guided: bool) -> Result<String, FormatError> {
    use std::fmt::Write;
    let h = &seq.header;
    let camera_from_base = h.camera_from_base.as_ref().ok_or_else(|| err("camera_from_base", "stationary-camera scenes only"))?;
    if !h.robot.keypoints.is_empty() {
        return Err(err("robot.keypoints", "the C source carries no keypoints"));
    }
    // The same run as the blob's: refuse what `encode` refuses (it is
    // cheap, so it is simply run).
    encode(seq, mode, particles, seed, frames)?;
    let config = firmware_config::<f64>(seq, mode, guided)?;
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
        ("joint_motion_walk", config.joint_motion_walk),
        ("joint_error_spread", config.joint_error_spread),
        ("lumped_motion_walk", config.lumped_motion_walk),
    ] {
        let _ = writeln!(w, "    c->{name} = {};", c_real(x));
    }
    let _ = writeln!(
        w,
        "    c->lost_after = {};\n    c->max_stages = {};\n    c->init_tries = {};\n    c->step_tries = {};\n    c->feature_combination = {};\n    c->guided_walk = {};\n}}\n",
        config.lost_after, config.max_stages, config.init_tries, config.step_tries,
        config.feature_combination.code(), u8::from(config.guided_walk)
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
