//! `handsynth markers`: a printable sheet of the nail markers this project detects, at exact
//! physical size, as PDF or SVG.
//!
//! The marker is a black square inside a white square (thesis §3.3, `vision::marker`); the
//! size every command takes (`--marker-size`) is the side of the black square, and the white
//! border must be wide enough for the detector's outside contrast samples, which lie
//! [`OUTSIDE_SCALE`]` - 1` half-sides (6 % of the side) beyond the black square's edge.
//!
//! The sheet is laid out once in millimetres ([`Sheet`]) and written by two small back ends:
//! PDF through `pdf-writer` (one page, Helvetica, one of the 14 standard fonts every PDF reader
//! has, so nothing is embedded) and SVG as text written here (a handful of `rect`, `line` and
//! `text` elements with the user unit set to 1 mm; an SVG library would add a dependency for
//! no gain).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::ValueEnum;
use handsynth_vision::marker::OUTSIDE_SCALE;
use pdf_writer::{Content, Finish, Name, Pdf, Rect, Ref, Str, TextStr};

/// Paper sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Page {
    /// ISO A4, 210 x 297 mm.
    A4,
    /// US Letter, 8.5 x 11 in (215.9 x 279.4 mm).
    Letter,
}

impl Page {
    /// Width and height, mm.
    pub fn size_mm(self) -> (f64, f64) {
        match self {
            Page::A4 => (210.0, 297.0),
            Page::Letter => (215.9, 279.4),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Page::A4 => "A4",
            Page::Letter => "Letter",
        }
    }
}

/// Print a sheet of square nail markers at exact size, with a scale bar.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Writes a printable sheet of the square nail markers that `handsynth detect` and \
`handsynth track` find: a black square of side SIZE inside a white border of width BORDER, \
COUNT of them (one per finger by default), with crop marks at the corners of each white square, \
a 50 mm scale bar and the sizes written on the sheet.\n\n\
SIZE is what to pass to --marker-size: the side of the black square. Sizes take a unit (mm, cm \
or in; a bare number is mm): 8mm, 0.8cm, 8. The border must be at least 12 % of SIZE (the \
detector compares the black square with the white just outside it, 6 % of the side beyond its \
edge).\n\n\
The format follows the output's extension: .pdf (one page, vector, standard Helvetica font; \
it asks the reader not to scale it when printing) or .svg (the page size in mm, user unit 1 mm). \
Print at 100 % (\"actual size\", not \"fit to page\") and check the scale bar with a ruler.",
    after_help = "EXAMPLES:\n    \
handsynth markers --size 8mm -o sheet.pdf\n    \
handsynth markers --size 0.9cm --border 2mm --count 10 -o sheet.svg\n    \
handsynth markers --size 9 --page letter -o sheet.pdf"
)]
pub struct Args {
    /// Side of the black square (the --marker-size of track/detect): 8mm, 0.8cm, 0.3in, 8.
    #[arg(long, value_name = "SIZE", value_parser = parse_length_mm)]
    pub size: f64,
    /// Width of the white border around the black square.
    #[arg(long, value_name = "BORDER", default_value = "1.5mm", value_parser = parse_length_mm)]
    pub border: f64,
    /// Number of markers on the sheet.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub count: usize,
    /// Paper size.
    #[arg(long, value_enum, default_value_t = Page::A4)]
    pub page: Page,
    /// Output file: .pdf or .svg.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
}

/// Parses a length with an optional unit (`mm`, `cm`, `in`; none = mm) into mm.
pub fn parse_length_mm(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let lower = t.to_ascii_lowercase();
    let (number, scale) = [("mm", 1.0), ("cm", 10.0), ("in", 25.4)]
        .iter()
        .find_map(|(unit, scale)| lower.strip_suffix(unit).map(|n| (n.trim_end(), *scale)))
        .unwrap_or((lower.as_str(), 1.0));
    let v: f64 = number.parse().map_err(|_| {
        format!("`{text}` is not a length: give a number with an optional unit mm, cm or in (8mm, 0.8cm, 8)")
    })?;
    let mm = v * scale;
    if !(mm.is_finite() && mm > 0.0) {
        return Err(format!("`{text}`: the length must be positive and finite"));
    }
    Ok(mm)
}

/// Page margin, mm (inside most printers' printable area).
const MARGIN_MM: f64 = 15.0;
/// Space between neighbouring markers' white squares, mm (room for both crop marks).
const GAP_MM: f64 = 8.0;
/// Crop marks: from this far outside the white square's corner ...
const CROP_FROM_MM: f64 = 0.75;
/// ... to this far, mm.
const CROP_TO_MM: f64 = 3.0;
/// Crop mark line width, mm.
const CROP_WIDTH_MM: f64 = 0.15;
/// Length of the scale bar, mm.
pub const SCALE_BAR_MM: f64 = 50.0;
/// Helvetica's advance width of every digit, in em (the font's metrics: 556/1000).
const HELVETICA_DIGIT_EM: f64 = 0.556;
/// One typographic point, mm.
const PT_MM: f64 = 25.4 / 72.0;

/// One drawing element, in mm from the page's top-left corner (y down).
#[derive(Clone, Debug, PartialEq)]
enum Item {
    /// A filled rectangle, `gray` 0 = black, 1 = white.
    Rect {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        gray: f64,
    },
    /// A black line of width `width`.
    Line {
        a: (f64, f64),
        b: (f64, f64),
        width: f64,
    },
    /// Black text of `size_pt` with its baseline starting at `(x, y)` (ASCII only).
    Text {
        x: f64,
        y: f64,
        size_pt: f64,
        text: String,
    },
}

/// A laid-out sheet.
#[derive(Clone, Debug, PartialEq)]
struct Sheet {
    width: f64,
    height: f64,
    items: Vec<Item>,
    /// Each marker's black square: top-left corner, mm.
    squares: Vec<(f64, f64)>,
}

/// A length in mm for people: at most 3 decimals, no trailing zeros.
fn mm_text(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Lays out `count` markers of black side `size` and white `border` (mm) on `page`.
fn layout(size: f64, border: f64, count: usize, page: Page) -> anyhow::Result<Sheet> {
    let min_border = (OUTSIDE_SCALE - 1.0) * size;
    if border < min_border - 1e-12 {
        bail!(
            "--border {} mm is too narrow for a {} mm marker: the detector compares the black \
square with the white {} % of its side beyond the edge, so the border must be at least {} % of \
the side ({} mm)",
            mm_text(border),
            mm_text(size),
            mm_text(50.0 * (OUTSIDE_SCALE - 1.0)),
            mm_text(100.0 * (OUTSIDE_SCALE - 1.0)),
            mm_text(min_border)
        );
    }
    if count == 0 {
        bail!("--count must be at least 1");
    }
    let (width, height) = page.size_mm();
    let outer = size + 2.0 * border;
    let pitch = outer + GAP_MM;
    let usable_w = width - 2.0 * MARGIN_MM;
    let mut items = Vec::new();
    let text = |items: &mut Vec<Item>, y: f64, size_pt: f64, t: String| {
        items.push(Item::Text {
            x: MARGIN_MM,
            y,
            size_pt,
            text: t,
        })
    };
    // Header. No text above 12 pt: a full stop or the dot of an i at 14 pt is a small dark
    // square of ~12 px at 600 dpi, which the detector (smallest side 12 px) could take for a
    // marker on a scan of the sheet.
    let mut y = MARGIN_MM + 12.0 * PT_MM;
    text(
        &mut items,
        y,
        12.0,
        format!("handsynth nail markers {} mm", mm_text(size)),
    );
    y += 7.0;
    for line in [
        format!(
            "Black square {} mm: pass --marker-size {} to handsynth track and detect.",
            mm_text(size),
            mm_text(size)
        ),
        format!(
            "White border {} mm (white square {} mm): cut along its edges, marked at the corners.",
            mm_text(border),
            mm_text(outer)
        ),
        "Print at 100 % (actual size, not 'fit to page'); the scale bar must measure 50 mm."
            .to_string(),
        "Glue one marker on each fingernail.".to_string(),
    ] {
        text(&mut items, y, 9.0, line);
        y += 5.0;
    }
    // Scale bar: a 0.3 mm bar with a tick every mm (longer at 5 and 10), labelled every 10 mm.
    let bar_top = y + 6.0;
    let label_size_pt = 8.0;
    for k in 0..=(SCALE_BAR_MM as usize) {
        let x = MARGIN_MM + k as f64;
        let len = if k % 10 == 0 {
            3.0
        } else if k % 5 == 0 {
            2.0
        } else {
            1.2
        };
        items.push(Item::Line {
            a: (x, bar_top + 0.3),
            b: (x, bar_top + 0.3 + len),
            width: 0.12,
        });
        if k % 10 == 0 {
            let label = k.to_string();
            let w = label.len() as f64 * HELVETICA_DIGIT_EM * label_size_pt * PT_MM;
            items.push(Item::Text {
                x: x - w / 2.0,
                y: bar_top - 1.0,
                size_pt: label_size_pt,
                text: label,
            });
        }
    }
    items.push(Item::Rect {
        x: MARGIN_MM - 0.06,
        y: bar_top,
        w: SCALE_BAR_MM + 0.12,
        h: 0.3,
        gray: 0.0,
    });
    items.push(Item::Text {
        x: MARGIN_MM + SCALE_BAR_MM + 3.0,
        y: bar_top + 3.0,
        size_pt: 9.0,
        text: format!("{} mm", mm_text(SCALE_BAR_MM)),
    });
    // The markers, in rows.
    let top = bar_top + 3.3 + 10.0;
    let cols = ((usable_w + GAP_MM) / pitch).floor() as usize;
    let rows = ((height - MARGIN_MM - top + GAP_MM) / pitch).floor() as usize;
    if cols == 0 || rows == 0 {
        bail!(
            "a {} mm marker with a {} mm border ({} mm white square) does not fit on one {} page",
            mm_text(size),
            mm_text(border),
            mm_text(outer),
            page.name()
        );
    }
    if count > cols * rows {
        bail!(
            "--count {count}: at most {} markers of {} mm with a {} mm border fit on one {} page \
({cols} x {rows})",
            cols * rows,
            mm_text(size),
            mm_text(border),
            page.name()
        );
    }
    let mut squares = Vec::with_capacity(count);
    for i in 0..count {
        let (r, c) = (i / cols, i % cols);
        let (ox, oy) = (MARGIN_MM + c as f64 * pitch, top + r as f64 * pitch);
        // The page is white: the white square needs no drawing, only its corners marked.
        for (cx, cy, dx, dy) in [
            (ox, oy, -1.0, -1.0),
            (ox + outer, oy, 1.0, -1.0),
            (ox, oy + outer, -1.0, 1.0),
            (ox + outer, oy + outer, 1.0, 1.0),
        ] {
            items.push(Item::Line {
                a: (cx + dx * CROP_FROM_MM, cy),
                b: (cx + dx * CROP_TO_MM, cy),
                width: CROP_WIDTH_MM,
            });
            items.push(Item::Line {
                a: (cx, cy + dy * CROP_FROM_MM),
                b: (cx, cy + dy * CROP_TO_MM),
                width: CROP_WIDTH_MM,
            });
        }
        let (sx, sy) = (ox + border, oy + border);
        items.push(Item::Rect {
            x: sx,
            y: sy,
            w: size,
            h: size,
            gray: 0.0,
        });
        squares.push((sx, sy));
    }
    Ok(Sheet {
        width,
        height,
        items,
        squares,
    })
}

/// Millimetres to PDF points.
fn pt(mm: f64) -> f32 {
    (mm / PT_MM) as f32
}

/// The sheet as a one-page PDF.
fn to_pdf(sheet: &Sheet, title: &str) -> Vec<u8> {
    let (catalog, pages, page_id, font_id, content_id, info_id) = (
        Ref::new(1),
        Ref::new(2),
        Ref::new(3),
        Ref::new(4),
        Ref::new(5),
        Ref::new(6),
    );
    let font = Name(b"F1");
    let mut pdf = Pdf::new();
    {
        let mut cat = pdf.catalog(catalog);
        cat.pages(pages);
        // Ask the reader's print dialog not to scale the page (PDF 1.6 viewer preference).
        cat.viewer_preferences()
            .pair(Name(b"PrintScaling"), Name(b"None"));
    }
    pdf.pages(pages).kids([page_id]).count(1);
    {
        let mut page = pdf.page(page_id);
        page.media_box(Rect::new(0.0, 0.0, pt(sheet.width), pt(sheet.height)));
        page.parent(pages);
        page.contents(content_id);
        page.resources().fonts().pair(font, font_id);
        page.finish();
    }
    pdf.type1_font(font_id).base_font(Name(b"Helvetica"));
    pdf.document_info(info_id)
        .title(TextStr(title))
        .creator(TextStr("handsynth markers"));
    let h = sheet.height;
    let mut c = Content::new();
    for item in &sheet.items {
        match item {
            Item::Rect {
                x,
                y,
                w,
                h: rh,
                gray,
            } => {
                c.set_fill_gray(*gray as f32);
                c.rect(pt(*x), pt(h - y - rh), pt(*w), pt(*rh));
                c.fill_nonzero();
            }
            Item::Line { a, b, width } => {
                c.set_stroke_gray(0.0);
                c.set_line_width(pt(*width));
                c.move_to(pt(a.0), pt(h - a.1));
                c.line_to(pt(b.0), pt(h - b.1));
                c.stroke();
            }
            Item::Text {
                x,
                y,
                size_pt,
                text,
            } => {
                c.set_fill_gray(0.0);
                c.begin_text();
                c.set_font(font, *size_pt as f32);
                c.next_line(pt(*x), pt(h - y));
                c.show(Str(text.as_bytes()));
                c.end_text();
            }
        }
    }
    pdf.stream(content_id, &c.finish());
    pdf.finish()
}

/// Escapes text for XML.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The sheet as SVG (user unit 1 mm, the page size in mm).
fn to_svg(sheet: &Sheet, title: &str) -> String {
    let mut s = String::new();
    let (w, h) = (mm_text(sheet.width), mm_text(sheet.height));
    // Writing to a String cannot fail.
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
width=\"{w}mm\" height=\"{h}mm\" viewBox=\"0 0 {w} {h}\">\n<title>{}</title>\n\
<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>",
        xml_escape(title)
    );
    let gray = |g: f64| {
        let v = (g.clamp(0.0, 1.0) * 255.0).round() as u8;
        format!("#{v:02x}{v:02x}{v:02x}")
    };
    for item in &sheet.items {
        let _ = match item {
            Item::Rect {
                x,
                y,
                w,
                h: rh,
                gray: g,
            } => writeln!(
                s,
                "<rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{rh}\" fill=\"{}\"/>",
                gray(*g)
            ),
            Item::Line { a, b, width } => writeln!(
                s,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#000000\" stroke-width=\"{width}\"/>",
                a.0, a.1, b.0, b.1
            ),
            Item::Text {
                x,
                y,
                size_pt,
                text,
            } => writeln!(
                s,
                "<text x=\"{x}\" y=\"{y}\" font-family=\"Helvetica, Arial, sans-serif\" \
font-size=\"{}\" fill=\"#000000\">{}</text>",
                size_pt * PT_MM,
                xml_escape(text)
            ),
        };
    }
    s.push_str("</svg>\n");
    s
}

/// The output format named by `path`'s extension.
fn format_of(path: &Path) -> anyhow::Result<&'static str> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("pdf") => Ok("pdf"),
        Some("svg") => Ok("svg"),
        _ => bail!(
            "-o {}: the name must end in .pdf or .svg (the format follows the extension)",
            path.display()
        ),
    }
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    let format = format_of(&a.output)?;
    let sheet = layout(a.size, a.border, a.count, a.page)?;
    let title = format!(
        "handsynth nail markers, {} mm black square, {} mm border",
        mm_text(a.size),
        mm_text(a.border)
    );
    let bytes = match format {
        "pdf" => to_pdf(&sheet, &title),
        _ => to_svg(&sheet, &title).into_bytes(),
    };
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create folder {}", dir.display()))?;
    }
    std::fs::write(&a.output, bytes)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    eprintln!(
        "{} marker(s) of {} mm (border {} mm) on {} -> {}; use --marker-size {}",
        sheet.squares.len(),
        mm_text(a.size),
        mm_text(a.border),
        a.page.name(),
        a.output.display(),
        mm_text(a.size)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_take_units_and_refuse_nonsense() {
        assert_eq!(parse_length_mm("8mm"), Ok(8.0));
        assert_eq!(parse_length_mm("8"), Ok(8.0));
        assert_eq!(parse_length_mm(" 8 MM "), Ok(8.0));
        assert!((parse_length_mm("0.8cm").expect("cm") - 8.0).abs() < 1e-12);
        assert!((parse_length_mm("0.5in").expect("in") - 12.7).abs() < 1e-12);
        for bad in ["", "mm", "8px", "eight", "-1mm", "0", "inf", "nan"] {
            let e = parse_length_mm(bad).expect_err(bad);
            assert!(e.contains(&format!("`{bad}`")), "{e}");
        }
    }

    #[test]
    fn layout_places_exact_squares_and_refuses_what_cannot_work() {
        let s = layout(8.0, 1.5, 5, Page::A4).expect("layout");
        assert_eq!(s.squares.len(), 5);
        let blacks: Vec<_> = s
            .items
            .iter()
            .filter_map(|i| match i {
                Item::Rect { w, h, gray, .. } if *gray == 0.0 && (w - h).abs() < 1e-12 => Some(*w),
                _ => None,
            })
            .collect();
        assert_eq!(blacks, vec![8.0; 5]);
        // Every square lies inside the margins with its border.
        for &(x, y) in &s.squares {
            assert!(x - 1.5 >= MARGIN_MM && x + 9.5 <= 210.0 - MARGIN_MM, "{x}");
            assert!(y + 9.5 <= 297.0 - MARGIN_MM, "{y}");
        }
        let e = layout(8.0, 0.5, 5, Page::A4).expect_err("narrow border");
        assert!(e.to_string().contains("at least 12 %"), "{e}");
        let e = layout(8.0, 1.5, 0, Page::A4).expect_err("no markers");
        assert!(e.to_string().contains("--count"), "{e}");
        let e = layout(8.0, 1.5, 10_000, Page::Letter).expect_err("too many");
        assert!(e.to_string().contains("fit on one Letter page"), "{e}");
        let e = layout(300.0, 40.0, 1, Page::A4).expect_err("too large");
        assert!(e.to_string().contains("does not fit"), "{e}");
    }

    #[test]
    fn format_follows_the_extension() {
        assert_eq!(format_of(Path::new("a/sheet.PDF")).expect("pdf"), "pdf");
        assert_eq!(format_of(Path::new("sheet.svg")).expect("svg"), "svg");
        let e = format_of(Path::new("sheet.png")).expect_err("png");
        assert!(e.to_string().contains(".pdf or .svg"), "{e}");
    }

    #[test]
    fn svg_and_pdf_carry_the_page_size_and_the_squares() {
        let s = layout(8.0, 1.5, 2, Page::Letter).expect("layout");
        let svg = to_svg(&s, "t <&>");
        assert!(svg.contains("width=\"215.9mm\" height=\"279.4mm\" viewBox=\"0 0 215.9 279.4\""));
        assert_eq!(
            svg.matches("width=\"8\" height=\"8\" fill=\"#000000\"")
                .count(),
            2
        );
        assert!(svg.contains("t &lt;&amp;&gt;"));
        let pdf = to_pdf(&s, "t");
        let text = String::from_utf8_lossy(&pdf);
        assert!(text.starts_with("%PDF-"));
        assert!(
            text.contains("/MediaBox [0 0 612 792]"),
            "letter is 612 x 792 pt"
        );
        assert!(text.contains("/PrintScaling /None"));
        assert!(text.contains("/BaseFont /Helvetica"));
    }
}
