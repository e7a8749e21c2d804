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
use crate::world::urdf::{Collision, Geometry, Joint, JointKind, Link};
use crate::world::{BoxObject, Finger, GRAVITY, Ground, IkSettings, JointAngles};
use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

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

/// One revolute joint of a finger: the links it connects and its multibody joint.
#[derive(Debug, Clone)]
struct Hinge {
    /// Parent link (index into [`FingerBodies::links`]).
    parent: usize,
    /// Child link.
    child: usize,
    /// Joint frame in the parent link frame at zero angle.
    origin: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    axis: Vector3<f64>,
    /// The multibody joint (its rate is read from the multibody's generalised velocity).
    handle: MultibodyJointHandle,
}

/// Handles of one finger's bodies: `links[i]` is URDF link i (0 = the fixed base).
#[derive(Debug, Clone, Default)]
struct FingerBodies {
    links: Vec<RigidBodyHandle>,
    /// The finger's colliders, for contact reports.
    colliders: Vec<ColliderHandle>,
    /// Its revolute joints, in model order.
    hinges: Vec<Hinge>,
}

/// The object's body and its collider.
#[derive(Debug, Clone, Copy)]
struct ObjectBody {
    body: RigidBodyHandle,
    collider: ColliderHandle,
}

/// A Rapier world holding the scene.
pub struct RapierSim {
    scene: Scene,
    settings: SimSettings,
    world: PhysicsWorld,
    object: ObjectBody,
    ground_collider: ColliderHandle,
    fingers: Vec<FingerBodies>,
    torques: Vec<Vector3<f64>>,
}

const OBJECT_GROUP: Group = Group::GROUP_1;
const GROUND_GROUP: Group = Group::GROUP_2;
const FINGER_GROUP: Group = Group::GROUP_3;

/// An f32 inertia matrix.
fn m32(m: &Matrix3<f64>) -> Matrix {
    Matrix::from_cols_array(&std::array::from_fn(|k| m[(k % 3, k / 3)] as f32))
}

/// An empty world with the integration parameters of the module docs.
fn physics_world(settings: &SimSettings) -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: v32(&GRAVITY),
        ..PhysicsWorld::default()
    };
    let params = &mut world.integration_parameters;
    params.dt = settings.dt as f32;
    params.num_solver_iterations = settings.solver_iterations;
    params.max_ccd_substeps = 0;
    // One Coulomb friction constraint per contact point, as the planner models the ground:
    // Rapier's default `Simplified` model adds a twist constraint over each manifold that
    // resists turning in the contact plane, which stalled the rotating primitive at 55°.
    params.friction_model = FrictionModel::Coulomb;
    // Fresh contacts every step: with Rapier's contact recycling the fingertip contacts,
    // which slide over the faces as the cube turns, kept stale features and slipped (the
    // rotating primitive ended 55° short; without recycling, 19°).
    params.contact_recycling = false;
    // Stiffer contacts than Rapier's default 30 Hz (19° → 8.7° on the rotating primitive).
    params.contact_softness.natural_frequency = settings.contact_hz as f32;
    world
}

/// The ground: a fixed slab whose top is at the ground's height.
fn insert_ground(world: &mut PhysicsWorld, ground: &Ground) -> ColliderHandle {
    let body = world.insert_body(RigidBodyBuilder::fixed().translation(Vector::new(
        0.0,
        0.0,
        (ground.height - GROUND_HALF_THICKNESS) as f32,
    )));
    world.insert_collider(
        material(
            ColliderBuilder::cuboid(
                GROUND_HALF_SIZE as f32,
                GROUND_HALF_SIZE as f32,
                GROUND_HALF_THICKNESS as f32,
            ),
            ground.mu,
            GROUND_GROUP,
            OBJECT_GROUP,
        ),
        Some(body),
    )
}

/// The object: a dynamic cuboid at `pose` with friction `mu`.
fn insert_object(
    world: &mut PhysicsWorld,
    object: &BoxObject,
    pose: &Isometry3<f64>,
    mu: f64,
) -> ObjectBody {
    let body = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(pose32(pose))
            .can_sleep(false)
            .additional_mass_properties(MassProperties::with_inertia_matrix(
                Vector::ZERO,
                object.mass as f32,
                m32(&object.inertia),
            )),
    );
    let h = object.half_extents();
    let collider = world.insert_collider(
        material(
            ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32),
            mu,
            OBJECT_GROUP,
            GROUND_GROUP | FINGER_GROUP,
        ),
        Some(body),
    );
    ObjectBody { body, collider }
}

/// A link's body: fixed for the base, else dynamic with the link's mass properties.
fn link_body(link: &Link, is_base: bool) -> RigidBodyBuilder {
    if is_base {
        return RigidBodyBuilder::fixed();
    }
    RigidBodyBuilder::dynamic()
        .can_sleep(false)
        .additional_mass_properties(MassProperties::with_inertia_matrix(
            v32(&link.com),
            link.mass as f32,
            m32(&link.inertia),
        ))
}

/// A collision shape placed in its link's frame; `tip_radius` replaces a tip link's sphere
/// radius.
fn link_collider(col: &Collision, tip_radius: Option<f64>) -> ColliderBuilder {
    match col.geometry {
        Geometry::Sphere { radius } => {
            ColliderBuilder::ball(tip_radius.unwrap_or(radius) as f32).position(pose32(&col.origin))
        }
        // URDF cylinders lie along z, Rapier's along y.
        Geometry::Cylinder { radius, length } => {
            let along_y = col.origin * UnitQuaternion::from_scaled_axis(Vector3::x() * FRAC_PI_2);
            ColliderBuilder::cylinder((length / 2.0) as f32, radius as f32)
                .position(pose32(&along_y))
        }
    }
}

/// A joint of the multibody: fixed, or a revolute joint about the URDF axis with its limits.
fn joint_data(joint: &Joint) -> GenericJoint {
    match joint.kind {
        JointKind::Fixed => FixedJointBuilder::new()
            .local_frame1(pose32(&joint.origin))
            .local_frame2(Pose::IDENTITY)
            .build()
            .into(),
        JointKind::Revolute => {
            // The joint frame's x axis is the rotation axis.
            let b = UnitQuaternion::rotation_between(&Vector3::x(), &joint.axis)
                .unwrap_or_else(|| UnitQuaternion::from_scaled_axis(Vector3::z() * PI));
            let b = Isometry3::from_parts(Translation3::identity(), b);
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
    }
}

/// Moves a finger's multibody to joint angles q (a multibody starts at zero joint
/// coordinates whatever its bodies' poses), places the link bodies by its forward
/// kinematics, and removes Rapier's hinge damping.
fn pose_multibody(world: &mut PhysicsWorld, hinges: &[Hinge], q: &JointAngles) {
    let dofs: Vec<Option<usize>> = hinges
        .iter()
        .map(|h| {
            let (mb, link) = world.multibody_joints.get(h.handle)?;
            mb.link(link).map(|l| l.assembly_id())
        })
        .collect();
    let Some((mb, _)) = hinges
        .first()
        .and_then(|h| world.multibody_joints.get_mut(h.handle))
    else {
        return;
    };
    let mut disp = vec![0.0f32; mb.ndofs()];
    for (k, dof) in dofs.iter().enumerate() {
        if let Some(d) = dof.and_then(|i| disp.get_mut(i)) {
            *d = q[k] as f32;
        }
    }
    mb.apply_displacements(&disp);
    mb.forward_kinematics(&world.bodies, true);
    // Rapier damps every multibody hinge by 0.1 N·m·s/rad unless told otherwise; the URDF
    // declares no joint damping (and MuJoCo adds none), so remove it: on this finger it
    // slowed the joints to a crawl (0.1 rad/s under 0.01 N·m).
    mb.damping_mut().fill(0.0);
}

/// Finger c at joint angles q: its links as bodies with their colliders (friction `mu`),
/// joined into one multibody.
fn insert_finger(
    world: &mut PhysicsWorld,
    finger: &Finger,
    c: usize,
    q: &JointAngles,
    mu: f64,
) -> Result<FingerBodies, SimError> {
    let frames = finger.link_frames(q);
    let tip_link = finger.model.links.len() - 1;
    let mut bodies = FingerBodies::default();
    for (l, link) in finger.model.links.iter().enumerate() {
        let body = world.insert_body(link_body(link, l == 0).pose(pose32(&frames[l])));
        let tip_radius = (l == tip_link).then_some(finger.tip_radius);
        for col in &link.collisions {
            let collider = material(
                link_collider(col, tip_radius),
                mu,
                FINGER_GROUP,
                OBJECT_GROUP,
            );
            bodies
                .colliders
                .push(world.insert_collider(collider, Some(body)));
        }
        bodies.links.push(body);
    }
    for (j, joint) in finger.model.joints.iter().enumerate() {
        let (parent, child) = (bodies.links[joint.parent], bodies.links[joint.child]);
        let handle = world
            .insert_multibody_joint(parent, child, joint_data(joint))
            .ok_or(SimError::JointLoop {
                finger: c,
                joint: j,
            })?;
        if joint.kind == JointKind::Revolute {
            bodies.hinges.push(Hinge {
                parent: joint.parent,
                child: joint.child,
                origin: joint.origin,
                axis: joint.axis,
                handle,
            });
        }
    }
    pose_multibody(world, &bodies.hinges, q);
    Ok(bodies)
}

impl RapierSim {
    /// Builds the scene with the object at its start pose and the fingers at the default
    /// posture.
    pub fn new(scene: &Scene, settings: &SimSettings) -> Result<Self, SimError> {
        let q0: Vec<JointAngles> = scene
            .fingers
            .iter()
            .map(|f| f.clamp(&IkSettings::default().default_posture))
            .collect();
        Self::build(scene, settings, &scene.start, &q0)
    }

    /// The world with the object at `object_pose` and finger c at joint angles `q[c]`,
    /// inserted in this order: ground, object, fingers (the order fixes the handles, and so
    /// the solver's order).
    fn build(
        scene: &Scene,
        settings: &SimSettings,
        object_pose: &Isometry3<f64>,
        q: &[JointAngles],
    ) -> Result<Self, SimError> {
        let mut world = physics_world(settings);
        let ground_collider = insert_ground(&mut world, &scene.ground);
        let object_mu = scene.object.mu.max(scene.ground.mu);
        let object = insert_object(&mut world, &scene.object, object_pose, object_mu);
        let fingers = scene
            .fingers
            .iter()
            .enumerate()
            .map(|(c, finger)| insert_finger(&mut world, finger, c, &q[c], scene.object.mu))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            scene: scene.clone(),
            settings: settings.clone(),
            world,
            object,
            ground_collider,
            fingers,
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
            for (k, h) in fb.hinges.iter().enumerate() {
                let tau = self.torques.get(c).map_or(0.0, |t| t[k]);
                let rot = pose64(self.world.bodies[fb.links[h.child]].position()).rotation;
                let torque = v32(&(rot * h.axis * tau));
                self.world.bodies[fb.links[h.child]].add_torque(torque, true);
                self.world.bodies[fb.links[h.parent]].add_torque(-torque, true);
            }
        }
        self.world.step();
    }

    fn object(&self) -> ObjectState {
        let rb = &self.world.bodies[self.object.body];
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
        for (k, h) in fb.hinges.iter().enumerate() {
            let p = &self.world.bodies[fb.links[h.parent]];
            let ch = &self.world.bodies[fb.links[h.child]];
            let frame = pose64(p.position()) * h.origin;
            let rel = frame.rotation.inverse() * pose64(ch.position()).rotation;
            q[k] = rel.scaled_axis().dot(&h.axis);
            if let Some((mb, link)) = self.world.multibody_joints.get(h.handle) {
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
        let object = self.object.collider;
        for pair in self.world.narrow_phase.contact_pairs_with(object) {
            let other = if pair.collider1 == object {
                pair.collider2
            } else {
                pair.collider1
            };
            let with = if other == self.ground_collider {
                ContactBody::Ground
            } else if let Some(c) = self
                .fingers
                .iter()
                .position(|f| f.colliders.contains(&other))
            {
                ContactBody::Finger(c)
            } else {
                continue;
            };
            // The normal points from collider 1 to collider 2; the object feels +n·λ when
            // it is collider 2.
            let sign = if pair.collider2 == object { 1.0 } else { -1.0 };
            let c1 = &self.world.colliders[pair.collider1];
            for m in pair.manifolds() {
                let n = v64(m.data.normal);
                for p in &m.points {
                    if p.data.impulse <= 0.0 {
                        continue;
                    }
                    let world = c1.position() * p.local_p1;
                    let t = p.data.tangent_impulse;
                    out.push(SimContact {
                        with,
                        point: Point3::from(v64(world)),
                        force: n * (sign * p.data.impulse as f64 / dt),
                        friction: (t[0] as f64).hypot(t[1] as f64) / dt,
                    });
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cube spinning about z on the ground (fingers far above) slows by Coulomb friction at
    /// the four corners of its base, as the planner models the ground: α = μₑ m g r / I_zz with
    /// r the half diagonal of the base (closed form). Returns (measured, closed-form) α.
    fn spin_down(settings: &SimSettings) -> (f64, f64) {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let path = dir.join("scenarios/primitives/S.toml");
        let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
        let scene = Scene::of(&task);
        let mut sim = RapierSim::new(&scene, settings).unwrap();
        for _ in 0..500 {
            sim.step();
        }
        let omega = 10.0f64;
        sim.world.bodies[sim.object.body].set_angvel(Vector::new(0.0, 0.0, omega as f32), true);
        let steps = 10;
        for _ in 0..steps {
            sim.step();
        }
        let measured = (omega - sim.object().angular_velocity.z) / (steps as f64 * sim.dt());
        // Every loaded base corner slides: its friction is μₑ times its normal force.
        let ground: Vec<SimContact> = sim
            .contacts()
            .into_iter()
            .filter(|c| c.with == ContactBody::Ground)
            .collect();
        // (A corner may carry no load at a step of the spin: three or four report one.)
        assert!(ground.len() >= 3, "{} ground contacts", ground.len());
        for c in &ground {
            let share = c.friction / c.force.norm();
            assert!((share / scene.ground.mu - 1.0).abs() < 1e-3, "{share}");
        }
        let h = scene.object.half_extents();
        let r = (h.x * h.x + h.y * h.y).sqrt();
        let expected = scene.ground.mu * scene.object.mass * GRAVITY.z.abs() * r
            / scene.object.inertia[(2, 2)];
        (measured, expected)
    }

    #[test]
    fn a_spinning_cube_slows_as_coulomb_friction_at_its_base_corners() {
        // Measured 2026-12-16: 341.9, 335.4 and 333.5 rad/s² at 2, 8 and 32 solver iterations
        // against 333.0 in closed form.
        for iterations in [2, 8] {
            let settings = SimSettings {
                solver_iterations: iterations,
                ..SimSettings::default()
            };
            let (measured, expected) = spin_down(&settings);
            assert!(
                (measured / expected - 1.0).abs() < 0.05,
                "{iterations} iterations: {measured} rad/s² against {expected}"
            );
        }
    }
}
