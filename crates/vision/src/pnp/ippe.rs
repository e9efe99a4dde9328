//! IPPE for a square (Collins & Bartoli [1] of the module docs), written from the paper's
//! equations: the homography's Jacobian at the square's centre determines the rotation up to
//! a reflection of the plane normal about the line of sight, giving the two planar minima.

use nalgebra::{
    Matrix2, Matrix3, Point2, SMatrix, SVector, Unit, UnitQuaternion, Vector2, Vector3,
};

/// The homography `H` (`H[2][2] = 1`) mapping the unit square `(±1, ±1)` in corner order to
/// the normalised image points. `None` when degenerate.
fn square_homography(img: &[Point2<f64>; 4]) -> Option<Matrix3<f64>> {
    let model = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for (i, ((x, y), u)) in model.iter().zip(img).enumerate() {
        let (x, y) = (*x, *y);
        let r = 2 * i;
        a.row_mut(r)
            .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u.x * x, -u.x * y]);
        b[r] = u.x;
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -u.y * x, -u.y * y]);
        b[r + 1] = u.y;
    }
    let h = a.lu().solve(&b)?;
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    m.iter().all(|v| v.is_finite()).then_some(m)
}

/// The rotation taking the z axis onto the ray through `(p, q, 1)`.
fn ray_rotation(p: f64, q: f64) -> Matrix3<f64> {
    let s = Vector3::new(p, q, 1.0).normalize();
    UnitQuaternion::rotation_between(&Vector3::z(), &s)
        .or_else(|| {
            Unit::try_new(Vector3::x(), 0.0)
                .map(|ax| UnitQuaternion::from_axis_angle(&ax, std::f64::consts::PI))
        })
        .map(|q| q.to_rotation_matrix().into_inner())
        .unwrap_or_else(Matrix3::identity)
}

/// The two IPPE rotations from the Jacobian `j` of the (model→normalised image) homography
/// at the model origin and that origin's image `v`. `None` when degenerate.
pub(crate) fn ippe_rotations(j: &Matrix2<f64>, v: Vector2<f64>) -> Option<[Matrix3<f64>; 2]> {
    let rv = ray_rotation(v.x, v.y);
    // B = [I | −v] Rv restricted to its first two columns.
    let b = Matrix2::new(
        rv[(0, 0)] - v.x * rv[(2, 0)],
        rv[(0, 1)] - v.x * rv[(2, 1)],
        rv[(1, 0)] - v.y * rv[(2, 0)],
        rv[(1, 1)] - v.y * rv[(2, 1)],
    );
    let a = b.try_inverse()? * j;
    // Largest singular value of A.
    let ata = a * a.transpose();
    let (p, q, r) = (ata[(0, 0)], ata[(0, 1)], ata[(1, 1)]);
    let gamma2 = 0.5 * (p + r + ((p - r) * (p - r) + 4.0 * q * q).sqrt());
    if !gamma2.is_finite() || gamma2 <= f64::EPSILON {
        return None;
    }
    let rt = a / gamma2.sqrt();
    let b0 = (1.0 - rt[(0, 0)].powi(2) - rt[(1, 0)].powi(2))
        .max(0.0)
        .sqrt();
    let mut b1 = (1.0 - rt[(0, 1)].powi(2) - rt[(1, 1)].powi(2))
        .max(0.0)
        .sqrt();
    // Orthogonal first two columns: r00 r01 + r10 r11 + b0 b1 = 0.
    if -(rt[(0, 0)] * rt[(0, 1)] + rt[(1, 0)] * rt[(1, 1)]) < 0.0 {
        b1 = -b1;
    }
    let build = |s: f64| {
        let c0 = Vector3::new(rt[(0, 0)], rt[(1, 0)], s * b0);
        let c1 = Vector3::new(rt[(0, 1)], rt[(1, 1)], s * b1);
        let c2 = c0.cross(&c1);
        rv * Matrix3::from_columns(&[c0, c1, c2])
    };
    Some([build(1.0), build(-1.0)])
}

/// Least-squares translation for a known rotation (the algebraic image error, linear in `t`).
pub(crate) fn translation_for(
    model: &[Vector3<f64>],
    img: &[Point2<f64>],
    r: &Matrix3<f64>,
) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for (p, u) in model.iter().zip(img) {
        let rp = r * p;
        for (row, rhs) in [
            (Vector3::new(1.0, 0.0, -u.x), u.x * rp.z - rp.x),
            (Vector3::new(0.0, 1.0, -u.y), u.y * rp.z - rp.y),
        ] {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    ata.cholesky().map(|c| c.solve(&atb))
}

/// Both IPPE poses `(R, t)` of a square of side `side_mm` (unrefined).
pub(crate) fn ippe_square(
    img: &[Point2<f64>; 4],
    side_mm: f64,
) -> Option<[(Matrix3<f64>, Vector3<f64>); 2]> {
    let h = square_homography(img)?;
    let half = 0.5 * side_mm;
    // Jacobian at the origin of u(x) = (H [x/half, y/half, 1]) dehomogenised.
    let v = Vector2::new(h[(0, 2)], h[(1, 2)]);
    let j = Matrix2::new(
        h[(0, 0)] - v.x * h[(2, 0)],
        h[(0, 1)] - v.x * h[(2, 1)],
        h[(1, 0)] - v.y * h[(2, 0)],
        h[(1, 1)] - v.y * h[(2, 1)],
    ) / half;
    let rs = ippe_rotations(&j, v)?;
    let model = super::square_corners(side_mm);
    let t0 = translation_for(&model, img, &rs[0])?;
    let t1 = translation_for(&model, img, &rs[1])?;
    Some([(rs[0], t0), (rs[1], t1)])
}
