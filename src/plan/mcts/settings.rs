//! The search's settings (`[planner.mcts]`) and how it picks a child on the way down.

use crate::settings::{Invalid, at_least_one, non_negative, unit_interval};
use serde::{Deserialize, Serialize};

/// Search settings, the `[planner.mcts]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MctsSettings {
    /// Exploration constant c of PUCT (default 0.5).
    pub c_puct: f64,
    /// Evaluations before giving up (default 50, paper IV-D).
    pub budget: usize,
    /// Seed of the tie-breaking and rollout sampling (default 0).
    pub seed: u64,
    /// Evaluations run in parallel per round (default 1).
    pub threads: usize,
    /// Steps h between the two poses of the intermediate goal λ_n (default 48: one segment of
    /// the default timing, so a contact chosen in a static phase sees the motion it leads into;
    /// with one mode, 8, the goal of every static mode but the last says "no motion").
    pub goal_horizon: usize,
    /// Visits added along a selected path until its value is backed up (default 1).
    pub virtual_loss: f64,
    /// Segments of the motion per stage of a staged search (default 0: the whole motion at
    /// once, as the paper searches). With k > 0 the search plans the first k segments, then
    /// the next k below the plan it found, and so on, backtracking into the stage before when
    /// one has no feasible plan (`plan::stages`).
    pub stage_segments: usize,
    /// Nodes a rollout's walk may visit while backtracking out of dead ends (default 10000).
    /// A walk that reaches it (`stats.cut_short`) goes on as a walk that remembers the states
    /// it found dead (a planning step and the mode before it: the rules and the per-mode tests
    /// look back one mode only) and never enters one again, so it visits each at most once and
    /// either finds a completion or proves that none exists. Below the limit a walk draws as
    /// it always did, so the limit only decides when the memory starts.
    pub rollout_node_limit: usize,
    /// The first this many rollouts of a search take the likeliest action at every step (ties
    /// broken at random), later ones draw each action from the prior (default 1): the learned
    /// prior's first guess is usually right, but once it fails the search needs completions
    /// that differ early, which only drawn rollouts give (measured in `reports/learning.md`,
    /// *Table I with the searches before*). With the untrained search's uniform prior both
    /// draw uniformly.
    pub greedy_rollouts: usize,
    /// Leave out every mode that failed one of the ADMM's per-mode tests (forces that meet the
    /// constraints exist; the regions can give the torque the motion needs) in one of this
    /// search's evaluations, at that planning step, from then on (default true): no sequence
    /// through it can be feasible, whatever its other modes. Off, such sequences are still
    /// evaluated (the ADMM rejects them at once) and each counts in the budget, as the paper's
    /// search does.
    pub prune_failed_modes: bool,
    /// With `prune_failed_modes`, also run the ADMM's per-mode tests on a mode before the
    /// search first chooses it at a planning step (every child when a node is expanded, each
    /// mode a rollout draws), so that no evaluation is spent on a sequence through a mode that
    /// fails one (default true). A test solves a small conic problem over the mode's steps
    /// (`admm::mode_passes`), once per mode and step in a search, and its time is
    /// [`SearchTimes::mode_tests`]. Off, such modes are found failing only by evaluating a
    /// sequence through them.
    pub test_modes_ahead: bool,
    /// Treat the modes of an infeasible evaluated sequence up to the planning step where its
    /// integrated motion first left the desired one (a diverged prefix) as a likely failure
    /// (default true): those modes, their forces solved together, already failed to follow the
    /// motion there. Rollouts complete a leaf with sequences that change one of them (the
    /// latest first, as rollouts backtrack); a leaf below which every completion begins with a
    /// diverged prefix is valued 0 without an evaluation instead of by the guide (its terminal
    /// nodes are still evaluated if the search selects them, so nothing is proved infeasible
    /// this way). Off, a rollout may repeat them and vary only modes after the failure.
    pub avoid_diverged_prefixes: bool,
    /// The share κ of the guide's value a new leaf keeps when the sequence its rollout
    /// completes is infeasible: the leaf is valued max(reward, κ·value) (default 0; κ = 1 is
    /// SPEC §4's max(value, reward)). With κ > 0 a subtree the guide rates highly keeps the
    /// search below it while every rollout there fails (a planning search stops at its first
    /// success, so no reward above 0 is ever backed up), and the learned value is overconfident
    /// past the training tasks (`reports/calibration.md`); at κ = 0 a failed rollout's outcome
    /// replaces the guess, and the learned guide steers by its prior (and its classifier's
    /// gate). The untrained guide's value is 0, so its search is the same for every κ.
    /// Measured in `reports/learning.md`, *What a failed rollout leaves in the tree*.
    pub value_kept_on_failure: f64,
    /// Rollouts spread away from the modes blamed for earlier failures (default false; on in
    /// the learning tasks' `scenarios/learning/sc_composite.toml`, which `table1` plans): each
    /// legal mode's prior in a rollout is divided by 1 + the number of infeasible evaluated
    /// sequences that chose that mode at that planning step and whose motion left the desired
    /// one within that step's look-ahead, i.e. at a step the mode's intermediate goal λ_n =
    /// [q(nd), q(nd + h)] covered. A step where the rules left one legal mode chose nothing;
    /// where they left none at every such step (a long stretch of motion, where no mode may
    /// change), the blame goes to the last choice before, which fixed those modes. A peaked
    /// prior then stops drawing the modes that led into the same failure again and again,
    /// while modes far before the failure, which got the motion that far, keep their prior.
    /// Off, rollouts draw from the guide's prior alone.
    /// Measured in `reports/learning.md`, *Rollouts that spread away from blamed modes*.
    pub rollout_novelty: bool,
}

impl Default for MctsSettings {
    fn default() -> Self {
        Self {
            c_puct: 0.5,
            budget: 50,
            seed: 0,
            threads: 1,
            goal_horizon: 48,
            virtual_loss: 1.0,
            stage_segments: 0,
            rollout_node_limit: 10_000,
            greedy_rollouts: 1,
            prune_failed_modes: true,
            test_modes_ahead: true,
            avoid_diverged_prefixes: true,
            value_kept_on_failure: 0.0,
            rollout_novelty: false,
        }
    }
}

impl MctsSettings {
    /// Checks every value; on failure returns the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        non_negative("c_puct", self.c_puct)?;
        at_least_one("budget", self.budget)?;
        at_least_one("threads", self.threads)?;
        non_negative("virtual_loss", self.virtual_loss)?;
        at_least_one("rollout_node_limit", self.rollout_node_limit)?;
        unit_interval("value_kept_on_failure", self.value_kept_on_failure)
    }
}

/// How the search picks a child on the way down.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Exploration {
    /// The child with the best PUCT score U (planning).
    #[default]
    Greedy,
    /// A child drawn with probability softmax(U/τ) (self-play data collection, paper III-A-5):
    /// the search spreads over more of the tree and its visit counts make policy targets.
    Softmax {
        /// Temperature τ (the authors use 0.1).
        temperature: f64,
    },
}
