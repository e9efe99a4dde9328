//! `handsynth detect`: every square marker in one image, with corners, pose and errors.

use std::path::PathBuf;

use anyhow::Context;
use handsynth_vision::marker::detect_markers;
use handsynth_vision::sequence::load_gray;
use serde::Serialize;

use super::vision_common::{load_camera, parse_marker_size, MarkerArgs, Method, Overlay};

/// Find the square markers in one image and estimate their poses.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Finds every square marker (a black square on a white border, thesis §3.3) in \
one image and estimates its pose from its four corners. The corners are undistorted with the \
calibration before the pose is solved; the reprojection error is measured through the full \
camera model against the detected corners. A square with a pattern inside its black area (an \
ArUco or AprilTag border) is found by its outer corners.\n\n\
The marker frame is centred on the black square with z out of its face; corner 0 is the \
corner from which side 0-1 points most nearly to the image right, corners run clockwise on \
screen, and x points from corner 0 to corner 1. MM is the side of the black square.\n\n\
`ambiguity` is the ratio of the two planar pose minima's reprojection errors (best / other, \
in [0, 1]): near 1 the pose may be the mirror one; a sequence (`handsynth track`) resolves \
that with the previous frame.\n\n\
CALIB is an OpenCV calibration file as cv::FileStorage writes it (YAML or XML, with \
camera_matrix, distortion_coefficients, image_width, image_height) or the same keys in JSON.",
    after_help = "EXAMPLES:\n    \
handsynth detect frame0001.png --camera calib.yml --marker-size 9\n    \
handsynth detect frame0001.png --camera calib.xml --marker-size 9 --json > markers.json\n    \
handsynth detect frame0001.png --camera calib.json --marker-size 9 --draw overlay.png\n    \
handsynth detect frame0001.png --camera calib.yml --marker-size 9 --mode thesis --method rpp"
)]
pub struct Args {
    /// The image (PNG, JPEG, PGM, PPM; 8 or 16 bit; colour is converted to grey).
    pub image: PathBuf,
    /// Calibration file (OpenCV YAML/XML or JSON).
    #[arg(long, value_name = "CALIB")]
    pub camera: PathBuf,
    /// Side of the marker's black square, mm (0.1 to 1000).
    #[arg(long, value_name = "MM", value_parser = parse_marker_size)]
    pub marker_size: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write an overlay PNG (outline, corner 0, projected axes).
    #[arg(long, value_name = "OUT.png")]
    pub draw: Option<PathBuf>,
    /// Marker formation.
    #[command(flatten)]
    pub marker: MarkerArgs,
    /// P4P solver.
    #[arg(long, value_enum, default_value_t = Method::Ippe)]
    pub method: Method,
}

#[derive(Serialize)]
struct JsonMarker {
    corners_px: [[f64; 2]; 4],
    #[serde(rename = "R_camera_from_marker")]
    r_camera_from_marker: [[f64; 3]; 3],
    t_camera_from_marker_mm: [f64; 3],
    reprojection_px: f64,
    ambiguity: f64,
}

#[derive(Serialize)]
struct JsonOut {
    markers: Vec<JsonMarker>,
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    let camera = load_camera(&a.camera)?;
    let img =
        load_gray(&a.image).with_context(|| format!("cannot read image {}", a.image.display()))?;
    let opts = a.marker.detector()?;
    let found = detect_markers(&img, &camera, a.marker_size, &opts, a.method.into()).with_context(
        || {
            format!(
                "{} with calibration {}",
                a.image.display(),
                a.camera.display()
            )
        },
    )?;
    let markers: Vec<JsonMarker> = found
        .iter()
        .map(|m| {
            let r = m.pose.best.rotation;
            let t = m.pose.best.translation;
            JsonMarker {
                corners_px: m.quad.corners_px.map(|p| [p.x, p.y]),
                r_camera_from_marker: [
                    [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                    [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                    [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
                ],
                t_camera_from_marker_mm: [t.x, t.y, t.z],
                reprojection_px: m.pose.best.reprojection_px,
                ambiguity: m.pose.ambiguity(),
            }
        })
        .collect();
    if let Some(path) = &a.draw {
        let mut ov = Overlay::new(&img);
        for m in &found {
            ov.marker(
                &camera,
                &m.quad.corners_px,
                &m.pose.best.rotation,
                &m.pose.best.translation,
                a.marker_size,
            );
        }
        ov.save(path)?;
    }
    let text = if a.json {
        serde_json::to_string_pretty(&JsonOut { markers })? + "\n"
    } else {
        let mut s = format!("{} marker(s) in {}\n", markers.len(), a.image.display());
        for (i, m) in markers.iter().enumerate() {
            let c = m.corners_px;
            let t = m.t_camera_from_marker_mm;
            let n = [
                m.r_camera_from_marker[0][2],
                m.r_camera_from_marker[1][2],
                m.r_camera_from_marker[2][2],
            ];
            s += &format!(
                "#{i}: corners ({:.2}, {:.2}) ({:.2}, {:.2}) ({:.2}, {:.2}) ({:.2}, {:.2})\n    \
t = ({:.2}, {:.2}, {:.2}) mm, normal = ({:.3}, {:.3}, {:.3}), reprojection {:.3} px, ambiguity {:.3}\n",
                c[0][0], c[0][1], c[1][0], c[1][1], c[2][0], c[2][1], c[3][0], c[3][1],
                t[0], t[1], t[2], n[0], n[1], n[2], m.reprojection_px, m.ambiguity
            );
        }
        s
    };
    super::write_output(None, &text)
}
