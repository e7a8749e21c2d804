//! Touchable contact regions: rectangles on the object's faces, each with its own frame.

use super::object::BoxObject;
use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// A face of the box, named by its outward normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Face {
    /// Normal −x.
    #[serde(rename = "-x")]
    NegX,
    /// Normal +x.
    #[serde(rename = "+x")]
    PosX,
    /// Normal −y.
    #[serde(rename = "-y")]
    NegY,
    /// Normal +y.
    #[serde(rename = "+y")]
    PosY,
    /// Normal −z (the bottom; not touchable by default).
    #[serde(rename = "-z")]
    NegZ,
    /// Normal +z.
    #[serde(rename = "+z")]
    PosZ,
}

impl Face {
    /// The paper's touchable faces, in region order 1..=5.
    pub const DEFAULT_TOUCHABLE: [Face; 5] =
        [Face::NegX, Face::PosX, Face::NegY, Face::PosY, Face::PosZ];

    /// The face's name, as in scenario and plan files.
    pub fn name(self) -> &'static str {
        match self {
            Face::NegX => "-x",
            Face::PosX => "+x",
            Face::NegY => "-y",
            Face::PosY => "+y",
            Face::NegZ => "-z",
            Face::PosZ => "+z",
        }
    }

    /// Index of the normal's axis (0 = x, 1 = y, 2 = z) and its sign.
    fn axis_sign(self) -> (usize, f64) {
        match self {
            Face::NegX => (0, -1.0),
            Face::PosX => (0, 1.0),
            Face::NegY => (1, -1.0),
            Face::PosY => (1, 1.0),
            Face::NegZ => (2, -1.0),
            Face::PosZ => (2, 1.0),
        }
    }

    /// Outward unit normal and two unit tangents with t₁ × t₂ = n, in the object frame.
    pub fn frame(self) -> FaceFrame {
        let (axis, sign) = self.axis_sign();
        let normal = Vector3::ith(axis, sign);
        let t1 = Vector3::ith((axis + 1) % 3, 1.0);
        let t2 = normal.cross(&t1);
        FaceFrame {
            normal,
            tangents: [t1, t2],
        }
    }

    /// Half side lengths of the whole face along its two tangents [m].
    pub fn half_extent(self, object: &BoxObject) -> [f64; 2] {
        let (axis, _) = self.axis_sign();
        let h = object.half_extents();
        [h[(axis + 1) % 3], h[(axis + 2) % 3]]
    }
}

/// A touchable rectangle on a face of the object, in the object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Region number used in contact sequences (1-based; 0 means "no contact").
    pub id: usize,
    /// The face it lies on.
    pub face: Face,
    /// Centre of the rectangle [m].
    pub center: Point3<f64>,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Two unit tangents spanning the face, t₁ × t₂ = n.
    pub tangents: [Vector3<f64>; 2],
    /// Half side lengths along the tangents [m].
    pub half_size: [f64; 2],
}

/// A face's outward unit normal and its two unit tangents (t₁ × t₂ = n), object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceFrame {
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// t₁ and t₂.
    pub tangents: [Vector3<f64>; 2],
}

/// A point relative to a region: tangent coordinates about the centre [m] and distance along
/// the outward normal [m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionCoordinates {
    /// Coordinates along the two tangents.
    pub uv: Point2<f64>,
    /// Distance along the normal (positive outside).
    pub height: f64,
}

impl Region {
    /// The region centred on `face` with the given half sizes [m].
    pub fn on_face(id: usize, face: Face, object: &BoxObject, half_size: [f64; 2]) -> Self {
        let FaceFrame {
            normal: n,
            tangents: [t1, t2],
        } = face.frame();
        let (axis, _) = face.axis_sign();
        let center = Point3::from(n * object.half_extents()[axis]);
        Self {
            id,
            face,
            center,
            normal: n,
            tangents: [t1, t2],
            half_size,
        }
    }

    /// The paper's five regions (half-size 0.04 m on the 10 cm cube's non-bottom faces).
    pub fn defaults(object: &BoxObject, half_size: [f64; 2]) -> Vec<Region> {
        Face::DEFAULT_TOUCHABLE
            .iter()
            .enumerate()
            .map(|(i, &f)| Region::on_face(i + 1, f, object, half_size))
            .collect()
    }

    /// The point of the region at tangent coordinates `uv` [m], object frame.
    pub fn point(&self, uv: &Point2<f64>) -> Point3<f64> {
        self.center + self.tangents[0] * uv.x + self.tangents[1] * uv.y
    }

    /// Where a point is relative to the region.
    pub fn coordinates(&self, p: &Point3<f64>) -> RegionCoordinates {
        let d = p - self.center;
        RegionCoordinates {
            uv: Point2::new(d.dot(&self.tangents[0]), d.dot(&self.tangents[1])),
            height: d.dot(&self.normal),
        }
    }

    /// Whether an object-frame point lies on the region: within `tol` of the face plane and
    /// within the rectangle enlarged by `tol` [m].
    pub fn contains(&self, p: &Point3<f64>, tol: f64) -> bool {
        let RegionCoordinates { uv, height: h } = self.coordinates(p);
        h.abs() <= tol
            && uv.x.abs() <= self.half_size[0] + tol
            && uv.y.abs() <= self.half_size[1] + tol
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_right_handed_and_outward() {
        let cube = BoxObject::default();
        for r in Region::defaults(&cube, [0.04, 0.04]) {
            let [t1, t2] = r.tangents;
            assert!((t1.cross(&t2) - r.normal).norm() < 1e-15, "{:?}", r.face);
            assert!((r.center.coords.dot(&r.normal) - 0.05).abs() < 1e-15);
        }
    }

    #[test]
    fn containment() {
        let cube = BoxObject::default();
        let top = Region::on_face(5, Face::PosZ, &cube, [0.04, 0.04]);
        assert!(top.contains(&Point3::new(0.04, -0.04, 0.05), 1e-9));
        assert!(!top.contains(&Point3::new(0.041, 0.0, 0.05), 1e-9));
        assert!(!top.contains(&Point3::new(0.0, 0.0, 0.049), 1e-9));
        assert!(!top.contains(&Point3::new(0.0, 0.0, -0.05), 1e-9));
    }
}
