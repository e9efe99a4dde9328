//! Property tests of the algebra (proptest), with the shared strategies of
//! `handsynth_dualquat::proptest`.

use crate::proptest as strat;
use crate::{pose_distance, DualQuat, Line};
use nalgebra::{Quaternion, Vector3, Vector4};
use proptest::prelude::*;

fn max_abs_diff(a: &DualQuat, b: &DualQuat) -> f64 {
    a.to_array()
        .iter()
        .zip(b.to_array())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn general_dq() -> impl Strategy<Value = DualQuat> {
    proptest::array::uniform8(-2.0..2.0f64).prop_map(DualQuat::from_array)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn product_is_associative(a in general_dq(), b in general_dq(), c in general_dq()) {
        let l = (a * b) * c;
        let r = a * (b * c);
        prop_assert!(max_abs_diff(&l, &r) < 1e-12);
    }

    #[test]
    fn unit_constraints_preserved_by_products(a in strat::unit_dual_quat(500.0), b in strat::unit_dual_quat(500.0)) {
        let (n, d) = (a * b).norm_squared();
        prop_assert!((n - 1.0).abs() < 1e-12);
        // The dual constraint scales with the translation; 500 mm → 1e-12 relative.
        prop_assert!(d.abs() < 1e-10);
    }

    #[test]
    fn exp_log_round_trip(s in strat::screw_motion(200.0)) {
        let q = s.exp();
        let back = q.log().exp();
        // exp(log Q) = Q modulo the sign of the double cover.
        prop_assert!(max_abs_diff(&q, &back.aligned_to(&q)) < 1e-10);
    }

    #[test]
    fn log_exp_round_trip_of_unit(q in strat::unit_dual_quat(300.0)) {
        let back = q.log().exp();
        let (a, d) = pose_distance(&q, &back);
        prop_assert!(a < 1e-9 && d < 1e-9);
    }

    #[test]
    fn point_action_agrees_with_matrix(q in strat::unit_dual_quat(1000.0), p in strat::vector3(1000.0)) {
        let m = q.to_matrix4();
        let mp = m * Vector4::new(p.x, p.y, p.z, 1.0);
        let qp = q.transform_point(&p);
        prop_assert!((qp - mp.xyz()).abs().max() < 1e-12 * 1e3 * 4.0);
        // And the algebraic form Q (1 + εp) Q† (eq. 4.17).
        let pp = DualQuat::new(Quaternion::identity(), Quaternion::new(0.0, p.x, p.y, p.z));
        let r = q * pp * q.conjugate_dagger();
        prop_assert!((Vector3::new(r.dual.i, r.dual.j, r.dual.k) - qp).abs().max() < 1e-9);
    }

    #[test]
    fn line_action_agrees_with_matrix_and_algebra(q in strat::unit_dual_quat(500.0), l in strat::line(500.0)) {
        let t = q.transform_line(&l);
        let (a, b) = t.constraint_residual();
        prop_assert!(a.abs() < 1e-12 && b.abs() < 1e-9);
        // Two points of the line mapped by the 4×4 matrix lie on the transformed line.
        let m = q.to_matrix4();
        for u in [0.0, 100.0] {
            let p = l.point() + l.direction() * u;
            let mp = (m * Vector4::new(p.x, p.y, p.z, 1.0)).xyz();
            prop_assert!(t.distance_to_point(&mp) < 1e-9);
        }
        // Clifford conjugation Q L Q* (eq. 4.16).
        let r = q * DualQuat::from_line(&l) * q.conjugate();
        let alg = Line::from_plucker_unchecked(
            Vector3::new(r.real.i, r.real.j, r.real.k),
            Vector3::new(r.dual.i, r.dual.j, r.dual.k),
        );
        prop_assert!((alg.direction() - t.direction()).abs().max() < 1e-12);
        prop_assert!((alg.moment() - t.moment()).abs().max() < 1e-9);
    }

    #[test]
    fn composition_matches_matrices(a in strat::unit_dual_quat(300.0), b in strat::unit_dual_quat(300.0)) {
        let m = (a * b).to_matrix4();
        let mm = a.to_matrix4() * b.to_matrix4();
        prop_assert!((m - mm).abs().max() < 1e-10);
    }

    #[test]
    fn normalize_is_idempotent_and_unit(q in general_dq()) {
        prop_assume!(q.real.norm() > 1e-3);
        let n = q.normalize();
        prop_assert!(n.is_unit(1e-12));
        prop_assert!(max_abs_diff(&n, &n.normalize()) < 1e-12);
    }

    #[test]
    fn line_constraints_from_any_plucker(d in strat::vector3(10.0), m in strat::vector3(10.0)) {
        prop_assume!(d.norm() > 1e-3);
        let l = Line::try_from_plucker(&d, &m);
        prop_assert!(l.is_some());
        let Some(l) = l else { return Ok(()) };
        let (a, b) = l.constraint_residual();
        prop_assert!(a.abs() < 1e-14 && b.abs() < 1e-12);
    }
}
