//! The line of a field in a JSON text, for error messages about a value that
//! parsed as JSON but is wrong (`serde_json::Value` keeps no positions).
//!
//! A path is written as the loaders name fields: `DH.joints[2].theta`. The
//! line is that of the field's value; a field that is missing gets the line
//! where its innermost existing parent begins (`DH.joints[2]` for a row
//! without `theta`), so a user always lands near the fault.

/// One step of a path: an object key or an array index.
#[derive(Debug, PartialEq)]
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (key, mut rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if !key.is_empty() {
            out.push(Step::Key(key));
        }
        while let Some((index, after)) = rest.split_once(']') {
            match index.parse() {
                Ok(i) => out.push(Step::Index(i)),
                Err(_) => return out,
            }
            rest = after.strip_prefix('[').unwrap_or(after);
        }
    }
    out
}

/// A forward scanner over JSON text that counts lines.
struct Scan<'a> {
    text: &'a [u8],
    at: usize,
    line: usize,
}

impl Scan<'_> {
    fn peek(&self) -> Option<u8> {
        self.text.get(self.at).copied()
    }
    fn bump(&mut self) -> Option<u8> {
        let c = self.peek()?;
        self.at += 1;
        if c == b'\n' {
            self.line += 1;
        }
        Some(c)
    }
    fn blank(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\r' | b'\n')) {
            self.bump();
        }
    }
    /// A string's contents (the opening quote already next).
    fn string(&mut self) -> &str {
        self.bump();
        let start = self.at;
        while let Some(c) = self.bump() {
            match c {
                b'\\' => {
                    self.bump();
                }
                b'"' => return core::str::from_utf8(&self.text[start..self.at - 1]).unwrap_or(""),
                _ => {}
            }
        }
        ""
    }
    /// Past one value of any kind.
    fn skip(&mut self) {
        self.blank();
        match self.peek() {
            Some(b'"') => {
                self.string();
            }
            Some(b'{' | b'[') => {
                let mut depth = 0usize;
                while let Some(c) = self.peek() {
                    match c {
                        b'"' => {
                            self.string();
                            continue;
                        }
                        b'{' | b'[' => depth += 1,
                        b'}' | b']' => {
                            depth -= 1;
                            if depth == 0 {
                                self.bump();
                                return;
                            }
                        }
                        _ => {}
                    }
                    self.bump();
                }
            }
            _ => {
                while let Some(c) = self.peek() {
                    if matches!(c, b',' | b'}' | b']') || c.is_ascii_whitespace() {
                        return;
                    }
                    self.bump();
                }
            }
        }
    }
    /// The line of the value at `path` below the value that starts here,
    /// or of the innermost one that exists.
    fn find(&mut self, path: &[Step<'_>]) -> usize {
        self.blank();
        let here = self.line;
        let Some((first, rest)) = path.split_first() else { return here };
        match (first, self.peek()) {
            (Step::Key(want), Some(b'{')) => {
                self.bump();
                loop {
                    self.blank();
                    if self.peek() != Some(b'"') {
                        return here;
                    }
                    let key = self.string() == *want;
                    self.blank();
                    self.bump(); // ':'
                    if key {
                        return self.find(rest);
                    }
                    self.skip();
                    self.blank();
                    if self.bump() != Some(b',') {
                        return here;
                    }
                }
            }
            (Step::Index(want), Some(b'[')) => {
                self.bump();
                for _ in 0..*want {
                    self.skip();
                    self.blank();
                    if self.bump() != Some(b',') {
                        return here;
                    }
                }
                self.blank();
                if self.peek() == Some(b']') {
                    return here;
                }
                self.find(rest)
            }
            _ => here,
        }
    }
}

/// The 1-based line of `path`'s value in `text` (see the module's comment);
/// 1 for an empty path.
pub fn line_of(text: &str, path: &str) -> usize {
    Scan { text: text.as_bytes(), at: 0, line: 1 }.find(&steps(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"{
  "DH": {
    "convention": "modified",
    "joints": [
      { "type": "revolute", "theta": 0 },
      {
        "type": "prismatic",
        "name": "a \"quoted\" [name]",
        "theta": "x"
      }
    ]
  },
  "jaw": { "qmin": 1,
           "qmax": 0 }
}"#;

    #[test]
    fn fields_are_found_on_their_lines() {
        assert_eq!(line_of(TEXT, ""), 1);
        assert_eq!(line_of(TEXT, "DH"), 2);
        assert_eq!(line_of(TEXT, "DH.convention"), 3);
        assert_eq!(line_of(TEXT, "DH.joints"), 4);
        assert_eq!(line_of(TEXT, "DH.joints[0].type"), 5);
        assert_eq!(line_of(TEXT, "DH.joints[1]"), 6);
        assert_eq!(line_of(TEXT, "DH.joints[1].theta"), 9);
        assert_eq!(line_of(TEXT, "jaw.qmax"), 14);
    }

    #[test]
    fn a_missing_field_gets_its_parent_line() {
        assert_eq!(line_of(TEXT, "DH.joints[1].alpha"), 6);
        assert_eq!(line_of(TEXT, "DH.joints[7].alpha"), 4);
        assert_eq!(line_of(TEXT, "tooltip_offset"), 1);
        assert_eq!(line_of(TEXT, "DH.joints[0].theta.deeper"), 5);
    }

    #[test]
    fn paths_are_split_as_the_loaders_write_them() {
        assert_eq!(steps("DH.joints[2].theta"), [Step::Key("DH"), Step::Key("joints"), Step::Index(2), Step::Key("theta")]);
        assert_eq!(steps("m[1][3]"), [Step::Key("m"), Step::Index(1), Step::Index(3)]);
    }
}
