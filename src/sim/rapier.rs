//! The Rapier backend (rapier3d, f32, glam types): the object as a dynamic cuboid, the ground
//! as a fixed slab, each finger as a reduced-coordinate multibody built from the URDF.
//!
//! Integration parameters: 1 ms step (`[sim] dt`), `solver_iterations` solver iterations
//! (default 2), Coulomb friction per contact point (not Rapier's default twist-friction
//! approximation), no contact recycling, contact softness at `contact_hz` (default 100 Hz,
//! Rapier's is 30), gravity (0, 0, −9.81), CCD off, no sleeping. Friction: every collider uses
//! the `Min` combine rule; the object carries max(μ, μₑ), the ground μₑ and the fingers μ, so
//! object–ground contacts get μₑ and object–finger contacts μ exactly. Fingers collide with
//! the object only (not with each other or the ground). A joint torque τ is applied as +τ·a
//! on the child link and −τ·a on the parent, which is exactly the generalised force τ on that
//! joint of the multibody. The multibody starts at the requested joint angles, and Rapier's
//! default hinge damping is removed (the model has none).

use super::{
    ContactBody, JointState, ObjectState, Scene, SimContact, SimError, SimSettings, Simulator,
};
use crate::world::urdf::{Geometry, JointKind};
use crate::world::{GRAVITY, JointAngles};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

/// Half thickness of the ground slab [m].
const GROUND_HALF_THICKNESS: f64 = 0.5;
/// Half extent of the ground slab in x and y [m].
const GROUND_HALF_SIZE: f64 = 5.0;

fn v32(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn v64(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

fn pose32(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation;
    Pose::from_parts(
        v32(&p.translation.vector),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

fn pose64(p: &Pose) -> Isometry3<f64> {
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::from(v64(p.translation)),
        UnitQuaternion::from_quaternion(Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

/// A collider with `Min` friction combining, no restitution and the given groups.
fn material(builder: ColliderBuilder, mu: f64, member: Group, filter: Group) -> ColliderBuilder {
    builder
        .density(0.0)
        .friction(mu as f32)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution(0.0)
        .collision_groups(InteractionGroups::new(
            member,
            filter,
            InteractionTestMode::And,
        ))
}

/// Handles of one finger's bodies: `links[i]` is URDF link i (0 = the fixed base).
#[derive(Debug, Clone)]
struct FingerBodies {
    links: Vec<RigidBodyHandle>,
    /// For each revolute joint: (parent link, child link, origin, axis in the joint frame).
    joints: Vec<(usize, usize, Isometry3<f64>, Vector3<f64>)>,
    /// The multibody joint of each revolute joint (its rate is read from the multibody's
    /// generalised velocity).
    handles: Vec<MultibodyJointHandle>,
}

/// A Rapier world holding the scene.
pub struct RapierSim {
    scene: Scene,
    settings: SimSettings,
    world: PhysicsWorld,
    object: RigidBodyHandle,
    object_collider: ColliderHandle,
    ground_collider: ColliderHandle,
    fingers: Vec<FingerBodies>,
    /// Collider → finger index, for contact reports.
    finger_colliders: Vec<(ColliderHandle, usize)>,
    torques: Vec<Vector3<f64>>,
}

const OBJECT_GROUP: Group = Group::GROUP_1;
const GROUND_GROUP: Group = Group::GROUP_2;
const FINGER_GROUP: Group = Group::GROUP_3;

impl RapierSim {
    /// Builds the scene with the object at its start pose and the fingers at the default
    /// posture.
    pub fn new(scene: &Scene, settings: &SimSettings) -> Result<Self, SimError> {
        let q0: Vec<JointAngles> = scene
            .fingers
            .iter()
            .map(|f| f.clamp(&crate::world::IkSettings::default().default_posture))
            .collect();
        let mut sim = Self::build(scene, settings, &scene.start, &q0)?;
        sim.torques = vec![Vector3::zeros(); scene.fingers.len()];
        Ok(sim)
    }

    fn build(
        scene: &Scene,
        settings: &SimSettings,
        object_pose: &Isometry3<f64>,
        q: &[JointAngles],
    ) -> Result<Self, SimError> {
        let mut world = PhysicsWorld {
            gravity: v32(&GRAVITY),
            ..PhysicsWorld::default()
        };
        world.integration_parameters.dt = settings.dt as f32;
        world.integration_parameters.num_solver_iterations = settings.solver_iterations;
        world.integration_parameters.max_ccd_substeps = 0;
        // One Coulomb friction constraint per contact point, as the planner models the ground:
        // Rapier's default `Simplified` model adds a twist constraint over each manifold that
        // resists turning in the contact plane, which stalled the rotating primitive at 55°.
        world.integration_parameters.friction_model = FrictionModel::Coulomb;
        // Fresh contacts every step: with Rapier's contact recycling the fingertip contacts,
        // which slide over the faces as the cube turns, kept stale features and slipped (the
        // rotating primitive ended 55° short; without recycling, 19°).
        world.integration_parameters.contact_recycling = false;
        // Stiffer contacts than Rapier's default 30 Hz (19° → 8.7° on the rotating primitive).
        world
            .integration_parameters
            .contact_softness
            .natural_frequency = settings.contact_hz as f32;
        let mu_obj = scene.object.mu.max(scene.ground.mu);
        // Ground.
        let ground_body = world.insert_body(RigidBodyBuilder::fixed().translation(Vector::new(
            0.0,
            0.0,
            (scene.ground.height - GROUND_HALF_THICKNESS) as f32,
        )));
        let ground_collider = world.insert_collider(
            material(
                ColliderBuilder::cuboid(
                    GROUND_HALF_SIZE as f32,
                    GROUND_HALF_SIZE as f32,
                    GROUND_HALF_THICKNESS as f32,
                ),
                scene.ground.mu,
                GROUND_GROUP,
                OBJECT_GROUP,
            ),
            Some(ground_body),
        );
        // Object.
        let o = &scene.object;
        let inertia =
            Matrix::from_cols_array(&std::array::from_fn(|k| o.inertia[(k % 3, k / 3)] as f32));
        let object = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose32(object_pose))
                .can_sleep(false)
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    Vector::ZERO,
                    o.mass as f32,
                    inertia,
                )),
        );
        let h = o.half_extents();
        let object_collider = world.insert_collider(
            material(
                ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32),
                mu_obj,
                OBJECT_GROUP,
                GROUND_GROUP | FINGER_GROUP,
            ),
            Some(object),
        );
        // Fingers.
        let mut fingers = Vec::new();
        let mut finger_colliders = Vec::new();
        for (c, finger) in scene.fingers.iter().enumerate() {
            let frames = finger.link_frames(&q[c]);
            let mut links = Vec::new();
            for (l, link) in finger.model.links.iter().enumerate() {
                let builder = if l == 0 {
                    RigidBodyBuilder::fixed()
                } else {
                    let i = &link.inertia;
                    let m =
                        Matrix::from_cols_array(&std::array::from_fn(|k| i[(k % 3, k / 3)] as f32));
                    RigidBodyBuilder::dynamic()
                        .can_sleep(false)
                        .additional_mass_properties(MassProperties::with_inertia_matrix(
                            v32(&link.com),
                            link.mass as f32,
                            m,
                        ))
                };
                let body = world.insert_body(builder.pose(pose32(&frames[l])));
                for col in &link.collisions {
                    let shape = match col.geometry {
                        Geometry::Sphere { radius } => {
                            let r = if l + 1 == finger.model.links.len() {
                                finger.tip_radius
                            } else {
                                radius
                            };
                            ColliderBuilder::ball(r as f32)
                        }
                        // URDF cylinders lie along z, Rapier's along y.
                        Geometry::Cylinder { radius, length } => {
                            ColliderBuilder::cylinder((length / 2.0) as f32, radius as f32)
                        }
                    };
                    let along_y = matches!(col.geometry, Geometry::Cylinder { .. });
                    let local = if along_y {
                        col.origin
                            * UnitQuaternion::from_scaled_axis(
                                Vector3::x() * std::f64::consts::FRAC_PI_2,
                            )
                    } else {
                        col.origin
                    };
                    let handle = world.insert_collider(
                        material(
                            shape.position(pose32(&local)),
                            scene.object.mu,
                            FINGER_GROUP,
                            OBJECT_GROUP,
                        ),
                        Some(body),
                    );
                    finger_colliders.push((handle, c));
                }
                links.push(body);
            }
            let mut joints = Vec::new();
            let mut handles = Vec::new();
            for (j, joint) in finger.model.joints.iter().enumerate() {
                let (parent, child) = (links[joint.parent], links[joint.child]);
                let data: GenericJoint = match joint.kind {
                    JointKind::Fixed => FixedJointBuilder::new()
                        .local_frame1(pose32(&joint.origin))
                        .local_frame2(Pose::IDENTITY)
                        .build()
                        .into(),
                    JointKind::Revolute => {
                        // The joint frame's x axis is the rotation axis.
                        let b = UnitQuaternion::rotation_between(&Vector3::x(), &joint.axis)
                            .unwrap_or_else(|| {
                                UnitQuaternion::from_scaled_axis(
                                    Vector3::z() * std::f64::consts::PI,
                                )
                            });
                        let b = Isometry3::from_parts(Translation3::identity(), b);
                        joints.push((joint.parent, joint.child, joint.origin, joint.axis));
                        GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                            .local_frame1(pose32(&(joint.origin * b)))
                            .local_frame2(pose32(&b))
                            .limits(
                                JointAxis::AngX,
                                [joint.limits.0 as f32, joint.limits.1 as f32],
                            )
                            .contacts_enabled(false)
                            .build()
                    }
                };
                let handle = world
                    .insert_multibody_joint(parent, child, data)
                    .ok_or_else(|| SimError::Scene {
                        backend: "rapier",
                        reason: format!("finger {c}: joint {j} closes a loop"),
                    })?;
                if joint.kind == JointKind::Revolute {
                    handles.push(handle);
                }
            }
            // A multibody starts at zero joint coordinates whatever the bodies' poses: move it
            // to q, then place the link bodies by its forward kinematics.
            let dofs: Vec<Option<usize>> = handles
                .iter()
                .map(|h| {
                    let (mb, link) = world.multibody_joints.get(*h)?;
                    mb.link(link).map(|l| l.assembly_id())
                })
                .collect();
            if let Some((mb, _)) = handles
                .first()
                .and_then(|h| world.multibody_joints.get_mut(*h))
            {
                let mut disp = vec![0.0f32; mb.ndofs()];
                for (k, dof) in dofs.iter().enumerate() {
                    if let Some(d) = dof.and_then(|i| disp.get_mut(i)) {
                        *d = q[c][k] as f32;
                    }
                }
                mb.apply_displacements(&disp);
                mb.forward_kinematics(&world.bodies, true);
                // Rapier damps every multibody hinge by 0.1 N·m·s/rad unless told otherwise;
                // the URDF declares no joint damping (and MuJoCo adds none), so remove it: on
                // this finger it slowed the joints to a crawl (0.1 rad/s under 0.01 N·m).
                mb.damping_mut().fill(0.0);
            }
            fingers.push(FingerBodies {
                links,
                joints,
                handles,
            });
        }
        Ok(Self {
            scene: scene.clone(),
            settings: settings.clone(),
            world,
            object,
            object_collider,
            ground_collider,
            fingers,
            finger_colliders,
            torques: vec![Vector3::zeros(); scene.fingers.len()],
        })
    }
}

impl Simulator for RapierSim {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn dt(&self) -> f64 {
        self.settings.dt
    }

    fn reset(&mut self, object: &Isometry3<f64>, fingers: &[JointAngles]) {
        let rebuilt = Self::build(&self.scene, &self.settings, object, fingers)
            .expect("a scene that built once builds again");
        *self = rebuilt;
    }

    fn set_joint_torques(&mut self, torques: &[Vector3<f64>]) {
        self.torques = torques.to_vec();
    }

    fn step(&mut self) {
        for (c, fb) in self.fingers.iter().enumerate() {
            for link in &fb.links {
                if let Some(rb) = self.world.bodies.get_mut(*link) {
                    rb.reset_torques(false);
                }
            }
            for (k, (parent, child, _, axis)) in fb.joints.iter().enumerate() {
                let tau = self.torques.get(c).map_or(0.0, |t| t[k]);
                let rot = pose64(self.world.bodies[fb.links[*child]].position()).rotation;
                let torque = v32(&(rot * axis * tau));
                self.world.bodies[fb.links[*child]].add_torque(torque, true);
                self.world.bodies[fb.links[*parent]].add_torque(-torque, true);
            }
        }
        self.world.step();
    }

    fn object(&self) -> ObjectState {
        let rb = &self.world.bodies[self.object];
        ObjectState {
            pose: pose64(rb.position()),
            velocity: v64(rb.linvel()),
            angular_velocity: v64(rb.angvel()),
        }
    }

    fn finger(&self, c: usize) -> JointState {
        let fb = &self.fingers[c];
        let mut q = JointAngles::zeros();
        let mut qd = Vector3::zeros();
        for (k, (parent, child, origin, axis)) in fb.joints.iter().enumerate() {
            let p = &self.world.bodies[fb.links[*parent]];
            let ch = &self.world.bodies[fb.links[*child]];
            let frame = pose64(p.position()) * origin;
            let rel = frame.rotation.inverse() * pose64(ch.position()).rotation;
            q[k] = rel.scaled_axis().dot(axis);
            if let Some((mb, link)) = self.world.multibody_joints.get(fb.handles[k]) {
                let dof = mb.link(link).map_or(0, |l| l.assembly_id());
                qd[k] = mb.generalized_velocity()[dof] as f64;
            }
        }
        JointState { q, qd }
    }

    fn tip(&self, c: usize) -> Point3<f64> {
        let fb = &self.fingers[c];
        let last = fb.links.len() - 1;
        let tip_link = &self.scene.fingers[c].model.links[last];
        let centre = tip_link
            .collisions
            .iter()
            .find(|col| matches!(col.geometry, Geometry::Sphere { .. }))
            .map_or(Point3::origin(), |col| {
                Point3::from(col.origin.translation.vector)
            });
        pose64(self.world.bodies[fb.links[last]].position()) * centre
    }

    fn contacts(&self) -> Vec<SimContact> {
        let dt = self.settings.dt;
        let mut out = Vec::new();
        for pair in self
            .world
            .narrow_phase
            .contact_pairs_with(self.object_collider)
        {
            let other = if pair.collider1 == self.object_collider {
                pair.collider2
            } else {
                pair.collider1
            };
            let with = if other == self.ground_collider {
                ContactBody::Ground
            } else if let Some(&(_, c)) = self.finger_colliders.iter().find(|(h, _)| *h == other) {
                ContactBody::Finger(c)
            } else {
                continue;
            };
            // The normal points from collider 1 to collider 2; the object feels +n·λ when
            // it is collider 2.
            let sign = if pair.collider2 == self.object_collider {
                1.0
            } else {
                -1.0
            };
            let c1 = &self.world.colliders[pair.collider1];
            for m in pair.manifolds() {
                let n = v64(m.data.normal);
                for p in &m.points {
                    if p.data.impulse <= 0.0 {
                        continue;
                    }
                    let world = c1.position() * p.local_p1;
                    out.push(SimContact {
                        with,
                        point: Point3::from(v64(world)),
                        force: n * (sign * p.data.impulse as f64 / dt),
                    });
                }
            }
        }
        out
    }
}
