//! MJCF for the scene, generated from the same task data and URDF model the kinematics and the
//! Rapier backend use (one source of truth): the ground plane, the object on a free joint, and
//! each finger as a chain of bodies with hinge joints, inertials, cylinders and the tip sphere.
//!
//! Contacts are listed as explicit `<pair>`s (all geoms have contype = conaffinity = 0), so
//! object–ground gets exactly μₑ and object–finger exactly μ (MuJoCo's default would take the
//! larger of the two geoms' coefficients); fingers touch the object only, as in Rapier.

use super::{Scene, SimSettings};
use crate::world::Finger;
use crate::world::urdf::{Geometry, Joint, JointKind, Link};
use nalgebra::{Isometry3, UnitQuaternion};
use std::fmt::Write;

/// Names the backend looks bodies and joints up by.
pub fn finger_joint_name(c: usize, k: usize) -> String {
    format!("f{c}_j{k}")
}

/// Name of finger c's tip body.
pub fn finger_tip_name(c: usize) -> String {
    format!("f{c}_tip")
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{} {} {} {}", q.w, q.i, q.j, q.k)
}

fn pos(p: &Isometry3<f64>) -> String {
    let t = p.translation.vector;
    format!("{} {} {}", t.x, t.y, t.z)
}

/// A contact pair of the object with another geom and its sliding friction.
struct Pair {
    geom: String,
    mu: f64,
}

/// MJCF text being written, and the contact pairs to list at its end.
struct Mjcf {
    s: String,
    pairs: Vec<Pair>,
}

/// The scene as MJCF text. Solver settings: elliptic friction cones with `impratio` 10 (so
/// sticking contacts hold, as the plans assume) and 10 no-slip iterations (MuJoCo's soft
/// friction lets a contact inside its cone creep: a fingertip that should stick and roll over
/// the face slid instead, 10 of the 15 mm it rolls in Rapier on the rotating primitive, and
/// the turn ended 7° short; with the no-slip pass 2.5°), the implicit-fast integrator, Newton solver,
/// `timestep` from the settings; contact softness `solref = "0.002 1"` (stiff, critically
/// damped at a 2 ms time constant, twice the step).
pub fn scene_mjcf(scene: &Scene, settings: &SimSettings) -> String {
    let mut m = Mjcf {
        s: String::new(),
        pairs: Vec::new(),
    };
    m.header(settings);
    let _ = writeln!(m.s, "  <worldbody>");
    m.ground_and_object(scene);
    for (c, finger) in scene.fingers.iter().enumerate() {
        m.finger(c, finger, scene.object.mu);
    }
    let _ = writeln!(m.s, "  </worldbody>");
    m.contacts();
    let _ = writeln!(m.s, "</mujoco>");
    flush_subnormals(&m.s)
}

/// `xml` with every subnormal number in an attribute value written as 0: MuJoCo's parser
/// refuses them (a range error of strtod), and they are zero for any physical purpose.
fn flush_subnormals(xml: &str) -> String {
    let mut out = String::with_capacity(xml.len());
    for (k, piece) in xml.split('"').enumerate() {
        if k > 0 {
            out.push('"');
        }
        if k % 2 == 0 {
            out.push_str(piece);
            continue;
        }
        let words: Vec<&str> = piece
            .split(' ')
            .map(|w| match w.parse::<f64>() {
                Ok(v) if v.is_subnormal() => "0",
                _ => w,
            })
            .collect();
        out.push_str(&words.join(" "));
    }
    out
}

impl Mjcf {
    /// The model's opening, compiler, solver options and geom defaults.
    fn header(&mut self, settings: &SimSettings) {
        let s = &mut self.s;
        let _ = writeln!(s, "<mujoco model=\"dexplan\">");
        let _ = writeln!(s, "  <compiler angle=\"radian\"/>");
        let _ = writeln!(
            s,
            "  <option timestep=\"{}\" gravity=\"0 0 -9.81\" integrator=\"implicitfast\" cone=\"elliptic\" impratio=\"10\" solver=\"Newton\" iterations=\"50\" noslip_iterations=\"10\"/>",
            settings.dt
        );
        let _ = writeln!(
            s,
            "  <default><geom contype=\"0\" conaffinity=\"0\" condim=\"3\" solref=\"0.002 1\"/></default>"
        );
    }

    /// The ground plane and the object on its free joint, paired with friction μₑ.
    fn ground_and_object(&mut self, scene: &Scene) {
        let s = &mut self.s;
        let o = &scene.object;
        let h = o.half_extents();
        let i = &o.inertia;
        let _ = writeln!(
            s,
            "    <geom name=\"ground\" type=\"plane\" size=\"5 5 0.1\" pos=\"0 0 {}\"/>",
            scene.ground.height
        );
        let _ = writeln!(
            s,
            "    <body name=\"object\" pos=\"{}\" quat=\"{}\">",
            pos(&scene.start),
            quat(&scene.start.rotation)
        );
        let _ = writeln!(s, "      <freejoint name=\"object\"/>");
        let _ = writeln!(
            s,
            "      <inertial pos=\"0 0 0\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            o.mass,
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)]
        );
        let _ = writeln!(
            s,
            "      <geom name=\"object\" type=\"box\" size=\"{} {} {}\" mass=\"0\"/>",
            h.x, h.y, h.z
        );
        let _ = writeln!(s, "    </body>");
        self.pairs.push(Pair {
            geom: "ground".to_string(),
            mu: scene.ground.mu,
        });
    }

    /// Finger c: its base body, then one nested body per joint; its geoms paired with the
    /// object at friction `mu`.
    fn finger(&mut self, c: usize, finger: &Finger, mu: f64) {
        let model = &finger.model;
        let _ = writeln!(
            self.s,
            "    <body name=\"f{c}_base\" pos=\"{}\" quat=\"{}\">",
            pos(&finger.base),
            quat(&finger.base.rotation)
        );
        let mut hinge = 0;
        for (j, joint) in model.joints.iter().enumerate() {
            let link = &model.links[joint.child];
            let is_tip = j + 1 == model.joints.len();
            let name = if is_tip {
                finger_tip_name(c)
            } else {
                format!("f{c}_{}", link.name)
            };
            let indent = "  ".repeat(j + 3);
            self.open_body(&indent, &name, joint);
            if joint.kind == JointKind::Revolute {
                self.hinge(&indent, &finger_joint_name(c, hinge), joint);
                hinge += 1;
            }
            self.inertial(&indent, link);
            self.geoms(
                &indent,
                &name,
                link,
                is_tip.then_some(finger.tip_radius),
                mu,
            );
        }
        for d in (1..=model.joints.len()).rev() {
            let _ = writeln!(self.s, "{}</body>", "  ".repeat(d + 2));
        }
        let _ = writeln!(self.s, "    </body>");
    }

    /// Opens the body of a joint's child link.
    fn open_body(&mut self, indent: &str, name: &str, joint: &Joint) {
        let _ = writeln!(
            self.s,
            "{indent}<body name=\"{name}\" pos=\"{}\" quat=\"{}\">",
            pos(&joint.origin),
            quat(&joint.origin.rotation)
        );
    }

    /// A revolute joint as a hinge with its limits, no damping and no armature.
    fn hinge(&mut self, indent: &str, name: &str, joint: &Joint) {
        let a = joint.axis;
        let _ = writeln!(
            self.s,
            "{indent}  <joint name=\"{name}\" type=\"hinge\" axis=\"{} {} {}\" range=\"{} {}\" limited=\"true\" damping=\"0\" armature=\"0\"/>",
            a.x, a.y, a.z, joint.limits.0, joint.limits.1
        );
    }

    /// A link's mass properties; mass and principal moments are floored at 1e-6 kg and
    /// 1e-9 kg·m², as MuJoCo refuses a moving body without them.
    fn inertial(&mut self, indent: &str, link: &Link) {
        let li = &link.inertia;
        let _ = writeln!(
            self.s,
            "{indent}  <inertial pos=\"{} {} {}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            link.com.x,
            link.com.y,
            link.com.z,
            link.mass.max(1e-6),
            li[(0, 0)].max(1e-9),
            li[(1, 1)].max(1e-9),
            li[(2, 2)].max(1e-9),
            li[(0, 1)],
            li[(0, 2)],
            li[(1, 2)]
        );
    }

    /// A link's collision shapes, named `{body}_g{n}`, each paired with the object at
    /// friction `mu`; `tip_radius` replaces a tip link's sphere radius.
    fn geoms(&mut self, indent: &str, body: &str, link: &Link, tip_radius: Option<f64>, mu: f64) {
        for (g, col) in link.collisions.iter().enumerate() {
            let geom = format!("{body}_g{g}");
            let shape = match col.geometry {
                Geometry::Sphere { radius } => {
                    format!("type=\"sphere\" size=\"{}\"", tip_radius.unwrap_or(radius))
                }
                Geometry::Cylinder { radius, length } => {
                    format!("type=\"cylinder\" size=\"{radius} {}\"", length / 2.0)
                }
            };
            let _ = writeln!(
                self.s,
                "{indent}  <geom name=\"{geom}\" {shape} pos=\"{}\" quat=\"{}\" mass=\"0\"/>",
                pos(&col.origin),
                quat(&col.origin.rotation)
            );
            self.pairs.push(Pair { geom, mu });
        }
    }

    /// The explicit contact pairs (see the module docs).
    fn contacts(&mut self) {
        let _ = writeln!(self.s, "  <contact>");
        for p in &self.pairs {
            let _ = writeln!(
                self.s,
                "    <pair geom1=\"object\" geom2=\"{}\" friction=\"{1} {1} 0.005 0.0001 0.0001\"/>",
                p.geom, p.mu
            );
        }
        let _ = writeln!(self.s, "  </contact>");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scene_is_well_formed_xml_with_every_joint() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let path = dir.join("scenarios/primitives/S.toml");
        let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
        let xml = scene_mjcf(&Scene::of(&task), &SimSettings::default());
        let doc = roxmltree::Document::parse(&xml).expect("well-formed");
        let hinges = doc
            .descendants()
            .filter(|n| n.has_tag_name("joint") && n.attribute("type") == Some("hinge"))
            .count();
        assert_eq!(hinges, 6);
        assert_eq!(
            doc.descendants().filter(|n| n.has_tag_name("pair")).count(),
            1 + 2 * 3
        );
        assert!(
            doc.descendants()
                .any(|n| n.attribute("name") == Some("f1_tip"))
        );
    }

    #[test]
    fn subnormal_numbers_are_written_as_zero_and_nothing_else_changes() {
        let xml = "<a b=\"5e-324 1e-300 0.5\" name=\"f0_j2\" c=\"-2.2e-310\"/>";
        assert_eq!(
            flush_subnormals(xml),
            "<a b=\"0 1e-300 0.5\" name=\"f0_j2\" c=\"0\"/>"
        );
    }
}
