//! Reading and writing calibration files: OpenCV `cv::FileStorage` YAML and XML, and JSON.
//!
//! The two FileStorage parsers are hand-written on purpose. FileStorage YAML is not valid
//! YAML 1.1/1.2 (`%YAML:1.0` with a colon, the `!!opencv-matrix` local tag), so general YAML
//! crates either reject it or need pre-processing, and the maintained serde YAML crate was
//! deprecated by its author; the XML is a fixed two-level layout. Both parsers read only what
//! a calibration needs (scalars and `opencv-matrix` nodes: `rows`, `cols`, `dt`, `data`, in
//! block or flow style, so ROS `camera_info` YAML also reads) and report the line of the
//! first problem.

use nalgebra::Matrix3;

use super::{Camera, Distortion};
use crate::error::CalibrationIssue;

/// Iterations of the fixed-point undistortion before the Newton polish (OpenCV uses 5 by
/// default; more costs little and helps strong distortion).
pub const MAX_UNDISTORT_ITERATIONS: usize = 20;

/// The keys a calibration needs; others are skipped unread.
const NEEDED_KEYS: [&str; 4] = [
    "image_width",
    "image_height",
    "camera_matrix",
    "distortion_coefficients",
];

type ParseResult<T> = std::result::Result<T, (usize, CalibrationIssue)>;

/// A value read from a calibration file, with the line it started on.
#[derive(Debug, Clone)]
enum Value {
    Scalar(String, usize),
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
        line: usize,
    },
}

/// The JSON calibration form, with OpenCV's key names:
///
/// ```json
/// {"image_width": 1288, "image_height": 964,
///  "camera_matrix": [[1210.0, 0.0, 644.0], [0.0, 1210.0, 482.0], [0.0, 0.0, 1.0]],
///  "distortion_coefficients": [-0.2, 0.08, 0.0, 0.0, 0.0]}
/// ```
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraJson {
    /// Image width in pixels.
    pub image_width: u32,
    /// Image height in pixels.
    pub image_height: u32,
    /// The 3x3 intrinsic matrix, rows.
    pub camera_matrix: [[f64; 3]; 3],
    /// `k1, k2, p1, p2[, k3[, k4, k5, k6]]`.
    #[serde(default)]
    pub distortion_coefficients: Vec<f64>,
}

pub(crate) fn parse_calibration(text: &str) -> ParseResult<Camera> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    let map = if t.starts_with('{') {
        return parse_json(t);
    } else if t.starts_with("<?xml") || t.starts_with("<opencv_storage") || t.starts_with("<!--") {
        parse_xml(text)?
    } else if t.starts_with("%YAML") || t.starts_with("---") || looks_like_yaml(t) {
        parse_yaml(text)?
    } else {
        return Err((1, CalibrationIssue::UnknownFormat));
    };
    camera_from_map(&map)
}

fn looks_like_yaml(t: &str) -> bool {
    t.lines()
        .next()
        .is_some_and(|l| l.split_once(':').is_some_and(|(k, _)| is_key(k.trim())))
}

fn is_key(k: &str) -> bool {
    !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn parse_number(key: &str, tok: &str, line: usize) -> ParseResult<f64> {
    let t = tok.trim().trim_matches('"').trim_matches('\'');
    let v = match t {
        ".Inf" | ".inf" => Ok(f64::INFINITY),
        "-.Inf" | "-.inf" => Ok(f64::NEG_INFINITY),
        ".NaN" | ".nan" => Ok(f64::NAN),
        _ => t.parse::<f64>(),
    };
    v.map_err(|_| {
        (
            line,
            CalibrationIssue::BadNumber {
                key: key.to_string(),
                token: t.to_string(),
            },
        )
    })
}

fn camera_from_map(map: &[(String, Value)]) -> ParseResult<Camera> {
    let get = |k: &'static str| -> ParseResult<&Value> {
        map.iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v)
            .ok_or((0, CalibrationIssue::MissingKey { key: k }))
    };
    let scalar = |k: &'static str| -> ParseResult<(f64, usize)> {
        match get(k)? {
            Value::Scalar(s, line) => Ok((parse_number(k, s, *line)?, *line)),
            Value::Matrix {
                rows, cols, line, ..
            } => Err((
                *line,
                CalibrationIssue::BadShape {
                    key: k,
                    rows: *rows,
                    cols: *cols,
                    expected: "a scalar",
                },
            )),
        }
    };
    let size = |k: &'static str| -> ParseResult<u32> {
        let (v, line) = scalar(k)?;
        if v.fract() != 0.0 || !(1.0..=1.0e6).contains(&v) {
            return Err((
                line,
                CalibrationIssue::BadValue {
                    key: k,
                    value: v,
                    reason: "must be a positive whole number of pixels",
                },
            ));
        }
        Ok(v as u32)
    };
    let width = size("image_width")?;
    let height = size("image_height")?;
    let (k, kline) = match get("camera_matrix")? {
        Value::Matrix {
            rows: 3,
            cols: 3,
            data,
            line,
        } => (Matrix3::from_row_slice(data), *line),
        Value::Matrix {
            rows, cols, line, ..
        } => {
            return Err((
                *line,
                CalibrationIssue::BadShape {
                    key: "camera_matrix",
                    rows: *rows,
                    cols: *cols,
                    expected: "3x3",
                },
            ))
        }
        Value::Scalar(_, line) => {
            return Err((
                *line,
                CalibrationIssue::Syntax {
                    expected: "`camera_matrix` to be an opencv-matrix",
                },
            ))
        }
    };
    let dist = match map.iter().find(|(n, _)| n == "distortion_coefficients") {
        None => Distortion::default(),
        Some((
            _,
            Value::Matrix {
                rows,
                cols,
                data,
                line,
            },
        )) => {
            if (*rows != 1 && *cols != 1) && !data.is_empty() {
                return Err((
                    *line,
                    CalibrationIssue::BadShape {
                        key: "distortion_coefficients",
                        rows: *rows,
                        cols: *cols,
                        expected: "a vector of 4, 5 or 8 coefficients",
                    },
                ));
            }
            Distortion::from_opencv(data).ok_or((
                *line,
                CalibrationIssue::BadShape {
                    key: "distortion_coefficients",
                    rows: *rows,
                    cols: *cols,
                    expected: "4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]])",
                },
            ))?
        }
        Some((_, Value::Scalar(_, line))) => {
            return Err((
                *line,
                CalibrationIssue::Syntax {
                    expected: "`distortion_coefficients` to be an opencv-matrix",
                },
            ))
        }
    };
    camera_from_parts(&k, dist, width, height, kline)
}

fn camera_from_parts(
    k: &Matrix3<f64>,
    distortion: Distortion,
    width: u32,
    height: u32,
    kline: usize,
) -> ParseResult<Camera> {
    let skew_tol = 1e-9 * k[(0, 0)].abs().max(1.0);
    if k[(0, 1)].abs() > skew_tol {
        return Err((
            kline,
            CalibrationIssue::BadValue {
                key: "camera_matrix",
                value: k[(0, 1)],
                reason: "non-zero skew (row 0, column 1) is not supported",
            },
        ));
    }
    let last = [k[(1, 0)], k[(2, 0)], k[(2, 1)], k[(2, 2)] - 1.0];
    if last.iter().any(|v| v.abs() > 1e-9) {
        return Err((
            kline,
            CalibrationIssue::BadValue {
                key: "camera_matrix",
                value: k[(2, 2)],
                reason: "expected the form [fx 0 cx; 0 fy cy; 0 0 1]",
            },
        ));
    }
    let cam = Camera {
        fx: k[(0, 0)],
        fy: k[(1, 1)],
        cx: k[(0, 2)],
        cy: k[(1, 2)],
        width,
        height,
        distortion,
    };
    cam.validate().map_err(|(key, value, reason)| {
        (kline, CalibrationIssue::BadValue { key, value, reason })
    })?;
    Ok(cam)
}

// ---------------------------------------------------------------- YAML

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Colon,
    Open(char),
    Close(char),
    Comma,
}

fn tokenize_yaml(text: &str, first_line: usize) -> ParseResult<Vec<(Tok, usize)>> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = first_line + i;
        let l = match raw.find('#') {
            Some(p) => &raw[..p],
            None => raw,
        };
        let mut word = String::new();
        let flush = |w: &mut String, out: &mut Vec<(Tok, usize)>| {
            if !w.is_empty() {
                out.push((Tok::Word(std::mem::take(w)), line));
            }
        };
        let chars: Vec<char> = l.chars().collect();
        let mut j = 0;
        while j < chars.len() {
            let c = chars[j];
            match c {
                '[' | '{' => {
                    flush(&mut word, &mut out);
                    out.push((Tok::Open(c), line));
                }
                ']' | '}' => {
                    flush(&mut word, &mut out);
                    out.push((Tok::Close(c), line));
                }
                ',' => {
                    flush(&mut word, &mut out);
                    out.push((Tok::Comma, line));
                }
                // A colon ends a key only when followed by whitespace or the end of the line.
                ':' if chars.get(j + 1).is_none_or(|n| n.is_whitespace()) => {
                    flush(&mut word, &mut out);
                    out.push((Tok::Colon, line));
                }
                c if c.is_whitespace() => flush(&mut word, &mut out),
                _ => word.push(c),
            }
            j += 1;
        }
        flush(&mut word, &mut out);
    }
    Ok(out)
}

/// Parses a FileStorage YAML document into its top-level keys.
fn parse_yaml(text: &str) -> ParseResult<Vec<(String, Value)>> {
    // Split into top-level entries: a line starting at column 0 with `key:` opens one; more
    // indented lines (and flow continuations) belong to it.
    let mut entries: Vec<(String, String, usize)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim_end();
        let trimmed = l.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        if l.starts_with('%') || l == "---" || l == "..." {
            continue;
        }
        let indented = l.starts_with(' ') || l.starts_with('\t');
        if !indented {
            let Some((k, rest)) = l.split_once(':') else {
                return Err((
                    line,
                    CalibrationIssue::Syntax {
                        expected: "`key: value` at the top level",
                    },
                ));
            };
            let k = k.trim();
            if !is_key(k) {
                return Err((
                    line,
                    CalibrationIssue::Syntax {
                        expected: "a key made of letters, digits and `_`",
                    },
                ));
            }
            entries.push((k.to_string(), rest.to_string(), line));
        } else {
            match entries.last_mut() {
                Some((_, body, _)) => {
                    body.push('\n');
                    body.push_str(l);
                }
                None => {
                    return Err((
                        line,
                        CalibrationIssue::Syntax {
                            expected: "a top-level key before indented lines",
                        },
                    ))
                }
            }
        }
    }
    let mut map = Vec::new();
    for (key, body, line) in entries {
        // Other keys (calibration_time, flags, per-view errors...) may hold anything.
        if !NEEDED_KEYS.contains(&key.as_str()) {
            continue;
        }
        let body = body.trim_start();
        let body = body
            .strip_prefix("!!opencv-matrix")
            .or_else(|| body.strip_prefix("!<tag:yaml.org,2002:opencv-matrix>"))
            .unwrap_or(body);
        let toks = tokenize_yaml(body, line)?;
        let value = if toks.is_empty() {
            Value::Scalar(String::new(), line)
        } else if toks.len() == 1 {
            match &toks[0].0 {
                Tok::Word(w) => Value::Scalar(w.clone(), line),
                _ => {
                    return Err((
                        line,
                        CalibrationIssue::Syntax {
                            expected: "a value",
                        },
                    ))
                }
            }
        } else {
            matrix_from_tokens(&key, &toks, line)?
        };
        map.push((key, value));
    }
    Ok(map)
}

/// Reads `rows`, `cols`, `dt`, `data` from a block or flow mapping's tokens.
fn matrix_from_tokens(key: &str, toks: &[(Tok, usize)], line: usize) -> ParseResult<Value> {
    let mut i = 0;
    let mut depth_brace = 0;
    let (mut rows, mut cols, mut data): (Option<usize>, Option<usize>, Option<Vec<f64>>) =
        (None, None, None);
    let syntax = |l: usize, e: &'static str| (l, CalibrationIssue::Syntax { expected: e });
    while i < toks.len() {
        match &toks[i].0 {
            Tok::Open('{') => {
                depth_brace += 1;
                i += 1;
            }
            Tok::Close('}') => {
                depth_brace -= 1;
                i += 1;
            }
            Tok::Comma => i += 1,
            Tok::Word(sub) => {
                let l = toks[i].1;
                if toks.get(i + 1).map(|t| &t.0) != Some(&Tok::Colon) {
                    return Err(syntax(l, "`name:` inside an opencv-matrix"));
                }
                i += 2;
                match sub.as_str() {
                    "rows" | "cols" => {
                        let Some((Tok::Word(v), vl)) = toks.get(i) else {
                            return Err(syntax(l, "a number after `rows:`/`cols:`"));
                        };
                        let n = parse_number(&format!("{key}.{sub}"), v, *vl)?;
                        if n.fract() != 0.0 || !(0.0..=1.0e6).contains(&n) {
                            return Err(syntax(*vl, "a whole number of rows/cols"));
                        }
                        if sub == "rows" {
                            rows = Some(n as usize);
                        } else {
                            cols = Some(n as usize);
                        }
                        i += 1;
                    }
                    "data" => {
                        if toks.get(i).map(|t| &t.0) != Some(&Tok::Open('[')) {
                            return Err(syntax(l, "`[` after `data:`"));
                        }
                        i += 1;
                        let mut d = Vec::new();
                        loop {
                            match toks.get(i) {
                                Some((Tok::Close(']'), _)) => {
                                    i += 1;
                                    break;
                                }
                                Some((Tok::Comma, _)) => i += 1,
                                Some((Tok::Word(w), wl)) => {
                                    d.push(parse_number(&format!("{key}.data"), w, *wl)?);
                                    i += 1;
                                }
                                Some((_, wl)) => return Err(syntax(*wl, "a number in `data`")),
                                None => return Err(syntax(l, "`]` closing `data: [`")),
                            }
                        }
                        data = Some(d);
                    }
                    _ => {
                        // `dt` or an unknown field: skip one scalar or a bracketed list.
                        match toks.get(i) {
                            Some((Tok::Word(_), _)) => i += 1,
                            Some((Tok::Open(_), _)) => {
                                let mut depth = 0;
                                while let Some((t, _)) = toks.get(i) {
                                    match t {
                                        Tok::Open(_) => depth += 1,
                                        Tok::Close(_) => depth -= 1,
                                        _ => {}
                                    }
                                    i += 1;
                                    if depth == 0 {
                                        break;
                                    }
                                }
                            }
                            _ => return Err(syntax(l, "a value")),
                        }
                    }
                }
            }
            _ => return Err(syntax(toks[i].1, "`name: value` inside an opencv-matrix")),
        }
    }
    if depth_brace != 0 {
        return Err(syntax(line, "balanced `{` `}`"));
    }
    finish_matrix(key, rows, cols, data, line)
}

fn finish_matrix(
    key: &str,
    rows: Option<usize>,
    cols: Option<usize>,
    data: Option<Vec<f64>>,
    line: usize,
) -> ParseResult<Value> {
    let missing = |k: &'static str| (line, CalibrationIssue::MissingKey { key: k });
    let data = data.ok_or(missing("data"))?;
    let (rows, cols) = match (rows, cols) {
        (Some(r), Some(c)) => (r, c),
        // ROS-style lists without a shape: a vector.
        (None, None) => (1, data.len()),
        (None, _) => return Err(missing("rows")),
        (_, None) => return Err(missing("cols")),
    };
    if rows * cols != data.len() {
        return Err((
            line,
            CalibrationIssue::DataCount {
                key: key.to_string(),
                expected: rows * cols,
                found: data.len(),
            },
        ));
    }
    Ok(Value::Matrix {
        rows,
        cols,
        data,
        line,
    })
}

// ---------------------------------------------------------------- XML

struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    text: String,
    children: Vec<Element>,
    line: usize,
}

struct XmlReader<'a> {
    s: &'a str,
    pos: usize,
}

impl<'a> XmlReader<'a> {
    fn line(&self) -> usize {
        self.s[..self.pos].matches('\n').count() + 1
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
                let e = t.find("?>").ok_or(self.err("`?>`"))?;
                self.pos += e + 2;
            } else if t.starts_with("<!--") {
                let e = t.find("-->").ok_or(self.err("`-->` closing a comment"))?;
                self.pos += e + 3;
            } else {
                return Ok(());
            }
        }
    }

    fn element(&mut self) -> ParseResult<Element> {
        self.skip_misc()?;
        let line = self.line();
        if !self.rest().starts_with('<') {
            return Err(self.err("`<` opening an element"));
        }
        let end = self.rest().find('>').ok_or(self.err("`>` closing a tag"))?;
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
            let lt = r.find('<').ok_or(self.err("a closing tag"))?;
            el.text.push_str(&r[..lt]);
            self.pos += lt;
            let r = self.rest();
            if r.starts_with("<!--") {
                self.skip_misc()?;
            } else if let Some(after) = r.strip_prefix("</") {
                let e = after.find('>').ok_or(self.err("`>`"))?;
                if after[..e].trim() != el.name {
                    return Err(self.err("the closing tag of the open element"));
                }
                self.pos += 2 + e + 1;
                return Ok(el);
            } else {
                el.children.push(self.element()?);
            }
        }
    }
}

fn parse_xml(text: &str) -> ParseResult<Vec<(String, Value)>> {
    let mut rd = XmlReader { s: text, pos: 0 };
    let root = rd.element()?;
    if root.name != "opencv_storage" {
        return Err((
            root.line,
            CalibrationIssue::Syntax {
                expected: "the root element <opencv_storage>",
            },
        ));
    }
    let mut map = Vec::new();
    for c in &root.children {
        if !NEEDED_KEYS.contains(&c.name.as_str()) {
            continue;
        }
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

// ---------------------------------------------------------------- JSON

fn parse_json(text: &str) -> ParseResult<Camera> {
    let j: CameraJson = serde_json::from_str(text)
        .map_err(|e| (e.line(), CalibrationIssue::Json(e.to_string())))?;
    let k = Matrix3::from_fn(|r, c| j.camera_matrix[r][c]);
    let d = Distortion::from_opencv(&j.distortion_coefficients).ok_or((
        0,
        CalibrationIssue::BadShape {
            key: "distortion_coefficients",
            rows: 1,
            cols: j.distortion_coefficients.len(),
            expected: "4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]])",
        },
    ))?;
    camera_from_parts(&k, d, j.image_width, j.image_height, 0)
}

// ---------------------------------------------------------------- writers

fn fmt_list(v: &[f64], sep: &str) -> String {
    v.iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(sep)
}

pub(crate) fn write_yaml(c: &Camera) -> String {
    let k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0];
    let d = c.distortion.to_opencv();
    format!(
        "%YAML:1.0\n---\nimage_width: {}\nimage_height: {}\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ {} ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: {}\n   dt: d\n   data: [ {} ]\n",
        c.width,
        c.height,
        fmt_list(&k, ", "),
        d.len(),
        fmt_list(&d, ", ")
    )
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

pub(crate) fn write_json(c: &Camera) -> String {
    let j = CameraJson {
        image_width: c.width,
        image_height: c.height,
        camera_matrix: [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]],
        distortion_coefficients: c.distortion.to_opencv(),
    };
    serde_json::to_string_pretty(&j).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    const OPENCV_YAML: &str = "%YAML:1.0
---
calibration_time: \"Tue 15 Dec 2026 10:00:00 UTC\"
image_width: 1288
image_height: 964
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.2104938432581558e+03, 0., 6.4112930297851562e+02, 0.,
       1.2081712727050781e+03, 4.8350921630859375e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.1310832989215851e-01, 9.1035187244415283e-02,
       1.1849700426682830e-03, -7.6998269557952881e-04,
       -1.0471379756927490e-02 ]
avg_reprojection_error: 2.1800000000000000e-01
";

    const OPENCV_XML: &str = r#"<?xml version="1.0"?>
<opencv_storage>
<calibration_time>"Tue 15 Dec 2026"</calibration_time>
<image_width>1288</image_width>
<image_height>964</image_height>
<!-- intrinsics -->
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    1.2104938432581558e+03 0. 6.4112930297851562e+02 0.
    1.2081712727050781e+03 4.8350921630859375e+02 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -2.1310832989215851e-01 9.1035187244415283e-02 1.1849700426682830e-03
    -7.6998269557952881e-04 -1.0471379756927490e-02</data></distortion_coefficients>
</opencv_storage>
"#;

    const ROS_YAML: &str = "image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0.0, 320.0, 0.0, 501.0, 240.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.2, 0.0, 0.0, 0.0]}
";

    #[test]
    fn reads_opencv_yaml_and_xml_alike() {
        let y = parse_calibration(OPENCV_YAML).expect("yaml");
        let x = parse_calibration(OPENCV_XML).expect("xml");
        assert_eq!(y, x);
        assert_eq!((y.width, y.height), (1288, 964));
        assert!((y.fx - 1210.4938432581558).abs() < 1e-9);
        assert!((y.cy - 483.50921630859375).abs() < 1e-9);
        assert!((y.distortion.k3 + 0.01047137975692749).abs() < 1e-12);
        assert!((y.distortion.p2 + 7.699_826_955_795_288e-4).abs() < 1e-15);
    }

    #[test]
    fn reads_ros_style_yaml() {
        let c = parse_calibration(ROS_YAML).expect("ros yaml");
        assert_eq!(c.fy, 501.0);
        assert_eq!(c.distortion.k2, -0.2);
    }

    #[test]
    fn writers_round_trip() {
        let c = parse_calibration(OPENCV_YAML).expect("yaml");
        for text in [write_yaml(&c), write_xml(&c), write_json(&c)] {
            let b = parse_calibration(&text).expect("round trip");
            // serde_json's default float parser may differ in the last bit.
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
            assert!(
                close(b.fx, c.fx) && close(b.fy, c.fy) && close(b.cx, c.cx),
                "{text}"
            );
            assert!(close(b.cy, c.cy) && (b.width, b.height) == (c.width, c.height));
            for (x, y) in b
                .distortion
                .to_opencv()
                .iter()
                .zip(c.distortion.to_opencv())
            {
                assert!(close(*x, y), "{text}");
            }
        }
    }

    #[test]
    fn malformed_files_name_the_line_and_problem() {
        let bad_number = OPENCV_YAML.replace("6.4112930297851562e+02", "6.41x");
        let (line, what) = parse_calibration(&bad_number).expect_err("bad number");
        assert_eq!(line, 11);
        assert!(matches!(what, CalibrationIssue::BadNumber { ref token, .. } if token == "6.41x"));

        let short = OPENCV_YAML.replace("0., 0., 1. ]", "0., 0. ]");
        let (line, what) = parse_calibration(&short).expect_err("short data");
        assert_eq!(line, 7);
        assert_eq!(
            what,
            CalibrationIssue::DataCount {
                key: "camera_matrix".into(),
                expected: 9,
                found: 8
            }
        );

        let no_width = OPENCV_YAML.replace("image_width: 1288\n", "");
        let (_, what) = parse_calibration(&no_width).expect_err("missing");
        assert_eq!(what, CalibrationIssue::MissingKey { key: "image_width" });

        let unclosed = OPENCV_XML.replace("</camera_matrix>", "");
        let (line, what) = parse_calibration(&unclosed).expect_err("unclosed");
        assert!(line > 1, "{line}");
        assert!(matches!(what, CalibrationIssue::Syntax { .. }));

        let negative = OPENCV_XML.replace("1.2104938432581558e+03", "-5");
        let (_, what) = parse_calibration(&negative).expect_err("negative focal");
        assert!(matches!(what, CalibrationIssue::BadValue { key: "fx", .. }));

        let six = OPENCV_YAML
            .replace("rows: 5", "rows: 6")
            .replace("-1.0471379756927490e-02 ]", "-1.0471379756927490e-02, 0. ]");
        let (_, what) = parse_calibration(&six).expect_err("6 coefficients");
        assert!(matches!(
            what,
            CalibrationIssue::BadShape {
                key: "distortion_coefficients",
                ..
            }
        ));

        let (_, what) = parse_calibration("\u{1}garbage").expect_err("garbage");
        assert_eq!(what, CalibrationIssue::UnknownFormat);

        let (line, what) = parse_calibration("{\"image_width\": 10,\n\"image_height\": \"x\"}")
            .expect_err("json type");
        assert_eq!(line, 2);
        assert!(matches!(what, CalibrationIssue::Json(_)));
    }
}
