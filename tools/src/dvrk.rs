//! Kinematics files as the dVRK (sawIntuitiveResearchKit) ships them: JSON
//! with `//` and `/* */` comments, modified-DH rows under `DH.joints` (or
//! `DH.links` in older files, with a `convention` per row), capitalised `A`
//! and `D`, angles written as `1.5708`. An arm file and a tool file combine
//! as the dVRK loader does it: the arm is cut to its first 3 rows and the
//! tool's rows are appended; the tool's `tooltip-offset` is the end effector,
//! and a tool with a `jaw` entry has the symmetric two-jaw gripper.

use crate::format::FormatError;
use lumped::{DhChain, DhJoint, JointKind, Pose, Real};
use serde_json::Value;

/// Rows of the arm kept before the tool's are appended.
pub const ARM_ROWS: usize = 3;

fn err(file: &str, field: impl Into<String>, message: impl Into<String>) -> FormatError {
    FormatError { line: 0, field: field.into(), message: format!("{file}: {}", message.into()) }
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

/// The parsed parts of one kinematics file.
#[derive(Debug, Clone, PartialEq)]
pub struct DvrkFile {
    /// DH rows, in order.
    pub rows: Vec<DhJoint<f64>>,
    /// `tooltip-offset`, if given.
    pub tooltip_offset: Option<[[f64; 4]; 4]>,
    /// Whether the file describes a jaw.
    pub jaw: bool,
}

/// Parses one dVRK kinematics file's text; `name` is used in messages.
pub fn parse(text: &str, name: &str) -> Result<DvrkFile, FormatError> {
    let clean = strip_comments(text);
    let v: Value = serde_json::from_str(&clean).map_err(|e| err(name, "", format!("not JSON after removing comments: {e}")))?;
    let dh = v.get("DH").ok_or_else(|| err(name, "DH", "missing"))?;
    let (rows, key) = match (dh.get("joints"), dh.get("links")) {
        (Some(r), _) => (r, "joints"),
        (None, Some(r)) => (r, "links"),
        _ => return Err(err(name, "DH", "needs a `joints` or `links` list")),
    };
    let rows = rows.as_array().ok_or_else(|| err(name, format!("DH.{key}"), "not a list"))?;
    let file_convention = dh.get("convention").and_then(Value::as_str);
    let mut out = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let field = |f: &str| format!("DH.{key}[{i}].{f}");
        let convention = r.get("convention").and_then(Value::as_str).or(file_convention).unwrap_or("modified");
        if convention != "modified" {
            return Err(err(name, field("convention"), format!("{convention:?}: only modified DH is supported")));
        }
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
    }
    let tooltip_offset = match v.get("tooltip-offset") {
        None => None,
        Some(m) => Some(serde_json::from_value::<[[f64; 4]; 4]>(m.clone()).map_err(|e| err(name, "tooltip-offset", e.to_string()))?),
    };
    Ok(DvrkFile { rows: out, tooltip_offset, jaw: v.get("jaw").is_some() })
}

/// A chain from an arm file alone, or an arm and a tool (the arm cut to
/// [`ARM_ROWS`] rows, the tool's rows appended).
pub fn chain<T: Real>(arm: &DvrkFile, tool: Option<&DvrkFile>) -> Result<DhChain<T>, FormatError> {
    let mut rows: Vec<DhJoint<f64>> = arm.rows.clone();
    let mut offset = arm.tooltip_offset;
    let mut jaw = arm.jaw;
    if let Some(t) = tool {
        rows.truncate(ARM_ROWS);
        rows.extend(t.rows.iter().copied());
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
    if jaw {
        c = c.with_symmetric_jaw();
    }
    if let Some(m) = offset {
        let p: Pose<T> = crate::format::pose(&m, 0, "tooltip-offset")?;
        c = c.with_end_effector(p);
    }
    Ok(c)
}

/// Loads an arm file and, optionally, a tool file.
pub fn load<T: Real>(arm: &std::path::Path, tool: Option<&std::path::Path>) -> Result<DhChain<T>, FormatError> {
    let read = |p: &std::path::Path| -> Result<DvrkFile, FormatError> {
        let text = std::fs::read_to_string(p).map_err(|e| err(&p.display().to_string(), "", e.to_string()))?;
        parse(&text, &p.display().to_string())
    };
    let a = read(arm)?;
    let t = tool.map(read).transpose()?;
    chain(&a, t.as_ref())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_go_strings_stay() {
        let t = "{ // a\n \"u\": \"http://x\", /* b\n c */ \"v\": 1 }";
        let v: Value = serde_json::from_str(&strip_comments(t)).unwrap();
        assert_eq!(v["u"], "http://x");
        assert_eq!(v["v"], 1);
    }

    #[test]
    #[allow(clippy::approx_constant)] // the dVRK's 4-decimal pi is the input here
    fn only_near_half_pi_multiples_snap() {
        assert_eq!(snap_half_pi(1.5708), std::f64::consts::FRAC_PI_2);
        assert_eq!(snap_half_pi(-3.1416), -std::f64::consts::PI);
        assert_eq!(snap_half_pi(1.56), 1.56);
        assert_eq!(snap_half_pi(0.00005), 0.00005);
    }
}
