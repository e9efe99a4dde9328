//! The analytic Jacobian against central finite differences, and the Schur step against the
//! dense one.
#![allow(clippy::unwrap_used)] // tests and examples may panic on a broken invariant
mod support;

use handsynth_kinematics::nominal_hand;
use handsynth_synth::{initialise, Problem};

#[test]
fn analytic_jacobian_matches_central_differences() {
    let subj = support::subject(7, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 4, 7);
    let task = support::in_camera(&support::task(&subj, &q), 7);
    let p = Problem::new(&nominal_hand(), &task, 50.0).unwrap();
    let init = initialise(&nominal_hand(), &task, 50.0).unwrap();
    let ja = p.jacobian_dense(&init.state);
    let jf = p.central_jacobian(&init.state, 1e-6);
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for i in 0..ja.nrows() {
        for c in 0..ja.ncols() {
            worst = worst.max((ja[(i, c)] - jf[(i, c)]).abs());
            scale = scale.max(ja[(i, c)].abs());
        }
    }
    assert!(
        worst < 1e-6 * scale.max(1.0),
        "max abs diff {worst}, scale {scale}"
    );
}
