//! FORMATS.md version 1: robot descriptions, sequences and estimates, and
//! their conversion into the core library's types.
//!
//! Parsing is strict about what it reads (types, lengths, rigid matrices,
//! known joint types) and lenient about what it does not know (extra fields
//! are ignored, so files from newer writers still load). Every error names
//! the line and the field.

use lumped::features::{Cylinder, Keypoint, PointFeature, ToolModel};
use lumped::filter::{KeypointDetection, OwnedFrame, PerReading, StepError};
use lumped::lumped::{CameraArm, Mount};
use lumped::nalgebra::Vector3;
use lumped::se3::pose_from_rows;
use lumped::{Camera, Config, DhChain, DhJoint, FeatureCombination, Intrinsics, JointKind, KeypointCombination, Link, Mode, Pose, Real, Rig, Scene};
use serde::{Deserialize, Serialize};
use std::fmt;

pub use crate::reader::{SequenceReader, MAX_LINE_BYTES};

/// A row-major 4x4 matrix as written in the files.
pub type Rows = [[f64; 4]; 4];

/// The identity as [`Rows`].
pub const IDENTITY: Rows = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

/// An error in an input file: where, which field, what.
#[derive(Debug, Clone, PartialEq)]
pub struct FormatError {
    /// 1-based line (for single JSON documents, 0).
    pub line: usize,
    /// The field's path, e.g. `robot.joints[2].type`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "line {}: ", self.line)?;
        }
        if self.field.is_empty() || self.field == "." {
            write!(f, "{}", self.message)
        } else {
            write!(f, "field `{}`: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for FormatError {}

pub(crate) fn err(line: usize, field: impl Into<String>, message: impl Into<String>) -> FormatError {
    FormatError { line, field: field.into(), message: message.into() }
}

/// Parses one JSON value with the field path in errors.
pub fn parse_json<'de, D: Deserialize<'de>>(text: &'de str, line: usize) -> Result<D, FormatError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        // Text that is not JSON at all says so, with serde_json's column;
        // otherwise serde_json appends " at line L column C" of the JSON
        // text, which the field path already says better.
        if inner.is_syntax() || inner.is_eof() {
            return err(line, "", format!("not JSON: {inner}"));
        }
        let msg = inner.to_string();
        let msg = msg.split(" at line ").next().unwrap_or(&msg).to_string();
        err(line, field, msg)
    })
}

/// A link reference: an index or a jaw name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LinkRef {
    /// Frame k (0 is the base).
    Index(u8),
    /// `"jaw_left"` or `"jaw_right"`.
    Name(String),
}

/// One modified-DH row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointRow {
    /// Joint name.
    #[serde(default)]
    pub name: String,
    /// `"revolute"` or `"prismatic"`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Twist (rad).
    pub alpha: f64,
    /// Length (m).
    pub a: f64,
    /// Fixed angle (rad).
    #[serde(default)]
    pub theta: f64,
    /// Fixed offset (m).
    pub d: f64,
    /// Offset added to the reading.
    #[serde(default)]
    pub offset: f64,
    /// The reading's lower limit (rad or m; an addition to FORMATS.md, as
    /// the dVRK's files give it): a frame with a reading beyond its limits
    /// (by more than a margin for overshoot) is refused. Optional, either
    /// end alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qmin: Option<f64>,
    /// The reading's upper limit (see `qmin`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qmax: Option<f64>,
}

/// The optional gripper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gripper {
    /// `"symmetric_jaw"`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The opening's lower limit (rad; see [`JointRow::qmin`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qmin: Option<f64>,
    /// The opening's upper limit (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qmax: Option<f64>,
}

/// The optional end-effector offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndEffector {
    /// End effector in the last DH frame.
    pub offset: Rows,
}

/// A point feature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointDesc {
    /// Name.
    #[serde(default)]
    pub name: String,
    /// Link.
    pub link: LinkRef,
    /// Position in the link frame (m).
    pub position: [f64; 3],
}

/// A cylinder feature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CylinderDesc {
    /// Name.
    #[serde(default)]
    pub name: String,
    /// Link.
    pub link: LinkRef,
    /// Axis point (m).
    pub point: [f64; 3],
    /// Axis direction.
    pub direction: [f64; 3],
    /// Radius (m).
    pub radius: f64,
}

/// A labelled keypoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointDesc {
    /// Label.
    pub id: u32,
    /// Link.
    pub link: LinkRef,
    /// Position (m).
    pub position: [f64; 3],
}

/// A robot description (FORMATS.md "Robot description").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotDescription {
    /// Name.
    #[serde(default)]
    pub name: String,
    /// DH rows in chain order.
    pub joints: Vec<JointRow>,
    /// Optional gripper.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper: Option<Gripper>,
    /// Optional end-effector offset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_effector: Option<EndEffector>,
    /// Point features.
    #[serde(default)]
    pub points: Vec<PointDesc>,
    /// Cylinders.
    #[serde(default)]
    pub cylinders: Vec<CylinderDesc>,
    /// Keypoints.
    #[serde(default)]
    pub keypoints: Vec<KeypointDesc>,
}

impl RobotDescription {
    /// Number of readings (DH joints, plus one for a jaw).
    pub fn reading_count(&self) -> usize {
        self.joints.len() + usize::from(self.gripper.is_some())
    }

    /// The kinematic chain. `at` prefixes field names (e.g. `robot`).
    pub fn chain<T: Real>(&self, line: usize, at: &str) -> Result<DhChain<T>, FormatError> {
        let mut rows = Vec::new();
        for (i, j) in self.joints.iter().enumerate() {
            let kind = match j.kind.as_str() {
                "revolute" => JointKind::Revolute,
                "prismatic" => JointKind::Prismatic,
                other => {
                    return Err(err(
                        line,
                        format!("{at}.joints[{i}].type"),
                        format!("unknown joint type {other:?} (revolute or prismatic)"),
                    ))
                }
            };
            rows.push(DhJoint {
                kind,
                alpha: T::of(j.alpha),
                a: T::of(j.a),
                theta: T::of(j.theta),
                d: T::of(j.d),
                offset: T::of(j.offset),
            });
        }
        let mut chain = DhChain::new(&rows).map_err(|e| err(line, format!("{at}.joints"), format!("{e:?}")))?;
        if let Some(g) = &self.gripper {
            if g.kind != "symmetric_jaw" {
                return Err(err(line, format!("{at}.gripper.type"), format!("unknown gripper {:?}", g.kind)));
            }
            chain = chain.with_symmetric_jaw();
        }
        if let Some(ee) = &self.end_effector {
            chain = chain.with_end_effector(pose::<T>(&ee.offset, line, &format!("{at}.end_effector.offset"))?);
        }
        // Limits, where any are given: one range per reading, infinite ends
        // for those not given.
        let given = self.joints.iter().enumerate().map(|(i, j)| (j.qmin, j.qmax, format!("{at}.joints[{i}]")));
        let jaw = self.gripper.iter().map(|g| (g.qmin, g.qmax, format!("{at}.gripper")));
        let ranges: Vec<_> = given.chain(jaw).collect();
        if ranges.iter().any(|(lo, hi, _)| lo.is_some() || hi.is_some()) {
            let mut limits = Vec::new();
            for (lo, hi, place) in &ranges {
                for (v, end) in [(lo, "qmin"), (hi, "qmax")] {
                    if v.is_some_and(|v| !(v.is_finite() && v.abs() <= lumped::filter::MAX_LENGTH)) {
                        return Err(err(line, format!("{place}.{end}"), "not a finite number within the length bound"));
                    }
                }
                let (lo, hi) = (lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY));
                if lo > hi {
                    return Err(err(line, format!("{place}.qmin"), format!("{lo} is above qmax {hi}")));
                }
                limits.push((T::of(lo), T::of(hi)));
            }
            chain = chain.with_limits(&limits).map_err(|e| err(line, format!("{at}.joints"), format!("{e:?}")))?;
        }
        Ok(chain)
    }

    /// The features.
    pub fn model<T: Real>(&self, line: usize, at: &str) -> Result<ToolModel<T>, FormatError> {
        let v = |p: &[f64; 3]| Vector3::new(T::of(p[0]), T::of(p[1]), T::of(p[2]));
        let mut m = ToolModel::new();
        for (i, p) in self.points.iter().enumerate() {
            let field = format!("{at}.points[{i}]");
            let link = link(&p.link, line, &field)?;
            m.add_point(PointFeature { link, position: v(&p.position) })
                .map_err(|e| err(line, &field, format!("{e:?}")))?;
        }
        for (i, c) in self.cylinders.iter().enumerate() {
            let field = format!("{at}.cylinders[{i}]");
            let link = link(&c.link, line, &field)?;
            m.add_cylinder(Cylinder {
                link,
                point: v(&c.point),
                direction: v(&c.direction),
                radius: T::of(c.radius),
            })
            .map_err(|e| err(line, &field, format!("{e:?}")))?;
        }
        for (i, k) in self.keypoints.iter().enumerate() {
            let field = format!("{at}.keypoints[{i}]");
            let link = link(&k.link, line, &field)?;
            m.add_keypoint(Keypoint { id: k.id, link, position: v(&k.position) })
                .map_err(|e| err(line, &field, format!("{e:?}")))?;
        }
        Ok(m)
    }
}

/// The core's link for a file's link reference; `field` names the feature in errors.
pub fn link(l: &LinkRef, line: usize, field: &str) -> Result<Link, FormatError> {
    match l {
        LinkRef::Index(k) => Ok(Link::Frame(*k)),
        LinkRef::Name(n) => Link::from_name(n).ok_or_else(|| err(line, format!("{field}.link"), format!("unknown link {n:?}"))),
    }
}

/// `values`' words, comma-separated, for a message that lists the choices.
pub fn names<T: Copy>(values: &[T], name: impl Fn(T) -> &'static str) -> String {
    values.iter().map(|v| name(*v)).collect::<Vec<_>>().join(", ")
}

/// A rigid transform from file rows, or an error naming the field.
pub fn pose<T: Real>(m: &Rows, line: usize, field: &str) -> Result<Pose<T>, FormatError> {
    let rows = m.map(|r| r.map(T::of));
    pose_from_rows(&rows).map_err(|e| err(line, field, format!("not a rigid transform ({e:?})")))
}

/// A camera in a sequence header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraDesc {
    /// Name.
    #[serde(default)]
    pub name: String,
    /// Width (px).
    pub width: f64,
    /// Height (px).
    pub height: f64,
    /// Focal length u (px).
    pub fx: f64,
    /// Focal length v (px).
    pub fy: f64,
    /// Principal point u.
    pub cx: f64,
    /// Principal point v.
    pub cy: f64,
    /// Camera from rig.
    pub camera_from_rig: Rows,
}

/// The camera arm of an eye-in-hand sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraArmDesc {
    /// The arm.
    pub robot: RobotDescription,
    /// Camera from the arm's last frame, T^c_{c_n}.
    pub camera_from_last_link: Rows,
}

/// Suggested filter settings (all optional).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct FilterDesc {
    pub particles: Option<usize>,
    pub resample_threshold: Option<f64>,
    pub lumped_init_std: Option<[f64; 6]>,
    pub lumped_walk_std: Option<[f64; 6]>,
    pub joint_init_halfwidth: Option<Vec<f64>>,
    pub joint_walk_std: Option<Vec<f64>>,
    pub camera_joint_init_halfwidth: Option<Vec<f64>>,
    pub camera_joint_walk_std: Option<Vec<f64>>,
    /// Extension (optional): white noise on each camera-arm reading.
    pub camera_joint_noise_std: Option<Vec<f64>>,
    pub point_gamma: Option<f64>,
    pub point_max_cost: Option<f64>,
    pub edge_gamma_rho: Option<f64>,
    pub edge_gamma_phi: Option<f64>,
    pub edge_max_cost: Option<f64>,
    pub keypoint_gamma: Option<f64>,
    pub keypoint_max_cost: Option<f64>,
    /// Extension (optional): see `lumped::Config::joint_motion_walk` (0 is
    /// the paper's walk).
    #[serde(default)]
    pub joint_motion_walk: Option<f64>,
    /// Extension (optional): see `lumped::Config::joint_error_spread` (0,
    /// the default, is the paper's unbounded walk).
    #[serde(default)]
    pub joint_error_spread: Option<f64>,
    /// Extension (optional): see `lumped::Config::lumped_motion_walk` (0,
    /// the default, is the paper's walk).
    #[serde(default)]
    pub lumped_motion_walk: Option<f64>,
    /// Extension (optional): see `lumped::Config::max_stages`.
    pub max_stages: Option<usize>,
    /// Extension (optional): see `lumped::Config::stage_jitter`.
    pub stage_jitter: Option<f64>,
    /// Extension (optional): `[rad, m]`, see `lumped::Config::reading_jump`.
    #[serde(default)]
    pub reading_jump: Option<[f64; 2]>,
    /// Extension (optional): seconds, see `lumped::Config::frame_period`.
    #[serde(default)]
    pub frame_period: Option<f64>,
    /// Extension (optional): see `lumped::Config::init_tries`.
    pub init_tries: Option<usize>,
    /// Extension (optional): see `lumped::Config::step_tries`.
    pub step_tries: Option<usize>,
    /// Extension (optional): see `lumped::Config::noise_search`.
    pub noise_search: Option<usize>,
    /// Extension (optional): see `lumped::Config::guided_walk` (default
    /// true; false is the paper's plain walk).
    pub guided_walk: Option<bool>,
    /// Extension (optional): `"detector"` (default), `"product"` or `"sum"`
    /// (the paper's); see `lumped::KeypointCombination`.
    pub keypoint_combination: Option<String>,
    /// Extension (optional): px, see `lumped::Config::keypoint_std`.
    #[serde(default)]
    pub keypoint_std: Option<f64>,
    /// Extension (optional): `"product"` (default) or `"sum"` (the paper's);
    /// see `lumped::FeatureCombination`.
    #[serde(default)]
    pub feature_combination: Option<String>,
}

/// A sequence header (line 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// `"lumped-sequence"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The tracked robot.
    pub robot: RobotDescription,
    /// Joints 1..n_b never appear in the images.
    pub n_b: usize,
    /// Calibrated cameras.
    pub cameras: Vec<CameraDesc>,
    /// Stationary camera: T^c_{b-}.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_from_base: Option<Rows>,
    /// Eye-in-hand: the camera arm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_arm: Option<CameraArmDesc>,
    /// Eye-in-hand: T^{c_b}_{b-}.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_base_from_base: Option<Rows>,
    /// Suggested settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter: Option<FilterDesc>,
}

/// One keypoint detection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointDet {
    /// Label.
    pub id: u32,
    /// Pixel u.
    pub u: f64,
    /// Pixel v.
    pub v: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
}

/// Ground truth of a simulated frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// True end effector in the rig camera frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_from_end_effector: Option<Rows>,
    /// True joint values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<f64>>,
    /// True camera-arm joint values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_joints: Option<Vec<f64>>,
    /// True Lumped Error `[w; b]` for the header's n_b.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lumped: Option<[f64; 6]>,
}

/// One frame line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameDesc {
    /// Time (s).
    pub t: f64,
    /// Readings q~ (jaw last).
    pub joints: Vec<f64>,
    /// Camera-arm readings.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub camera_joints: Vec<f64>,
    /// Point detections per camera.
    #[serde(default)]
    pub points: Vec<Vec<[f64; 2]>>,
    /// Hough lines per camera.
    #[serde(default)]
    pub edges: Vec<Vec<[f64; 2]>>,
    /// Keypoints per camera.
    #[serde(default)]
    pub keypoints: Vec<Vec<KeypointDet>>,
    /// Ground truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<Truth>,
}

impl FrameDesc {
    /// The frame in `T` as a step takes it, with `cameras` lists (one per
    /// camera of the rig; a camera the line has no list for saw nothing,
    /// lists past `cameras` are not read), or the [`StepError`] a step would
    /// refuse it with when a list exceeds the tracker's capacity.
    pub fn owned<T: Real>(&self, cameras: usize) -> Result<OwnedFrame<T>, StepError> {
        let of = |x: &f64| T::of(*x);
        let pair = |p: &[f64; 2]| [T::of(p[0]), T::of(p[1])];
        let mut f = OwnedFrame::new(self.joints.iter().map(of), self.camera_joints.iter().map(of), Some(self.t))?;
        for c in 0..cameras {
            let keypoints = self.keypoints.get(c).map_or(&[][..], |l| l).iter().map(|k| KeypointDetection {
                id: k.id,
                uv: [T::of(k.u), T::of(k.v)],
                confidence: T::of(k.confidence),
            });
            let points = self.points.get(c).map_or(&[][..], |l| l).iter().map(pair);
            let edges = self.edges.get(c).map_or(&[][..], |l| l).iter().map(pair);
            f.add_camera(points, edges, keypoints)?;
        }
        Ok(f)
    }
}

/// A whole sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Line 1.
    pub header: Header,
    /// Lines 2.., in order.
    pub frames: Vec<FrameDesc>,
}

impl Sequence {
    /// Parses JSON Lines text. Blank lines are skipped (their number still
    /// counts); see [`SequenceReader`] for the limits.
    pub fn parse(text: &str) -> Result<Self, FormatError> {
        SequenceReader::new(text.as_bytes())?.into_sequence()
    }

    /// Reads and parses a file, line by line (see [`SequenceReader::open`]).
    pub fn load(path: &std::path::Path) -> Result<Self, FormatError> {
        SequenceReader::open(path)?.into_sequence()
    }

    /// The sequence as JSON Lines text (header line, then one line per frame),
    /// which [`Sequence::parse`] reads back.
    pub fn to_jsonl(&self) -> String {
        crate::reader::jsonl(&self.header, &self.frames)
    }

    /// The header alone (no frames): what the scene and settings need.
    pub fn of_header(header: Header) -> Self {
        Self { header, frames: Vec::new() }
    }

    /// The particle count the header's `filter` block suggests, else 1000.
    pub fn suggested_particles(&self) -> usize {
        self.header.filter.as_ref().and_then(|f| f.particles).unwrap_or(1000)
    }

    /// The core library's scene, in `T`.
    pub fn scene<T: Real>(&self) -> Result<Scene<T, DhChain<T>>, FormatError> {
        let h = &self.header;
        let robot = h.robot.chain::<T>(1, "robot")?;
        let model = h.robot.model::<T>(1, "robot")?;
        let mut rig = Rig::new();
        for (i, c) in h.cameras.iter().enumerate() {
            let field = format!("cameras[{i}]");
            let camera = Camera {
                intrinsics: Intrinsics {
                    width: T::of(c.width),
                    height: T::of(c.height),
                    fx: T::of(c.fx),
                    fy: T::of(c.fy),
                    cx: T::of(c.cx),
                    cy: T::of(c.cy),
                },
                camera_from_rig: pose(&c.camera_from_rig, 1, &format!("{field}.camera_from_rig"))?,
            };
            rig.add(camera).map_err(|e| err(1, &field, format!("{e:?}")))?;
        }
        let mount = match (&h.camera_from_base, &h.camera_arm, &h.camera_base_from_base) {
            (Some(m), _, _) => Mount::Stationary { camera_from_base: pose(m, 1, "camera_from_base")? },
            (None, Some(a), Some(b)) => Mount::OnArm(CameraArm {
                arm: a.robot.chain::<T>(1, "camera_arm.robot")?,
                camera_from_last_link: pose(&a.camera_from_last_link, 1, "camera_arm.camera_from_last_link")?,
                camera_base_from_base: pose(b, 1, "camera_base_from_base")?,
            }),
            _ => return Err(err(1, "camera_from_base", "no camera mount")),
        };
        Ok(Scene { robot, model, rig, mount, n_b: h.n_b })
    }

    /// The filter configuration: the header's `filter` block over the
    /// paper's da Vinci settings ([`Config::paper_dvrk`]).
    pub fn config<T: Real>(&self, mode: Mode) -> Result<Config<T>, FormatError> {
        let mut c = Config::<T>::paper_dvrk(mode);
        let h = &self.header;
        let f = h.filter.clone().unwrap_or_default();
        let list = |v: &[f64]| v.iter().map(|&x| T::of(x)).collect::<PerReading<T>>();
        let set = |dst: &mut T, v: Option<f64>| {
            if let Some(v) = v {
                *dst = T::of(v);
            }
        };
        set(&mut c.resample_threshold, f.resample_threshold);
        if let Some(v) = f.lumped_init_std {
            c.lumped_init_std = v.map(T::of);
        }
        if let Some(v) = f.lumped_walk_std {
            c.lumped_walk_std = v.map(T::of);
        }
        let n = h.robot.reading_count();
        let nc = h.camera_arm.as_ref().map_or(0, |a| a.robot.reading_count());
        for (name, src, dst, len) in [
            ("joint_init_halfwidth", &f.joint_init_halfwidth, &mut c.joint_init_halfwidth, n),
            ("joint_walk_std", &f.joint_walk_std, &mut c.joint_walk_std, n),
            ("camera_joint_init_halfwidth", &f.camera_joint_init_halfwidth, &mut c.camera_joint_init_halfwidth, nc),
            ("camera_joint_walk_std", &f.camera_joint_walk_std, &mut c.camera_joint_walk_std, nc),
            ("camera_joint_noise_std", &f.camera_joint_noise_std, &mut c.camera_joint_noise_std, nc),
        ] {
            // Camera-arm lists in a stationary header do not apply: ignore them.
            if let Some(v) = src.as_ref().filter(|_| len > 0) {
                if v.is_empty() && name == "camera_joint_noise_std" {
                    // An empty list turns the camera-reading noise model off.
                    dst.clear();
                    continue;
                }
                if v.len() != len {
                    return Err(err(1, format!("filter.{name}"), format!("{} entries, need {len}", v.len())));
                }
                *dst = list(v);
            }
        }
        set(&mut c.point_gamma, f.point_gamma);
        set(&mut c.point_max_cost, f.point_max_cost);
        set(&mut c.edge_gamma_rho, f.edge_gamma_rho);
        set(&mut c.edge_gamma_phi, f.edge_gamma_phi);
        set(&mut c.edge_max_cost, f.edge_max_cost);
        set(&mut c.keypoint_gamma, f.keypoint_gamma);
        set(&mut c.keypoint_max_cost, f.keypoint_max_cost);
        set(&mut c.keypoint_std, f.keypoint_std);
        set(&mut c.stage_jitter, f.stage_jitter);
        set(&mut c.frame_period, f.frame_period);
        set(&mut c.joint_motion_walk, f.joint_motion_walk);
        set(&mut c.lumped_motion_walk, f.lumped_motion_walk);
        set(&mut c.joint_error_spread, f.joint_error_spread);
        if let Some(j) = f.reading_jump {
            c.reading_jump = j.map(T::of);
        }
        c.max_stages = f.max_stages.unwrap_or(c.max_stages);
        c.init_tries = f.init_tries.unwrap_or(c.init_tries);
        c.step_tries = f.step_tries.unwrap_or(c.step_tries);
        c.noise_search = f.noise_search.unwrap_or(c.noise_search);
        c.guided_walk = f.guided_walk.unwrap_or(c.guided_walk);
        if let Some(name) = f.keypoint_combination.as_deref() {
            c.keypoint_combination = KeypointCombination::from_name(name).ok_or_else(|| {
                err(1, "filter.keypoint_combination", format!("unknown combination {name:?} ({})", names(KeypointCombination::ALL, |k| k.name())))
            })?;
        }
        if let Some(name) = f.feature_combination.as_deref() {
            c.feature_combination = FeatureCombination::from_name(name).ok_or_else(|| {
                err(1, "filter.feature_combination", format!("unknown combination {name:?} ({})", names(FeatureCombination::ALL, |k| k.name())))
            })?;
        }
        c.validate(n, nc).map_err(|e| err(1, format!("filter.{}", e.setting()), e.to_string()))?;
        Ok(c)
    }
}

/// The checks of a header (line `line`) that need more than its JSON shape.
pub(crate) fn check_header(h: &Header, line: usize) -> Result<(), FormatError> {
    if h.format != "lumped-sequence" {
        return Err(err(line, "format", format!("expected \"lumped-sequence\", found {:?}", h.format)));
    }
    if h.version != 1 {
        return Err(err(line, "version", format!("version {} is not supported (1 is)", h.version)));
    }
    if h.cameras.is_empty() {
        return Err(err(line, "cameras", "at least one camera is needed"));
    }
    if h.n_b > h.robot.joints.len() {
        return Err(err(line, "n_b", format!("n_b = {} exceeds the robot's {} joints", h.n_b, h.robot.joints.len())));
    }
    match (&h.camera_from_base, &h.camera_arm, &h.camera_base_from_base) {
        (Some(_), None, None) | (None, Some(_), Some(_)) => Ok(()),
        _ => Err(err(
            line,
            "camera_from_base",
            "give either camera_from_base (stationary) or camera_arm with camera_base_from_base (eye-in-hand)",
        )),
    }
}

/// The checks of frame line `line` against its header.
pub(crate) fn check_frame(h: &Header, line: usize, f: &FrameDesc) -> Result<(), FormatError> {
    let n = h.robot.reading_count();
    let nc = h.camera_arm.as_ref().map_or(0, |a| a.robot.reading_count());
    let cams = h.cameras.len();
    if f.joints.len() != n {
        return Err(err(line, "joints", format!("{} readings, the robot has {n}", f.joints.len())));
    }
    if f.camera_joints.len() != nc {
        return Err(err(line, "camera_joints", format!("{} readings, the camera arm has {nc}", f.camera_joints.len())));
    }
    for (name, len) in [("points", f.points.len()), ("edges", f.edges.len()), ("keypoints", f.keypoints.len())] {
        if len > cams {
            return Err(err(line, name, format!("{len} lists for {cams} cameras")));
        }
    }
    Ok(())
}

/// One line of a replay's output (FORMATS.md "Estimates").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateLine {
    /// The frame's time.
    pub t: f64,
    /// Tracked end effector in the rig camera frame.
    pub camera_from_end_effector: Rows,
    /// Tracked Lumped Error `[w; b]`.
    pub lumped: [f64; 6],
    /// Tracked joint errors in the mode's order.
    pub joint_errors: Vec<f64>,
    /// Effective sample size after the update (of the tracker as it stands
    /// when the frame was refused).
    pub effective_particles: f64,
    /// Time in predict + update (us).
    pub step_us: f64,
    /// Addition: whether the frame's detections weighed the particles
    /// (false for a refused frame, one that showed nothing or whose
    /// readings were set aside as a glitch).
    #[serde(default)]
    pub updated: bool,
    /// Addition: whether the tracker reports the tool lost (also before its
    /// first accepted frame, when the pose is the calibration's).
    #[serde(default)]
    pub lost: bool,
}
