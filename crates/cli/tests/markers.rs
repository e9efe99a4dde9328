//! `handsynth markers`: the printed sheet round trip. The sheet is rasterised at 600 dpi by an
//! independent renderer (poppler's `pdftoppm` for the PDF, librsvg's `rsvg-convert` for the
//! SVG) and run through `handsynth detect`; the black squares' measured sides, converted back
//! to mm (px / 600 * 25.4), must equal the size asked for within 0.5 %. The renderers are
//! required: a missing one fails the test (`.ci/run` installs poppler-utils and librsvg2-bin).

use std::path::Path;
use std::process::{Command, Output};

const DPI: f64 = 600.0;

fn hs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("the handsynth binary runs")
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
}

/// Runs an external tool that the test needs; a missing tool fails with how to install it.
fn tool(program: &str, package: &str, args: &[&str]) {
    let o = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!("{program} is needed to rasterise the sheet ({e}): apt-get install {package}")
        });
    ok(&o, program);
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The side lengths in mm of every marker `handsynth detect` finds in `image`, a raster at
/// [`DPI`]. The calibration is any pinhole of the image's size: only the corners in pixels are
/// used.
fn detected_sides_mm(image: &Path, marker_mm: f64, dir: &Path) -> Vec<[f64; 4]> {
    let (w, h) = image::image_dimensions(image).expect("raster readable");
    let cam = dir.join("camera.json");
    std::fs::write(
        &cam,
        format!(
            "{{\"image_width\": {w}, \"image_height\": {h}, \"camera_matrix\": [[5000, 0, {}], \
[0, 5000, {}], [0, 0, 1]], \"distortion_coefficients\": []}}",
            (w as f64 - 1.0) / 2.0,
            (h as f64 - 1.0) / 2.0
        ),
    )
    .expect("write calibration");
    let size = marker_mm.to_string();
    let o = hs(&[
        "detect",
        s(image),
        "--camera",
        s(&cam),
        "--marker-size",
        &size,
        "--json",
    ]);
    ok(&o, "detect");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("detect JSON");
    v["markers"]
        .as_array()
        .expect("markers")
        .iter()
        .map(|m| {
            let c: Vec<[f64; 2]> = m["corners_px"]
                .as_array()
                .expect("corners")
                .iter()
                .map(|p| [p[0].as_f64().expect("u"), p[1].as_f64().expect("v")])
                .collect();
            std::array::from_fn(|k| {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                ((a[0] - b[0]).hypot(a[1] - b[1])) / DPI * 25.4
            })
        })
        .collect()
}

/// Checks that exactly `count` markers are found and every side is `mm` within 0.5 %;
/// returns the largest relative error. The detector also takes a few strokes of the sheet's
/// text (the stem of an `l`, the dot of an `i`: small dark bars on white) for squares; those
/// are told apart by size: each must be smaller than the 12 pt text's glyphs (3.5 mm), so a
/// crop mark, the scale bar or a marker of the wrong size would still fail here.
fn check_sides(sides: &[[f64; 4]], count: usize, mm: f64, what: &str) -> f64 {
    let (markers, glyphs): (Vec<[f64; 4]>, Vec<[f64; 4]>) =
        sides.iter().partition(|q| q.iter().all(|&x| x > 0.5 * mm));
    assert_eq!(
        markers.len(),
        count,
        "{what}: {} markers detected, {count} printed: {sides:?}",
        markers.len()
    );
    for g in &glyphs {
        assert!(
            g.iter().all(|&x| x < 3.5),
            "{what}: a detection that is neither a marker nor a text glyph: {g:?}"
        );
    }
    let worst = markers
        .iter()
        .flatten()
        .map(|&x| (x - mm).abs() / mm)
        .fold(0.0, f64::max);
    assert!(
        worst <= 0.005,
        "{what}: a side is off by {:.3} % (> 0.5 %): {markers:?}",
        100.0 * worst
    );
    worst
}

#[test]
fn pdf_sheet_printed_at_600_dpi_measures_8_mm() {
    let dir = tempfile::tempdir().expect("tmp");
    let pdf = dir.path().join("sheet.pdf");
    ok(&hs(&["markers", "--size", "8mm", "-o", s(&pdf)]), "markers");
    let bytes = std::fs::read(&pdf).expect("pdf written");
    assert!(bytes.starts_with(b"%PDF-"));
    let stem = dir.path().join("page");
    tool(
        "pdftoppm",
        "poppler-utils",
        &["-r", "600", "-gray", "-singlefile", s(&pdf), s(&stem)],
    );
    let raster = dir.path().join("page.pgm");
    // A4 at 600 dpi.
    assert_eq!(
        image::image_dimensions(&raster).expect("raster"),
        (4961, 7016)
    );
    let sides = detected_sides_mm(&raster, 8.0, dir.path());
    let worst = check_sides(&sides, 5, 8.0, "PDF at 600 dpi");
    eprintln!("PDF: 5 markers, worst side error {:.3} %", 100.0 * worst);
}

#[test]
fn svg_sheet_printed_at_600_dpi_measures_its_size() {
    let dir = tempfile::tempdir().expect("tmp");
    let svg = dir.path().join("sheet.svg");
    ok(
        &hs(&[
            "markers",
            "--size",
            "0.9cm",
            "--border",
            "2",
            "--count",
            "12",
            "--page",
            "letter",
            "-o",
            s(&svg),
        ]),
        "markers",
    );
    let text = std::fs::read_to_string(&svg).expect("svg written");
    assert!(
        text.contains("width=\"215.9mm\" height=\"279.4mm\""),
        "{text}"
    );
    let png = dir.path().join("page.png");
    tool(
        "rsvg-convert",
        "librsvg2-bin",
        &[
            "-d",
            "600",
            "-p",
            "600",
            "-b",
            "white",
            "-f",
            "png",
            "-o",
            s(&png),
            s(&svg),
        ],
    );
    // Letter at 600 dpi: 8.5 x 11 in.
    assert_eq!(image::image_dimensions(&png).expect("raster"), (5100, 6600));
    let sides = detected_sides_mm(&png, 9.0, dir.path());
    let worst = check_sides(&sides, 12, 9.0, "SVG at 600 dpi");
    eprintln!("SVG: 12 markers, worst side error {:.3} %", 100.0 * worst);
}

#[test]
fn bad_sizes_and_names_are_refused_clearly() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("sheet.pdf");
    let cases: [(&[&str], &str); 5] = [
        (&["--size", "8px"], "`8px` is not a length"),
        (&["--size=-8mm"], "must be positive"),
        (&["--size", "8mm", "--border", "0.5mm"], "at least 12 %"),
        (
            &["--size", "8mm", "--count", "0"],
            "--count must be at least 1",
        ),
        (&["--size", "8mm", "--count", "1000"], "fit on one A4 page"),
    ];
    for (args, expect) in cases {
        let mut all = vec!["markers"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["-o", s(&out)]);
        let o = hs(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} accepted");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    let o = hs(&["markers", "--size", "8", "-o", s(&dir.path().join("a.png"))]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains(".pdf or .svg"));
    assert!(!out.exists(), "a refused sheet writes nothing");
}
