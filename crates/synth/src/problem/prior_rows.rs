//! The rows a prior adds to the residual: the pull of each axis toward its prior line and
//! the Gaussian prior's whitened rows.

use handsynth_dualquat::nalgebra::{DMatrix, Vector3};

use super::{Prior, Problem, State};

impl Problem {
    /// The residual of the prior on axis `i` (6 values) and its derivatives `[a][row]`.
    pub(crate) fn prior_block(
        &self,
        st: &State,
        prior: &Prior,
        i: usize,
    ) -> ([f64; 6], [[f64; 6]; 4]) {
        let w = (prior.weight * (self.n_frames - 1) as f64).sqrt();
        let a = &st.axes[i];
        let r0 = &prior.axes[i];
        let sgn = if a.dir.dot(&r0.dir) < 0.0 { -1.0 } else { 1.0 };
        let ell = self.rot_scale;
        let ds = a.dir * sgn - r0.dir;
        let proj = |x: Vector3<f64>| x - r0.dir * r0.dir.dot(&x);
        let dp = proj(a.point - r0.point);
        let r = [
            w * ell * ds.x,
            w * ell * ds.y,
            w * ell * ds.z,
            w * dp.x,
            w * dp.y,
            w * dp.z,
        ];
        let (u, v) = a.tangent();
        let s = a.dir;
        let rot = |e: Vector3<f64>| {
            let d = e.cross(&s) * (sgn * w * ell);
            [d.x, d.y, d.z, 0.0, 0.0, 0.0]
        };
        let mv = |e: Vector3<f64>| {
            let d = proj(e) * w;
            [0.0, 0.0, 0.0, d.x, d.y, d.z]
        };
        (r, [rot(u), rot(v), mv(u), mv(v)])
    }

    /// The rows of `prior` when it is an active Gaussian prior ([`Prior::gaussian`]); `None`
    /// for no prior, a weight of 0 or the plain pull ([`Problem::prior_block`]).
    pub(crate) fn gaussian_rows(
        &self,
        st: &State,
        prior: Option<&Prior>,
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
        let p = prior.filter(|p| p.weight > 0.0)?;
        Some(self.gaussian_prior_rows(st, p, p.root.as_deref()?))
    }

    /// The Gaussian prior's rows `R Δ` ([`Prior::gaussian`]) and their derivatives by the
    /// free axes' parameters (per row, `n_global()` values; zero for the offsets).
    pub(crate) fn gaussian_prior_rows(
        &self,
        st: &State,
        prior: &Prior,
        root: &DMatrix<f64>,
    ) -> (Vec<f64>, Vec<Vec<f64>>) {
        let r = self.n_joints();
        let nl = self.n_global();
        let mut delta = vec![0.0; 4 * r];
        // Per joint, ∂Δ/∂δ_a (rows: the 4 coordinates).
        let mut dd = vec![[[0.0; 4]; 4]; r];
        for i in 0..r {
            let (a, c) = (&st.axes[i], &prior.axes[i]);
            // The position is that of the line's point nearest the reference anchor, so that
            // Δ depends on the line only, not on where its own anchor sits along it.
            let t = a.dir.dot(&(c.point - a.point));
            let foot = a.point + a.dir * t;
            delta[4 * i..4 * i + 4].copy_from_slice(&c.tangent_delta(&a.dir, &foot));
            let (u0, v0) = c.tangent();
            let sgn = if a.dir.dot(&c.dir) < 0.0 { -1.0 } else { 1.0 };
            let (u, v) = a.tangent();
            for (x, e) in [u, v].iter().enumerate() {
                let ds = e.cross(&a.dir);
                dd[i][0][x] = sgn * ds.dot(&u0);
                dd[i][1][x] = sgn * ds.dot(&v0);
                let dfoot = ds * t + a.dir * ds.dot(&(c.point - a.point));
                dd[i][2][x] = dfoot.dot(&u0);
                dd[i][3][x] = dfoot.dot(&v0);
                dd[i][2][2 + x] = e.dot(&u0);
                dd[i][3][2 + x] = e.dot(&v0);
            }
        }
        let rows = root.nrows();
        let mut res = vec![0.0; rows];
        let mut jac = vec![vec![0.0; nl]; rows];
        for q in 0..rows {
            res[q] = (0..4 * r).map(|k| root[(q, k)] * delta[k]).sum();
            for i in 0..r {
                let Some(ac) = self.axis_col[i] else { continue };
                for x in 0..4 {
                    jac[q][4 * ac + x] = (0..4).map(|k| root[(q, 4 * i + k)] * dd[i][k][x]).sum();
                }
            }
        }
        (res, jac)
    }
}
