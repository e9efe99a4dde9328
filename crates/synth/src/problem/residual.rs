//! The residual blocks of the design equations: one branch in one relative frame, its
//! weight, and the derivatives by the angles and by the axes (the module's top comment
//! gives the residual and its Jacobian).

use handsynth_dualquat::nalgebra::{Matrix6, Vector3};
use handsynth_dualquat::{exp_revolute, DualQuat};

use super::{Axis, Block, Problem, State};

impl Problem {
    /// The 6 residuals of branch `k` in relative frame `f`, with derivatives when `jac`.
    pub(crate) fn block(&self, st: &State, f: usize, k: usize, jac: bool) -> Option<Block> {
        self.block_at(&st.axes, &st.angles[f], f, k, jac, jac)
    }

    /// [`Problem::block`] at explicit axes and angles `th` of relative frame `f`; `jac`: the
    /// angle derivatives, `axis_jac`: the axis derivatives too. The block's weight
    /// ([`Problem::set_weights`]) is applied.
    pub(crate) fn block_at(
        &self,
        axes: &[Axis],
        th: &[f64],
        f: usize,
        k: usize,
        jac: bool,
        axis_jac: bool,
    ) -> Option<Block> {
        let mut b = self.unweighted_block_at(axes, th, f, k, jac, axis_jac)?;
        if let Some(w) = self.weight(k, f) {
            let mul = |x: &mut [f64; 6]| {
                let y = w * handsynth_dualquat::nalgebra::Vector6::from_column_slice(x);
                x.copy_from_slice(y.as_slice());
            };
            mul(&mut b.r);
            b.jt.iter_mut().for_each(mul);
            for c in &mut b.jl {
                c.iter_mut().for_each(mul);
            }
        }
        Some(b)
    }

    /// The weight of block `(k, f)`, `None` for the identity.
    pub(crate) fn weight(&self, k: usize, f: usize) -> Option<&Matrix6<f64>> {
        self.weights
            .get(k)
            .and_then(|b| b.get(f))
            .and_then(Option::as_ref)
    }

    /// The block without its weight: residuals in mm and `ℓ`-scaled rad.
    pub(crate) fn unweighted_block_at(
        &self,
        axes: &[Axis],
        th: &[f64],
        f: usize,
        k: usize,
        jac: bool,
        axis_jac: bool,
    ) -> Option<Block> {
        let ti = self.tj_inv[k][f]?;
        if !self.active[k] {
            return None;
        }
        let chain = &self.chains[k];
        let n = chain.len();
        if !jac {
            // The residual alone: the product, without the prefixes the derivatives need.
            let mut e = ti;
            for &i in chain {
                e = e * exp_revolute(&axes[i].line(), th[i]);
            }
            return Some(Block {
                r: self.residual_of(&(e * self.t1[k])),
                jt: Vec::new(),
                jl: Vec::new(),
            });
        }
        let mut lines = Vec::with_capacity(n);
        let mut exps = Vec::with_capacity(n);
        for &i in chain {
            let l = axes[i].line();
            exps.push(exp_revolute(&l, th[i]));
            lines.push(l);
        }
        let mut prefix = Vec::with_capacity(n + 1);
        prefix.push(ti);
        for e in &exps {
            let last = *prefix.last().unwrap_or(&ti);
            prefix.push(last * *e);
        }
        let e_full = prefix[n] * self.t1[k];
        let sigma = if e_full.real.w < 0.0 { -1.0 } else { 1.0 };
        let ell = self.rot_scale;
        let rc = e_full.real.conjugate();
        let roll = if self.ignore_roll { 0.0 } else { 1.0 };
        let r = self.residual_of(&e_full);
        let d_res = |de: DualQuat| -> [f64; 6] {
            let t = (de.dual * rc + e_full.dual * de.real.conjugate()) * 2.0;
            [
                2.0 * ell * sigma * de.real.i,
                2.0 * ell * sigma * de.real.j,
                2.0 * ell * sigma * de.real.k * roll,
                t.i,
                t.j,
                t.k,
            ]
        };
        // The angle derivatives: `∂E/∂θ_c = ½ ŝ_c E` with `ŝ_c = P_c s_c P_c*` the joint's
        // line carried by the prefix `P_c` (the thesis's screw in the data frame), so, with
        // `E = r + ε d` and `ŝ_c = (l, m)`, the rotation part's derivative is `½ (w l + l × v)`
        // (`r = (w, v)`) and the translation's `m + l × t` (`t` the translation of `E`): the
        // same as `d_res(P_c ½ s_c exp_c S_c)` (the suffix `S_c`) without the products.
        let (w_e, v_e) = (
            e_full.real.w,
            Vector3::new(e_full.real.i, e_full.real.j, e_full.real.k),
        );
        let t_e = e_full.translation();
        let jt: Vec<[f64; 6]> = (0..n)
            .map(|c| {
                let sc = prefix[c].transform_line(&lines[c]);
                let (l, m) = (sc.direction(), sc.moment());
                let rot = (l * w_e + l.cross(&v_e)) * (ell * sigma);
                let tr = m + l.cross(&t_e);
                [rot.x, rot.y, rot.z * roll, tr.x, tr.y, tr.z]
            })
            .collect();
        // The axis derivatives need the suffixes `S_c · T_1`, built from the distal end.
        let mut jl = Vec::new();
        if axis_jac {
            jl = vec![[[0.0; 6]; 4]; n];
            let mut right = self.t1[k];
            for c in (0..n).rev() {
                let i = chain[c];
                if self.free[i] {
                    let sn = (0.5 * th[i]).sin();
                    for (a, dl) in axes[i].tangent_lines().iter().enumerate() {
                        jl[c][a] = d_res(prefix[c] * dl.scale(sn) * right);
                    }
                }
                right = exps[c] * right;
            }
        }
        Some(Block { r, jt, jl })
    }

    /// The residual of a block whose error displacement (model times measured inverse) is
    /// `e`: `2ℓσ` times the rotation's vector part (σ the sign that picks the cover nearest
    /// the identity), then the translation `2 e_ε ẽ`.
    fn residual_of(&self, e: &DualQuat) -> [f64; 6] {
        let sigma = if e.real.w < 0.0 { -1.0 } else { 1.0 };
        let s = 2.0 * self.rot_scale * sigma;
        let tr = e.dual * e.real.conjugate() * 2.0;
        let roll = if self.ignore_roll { 0.0 } else { 1.0 };
        [
            s * e.real.i,
            s * e.real.j,
            s * e.real.k * roll,
            tr.i,
            tr.j,
            tr.k,
        ]
    }
}
