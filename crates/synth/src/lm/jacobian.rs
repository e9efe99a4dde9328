//! The whole Jacobian of the data residuals, analytic and by central differences (tests and
//! small problems).

use faer::Mat;

use crate::problem::{Problem, State};

impl Problem {
    /// The analytic Jacobian as a dense matrix, in the layout of `Problem::fd_jacobian`
    /// (rows: data blocks frame-major, 6 per branch; columns: 4 per free axis, then `r` per
    /// frame). Without priors. For tests and small problems.
    pub fn jacobian_dense(&self, st: &State) -> Mat<f64> {
        let r = self.n_joints();
        let nl = 4 * self.n_free();
        let fc = self.n_frames - 1;
        let nb = self.n_branches();
        let mut j = Mat::<f64>::zeros(6 * nb * fc, nl + r * fc);
        for f in 0..fc {
            for k in 0..nb {
                let Some(b) = self.block(st, f, k, true) else {
                    continue;
                };
                let row = 6 * (f * nb + k);
                for (c, &i) in self.chains[k].iter().enumerate() {
                    for q in 0..6 {
                        j[(row + q, nl + f * r + i)] = b.jt[c][q];
                    }
                    if let Some(ac) = self.axis_col[i] {
                        for a in 0..4 {
                            for q in 0..6 {
                                j[(row + q, 4 * ac + a)] = b.jl[c][a][q];
                            }
                        }
                    }
                }
            }
        }
        j
    }

    /// The central-difference Jacobian of the data residuals (step `h` in the chart), in
    /// the layout of [`Problem::jacobian_dense`]. For tests.
    pub fn central_jacobian(&self, st: &State, h: f64) -> Mat<f64> {
        let nvar = 4 * self.n_free() + self.n_joints() * (self.n_frames - 1);
        let n0 = self.residual_vector(st, None).len();
        let mut j = Mat::<f64>::zeros(n0, nvar);
        for c in 0..nvar {
            let mut x = vec![0.0; nvar];
            x[c] = h;
            let (dl, dt) = self.split_step(&x);
            let rp = self.residual_vector(&self.retract(st, &dl, &dt), None);
            x[c] = -h;
            let (dl, dt) = self.split_step(&x);
            let rm = self.residual_vector(&self.retract(st, &dl, &dt), None);
            for i in 0..n0 {
                j[(i, c)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        j
    }
}
