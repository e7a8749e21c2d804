//! The rigid box-shaped object: geometry, mass, inertia and friction, and its kinematic state.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// A rigid box manipulated by the fingers; its frame sits at the centre of mass with axes
/// along the box edges.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxObject {
    /// Side lengths along the object's x, y, z axes [m].
    pub size: Vector3<f64>,
    /// Mass [kg].
    pub mass: f64,
    /// Inertia about the centre of mass in the object frame [kg·m²].
    pub inertia: Matrix3<f64>,
    /// Finger–object friction coefficient μ.
    pub mu: f64,
}

impl BoxObject {
    /// A solid box of uniform density: I = m/12 · diag(b² + c², a² + c², a² + b²).
    pub fn solid(size: Vector3<f64>, mass: f64, mu: f64) -> Self {
        Self {
            size,
            mass,
            inertia: solid_box_inertia(&size, mass),
            mu,
        }
    }

    /// Half side lengths [m].
    pub fn half_extents(&self) -> Vector3<f64> {
        self.size / 2.0
    }

    /// The 8 vertices in the object frame [m], vertex i has signs from bits 0, 1, 2 of i.
    pub fn vertices(&self) -> [Point3<f64>; 8] {
        let h = self.half_extents();
        std::array::from_fn(|i| {
            let s = |bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
            Point3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
        })
    }

    /// The height of the lowest corner at `pose` [m].
    pub fn lowest_z(&self, pose: &Isometry3<f64>) -> f64 {
        self.vertices()
            .iter()
            .map(|v| (pose * v).z)
            .fold(f64::INFINITY, f64::min)
    }

    /// Inertia in world axes for the given pose: R I Rᵀ [kg·m²].
    pub fn inertia_world(&self, pose: &Isometry3<f64>) -> Matrix3<f64> {
        let r = pose.rotation.to_rotation_matrix();
        r.matrix() * self.inertia * r.matrix().transpose()
    }

    /// Whether a point given in the object frame lies strictly inside the box shrunk by
    /// `margin` on every side [m].
    pub fn contains(&self, p: &Point3<f64>, margin: f64) -> bool {
        let h = self.half_extents();
        (0..3).all(|i| p[i].abs() < h[i] - margin)
    }
}

impl Default for BoxObject {
    /// The paper's cube: 10 cm side, 0.5 kg, μ = 0.8 (I = m a²/6 = 8.33e-4 kg·m²).
    fn default() -> Self {
        Self::solid(Vector3::repeat(0.1), 0.5, 0.8)
    }
}

/// Inertia of a solid box about its centre [kg·m²].
pub fn solid_box_inertia(size: &Vector3<f64>, mass: f64) -> Matrix3<f64> {
    let (a2, b2, c2) = (size.x * size.x, size.y * size.y, size.z * size.z);
    Matrix3::from_diagonal(&Vector3::new(b2 + c2, a2 + c2, a2 + b2)) * (mass / 12.0)
}

/// Pose, twist and acceleration of a rigid body; velocities are of the centre of mass, all in
/// world axes.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyState {
    /// Pose of the object frame in the world.
    pub pose: Isometry3<f64>,
    /// Linear velocity of the centre of mass [m/s].
    pub velocity: Vector3<f64>,
    /// Angular velocity [rad/s].
    pub angular_velocity: Vector3<f64>,
    /// Linear acceleration of the centre of mass [m/s²].
    pub acceleration: Vector3<f64>,
    /// Angular acceleration [rad/s²].
    pub angular_acceleration: Vector3<f64>,
}

impl BodyState {
    /// A body at rest at `pose`.
    pub fn at_rest(pose: Isometry3<f64>) -> Self {
        Self {
            pose,
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
        }
    }

    /// Whether velocity and acceleration are all zero (within `eps`).
    pub fn is_static(&self, eps: f64) -> bool {
        [
            self.velocity,
            self.angular_velocity,
            self.acceleration,
            self.angular_acceleration,
        ]
        .iter()
        .all(|v| v.norm() <= eps)
    }

    /// World velocity of a point fixed to the body, given relative to the centre in world axes.
    pub fn point_velocity(&self, r: &Vector3<f64>) -> Vector3<f64> {
        self.velocity + self.angular_velocity.cross(r)
    }

    /// World acceleration of a point fixed to the body: a + α × r + ω × (ω × r).
    pub fn point_acceleration(&self, r: &Vector3<f64>) -> Vector3<f64> {
        let w = self.angular_velocity;
        self.acceleration + self.angular_acceleration.cross(r) + w.cross(&w.cross(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_cube_inertia() {
        let c = BoxObject::default();
        let expected = 0.5 * 0.1 * 0.1 / 6.0;
        for i in 0..3 {
            assert!((c.inertia[(i, i)] - expected).abs() < 1e-15);
        }
        assert!((expected - 8.333e-4).abs() < 1e-6);
    }

    #[test]
    fn vertices_are_the_corners() {
        let v = BoxObject::default().vertices();
        assert_eq!(v[0], Point3::new(-0.05, -0.05, -0.05));
        assert_eq!(v[7], Point3::new(0.05, 0.05, 0.05));
    }
}
