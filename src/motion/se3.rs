//! Exponential and logarithm maps of SO(3) and SE(3), written out in closed form.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// A twist ξ = (ρ, φ): linear part ρ [m] and rotation vector φ [rad], body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Twist {
    /// Linear part [m].
    pub rho: Vector3<f64>,
    /// Angular part (rotation vector) [rad].
    pub phi: Vector3<f64>,
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    v.cross_matrix()
}

/// The left Jacobian of SO(3), V(φ) = I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×².
fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = skew(phi);
    let (a, b) = if theta < 1e-6 {
        // Taylor series to O(θ⁴).
        let t2 = theta * theta;
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t2 = theta * theta;
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    };
    Matrix3::identity() + k * a + k * k * b
}

/// exp: twist → rigid transform.
pub fn exp(xi: &Twist) -> Isometry3<f64> {
    let r = UnitQuaternion::from_scaled_axis(xi.phi);
    let t = left_jacobian(&xi.phi) * xi.rho;
    Isometry3::from_parts(Translation3::from(t), r)
}

/// log: rigid transform → twist (rotation angle in [0, π]).
pub fn log(g: &Isometry3<f64>) -> Twist {
    let phi = g.rotation.scaled_axis();
    let v = left_jacobian(&phi);
    let rho = v.try_inverse().expect("V(φ) is invertible for |φ| ≤ π") * g.translation.vector;
    Twist { rho, phi }
}

/// The rotation angle between two orientations, ‖log(R̂ᵀR)‖ [rad].
pub fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_log_round_trip() {
        let xi = Twist {
            rho: Vector3::new(0.1, -0.2, 0.05),
            phi: Vector3::new(0.3, 1.1, -0.7),
        };
        let back = log(&exp(&xi));
        assert!((back.rho - xi.rho).norm() < 1e-12);
        assert!((back.phi - xi.phi).norm() < 1e-12);
    }

    #[test]
    fn pure_rotation_about_an_offset_axis_is_a_screw_through_it() {
        // Rotating about the y axis through (0.05, 0, -0.05) keeps that line fixed.
        let e = Vector3::new(0.05, 0.0, -0.05);
        let r = UnitQuaternion::from_scaled_axis(Vector3::y() * 0.7);
        let g = Isometry3::from_parts(Translation3::from(e - r * e), r);
        let xi = log(&g);
        for s in [0.1, 0.5, 0.9] {
            let gs = exp(&Twist {
                rho: xi.rho * s,
                phi: xi.phi * s,
            });
            let moved = gs * nalgebra::Point3::from(e);
            assert!((moved.coords - e).norm() < 1e-14);
        }
    }
}
