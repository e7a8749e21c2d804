//! Reads the serial-chain subset of URDF that the finger model uses (links, inertials,
//! collision spheres and cylinders, revolute and fixed joints).

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// Why a model file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be opened.
    #[error("{file}: cannot read the model file: {source}")]
    Io {
        /// The model file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("{file}: not valid XML: {message}")]
    Xml {
        /// The model file.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The XML is well formed but not a model dexplan can use.
    #[error("{file}: {element}: {reason}")]
    Invalid {
        /// The model file.
        file: PathBuf,
        /// The element or attribute at fault, e.g. `joint joint_2 / axis`.
        element: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// Collision geometry of a link, in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A sphere of the given radius [m].
    Sphere {
        /// Radius [m].
        radius: f64,
    },
    /// A cylinder along the local z axis [m].
    Cylinder {
        /// Radius [m].
        radius: f64,
        /// Length along z [m].
        length: f64,
    },
}

/// A collision shape placed in its link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// Placement of the shape in the link frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
}

/// A rigid link: mass properties and collision shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass in the link frame [m].
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, link axes [kg·m²].
    pub inertia: Matrix3<f64>,
    /// Collision shapes.
    pub collisions: Vec<Collision>,
}

/// Joint type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis`, within limits.
    Revolute,
    /// Rigid attachment.
    Fixed,
}

/// A joint between a parent and a child link.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Revolute or fixed.
    pub kind: JointKind,
    /// Index of the parent link in [`UrdfModel::links`].
    pub parent: usize,
    /// Index of the child link in [`UrdfModel::links`].
    pub child: usize,
    /// Child joint frame in the parent link frame at zero angle.
    pub origin: Isometry3<f64>,
    /// Unit rotation axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Lower and upper limits [rad] (zero for fixed joints).
    pub limits: (f64, f64),
    /// Effort limit [N·m].
    pub effort: f64,
}

/// A serial chain read from URDF: `links[0]` is the root, `joints[i]` connects
/// `links[i]` to `links[i + 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfModel {
    /// Robot name.
    pub name: String,
    /// Links from the root to the end of the chain.
    pub links: Vec<Link>,
    /// Joints in chain order.
    pub joints: Vec<Joint>,
}

/// The finger model that ships with dexplan (`assets/finger.urdf`).
pub const BUILTIN_FINGER_URDF: &str = include_str!("../../assets/finger.urdf");

/// Name used in errors for the built-in model.
pub const BUILTIN_FINGER_NAME: &str = "assets/finger.urdf";

impl UrdfModel {
    /// Reads a model file from disk.
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// The built-in finger model.
    pub fn builtin_finger() -> Self {
        Self::parse(BUILTIN_FINGER_URDF, Path::new(BUILTIN_FINGER_NAME))
            .expect("the built-in finger model is valid (checked by a unit test)")
    }

    /// Parses URDF text; `file` is only used in error messages.
    pub fn parse(text: &str, file: &Path) -> Result<Self, ModelError> {
        let doc = roxmltree::Document::parse(text).map_err(|e| ModelError::Xml {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        let invalid = |element: &str, reason: String| ModelError::Invalid {
            file: file.to_path_buf(),
            element: element.to_string(),
            reason,
        };
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(invalid("robot", "the root element must be <robot>".into()));
        }
        let mut links = Vec::new();
        for node in robot.children().filter(|n| n.has_tag_name("link")) {
            links.push(parse_link(node, &invalid)?);
        }
        let mut raw_joints = Vec::new();
        for node in robot.children().filter(|n| n.has_tag_name("joint")) {
            raw_joints.push(parse_joint(node, &links, &invalid)?);
        }
        // Order the chain from the root: the one link that is nobody's child.
        let root = (0..links.len())
            .find(|&i| raw_joints.iter().all(|j| j.child != i))
            .ok_or_else(|| invalid("robot", "no root link (the joints form a loop)".into()))?;
        let mut order = vec![root];
        let mut joints = Vec::new();
        while let Some(joint) = raw_joints
            .iter()
            .find(|j| j.parent == *order.last().unwrap())
        {
            if raw_joints
                .iter()
                .filter(|j| j.parent == joint.parent)
                .count()
                > 1
            {
                return Err(invalid(
                    &format!("link {}", links[joint.parent].name),
                    "has more than one child: only serial chains are supported".into(),
                ));
            }
            order.push(joint.child);
            joints.push(joint.clone());
        }
        if order.len() != links.len() {
            return Err(invalid(
                "robot",
                "the links do not form a single serial chain".into(),
            ));
        }
        let name = robot.attribute("name").unwrap_or("robot").to_string();
        let links: Vec<Link> = order.iter().map(|&i| links[i].clone()).collect();
        let joints = joints
            .into_iter()
            .enumerate()
            .map(|(i, j)| Joint {
                parent: i,
                child: i + 1,
                ..j
            })
            .collect();
        Ok(Self {
            name,
            links,
            joints,
        })
    }
}

fn parse_link(
    node: roxmltree::Node,
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<Link, ModelError> {
    let name = node
        .attribute("name")
        .ok_or_else(|| invalid("link", "missing attribute `name`".into()))?
        .to_string();
    let what = format!("link {name}");
    let mut link = Link {
        name,
        mass: 0.0,
        com: Vector3::zeros(),
        inertia: Matrix3::zeros(),
        collisions: Vec::new(),
    };
    if let Some(inertial) = child(node, "inertial") {
        link.com = origin_of(inertial, &what, invalid)?.translation.vector;
        let mass = child(inertial, "mass")
            .ok_or_else(|| invalid(&what, "<inertial> without <mass>".into()))?;
        link.mass = number(mass, "value", &what, invalid)?;
        if !(MIN_MASS..=MAX_MASS).contains(&link.mass) {
            return Err(invalid(
                &what,
                format!("mass {} is outside {MIN_MASS}..={MAX_MASS} kg", link.mass),
            ));
        }
        let i = child(inertial, "inertia")
            .ok_or_else(|| invalid(&what, "<inertial> without <inertia>".into()))?;
        let get = |a: &str| number(i, a, &what, invalid);
        let (ixx, ixy, ixz) = (get("ixx")?, get("ixy")?, get("ixz")?);
        let (iyy, iyz, izz) = (get("iyy")?, get("iyz")?, get("izz")?);
        link.inertia = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        if let Some(why) = inertia_problem(&link.inertia) {
            return Err(invalid(&what, format!("<inertia>: {why}")));
        }
    }
    for col in node.children().filter(|n| n.has_tag_name("collision")) {
        let origin = origin_of(col, &what, invalid)?;
        let geom = child(col, "geometry")
            .and_then(|g| g.children().find(|n| n.is_element()))
            .ok_or_else(|| invalid(&what, "<collision> without <geometry>".into()))?;
        let geometry = match geom.tag_name().name() {
            "sphere" => Geometry::Sphere {
                radius: positive_number(geom, "radius", &what, invalid)?,
            },
            "cylinder" => Geometry::Cylinder {
                radius: positive_number(geom, "radius", &what, invalid)?,
                length: positive_number(geom, "length", &what, invalid)?,
            },
            other => {
                return Err(invalid(
                    &what,
                    format!("collision geometry <{other}> is not supported (sphere, cylinder)"),
                ));
            }
        };
        link.collisions.push(Collision { origin, geometry });
    }
    Ok(link)
}

fn parse_joint(
    node: roxmltree::Node,
    links: &[Link],
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<Joint, ModelError> {
    let name = node
        .attribute("name")
        .ok_or_else(|| invalid("joint", "missing attribute `name`".into()))?
        .to_string();
    let what = format!("joint {name}");
    let kind = match node.attribute("type") {
        Some("revolute") => JointKind::Revolute,
        Some("fixed") => JointKind::Fixed,
        other => {
            return Err(invalid(
                &what,
                format!("type {other:?} is not supported (revolute, fixed)"),
            ));
        }
    };
    let link_ref = |tag: &str| -> Result<usize, ModelError> {
        let link_name = child(node, tag)
            .and_then(|n| n.attribute("link"))
            .ok_or_else(|| invalid(&what, format!("missing <{tag} link=...>")))?;
        links
            .iter()
            .position(|l| l.name == link_name)
            .ok_or_else(|| invalid(&what, format!("<{tag}> names unknown link `{link_name}`")))
    };
    let (parent, child_link) = (link_ref("parent")?, link_ref("child")?);
    let origin = origin_of(node, &what, invalid)?;
    let (axis, limits, effort) = match kind {
        JointKind::Fixed => (Vector3::z(), (0.0, 0.0), 0.0),
        JointKind::Revolute => {
            let axis_node =
                child(node, "axis").ok_or_else(|| invalid(&what, "missing <axis>".into()))?;
            let axis = vector(axis_node, "xyz", &what, invalid)?;
            if !(1e-6..=1e6).contains(&axis.norm()) {
                return Err(invalid(
                    &what,
                    format!(
                        "<axis> `xyz` = {:?}: its length must be in 1e-6..=1e6",
                        [axis.x, axis.y, axis.z]
                    ),
                ));
            }
            let limit =
                child(node, "limit").ok_or_else(|| invalid(&what, "missing <limit>".into()))?;
            let lower = bounded(limit, "lower", MAX_ANGLE, &what, invalid)?;
            let upper = bounded(limit, "upper", MAX_ANGLE, &what, invalid)?;
            if lower >= upper {
                return Err(invalid(
                    &what,
                    format!("<limit> lower {lower} must be below upper {upper}"),
                ));
            }
            let effort = number(limit, "effort", &what, invalid)?;
            if !(0.0..=MAX_EFFORT).contains(&effort) {
                return Err(invalid(
                    &what,
                    format!("effort {effort} is outside 0..={MAX_EFFORT} N·m"),
                ));
            }
            (axis.normalize(), (lower, upper), effort)
        }
    };
    Ok(Joint {
        name,
        kind,
        parent,
        child: child_link,
        origin,
        axis,
        limits,
        effort,
    })
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|n| n.has_tag_name(tag))
}

fn number(
    node: roxmltree::Node,
    attr: &str,
    what: &str,
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<f64, ModelError> {
    let text = node.attribute(attr).ok_or_else(|| {
        invalid(
            what,
            format!("<{}> missing attribute `{attr}`", node.tag_name().name()),
        )
    })?;
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| invalid(what, format!("`{attr}` = {text:?} is not a number")))?;
    if !v.is_finite() {
        return Err(invalid(what, format!("`{attr}` = {text:?} is not finite")));
    }
    Ok(v)
}

/// A size: a finite number from [`MIN_LENGTH`] to [`MAX_LENGTH`].
fn positive_number(
    node: roxmltree::Node,
    attr: &str,
    what: &str,
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<f64, ModelError> {
    let v = number(node, attr, what, invalid)?;
    if !(MIN_LENGTH..=MAX_LENGTH).contains(&v) {
        let tag = node.tag_name().name();
        return Err(invalid(
            what,
            format!("<{tag}> `{attr}` = {v} is outside {MIN_LENGTH}..={MAX_LENGTH} m"),
        ));
    }
    Ok(v)
}

/// A finite number of magnitude at most `max`.
fn bounded(
    node: roxmltree::Node,
    attr: &str,
    max: f64,
    what: &str,
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<f64, ModelError> {
    let v = number(node, attr, what, invalid)?;
    if v.abs() > max {
        let tag = node.tag_name().name();
        return Err(invalid(
            what,
            format!("<{tag}> `{attr}` = {v} is outside ±{max}"),
        ));
    }
    Ok(v)
}

/// Lightest and heaviest link [kg].
const MIN_MASS: f64 = 1e-6;
const MAX_MASS: f64 = 1e3;
/// Smallest size [m].
const MIN_LENGTH: f64 = 1e-5;
/// Largest size, and largest offset of an origin along an axis [m].
const MAX_LENGTH: f64 = 10.0;
/// Largest joint limit and origin angle [rad].
const MAX_ANGLE: f64 = 1e3;
/// Largest joint effort [N·m].
const MAX_EFFORT: f64 = 1e6;
/// Largest principal moment of inertia [kg·m²].
const MAX_INERTIA: f64 = 1e3;

/// Why a link inertia cannot be a rigid body's: it must be positive definite, its principal
/// moments at most [`MAX_INERTIA`] and each at most the sum of the other two (a body's mass
/// distribution allows nothing else; MuJoCo refuses such links too).
fn inertia_problem(inertia: &Matrix3<f64>) -> Option<String> {
    let mut m = inertia.symmetric_eigenvalues();
    m.as_mut_slice().sort_by(f64::total_cmp);
    let (a, b, c) = (m[0], m[1], m[2]);
    if a <= 0.0 {
        return Some(format!(
            "principal moments {a:e}, {b:e}, {c:e}: not positive definite"
        ));
    }
    if c > MAX_INERTIA {
        return Some(format!(
            "principal moment {c:e} is above {MAX_INERTIA} kg·m²"
        ));
    }
    if a + b < c * (1.0 - 1e-9) {
        return Some(format!(
            "principal moments {a:e} + {b:e} < {c:e}: no mass distribution has them"
        ));
    }
    None
}

fn vector(
    node: roxmltree::Node,
    attr: &str,
    what: &str,
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<Vector3<f64>, ModelError> {
    let text = node.attribute(attr).unwrap_or("0 0 0");
    let parts: Result<Vec<f64>, _> = text.split_whitespace().map(str::parse::<f64>).collect();
    match parts {
        Ok(p) if p.len() == 3 && p.iter().all(|x| x.is_finite()) => {
            Ok(Vector3::new(p[0], p[1], p[2]))
        }
        _ => Err(invalid(
            what,
            format!("`{attr}` = {text:?} must be three finite numbers"),
        )),
    }
}

fn origin_of(
    node: roxmltree::Node,
    what: &str,
    invalid: &dyn Fn(&str, String) -> ModelError,
) -> Result<Isometry3<f64>, ModelError> {
    let Some(origin) = child(node, "origin") else {
        return Ok(Isometry3::identity());
    };
    let xyz = vector(origin, "xyz", what, invalid)?;
    let rpy = vector(origin, "rpy", what, invalid)?;
    for (attr, v, max) in [("xyz", xyz, MAX_LENGTH), ("rpy", rpy, MAX_ANGLE)] {
        if v.amax() > max {
            return Err(invalid(
                what,
                format!(
                    "<origin> `{attr}` = {:?} is outside ±{max}",
                    [v.x, v.y, v.z]
                ),
            ));
        }
    }
    Ok(Isometry3::from_parts(
        Translation3::from(xyz),
        UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_finger_is_a_three_joint_chain() {
        let m = UrdfModel::builtin_finger();
        let revolute: Vec<_> = m
            .joints
            .iter()
            .filter(|j| j.kind == JointKind::Revolute)
            .collect();
        assert_eq!(revolute.len(), 3);
        assert_eq!(revolute[0].axis, Vector3::new(-1.0, 0.0, 0.0));
        assert_eq!(m.links.first().unwrap().name, "base_link");
        assert_eq!(m.links.last().unwrap().name, "tip_link");
    }

    #[test]
    fn broken_model_names_the_element() {
        let text = r#"<robot name="r"><link name="a"/><link name="b"/>
            <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 1"/></joint></robot>"#;
        let err = UrdfModel::parse(text, Path::new("x.urdf")).unwrap_err();
        assert!(err.to_string().contains("joint j"), "{err}");
        assert!(err.to_string().contains("limit"), "{err}");
    }

    /// The built-in finger with one piece of its text replaced.
    fn builtin_with(from: &str, to: &str) -> Result<UrdfModel, ModelError> {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/finger.urdf"),
        )
        .unwrap();
        assert!(text.contains(from), "the built-in model has {from:?}");
        UrdfModel::parse(&text.replacen(from, to, 1), Path::new("x.urdf"))
    }

    #[test]
    fn unphysical_sizes_inertias_and_efforts_are_refused() {
        // Each was accepted before: a negative cylinder panicked inside parry3d, the others
        // went on to MuJoCo's compiler (which refuses the inertia, the axis and the limits
        // without naming the file) or to IK (an origin 1e308 away made infinite errors).
        let cases = [
            ("radius=\"", "radius=\"-", "outside 0.00001..=10 m"),
            (
                "length=\"0.16\"",
                "length=\"5e-324\"",
                "outside 0.00001..=10 m",
            ),
            ("ixx=\"", "ixx=\"-", "not positive definite"),
            (
                "izz=\"2.5e-6\"",
                "izz=\"1e-4\"",
                "no mass distribution has them",
            ),
            ("effort=\"", "effort=\"-", "outside 0..=1000000"),
            ("xyz=\"0 1 0\"", "xyz=\"0 1e-9 0\"", "its length must be in"),
            (
                "lower=\"-1.5708\" upper=\"1.5708\"",
                "lower=\"1.5708\" upper=\"1.5708\"",
                "must be below upper",
            ),
            (
                "<origin xyz=\"0 0 0\"",
                "<origin xyz=\"-1e308 0 0\"",
                "outside ±10",
            ),
            (
                "<mass value=\"0.1\"",
                "<mass value=\"1e6\"",
                "outside 0.000001..=1000 kg",
            ),
        ];
        for (from, to, says) in cases {
            let err = builtin_with(from, to).expect_err(to).to_string();
            assert!(err.contains(says) && err.contains("x.urdf"), "{to}: {err}");
        }
    }
}
