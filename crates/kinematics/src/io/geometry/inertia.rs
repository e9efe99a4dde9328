//! Mass properties of the primitive solids at a uniform density, and their sum over a body.

use nalgebra::{Matrix3, Vector3};

use super::{Inertial, Shape, Solid};

/// Mass (kg), centre (mm) and inertia about that centre (kg·m², body axes) of one solid.
pub fn solid_inertial(shape: &Shape, density_kg_m3: f64) -> Inertial {
    use std::f64::consts::PI;
    let mm = 1e-3;
    match shape {
        Shape::Capsule { from, to, radius } => {
            let r = radius * mm;
            let d = to - from;
            let h = d.norm() * mm;
            let mc = density_kg_m3 * PI * r * r * h;
            let ms = density_kg_m3 * 4.0 / 3.0 * PI * r.powi(3);
            let izz = mc * r * r / 2.0 + ms * 2.0 * r * r / 5.0;
            let ixx = mc * (r * r / 4.0 + h * h / 12.0)
                + ms * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
            let u = if d.norm() > 0.0 {
                d.normalize()
            } else {
                Vector3::z()
            };
            let uu = u * u.transpose();
            Inertial {
                mass: mc + ms,
                com: 0.5 * (from + to),
                inertia: (Matrix3::identity() - uu) * ixx + uu * izz,
            }
        }
        Shape::Sphere { center, radius } => {
            let r = radius * mm;
            let m = density_kg_m3 * 4.0 / 3.0 * PI * r.powi(3);
            Inertial {
                mass: m,
                com: *center,
                inertia: Matrix3::identity() * (0.4 * m * r * r),
            }
        }
        Shape::Box {
            center,
            rotation,
            half,
        } => {
            let s = 2.0 * half * mm;
            let m = density_kg_m3 * s.x * s.y * s.z;
            let d = Matrix3::from_diagonal(&Vector3::new(
                m * (s.y * s.y + s.z * s.z) / 12.0,
                m * (s.x * s.x + s.z * s.z) / 12.0,
                m * (s.x * s.x + s.y * s.y) / 12.0,
            ));
            let r = rotation.to_rotation_matrix();
            Inertial {
                mass: m,
                com: *center,
                inertia: r.matrix() * d * r.matrix().transpose(),
            }
        }
    }
}

/// The solids' combined mass properties (parallel axis theorem).
pub fn inertial_of(solids: &[Solid], density_kg_m3: f64) -> Inertial {
    let parts: Vec<Inertial> = solids
        .iter()
        .map(|s| solid_inertial(&s.shape, density_kg_m3))
        .collect();
    let mass: f64 = parts.iter().map(|p| p.mass).sum();
    if mass <= 0.0 {
        return Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        };
    }
    let com = parts.iter().map(|p| p.com * p.mass).sum::<Vector3<f64>>() / mass;
    let inertia = parts
        .iter()
        .map(|p| {
            let c = (p.com - com) * 1e-3;
            p.inertia + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * p.mass
        })
        .sum();
    Inertial { mass, com, inertia }
}
