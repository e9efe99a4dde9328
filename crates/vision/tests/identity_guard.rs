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
use handsynth_vision::track::{MarkerObservation, Quality, TrackOptions, Tracker};
use nalgebra::Point2;

/// The fingers whose markers show in the frame, with their centres.
fn shown(truth: &FrameTruth) -> Vec<(Finger, Point2<f64>)> {
    truth
        .nails
        .iter()
        .filter(|n| n.visibility > 0.0)
        .filter_map(|n| Some((n.finger()?, n.centre_px()?)))
        .collect()
}

/// True when `m` lies on another finger's marker (within 5 px of its centre, nearer than
/// to its own).
fn swapped(m: &MarkerObservation, truth: &[(Finger, Point2<f64>)]) -> bool {
    let c = m.centre_px();
    truth
        .iter()
        .min_by(|a, b| (a.1 - c).norm().total_cmp(&(b.1 - c).norm()))
        .is_some_and(|(f, p)| *f != m.finger && (p - c).norm() < 5.0)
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
                .with_labels(t0.finger_labels(true))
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
