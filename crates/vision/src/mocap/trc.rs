//! The TRC marker-trajectory format (Motion Analysis; OpenSim's `TRCFileAdapter`): tab-separated
//! text, read here by hand (it is five header lines and a table; no maintained Rust reader
//! exists).
//!
//! ```text
//! PathFileType  4  (X/Y/Z)  walk.trc
//! DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//! 100  100  500  3  mm  100  1  500
//! Frame#  Time  M1        M2        M3
//!               X1 Y1 Z1  X2 Y2 Z2  X3 Y3 Z3
//! (an optional blank line)
//! 1  0.00  x y z  x y z  x y z
//! ```
//!
//! Fields are separated by tabs. A marker that is not seen in a frame has its three fields
//! empty, `NaN`, or all three exactly `0` (the convention of several capture systems); a row may
//! also end early, leaving its last markers unseen. Every other departure (a number that does
//! not parse, one or two of a marker's three fields empty, more fields than markers, a row
//! count that differs from `NumFrames`) is an error naming the line.

use std::path::Path;

use nalgebra::Vector3;

use super::{unit_scale, MarkerData};
use crate::{Error, Result};

/// Reads a TRC file (see the module docs). Coordinates are converted to mm from the `Units`
/// of line 3 (`mm`, `cm` or `m`).
pub fn read_trc(path: &Path) -> Result<MarkerData> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_trc(&text, path)
}

/// Parses TRC text; `path` names the source in errors.
pub fn parse_trc(text: &str, path: &Path) -> Result<MarkerData> {
    let err = |line: usize, message: String| Error::Mocap {
        path: path.to_path_buf(),
        line,
        message,
    };
    let lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
    if lines.len() < 5 {
        return Err(err(
            lines.len().max(1),
            format!(
                "a TRC file has at least 5 header lines, this one has {} lines",
                lines.len()
            ),
        ));
    }
    if !lines[0].starts_with("PathFileType") {
        return Err(err(
            1,
            "expected `PathFileType` (the first line of a TRC file)".into(),
        ));
    }
    // Lines 2 and 3: keys and their values.
    let keys: Vec<&str> = lines[1].split('\t').map(str::trim).collect();
    let values: Vec<&str> = lines[2].split('\t').map(str::trim).collect();
    let value = |key: &str| -> Result<&str> {
        let k = keys
            .iter()
            .position(|k| k.eq_ignore_ascii_case(key))
            .ok_or_else(|| err(2, format!("the header has no `{key}` field")))?;
        values
            .get(k)
            .copied()
            .filter(|v| !v.is_empty())
            .ok_or_else(|| err(3, format!("no value for `{key}` (field {})", k + 1)))
    };
    let count = |key: &str| -> Result<usize> {
        let v = value(key)?;
        v.parse::<usize>()
            .map_err(|_| err(3, format!("`{key}` is `{v}`, not a whole number")))
    };
    let n_frames = count("NumFrames")?;
    let n_markers = count("NumMarkers")?;
    let units = value("Units")?;
    let scale = unit_scale(units).ok_or_else(|| {
        err(
            3,
            format!("`Units` is `{units}`; this reader knows mm, cm and m"),
        )
    })?;
    let rate_text = value("DataRate")?;
    let rate_hz = rate_text
        .parse::<f64>()
        .ok()
        .filter(|r| r.is_finite() && *r > 0.0)
        .ok_or_else(|| {
            err(
                3,
                format!("`DataRate` is `{rate_text}`, not a positive number"),
            )
        })?;
    // Line 4: Frame#, Time, then each marker's name followed by two empty fields.
    let names: Vec<String> = lines[3]
        .split('\t')
        .skip(2)
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .collect();
    if names.len() != n_markers {
        return Err(err(
            4,
            format!(
                "{} marker names, but line 3 declares NumMarkers {n_markers}",
                names.len()
            ),
        ));
    }
    // Line 5 names the coordinates (X1 Y1 Z1 ...); then an optional blank line.
    let mut positions = Vec::with_capacity(n_frames);
    let mut frame_numbers = Vec::with_capacity(n_frames);
    let mut quanta = Vec::new();
    for (k, line) in lines.iter().enumerate().skip(5) {
        let ln = k + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split('\t').map(str::trim).collect();
        if fields.len() < 2 {
            return Err(err(
                ln,
                "expected Frame#, Time and the markers' coordinates separated by tabs".into(),
            ));
        }
        let frame = fields[0]
            .parse::<i64>()
            .map_err(|_| err(ln, format!("Frame# is `{}`, not a whole number", fields[0])))?;
        fields[1]
            .parse::<f64>()
            .map_err(|_| err(ln, format!("Time is `{}`, not a number", fields[1])))?;
        let coords = &fields[2..];
        // Trailing empty fields are allowed (the last markers unseen); more numbers are not.
        let used = coords
            .iter()
            .rposition(|f| !f.is_empty())
            .map_or(0, |i| i + 1);
        if used > 3 * n_markers {
            return Err(err(
                ln,
                format!(
                    "{used} coordinate fields for {n_markers} markers (at most {})",
                    3 * n_markers
                ),
            ));
        }
        let mut row = Vec::with_capacity(n_markers);
        for (m, name) in names.iter().enumerate() {
            let xyz: Vec<&str> = (0..3)
                .map(|c| coords.get(3 * m + c).copied().unwrap_or(""))
                .collect();
            let blank = |f: &str| f.is_empty() || f.eq_ignore_ascii_case("nan");
            if xyz.iter().all(|f| blank(f)) {
                row.push(None);
                continue;
            }
            if xyz.iter().any(|f| blank(f)) {
                return Err(err(
                    ln,
                    format!(
                        "marker `{name}` (fields {}-{}) has only some of its x, y, z: {:?}",
                        3 + 3 * m,
                        5 + 3 * m,
                        xyz
                    ),
                ));
            }
            let mut p = Vector3::zeros();
            for (c, (tok, axis)) in xyz.iter().zip(["x", "y", "z"]).enumerate() {
                let v = tok.parse::<f64>().ok().filter(|v| v.is_finite());
                p[c] = v.ok_or_else(|| {
                    err(
                        ln,
                        format!("marker `{name}` {axis}: `{tok}` is not a finite number"),
                    )
                })?;
                if p[c] != 0.0 {
                    quanta.push(quantum(tok));
                }
            }
            row.push((p != Vector3::zeros()).then_some(p * scale));
        }
        positions.push(row);
        frame_numbers.push(frame);
    }
    if positions.len() != n_frames {
        return Err(err(
            3,
            format!(
                "NumFrames is {n_frames}, but {} data rows follow",
                positions.len()
            ),
        ));
    }
    quanta.sort_by(f64::total_cmp);
    let resolution_mm = quanta.get(quanta.len() / 2).copied().unwrap_or(0.0) * scale;
    Ok(MarkerData {
        labels: names,
        positions,
        frame_numbers,
        rate_hz,
        resolution_mm,
    })
}

/// The value of one unit in the last written digit of a decimal number (`12.345` → 0.001,
/// `1.5e+02` → 10).
fn quantum(token: &str) -> f64 {
    let (mantissa, exp) = match token.find(['e', 'E']) {
        Some(i) => (&token[..i], token[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (token, 0),
    };
    let decimals = mantissa.find('.').map_or(0, |i| mantissa.len() - i - 1) as i32;
    10f64.powi(exp - decimals)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "PathFileType\t4\t(X/Y/Z)\tt.trc\n\
DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";

    fn file(units: &str, frames: usize, rows: &str) -> String {
        format!(
            "{HEADER}100\t100\t{frames}\t3\t{units}\t100\t1\t{frames}\n\
Frame#\tTime\tA\t\t\tB\t\t\tC\t\t\n\
\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n\
\n{rows}"
        )
    }

    fn parse(text: &str) -> Result<MarkerData> {
        parse_trc(text, Path::new("t.trc"))
    }

    #[test]
    fn reads_markers_gaps_and_units() {
        let rows = "1\t0.00\t1.000\t2.000\t3.000\t4.5\t5.5\t6.5\t7\t8\t9\n\
2\t0.01\t\t\t\t0\t0\t0\tNaN\tNaN\tNaN\n\
3\t0.02\t1.25\t2.25\t3.25\n";
        let d = parse(&file("m", 3, rows)).expect("parse");
        assert_eq!(d.labels, ["A", "B", "C"]);
        assert_eq!(d.frame_numbers, [1, 2, 3]);
        assert_eq!(d.rate_hz, 100.0);
        assert_eq!(
            d.positions[0][1],
            Some(Vector3::new(4500.0, 5500.0, 6500.0))
        );
        assert_eq!(d.positions[1], [None, None, None]);
        assert_eq!(
            d.positions[2][0],
            Some(Vector3::new(1250.0, 2250.0, 3250.0))
        );
        assert_eq!(d.positions[2][1..], [None, None]);
        // The median last digit: 0.001 m of "1.000", "0.1" of "4.5", ... in mm.
        assert!(d.resolution_mm > 0.0 && d.resolution_mm <= 1000.0);
        let mm = parse(&file("mm", 3, rows)).expect("parse");
        assert_eq!(mm.positions[0][0], Some(Vector3::new(1.0, 2.0, 3.0)));
    }

    #[test]
    fn quantum_of_decimal_text() {
        assert_eq!(quantum("12.345"), 1e-3);
        assert_eq!(quantum("-7"), 1.0);
        assert!((quantum("1.5e+02") - 10.0).abs() < 1e-12);
        assert!((quantum("1.23456789e-01") - 1e-9).abs() < 1e-20);
    }

    fn refused(text: &str) -> String {
        parse(text).expect_err("must be refused").to_string()
    }

    #[test]
    fn malformed_files_name_the_line() {
        let ok = "1\t0\t1\t2\t3\t4\t5\t6\t7\t8\t9\n";
        let m = refused(&file("inch", 1, ok));
        assert!(m.starts_with("t.trc:3:") && m.contains("inch"), "{m}");
        let m = refused(&file("mm", 2, ok));
        assert!(
            m.starts_with("t.trc:3:") && m.contains("NumFrames is 2"),
            "{m}"
        );
        let m = refused(&file("mm", 1, "1\t0\t1\t2\tx\t4\t5\t6\t7\t8\t9\n"));
        assert!(
            m.starts_with("t.trc:7:") && m.contains("marker `A` z: `x`"),
            "{m}"
        );
        let m = refused(&file("mm", 1, "1\t0\t1\t\t3\t4\t5\t6\t7\t8\t9\n"));
        assert!(m.starts_with("t.trc:7:") && m.contains("only some"), "{m}");
        let m = refused(&file("mm", 1, "1\t0\t1\t2\t3\t4\t5\t6\t7\t8\t9\t10\n"));
        assert!(
            m.starts_with("t.trc:7:") && m.contains("10 coordinate fields"),
            "{m}"
        );
        let m = refused(&file("mm", 1, "one\t0\t1\t2\t3\n"));
        assert!(m.starts_with("t.trc:7:") && m.contains("Frame#"), "{m}");
        let m = refused(&file("mm", 1, ok).replace("\tC\t\t\n", "\n"));
        assert!(
            m.starts_with("t.trc:4:") && m.contains("2 marker names"),
            "{m}"
        );
        let m = refused("PathFileType\t4\n");
        assert!(m.starts_with("t.trc:1:"), "{m}");
        let m = refused(&file("mm", 1, ok).replacen("PathFileType", "Path", 1));
        assert!(m.starts_with("t.trc:1:"), "{m}");
        let m = refused(&file("mm", 1, ok).replacen("NumMarkers", "Markers", 1));
        assert!(m.starts_with("t.trc:2:") && m.contains("NumMarkers"), "{m}");
    }
}
