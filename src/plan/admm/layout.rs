//! Where every unknown of the contact optimisation lives: force variables per step (z) and
//! location variables per block of constant region (x).

use crate::plan::sequence::ContactSequence;
use crate::task::Task;
use nalgebra::{Matrix3, Matrix3x2, Point2, Vector3};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// A run of consecutive steps during which one finger stays on one region: one contact
/// location on the object for the whole run (sticking).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Block {
    /// Finger index (0-based).
    pub finger: usize,
    /// Region number (1-based).
    pub region: usize,
    /// The steps of the run.
    pub steps: Range<usize>,
}

/// A finger in contact at one step.
#[derive(Debug, Clone)]
pub(crate) struct FingerSlot {
    /// Finger index.
    pub finger: usize,
    /// Block index in [`Layout::blocks`].
    pub block: usize,
    /// First of the 3 force variables (world frame).
    pub var: usize,
    /// Outward region normal, world frame.
    pub normal: Vector3<f64>,
    /// Region tangents, world frame.
    pub tangents: [Vector3<f64>; 2],
}

/// A ground contact at one step.
#[derive(Debug, Clone)]
pub(crate) struct GroundSlot {
    /// Lever from the centre of mass, world axes [m].
    pub lever: Vector3<f64>,
    /// First variable: 3 force components if sticking, 1 normal force if sliding.
    pub var: usize,
    /// Unit force direction per unit normal force for a sliding contact: ẑ − μₑ·ŝ.
    pub sliding: Option<Vector3<f64>>,
}

/// All unknowns of one step.
#[derive(Debug, Clone, Default)]
pub(crate) struct StepSlots {
    /// The fingers in contact.
    pub fingers: Vec<FingerSlot>,
    /// The ground contacts.
    pub ground: Vec<GroundSlot>,
    /// The variables of this step: `vars.start .. vars.end`.
    pub vars: Range<usize>,
}

/// The world forces of one step, in the order of its slots [N].
#[derive(Debug, Clone)]
pub(crate) struct StepForces {
    /// One per finger slot.
    pub fingers: Vec<Vector3<f64>>,
    /// One per ground slot.
    pub ground: Vec<Vector3<f64>>,
}

/// The whole variable layout of one (task, sequence) pair.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// The unknowns of every step.
    pub steps: Vec<StepSlots>,
    /// Blocks of constant region: one location variable (2 coordinates) each.
    pub blocks: Vec<Block>,
    /// Number of force variables.
    pub n: usize,
    /// Rotation of the object at every step (levers rotate with it).
    pub rotations: Vec<Matrix3<f64>>,
}

/// Blocks of one sequence and the block each finger is in at every step.
struct BlockMap {
    /// Maximal runs of one finger on one region, in order of their first step.
    blocks: Vec<Block>,
    /// `block_of[t][c]`: the block finger c is in at step t (`None` when free).
    block_of: Vec<Vec<Option<usize>>>,
}

impl BlockMap {
    /// Splits every finger's regions over the steps into maximal runs of one region.
    fn new(task: &Task, seq: &ContactSequence) -> Self {
        let d = task.trajectory.timing.mode_steps;
        let n_fingers = task.fingers.len();
        let mut blocks: Vec<Block> = Vec::new();
        let mut open: Vec<Option<usize>> = vec![None; n_fingers];
        let mut block_of = vec![vec![None; n_fingers]; task.trajectory.len()];
        for (t, row) in block_of.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                let region = seq.region_at(c, t, d);
                if region == 0 {
                    open[c] = None;
                    continue;
                }
                let idx = match open[c] {
                    Some(b) if blocks[b].region == region => {
                        blocks[b].steps.end = t + 1;
                        b
                    }
                    _ => {
                        blocks.push(Block {
                            finger: c,
                            region,
                            steps: t..t + 1,
                        });
                        blocks.len() - 1
                    }
                };
                open[c] = Some(idx);
                *cell = Some(idx);
            }
        }
        Self { blocks, block_of }
    }
}

impl Layout {
    /// Lays out the variables of `seq` (checked against `task` beforehand).
    pub fn new(task: &Task, seq: &ContactSequence) -> Self {
        let BlockMap { blocks, block_of } = BlockMap::new(task, seq);
        let mut n = 0;
        let mut steps = Vec::with_capacity(block_of.len());
        let mut rotations = Vec::with_capacity(block_of.len());
        for (t, row) in block_of.iter().enumerate() {
            let rot = *task.trajectory.steps[t]
                .pose
                .rotation
                .to_rotation_matrix()
                .matrix();
            steps.push(step_slots(task, &blocks, row, rot, t, &mut n));
            rotations.push(rot);
        }
        Self {
            steps,
            blocks,
            n,
            rotations,
        }
    }

    /// Lever of block `b`'s contact point from the centre of mass at step `t`, world axes,
    /// for tangent coordinates `uv` [m].
    pub fn lever(&self, task: &Task, b: usize, uv: &Point2<f64>, t: usize) -> Vector3<f64> {
        let region = task
            .region(self.blocks[b].region)
            .expect("checked sequence");
        self.rotations[t] * region.point(uv).coords
    }

    /// d(lever)/d(uv) at step `t`: R·[t₁ t₂] (3×2).
    pub fn lever_jacobian(&self, task: &Task, b: usize, t: usize) -> Matrix3x2<f64> {
        let region = task
            .region(self.blocks[b].region)
            .expect("checked sequence");
        self.rotations[t] * Matrix3x2::from_columns(&region.tangents)
    }

    /// The world force of every finger slot and ground slot at step `t` from the variables.
    pub fn forces(&self, t: usize, z: &[f64]) -> StepForces {
        let s = &self.steps[t];
        let v3 = |i: usize| Vector3::new(z[i], z[i + 1], z[i + 2]);
        let fingers = s.fingers.iter().map(|f| v3(f.var)).collect();
        let ground = s
            .ground
            .iter()
            .map(|g| match g.sliding {
                Some(dir) => dir * z[g.var],
                None => v3(g.var),
            })
            .collect();
        StepForces { fingers, ground }
    }
}

/// The slots of step `t` (finger `c` in block `row[c]`, rotation `rot`), their variables
/// numbered from `*n` on; advances `*n` past them.
fn step_slots(
    task: &Task,
    blocks: &[Block],
    row: &[Option<usize>],
    rot: Matrix3<f64>,
    t: usize,
    n: &mut usize,
) -> StepSlots {
    let start = *n;
    let mut slots = StepSlots::default();
    for (c, cell) in row.iter().enumerate() {
        if let Some(block) = *cell {
            let region = task.region(blocks[block].region).expect("checked sequence");
            slots.fingers.push(FingerSlot {
                finger: c,
                block,
                var: *n,
                normal: rot * region.normal,
                tangents: [rot * region.tangents[0], rot * region.tangents[1]],
            });
            *n += 3;
        }
    }
    for g in &task.ground_contacts[t] {
        let sliding = g.sliding.map(|s| Vector3::z() - s * task.ground.mu);
        slots.ground.push(GroundSlot {
            lever: g.lever,
            var: *n,
            sliding,
        });
        *n += if sliding.is_some() { 1 } else { 3 };
    }
    slots.vars = start..*n;
    slots
}
