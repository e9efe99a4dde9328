//! What is drawn, as plain 3D geometry: built from a model at a configuration by a pure
//! function, so it can be tested without a window or a GPU.
//!
//! The drawing follows thesis Fig. 2.3 (§2.3.3: "rendering the joint axes and the common
//! normals between the joint axes") on the tree of §4.3: every joint axis is a line segment,
//! the common normal joins each pair of consecutive axes of a chain, links join the joints,
//! and every branch ends in its nail frame with the marker square.
//!
//! # Geometry
//! * **Joint location** of axis `i`: the foot, on axis `i`, of the common normal from the
//!   previous axis of its chain (thesis Fig. 2.3); for the first axis of the tree, its point
//!   nearest the base origin.
//! * **Axis segment**: the part of the axis spanning every foot on it (from the previous axis,
//!   to each following axis, and for a branch's last axis the point nearest the nail),
//!   extended by [`SceneStyle::axis_margin`] at both ends.
//! * **Common normals**: from the foot on axis `i` to the foot on axis `i+1`, for every
//!   consecutive pair of the common chain, and from the last common axis to the first axis of
//!   each branch. Intersecting axes give a zero-length normal; it is kept (so the counts are
//!   the chain's structure) and simply draws nothing. Axes closer than
//!   [`handsynth_kinematics::ANCHOR_PARALLEL_ANGLE`] to parallel use the normal through the
//!   previous joint's location ([`handsynth_kinematics::normal_feet`], the solver's rule too).
//! * **Links**: the polyline base origin → joint locations of the common chain, then for each
//!   branch from the last common joint location through its own to the nail.
//! * **Nail frame**: the nail pose's `x`, `y`, `z` axes, [`SceneStyle::frame_length`] long, and
//!   the marker square of side [`SceneStyle::marker_side`] in its `x`-`y` plane (the marker
//!   is glued flat on the nail, `z` out of it).

use handsynth_dualquat::{DualQuat, Line};
use handsynth_kinematics::{axes_at, fk_all, normal_feet, Task, TreeModel};
use nalgebra::Vector3;

use crate::Error;

/// Which chain of the tree a piece belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Chain {
    /// The common chain (for the hand: the wrist).
    Common,
    /// Branch `k` (model order).
    Branch(usize),
}

/// What a segment depicts; the renderer picks width, colour and dash from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SegmentKind {
    /// A joint axis.
    Axis,
    /// The common normal between two consecutive axes.
    CommonNormal,
    /// A link between joint locations (or to the nail).
    Link,
    /// The `x` (0), `y` (1) or `z` (2) axis of a nail frame computed by the model.
    NailAxis(u8),
    /// The `x`, `y` or `z` axis of a measured nail pose (from a task).
    MeasuredAxis(u8),
}

/// A 3D line segment (world mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Start.
    pub a: Vector3<f64>,
    /// End.
    pub b: Vector3<f64>,
    /// What it is.
    pub kind: SegmentKind,
    /// Which chain.
    pub chain: Chain,
}

/// A marker square: four corners in order around the square.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    /// Corners (world mm), counter-clockwise seen from the nail frame's `+z`.
    pub corners: [Vector3<f64>; 4],
    /// The branch.
    pub branch: usize,
    /// `true` for a measured pose, `false` for the model's.
    pub measured: bool,
}

/// A point with a name, shown when the pointer hovers near its projection.
#[derive(Clone, Debug, PartialEq)]
pub struct Anchor {
    /// Where (world mm).
    pub pos: Vector3<f64>,
    /// What is shown: `index / MCP-FE`, `thumb nail`, …
    pub label: String,
}

/// Sizes of the drawn pieces (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneStyle {
    /// How far an axis segment extends beyond its outermost feet.
    pub axis_margin: f64,
    /// Length of the drawn nail frame axes.
    pub frame_length: f64,
    /// Side of the marker square.
    pub marker_side: f64,
}

impl Default for SceneStyle {
    fn default() -> Self {
        Self {
            axis_margin: 8.0,
            frame_length: 10.0,
            marker_side: 8.0,
        }
    }
}

/// Geometry of one model (or one set of measured poses), ready to project.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// All line segments.
    pub segments: Vec<Segment>,
    /// Marker squares.
    pub markers: Vec<Marker>,
    /// Hover points: one per joint (at its location), one per nail.
    pub anchors: Vec<Anchor>,
}

impl Scene {
    /// The scene of `model` at joint angles `q` (global joint order, relative to the reference
    /// configuration). Errors when `q` does not have one angle per joint.
    pub fn from_model(model: &TreeModel, q: &[f64], style: &SceneStyle) -> Result<Self, Error> {
        if q.len() != model.dof() {
            return Err(Error::AngleCount {
                model: model.name.clone(),
                dof: model.dof(),
                given: q.len(),
            });
        }
        let axes = axes_at(model, q);
        let nails = fk_all(model, q);
        let nc = model.common.len();
        let names = model.qualified_joint_names();
        let chain_of = |i: usize| -> Chain {
            if i < nc {
                Chain::Common
            } else {
                let k = (0..model.n_branches())
                    .rev()
                    .find(|&k| model.branch_offset(k) <= i)
                    .unwrap_or(0);
                Chain::Branch(k)
            }
        };

        let mut scene = Scene::default();
        // Points each axis segment has to cover, and each joint's location.
        let mut cover: Vec<Vec<Vector3<f64>>> = vec![Vec::new(); model.dof()];
        let mut location: Vec<Vector3<f64>> = vec![Vector3::zeros(); model.dof()];
        let base = Vector3::zeros();

        for i in 0..nc {
            let prev = i.checked_sub(1);
            Self::connect(
                &axes,
                prev,
                i,
                Chain::Common,
                &mut cover,
                &mut location,
                &mut scene,
            );
        }
        #[allow(clippy::needless_range_loop)] // k indexes the model's branches and `nails` alike
        for k in 0..model.n_branches() {
            let off = model.branch_offset(k);
            for (j, i) in (off..off + model.branches[k].joints.len()).enumerate() {
                let prev = if j == 0 {
                    nc.checked_sub(1)
                } else {
                    Some(i - 1)
                };
                let chain = Chain::Branch(k);
                Self::connect(&axes, prev, i, chain, &mut cover, &mut location, &mut scene);
            }
            // The branch's last axis also reaches towards its nail.
            let last = model.chain_indices(k).last().copied();
            if let Some(last) = last {
                cover[last].push(axes[last].closest_point(&nails[k].translation()));
            }
        }

        // Axis segments.
        for (i, axis) in axes.iter().enumerate() {
            let p0 = axis.point();
            let d = *axis.direction();
            let ts = cover[i].iter().map(|c| (c - p0).dot(&d));
            let (lo, hi) = ts.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
                (lo.min(t), hi.max(t))
            });
            let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) };
            scene.segments.push(Segment {
                a: p0 + d * (lo - style.axis_margin),
                b: p0 + d * (hi + style.axis_margin),
                kind: SegmentKind::Axis,
                chain: chain_of(i),
            });
            scene.anchors.push(Anchor {
                pos: location[i],
                label: names[i].replacen('/', " / ", 1),
            });
        }

        // Links.
        let mut prev = base;
        for &loc in &location[..nc] {
            scene.segments.push(Segment {
                a: prev,
                b: loc,
                kind: SegmentKind::Link,
                chain: Chain::Common,
            });
            prev = loc;
        }
        let wrist_end = prev;
        for (k, nail) in nails.iter().enumerate() {
            let off = model.branch_offset(k);
            let mut prev = wrist_end;
            for &loc in &location[off..off + model.branches[k].joints.len()] {
                scene.segments.push(Segment {
                    a: prev,
                    b: loc,
                    kind: SegmentKind::Link,
                    chain: Chain::Branch(k),
                });
                prev = loc;
            }
            scene.segments.push(Segment {
                a: prev,
                b: nail.translation(),
                kind: SegmentKind::Link,
                chain: Chain::Branch(k),
            });
            scene.add_nail(nail, k, false, style);
            scene.anchors.push(Anchor {
                pos: nail.translation(),
                label: format!("{} nail", model.branches[k].name),
            });
        }
        Ok(scene)
    }

    /// The measured nail poses of `task` at `frame`, each drawn as a frame with its marker.
    /// `branch_index` maps the task's branch names to the branch numbers used for colours
    /// (normally the model's order); names it does not know get the task's own index.
    /// Returns the scene and the names of the branches not observed in that frame.
    pub fn measured(
        task: &Task,
        frame: usize,
        branch_index: impl Fn(&str) -> Option<usize>,
        style: &SceneStyle,
    ) -> (Self, Vec<String>) {
        let mut scene = Scene::default();
        let mut missing = Vec::new();
        for (t, (name, poses)) in task.branches.iter().zip(&task.poses).enumerate() {
            let k = branch_index(name).unwrap_or(t);
            match poses.get(frame).copied().flatten() {
                Some(pose) => {
                    scene.add_nail(&pose, k, true, style);
                    scene.anchors.push(Anchor {
                        pos: pose.translation(),
                        label: format!("{name} measured, frame {frame}"),
                    });
                }
                None => missing.push(name.clone()),
            }
        }
        (scene, missing)
    }

    /// Joins axis `i` to the axis before it in its chain (`prev`), or for the first axis of
    /// the tree to the base origin: records the feet on both axes, the joint location, and
    /// the common normal.
    fn connect(
        axes: &[Line],
        prev: Option<usize>,
        i: usize,
        chain: Chain,
        cover: &mut [Vec<Vector3<f64>>],
        location: &mut [Vector3<f64>],
        scene: &mut Scene,
    ) {
        match prev {
            None => {
                let foot = axes[i].closest_point(&Vector3::zeros());
                cover[i].push(foot);
                location[i] = foot;
            }
            Some(p) => {
                // Nearly parallel axes have no well-defined common normal (its feet run off to
                // infinity as the angle goes to zero); use the one through the previous joint.
                let (fp, fi) = normal_feet(&axes[p], &axes[i], &location[p]);
                cover[p].push(fp);
                cover[i].push(fi);
                location[i] = fi;
                scene.segments.push(Segment {
                    a: fp,
                    b: fi,
                    kind: SegmentKind::CommonNormal,
                    chain,
                });
            }
        }
    }

    fn add_nail(&mut self, pose: &DualQuat, k: usize, measured: bool, style: &SceneStyle) {
        let o = pose.translation();
        let r = pose.rotation();
        for (c, e) in [Vector3::x(), Vector3::y(), Vector3::z()]
            .iter()
            .enumerate()
        {
            let c = c as u8;
            self.segments.push(Segment {
                a: o,
                b: o + r.transform_vector(e) * style.frame_length,
                kind: if measured {
                    SegmentKind::MeasuredAxis(c)
                } else {
                    SegmentKind::NailAxis(c)
                },
                chain: Chain::Branch(k),
            });
        }
        let h = 0.5 * style.marker_side;
        let corner = |x: f64, y: f64| o + r.transform_vector(&Vector3::new(x, y, 0.0));
        self.markers.push(Marker {
            corners: [corner(-h, -h), corner(h, -h), corner(h, h), corner(-h, h)],
            branch: k,
            measured,
        });
    }

    /// Number of segments of a kind.
    pub fn count(&self, kind: SegmentKind) -> usize {
        self.segments.iter().filter(|s| s.kind == kind).count()
    }

    /// Every point of the scene (segment ends, marker corners).
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.segments
            .iter()
            .flat_map(|s| [s.a, s.b])
            .chain(self.markers.iter().flat_map(|m| m.corners))
    }
}

/// The bounding sphere (centre of the axis-aligned box, half its diagonal) of a set of points;
/// `None` when there are none or any is not finite.
pub fn bounds(points: impl IntoIterator<Item = Vector3<f64>>) -> Option<(Vector3<f64>, f64)> {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    let mut any = false;
    for p in points {
        if !p.iter().all(|c| c.is_finite()) {
            return None;
        }
        lo = lo.inf(&p);
        hi = hi.sup(&p);
        any = true;
    }
    any.then(|| ((lo + hi) * 0.5, (hi - lo).norm() * 0.5))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use handsynth_kinematics::{fk_all, nominal_hand, Branch, Joint};

    fn planar_two_link() -> TreeModel {
        // Two parallel z axes at x = 0 and x = 30, the nail at x = 50.
        let z = Vector3::z();
        TreeModel {
            name: "planar".into(),
            common: vec![],
            branches: vec![Branch {
                name: "finger".into(),
                joints: vec![
                    Joint::new("J1", Line::from_point_dir(&Vector3::zeros(), &z), -1.0, 1.0),
                    Joint::new(
                        "J2",
                        Line::from_point_dir(&Vector3::new(30.0, 0.0, 0.0), &z),
                        -1.0,
                        1.0,
                    ),
                ],
                tool: DualQuat::from_translation(&Vector3::new(50.0, 0.0, 0.0)),
            }],
        }
    }

    #[test]
    fn counts_follow_the_tree_structure_for_the_nominal_hand() {
        let hand = nominal_hand();
        let q = vec![0.0; hand.dof()];
        let s = Scene::from_model(&hand, &q, &SceneStyle::default()).unwrap();
        assert_eq!(hand.dof(), 26);
        assert_eq!(s.count(SegmentKind::Axis), 26);
        // 2 normals inside the wrist, then every finger joint's normal to its predecessor.
        assert_eq!(s.count(SegmentKind::CommonNormal), 2 + 23);
        // Base→3 wrist joints, then per finger (joints + 1 to the nail).
        assert_eq!(s.count(SegmentKind::Link), 3 + (23 + 5));
        for c in 0..3 {
            assert_eq!(s.count(SegmentKind::NailAxis(c)), 5);
        }
        assert_eq!(s.markers.len(), 5);
        assert_eq!(s.anchors.len(), 26 + 5);
        assert!(s.anchors.iter().any(|a| a.label == "index / MCP-FE"));
        assert!(s.anchors.iter().any(|a| a.label == "thumb nail"));
    }

    #[test]
    fn planar_chain_positions() {
        let m = planar_two_link();
        let st = SceneStyle::default();
        let s = Scene::from_model(&m, &[0.0, 0.0], &st).unwrap();
        let axes: Vec<_> = s
            .segments
            .iter()
            .filter(|g| g.kind == SegmentKind::Axis)
            .collect();
        // Axis 1 covers only its foot at the origin; axis 2 its foot from axis 1 and the
        // point nearest the nail, both at z = 0: each is ±margin around z = 0.
        assert_relative_eq!(axes[0].a, Vector3::new(0.0, 0.0, -8.0), epsilon = 1e-12);
        assert_relative_eq!(axes[0].b, Vector3::new(0.0, 0.0, 8.0), epsilon = 1e-12);
        assert_relative_eq!(axes[1].a, Vector3::new(30.0, 0.0, -8.0), epsilon = 1e-12);
        let n: Vec<_> = s
            .segments
            .iter()
            .filter(|g| g.kind == SegmentKind::CommonNormal)
            .collect();
        assert_eq!(n.len(), 1);
        assert_relative_eq!((n[0].b - n[0].a).norm(), 30.0, epsilon = 1e-12);
        let links: Vec<_> = s
            .segments
            .iter()
            .filter(|g| g.kind == SegmentKind::Link)
            .collect();
        assert_eq!(links.len(), 3);
        assert_relative_eq!(links[2].b, Vector3::new(50.0, 0.0, 0.0), epsilon = 1e-12);
        // Nail frame x axis points along +x, frame_length long.
        let nx = s
            .segments
            .iter()
            .find(|g| g.kind == SegmentKind::NailAxis(0))
            .unwrap();
        assert_relative_eq!(nx.b - nx.a, Vector3::new(10.0, 0.0, 0.0), epsilon = 1e-12);
        let side = (s.markers[0].corners[1] - s.markers[0].corners[0]).norm();
        assert_relative_eq!(side, st.marker_side, epsilon = 1e-12);

        // Bending the first joint by 90° carries the second axis and the nail round it.
        let s = Scene::from_model(&m, &[core::f64::consts::FRAC_PI_2, 0.0], &st).unwrap();
        let last_link = s
            .segments
            .iter()
            .filter(|g| g.kind == SegmentKind::Link)
            .nth(2)
            .unwrap();
        assert_relative_eq!(last_link.b, Vector3::new(0.0, 50.0, 0.0), epsilon = 1e-9);
    }

    #[test]
    fn normals_are_perpendicular_feet_on_both_axes_at_any_configuration() {
        let hand = nominal_hand();
        let q: Vec<f64> = hand
            .joints()
            .map(|j| 0.3 * j.lower + 0.7 * j.upper)
            .collect();
        let s = Scene::from_model(&hand, &q, &SceneStyle::default()).unwrap();
        let axes = axes_at(&hand, &q);
        let seg_axes: Vec<_> = s
            .segments
            .iter()
            .filter(|g| g.kind == SegmentKind::Axis)
            .collect();
        // Every axis segment lies on its axis.
        for (seg, ax) in seg_axes.iter().zip(&axes) {
            assert!(ax.distance_to_point(&seg.a) < 1e-9);
            assert!(ax.distance_to_point(&seg.b) < 1e-9);
        }
        // Every normal has one end on some axis and the other on another, and where it has
        // length it is perpendicular to both.
        for n in s
            .segments
            .iter()
            .filter(|g| g.kind == SegmentKind::CommonNormal)
        {
            let on: Vec<_> = axes
                .iter()
                .filter(|ax| ax.distance_to_point(&n.a) < 1e-9 || ax.distance_to_point(&n.b) < 1e-9)
                .collect();
            assert!(on.len() >= 2);
            let v = n.b - n.a;
            if v.norm() > 1e-6 {
                let touching: Vec<_> = axes
                    .iter()
                    .filter(|ax| {
                        ax.distance_to_point(&n.a) < 1e-9 || ax.distance_to_point(&n.b) < 1e-9
                    })
                    .filter(|ax| ax.direction().dot(&v).abs() < 1e-6 * v.norm())
                    .collect();
                assert!(touching.len() >= 2, "normal not perpendicular to two axes");
            }
        }
        // Links end at the nails the FK computes.
        let nails = fk_all(&hand, &q);
        for nail in &nails {
            assert!(s
                .segments
                .iter()
                .any(|g| g.kind == SegmentKind::Link && (g.b - nail.translation()).norm() < 1e-9));
        }
    }

    #[test]
    fn nearly_parallel_axes_keep_their_normal_near_the_joint() {
        // Second axis tilted by 1° from the first, 30 mm away: the exact common normal's feet
        // are ~1700 mm away along the axes; the drawn one stays at the joints.
        let mut m = planar_two_link();
        let tilted = Vector3::new(0.0, (1f64).to_radians().sin(), (1f64).to_radians().cos());
        m.branches[0].joints[1].axis = Line::from_point_dir(&Vector3::new(30.0, 0.0, 0.0), &tilted);
        let s = Scene::from_model(&m, &[0.0, 0.0], &SceneStyle::default()).unwrap();
        let n = s
            .segments
            .iter()
            .find(|g| g.kind == SegmentKind::CommonNormal)
            .unwrap();
        assert!(n.a.norm() < 1e-9, "{:?}", n.a);
        assert!(
            (n.b - Vector3::new(30.0, 0.0, 0.0)).norm() < 1e-9,
            "{:?}",
            n.b
        );
        for a in s.segments.iter().filter(|g| g.kind == SegmentKind::Axis) {
            assert!((a.b - a.a).norm() < 20.0);
        }
    }

    #[test]
    fn wrong_angle_count_is_an_error_not_a_panic() {
        let hand = nominal_hand();
        let e = Scene::from_model(&hand, &[0.0; 5], &SceneStyle::default()).unwrap_err();
        assert!(e.to_string().contains("26 joints"), "{e}");
    }

    #[test]
    fn measured_poses_and_missing_branches() {
        let hand = nominal_hand();
        let q = vec![0.0; hand.dof()];
        let nails = fk_all(&hand, &q);
        let mut task = Task::from_poses(
            vec!["index".into(), "thumb".into()],
            vec![vec![nails[0], nails[0]], vec![nails[4], nails[4]]],
        );
        task.poses[1][1] = None;
        let st = SceneStyle::default();
        let (s, missing) = Scene::measured(&task, 1, |n| hand.branch_index(n), &st);
        assert_eq!(missing, vec!["thumb".to_string()]);
        assert_eq!(s.markers.len(), 1);
        assert!(s.markers[0].measured);
        assert_eq!(s.count(SegmentKind::MeasuredAxis(2)), 1);
        let (s, missing) = Scene::measured(&task, 0, |n| hand.branch_index(n), &st);
        assert!(missing.is_empty());
        assert_eq!(s.markers[1].branch, 4);
        assert_relative_eq!(s.anchors[1].pos, nails[4].translation(), epsilon = 1e-12);
    }

    #[test]
    fn bounds_of_points() {
        let (c, r) = bounds([Vector3::new(-1.0, 0.0, 0.0), Vector3::new(3.0, 0.0, 0.0)]).unwrap();
        assert_relative_eq!(c, Vector3::new(1.0, 0.0, 0.0));
        assert_relative_eq!(r, 2.0);
        assert!(bounds(std::iter::empty()).is_none());
        assert!(bounds([Vector3::new(f64::NAN, 0.0, 0.0)]).is_none());
    }
}
