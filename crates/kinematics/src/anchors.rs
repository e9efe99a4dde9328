//! Anchor points: where on each joint axis to place its point, so that the axes of a tree
//! read as a linkage (for the solver's line charts, the variability prior's links, and
//! drawings).

use handsynth_dualquat::nalgebra::Vector3;
use handsynth_dualquat::Line;

use crate::fk::{axes_at, fk_all};
use crate::TreeModel;

/// Two consecutive axes of a chain within this angle (rad) of parallel have no well-defined
/// common normal: [`anchors`] then takes the point nearest the next joint's anchor instead.
pub const ANCHOR_PARALLEL_ANGLE: f64 = 0.1;

/// The feet of the common normal of `a` and `b` (on `a`, on `b`). When the two are within
/// [`ANCHOR_PARALLEL_ANGLE`] of parallel the exact feet run off towards infinity, so the foot
/// on `a` is its point nearest `near` and the foot on `b` the point of `b` nearest that.
pub fn normal_feet(a: &Line, b: &Line, near: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    if a.angle_to(b) > ANCHOR_PARALLEL_ANGLE {
        a.common_normal(b)
    } else {
        let fa = a.closest_point(near);
        (fa, b.closest_point(&fa))
    }
}

/// Anchor points for the axes of `model` at configuration `q` (global joint order): for each
/// joint, the foot on its axis of the common normal with the next axis of its chain; the
/// point of its axis nearest the next joint's anchor when the two axes are within
/// [`ANCHOR_PARALLEL_ANGLE`] of parallel; and for the last joint of a chain, the point
/// nearest the chain's tool (the nail). A joint shared by several branches (the common
/// chain) takes its anchor from the first branch. Walked from each tool toward the base, so
/// every fallback uses the anchor just found.
// `k` indexes both the tools and the model's chains.
#[allow(clippy::needless_range_loop)]
pub fn anchors(model: &TreeModel, q: &[f64]) -> Vec<Vector3<f64>> {
    let axes = axes_at(model, q);
    let tools = fk_all(model, q);
    let mut out: Vec<Option<Vector3<f64>>> = vec![None; model.dof()];
    for k in 0..model.n_branches() {
        let chain = model.chain_indices(k);
        let mut next_anchor = tools[k].translation();
        for c in (0..chain.len()).rev() {
            let i = chain[c];
            let a = &axes[i];
            let p = if c + 1 < chain.len() {
                normal_feet(a, &axes[chain[c + 1]], &next_anchor).0
            } else {
                a.closest_point(&next_anchor)
            };
            if out[i].is_none() {
                out[i] = Some(p);
            }
            next_anchor = p;
        }
    }
    out.into_iter().map(Option::unwrap_or_default).collect()
}
