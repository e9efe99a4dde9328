//! The self-contained HTML report.

use super::*;

pub(super) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// An `<img>` with the PNG inlined as a data URI, so that report.html opens on its own (copied
/// elsewhere, mailed); a plot that could not be drawn is named instead.
pub(super) fn img(dir: &Path, file: &str, alt: &str) -> String {
    use base64::Engine as _;
    match std::fs::read(dir.join(file)) {
        Ok(bytes) if bytes.starts_with(b"\x89PNG") => format!(
            "<img src=\"data:image/png;base64,{}\" alt=\"{}\" title=\"{}\">",
            base64::engine::general_purpose::STANDARD.encode(bytes),
            esc(alt),
            esc(file)
        ),
        _ => format!("<p><i>({} could not be drawn)</i></p>", esc(file)),
    }
}

pub(super) fn report_html(
    a: &Args,
    dir: &Path,
    o: &Outcome,
    times: (f64, f64, f64),
    condition: f64,
) -> String {
    let mut h = String::new();
    let md = o.max_direction().to_degrees();
    let mp = o.max_position();
    let ok = md <= 1.0 && mp <= 1.0;
    let _ = write!(
        h,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>handsynth demo</title>\
<style>body{{font-family:sans-serif;max-width:1050px;margin:auto}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #aaa;padding:2px 8px;text-align:right}}td:first-child{{text-align:left}}\
.bad{{background:#fcc}}</style></head><body>\n<h1>handsynth demo (seed {seed})</h1>\n\
<p>Synthetic subject, {w}×{hh} px camera (f = {f} px), {mm} mm markers, pixel noise σ = {noise}; \
{n0} frames rendered, {n1} with all five nails tracked, {n2} selected for the solve. \
Rendering {tr:.1} s, tracking {tt:.1} s, solve {ts:.1} s; total {tot:.1} s.</p>\n\
<p>Tracked nail poses against the truth (median over nails and frames): {pe0:.3} deg, {pe1:.3} mm. \
Fit RMS nail residual {r0:.3} mm / {r1:.4} rad; condition of the reduced system {cond:.2e}.</p>\n\
<p><b>Recovered axes: max direction error {md:.3} deg, max position error {mp:.3} mm \
(target 1 deg, 1 mm: {verdict}).</b> Errors are measured at each fitted axis's anchor point, \
near the joint, against the true axis in the camera frame at the task's first frame.</p>\n",
        seed = a.seed,
        w = a.width,
        hh = a.height,
        f = a.focal,
        mm = a.marker_mm,
        noise = a.noise,
        n0 = o.frames.0,
        n1 = o.frames.1,
        n2 = o.frames.2,
        tr = times.0,
        tt = times.1,
        ts = times.2,
        tot = o.seconds,
        pe0 = o.median_pose_error.0,
        pe1 = o.median_pose_error.1,
        r0 = o.rms.0,
        r1 = o.rms.1,
        cond = condition,
        verdict = if ok { "reached" } else { "NOT reached" },
    );
    let (nd, np) = o.nominal_max();
    let nd = nd.to_degrees();
    let worse = md > nd || mp > np;
    let _ = write!(
        h,
        "<h2>What accuracy to expect</h2>\n\
<p>This run: the fitted axes are off the truth by up to <b>{md:.2} deg and {mp:.1} mm</b>; the \
un-personalised nominal hand, placed where the solver's initialisation put it, is off by up to \
<b>{nd:.2} deg and {np:.1} mm</b>. {verdict}</p>\n\
<p>What the solver achieves on measured poses depends on how good the poses are. On exact nail \
poses it recovers a subject's axes exactly (40 of 40 generic subjects at 50 frames, \
BENCHMARKS.md). On poses with independent noise of 0.2 mm and 0.2 deg the least-squares fit's \
RMS axis errors are 0.455 rad and 63 mm at 50 frames, and the maximum a posteriori fit of \
<code>handsynth solve --posterior</code> 0.047 rad and 3.2 mm (BENCHMARKS.md). The tracked \
poses here are off the truth by a median {pe0:.2} deg and {pe1:.2} mm, with shared, systematic \
errors (and, in this rendering, nails that overlap and get swapped: the renderer draws no \
occlusion), and the demo's least-squares fit bends the hand to them. <b>At present the demo's \
fit from tracked poses is not a reliable personalised model: expect it to be worse than the \
nominal hand.</b> Neither a synthesis that is never worse than the nominal hand on such poses \
nor a tracker that never passes a swapped nail on exists yet.</p>\n",
        verdict = if worse {
            "The fit is WORSE than the nominal hand it started from."
        } else {
            "The fit is closer to the truth than the nominal hand."
        },
        pe0 = o.median_pose_error.0,
        pe1 = o.median_pose_error.1,
    );
    let _ = write!(
        h,
        "<h2>The fitted hand</h2>\n<p>The nominal (grey), true (green) and fitted (blue) hands at \
the task's first frame, in the camera frame: each finger as the polyline through its joints' \
points (those of the dimensions below) to the nail (dot), each joint axis as a short \
segment. Left: as the camera sees them; right: from above.</p>\n{}\n\
<h2>Dimensions</h2>\n<p>Link lengths, mm, finger by finger from the wrist out: the distance \
between consecutive joint points of a chain and from the last to the nail, where each joint's \
point is the foot of the perpendicular from the next point (from the nail inwards) to its \
axis, so that the lengths do not depend on the pose (the wrist's segments once, along the \
index finger's chain). Also in <code>dimensions.csv</code>.</p>\n<table><tr><th>segment</th><th>nominal</th><th>truth</th>\
<th>fitted</th><th>fitted &minus; truth</th></tr>\n",
        img(dir, "hand.png", "nominal, true and fitted hands"),
    );
    for (label, n, t, f) in o.dimensions.rows() {
        let bad = (f - t).abs() > 1.0;
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{n:.1}</td><td>{t:.1}</td><td>{f:.1}</td><td{}>{:+.1}</td></tr>",
            esc(&label),
            if bad { " class=\"bad\"" } else { "" },
            f - t
        );
    }
    h.push_str("</table>\n");
    let _ = write!(
        h,
        "<h2>Per-axis error and predicted standard deviation</h2>\n{}\n\
<h2>Convergence</h2>\n{}\n\
<h2>Per-frame pose error of the tracker</h2>\n{}\n\
<h2>Table</h2>\n<table><tr><th>joint</th><th>direction error, deg</th><th>predicted std, deg</th>\
<th>ratio</th><th>position error, mm</th><th>predicted std, mm</th><th>ratio</th></tr>\n",
        img(dir, "axis_errors.png", "axis errors"),
        img(dir, "convergence.png", "convergence"),
        img(dir, "pose_errors.png", "pose errors"),
    );
    let f = |x: Option<f64>| x.map_or("undetermined".to_string(), |v| format!("{v:.3}"));
    for r in &o.axes {
        let ds = r.direction_std.map(f64::to_degrees);
        let rd = ds.map(|s| r.direction.to_degrees() / s.max(1e-12));
        let rp = r.position_std.map(|s| r.position / s.max(1e-12));
        let cls = |bad: bool| if bad { " class=\"bad\"" } else { "" };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td{}>{:.3}</td><td>{}</td><td>{}</td><td{}>{:.3}</td><td>{}</td><td>{}</td></tr>",
            esc(&r.joint),
            cls(r.direction.to_degrees() > 1.0),
            r.direction.to_degrees(),
            f(ds),
            f(rd),
            cls(r.position > 1.0),
            r.position,
            f(r.position_std),
            f(rp),
        );
    }
    h.push_str(
        "</table>\n<p>ratio = error / predicted std dev: for an unbiased fit it is of order 1 \
(a 2-D error with the std dev as root sum of two variances: mostly below 2).</p>\n",
    );
    if let Some((rows, g)) = &o.ga {
        let gd = rows
            .iter()
            .map(|r| r.direction)
            .fold(0.0, f64::max)
            .to_degrees();
        let gp = rows.iter().map(|r| r.position).fold(0.0, f64::max);
        let _ = write!(
            h,
            "<h2>GA search (<code>handsynth solve -S ga --init nominal</code>, files in ga/)</h2>\n\
<p>{gen} generations in {secs:.1} s ({term:?}); best design-equation error {err:.3e} (fitness {fit:.3e}), \
{nd} distinct exact solution(s). <b>Max direction error {gd:.3} deg, max position error {gp:.3} mm</b> \
(LM: {md:.3} deg, {mp:.3} mm).</p>\n\
{}\n{}\n",
            img(dir, "ga/fitness.png", "GA fitness"),
            img(dir, "ga_axis_errors.png", "GA axis errors"),
            gen = g.generations,
            secs = g.seconds,
            term = g.termination,
            err = g.best_error,
            fit = g.best_fitness,
            nd = g.distinct_solutions,
        );
    }
    h.push_str("</body></html>\n");
    h
}
