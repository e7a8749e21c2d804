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

/// A MuJoCo model and its data.
pub struct MujocoSim {
    data: MjData<Arc<MjModel>>,
    dt: f64,
    /// Addresses of each finger's three hinges in qpos and qvel.
    hinges: Vec<[(usize, usize); 3]>,
    /// Body id of each finger's tip.
    tips: Vec<usize>,
    /// qpos / qvel address of the object's free joint.
    object: (usize, usize),
    object_geom: usize,
    ground_geom: usize,
    /// Geom id → finger index, for contact reports.
    finger_geoms: Vec<(usize, usize)>,
}

impl MujocoSim {
    /// Compiles the scene's MJCF.
    pub fn new(scene: &Scene, settings: &SimSettings) -> Result<Self, SimError> {
        let err = |reason: String| SimError::Scene {
            backend: "mujoco",
            reason,
        };
        let xml = scene_mjcf(scene, settings);
        let model = Arc::new(MjModel::from_xml_string(&xml).map_err(|e| err(e.to_string()))?);
        let id = |kind: MjtObjBase, name: &str| {
            model
                .name_to_id(kind, name)
                .ok_or_else(|| err(format!("no {name} in the compiled model")))
        };
        let joint_adr = |j: usize| {
            (
                model.jnt_qposadr()[j] as usize,
                model.jnt_dofadr()[j] as usize,
            )
        };
        let mut hinges = Vec::new();
        let mut tips = Vec::new();
        let mut finger_geoms = Vec::new();
        for c in 0..scene.fingers.len() {
            let mut h = [(0, 0); 3];
            for (k, slot) in h.iter_mut().enumerate() {
                *slot = joint_adr(id(MjtObjBase::mjOBJ_JOINT, &finger_joint_name(c, k))?);
            }
            hinges.push(h);
            tips.push(id(MjtObjBase::mjOBJ_BODY, &finger_tip_name(c))?);
        }
        let object = joint_adr(id(MjtObjBase::mjOBJ_JOINT, "object")?);
        let object_geom = id(MjtObjBase::mjOBJ_GEOM, "object")?;
        let ground_geom = id(MjtObjBase::mjOBJ_GEOM, "ground")?;
        let body_of_geom = model.geom_bodyid().to_vec();
        for (g, &b) in body_of_geom.iter().enumerate() {
            for (c, _) in scene.fingers.iter().enumerate() {
                let name = model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, b as usize)
                    .unwrap_or_default();
                if name.starts_with(&format!("f{c}_")) {
                    finger_geoms.push((g, c));
                }
            }
        }
        let data = MjData::new(model.clone());
        Ok(Self {
            data,
            dt: settings.dt,
            hinges,
            tips,
            object,
            object_geom,
            ground_geom,
            finger_geoms,
        })
    }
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
        let (qa, _) = self.object;
        let t = object.translation.vector;
        let q = object.rotation;
        let qpos = self.data.qpos_mut();
        qpos[qa..qa + 7].copy_from_slice(&[t.x, t.y, t.z, q.w, q.i, q.j, q.k]);
        for (h, q) in self.hinges.iter().zip(fingers) {
            for (k, (adr, _)) in h.iter().enumerate() {
                qpos[*adr] = q[k];
            }
        }
        self.data.forward();
    }

    fn set_joint_torques(&mut self, torques: &[Vector3<f64>]) {
        let hinges = self.hinges.clone();
        let frc = self.data.qfrc_applied_mut();
        for (h, tau) in hinges.iter().zip(torques) {
            for (k, (_, dof)) in h.iter().enumerate() {
                frc[*dof] = tau[k];
            }
        }
    }

    fn step(&mut self) {
        self.data.step();
    }

    fn object(&self) -> ObjectState {
        let (qa, va) = self.object;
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
            q: JointAngles::from_fn(|k, _| qpos[h[k].0]),
            qd: Vector3::from_fn(|k, _| qvel[h[k].1]),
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
            } else if let Some(&(_, c)) = self.finger_geoms.iter().find(|(g, _)| *g == other) {
                ContactBody::Finger(c)
            } else {
                continue;
            };
            // Contact frame rows: normal (from geom 1 to geom 2), then tangents; the force is
            // what geom 1 exerts on geom 2 along the normal.
            let f = self.data.contact_force(i);
            let frame = Matrix3::from_row_slice(&con.frame);
            let normal = Vector3::new(frame[(0, 0)], frame[(0, 1)], frame[(0, 2)]);
            let sign = if g2 == self.object_geom { 1.0 } else { -1.0 };
            out.push(SimContact {
                with,
                point: Point3::new(con.pos[0], con.pos[1], con.pos[2]),
                force: normal * (f[0] * sign),
            });
        }
        out
    }
}
