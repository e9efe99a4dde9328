use super::bodies::unique;
use super::*;
use crate::{fk_all, nominal_hand, random_subject, rng_for, SubjectOptions};
use handsynth_dualquat::{exp_revolute, pose_distance, Line};
use std::f64::consts::PI;

/// FK through the bodies: each hinge turns its body about its origin.
fn body_fk(bodies: &[Body], q: &[f64]) -> Vec<DualQuat> {
    let mut world: Vec<DualQuat> = Vec::new();
    for b in bodies {
        let mut f = match b.parent {
            Some(p) => world[p] * b.pose_in_parent(bodies),
            None => b.pose,
        };
        if let Some(h) = &b.hinge {
            let l = Line::from_point_dir(&Vector3::zeros(), &h.axis);
            f = f * exp_revolute(&l, q[h.index]);
        }
        world.push(f);
    }
    world
}

#[test]
fn bodies_reproduce_the_product_of_exponentials() {
    let h = nominal_hand();
    let s = random_subject(&h, &SubjectOptions::default(), &mut rng_for(5, 1)).expect("s");
    for m in [h, s] {
        let bodies = model_bodies(&m, &GeometryOptions::default()).expect("bodies");
        assert_eq!(bodies.len(), 1 + m.dof() + m.n_branches());
        assert_eq!(bodies.iter().filter(|b| b.hinge.is_some()).count(), m.dof());
        let mut rng = rng_for(3, 0);
        for _ in 0..50 {
            use rand::Rng;
            let q: Vec<f64> = m
                .joints()
                .map(|j| rng.random_range(j.lower..=j.upper))
                .collect();
            let w = body_fk(&bodies, &q);
            let nails: Vec<DualQuat> = bodies
                .iter()
                .zip(&w)
                .filter(|(b, _)| b.nail_of.is_some())
                .map(|(_, f)| *f)
                .collect();
            for (a, b) in fk_all(&m, &q).iter().zip(&nails) {
                let (ang, d) = pose_distance(a, b);
                assert!(ang < 1e-12 && d < 1e-9, "{ang} {d}");
            }
        }
    }
}

#[test]
fn names_are_ros_safe_and_unique() {
    let bodies = model_bodies(&nominal_hand(), &GeometryOptions::default()).expect("b");
    let names: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names[0], "base");
    assert!(names.contains(&"index_MCP_FE") && names.contains(&"thumb_nail"));
    for n in &names {
        assert!(
            n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'),
            "{n}"
        );
    }
    let mut sorted = names.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), names.len());
    assert_eq!(ros_safe("a/b-c d"), "a_b_c_d");
    let mut taken = vec!["x".to_string()];
    assert_eq!(unique("x".into(), &mut taken), "x_2");
}

#[test]
fn hand_geometry_is_plausible() {
    let o = GeometryOptions::default();
    let bodies = model_bodies(&nominal_hand(), &o).expect("b");
    let mass: f64 = bodies.iter().map(|b| b.inertial.mass).sum();
    // A hand weighs about 0.4-0.6 kg; this narrow thesis hand is lighter but not grams.
    assert!((0.05..0.6).contains(&mass), "total mass {mass} kg");
    // The palm box sits on the last wrist joint (PS) and contains every finger's base.
    let ps = bodies.iter().find(|b| b.name == "common_PS").expect("PS");
    assert!(ps.solids.iter().any(|s| s.part == Part::Palm));
    // The index's distal phalanx: a capsule whose dorsal surface touches the nail origin.
    let k = bodies
        .iter()
        .position(|b| b.name == "index_DIP_FE")
        .expect("DIP");
    let b = &bodies[k];
    let Shape::Capsule { from, to, radius } = b.solids[1].shape else {
        panic!("fingertip capsule expected");
    };
    let nail = bodies[k + 1].pose.translation() - b.pose.translation();
    let axis = Line::from_point_dir(&from, &(to - from));
    assert!((axis.distance_to_point(&nail) - radius).abs() < 1e-9);
    assert!((axis.direction() - bodies[k + 1].pose.transform_vector(&Vector3::x())).norm() < 1e-12);
    // Every moving body has mass and a positive definite inertia obeying the triangle
    // inequality of principal moments.
    for b in &bodies {
        assert!(b.inertial.mass > 1e-6, "{}", b.name);
        let e = b.inertial.inertia.symmetric_eigen().eigenvalues;
        assert!(e.min() > 0.0, "{}", b.name);
        let (a, bb, c) = (e[0], e[1], e[2]);
        assert!(a + bb >= c * (1.0 - 1e-12) && a + c >= bb && bb + c >= a);
    }
}

#[test]
fn capsule_inertia_matches_its_limits() {
    // A zero-length capsule is a sphere; a long one tends to a thin rod mL²/12.
    let s = solid_inertial(
        &Shape::Capsule {
            from: Vector3::zeros(),
            to: Vector3::zeros(),
            radius: 10.0,
        },
        1000.0,
    );
    let m = 1000.0 * 4.0 / 3.0 * PI * 1e-6;
    assert!((s.mass - m).abs() < 1e-15);
    assert!((s.inertia[(0, 0)] - 0.4 * m * 1e-4).abs() < 1e-15);
    let rod = solid_inertial(
        &Shape::Capsule {
            from: Vector3::zeros(),
            to: Vector3::new(1000.0, 0.0, 0.0),
            radius: 0.1,
        },
        1000.0,
    );
    assert!((rod.inertia[(1, 1)] / (rod.mass / 12.0) - 1.0).abs() < 1e-3);
    assert!(rod.inertia[(0, 0)] < 1e-9 * rod.inertia[(1, 1)] * 1e3);
    // Two equal spheres 2 apart: each contributes m·1² about the middle.
    let two = inertial_of(
        &[
            Solid {
                shape: Shape::Sphere {
                    center: Vector3::new(-1000.0, 0.0, 0.0),
                    radius: 1.0,
                },
                part: Part::Bone,
            },
            Solid {
                shape: Shape::Sphere {
                    center: Vector3::new(1000.0, 0.0, 0.0),
                    radius: 1.0,
                },
                part: Part::Bone,
            },
        ],
        1000.0,
    );
    let m1 = 1000.0 * 4.0 / 3.0 * PI * 1e-9;
    assert!(two.com.norm() < 1e-12);
    assert!((two.inertia[(1, 1)] - 2.0 * (m1 + 0.4 * m1 * 1e-6)).abs() < 1e-18);
}

#[test]
fn bad_options_are_refused() {
    let o = GeometryOptions {
        density_kg_m3: -1.0,
        ..Default::default()
    };
    let e = model_bodies(&nominal_hand(), &o)
        .expect_err("density")
        .to_string();
    assert!(e.contains("density_kg_m3"), "{e}");
}
