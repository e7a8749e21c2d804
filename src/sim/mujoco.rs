//! The MuJoCo backend (feature `mujoco`, mujoco-rs 7.0.0 on libmujoco 3.17.0), built from the
//! MJCF that [`super::mjcf`] generates from the scene: joint torques are written to
//! `qfrc_applied` (generalised forces of the hinges), the object is a free joint, the step is
//! `[sim] dt` (1 ms). Friction and solver settings: see [`super::mjcf::scene_mjcf`].

use super::mjcf::{finger_joint_name, finger_tip_name, scene_mjcf};
use super::{
    ContactBody, JointState, ObjectState, Scene, SimContact, SimError, SimSettings, Simulator,
};
use crate::world::JointAngles;
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use std::sync::Arc;

/// Where a joint's coordinates sit in `qpos` and its velocities in `qvel`.
#[derive(Debug, Clone, Copy)]
struct JointAddress {
    qpos: usize,
    dof: usize,
}

/// A MuJoCo model and its data.
pub struct MujocoSim {
    data: MjData<Arc<MjModel>>,
    dt: f64,
    /// Each finger's three hinges.
    hinges: Vec<[JointAddress; 3]>,
    /// Body id of each finger's tip.
    tips: Vec<usize>,
    /// The object's free joint.
    object: JointAddress,
    object_geom: usize,
    ground_geom: usize,
    /// The finger each geom id belongs to (`None`: the object's or the ground's), for contact
    /// reports.
    finger_of_geom: Vec<Option<usize>>,
}

impl MujocoSim {
    /// Compiles the scene's MJCF.
    pub fn new(scene: &Scene, settings: &SimSettings) -> Result<Self, SimError> {
        let xml = scene_mjcf(scene, settings);
        let model = Arc::new(MjModel::from_xml_string(&xml).map_err(SimError::Compile)?);
        let id = |kind: MjtObjBase, name: &str| {
            model
                .name_to_id(kind, name)
                .ok_or_else(|| SimError::MissingName(name.to_string()))
        };
        let joint = |name: &str| {
            let j = id(MjtObjBase::mjOBJ_JOINT, name)?;
            Ok::<_, SimError>(JointAddress {
                qpos: model.jnt_qposadr()[j] as usize,
                dof: model.jnt_dofadr()[j] as usize,
            })
        };
        let mut hinges = Vec::new();
        let mut tips = Vec::new();
        for c in 0..scene.fingers.len() {
            let mut h = [JointAddress { qpos: 0, dof: 0 }; 3];
            for (k, slot) in h.iter_mut().enumerate() {
                *slot = joint(&finger_joint_name(c, k))?;
            }
            hinges.push(h);
            tips.push(id(MjtObjBase::mjOBJ_BODY, &finger_tip_name(c))?);
        }
        Ok(Self {
            object: joint("object")?,
            object_geom: id(MjtObjBase::mjOBJ_GEOM, "object")?,
            ground_geom: id(MjtObjBase::mjOBJ_GEOM, "ground")?,
            finger_of_geom: finger_of_geom(&model, scene.fingers.len()),
            data: MjData::new(model),
            dt: settings.dt,
            hinges,
            tips,
        })
    }
}

/// The finger (of `fingers`) each geom of `model` belongs to, by its body's `f{c}_` name.
fn finger_of_geom(model: &MjModel, fingers: usize) -> Vec<Option<usize>> {
    model
        .geom_bodyid()
        .iter()
        .map(|&b| {
            let name = model
                .id_to_name(MjtObjBase::mjOBJ_BODY, b as usize)
                .unwrap_or_default();
            (0..fingers).find(|c| name.starts_with(&format!("f{c}_")))
        })
        .collect()
}

impl Simulator for MujocoSim {
    fn name(&self) -> &'static str {
        "mujoco"
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    fn reset(&mut self, object: &Isometry3<f64>, fingers: &[JointAngles]) {
        self.data.reset();
        let qa = self.object.qpos;
        let t = object.translation.vector;
        let q = object.rotation;
        let qpos = self.data.qpos_mut();
        qpos[qa..qa + 7].copy_from_slice(&[t.x, t.y, t.z, q.w, q.i, q.j, q.k]);
        for (h, q) in self.hinges.iter().zip(fingers) {
            for (k, adr) in h.iter().enumerate() {
                qpos[adr.qpos] = q[k];
            }
        }
        self.data.forward();
    }

    fn set_joint_torques(&mut self, torques: &[Vector3<f64>]) {
        let frc = self.data.qfrc_applied_mut();
        for (h, tau) in self.hinges.iter().zip(torques) {
            for (k, adr) in h.iter().enumerate() {
                frc[adr.dof] = tau[k];
            }
        }
    }

    fn step(&mut self) {
        self.data.step();
    }

    fn object(&self) -> ObjectState {
        let (qa, va) = (self.object.qpos, self.object.dof);
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let rot = UnitQuaternion::from_quaternion(Quaternion::new(
            qpos[qa + 3],
            qpos[qa + 4],
            qpos[qa + 5],
            qpos[qa + 6],
        ));
        // A free joint's angular velocity is in the body frame.
        let w_local = Vector3::new(qvel[va + 3], qvel[va + 4], qvel[va + 5]);
        ObjectState {
            pose: Isometry3::from_parts(
                Translation3::new(qpos[qa], qpos[qa + 1], qpos[qa + 2]),
                rot,
            ),
            velocity: Vector3::new(qvel[va], qvel[va + 1], qvel[va + 2]),
            angular_velocity: rot * w_local,
        }
    }

    fn finger(&self, c: usize) -> JointState {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let h = &self.hinges[c];
        JointState {
            q: JointAngles::from_fn(|k, _| qpos[h[k].qpos]),
            qd: Vector3::from_fn(|k, _| qvel[h[k].dof]),
        }
    }

    fn tip(&self, c: usize) -> Point3<f64> {
        let p = self.data.xpos()[self.tips[c]];
        Point3::new(p[0], p[1], p[2])
    }

    fn contacts(&self) -> Vec<SimContact> {
        let mut out = Vec::new();
        for (i, con) in self.data.contact().iter().enumerate() {
            let (g1, g2) = (con.geom[0] as usize, con.geom[1] as usize);
            let other = if g1 == self.object_geom {
                g2
            } else if g2 == self.object_geom {
                g1
            } else {
                continue;
            };
            let with = if other == self.ground_geom {
                ContactBody::Ground
            } else if let Some(c) = self.finger_of_geom.get(other).copied().flatten() {
                ContactBody::Finger(c)
            } else {
                continue;
            };
            // Contact frame rows: normal (from geom 1 to geom 2), then tangents; the force is
            // what geom 1 exerts on geom 2 along the normal, then along the tangents.
            let f = self.data.contact_force(i);
            let frame = Matrix3::from_row_slice(&con.frame);
            let normal = Vector3::new(frame[(0, 0)], frame[(0, 1)], frame[(0, 2)]);
            let sign = if g2 == self.object_geom { 1.0 } else { -1.0 };
            out.push(SimContact {
                with,
                point: Point3::new(con.pos[0], con.pos[1], con.pos[2]),
                force: normal * (f[0] * sign),
                friction: f[1].hypot(f[2]),
            });
        }
        out
    }
}
