//! Rollouts: the depth-first walk that completes a leaf's modes with legal actions drawn from
//! the prior, avoiding diverged prefixes, and goes on remembering dead states past the node
//! limit.

use super::Search;
use crate::plan::modes::Mode;
use rand::Rng;

/// The state of one rollout's depth-first walk.
struct Walk {
    /// Take the likeliest action at every step (else draw from the prior).
    greedy: bool,
    /// Leave out the diverged prefixes.
    avoid: bool,
    /// Nodes visited so far.
    visited: usize,
    /// Past the node limit: skip the states known dead, remember the ones found dead, and
    /// walk on without limit.
    remember: bool,
    /// A complete sequence evaluated before, taken if no new one is found.
    fallback: Option<Vec<Mode>>,
    /// Whether a diverged prefix was left out.
    avoided: bool,
    /// Complete sequences and diverged prefixes passed over so far: a subtree where none was
    /// is dead for every path into it, one where some was only for this one.
    passed_over: usize,
}

impl Walk {
    /// Whether the walk reached the node limit `limit` without remembering dead states.
    fn cut_short(&self, limit: usize) -> bool {
        !self.remember && self.visited > limit
    }
}

/// What a rollout found below a leaf.
pub(super) enum Completion {
    /// A complete legal sequence: a new one, or else one evaluated before.
    Sequence(Vec<Mode>),
    /// Every complete legal sequence below begins as a diverged sequence did
    /// ([`MctsSettings::avoid_diverged_prefixes`]): the leaf is valued 0 without an evaluation.
    Diverged,
    /// No complete legal sequence below.
    None,
}

impl Search<'_> {
    /// Completes `chosen` with legal actions drawn from the prior, or the likeliest ones for the
    /// first `greedy_rollouts` rollouts (without replacement either way, so dead ends are
    /// backtracked out of), preferring a sequence not evaluated yet and, with
    /// `avoid_diverged_prefixes`, one that does not begin as an evaluated sequence did up to
    /// where it left the motion: [`Completion::Diverged`] when every one found does (and the
    /// walk saw them all), [`Completion::None`] when there is none. A walk that reaches the
    /// node limit first goes on remembering dead states ([`MctsSettings::rollout_node_limit`]).
    pub(super) fn rollout(&mut self, chosen: Vec<Mode>) -> Completion {
        let avoid = self.settings.avoid_diverged_prefixes;
        if avoid && (1..=chosen.len()).any(|l| self.diverged.contains(&chosen[..l])) {
            return Completion::Diverged;
        }
        let mut walk = Walk {
            greedy: self.rollouts < self.settings.greedy_rollouts,
            avoid,
            visited: 0,
            remember: false,
            fallback: None,
            avoided: false,
            passed_over: 0,
        };
        self.rollouts += 1;
        let limit = self.settings.rollout_node_limit;
        let mut found = self.rollout_from(chosen.clone(), &mut walk);
        if found.is_none() && walk.fallback.is_none() && walk.avoided {
            if !walk.cut_short(limit) {
                return Completion::Diverged;
            }
            // The walk was cut short: take a completion through a diverged prefix.
            (walk.avoid, walk.visited) = (false, 0);
            found = self.rollout_from(chosen.clone(), &mut walk);
        }
        if found.is_none() && walk.fallback.is_none() && walk.cut_short(limit) {
            self.stats.cut_short += 1;
            (walk.remember, walk.avoided) = (true, false);
            found = self.rollout_from(chosen, &mut walk);
            if found.is_none() && walk.fallback.is_none() && walk.avoided {
                return Completion::Diverged;
            }
        }
        match found.or(walk.fallback) {
            Some(sequence) => Completion::Sequence(sequence),
            None => Completion::None,
        }
    }

    fn rollout_from(&mut self, chosen: Vec<Mode>, walk: &mut Walk) -> Option<Vec<Mode>> {
        walk.visited += 1;
        if walk.avoid && self.diverged.contains(&chosen) {
            walk.avoided = true;
            walk.passed_over += 1;
            return None;
        }
        if chosen.len() == self.horizon {
            if !self.completes(&chosen) {
                return None;
            }
            if self.memo.contains_key(&chosen) || self.pending.contains(&chosen) {
                walk.passed_over += 1;
                walk.fallback.get_or_insert(chosen);
                return None;
            }
            return Some(chosen);
        }
        if walk.cut_short(self.settings.rollout_node_limit) {
            return None;
        }
        let mut legal = self.legal(&chosen);
        if legal.is_empty() {
            return None;
        }
        let mut prior = self.guide(&chosen, &legal).prior;
        if self.settings.rollout_novelty && !self.blamed.is_empty() {
            for (p, &a) in prior.iter_mut().zip(&legal) {
                let key = (chosen.len(), self.rules.modes[a].clone());
                *p /= 1.0 + f64::from(self.blamed.get(&key).copied().unwrap_or(0));
            }
        }
        while !legal.is_empty() {
            let pick = self.draw_rollout_action(&prior, walk.greedy);
            let a = legal.swap_remove(pick);
            prior.swap_remove(pick);
            if !self.passes_ahead(chosen.len(), a) {
                continue;
            }
            let state = (chosen.len() + 1, a);
            if walk.remember && self.dead.contains(&state) {
                continue;
            }
            let passed_over = walk.passed_over;
            let mut next = chosen.clone();
            next.push(self.rules.modes[a].clone());
            if let Some(done) = self.rollout_from(next, walk) {
                return Some(done);
            }
            if walk.remember && walk.passed_over == passed_over {
                self.dead.insert(state);
            }
            if walk.cut_short(self.settings.rollout_node_limit) {
                return None;
            }
        }
        None
    }

    /// An index drawn with probability ∝ prior, or the likeliest (ties at random) while
    /// `greedy` holds; uniform when the prior is all zero.
    fn draw_rollout_action(&mut self, prior: &[f64], greedy: bool) -> usize {
        let top = prior.iter().copied().fold(0.0, f64::max);
        if top <= 0.0 {
            return self.rng.gen_range(0..prior.len());
        }
        // Weights relative to the largest, so a greedy and a drawn rollout use the random
        // stream alike: with a uniform prior they pick the same action.
        let weights: Vec<f64> = prior
            .iter()
            .map(|&p| match greedy {
                true => f64::from(u8::from(p >= top * (1.0 - 1e-12))),
                false => p / top,
            })
            .collect();
        let mut x = self.rng.gen_range(0.0..weights.iter().sum::<f64>());
        let mut k = 0;
        while k + 1 < weights.len() && x >= weights[k] {
            x -= weights[k];
            k += 1;
        }
        k
    }
}
