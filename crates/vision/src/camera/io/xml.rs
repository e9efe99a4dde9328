//! OpenCV FileStorage XML (`<opencv_storage>`): a small reader of elements, attributes and
//! text (no entities, no namespaces: FileStorage writes none in a calibration).

use super::{finish_matrix, fmt_list, is_key, parse_number, ParseResult, Value, NEEDED_KEYS};
use crate::camera::Camera;
use crate::error::CalibrationIssue;

use std::cell::Cell;
use std::collections::HashMap;

struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    text: String,
    children: Vec<Element>,
    line: usize,
}

/// Deepest element nesting accepted. A calibration needs three levels
/// (`opencv_storage` / `camera_matrix` / `data`); FileStorage nests sequences and maps of other
/// keys a few levels more. The reader recurses once per level, so the limit also keeps a
/// hostile file from overflowing the stack.
pub const MAX_XML_DEPTH: usize = 64;

struct XmlReader<'a> {
    s: &'a str,
    pos: usize,
    /// `(byte offset, 1-based line at that offset)` of the last line count: the reader only
    /// moves forward, so counting on from there keeps the whole parse linear in the file size.
    counted: Cell<(usize, usize)>,
}

impl<'a> XmlReader<'a> {
    fn new(s: &'a str) -> Self {
        Self {
            s,
            pos: 0,
            counted: Cell::new((0, 1)),
        }
    }

    /// The 1-based line of the current position.
    fn line(&self) -> usize {
        let (at, line) = self.counted.get();
        let (from, base) = if at <= self.pos { (at, line) } else { (0, 1) };
        let newlines = self.s.as_bytes()[from..self.pos]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.counted.set((self.pos, base + newlines));
        base + newlines
    }

    fn err(&self, expected: &'static str) -> (usize, CalibrationIssue) {
        (self.line(), CalibrationIssue::Syntax { expected })
    }

    fn rest(&self) -> &'a str {
        &self.s[self.pos..]
    }

    /// Skips whitespace, the XML declaration, comments and processing instructions.
    fn skip_misc(&mut self) -> ParseResult<()> {
        loop {
            let r = self.rest();
            let t = r.trim_start();
            self.pos += r.len() - t.len();
            if t.starts_with("<?") {
                let e = t.find("?>").ok_or_else(|| self.err("`?>`"))?;
                self.pos += e + 2;
            } else if t.starts_with("<!--") {
                let e = t
                    .find("-->")
                    .ok_or_else(|| self.err("`-->` closing a comment"))?;
                self.pos += e + 3;
            } else {
                return Ok(());
            }
        }
    }

    /// Reads one element and its children; `depth` is its nesting level (the root is 1).
    fn element(&mut self, depth: usize) -> ParseResult<Element> {
        self.skip_misc()?;
        let line = self.line();
        if depth > MAX_XML_DEPTH {
            return Err((
                line,
                CalibrationIssue::TooDeep {
                    limit: MAX_XML_DEPTH,
                },
            ));
        }
        if !self.rest().starts_with('<') {
            return Err(self.err("`<` opening an element"));
        }
        let end = self
            .rest()
            .find('>')
            .ok_or_else(|| self.err("`>` closing a tag"))?;
        let tag = &self.rest()[1..end];
        self.pos += end + 1;
        let self_closing = tag.ends_with('/');
        let tag = tag.trim_end_matches('/');
        let mut parts = tag.splitn(2, char::is_whitespace);
        let name = parts.next().unwrap_or("").to_string();
        if !is_key(&name) {
            return Err((
                line,
                CalibrationIssue::Syntax {
                    expected: "an element name",
                },
            ));
        }
        let mut attrs = Vec::new();
        let mut a = parts.next().unwrap_or("").trim();
        while !a.is_empty() {
            let Some((k, v)) = a.split_once('=') else {
                return Err((
                    line,
                    CalibrationIssue::Syntax {
                        expected: "attr=\"value\"",
                    },
                ));
            };
            let v = v.trim_start();
            let q = v.chars().next().filter(|c| *c == '"' || *c == '\'');
            let Some(q) = q else {
                return Err((
                    line,
                    CalibrationIssue::Syntax {
                        expected: "a quoted attribute value",
                    },
                ));
            };
            let close = v[1..].find(q).ok_or((
                line,
                CalibrationIssue::Syntax {
                    expected: "a closing quote",
                },
            ))?;
            attrs.push((k.trim().to_string(), v[1..1 + close].to_string()));
            a = v[close + 2..].trim();
        }
        let mut el = Element {
            name,
            attrs,
            text: String::new(),
            children: Vec::new(),
            line,
        };
        if self_closing {
            return Ok(el);
        }
        loop {
            let r = self.rest();
            let lt = r.find('<').ok_or_else(|| self.err("a closing tag"))?;
            el.text.push_str(&r[..lt]);
            self.pos += lt;
            let r = self.rest();
            if r.starts_with("<!--") {
                self.skip_misc()?;
            } else if let Some(after) = r.strip_prefix("</") {
                let e = after.find('>').ok_or_else(|| self.err("`>`"))?;
                if after[..e].trim() != el.name {
                    return Err(self.err("the closing tag of the open element"));
                }
                self.pos += 2 + e + 1;
                return Ok(el);
            } else {
                el.children.push(self.element(depth + 1)?);
            }
        }
    }
}

pub(super) fn parse_xml(text: &str) -> ParseResult<Vec<(String, Value)>> {
    let mut rd = XmlReader::new(text);
    let root = rd.element(1)?;
    if root.name != "opencv_storage" {
        return Err((
            root.line,
            CalibrationIssue::Syntax {
                expected: "the root element <opencv_storage>",
            },
        ));
    }
    rd.skip_misc()?;
    if !rd.rest().is_empty() {
        return Err(rd.err("the end of the file after </opencv_storage>"));
    }
    // A key given twice is an error, not silently the first or the last (`_` names the
    // elements of a sequence, which repeat by design).
    no_duplicates(&root.children, "")?;
    let mut map = Vec::new();
    for c in &root.children {
        if !NEEDED_KEYS.contains(&c.name.as_str()) {
            continue;
        }
        no_duplicates(&c.children, &c.name)?;
        let is_matrix = c
            .attrs
            .iter()
            .any(|(k, v)| k == "type_id" && v == "opencv-matrix")
            || c.children.iter().any(|g| g.name == "data");
        let value = if is_matrix {
            let find = |n: &str| c.children.iter().find(|g| g.name == n);
            let dim = |n: &'static str| -> ParseResult<Option<usize>> {
                match find(n) {
                    None => Ok(None),
                    Some(g) => {
                        let v = parse_number(&format!("{}.{n}", c.name), g.text.trim(), g.line)?;
                        if v.fract() != 0.0 || !(0.0..=1.0e6).contains(&v) {
                            return Err((
                                g.line,
                                CalibrationIssue::Syntax {
                                    expected: "a whole number of rows/cols",
                                },
                            ));
                        }
                        Ok(Some(v as usize))
                    }
                }
            };
            let rows = dim("rows")?;
            let cols = dim("cols")?;
            let data = match find("data") {
                None => None,
                Some(g) => {
                    let mut d = Vec::new();
                    let mut l = g.line;
                    for (i, ln) in g.text.split('\n').enumerate() {
                        if i > 0 {
                            l += 1;
                        }
                        for tok in ln.split_whitespace() {
                            d.push(parse_number(&format!("{}.data", c.name), tok, l)?);
                        }
                    }
                    Some(d)
                }
            };
            finish_matrix(&c.name, rows, cols, data, c.line)?
        } else {
            Value::Scalar(c.text.trim().to_string(), c.line)
        };
        map.push((c.name.clone(), value));
    }
    Ok(map)
}

/// Refuses two elements of the same name (other than `_`) among `children` of `parent`.
fn no_duplicates(children: &[Element], parent: &str) -> ParseResult<()> {
    let mut first: HashMap<&str, usize> = HashMap::new();
    for c in children.iter().filter(|c| c.name != "_") {
        if let Some(&first_line) = first.get(c.name.as_str()) {
            let key = if parent.is_empty() {
                c.name.clone()
            } else {
                format!("{parent}.{}", c.name)
            };
            return Err((c.line, CalibrationIssue::DuplicateKey { key, first_line }));
        }
        first.insert(&c.name, c.line);
    }
    Ok(())
}

pub(crate) fn write_xml(c: &Camera) -> String {
    let k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0];
    let d = c.distortion.to_opencv();
    format!(
        "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>{}</image_width>\n<image_height>{}</image_height>\n<camera_matrix type_id=\"opencv-matrix\">\n  <rows>3</rows>\n  <cols>3</cols>\n  <dt>d</dt>\n  <data>\n    {}</data></camera_matrix>\n<distortion_coefficients type_id=\"opencv-matrix\">\n  <rows>{}</rows>\n  <cols>1</cols>\n  <dt>d</dt>\n  <data>\n    {}</data></distortion_coefficients>\n</opencv_storage>\n",
        c.width,
        c.height,
        fmt_list(&k, " "),
        d.len(),
        fmt_list(&d, " ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "<?xml version=\"1.0\"?>\n<opencv_storage>\n";

    #[test]
    fn nesting_deeper_than_the_limit_is_refused_at_its_line() {
        let mut deep = HEAD.to_string();
        for _ in 0..20_000 {
            deep.push_str("<a>\n");
        }
        let (line, what) = parse_xml(&deep).expect_err("too deep");
        // The root is level 1 on line 2; level MAX_XML_DEPTH + 1 opens on the line after.
        assert_eq!(line, 2 + MAX_XML_DEPTH);
        assert_eq!(
            what,
            CalibrationIssue::TooDeep {
                limit: MAX_XML_DEPTH
            }
        );
        // At the limit the reader goes on (and finds the missing closing tags).
        let mut ok = HEAD.to_string();
        ok.push_str(&"<a>".repeat(MAX_XML_DEPTH - 1));
        ok.push_str(&"</a>".repeat(MAX_XML_DEPTH - 1));
        ok.push_str("</opencv_storage>\n");
        assert!(parse_xml(&ok).is_ok());
    }

    #[test]
    fn many_elements_read_in_linear_time() {
        // 200,000 elements (a 2 MB file): the line of each was counted from the start of
        // the file, so this took hours; counted on, it is milliseconds.
        let mut text = HEAD.to_string();
        for i in 0..200_000 {
            text.push_str(&format!("<k{i}/>\n"));
        }
        text.push_str("</opencv_storage>\n");
        let start = std::time::Instant::now();
        assert!(parse_xml(&text).expect("valid").is_empty());
        assert!(start.elapsed() < std::time::Duration::from_secs(3));
        // An error at the end still names its line.
        let bad = text.replace("</opencv_storage>\n", "<unclosed");
        let (line, _) = parse_xml(&bad).expect_err("unclosed");
        assert_eq!(line, 200_003);
    }

    #[test]
    fn duplicates_and_trailing_elements_are_errors() {
        let dup = format!(
            "{HEAD}<image_width>10</image_width>\n<image_width>20</image_width>\n</opencv_storage>"
        );
        let (line, what) = parse_xml(&dup).expect_err("twice");
        assert_eq!(line, 4);
        assert_eq!(
            what,
            CalibrationIssue::DuplicateKey {
                key: "image_width".into(),
                first_line: 3
            }
        );
        let rows = format!(
            "{HEAD}<camera_matrix type_id=\"opencv-matrix\">\n<rows>3</rows>\n<rows>3</rows>\n\
             </camera_matrix></opencv_storage>"
        );
        let (_, what) = parse_xml(&rows).expect_err("rows twice");
        assert!(
            matches!(what, CalibrationIssue::DuplicateKey { ref key, .. } if key == "camera_matrix.rows")
        );
        // Sequence elements `_` repeat by design.
        let seq = format!("{HEAD}<per_view>\n<_>1</_>\n<_>2</_></per_view>\n</opencv_storage>");
        assert!(parse_xml(&seq).is_ok());
        let after = format!("{HEAD}</opencv_storage>\n<!-- fine -->\n<a/>\n");
        let (line, what) = parse_xml(&after).expect_err("after the root");
        assert_eq!(line, 5);
        assert!(matches!(what, CalibrationIssue::Syntax { .. }));
    }
}
