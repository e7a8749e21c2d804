//! The rerun archetypes a recording logs, as lists of components with rerun's names: points,
//! arrows, boxes, line strips, rigid transforms, scalars and view coordinates.

use super::rrd::{Component, Values};

/// A colour from sRGB bytes and linear alpha, packed as rerun does (0xRRGGBBAA).
pub const fn rgba(r: u8, g: u8, b: u8, a: u8) -> u32 {
    ((r as u32) << 24) | ((g as u32) << 16) | ((b as u32) << 8) | a as u32
}

/// An opaque colour.
pub const fn rgb(r: u8, g: u8, b: u8) -> u32 {
    rgba(r, g, b, 255)
}

/// One component of `archetype`.
fn component(
    archetype: &'static str,
    field: &'static str,
    component_type: &'static str,
    values: Values,
) -> Component {
    Component {
        archetype,
        field,
        component_type,
        values,
    }
}

/// `Points3D`: points of one radius [m], in one colour if given.
pub fn points(positions: Vec<[f32; 3]>, radius: f32, color: Option<u32>) -> Vec<Component> {
    let mut c = vec![
        component(
            "Points3D",
            "positions",
            "Position3D",
            Values::F32x3(positions),
        ),
        component("Points3D", "radii", "Radius", Values::F32(vec![radius])),
    ];
    if let Some(color) = color {
        c.push(component(
            "Points3D",
            "colors",
            "Color",
            Values::U32(vec![color]),
        ));
    }
    c
}

/// `Arrows3D`: arrows `vectors` from `origins`, in one colour.
pub fn arrows(vectors: Vec<[f32; 3]>, origins: Vec<[f32; 3]>, color: u32) -> Vec<Component> {
    vec![
        component("Arrows3D", "vectors", "Vector3D", Values::F32x3(vectors)),
        component("Arrows3D", "origins", "Position3D", Values::F32x3(origins)),
        component("Arrows3D", "colors", "Color", Values::U32(vec![color])),
    ]
}

/// `Boxes3D`: one box of half sizes `half_size` [m] at `center` (the entity's origin if none),
/// in one colour, drawn solid or as edges.
pub fn cuboid(
    center: Option<[f32; 3]>,
    half_size: [f32; 3],
    color: u32,
    solid: bool,
) -> Vec<Component> {
    let mut c = vec![
        component(
            "Boxes3D",
            "half_sizes",
            "HalfSize3D",
            Values::F32x3(vec![half_size]),
        ),
        component("Boxes3D", "colors", "Color", Values::U32(vec![color])),
    ];
    if let Some(center) = center {
        c.push(component(
            "Boxes3D",
            "centers",
            "Translation3D",
            Values::F32x3(vec![center]),
        ));
    }
    if solid {
        // rerun's `FillMode::Solid`.
        c.push(component(
            "Boxes3D",
            "fill_mode",
            "FillMode",
            Values::U8(vec![3]),
        ));
    }
    c
}

/// `LineStrips3D`: polylines of one radius [m].
pub fn strips(strips: Vec<Vec<[f32; 3]>>, radius: f32) -> Vec<Component> {
    vec![
        component(
            "LineStrips3D",
            "strips",
            "LineStrip3D",
            Values::Strips(strips),
        ),
        component("LineStrips3D", "radii", "Radius", Values::F32(vec![radius])),
    ]
}

/// `Transform3D`: a translation [m] and a rotation quaternion (x, y, z, w).
pub fn transform(translation: [f32; 3], quaternion_xyzw: [f32; 4]) -> Vec<Component> {
    vec![
        component(
            "Transform3D",
            "translation",
            "Translation3D",
            Values::F32x3(vec![translation]),
        ),
        component(
            "Transform3D",
            "quaternion",
            "RotationQuat",
            Values::F32x4(vec![quaternion_xyzw]),
        ),
    ]
}

/// `Scalars`: one value, plotted over time.
pub fn scalar(value: f64) -> Vec<Component> {
    vec![component(
        "Scalars",
        "scalars",
        "Scalar",
        Values::F64(vec![value]),
    )]
}

/// `ViewCoordinates`: x right, y forward, z up (rerun's `RIGHT_HAND_Z_UP`).
pub fn right_hand_z_up() -> Vec<Component> {
    // rerun's `ViewDir`: Up = 1, Right = 3, Forward = 5.
    vec![component(
        "ViewCoordinates",
        "xyz",
        "ViewCoordinates",
        Values::U8x3(vec![[3, 5, 1]]),
    )]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_pack_red_first() {
        assert_eq!(rgb(0x12, 0x34, 0x56), 0x123456ff);
        assert_eq!(rgba(1, 2, 3, 4), 0x01020304);
    }
}
