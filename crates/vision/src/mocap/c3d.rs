//! C3D files through the `c3dio` crate (pure Rust, reads the float and integer point formats
//! of all three processor types).
//!
//! A point counts as not seen when its residual word is negative (the C3D convention for an
//! invalid point), when a coordinate is not finite, or when all three coordinates are exactly
//! 0 (how several systems mark gaps).

use std::path::Path;

use c3dio::{C3d, DataFormat};
use nalgebra::Vector3;

use super::{unit_scale, MarkerData};
use crate::{Error, Result};

/// The largest C3D file read (bytes): ten minutes of 200 markers at 1 kHz in float format
/// is 1.9 GB; this is the point where a hand recording is surely something else.
pub const MAX_C3D_BYTES: u64 = 2 << 30;

/// Reads the 3D points of a C3D file, converted to mm from its `POINT:UNITS` (`mm`, `cm` or
/// `m`).
pub fn read_c3d(path: &Path) -> Result<MarkerData> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let size = std::fs::metadata(path).map_err(io)?.len();
    if size > MAX_C3D_BYTES {
        return Err(Error::Mocap {
            path: path.to_path_buf(),
            line: 0,
            message: format!(
                "{size} bytes, more than the {MAX_C3D_BYTES}-byte limit for a C3D file"
            ),
        });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    parse_c3d(&bytes, path)
}

/// Parses the bytes of a C3D file; `path` names the source in errors.
#[allow(clippy::result_large_err)] // the crate's one error type, returned once per file
pub fn parse_c3d(bytes: &[u8], path: &Path) -> Result<MarkerData> {
    let err = |message: String| Error::Mocap {
        path: path.to_path_buf(),
        line: 0,
        message,
    };
    // c3dio indexes its buffers directly and can panic on a truncated or inconsistent file;
    // that is turned into an error here rather than taking the process down.
    let parsed = std::panic::catch_unwind(|| C3d::from_bytes(bytes))
        .map_err(|_| err("not a readable C3D file (the c3dio reader failed on it)".into()))?;
    let c3d = parsed.map_err(|e| err(format!("not a readable C3D file: {e:?}")))?;
    let points = &c3d.points;
    let units: String = points.units.iter().collect::<String>();
    let units = units.trim_matches(|c: char| c == '\0' || c.is_whitespace());
    let scale = unit_scale(units).ok_or_else(|| {
        err(format!(
            "POINT:UNITS is `{units}`; this reader knows mm, cm and m"
        ))
    })?;
    let (n_frames, n_markers) = (points.rows(), points.cols());
    let labels: Vec<String> = points
        .labels
        .iter()
        .take(n_markers)
        .map(|l| {
            l.trim_matches(|c: char| c == '\0' || c.is_whitespace())
                .to_string()
        })
        .collect();
    if labels.len() < n_markers {
        return Err(err(format!(
            "{n_markers} points per frame but POINT:LABELS names only {}",
            labels.len()
        )));
    }
    let mut positions = Vec::with_capacity(n_frames);
    let mut largest = 0.0f64;
    for f in 0..n_frames {
        let row: Vec<Option<Vector3<f64>>> = (0..n_markers)
            .map(|m| {
                let p = points.points[f][m];
                let v = Vector3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64);
                let seen =
                    p.residual >= 0.0 && v.iter().all(|x| x.is_finite()) && v != Vector3::zeros();
                seen.then(|| {
                    largest = largest.max(v.amax());
                    v * scale
                })
            })
            .collect();
        positions.push(row);
    }
    // The quantum of the stored numbers: the scale factor of integer data, the f32 spacing at
    // the largest coordinate of float data.
    let resolution_mm = match points.format {
        DataFormat::Integer => points.scale_factor as f64 * scale,
        DataFormat::Float => largest * f32::EPSILON as f64 * scale,
    };
    let rate_hz = points.frame_rate as f64;
    Ok(MarkerData {
        labels,
        positions,
        frame_numbers: (0..n_frames)
            .map(|f| points.first_frame as i64 + f as i64)
            .collect(),
        rate_hz,
        resolution_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let p = Path::new("x.c3d");
        for bytes in [
            &b""[..],
            &[0u8; 100][..],
            &[0x02, 0x50, 0, 0][..],
            &vec![7u8; 5000][..],
        ] {
            let e = parse_c3d(bytes, p).expect_err("garbage");
            assert!(
                e.to_string().starts_with("x.c3d: not a readable C3D file"),
                "{e}"
            );
        }
    }
}
