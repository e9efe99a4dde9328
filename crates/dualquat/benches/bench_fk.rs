//! Forward kinematics of an 8-joint revolute chain as a product of exponentials, three ways:
//! unit dual quaternions (this crate), 4×4 homogeneous matrices, and nalgebra `Isometry3`.
//! All three build each joint's displacement from its axis (a Plücker line) and angle, then
//! multiply the eight together, so they do the same work.

use criterion::{criterion_group, criterion_main, Criterion};
use handsynth_dualquat::{exp_revolute, DualQuat, Line};
use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, Unit, UnitQuaternion, Vector3};
use std::hint::black_box;

fn chain() -> (Vec<Line>, Vec<f64>) {
    let axes: Vec<Line> = (0..8)
        .map(|i| {
            let f = i as f64;
            Line::from_point_dir(
                &Vector3::new(10.0 * f, 2.0 * f.sin(), 1.0 + 0.5 * f),
                &Vector3::new((0.3 * f).cos(), (0.7 * f).sin(), 0.5),
            )
        })
        .collect();
    let angles = (0..8).map(|i| 0.1 + 0.13 * i as f64).collect();
    (axes, angles)
}

fn fk_dq(axes: &[Line], q: &[f64]) -> DualQuat {
    let mut acc = DualQuat::identity();
    for (l, &t) in axes.iter().zip(q) {
        acc = acc * exp_revolute(l, t);
    }
    acc
}

fn fk_matrix(axes: &[Line], q: &[f64]) -> Matrix4<f64> {
    let mut acc = Matrix4::identity();
    for (l, &t) in axes.iter().zip(q) {
        let s = l.direction();
        let c = l.point();
        // Rodrigues: R = I + sin θ [s]× + (1 − cos θ) [s]×².
        let k = Matrix3::new(0.0, -s.z, s.y, s.z, 0.0, -s.x, -s.y, s.x, 0.0);
        let (st, ct) = t.sin_cos();
        let r = Matrix3::identity() + k * st + k * k * (1.0 - ct);
        let p = (Matrix3::identity() - r) * c;
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&p);
        acc *= m;
    }
    acc
}

fn fk_iso(axes: &[Line], q: &[f64]) -> Isometry3<f64> {
    let mut acc = Isometry3::identity();
    for (l, &t) in axes.iter().zip(q) {
        let r = UnitQuaternion::from_axis_angle(&Unit::new_unchecked(*l.direction()), t);
        let c = l.point();
        let p = c - r * c;
        acc *= Isometry3::from_parts(Translation3::from(p), r);
    }
    acc
}

fn bench(c: &mut Criterion) {
    let (axes, q) = chain();
    // The three agree (checked once here so the bench cannot silently time different maths).
    let a = fk_dq(&axes, &q).to_matrix4();
    assert!((a - fk_matrix(&axes, &q)).abs().max() < 1e-9);
    assert!((a - fk_iso(&axes, &q).to_homogeneous()).abs().max() < 1e-9);

    let mut g = c.benchmark_group("fk_8_joint_chain");
    g.bench_function("dual_quaternion", |b| {
        b.iter(|| fk_dq(black_box(&axes), black_box(&q)))
    });
    g.bench_function("matrix4", |b| {
        b.iter(|| fk_matrix(black_box(&axes), black_box(&q)))
    });
    g.bench_function("isometry3", |b| {
        b.iter(|| fk_iso(black_box(&axes), black_box(&q)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
