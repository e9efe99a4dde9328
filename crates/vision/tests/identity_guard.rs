//! The identity guard on realistic sequences (the scene renderer: fingers moving
//! independently, crossing in the image and hiding each other's markers): without it the
//! tracker hands neighbouring fingers' markers to each other and reports them as good; with
//! it no good observation is on another finger's marker, the doubtful ones are reported as
//! `IdentityDoubtful`, and a useful share stays good.
#![allow(clippy::unwrap_used)] // tests may panic on a broken invariant

use handsynth_kinematics::hand::Finger;
use handsynth_kinematics::nominal_hand;
use handsynth_vision::scene::{FrameTruth, Scene, SceneOptions};
use handsynth_vision::testing::flea2_camera;
use handsynth_vision::track::{FingerLabels, MarkerObservation, Quality, TrackOptions, Tracker};
use nalgebra::{Point2, Vector2};

fn centre(c: &[Point2<f64>; 4]) -> Point2<f64> {
    Point2::from(c.iter().map(|p| p.coords).sum::<Vector2<f64>>() / 4.0)
}

/// The fingers whose markers show in the frame, with their centres.
fn shown(truth: &FrameTruth) -> Vec<(Finger, Point2<f64>)> {
    truth
        .nails
        .iter()
        .filter(|n| n.visibility > 0.0)
        .filter_map(|n| {
            let c = n.corners_px?.map(|p| Point2::new(p[0], p[1]));
            let f = Finger::ALL.into_iter().find(|f| f.name() == n.finger)?;
            Some((f, centre(&c)))
        })
        .collect()
}

/// True when `m` lies on another finger's marker (within 5 px of its centre, nearer than
/// to its own).
fn swapped(m: &MarkerObservation, truth: &[(Finger, Point2<f64>)]) -> bool {
    let c = centre(&m.corners_px);
    truth
        .iter()
        .min_by(|a, b| (a.1 - c).norm().total_cmp(&(b.1 - c).norm()))
        .is_some_and(|(f, p)| *f != m.finger && (p - c).norm() < 5.0)
}

/// Labels from the first frame's truth: what a user's labelling file gives.
fn labels(truth: &FrameTruth) -> FingerLabels {
    let mut l = FingerLabels::default();
    for (f, p) in shown(truth) {
        let slot = match f {
            Finger::Thumb => &mut l.thumb,
            Finger::Index => &mut l.index,
            Finger::Middle => &mut l.middle,
            Finger::Third => &mut l.third,
            Finger::Fourth => &mut l.fourth,
        };
        *slot = Some([p.x, p.y]);
    }
    l
}

#[test]
fn no_good_observation_is_another_fingers_marker() {
    let cam = flea2_camera();
    let (mut swaps_off, mut swaps_on, mut good_on, mut doubtful_on, mut total) = (0, 0, 0, 0, 0);
    for seed in [2u64, 5] {
        let opts = SceneOptions {
            frames: 80,
            seed,
            supersample: 1,
            ..SceneOptions::default()
        };
        let scene = Scene::new(&nominal_hand(), &cam, &opts).unwrap();
        let mut r = scene.renderer();
        let (_, t0) = r.render(0);
        let tracker = |guard| {
            let o = TrackOptions {
                guard_identities: guard,
                ..TrackOptions::default()
            };
            Tracker::new(cam, opts.marker_side_mm, o)
                .unwrap()
                .with_labels(labels(&t0))
        };
        let (mut on, mut off) = (tracker(true), tracker(false));
        for f in 0..opts.frames {
            let (img, truth) = r.render(f);
            let truth = shown(&truth);
            total += truth.len();
            for m in on.process(&img).unwrap().markers {
                match m.quality {
                    Quality::Good => {
                        good_on += 1;
                        if swapped(&m, &truth) {
                            swaps_on += 1;
                            eprintln!(
                                "seed {seed} frame {f}: good {} is another's",
                                m.finger.name()
                            );
                        }
                    }
                    Quality::IdentityDoubtful => doubtful_on += 1,
                    _ => {}
                }
            }
            for m in off.process(&img).unwrap().markers {
                if m.quality == Quality::Good && swapped(&m, &truth) {
                    swaps_off += 1;
                }
            }
        }
    }
    eprintln!(
        "{total} markers shown; without the guard {swaps_off} good observations on another \
         finger's marker; with it {swaps_on} of {good_on} good, {doubtful_on} doubtful"
    );
    assert!(
        swaps_off > 20,
        "the sequences no longer test anything: {swaps_off} swaps without the guard"
    );
    assert_eq!(swaps_on, 0, "good observations on another finger's marker");
    assert!(doubtful_on > 0);
    assert!(
        good_on * 4 > total,
        "only {good_on} of {total} markers shown reported good"
    );
}
