//! Reading and writing calibration files: OpenCV `cv::FileStorage` YAML ([`yaml`]) and XML
//! ([`xml`]), and JSON ([`json`]); this module holds what the formats share (the choice of
//! format, numbers, the matrix shape check, the camera built from the keys).
//!
//! The two FileStorage parsers are hand-written on purpose. FileStorage YAML is not valid
//! YAML 1.1/1.2 (`%YAML:1.0` with a colon, the `!!opencv-matrix` local tag), so general YAML
//! crates either reject it or need pre-processing, and the maintained serde YAML crate was
//! deprecated by its author; the XML is a fixed two-level layout. Both parsers read only what
//! a calibration needs (scalars and `opencv-matrix` nodes: `rows`, `cols`, `dt`, `data`, in
//! block or flow style, so ROS `camera_info` YAML also reads) and report the line of the
//! first problem.

mod json;
mod xml;
mod yaml;

pub(crate) use json::write_json;
pub use json::CameraJson;
pub(crate) use xml::write_xml;
pub use xml::MAX_XML_DEPTH;
pub(crate) use yaml::write_yaml;

use nalgebra::Matrix3;

use super::{Camera, Distortion};
use crate::error::CalibrationIssue;

/// The keys a calibration needs; others are skipped unread.
pub(super) const NEEDED_KEYS: [&str; 4] = [
    "image_width",
    "image_height",
    "camera_matrix",
    "distortion_coefficients",
];

pub(super) type ParseResult<T> = std::result::Result<T, (usize, CalibrationIssue)>;

/// A value read from a calibration file, with the line it started on.
#[derive(Debug, Clone)]
pub(super) enum Value {
    Scalar(String, usize),
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
        line: usize,
    },
}

pub(crate) fn parse_calibration(text: &str) -> ParseResult<Camera> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    let map = if t.starts_with('{') {
        return json::parse_json(t);
    } else if t.starts_with("<?xml") || t.starts_with("<opencv_storage") || t.starts_with("<!--") {
        xml::parse_xml(text)?
    } else if t.starts_with("%YAML") || t.starts_with("---") || looks_like_yaml(t) {
        yaml::parse_yaml(text)?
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

pub(super) fn is_key(k: &str) -> bool {
    !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

pub(super) fn parse_number(key: &str, tok: &str, line: usize) -> ParseResult<f64> {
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
    let size = |k: &'static str| -> ParseResult<(u32, usize)> {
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
        Ok((v as u32, line))
    };
    let (width, wline) = size("image_width")?;
    let (height, hline) = size("image_height")?;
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
    let mut dline = kline;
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
            dline = *line;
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
    let lines = Lines {
        width: wline,
        height: hline,
        matrix: kline,
        distortion: dline,
    };
    camera_from_parts(&k, dist, width, height, &lines)
}

/// The lines of the keys of a calibration, for locating a bad value (0 where unknown).
#[derive(Default)]
pub(super) struct Lines {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) matrix: usize,
    pub(super) distortion: usize,
}

#[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(x <= tol)` refuses NaN too
pub(super) fn camera_from_parts(
    k: &Matrix3<f64>,
    distortion: Distortion,
    width: u32,
    height: u32,
    lines: &Lines,
) -> ParseResult<Camera> {
    let kline = lines.matrix;
    // Written as `!(x <= tol)` so that NaN is refused too.
    let skew_tol = 1e-9 * k[(0, 0)].abs().max(1.0);
    if !(k[(0, 1)].abs() <= skew_tol) {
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
    if let Some(v) = last.iter().find(|v| !(v.abs() <= 1e-9)) {
        return Err((
            kline,
            CalibrationIssue::BadValue {
                key: "camera_matrix",
                value: *v,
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
        let line = match key {
            "image_width" | "image_width*image_height" => lines.width,
            "image_height" => lines.height,
            "k1" | "k2" | "k3" | "k4" | "k5" | "k6" | "p1" | "p2" => lines.distortion,
            _ => kline,
        };
        (line, CalibrationIssue::BadValue { key, value, reason })
    })?;
    Ok(cam)
}

pub(super) fn finish_matrix(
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
    let expected = rows.saturating_mul(cols);
    if expected != data.len() {
        return Err((
            line,
            CalibrationIssue::DataCount {
                key: key.to_string(),
                expected,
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

pub(super) fn fmt_list(v: &[f64], sep: &str) -> String {
    v.iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(sep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::io::{write_json, write_xml, write_yaml};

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
