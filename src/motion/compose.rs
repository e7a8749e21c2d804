//! Object motions that reach a goal pose: compositions of primitive segments with continuous
//! parameters (how far each slides, turns, lifts or pivots), fewest segments first.
//!
//! A goal relative to the start is split into a tilt (a swing about a horizontal axis, which
//! only pivots P make), a turn about the vertical (R, or SC together with a slide), a horizontal
//! offset (S, SC, or a lift-and-place with L) and a vertical offset (L). Each part is cut into
//! as few segments as keep every segment within its primitive's range ([`SegmentRanges`], the
//! ranges of SPEC §1 the planner is made for), then into one more, since a shorter segment may
//! be reachable where a longer one is not. Every composition is checked by chaining its
//! segments' goals from the start: it lands on the goal pose within 1 µm and 1 µrad.

use super::primitive::{Goal, Primitive};
use crate::world::BoxObject;
use nalgebra::{Isometry3, UnitQuaternion, Vector2, Vector3};
use std::f64::consts::PI;
use std::fmt;

/// How far one segment of each primitive may move the object: the ranges SPEC §1 draws the
/// primitives' goals from (and the learned guide is trained on), plus the carry of a lifted
/// object, which SPEC does not bound (the curved slide's ranges are used for it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentRanges {
    /// S: horizontal offset [m] (SPEC: Δy ∈ ±0.10 m).
    pub slide_m: f64,
    /// SC: each horizontal axis [m] and the turn [rad] (SPEC: ±0.05 m, ±45°).
    pub curve_m: f64,
    /// SC turn [rad].
    pub curve_rad: f64,
    /// R: turn about the vertical [rad] (SPEC: ±90°).
    pub turn_rad: f64,
    /// L: vertical offset [m] (SPEC: [0, 0.10] m; down as well, to place).
    pub lift_m: f64,
    /// L: horizontal carry per segment, each axis [m].
    pub carry_m: f64,
    /// L: turn while carried [rad].
    pub carry_rad: f64,
    /// P: pivot angle [rad] (SPEC: [0, 45°]).
    pub pivot_rad: f64,
    /// How high a lift-and-place lifts the object [m].
    pub lift_and_place_m: f64,
}

impl Default for SegmentRanges {
    fn default() -> Self {
        let deg = PI / 180.0;
        Self {
            slide_m: 0.10,
            curve_m: 0.05,
            curve_rad: 45.0 * deg,
            turn_rad: 90.0 * deg,
            lift_m: 0.10,
            carry_m: 0.05,
            carry_rad: 45.0 * deg,
            pivot_rad: 45.0 * deg,
            lift_and_place_m: 0.03,
        }
    }
}

/// A candidate object motion: named by how it is made, its segments in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Composition {
    /// What the motion does, e.g. "turn then slide".
    pub family: String,
    /// The segments' goals, each relative to where the previous one ends.
    pub segments: Vec<Goal>,
}

/// Offsets below 0.1 mm and angles below 0.06° are no motion.
const TINY_M: f64 = 1e-4;
const TINY_RAD: f64 = 1e-3;

/// Every composition of the `allowed` primitives with at most `max_segments` segments that
/// moves `object` from `start` to `goal`, fewest segments first; or why there is none.
pub fn compositions(
    start: &Isometry3<f64>,
    goal: &Isometry3<f64>,
    object: &BoxObject,
    allowed: &[Primitive],
    max_segments: usize,
    ranges: &SegmentRanges,
) -> Result<Vec<Composition>, String> {
    let mut maker = Maker {
        allowed,
        max: max_segments,
        r: ranges,
        object,
        why_not: Vec::new(),
        found: Vec::new(),
    };
    let delta = goal.translation.vector - start.translation.vector;
    let turn = goal.rotation * start.rotation.inverse();
    let (yaw, swing) = swing_twist(&turn);
    if delta.norm() < TINY_M && turn.angle() < TINY_RAD {
        return Err("the goal is the start pose: there is nothing to move".into());
    }
    if swing.angle() < TINY_RAD {
        maker.untilted(delta, yaw);
    } else {
        maker.tilted(start, goal, &turn, yaw);
    }
    let mut found: Vec<Composition> = maker
        .found
        .into_iter()
        .filter(|c| lands_on(c, start, goal, object))
        .collect();
    found.sort_by_key(|c| c.segments.len());
    found.dedup();
    match found.is_empty() {
        false => Ok(found),
        true => {
            let mut why = maker.why_not;
            why.dedup();
            Err(match why.is_empty() {
                true => "no composition of the allowed primitives reaches it".into(),
                false => why.join("; "),
            })
        }
    }
}

/// The turn `q` as yaw ψ about the world vertical and a swing about a horizontal axis, so that
/// q = R_z(ψ)·swing (the swing first); ψ ∈ (−π, π].
pub fn swing_twist(q: &UnitQuaternion<f64>) -> (f64, UnitQuaternion<f64>) {
    let (w, z) = (q.w, q.k);
    if w.hypot(z) < 1e-12 {
        return (0.0, *q);
    }
    let mut yaw = 2.0 * z.atan2(w);
    if yaw > PI {
        yaw -= 2.0 * PI;
    } else if yaw <= -PI {
        yaw += 2.0 * PI;
    }
    let twist = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    (yaw, twist.inverse() * q)
}

/// The composition's segments chained from `start` end on `goal`.
fn lands_on(c: &Composition, start: &Isometry3<f64>, goal: &Isometry3<f64>, o: &BoxObject) -> bool {
    let end = end_pose(start, &c.segments, o);
    (end.translation.vector - goal.translation.vector).norm() < 1e-6
        && end.rotation.angle_to(&goal.rotation) < 1e-6
}

/// Where the object that starts at `start` ends when it is tipped into `rotation` by pivots
/// (of at most the pivot range each, about its bottom edges, rolling on past a face) and then
/// turned in place about the vertical; `None` if `rotation` does not tilt it.
pub fn pivoted_pose(
    start: &Isometry3<f64>,
    rotation: &UnitQuaternion<f64>,
    object: &BoxObject,
    ranges: &SegmentRanges,
) -> Option<Isometry3<f64>> {
    let turn = rotation * start.rotation.inverse();
    let (_, swing) = swing_twist(&turn);
    if swing.angle() < TINY_RAD {
        return None;
    }
    let n = pieces(swing.angle(), ranges.pivot_rad);
    let end = end_pose(
        start,
        &pivot_pieces(start, swing.scaled_axis(), n, object),
        object,
    );
    Some(Isometry3::from_parts(end.translation, *rotation))
}

/// Pivots that together turn the object at `start` by the rotation vector `phi`, each at most
/// |φ|/n: a pivot turns about the bottom edge it starts on, so one that would turn the object
/// past landing on the next face (and through the ground) stops where it lands, and the next
/// turns about the new bottom edge.
fn pivot_pieces(start: &Isometry3<f64>, phi: Vector3<f64>, n: usize, o: &BoxObject) -> Vec<Goal> {
    let total = phi.norm();
    let axis = phi / total;
    let most = total / n as f64;
    let floor = o.lowest_z(start);
    let pivot = |angle: f64| Goal {
        primitive: Primitive::P,
        offset: None,
        rotation: axis * angle,
    };
    let clears = |pose: &Isometry3<f64>, angle: f64| {
        o.lowest_z(&pivot(angle).resolve(pose, o)) >= floor - 1e-9
    };
    let (mut out, mut pose, mut done) = (Vec::new(), *start, 0.0);
    while total - done > 1e-9 {
        let mut angle = most.min(total - done);
        if !clears(&pose, angle) {
            // Bisect for the landing, to 1e-12 m of the floor (round-off is ~1e-17), far
            // inside the 1e-9 the next pivot is checked with, so it starts on the new edge.
            let above = |a: f64| o.lowest_z(&pivot(a).resolve(&pose, o)) >= floor - 1e-12;
            let (mut lo, mut hi) = (0.0, angle);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if above(mid) { lo = mid } else { hi = mid }
            }
            angle = lo;
        }
        if angle < 1e-6 || out.len() > 4 * n + 8 {
            break; // no pivot about this edge goes that way: the composition will not land
        }
        out.push(pivot(angle));
        pose = pivot(angle).resolve(&pose, o);
        done += angle;
    }
    out
}

/// Where `segments` leave the object that starts at `start`.
pub fn end_pose(start: &Isometry3<f64>, segments: &[Goal], object: &BoxObject) -> Isometry3<f64> {
    segments
        .iter()
        .fold(*start, |pose, g| g.resolve(&pose, object))
}

/// Segments needed to cut `amount` into pieces of at most `limit` (at least one).
fn pieces(amount: f64, limit: f64) -> usize {
    ((amount / limit) - 1e-9).ceil().max(1.0) as usize
}

fn segment(primitive: Primitive, offset: Option<Vector3<f64>>, yaw: f64) -> Goal {
    Goal {
        primitive,
        offset,
        rotation: Vector3::z() * yaw,
    }
}

/// Collects compositions and the reasons families were left out.
struct Maker<'a> {
    allowed: &'a [Primitive],
    max: usize,
    r: &'a SegmentRanges,
    object: &'a BoxObject,
    why_not: Vec<String>,
    found: Vec<Composition>,
}

impl Maker<'_> {
    fn allows(&self, p: Primitive) -> bool {
        self.allowed.contains(&p)
    }

    /// Adds `family` made by `make(n)` for the fewest pieces `n0` and one more, within the
    /// segment limit (`per_piece` segments per piece, `extra` segments besides).
    fn add(
        &mut self,
        family: &str,
        n0: usize,
        per_piece: usize,
        extra: usize,
        make: impl Fn(usize) -> Vec<Goal>,
    ) {
        let mut any = false;
        for n in [n0, n0.saturating_add(1)] {
            if n.saturating_mul(per_piece).saturating_add(extra) <= self.max {
                self.found.push(Composition {
                    family: family.to_string(),
                    segments: make(n),
                });
                any = true;
            }
        }
        if !any {
            self.why_not.push(format!(
                "a {family} needs {} segments, more than the {} allowed",
                n0.saturating_mul(per_piece).saturating_add(extra),
                self.max
            ));
        }
    }

    /// A goal with the object's up axis kept: a planar part (offset d, yaw ψ) and a height.
    fn untilted(&mut self, delta: Vector3<f64>, yaw: f64) {
        let d = Vector2::new(delta.x, delta.y);
        let dz = delta.z;
        if dz.abs() < TINY_M {
            self.planar(d, yaw, Vec::new(), Vec::new());
            return;
        }
        if !self.allows(Primitive::L) {
            self.why_not.push(format!(
                "the goal is {:.1} cm {} the start; only L lifts or places and it is not allowed",
                dz.abs() * 100.0,
                if dz > 0.0 { "above" } else { "below" }
            ));
            return;
        }
        let r = self.r;
        let planar = d.norm() >= TINY_M || yaw.abs() >= TINY_RAD;
        if planar {
            // Carried all the way: every segment moves up (or down), across and turns alike.
            let n0 = pieces(dz.abs(), r.lift_m)
                .max(pieces(d.x.abs().max(d.y.abs()), r.carry_m))
                .max(pieces(yaw.abs(), r.carry_rad));
            self.add(
                if dz > 0.0 {
                    "carried lift"
                } else {
                    "carried placement"
                },
                n0,
                1,
                0,
                |n| vec![segment(Primitive::L, Some(delta / n as f64), yaw / n as f64); n],
            );
        }
        // On the ground first, then straight up (a lift), or down first, then on the ground.
        let n_lift = pieces(dz.abs(), r.lift_m);
        let vertical =
            |n: usize| vec![segment(Primitive::L, Some(Vector3::z() * dz / n as f64), 0.0); n];
        if planar && n_lift >= self.max {
            self.why_not.push(format!(
                "a height change of {:.1} cm needs {n_lift} segments besides the planar ones, \
                 {} are allowed",
                dz.abs() * 100.0,
                self.max
            ));
        } else if planar {
            if dz > 0.0 {
                self.planar(d, yaw, Vec::new(), vertical(n_lift));
            } else {
                self.planar(d, yaw, vertical(n_lift), Vec::new());
            }
        } else {
            self.add(
                if dz > 0.0 { "lift" } else { "placement" },
                n_lift,
                1,
                0,
                vertical,
            );
        }
    }

    /// Planar motions (offset d, yaw ψ) of an object on the ground, between `before` and
    /// `after` (segments of other parts).
    fn planar(&mut self, d: Vector2<f64>, yaw: f64, before: Vec<Goal>, after: Vec<Goal>) {
        let r = *self.r;
        let extra = before.len() + after.len();
        let wrap = |mid: Vec<Goal>| [before.clone(), mid, after.clone()].concat();
        let moves = d.norm() >= TINY_M;
        let turns = yaw.abs() >= TINY_RAD;
        let off = |v: Vector2<f64>| Some(Vector3::new(v.x, v.y, 0.0));
        if !moves && !turns {
            if extra > 0 {
                self.add("tilt", 1, 0, extra, |_| wrap(Vec::new()));
            }
            return;
        }
        if moves && !turns && self.allows(Primitive::S) {
            self.add("slide", pieces(d.norm(), r.slide_m), 1, extra, |n| {
                wrap(vec![segment(Primitive::S, off(d / n as f64), 0.0); n])
            });
        }
        if turns && !moves && self.allows(Primitive::R) {
            let n0 = pieces(yaw.abs(), r.turn_rad);
            self.add("turn", n0, 1, extra, |n| {
                wrap(vec![
                    segment(
                        Primitive::R,
                        Some(Vector3::zeros()),
                        yaw / n as f64
                    );
                    n
                ])
            });
        }
        if turns && moves && self.allows(Primitive::SC) {
            let n0 =
                pieces(d.x.abs().max(d.y.abs()), r.curve_m).max(pieces(yaw.abs(), r.curve_rad));
            self.add("curved slide", n0, 1, extra, |n| {
                wrap(vec![
                    segment(
                        Primitive::SC,
                        off(d / n as f64),
                        yaw / n as f64
                    );
                    n
                ])
            });
        }
        if turns && moves && self.allows(Primitive::R) && self.allows(Primitive::S) {
            let nr = pieces(yaw.abs(), r.turn_rad);
            let ns = pieces(d.norm(), r.slide_m);
            // Built only when short enough: a far goal needs more segments than can be held.
            let turn = || vec![segment(Primitive::R, Some(Vector3::zeros()), yaw / nr as f64); nr];
            let slide = || vec![segment(Primitive::S, off(d / ns as f64), 0.0); ns];
            self.add("turn then slide", 1, nr.saturating_add(ns), extra, |_| {
                wrap([turn(), slide()].concat())
            });
            self.add("slide then turn", 1, nr.saturating_add(ns), extra, |_| {
                wrap([slide(), turn()].concat())
            });
        }
        if self.allows(Primitive::L) && before.is_empty() && after.is_empty() {
            // Up and across half way, then across and down: the object never slides.
            let k0 = pieces(d.x.abs().max(d.y.abs()) / 2.0, r.carry_m)
                .max(pieces(yaw.abs() / 2.0, r.carry_rad));
            let h = r.lift_and_place_m;
            self.add("lift and place", k0, 2, 0, |k| {
                let step = d / (2 * k) as f64;
                let rise = h / k as f64;
                let up = segment(
                    Primitive::L,
                    Some(Vector3::new(step.x, step.y, rise)),
                    yaw / (2 * k) as f64,
                );
                let down = segment(
                    Primitive::L,
                    Some(Vector3::new(step.x, step.y, -rise)),
                    yaw / (2 * k) as f64,
                );
                [vec![up; k], vec![down; k]].concat()
            });
        }
        if self.found.is_empty() {
            self.why_not.push(format!(
                "moving {:.1} cm and turning {:.1}° on the ground needs S, SC, R or L; allowed: {}",
                d.norm() * 100.0,
                yaw.to_degrees(),
                names(self.allowed)
            ));
        }
    }

    /// A goal that tilts the object: pivots (P) about a bottom edge, with the planar rest of the
    /// motion before or after them.
    fn tilted(
        &mut self,
        start: &Isometry3<f64>,
        goal: &Isometry3<f64>,
        turn: &UnitQuaternion<f64>,
        yaw: f64,
    ) {
        let (_, swing) = swing_twist(turn);
        let tilt = swing.angle();
        if !self.allows(Primitive::P) {
            self.why_not.push(format!(
                "the goal tilts the object {:.1}° about a horizontal axis; only P (pivot) tilts \
                 it and the allowed primitives are {}",
                tilt.to_degrees(),
                names(self.allowed)
            ));
            return;
        }
        let twist = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let p1 = goal.translation.vector;
        let n0 = pieces(tilt, self.r.pivot_rad);
        for n in [n0, n0.saturating_add(1)] {
            if n > self.max {
                self.why_not.push(format!(
                    "a tilt of {:.1}° needs {n0} pivots, more than the {} segments allowed",
                    tilt.to_degrees(),
                    self.max
                ));
                break;
            }
            // Tilt first (swing in world axes), then the planar rest.
            let pivots = pivot_pieces(start, swing.scaled_axis(), n, self.object);
            let after_tilt = end_pose(start, &pivots, self.object);
            let rest = p1 - after_tilt.translation.vector;
            if rest.z.abs() < 1e-6 {
                let k = self.found.len();
                self.planar(Vector2::new(rest.x, rest.y), yaw, pivots, Vec::new());
                self.name_since(k, "tilt then ");
            }
            // The planar part first (turned by ψ), then the tilt about the turned axis.
            let swing_after = *turn * twist.inverse();
            let turned = Isometry3::from_parts(start.translation, twist * start.rotation);
            let pivots = pivot_pieces(&turned, swing_after.scaled_axis(), n, self.object);
            let shift = end_pose(&turned, &pivots, self.object).translation.vector
                - turned.translation.vector;
            let before = p1 - shift - start.translation.vector;
            if before.z.abs() < 1e-6 {
                let k = self.found.len();
                self.planar(Vector2::new(before.x, before.y), yaw, Vec::new(), pivots);
                self.name_since(k, "then tilt");
            }
        }
        if self.found.is_empty() {
            self.why_not.push(format!(
                "no pivot about a bottom edge tilts the object {:.1}° and leaves it at the goal's height",
                tilt.to_degrees()
            ));
        }
    }

    /// Names the compositions found since the `k`-th as tilts: "tilt then …" before the
    /// planar family, "… then tilt" after it; a bare tilt stays "tilt".
    fn name_since(&mut self, k: usize, part: &str) {
        for c in &mut self.found[k..] {
            if c.family != "tilt" {
                c.family = match part.ends_with(' ') {
                    true => format!("{part}{}", c.family),
                    false => format!("{} {part}", c.family),
                };
            }
        }
    }
}

/// The primitives' names, e.g. `[S, R]`.
fn names(ps: &[Primitive]) -> String {
    let n: Vec<String> = ps.iter().map(|p| format!("{p:?}")).collect();
    format!("[{}]", n.join(", "))
}

/// `[x, y, z]` with one decimal, −0.0 written as 0.0.
fn triple(v: Vector3<f64>) -> String {
    let c = v.map(|x| if x.abs() < 0.05 { 0.0 } else { x });
    format!("[{:.1}, {:.1}, {:.1}]", c.x, c.y, c.z)
}

impl fmt::Display for Composition {
    /// `turn then slide: R 0,0,0 cm z+60.0°; S 0,6.0,0 cm`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:", self.family)?;
        for (i, g) in self.segments.iter().enumerate() {
            let sep = if i == 0 { " " } else { "; " };
            write!(f, "{sep}{:?}", g.primitive)?;
            if let Some(o) = g.offset.filter(|o| o.norm() >= TINY_M) {
                write!(f, " {} cm", triple(o * 100.0))?;
            }
            let r = g.rotation.map(f64::to_degrees);
            if r.norm() >= TINY_RAD.to_degrees() {
                write!(f, " {}°", triple(r))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Primitive; 5] = Primitive::ALL;

    fn resting() -> Isometry3<f64> {
        Isometry3::translation(0.0, 0.0, 0.05)
    }

    fn pose(p: [f64; 3], rot_deg: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Vector3::from(p).into(),
            UnitQuaternion::from_scaled_axis(Vector3::from(rot_deg).map(f64::to_radians)),
        )
    }

    fn first(goal: Isometry3<f64>, allowed: &[Primitive]) -> Composition {
        compositions(
            &resting(),
            &goal,
            &BoxObject::default(),
            allowed,
            4,
            &SegmentRanges::default(),
        )
        .unwrap()
        .remove(0)
    }

    #[test]
    fn a_turn_of_180_degrees_is_two_turns_of_90() {
        let c = first(pose([0.0, 0.0, 0.05], [0.0, 0.0, 180.0]), &ALL);
        assert_eq!(c.family, "turn");
        assert_eq!(c.segments.len(), 2);
        for s in &c.segments {
            assert!((s.rotation.z.abs() - PI / 2.0).abs() < 1e-12, "{c}");
        }
    }

    #[test]
    fn a_tilt_onto_the_next_face_is_two_pivots_that_end_where_the_edge_rotation_puts_it() {
        // 90° about the +x bottom edge (x = 0.05, z = 0): the centre goes from (0, 0, 0.05)
        // to (0.10, 0, 0.05), by rotating (−0.05, 0, 0.05) about y.
        let goal = pose([0.10, 0.0, 0.05], [0.0, 90.0, 0.0]);
        let c = first(goal, &ALL);
        assert_eq!(c.segments.len(), 2, "{c}");
        assert!(c.segments.iter().all(|s| s.primitive == Primitive::P));
        let end = end_pose(&resting(), &c.segments, &BoxObject::default());
        assert!((end.translation.vector - Vector3::new(0.10, 0.0, 0.05)).norm() < 1e-9);
    }

    #[test]
    fn a_tilt_past_a_face_rolls_on_over_the_next_edge() {
        // 135° about y: 90° about the +x bottom edge onto the +x face (centre at x = 0.10),
        // then 45° about the next bottom edge (x = 0.15): the centre goes to
        // (0.15 + 0.05·√2·sin 0°, …): rotating (−0.05, 0, 0.05) by 45° about that edge.
        let rot = UnitQuaternion::from_scaled_axis(Vector3::y() * 135f64.to_radians());
        let o = BoxObject::default();
        let end = pivoted_pose(&resting(), &rot, &o, &SegmentRanges::default()).unwrap();
        let expected = Vector3::new(0.15, 0.0, 0.05 * 2f64.sqrt());
        assert!((end.translation.vector - expected).norm() < 1e-9, "{end}");
        let c = first(end, &ALL);
        assert_eq!((c.family.as_str(), c.segments.len()), ("tilt", 3));
    }

    #[test]
    fn a_tilt_just_past_a_face_lands_on_it_and_pivots_on_over_the_next_edge() {
        // 103.5° in pieces of at most 34.5°: 34.5°, 34.5°, then 21° lands the cube on its +x
        // face (90°), and 13.5° more turn it about the next edge (x = 0.15).
        let rot = UnitQuaternion::from_scaled_axis(Vector3::y() * 103.5f64.to_radians());
        let o = BoxObject::default();
        let pieces = pivot_pieces(&resting(), rot.scaled_axis(), 3, &o);
        let deg: Vec<f64> = pieces
            .iter()
            .map(|g| g.rotation.norm().to_degrees())
            .collect();
        assert_eq!(deg.len(), 4, "{deg:?}");
        for (got, want) in deg.iter().zip([34.5, 34.5, 21.0, 13.5]) {
            assert!((got - want).abs() < 1e-6, "{deg:?}");
        }
        let end = end_pose(&resting(), &pieces, &o);
        assert!(o.lowest_z(&end) > -1e-9);
        // Closed form: (−0.05, 0, 0.05) rotated 13.5° about y, about the edge at x = 0.15.
        let a = 13.5f64.to_radians();
        let expected = Vector3::new(
            0.15 - 0.05 * a.cos() + 0.05 * a.sin(),
            0.0,
            0.05 * a.sin() + 0.05 * a.cos(),
        );
        assert!((end.translation.vector - expected).norm() < 1e-9, "{end}");
    }

    #[test]
    fn a_tilt_past_a_face_of_a_smaller_box_is_four_pivots() {
        // A campaign variant: an 8.1 cm cube tilted 102.8°: 34.3°, 34.3°, the landing 21.4°
        // and 12.8° about the new edge (round-off at the landing once split the last piece).
        let size = 0.1 * 0.811389373861652;
        let o = BoxObject::solid(Vector3::new(size, size, size), 0.5, 0.8);
        let start = Isometry3::translation(0.0, 0.0, size / 2.0);
        let angle = (90.0 * 1.142641902483923f64).to_radians();
        let rot = UnitQuaternion::from_scaled_axis(Vector3::y() * angle);
        let pieces = pivot_pieces(&start, rot.scaled_axis(), 3, &o);
        assert_eq!(pieces.len(), 4);
        let goal = pivoted_pose(&start, &rot, &o, &SegmentRanges::default()).unwrap();
        let all = compositions(&start, &goal, &o, &ALL, 4, &SegmentRanges::default()).unwrap();
        assert_eq!(all[0].segments.len(), 4, "{}", all[0]);
        assert!(o.lowest_z(&end_pose(&start, &pieces, &o)) > -1e-9);
    }

    #[test]
    fn a_long_slide_is_cut_into_segments_within_the_slide_range() {
        let c = first(pose([0.0, 0.25, 0.05], [0.0; 3]), &ALL);
        assert_eq!((c.family.as_str(), c.segments.len()), ("slide", 3));
        let o = c.segments[0].offset.unwrap();
        assert!((o - Vector3::new(0.0, 0.25 / 3.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn a_slide_with_a_turn_within_one_curved_slide_is_one_segment() {
        let c = first(pose([0.0, 0.04, 0.05], [0.0, 0.0, 30.0]), &ALL);
        assert_eq!((c.family.as_str(), c.segments.len()), ("curved slide", 1));
    }

    #[test]
    fn without_slides_a_move_on_the_ground_is_a_lift_and_place() {
        let c = first(pose([0.0, 0.06, 0.05], [0.0; 3]), &[Primitive::L]);
        assert_eq!((c.family.as_str(), c.segments.len()), ("lift and place", 2));
        assert!((c.segments[0].offset.unwrap().z - 0.03).abs() < 1e-12);
    }

    #[test]
    fn every_composition_lands_on_the_goal_and_shorter_ones_come_first() {
        let goal = pose([0.03, 0.12, 0.05], [0.0, 0.0, 120.0]);
        let all = compositions(
            &resting(),
            &goal,
            &BoxObject::default(),
            &ALL,
            4,
            &SegmentRanges::default(),
        )
        .unwrap();
        assert!(all.len() >= 3);
        assert!(
            all.windows(2)
                .all(|w| w[0].segments.len() <= w[1].segments.len())
        );
        for c in &all {
            assert!(lands_on(c, &resting(), &goal, &BoxObject::default()), "{c}");
        }
    }

    #[test]
    fn a_tilt_without_pivots_is_unreachable_and_says_why() {
        let goal = pose([0.10, 0.0, 0.05], [0.0, 90.0, 0.0]);
        let err = compositions(
            &resting(),
            &goal,
            &BoxObject::default(),
            &[Primitive::S, Primitive::R],
            4,
            &SegmentRanges::default(),
        )
        .unwrap_err();
        assert!(err.contains("only P (pivot)"), "{err}");
    }

    #[test]
    fn too_few_segments_is_unreachable_and_says_how_many_are_needed() {
        let goal = pose([0.0, 0.45, 0.05], [0.0; 3]);
        let err = compositions(
            &resting(),
            &goal,
            &BoxObject::default(),
            &[Primitive::S],
            4,
            &SegmentRanges::default(),
        )
        .unwrap_err();
        assert!(err.contains("needs 5 segments"), "{err}");
    }

    #[test]
    fn swing_and_twist_recompose_the_rotation() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.4, 1.2);
        let (yaw, swing) = swing_twist(&q);
        let back = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * swing;
        assert!(back.angle_to(&q) < 1e-12);
        assert!(swing.axis().is_none_or(|a| a.z.abs() < 1e-12));
    }
}
