//! The realistic scene renderer: frames that depend on the seed alone (any order, any
//! renderer), and a truth that matches the image (each well-visible marker's black square
//! dark where the truth puts it, its white border bright around it).
#![allow(clippy::unwrap_used)] // tests may panic on a broken invariant

use handsynth_kinematics::nominal_hand;
use handsynth_vision::scene::{Scene, SceneOptions};
use handsynth_vision::testing::flea2_camera;

fn scene(seed: u64, frames: usize) -> Scene {
    let opts = SceneOptions {
        frames,
        seed,
        ..Default::default()
    };
    Scene::new(&nominal_hand(), &flea2_camera(), &opts).unwrap()
}

#[test]
fn a_frame_depends_on_the_seed_alone() {
    let s = scene(5, 20);
    let mut a = s.renderer();
    let _ = a.render(3);
    let (img_a, truth_a) = a.render(11);
    let (img_b, truth_b) = s.renderer().render(11);
    assert_eq!(truth_a, truth_b);
    assert!(
        img_a.data() == img_b.data(),
        "frame 11 depends on what was drawn before"
    );
    let (img_c, _) = scene(6, 20).renderer().render(11);
    assert!(
        img_a.data() != img_c.data(),
        "another seed drew the same frame"
    );
    // Fingers move independently: the angles change between frames, not as one.
    let (q0, q1) = (s.angles(0), s.angles(10));
    let moved = q0
        .iter()
        .zip(&q1)
        .filter(|(a, b)| (*a - *b).abs() > 1e-3)
        .count();
    assert!(moved > q0.len() / 2, "{moved} of {} joints moved", q0.len());
}

#[test]
fn the_truth_matches_the_image() {
    let s = scene(9, 40);
    let mut r = s.renderer();
    let mut checked = 0;
    for f in (0..40).step_by(4) {
        let (img, truth) = r.render(f);
        assert_eq!(truth.nails.len(), 5);
        let (w, h) = (img.width() as f64, img.height() as f64);
        for n in &truth.nails {
            let Some(c) = n.corners_px else { continue };
            if n.visibility < 0.99 || !n.facing {
                continue;
            }
            let centre = [
                c.iter().map(|p| p[0]).sum::<f64>() / 4.0,
                c.iter().map(|p| p[1]).sum::<f64>() / 4.0,
            ];
            // Inside the square: a quarter of the way from the centre to each corner; in
            // the border: 1.25 times the way (the border is a quarter of the side wide).
            let at = |t: f64, p: &[f64; 2]| {
                let x = centre[0] + t * (p[0] - centre[0]);
                let y = centre[1] + t * (p[1] - centre[1]);
                assert!(
                    x >= 0.0 && y >= 0.0 && x < w && y < h,
                    "frame {f}: outside the image"
                );
                img.get(x as usize, y as usize)
            };
            for p in &c {
                let (dark, bright) = (at(0.25, p), at(1.25, p));
                assert!(
                    bright - dark > 0.2,
                    "frame {f} {}: square {dark:.2}, border {bright:.2}",
                    n.finger
                );
            }
            checked += 1;
        }
    }
    assert!(
        checked >= 20,
        "only {checked} well-visible markers in 10 frames"
    );
}
