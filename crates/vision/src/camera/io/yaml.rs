//! OpenCV FileStorage YAML (`%YAML:1.0`, `!!opencv-matrix`) and ROS `camera_info` YAML: a
//! line-based split into top-level keys and a tokenizer for the values of the keys a
//! calibration needs.

use super::{finish_matrix, fmt_list, is_key, parse_number, ParseResult, Value, NEEDED_KEYS};
use crate::camera::Camera;
use crate::error::CalibrationIssue;

use std::collections::HashMap;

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
pub(super) fn parse_yaml(text: &str) -> ParseResult<Vec<(String, Value)>> {
    // Split into top-level entries: a line starting at column 0 with `key:` opens one; more
    // indented lines (and flow continuations) belong to it.
    let mut entries: Vec<(String, String, usize)> = Vec::new();
    // A key given twice is an error, not silently the first or the last.
    let mut first_lines: HashMap<String, usize> = HashMap::new();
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
            if let Some(&first_line) = first_lines.get(k) {
                return Err((
                    line,
                    CalibrationIssue::DuplicateKey {
                        key: k.to_string(),
                        first_line,
                    },
                ));
            }
            first_lines.insert(k.to_string(), line);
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
        // Spaces only: a newline here is a line of its own, kept for the line numbers.
        let body = body.trim_start_matches([' ', '\t']);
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
    let mut seen: HashMap<&str, usize> = HashMap::new();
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
                if let Some(&first_line) = seen.get(sub.as_str()) {
                    return Err((
                        l,
                        CalibrationIssue::DuplicateKey {
                            key: format!("{key}.{sub}"),
                            first_line,
                        },
                    ));
                }
                seen.insert(sub.as_str(), l);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_given_twice_is_an_error_naming_both_lines() {
        let text = "%YAML:1.0\n---\nimage_width: 640\nflags: 0\nimage_width: 1280\n";
        let (line, what) = parse_yaml(text).expect_err("twice");
        assert_eq!(line, 5);
        assert_eq!(
            what,
            CalibrationIssue::DuplicateKey {
                key: "image_width".into(),
                first_line: 3
            }
        );
        // Keys the calibration does not need count too: the file is ambiguous either way.
        assert!(parse_yaml("flags: 0\nflags: 1\n").is_err());
        let rows = "camera_matrix: !!opencv-matrix\n   rows: 3\n   rows: 3\n   cols: 3\n";
        let (line, what) = parse_yaml(rows).expect_err("rows twice");
        assert_eq!(line, 3);
        assert_eq!(
            what,
            CalibrationIssue::DuplicateKey {
                key: "camera_matrix.rows".into(),
                first_line: 2
            }
        );
    }
}
