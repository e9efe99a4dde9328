//! The report's plots (plotters).

use super::*;

/// The three hands in two orthographic views of the camera frame: as the camera sees them
/// (x right, y down) and from above (x right, depth z up), each with a legend. The views
/// frame the first two hands (nominal and truth); what the last (the fit) has outside them is
/// cut at the border, and the caption says how many of its points are.
pub(super) fn plot_hand(path: &Path, hands: &[HandDrawing]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1100, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (l, r) = root.split_horizontally(550);
    let framed: Vec<Vector3<f64>> = hands
        .iter()
        .take(hands.len().saturating_sub(1).max(1))
        .flat_map(|h| h.chains.iter().flatten().copied())
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .collect();
    if framed.is_empty() {
        bail!("no finite point to draw");
    }
    type Proj = fn(&Vector3<f64>) -> (f64, f64);
    let views: [(&DrawingArea<_, _>, &str, Proj, &str, &str); 2] = [
        (
            &l,
            "as the camera sees it (frame 1)",
            |p| (p.x, -p.y),
            "x, mm",
            "-y (up), mm",
        ),
        (&r, "from above", |p| (p.x, p.z), "x, mm", "z (depth), mm"),
    ];
    for (area, title, proj, xd, yd) in views {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &framed {
            let (x, y) = proj(p);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        // Equal scales on both axes, with a margin.
        let half = 0.5 * (x1 - x0).max(y1 - y0) + 25.0;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let outside = hands.last().map_or(0, |h| {
            h.chains
                .iter()
                .flatten()
                .filter(|p| {
                    let (x, y) = proj(p);
                    !((x - cx).abs() <= half && (y - cy).abs() <= half)
                })
                .count()
        });
        let title = if outside > 0 {
            format!("{title}; {outside} fitted points outside, cut")
        } else {
            title.to_string()
        };
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)?;
        chart.configure_mesh().x_desc(xd).y_desc(yd).draw()?;
        for h in hands {
            let c = RGBColor(h.rgb.0, h.rgb.1, h.rgb.2);
            let mut first = true;
            for chain in &h.chains {
                let s = chart
                    .draw_series(LineSeries::new(chain.iter().map(proj), c.stroke_width(2)))?;
                if first {
                    s.label(format!("{}: links to the nail (dot)", h.label))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                        });
                    first = false;
                }
                if let Some(n) = chain.last() {
                    chart.draw_series(std::iter::once(Circle::new(proj(n), 4, c.filled())))?;
                }
            }
            chart.draw_series(
                h.axes
                    .iter()
                    .map(|(a, b)| PathElement::new(vec![proj(a), proj(b)], c.stroke_width(1))),
            )?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                Vec::<(f64, f64)>::new(),
                BLACK.stroke_width(1),
            )))?
            .label("thin segments: rotation axes (20 mm)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

pub(super) fn plot_convergence(
    path: &Path,
    curve: &[(f64, f64)],
    marks: &[RunMark],
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (800, 400)).into_drawing_area();
    root.fill(&WHITE)?;
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .enumerate()
        .map(|(i, c)| (i as f64, c.1.log10().max(-30.0)))
        .collect();
    let n = pts.len().max(2) as f64;
    let lo = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption("LM convergence (all runs in order)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("iteration (all runs in order)")
        .y_desc("log10 cost")
        .draw()?;
    // The prior schedule's runs and each new attempt start with a jump of the cost (a weaker
    // prior, other start angles): marked so that the jumps do not read as divergence.
    let orange = RGBColor(230, 140, 0);
    let mut labelled = (false, false);
    for m in marks.iter().filter(|m| m.at > 0) {
        let x = m.at as f64;
        let new_attempt = marks
            .iter()
            .take_while(|o| o.at < m.at)
            .last()
            .is_some_and(|o| o.attempt != m.attempt);
        let style = if new_attempt {
            RED.stroke_width(2)
        } else {
            orange.stroke_width(2)
        };
        let s = chart.draw_series(std::iter::once(PathElement::new(
            vec![(x, lo), (x, hi)],
            style,
        )))?;
        if new_attempt && !labelled.1 {
            s.label("start of a new attempt (restart)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            labelled.1 = true;
        } else if !new_attempt && !labelled.0 {
            s.label("start of the next run of the prior schedule")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            labelled.0 = true;
        }
    }
    chart
        .draw_series(LineSeries::new(pts, &BLUE))?
        .label(format!(
            "cost of each LM iteration ({} runs in {} attempt(s))",
            marks.len(),
            marks.iter().map(|m| m.attempt).max().map_or(0, |a| a + 1)
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

pub(super) fn plot_axes(path: &Path, axes: &[AxisRow]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(350);
    let n = axes.len() as f64;
    for (area, title, unit, get) in [
        (
            &top,
            "direction error (dots) and predicted std dev (crosses), deg",
            "deg",
            Box::new(|r: &AxisRow| {
                (
                    r.direction.to_degrees(),
                    r.direction_std.map(f64::to_degrees),
                )
            }) as Box<dyn Fn(&AxisRow) -> (f64, Option<f64>)>,
        ),
        (
            &bottom,
            "position error near the joint (dots) and predicted std dev (crosses), mm",
            "mm",
            Box::new(|r: &AxisRow| (r.position, r.position_std)),
        ),
    ] {
        let vals: Vec<(f64, Option<f64>)> = axes.iter().map(&get).collect();
        let hi = vals
            .iter()
            .flat_map(|(e, s)| [*e, s.unwrap_or(0.0)])
            .fold(1.0_f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.5..n - 0.5, 0.0..hi)?;
        chart
            .configure_mesh()
            .x_desc("joint (wrist FE, AA, PS, then index, middle, third, fourth, thumb)")
            .y_desc(unit)
            .draw()?;
        chart
            .draw_series(LineSeries::new([(-0.5, 1.0), (n - 0.5, 1.0)], &RED))?
            .label(format!("target: 1 {unit}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .draw_series(
                vals.iter()
                    .enumerate()
                    .map(|(i, (e, _))| Circle::new((i as f64, *e), 4, BLUE.filled())),
            )?
            .label("error against the truth")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE.filled()));
        chart
            .draw_series(
                vals.iter()
                    .enumerate()
                    .filter_map(|(i, (_, s))| s.map(|s| Cross::new((i as f64, s), 5, BLACK))),
            )?
            .label("predicted standard deviation")
            .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

pub(super) fn plot_pose_errors(
    path: &Path,
    keep: &[usize],
    err: &[(f64, f64)],
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1000, 400)).into_drawing_area();
    root.fill(&WHITE)?;
    let (l, r) = root.split_horizontally(500);
    let xmax = keep.last().map_or(1.0, |&k| k as f64 + 1.0);
    for (area, title, idx) in [
        (&l, "tracked nail pose error, deg (mean of fingers)", 0usize),
        (&r, "tracked nail pose error, mm (mean of fingers)", 1usize),
    ] {
        let v: Vec<(f64, f64)> = keep
            .iter()
            .zip(err)
            .map(|(&k, e)| (k as f64, if idx == 0 { e.0 } else { e.1 }))
            .collect();
        let hi = v.iter().map(|p| p.1).fold(1e-3, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..xmax, 0.0..hi)?;
        chart.configure_mesh().x_desc("frame").draw()?;
        chart
            .draw_series(v.iter().map(|p| Circle::new(*p, 3, BLUE.filled())))?
            .label("a selected frame: mean over its tracked nails")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
