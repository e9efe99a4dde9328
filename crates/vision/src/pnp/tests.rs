use super::*;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `camera_from_marker` for a marker facing the camera, tilted by `tilt` about the three
/// axes in turn (thesis §3.6.1), at distance `z`.
fn pose(tilt: f64, z: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let face = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let t = Rotation3::from_euler_angles(tilt, tilt, tilt);
    ((face * t).into_inner(), Vector3::new(3.0, -2.0, z))
}

fn project(r: &Matrix3<f64>, t: &Vector3<f64>, side: f64) -> [Point2<f64>; 4] {
    square_corners(side).map(|p| {
        let x = r * p + t;
        Point2::new(x.x / x.z, x.y / x.z)
    })
}

fn rot_err(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    ((a.transpose() * b).trace() - 1.0)
        .mul_add(0.5, 0.0)
        .clamp(-1.0, 1.0)
        .acos()
}

#[test]
fn corners_of_a_facing_marker_are_clockwise_on_screen() {
    let (r, t) = pose(0.0, 100.0);
    let c = project(&r, &t, 10.0);
    let area: f64 = (0..4)
        .map(|i| c[i].x * c[(i + 1) % 4].y - c[(i + 1) % 4].x * c[i].y)
        .sum();
    assert!(area > 0.0);
    assert!(c[0].x < c[1].x && c[0].y < c[3].y, "first corner top-left");
}

#[test]
fn noise_free_poses_are_recovered_by_ippe_and_rpp() {
    for method in [PoseMethod::Ippe, PoseMethod::Rpp] {
        for deg in [0.0, 10.0, 25.0, 40.0, 55.0, 65.0] {
            let (r, t) = pose(f64::to_radians(deg), 120.0);
            let img = project(&r, &t, 10.0);
            let est = solve_square(&img, 10.0, 1000.0, method).expect("solvable");
            let e = rot_err(&est.best.rotation, &r);
            assert!(e < 1e-6, "{method:?} {deg} deg: rotation error {e}");
            assert!((est.best.translation - t).norm() < 1e-6);
            assert!(est.best.reprojection_px < 1e-6);
            assert!((est.best.rotation.determinant() - 1.0).abs() < 1e-9);
            if deg > 5.0 {
                let alt = est.alternative.expect("second minimum");
                assert!(alt.reprojection_px > est.best.reprojection_px);
                assert!(est.ambiguity() < 1e-3, "clear when noise-free");
            }
        }
    }
}

#[test]
fn classic_oi_is_proper_but_can_land_on_the_mirror_pose() {
    // The known trap (issue text): started the classic way OI may reach the other planar
    // minimum. It must still return a proper rotation, and RPP must then fix it.
    let (mut mirror, mut mirror_identity) = (0, 0);
    let n = 20;
    for k in 0..n {
        let (r, t) = pose(f64::to_radians(60.0), 100.0 + k as f64);
        let rot_in_plane = Rotation3::from_axis_angle(&Vector3::z_axis(), k as f64 * 0.3);
        let r = r * rot_in_plane.matrix();
        let img = project(&r, &t, 10.0);
        let oi = solve_square(&img, 10.0, 1000.0, PoseMethod::OrthogonalIteration).expect("oi");
        assert!((oi.best.rotation.determinant() - 1.0).abs() < 1e-9);
        if rot_err(&oi.best.rotation, &r) > 1e-3 {
            mirror += 1;
        }
        let (ri, _, _) = orthogonal_iteration(&square_corners(10.0), &img, &Matrix3::identity());
        assert!((ri.determinant() - 1.0).abs() < 1e-9);
        if rot_err(&ri, &r) > 1e-3 {
            mirror_identity += 1;
        }
        let rpp = solve_square(&img, 10.0, 1000.0, PoseMethod::Rpp).expect("rpp");
        assert!(
            rot_err(&rpp.best.rotation, &r) < 1e-6,
            "RPP fixes trial {k}"
        );
    }
    // Recorded, not asserted as a property of OI: the count depends on the start.
    eprintln!(
        "noise-free, 60 deg: OI from the weak-perspective start reached the wrong minimum in \
         {mirror}/{n} trials, from the identity in {mirror_identity}/{n}"
    );
}

#[test]
fn prior_resolves_flips_under_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // A 60 px marker at 15 degrees with up to 1.5 px corner noise.
    let (r, t) = pose(f64::to_radians(15.0), 166.0);
    let (mut flips_best, mut flips_prior) = (0, 0);
    for _ in 0..300 {
        let img = project(&r, &t, 10.0).map(|p| {
            Point2::new(
                p.x + rng.random_range(-1.5..1.5) / 1000.0,
                p.y + rng.random_range(-1.5..1.5) / 1000.0,
            )
        });
        let est = solve_square(&img, 10.0, 1000.0, PoseMethod::Ippe).expect("solvable");
        // A flip: the chosen minimum is the one farther from the truth.
        let Some(alt) = est.alternative else { continue };
        let wrong = |c: &PoseCandidate, o: &PoseCandidate| {
            rot_err(&c.rotation, &r) > rot_err(&o.rotation, &r)
        };
        if wrong(&est.best, &alt) {
            flips_best += 1;
        }
        let (c, switched) = est.choose_with_prior(&r);
        let other = if switched { est.best } else { alt };
        if wrong(&c, &other) {
            flips_prior += 1;
        }
        assert!(est.ambiguity() >= 0.0 && est.ambiguity() <= 1.0);
    }
    assert!(flips_best > 0, "this setting is ambiguous enough to flip");
    // Measured: 57 of 300 lowest-error choices are the wrong minimum, 18 with the prior (the
    // rest have the true pose at more than twice the error of the mirror pose).
    assert!(
        flips_prior * 2 < flips_best,
        "prior {flips_prior} vs best {flips_best}"
    );
}

#[test]
fn degenerate_corners_are_refused() {
    let p = Point2::new(0.1, 0.1);
    assert_eq!(
        solve_square(&[p, p, p, p], 10.0, 1000.0, PoseMethod::Ippe),
        Err(PoseFailure::Degenerate)
    );
    let nan = Point2::new(f64::NAN, 0.0);
    assert!(solve_square(&[nan, p, p, p], 10.0, 1000.0, PoseMethod::Rpp).is_err());
}
