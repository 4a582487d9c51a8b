//! Sequence format version 2 (docs/FORMATS.md, "Several tools"): several
//! robots' tools seen by one camera rig, with per-tool detections where the
//! detector knows the tool and unlabelled ones where it does not.
//!
//! A version 2 file is read as one version 1 view per tool
//! ([`MultiHeader::tool_header`], [`MultiFrame::tool_frame`]): the view has
//! the tool's robot, n_b, calibration and settings, the rig and the camera
//! arm, and for each frame the tool's readings, its labelled detections and
//! the unlabelled detections a router gave it. Everything that reads a
//! version 1 scene (the scene and settings conversion, the checks) reads
//! each tool's view, so the two versions cannot drift apart.

use crate::format::{check_frame, check_header, err, parse_json, CameraArmDesc, CameraDesc, EstimateLine, FilterDesc, FormatError, FrameDesc, Header, KeypointDet, RobotDescription, Rows, Truth};
use crate::reader::{header_line, jsonl, next_line, open_file};
use serde::{Deserialize, Serialize};
use std::io::BufRead;

/// The most tools a version 2 file may name: the router's masks
/// (`lumped::multi::MAX_ROUTED_TOOLS`).
pub const MAX_FILE_TOOLS: usize = lumped::multi::MAX_ROUTED_TOOLS;

/// One tool of a version 2 header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ToolHeader {
    /// A name for the outputs (`"psm1"`).
    #[serde(default)]
    pub name: String,
    /// The tool's robot.
    pub robot: RobotDescription,
    /// Its joints 1..n_b never appear in the images.
    pub n_b: usize,
    /// Stationary camera: this robot's T^c_{b-}.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_from_base: Option<Rows>,
    /// Camera on an arm: T^{c_b}_{b-} from this robot's base to the camera
    /// arm's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_base_from_base: Option<Rows>,
    /// Suggested settings for this tool's filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter: Option<FilterDesc>,
}

/// A version 2 header (line 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiHeader {
    /// `"lumped-sequence"`.
    pub format: String,
    /// 2.
    pub version: u32,
    /// The rig, shared by every tool.
    pub cameras: Vec<CameraDesc>,
    /// Camera on an arm: the arm, shared by every tool.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_arm: Option<CameraArmDesc>,
    /// The tools, in the order frames list them.
    pub tools: Vec<ToolHeader>,
}

/// One tool's part of a version 2 frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ToolFrame {
    /// The tool's readings q~ (jaw last).
    pub joints: Vec<f64>,
    /// Point detections known to be this tool's, per camera.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<Vec<[f64; 2]>>,
    /// Hough lines known to be this tool's, per camera.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub edges: Vec<Vec<[f64; 2]>>,
    /// This tool's keypoints (ids of its robot's keypoints), per camera.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keypoints: Vec<Vec<KeypointDet>>,
    /// Ground truth for this tool (its n_b).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<Truth>,
}

/// A version 2 frame line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiFrame {
    /// Time (s).
    pub t: f64,
    /// Camera-arm readings, shared.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub camera_joints: Vec<f64>,
    /// Unlabelled point detections per camera: any tool's, or false.
    #[serde(default)]
    pub points: Vec<Vec<[f64; 2]>>,
    /// Unlabelled Hough lines per camera.
    #[serde(default)]
    pub edges: Vec<Vec<[f64; 2]>>,
    /// Per tool, in header order.
    pub tools: Vec<ToolFrame>,
}

impl MultiHeader {
    /// Tool `k`'s version 1 view: its robot, n_b, calibration and settings
    /// with the shared rig and camera arm.
    pub fn tool_header(&self, k: usize) -> Option<Header> {
        let t = self.tools.get(k)?;
        Some(Header {
            format: self.format.clone(),
            version: 1,
            robot: t.robot.clone(),
            n_b: t.n_b,
            cameras: self.cameras.clone(),
            camera_from_base: t.camera_from_base,
            camera_arm: self.camera_arm.clone(),
            camera_base_from_base: t.camera_base_from_base,
            filter: t.filter.clone(),
        })
    }

    /// A name for tool `k` (its own, else `tool<k>`).
    pub fn tool_name(&self, k: usize) -> String {
        match self.tools.get(k) {
            Some(t) if !t.name.is_empty() => t.name.clone(),
            _ => format!("tool{k}"),
        }
    }
}

impl MultiFrame {
    /// Tool `k`'s version 1 frame: its readings, its labelled detections and
    /// the unlabelled ones `keep(camera, kind, index)` gives it (`kind` 0
    /// for points, 1 for edges). `None` when the frame has no such tool.
    pub fn tool_frame(&self, k: usize, mut keep: impl FnMut(usize, usize, usize) -> bool) -> Option<FrameDesc> {
        let t = self.tools.get(k)?;
        let cameras = self.points.len().max(self.edges.len()).max(t.points.len()).max(t.edges.len()).max(t.keypoints.len());
        let mut f = FrameDesc { t: self.t, joints: t.joints.clone(), camera_joints: self.camera_joints.clone(), truth: t.truth.clone(), ..FrameDesc::default() };
        for c in 0..cameras {
            let mut merged = |labelled: &[Vec<[f64; 2]>], shared: &[Vec<[f64; 2]>], kind: usize| {
                let mut list: Vec<[f64; 2]> = labelled.get(c).cloned().unwrap_or_default();
                let shared = shared.get(c).map_or(&[][..], |l| l);
                list.extend(shared.iter().enumerate().filter(|(i, _)| keep(c, kind, *i)).map(|(_, x)| *x));
                list
            };
            f.points.push(merged(&t.points, &self.points, 0));
            f.edges.push(merged(&t.edges, &self.edges, 1));
            f.keypoints.push(t.keypoints.get(c).cloned().unwrap_or_default());
        }
        Some(f)
    }
}

/// The checks of a version 2 header: each tool's view as a version 1
/// header, at least one tool, at most [`MAX_FILE_TOOLS`].
fn check_multi_header(h: &MultiHeader, line: usize) -> Result<(), FormatError> {
    if h.version != 2 {
        return Err(err(line, "version", format!("expected version 2, found {}", h.version)));
    }
    if h.tools.is_empty() || h.tools.len() > MAX_FILE_TOOLS {
        return Err(err(line, "tools", format!("{} tools; 1 to {MAX_FILE_TOOLS} are supported", h.tools.len())));
    }
    for k in 0..h.tools.len() {
        let view = h.tool_header(k).ok_or_else(|| err(line, "tools", "missing tool"))?;
        check_header(&view, line).map_err(|e| FormatError { field: prefixed(k, &e.field), ..e })?;
    }
    Ok(())
}

/// A version 1 field's path inside tool `k` of a version 2 file (the
/// shared fields keep their names).
fn prefixed(k: usize, field: &str) -> String {
    let shared = ["format", "version", "cameras", "camera_arm", "camera_joints", "t"];
    if field.is_empty() || shared.iter().any(|s| field == *s || field.starts_with(&format!("{s}[")) || field.starts_with(&format!("{s}."))) {
        field.to_string()
    } else {
        format!("tools[{k}].{field}")
    }
}

/// The checks of a version 2 frame against its header: one entry per tool,
/// each tool's view a valid version 1 frame.
fn check_multi_frame(h: &MultiHeader, line: usize, f: &MultiFrame) -> Result<(), FormatError> {
    if f.tools.len() != h.tools.len() {
        return Err(err(line, "tools", format!("{} tools, the header has {}", f.tools.len(), h.tools.len())));
    }
    let cams = h.cameras.len();
    for (name, len) in [("points", f.points.len()), ("edges", f.edges.len())] {
        if len > cams {
            return Err(err(line, name, format!("{len} lists for {cams} cameras")));
        }
    }
    for k in 0..h.tools.len() {
        let (Some(view), Some(frame)) = (h.tool_header(k), f.tool_frame(k, |_, _, _| false)) else { continue };
        check_frame(&view, line, &frame).map_err(|e| FormatError { field: prefixed(k, &e.field), ..e })?;
    }
    Ok(())
}

/// The `version` of a sequence's header line, for choosing the reader.
#[derive(Deserialize)]
struct VersionOnly {
    version: u32,
}

/// A version 2 sequence, in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiSequence {
    /// Line 1.
    pub header: MultiHeader,
    /// Lines 2.., in order.
    pub frames: Vec<MultiFrame>,
}

impl MultiSequence {
    /// Reads a version 2 sequence (the same line rules as version 1:
    /// bounded lines, blank lines skipped, errors naming line and field).
    pub fn read<R: BufRead>(mut reader: R) -> Result<Self, FormatError> {
        let (first, mut line, mut buf) = header_line(&mut reader)?;
        let header: MultiHeader = parse_json(&first, line)?;
        check_multi_header(&header, line)?;
        let mut frames = Vec::new();
        while let Some(text) = next_line(&mut reader, &mut buf, &mut line)? {
            let f: MultiFrame = parse_json(&text, line)?;
            check_multi_frame(&header, line, &f)?;
            frames.push(f);
        }
        Ok(Self { header, frames })
    }

    /// Parses JSON Lines text.
    pub fn parse(text: &str) -> Result<Self, FormatError> {
        Self::read(text.as_bytes())
    }

    /// Reads a file.
    pub fn load(path: &std::path::Path) -> Result<Self, FormatError> {
        Self::read(open_file(path)?)
    }

    /// The sequence as JSON Lines text.
    pub fn to_jsonl(&self) -> String {
        jsonl(&self.header, &self.frames)
    }
}

/// The format version a sequence file's header line declares (1 or 2; the
/// readers check the rest).
pub fn version_of(path: &std::path::Path) -> Result<u32, FormatError> {
    let (first, line, _) = header_line(&mut open_file(path)?)?;
    Ok(parse_json::<VersionOnly>(&first, line)?.version)
}

/// One line of a version 2 replay's output: the frame's time, each tool's
/// estimate (a version 1 estimate line, its `step_us` that tool's filter's)
/// and the whole step's time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiEstimateLine {
    /// The frame's time.
    pub t: f64,
    /// Per tool, in header order.
    pub tools: Vec<EstimateLine>,
    /// The whole frame: the routing, every tool's step and the shared
    /// shake's weighing (us).
    pub step_us: f64,
}
