//! Kinematics files as the dVRK (sawIntuitiveResearchKit) ships them, and
//! its arm configuration files with the tool index. `docs/dvrk.md` lists
//! every layout and key with the test that covers it.
//!
//! - Kinematics files: JSON with `//` and `/* */` comments, modified-DH rows
//!   under `DH.joints` (or `DH.links` in older files), a file-level or
//!   per-row `convention`, capitalised `A` and `D` (or `a`, `d`), angles
//!   written as `1.5708`, optional `qmin` / `qmax` per row.
//! - Tool files: the tooltip as `tooltip_offset` (the dVRK's spelling since
//!   2025) or `tooltip-offset` (older files); both at once must agree. A
//!   `jaw` entry (with its own `qmin` / `qmax`) is the symmetric two-jaw
//!   gripper. `snake-like` instruments (the 5 mm tools) have 5 tool rows
//!   where the others have 3: their chain has 8 rows, and the tracker's
//!   readings are the dVRK's kinematic joint positions (`measured_js`, 8
//!   values and the jaw), in which the two wrist actuators' joints are
//!   already split in halves over rows 4 and 7, 5 and 6
//!   ([`DvrkRobot::kinematic_readings`] splits them for a caller that has
//!   the 6 actuator-side values).
//! - An arm file and a tool file combine as the dVRK does it: the arm is cut
//!   to its first [`ARM_ROWS`] rows and the tool's rows are appended.
//! - Keys the dVRK uses for control only are read past on purpose (see
//!   [`CONTROL_ONLY`]); any other key is returned by name in
//!   [`DvrkRobot::skipped`], so a key that would change the kinematics is
//!   never ignored silently.
//! - Arm configuration files (`share/arm/*.json`): `kinematic` names the
//!   arm's file under the share folder, `tool` (`NAME:MODEL[version]`) a tool
//!   through `share/tool/index.json`, `endoscope` the ECM's tip rotation.
//! - Joint limits reach the tracker ([`DhChain::with_limits`]): a reading
//!   outside them is refused (`StepError::OutsideLimits`).

use crate::format::FormatError;
use lumped::{DhChain, DhJoint, JointKind, Pose, Real};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Rows of the arm kept before the tool's are appended.
pub const ARM_ROWS: usize = 3;

/// Keys the dVRK's files carry for control, dynamics or bookkeeping, which
/// do not change where a frame is: read past without a report. Per row:
/// names, control mode, force limits, mass and inertia; per file: the
/// actuator-to-joint coupling (the tracker takes joint positions, after the
/// coupling), the engage positions, schema tags; per arm configuration:
/// the generation, tool detection mode and the mounting pitch (which the
/// dVRK uses only for gravity compensation).
pub const CONTROL_ONLY: [&str; 28] = [
    "name", "mode", "ftmax", "mass", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "x1", "x2", "x3", "y1", "y2", "y3", "z1", "z2", "z3",
    "coupling", "tool_engage_position", "$id", "$version", "generation", "tool_detection", "mounting_pitch", "description",
    "cannula_depth",
];

fn err(file: &str, field: impl Into<String>, message: impl Into<String>) -> FormatError {
    FormatError { line: 0, field: field.into(), message: format!("{file}: {}", message.into()) }
}

/// `e` with the line of its field in `text` (the file it is about; comments
/// stripped with their line breaks kept), unless it has a line already.
fn placed(mut e: FormatError, text: &str) -> FormatError {
    if e.line == 0 {
        e.line = crate::json_line::line_of(text, &e.field);
    }
    e
}

/// A file's text as JSON, a syntax error with its line.
fn json(text: &str, file: &str) -> Result<Value, FormatError> {
    serde_json::from_str(text).map_err(|e| FormatError { line: e.line(), field: String::new(), message: format!("{file}: not JSON: {e}") })
}

/// Removes `//` and `/* */` comments outside strings.
pub fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars().peekable();
    let mut in_string = false;
    while let Some(c) = chars.next() {
        if in_string {
            out.push(c);
            match c {
                '\\' => {
                    if let Some(n) = chars.next() {
                        out.push(n);
                    }
                }
                '"' => in_string = false,
                _ => {}
            }
            continue;
        }
        match (c, chars.peek()) {
            ('"', _) => {
                in_string = true;
                out.push(c);
            }
            ('/', Some('/')) => {
                for n in chars.by_ref() {
                    if n == '\n' {
                        out.push('\n');
                        break;
                    }
                }
            }
            ('/', Some('*')) => {
                chars.next();
                let mut prev = ' ';
                for n in chars.by_ref() {
                    if n == '\n' {
                        out.push('\n'); // keep line numbers
                    }
                    if prev == '*' && n == '/' {
                        break;
                    }
                    prev = n;
                }
            }
            _ => out.push(c),
        }
    }
    out
}

/// The dVRK writes pi/2 multiples as `1.5708` (4 decimals); its parser
/// replaces them by the exact value, and so does this one: a value within
/// 1e-4 of k pi/2 becomes k pi/2.
pub fn snap_half_pi(x: f64) -> f64 {
    let k = (x / std::f64::consts::FRAC_PI_2).round();
    let exact = k * std::f64::consts::FRAC_PI_2;
    if k != 0.0 && (x - exact).abs() < 1e-4 {
        exact
    } else {
        x
    }
}

/// A reading's range `(qmin, qmax)` (rad or m).
pub type Limits = (f64, f64);

/// The parsed parts of one kinematics file.
#[derive(Debug, Clone, PartialEq)]
pub struct DvrkFile {
    /// DH rows, in order.
    pub rows: Vec<DhJoint<f64>>,
    /// Each row's `qmin` / `qmax`, where given.
    pub limits: Vec<Option<Limits>>,
    /// `tooltip_offset` (or the older `tooltip-offset`), if given.
    pub tooltip_offset: Option<[[f64; 4]; 4]>,
    /// `Some` when the file describes a jaw: its limits, where given.
    pub jaw: Option<Option<Limits>>,
    /// Keys present that the loader neither uses nor knows as control-only,
    /// as paths (`DH.joints[2].foo`).
    pub skipped: Vec<String>,
    /// `snake-like: true`: a 5 mm instrument (5 tool rows).
    pub snake_like: bool,
}

/// A chain loaded from dVRK files, and what the loader did not read.
#[derive(Debug, Clone, PartialEq)]
pub struct DvrkRobot<T: Real> {
    /// The kinematics, with the files' joint limits.
    pub chain: DhChain<T>,
    /// Keys the loader skipped, as `file: path` (empty for the dVRK's own
    /// files). Show them to the user: a key here may change the robot.
    pub skipped: Vec<String>,
    /// The tool is snake-like (a 5 mm instrument): the chain has 8 rows and
    /// takes the dVRK's 8 kinematic joint values (see
    /// [`DvrkRobot::kinematic_readings`]).
    pub snake_like: bool,
}

/// Tool rows of a snake-like instrument (roll, then two pairs of wrist
/// rows), where other tools have [`TOOL_ROWS`].
pub const SNAKE_TOOL_ROWS: usize = 5;

/// Tool rows of the other instruments (roll, wrist pitch, wrist yaw).
pub const TOOL_ROWS: usize = 3;

impl<T: Real> DvrkRobot<T> {
    /// The chain's readings from the joint values the dVRK's controller
    /// works in (`pid/measured_js`: one per actuated joint, then the jaw).
    ///
    /// For most tools they are the same. A snake-like tool's chain has two
    /// rows per wrist joint (its two bending disks), and the dVRK turns its
    /// 6 joint values into 8 for the kinematics (`mtsIntuitiveResearchKitPSM
    /// ::UpdateStateJointKinematics`): rows 4 and 7 take half of joint 4,
    /// rows 5 and 6 half of joint 5. Its `measured_js` already carries the
    /// 8; this is for a caller that has the 6. `None` if `joints` does not
    /// have the count the tool needs (6 or 7 with the jaw for a snake-like
    /// tool).
    pub fn kinematic_readings(&self, joints: &[T]) -> Option<Vec<T>> {
        use lumped::Kinematics;
        let branches = self.chain.reading_count() - self.chain.joint_count();
        if !self.snake_like {
            return (joints.len() == self.chain.reading_count()).then(|| joints.to_vec());
        }
        if joints.len() != ARM_ROWS + TOOL_ROWS + branches {
            return None;
        }
        let half = T::of(0.5);
        let (a, b) = (joints[4] * half, joints[5] * half);
        let mut out = joints[..4].to_vec();
        out.extend([a, b, b, a]);
        out.extend_from_slice(&joints[6..]);
        Some(out)
    }
}

/// Records the keys of `obj` outside `used` and [`CONTROL_ONLY`].
fn skip_unknown(obj: &Value, prefix: &str, used: &[&str], out: &mut Vec<String>) {
    if let Some(map) = obj.as_object() {
        for k in map.keys() {
            if !used.contains(&k.as_str()) && !CONTROL_ONLY.contains(&k.as_str()) {
                out.push(format!("{prefix}{k}"));
            }
        }
    }
}

/// `qmin` / `qmax` of `obj`: both or neither, `qmin <= qmax`, finite.
fn limits(obj: &Value, name: &str, field: &dyn Fn(&str) -> String) -> Result<Option<Limits>, FormatError> {
    let get = |k: &str| -> Result<Option<f64>, FormatError> {
        match obj.get(k) {
            None => Ok(None),
            Some(x) => x.as_f64().filter(|x| x.is_finite()).map(Some).ok_or_else(|| err(name, field(k), "not a finite number")),
        }
    };
    match (get("qmin")?, get("qmax")?) {
        (None, None) => Ok(None),
        (Some(lo), Some(hi)) if lo <= hi => Ok(Some((lo, hi))),
        (Some(_), Some(_)) => Err(err(name, field("qmin"), "greater than qmax")),
        (Some(_), None) => Err(err(name, field("qmax"), "missing (qmin is given)")),
        (None, Some(_)) => Err(err(name, field("qmin"), "missing (qmax is given)")),
    }
}

/// A 4x4 of a file, its rotation made exactly orthonormal: the dVRK writes
/// 4 decimals (`0.7071`), so a defect up to 1e-3 is rounding; more is an error.
fn rigid_rows(v: &Value, name: &str, field: &str) -> Result<[[f64; 4]; 4], FormatError> {
    let m: [[f64; 4]; 4] = serde_json::from_value(v.clone()).map_err(|e| err(name, field, format!("not a 4x4 matrix: {e}")))?;
    if m.iter().flatten().any(|x| !x.is_finite()) {
        return Err(err(name, field, "not finite"));
    }
    let r = lumped::nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let defect = (r.transpose() * r - lumped::nalgebra::Matrix3::identity()).abs().max();
    if defect > 1e-3 || r.determinant() < 0.0 || m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(err(name, field, "not a rigid transform"));
    }
    let q = lumped::nalgebra::UnitQuaternion::from_matrix(&r).to_rotation_matrix();
    let mut out = m;
    for (i, row) in out.iter_mut().enumerate().take(3) {
        for (j, x) in row.iter_mut().enumerate().take(3) {
            *x = q[(i, j)];
        }
    }
    Ok(out)
}

/// Parses one dVRK kinematics file's text; `name` is used in messages,
/// which give the line and field of what is wrong.
pub fn parse(text: &str, name: &str) -> Result<DvrkFile, FormatError> {
    let clean = strip_comments(text);
    parse_value(&json(&clean, name)?, name).map_err(|e| placed(e, &clean))
}

fn parse_value(v: &Value, name: &str) -> Result<DvrkFile, FormatError> {
    let snake_like = match v.get("snake-like") {
        None => false,
        Some(x) => x.as_bool().ok_or_else(|| err(name, "snake-like", "not true or false"))?,
    };
    let mut skipped = Vec::new();
    skip_unknown(v, "", &["DH", "jaw", "tooltip_offset", "tooltip-offset", "snake-like"], &mut skipped);
    let dh = v.get("DH").ok_or_else(|| err(name, "DH", "missing"))?;
    let (rows, key) = match (dh.get("joints"), dh.get("links")) {
        (Some(r), _) => (r, "joints"),
        (None, Some(r)) => (r, "links"),
        _ => return Err(err(name, "DH", "needs a `joints` or `links` list")),
    };
    skip_unknown(dh, "DH.", &["joints", "links", "convention"], &mut skipped);
    let rows = rows.as_array().ok_or_else(|| err(name, format!("DH.{key}"), "not a list"))?;
    let file_convention = dh.get("convention").and_then(Value::as_str);
    let mut out = Vec::new();
    let mut row_limits = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let field = |f: &str| format!("DH.{key}[{i}].{f}");
        let convention = r.get("convention").and_then(Value::as_str).or(file_convention).unwrap_or("modified");
        if convention != "modified" {
            return Err(err(name, field("convention"), format!("{convention:?}: only modified DH is supported")));
        }
        skip_unknown(
            r,
            &format!("DH.{key}[{i}]."),
            &["convention", "type", "alpha", "A", "a", "theta", "D", "d", "offset", "qmin", "qmax"],
            &mut skipped,
        );
        let num = |names: &[&str], required: bool| -> Result<f64, FormatError> {
            for n in names {
                if let Some(x) = r.get(*n) {
                    return x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| err(name, field(n), "not a finite number"));
                }
            }
            if required {
                Err(err(name, field(names[0]), "missing"))
            } else {
                Ok(0.0)
            }
        };
        let kind = match r.get("type").and_then(Value::as_str) {
            Some("revolute") => JointKind::Revolute,
            Some("prismatic") => JointKind::Prismatic,
            other => return Err(err(name, field("type"), format!("{other:?}: revolute or prismatic"))),
        };
        out.push(DhJoint {
            kind,
            alpha: snap_half_pi(num(&["alpha"], true)?),
            a: num(&["A", "a"], true)?,
            theta: snap_half_pi(num(&["theta"], true)?),
            d: num(&["D", "d"], true)?,
            offset: snap_half_pi(num(&["offset"], false)?),
        });
        row_limits.push(limits(r, name, &field)?);
    }
    let tooltip_offset = match (v.get("tooltip_offset"), v.get("tooltip-offset")) {
        (None, None) => None,
        (Some(m), None) => Some(rigid_rows(m, name, "tooltip_offset")?),
        (None, Some(m)) => Some(rigid_rows(m, name, "tooltip-offset")?),
        (Some(a), Some(b)) => {
            let (a, b) = (rigid_rows(a, name, "tooltip_offset")?, rigid_rows(b, name, "tooltip-offset")?);
            if a != b {
                return Err(err(name, "tooltip_offset", "given twice (`tooltip_offset` and `tooltip-offset`) with different values"));
            }
            Some(a)
        }
    };
    let jaw = match v.get("jaw") {
        None => None,
        Some(j) => {
            skip_unknown(j, "jaw.", &["qmin", "qmax"], &mut skipped);
            Some(limits(j, name, &|f: &str| format!("jaw.{f}"))?)
        }
    };
    Ok(DvrkFile { rows: out, limits: row_limits, tooltip_offset, jaw, skipped, snake_like })
}

/// A chain from an arm file alone, or an arm and a tool (the arm cut to
/// [`ARM_ROWS`] rows, the tool's rows appended), with the files' limits.
pub fn chain<T: Real>(arm: &DvrkFile, tool: Option<&DvrkFile>) -> Result<DhChain<T>, FormatError> {
    let mut rows: Vec<DhJoint<f64>> = arm.rows.clone();
    let mut lims = arm.limits.clone();
    let mut offset = arm.tooltip_offset;
    let mut jaw = arm.jaw;
    if let Some(t) = tool {
        // As the dVRK (`ConfigureTool`): 3 tool rows, 5 for a snake-like one.
        let want = if t.snake_like { SNAKE_TOOL_ROWS } else { TOOL_ROWS };
        if t.rows.len() != want {
            let kind = if t.snake_like { "a snake-like tool" } else { "a tool (5 for a snake-like one)" };
            return Err(err("tool file", "DH.joints", format!("{} rows where {kind} has {want}", t.rows.len())));
        }
        rows.truncate(ARM_ROWS);
        lims.truncate(ARM_ROWS);
        rows.extend(t.rows.iter().copied());
        lims.extend(t.limits.iter().copied());
        offset = t.tooltip_offset.or(offset);
        jaw = t.jaw;
    }
    let cast = |j: &DhJoint<f64>| DhJoint {
        kind: j.kind,
        alpha: T::of(j.alpha),
        a: T::of(j.a),
        theta: T::of(j.theta),
        d: T::of(j.d),
        offset: T::of(j.offset),
    };
    let rows: Vec<DhJoint<T>> = rows.iter().map(cast).collect();
    let mut c = DhChain::new(&rows).map_err(|e| err("dVRK files", "DH", format!("{e:?}")))?;
    if let Some(jaw_limits) = jaw {
        c = c.with_symmetric_jaw();
        lims.push(jaw_limits);
    }
    if let Some(m) = offset {
        let p: Pose<T> = crate::format::pose(&m, 0, "tooltip_offset")?;
        c = c.with_end_effector(p);
    }
    let unbounded = (f64::NEG_INFINITY, f64::INFINITY);
    let lims: Vec<(T, T)> = lims.iter().map(|l| l.unwrap_or(unbounded)).map(|(a, b)| (T::of(a), T::of(b))).collect();
    c.with_limits(&lims).map_err(|e| err("dVRK files", "qmin", format!("{e:?}")))
}

fn read_text(p: &Path) -> Result<String, FormatError> {
    std::fs::read_to_string(p).map_err(|e| err(&p.display().to_string(), "", e.to_string()))
}

fn read_file(p: &Path) -> Result<DvrkFile, FormatError> {
    parse(&read_text(p)?, &p.display().to_string())
}

/// `file: key` for each skipped key of a file.
fn named<'a>(file: &'a Path, f: &'a DvrkFile) -> impl Iterator<Item = String> + 'a {
    f.skipped.iter().map(move |k| format!("{}: {k}", file.display()))
}

/// Loads an arm file and, optionally, a tool file.
pub fn load_robot<T: Real>(arm: &Path, tool: Option<&Path>) -> Result<DvrkRobot<T>, FormatError> {
    let a = read_file(arm)?;
    let t = tool.map(read_file).transpose()?;
    let mut skipped: Vec<String> = named(arm, &a).collect();
    if let (Some(p), Some(t)) = (tool, &t) {
        skipped.extend(named(p, t));
    }
    let snake_like = t.as_ref().map_or(a.snake_like, |t| t.snake_like);
    Ok(DvrkRobot { chain: chain(&a, t.as_ref())?, skipped, snake_like })
}

/// [`load_robot`]'s chain alone (skipped keys dropped).
pub fn load<T: Real>(arm: &Path, tool: Option<&Path>) -> Result<DhChain<T>, FormatError> {
    load_robot(arm, tool).map(|r| r.chain)
}

/// A tool name as the dVRK's arm files and tool index write it:
/// `NAME:MODEL`, `:MODEL`, optionally with `[version]`, `[min..max]`,
/// `[min..]`, `[..max]` or `[..]` (no version).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolName {
    /// Upper-case name, or `None` for `:MODEL`.
    pub name: Option<String>,
    /// Model number, e.g. `400006`.
    pub model: String,
    /// The version the dVRK picks among several index entries.
    pub version: Option<i64>,
}

impl ToolName {
    /// Parses `NAME:MODEL[version]`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (name_model, version) = match s.find('[') {
            None => (s, None),
            Some(open) => {
                let close = s[open..].find(']').map(|c| open + c).ok_or_else(|| format!("{s:?}: `[` without `]`"))?;
                let inner = &s[open + 1..close];
                let pick = match inner.split_once("..") {
                    None => Some(inner),
                    Some(("", "")) => None,
                    Some(("", max)) => Some(max),
                    Some((min, _)) => Some(min),
                };
                let v = pick.map(|p| p.trim().parse::<i64>().map_err(|_| format!("{s:?}: version {p:?} is not a number"))).transpose()?;
                (&s[..open], v)
            }
        };
        let (name, model) = name_model.split_once(':').ok_or_else(|| {
            // The dVRK's own files have written `NAME_MODEL` (a tool file's
            // stem), which its tool list does not find either.
            let hint = match name_model.rsplit_once('_') {
                Some((n, m)) if !n.is_empty() && !m.is_empty() && m.bytes().all(|b| b.is_ascii_digit()) => format!(" ({n}:{m}?)"),
                _ => String::new(),
            };
            format!("{s:?}: expected NAME:MODEL{hint}")
        })?;
        if model.is_empty() {
            return Err(format!("{s:?}: no model number"));
        }
        let name = (!name.is_empty()).then(|| name.to_uppercase());
        Ok(Self { name, model: model.to_string(), version })
    }
}

/// The file of a tool in the dVRK's tool index (`share/tool/index.json`),
/// found as the dVRK finds it: entries with the model (and the name, if
/// given); one match is taken, several need a version within an entry's
/// `version_min..=version_max`.
pub fn find_tool(index_text: &str, tool: &ToolName, index_name: &str) -> Result<String, FormatError> {
    let clean = strip_comments(index_text);
    find_in_index(&json(&clean, index_name)?, tool, index_name).map_err(|e| placed(e, &clean))
}

fn find_in_index(v: &Value, tool: &ToolName, index_name: &str) -> Result<String, FormatError> {
    let list = v.get("instruments").and_then(Value::as_array).ok_or_else(|| err(index_name, "instruments", "missing or not a list"))?;
    let matches: Vec<&Value> = list
        .iter()
        .filter(|e| e.get("model").and_then(Value::as_str) == Some(tool.model.as_str()))
        .filter(|e| match &tool.name {
            None => true,
            Some(n) => e.get("names").and_then(Value::as_array).is_some_and(|ns| ns.iter().any(|x| x.as_str().map(str::to_uppercase).as_deref() == Some(n))),
        })
        .collect();
    let wanted = format!("{}:{}", tool.name.as_deref().unwrap_or(""), tool.model);
    let chosen = match (matches.as_slice(), tool.version) {
        ([], _) => return Err(err(index_name, "instruments", format!("no tool {wanted}"))),
        ([one], _) => *one,
        (_, None) => return Err(err(index_name, "instruments", format!("several entries for {wanted}: give a version, {wanted}[N]"))),
        (many, Some(ver)) => {
            let within = |e: &&&Value| {
                let min = e.get("version_min").and_then(Value::as_i64).unwrap_or(i64::MIN);
                let max = e.get("version_max").and_then(Value::as_i64).unwrap_or(i64::MAX);
                (min..=max).contains(&ver)
            };
            *many.iter().find(within).ok_or_else(|| err(index_name, "instruments", format!("no entry for {wanted} covers version {ver}")))?
        }
    };
    chosen.get("file").and_then(Value::as_str).map(str::to_string).ok_or_else(|| err(index_name, "file", format!("entry for {wanted} has no file")))
}

/// The ECM's tip for an `endoscope` type, as the dVRK sets it: a fixed
/// rotation of the last DH frame (and 0.18 m along z for `Custom_*`
/// scopes), then -30 degrees about x for `*_UP`, +30 for `*_DOWN`.
pub fn endoscope_tip(kind: &str) -> Option<[[f64; 4]; 4]> {
    let (family, tilt) = kind.rsplit_once('_')?;
    if !["Classic_SD", "Classic_HD", "Si_HD", "Custom"].contains(&family) {
        return None;
    }
    let deg: f64 = match tilt {
        "STRAIGHT" => 0.0,
        "UP" => -30.0,
        "DOWN" => 30.0,
        _ => return None,
    };
    let z = if family == "Custom" { 0.18 } else { 0.0 };
    let base = lumped::nalgebra::Matrix4::new(0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, z, 0.0, 0.0, 0.0, 1.0);
    let tip = lumped::nalgebra::Rotation3::from_axis_angle(&lumped::nalgebra::Vector3::x_axis(), deg.to_radians()).to_homogeneous();
    let m = base * tip;
    Some(std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])))
}

/// Loads an arm as the dVRK's arm configuration file describes it
/// (`share/arm/*.json`): its `kinematic` file (relative to `share`, else to
/// the configuration's folder), its `tool` through `share/tool/index.json`
/// (or `tool`, which overrides it: needed for `MANUAL` tool detection), its
/// `endoscope` tip for an ECM.
pub fn load_arm<T: Real>(share: &Path, arm_config: &Path, tool: Option<&str>) -> Result<DvrkRobot<T>, FormatError> {
    let name = arm_config.display().to_string();
    let text = strip_comments(&read_text(arm_config)?);
    let v = json(&text, &name)?;
    // Errors about the configuration itself, with their lines (those of the
    // files it names come placed in their own files).
    let err = |field: &str, message: String| placed(err(&name, field, message), &text);
    let mut skipped = Vec::new();
    skip_unknown(&v, &format!("{name}: "), &["kinematic", "tool", "endoscope", "custom_tool_index"], &mut skipped);
    let kinematic = v.get("kinematic").and_then(Value::as_str).ok_or_else(|| err("kinematic", "missing or not a string".into()))?;
    let here = arm_config.parent().unwrap_or(Path::new("."));
    let arm_path = [share.join(kinematic), here.join(kinematic)].into_iter().find(|p| p.is_file()).ok_or_else(|| {
        err("kinematic", format!("{kinematic:?} found neither under {} nor under {}", share.display(), here.display()))
    })?;
    let arm = read_file(&arm_path)?;
    skipped.extend(named(&arm_path, &arm));
    let tool_spec = tool.map(str::to_string).or_else(|| v.get("tool").and_then(Value::as_str).map(str::to_string));
    let tool_file = match &tool_spec {
        None => {
            let detection = v.get("tool_detection").and_then(Value::as_str);
            if matches!(detection, Some(d) if d != "FIXED") {
                return Err(err("tool", format!("tool_detection {:?}: name the tool (NAME:MODEL)", detection.unwrap_or(""))));
            }
            None
        }
        Some(spec) => {
            let t = ToolName::parse(spec).map_err(|m| err("tool", m))?;
            // A `custom_tool_index` (beside the configuration, else under
            // the share folder) is searched first, then the share's index.
            let custom = v.get("custom_tool_index").and_then(Value::as_str).map(|c| {
                let p = here.join(c);
                if p.is_file() {
                    p
                } else {
                    share.join(c)
                }
            });
            let default_index = share.join("tool").join("index.json");
            let mut found = None;
            for index_path in custom.iter().chain(std::iter::once(&default_index)) {
                match find_tool(&read_text(index_path)?, &t, &index_path.display().to_string()) {
                    Ok(f) => {
                        found = Some((index_path.parent().unwrap_or(share).to_path_buf(), f));
                        break;
                    }
                    Err(e) if index_path == &default_index => return Err(e),
                    Err(_) => {}
                }
            }
            let (dir, file) = found.ok_or_else(|| err("tool", format!("{spec:?} not found")))?;
            // Tool files sit beside their index (the share's `tool/`).
            let p = [dir.join(&file), share.join("tool").join(&file)].into_iter().find(|p| p.is_file()).unwrap_or_else(|| share.join("tool").join(&file));
            let f = read_file(&p)?;
            skipped.extend(named(&p, &f));
            Some(f)
        }
    };
    let snake_like = tool_file.as_ref().map_or(arm.snake_like, |t| t.snake_like);
    let mut chain = chain(&arm, tool_file.as_ref())?;
    if let Some(kind) = v.get("endoscope").and_then(Value::as_str) {
        let tip = endoscope_tip(kind).ok_or_else(|| err("endoscope", format!("{kind:?}: not a dVRK endoscope type")))?;
        chain = chain.with_end_effector(crate::format::pose(&tip, 0, "endoscope")?);
    }
    Ok(DvrkRobot { chain, skipped, snake_like })
}

/// The share folder of an arm configuration file in the dVRK's layout
/// (`share/arm/X.json`): its folder's parent.
pub fn share_of(arm_config: &Path) -> PathBuf {
    arm_config.parent().and_then(Path::parent).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."))
}
