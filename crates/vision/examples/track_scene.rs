//! Tracks realistic rendered sequences ([`handsynth_vision::scene`], the defaults: 8 mm
//! markers, occlusion, blur, light changes, clutter) labelled from their first frame's truth,
//! and scores the good observations against the truth: each is matched to the nearest
//! marker shown; one on another finger's marker (or on none) is an identity error, one on
//! its own marker but more than 5 px off is counted apart (a partly hidden marker's corners).
//! Prints per sequence the marker-frames shown (more than 90 % visible, facing the camera),
//! good, flagged and missing, those errors and the median pose error (deg, mm) of the good
//! observations on their own marker.
//!
//! `cargo run --release -p handsynth-vision --example track_scene -- [FRAMES] [SEED...]
//! [--no-guard]` (`--no-guard`: the tracker without its identity guard, for comparison;
//! `TRACK_SCENE_VERBOSE=1` prints every identity error and the repairs).

use handsynth_kinematics::hand::Finger;
use handsynth_kinematics::nominal_hand;
use handsynth_vision::scene::{Scene, SceneOptions};
use handsynth_vision::testing::flea2_camera;
use handsynth_vision::track::{TrackOptions, Tracker};
use nalgebra::Point2;

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let guard = !args.iter().any(|a| a == "--no-guard");
    args.retain(|a| a != "--no-guard");
    let frames: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(120);
    let seeds: Vec<u64> = if args.len() > 1 {
        args[1..]
            .iter()
            .map(|s| s.parse())
            .collect::<Result<_, _>>()?
    } else {
        (1..=10).collect()
    };
    let verbose = std::env::var_os("TRACK_SCENE_VERBOSE").is_some();
    let cam = flea2_camera();
    let model = nominal_hand();
    println!(
        "seed  shown  good  flagged  missing  id_errors  off_5px  first_error         med_deg  med_mm"
    );
    let (mut all_shown, mut all_good, mut all_flagged, mut all_err, mut all_off) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for seed in seeds {
        let opts = SceneOptions {
            frames,
            seed,
            ..SceneOptions::default()
        };
        let scene = Scene::new(&model, &cam, &opts)?;
        let mut r = scene.renderer();
        // Labelled from the first frame's truth: this scores the tracking, not the layout.
        let (_, t0) = r.render(0);
        let labels = t0.finger_labels(false);
        let mut tracker = Tracker::new(
            cam,
            opts.marker_side_mm,
            TrackOptions {
                guard_identities: guard,
                ..TrackOptions::default()
            },
        )?
        .with_labels(labels);
        let (mut shown, mut reported, mut flagged, mut errors, mut off) = (0, 0, 0, 0, 0);
        let mut first_error: Option<String> = None;
        let (mut deg, mut mm) = (Vec::new(), Vec::new());
        for f in 0..frames {
            let (img, truth) = r.render(f);
            let visible: Vec<(Finger, Point2<f64>, f64, _)> = truth
                .nails
                .iter()
                .filter_map(|n| {
                    Some((
                        n.finger()?,
                        n.centre_px()?,
                        n.visibility,
                        n.camera_from_nail,
                    ))
                })
                .collect();
            shown += truth
                .nails
                .iter()
                .filter(|n| n.corners_px.is_some() && n.facing && n.visibility > 0.9)
                .count();
            let obs = tracker.process(&img)?;
            for m in &obs.markers {
                if m.quality != handsynth_vision::track::Quality::Good {
                    flagged += 1;
                    continue;
                }
                reported += 1;
                let c = m.centre_px();
                let on = visible
                    .iter()
                    .filter(|v| v.2 > 0.0)
                    .min_by(|a, b| (a.1 - c).norm().total_cmp(&(b.1 - c).norm()));
                match on {
                    Some(v) if v.0 == m.finger && (v.1 - c).norm() < 5.0 => {
                        let p = m.camera_from_marker;
                        deg.push(v.3.rotation().angle_to(&p.rotation()).to_degrees());
                        mm.push((v.3.translation() - p.translation()).norm());
                    }
                    Some(v) if v.0 == m.finger => {
                        // On its own marker, but the corners are off (a partly hidden marker).
                        off += 1;
                    }
                    _ => {
                        if verbose {
                            eprintln!(
                                "seed {seed} frame {f}: good {} at ({:.0}, {:.0}); nearest {:?}",
                                m.finger.name(),
                                c.x,
                                c.y,
                                on.map(|v| (v.0.name(), (v.1 - c).norm(), v.2))
                            );
                        }
                        errors += 1;
                        if first_error.is_none() {
                            first_error = Some(format!(
                                "f{f}:{}->{}",
                                m.finger.name(),
                                on.map(|v| v.0.name()).unwrap_or("none")
                            ));
                        }
                    }
                }
            }
        }
        let missing = shown.saturating_sub(reported + flagged);
        if verbose {
            eprintln!("seed {seed}: repairs {:?}", tracker.repairs());
        }
        all_shown += shown;
        all_good += reported;
        all_flagged += flagged;
        all_err += errors;
        all_off += off;
        println!(
            "{seed:>4}  {shown:>5}  {reported:>4}  {flagged:>7}  {missing:>7}  {errors:>9}  {off:>7}  {:<18}  {:>7.3}  {:>6.3}",
            first_error.unwrap_or_else(|| "-".into()),
            median(deg),
            median(mm)
        );
    }
    println!(
        "total: {all_shown} marker-frames shown (visible > 0.9, facing), {all_good} good, \
         {all_flagged} flagged, {all_err} good on another finger's marker, {all_off} good on \
         their own marker but more than 5 px off"
    );
    Ok(())
}
