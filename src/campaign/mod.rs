//! Campaigns: many variants of a base task or suite, drawn from distributions over the task
//! (mass, size, friction, goals, start yaw, finger bases) and, apart, over the simulated
//! world's own parameters, so the planner can believe μ = 0.8 while the simulation has 0.7.
//! Variant i is drawn from the campaign seed and i alone; running variants is in [`run`].

pub mod run;

use crate::motion::Goal;
use crate::scenario::{Loaded, ScenarioError, ScenarioFile, Suite, read_toml};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A value drawn for each variant: uniform in `[lo, hi]`, or one of `{ values = [...] }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Draw {
    /// Uniform in [lo, hi].
    Range([f64; 2]),
    /// One of the listed values, each as likely.
    List {
        /// The values.
        values: Vec<f64>,
    },
}

impl Draw {
    fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Draw::Range([lo, hi]) if lo == hi => *lo,
            Draw::Range([lo, hi]) => rng.gen_range(*lo..*hi),
            Draw::List { values } => values[rng.gen_range(0..values.len())],
        }
    }

    /// Every value the draw can give is finite and passes `ok`; at least one value.
    fn check(&self, ok: impl Fn(f64) -> bool) -> Result<(), String> {
        let values: Vec<f64> = match self {
            Draw::Range([lo, hi]) if lo > hi => return Err(format!("range [{lo}, {hi}] is empty")),
            Draw::Range(r) => r.to_vec(),
            Draw::List { values } if values.is_empty() => return Err("lists no value".into()),
            Draw::List { values } => values.clone(),
        };
        match values.iter().find(|v| !(v.is_finite() && ok(**v))) {
            Some(v) => Err(format!("{v} is outside the range allowed")),
            None => Ok(()),
        }
    }
}

/// `[task]`: what the planner is told, varied per variant (each optional).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskVariation {
    /// Object mass [kg].
    pub mass_kg: Option<Draw>,
    /// Factor on the object's sides and the regions' half sizes.
    pub size_scale: Option<Draw>,
    /// Finger–object friction μ.
    pub mu: Option<Draw>,
    /// Object–ground friction μₑ.
    pub mu_ground: Option<Draw>,
    /// Factor on every segment's offset and rotation (their Table II values when not given).
    pub goal_scale: Option<Draw>,
    /// The object's start yaw about z [deg].
    pub start_yaw_deg: Option<Draw>,
    /// Shift of each finger base along x and along y, drawn per base and axis [m].
    pub base_shift_m: Option<Draw>,
}

/// `[world]`: the simulated world's own parameters, which the planner never sees.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldVariation {
    /// Factor on the finger–object friction of the simulation.
    pub mu_factor: Option<Draw>,
    /// Factor on the object–ground friction of the simulation.
    pub mu_ground_factor: Option<Draw>,
    /// Factor on the simulated object's mass (and inertia).
    pub mass_factor: Option<Draw>,
    /// Rapier's contact softness [Hz] (`[sim] contact_hz`).
    pub contact_hz: Option<Draw>,
}

/// A campaign file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    name: Option<String>,
    /// A scenario or a suite file, relative to the campaign file.
    base: PathBuf,
    /// Variants per base scenario.
    count: usize,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    task: TaskVariation,
    #[serde(default)]
    world: WorldVariation,
}

/// A validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The campaign file.
    pub file: PathBuf,
    /// Its name (the file stem unless given).
    pub name: String,
    /// The base scenarios (one, or a suite's).
    pub bases: Vec<PathBuf>,
    /// Variants per base scenario.
    pub count: usize,
    /// The seed of every draw.
    pub seed: u64,
    /// What the planner is told.
    pub task: TaskVariation,
    /// What the simulated world has besides.
    pub world: WorldVariation,
}

/// One variant: its draws, the scenario the planner sees and the one the simulation runs.
#[derive(Debug, Clone)]
pub struct Variant {
    /// Its index in the campaign.
    pub index: usize,
    /// Its base scenario.
    pub base: PathBuf,
    /// The value drawn for every varied parameter, by name (`task.mass_kg`, `world.mu_factor`).
    pub params: BTreeMap<String, f64>,
    /// What the planner plans with (a goal-only base gives goal-only variants).
    pub believed: Loaded,
    /// What the simulation executes in.
    pub world: Loaded,
}

/// Most variants a campaign may have.
const MAX_VARIANTS: usize = 1_000_000;

impl Campaign {
    /// Reads and validates a campaign file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let raw: CampaignFile = read_toml(path)?;
        let invalid = |field: &str, why: String| ScenarioError::invalid(path, field, why);
        let base = path.parent().unwrap_or(Path::new(".")).join(&raw.base);
        let bases = match Suite::load_if_suite(&base) {
            Ok(Some(suite)) => suite.scenarios,
            Ok(None) => vec![base],
            Err(e) => return Err(invalid("base", e.to_string())),
        };
        if raw.count == 0 || raw.count.saturating_mul(bases.len()) > MAX_VARIANTS {
            return Err(invalid(
                "count",
                format!("must be 1..={MAX_VARIANTS} in all"),
            ));
        }
        check_variation(&raw.task, &raw.world).map_err(|(f, why)| invalid(f, why))?;
        Ok(Self {
            file: path.to_path_buf(),
            name: raw.name.unwrap_or_else(|| {
                path.file_stem()
                    .map_or("campaign".into(), |s| s.to_string_lossy().into_owned())
            }),
            bases,
            count: raw.count,
            seed: raw.seed,
            task: raw.task,
            world: raw.world,
        })
    }

    /// Variants in the campaign: `count` per base scenario.
    pub fn len(&self) -> usize {
        self.count * self.bases.len()
    }

    /// Whether the campaign has no variant (never: `count` is at least 1).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Variant `index`: base scenario `index / count`, its draws from the seed and the index.
    pub fn variant(&self, index: usize) -> Result<Variant, ScenarioError> {
        let base = self.bases[(index / self.count).min(self.bases.len() - 1)].clone();
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let mut params = BTreeMap::new();
        let mut draw = |name: &str, d: &Option<Draw>| {
            d.as_ref().map(|d| {
                let v = d.sample(&mut rng);
                params.insert(name.to_string(), v);
                v
            })
        };
        let t = &self.task;
        let (mass, size, mu, mu_ground, goal, yaw) = (
            draw("task.mass_kg", &t.mass_kg),
            draw("task.size_scale", &t.size_scale),
            draw("task.mu", &t.mu),
            draw("task.mu_ground", &t.mu_ground),
            draw("task.goal_scale", &t.goal_scale),
            draw("task.start_yaw_deg", &t.start_yaw_deg),
        );
        let mut file = ScenarioFile::read(&base)?;
        let shifts: Vec<[Option<f64>; 2]> = (0..file.fingers.base.len())
            .map(|c| {
                [
                    draw(&format!("task.base_shift_x_m[{c}]"), &t.base_shift_m),
                    draw(&format!("task.base_shift_y_m[{c}]"), &t.base_shift_m),
                ]
            })
            .collect();
        let w = &self.world;
        let (mu_f, mu_ground_f, mass_f, hz) = (
            draw("world.mu_factor", &w.mu_factor),
            draw("world.mu_ground_factor", &w.mu_ground_factor),
            draw("world.mass_factor", &w.mass_factor),
            draw("world.contact_hz", &w.contact_hz),
        );
        let o = &mut file.object;
        if let Some(m) = mass {
            o.mass_kg = m;
        }
        if let Some(s) = size {
            o.size_m = o.size_m.map(|x| x * s);
            file.regions.half_size_m = file.regions.half_size_m.map(|h| h.map(|x| x * s));
        }
        o.mu = mu.unwrap_or(o.mu);
        file.ground.mu = mu_ground.unwrap_or(file.ground.mu);
        if let Some(yaw) = yaw {
            o.start_rotation_deg[2] += yaw;
        }
        if let Some(s) = size {
            scale_heights(&mut file, s);
        }
        if let Some(k) = goal {
            scale_goals(&mut file, k);
        }
        for (b, shift) in file.fingers.base.iter_mut().zip(&shifts) {
            b.position_m[0] += shift[0].unwrap_or(0.0);
            b.position_m[1] += shift[1].unwrap_or(0.0);
        }
        file.name = Some(format!(
            "{}#{index}",
            file.name.clone().unwrap_or_else(|| stem(&base))
        ));
        let believed = Loaded::from_file(file.clone(), &base)?;
        let o = &mut file.object;
        o.mu *= mu_f.unwrap_or(1.0);
        o.mass_kg *= mass_f.unwrap_or(1.0);
        if let (Some(f), Some(i)) = (mass_f, o.inertia_kgm2.as_mut()) {
            *i = i.map(|row| row.map(|x| x * f));
        }
        file.ground.mu *= mu_ground_f.unwrap_or(1.0);
        file.sim.contact_hz = hz.unwrap_or(file.sim.contact_hz);
        let world = Loaded::from_file(file, &base)?;
        Ok(Variant {
            index,
            base,
            params,
            believed,
            world,
        })
    }
}

/// Multiplies every segment's offset and rotation by `k` (P's offset follows its pivot, and its
/// default rotation turns with the object, as in the scenario); of a goal-only scenario, the
/// goal's `offset_m`, the horizontal way from the start to its `position_m`, and its
/// `rotation_deg` ([`scale_rotation`]).
fn scale_goals(file: &mut ScenarioFile, k: f64) {
    if let Some(goal) = file.motion.goal.as_mut() {
        goal.offset_m = goal.offset_m.map(|v| v.map(|x| x * k));
        let start = file.object.start_position_m.unwrap_or([0.0; 3]);
        if let Some(p) = goal.position_m.as_mut() {
            for i in 0..2 {
                p[i] = start[i] + k * (p[i] - start[i]);
            }
        }
        goal.rotation_deg = goal.rotation_deg.map(|r| scale_rotation(r, k));
    }
    // The object's orientation where each segment starts: a pivot's default turns with it.
    let mut turned = file.object.start_rotation();
    for seg in &mut file.motion.segment {
        let table2 = Goal::table2_at(seg.primitive, &turned);
        let offset = seg.offset_m.or(table2.offset.map(|v| [v.x, v.y, v.z]));
        seg.offset_m = offset.map(|v| v.map(|x| x * k));
        let r = table2.rotation.map(f64::to_degrees);
        let rotation = seg.rotation_deg.unwrap_or([r.x, r.y, r.z]).map(|x| x * k);
        seg.rotation_deg = Some(rotation);
        let applied = Goal {
            rotation: Vector3::from(rotation).map(f64::to_radians),
            ..table2
        };
        turned = applied.end_rotation(&turned);
    }
}

/// A goal orientation (rotation vector, world axes [deg]) scaled by `k`. One that rests the
/// object on a face (a box axis upright) keeps that face down and has its heading, the turn
/// about the vertical after the tilt onto that face, scaled: a tilt onto the side is a whole
/// quarter turn whatever the goal's size (its scaled angle would not rest). Any other is scaled
/// as a rotation vector.
fn scale_rotation(r_deg: [f64; 3], k: f64) -> [f64; 3] {
    let q = UnitQuaternion::from_scaled_axis(Vector3::from(r_deg).map(f64::to_radians));
    let up = q.inverse() * Vector3::z();
    let resting = up.iter().any(|c| (c.abs() - 1.0).abs() < 1e-9);
    let tilt = match UnitQuaternion::rotation_between(&up, &Vector3::z()) {
        Some(t) => t,
        None => UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    };
    if !resting {
        return r_deg.map(|x| x * k);
    }
    // q = R_z(ψ) · tilt, where tilt takes the body's up axis to the world's by the shortest way.
    let heading = (q * tilt.inverse()).scaled_axis().z;
    let scaled = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), k * heading) * tilt;
    scaled.scaled_axis().map(f64::to_degrees).into()
}

/// Heights given for the object as the base scenario has it, for the object scaled by `s`: a
/// start position's and a goal position's height above the ground times `s`, so that a pose
/// resting on a face rests on it at any size.
fn scale_heights(file: &mut ScenarioFile, s: f64) {
    let ground = file.ground.height_m;
    let scale = |p: &mut [f64; 3]| p[2] = ground + s * (p[2] - ground);
    if let Some(p) = file.object.start_position_m.as_mut() {
        scale(p);
    }
    if let Some(p) = file
        .motion
        .goal
        .as_mut()
        .and_then(|g| g.position_m.as_mut())
    {
        scale(p);
    }
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or("task".into(), |s| s.to_string_lossy().into_owned())
}

/// A varied parameter's name, its draw and the values dexplan accepts for it.
type Check<'a> = (&'static str, &'a Option<Draw>, fn(f64) -> bool);

/// Every draw within what dexplan accepts for its parameter; on failure the field and why.
fn check_variation(t: &TaskVariation, w: &WorldVariation) -> Result<(), (&'static str, String)> {
    let checks: [Check; 11] = [
        ("task.mass_kg", &t.mass_kg, |v| (1e-3..=1e3).contains(&v)),
        ("task.size_scale", &t.size_scale, |v| {
            (0.1..=10.0).contains(&v)
        }),
        ("task.mu", &t.mu, |v| (0.0..=10.0).contains(&v)),
        ("task.mu_ground", &t.mu_ground, |v| {
            (0.0..=10.0).contains(&v)
        }),
        ("task.goal_scale", &t.goal_scale, |v| {
            (-10.0..=10.0).contains(&v)
        }),
        ("task.start_yaw_deg", &t.start_yaw_deg, |v| v.abs() <= 360.0),
        ("task.base_shift_m", &t.base_shift_m, |v| v.abs() <= 0.5),
        ("world.mu_factor", &w.mu_factor, |v| {
            (0.0..=10.0).contains(&v)
        }),
        ("world.mu_ground_factor", &w.mu_ground_factor, |v| {
            (0.0..=10.0).contains(&v)
        }),
        ("world.mass_factor", &w.mass_factor, |v| {
            (0.01..=100.0).contains(&v)
        }),
        ("world.contact_hz", &w.contact_hz, |v| {
            (1.0..=1e5).contains(&v)
        }),
    ];
    for (field, draw, ok) in checks {
        if let Some(d) = draw {
            d.check(ok).map_err(|why| (field, why))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table2() -> Campaign {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/campaigns/table2.toml");
        Campaign::load(&file).expect("the shipped campaign loads")
    }

    #[test]
    fn a_scaled_pivot_of_a_turned_cube_turns_with_it() {
        let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/primitives/P.toml");
        let mut file: ScenarioFile = read_toml(&base).unwrap();
        file.object.start_rotation_deg[2] = 30.0;
        let end = |k: Option<f64>| {
            let mut f = file.clone();
            if let Some(k) = k {
                scale_goals(&mut f, k);
            }
            let loaded = Loaded::from_file(f, &base).unwrap();
            let steps = &loaded.scenario().unwrap().task().trajectory.steps;
            steps.last().unwrap().pose.rotation
        };
        // Scaled by 1 the goal is the scenario's own: 45° about the turned cube's y axis.
        assert!(end(Some(1.0)).angle_to(&end(None)) < 1e-9);
        let deg = std::f64::consts::PI / 180.0;
        let want = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30.0 * deg)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 22.5 * deg);
        assert!(end(Some(0.5)).angle_to(&want) < 1e-9);
    }

    #[test]
    fn a_scaled_goal_rotation_keeps_a_face_down_and_scales_its_heading() {
        let q =
            |r: [f64; 3]| UnitQuaternion::from_scaled_axis(Vector3::from(r).map(f64::to_radians));
        let deg = std::f64::consts::PI / 180.0;
        // Onto the +x face, then turned 30° about the vertical: the same face down, 24°.
        let on_side = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 90.0 * deg);
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30.0 * deg) * on_side;
        let goal: [f64; 3] = turned.scaled_axis().map(f64::to_degrees).into();
        let want = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 24.0 * deg) * on_side;
        assert!(q(scale_rotation(goal, 0.8)).angle_to(&want) < 1e-9);
        // A tilt onto the side alone stays a quarter turn; a turn about z scales as before; so
        // does a tilt that does not rest the cube on a face, and a cube upside down keeps its
        // top down.
        assert!(q(scale_rotation([0.0, 90.0, 0.0], 1.07)).angle_to(&on_side) < 1e-9);
        let yaw = scale_rotation([0.0, 0.0, 135.0], 0.8);
        assert!(q(yaw).angle_to(&q([0.0, 0.0, 108.0])) < 1e-9);
        assert_eq!(scale_rotation([45.0, 0.0, 0.0], 0.5), [22.5, 0.0, 0.0]);
        let flipped = scale_rotation([180.0, 0.0, 0.0], 0.9);
        assert!((q(flipped) * Vector3::z()).z < -1.0 + 1e-9);
    }

    #[test]
    fn a_goal_resting_on_a_side_rests_on_it_in_every_variant() {
        // tilt_slide: onto the +x face at (0.10, 0.05, 0.05), with the size and the goal drawn.
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/campaigns/goals.toml");
        let c = Campaign::load(&file).unwrap();
        let on_side =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let mut seen = 0;
        for i in 0..c.len() {
            let v = c.variant(i).unwrap();
            let Loaded::Goal(g) = &v.believed else {
                panic!("a goal-only suite")
            };
            if !v.base.ends_with("tilt_slide.toml") {
                continue;
            }
            let (s, k) = (v.params["task.size_scale"], v.params["task.goal_scale"]);
            let p = g.goal.translation.vector;
            assert!(
                (p - Vector3::new(0.10 * k, 0.05 * k, 0.05 * s)).norm() < 1e-12,
                "{p}"
            );
            assert!(g.goal.rotation.angle_to(&on_side) < 1e-9);
            seen += 1;
        }
        assert!(seen > 0);
    }

    #[test]
    fn a_variant_is_reproduced_by_its_index_alone() {
        let c = table2();
        let (a, b, other) = (
            c.variant(7).unwrap(),
            c.variant(7).unwrap(),
            c.variant(8).unwrap(),
        );
        assert_eq!(a.params, b.params);
        assert_ne!(a.params, other.params);
        let mass = |v: &Variant| v.believed.scenario().unwrap().task().object.mass;
        assert_eq!(mass(&a), mass(&b));
        // Base scenario index / count: 200 of each primitive, in suite order.
        assert!(c.variant(199).unwrap().base.ends_with("S.toml"));
        assert!(c.variant(200).unwrap().base.ends_with("SC.toml"));
        assert!(c.variant(999).unwrap().base.ends_with("P.toml"));
    }

    #[test]
    fn draws_stay_in_their_ranges_and_reach_the_scenarios() {
        let c = table2();
        for i in (0..c.len()).step_by(37) {
            let v = c.variant(i).unwrap();
            let p = |name: &str| v.params[name];
            let (believed, world) = (
                v.believed.scenario().unwrap().task(),
                v.world.scenario().unwrap().task(),
            );
            assert!((0.25..=1.0).contains(&p("task.mass_kg")));
            assert!((0.8..=1.2).contains(&p("world.mu_factor")));
            assert_eq!(believed.object.mass, p("task.mass_kg"));
            assert!((believed.object.size.x - 0.1 * p("task.size_scale")).abs() < 1e-12);
            assert_eq!(believed.object.mu, p("task.mu"));
            assert_eq!(believed.ground.mu, p("task.mu_ground"));
            // The world differs from the belief only by the world factors.
            let mu = believed.object.mu * p("world.mu_factor");
            assert!((world.object.mu - mu).abs() < 1e-12);
            assert_eq!(world.object.mass, believed.object.mass);
            assert_eq!(world.trajectory.len(), believed.trajectory.len());
        }
    }
}
