//! A logistic recalibration of the value classifier: p = σ(w · [1, z, progress, T / 96]) from
//! its logit z, how far through its task the state is and the task's length, fitted to
//! completion labels ([`super::completion`]) by Newton's method on the ridge-penalised log loss.
//!
//! The classifier sees the recent modes and the goal ahead, not how much of the motion is left;
//! its probabilities on long tasks are too high (`reports/calibration.md`), and the map lets
//! the length and progress correct them.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Numbers the map reads of a state.
pub const FEATURES: usize = 4;

/// Steps T the length feature is measured in (the training tasks' length).
const STEPS_UNIT: f64 = 96.0;

type Vector = SVector<f64, FEATURES>;
type Matrix = SMatrix<f64, FEATURES, FEATURES>;

/// A fitted map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recalibration {
    /// Weights of the intercept, the logit, the progress and T / 96.
    pub weights: [f64; FEATURES],
}

/// The map's features of a state: 1, the classifier's logit, modes chosen over planning steps,
/// steps T over 96.
pub fn features(logit: f64, progress: f64, steps: usize) -> [f64; FEATURES] {
    [1.0, logit, progress, steps as f64 / STEPS_UNIT]
}

impl Recalibration {
    /// The identity map: the classifier's own probability.
    pub const IDENTITY: Self = Self {
        weights: [0.0, 1.0, 0.0, 0.0],
    };

    /// The recalibrated probability of a state with these features.
    pub fn probability(&self, x: &[f64; FEATURES]) -> f64 {
        let z: f64 = self.weights.iter().zip(x).map(|(w, x)| w * x).sum();
        super::infer::sigmoid(z)
    }

    /// The weights minimising Σ log loss + ridge/2 · |w without the intercept|² over `rows`
    /// (features, positive), from the identity; `None` when there are no rows or the
    /// iteration does not settle (it is strictly convex for ridge > 0, so it settles).
    pub fn fit(rows: &[([f64; FEATURES], bool)], ridge: f64) -> Option<Self> {
        if rows.is_empty() {
            return None;
        }
        let mut w = Vector::from(Self::IDENTITY.weights);
        let mut loss = penalised_loss(rows, &w, ridge);
        for _ in 0..100 {
            let (g, h) = gradient_hessian(rows, &w, ridge);
            let step = h.cholesky()?.solve(&g);
            // Backtrack until the loss falls (Newton's full step, halved as needed).
            let mut t = 1.0;
            let (next, next_loss) = loop {
                let next = w - step * t;
                let l = penalised_loss(rows, &next, ridge);
                if l <= loss || t < 1e-8 {
                    break (next, l);
                }
                t *= 0.5;
            };
            let moved = (next - w).amax();
            (w, loss) = (next, next_loss);
            if moved < 1e-10 {
                return Some(Self { weights: w.into() });
            }
        }
        None
    }
}

/// Σ log loss + ridge/2 · |w₁..|² (the intercept is not penalised).
fn penalised_loss(rows: &[([f64; FEATURES], bool)], w: &Vector, ridge: f64) -> f64 {
    let data: f64 = rows
        .iter()
        .map(|(x, y)| {
            let z = w.dot(&Vector::from(*x));
            // log(1 + e^z) − y z, written to stay finite for large |z|.
            let softplus = z.max(0.0) + (-z.abs()).exp().ln_1p();
            softplus - if *y { z } else { 0.0 }
        })
        .sum();
    data + 0.5 * ridge * w.rows(1, FEATURES - 1).norm_squared()
}

/// Gradient and Hessian of [`penalised_loss`].
fn gradient_hessian(rows: &[([f64; FEATURES], bool)], w: &Vector, ridge: f64) -> (Vector, Matrix) {
    let mut g = Vector::zeros();
    let mut h = Matrix::zeros();
    for (x, y) in rows {
        let x = Vector::from(*x);
        let p = super::infer::sigmoid(w.dot(&x));
        g += x * (p - f64::from(u8::from(*y)));
        h += x * x.transpose() * (p * (1.0 - p));
    }
    for k in 1..FEATURES {
        g[k] += ridge * w[k];
        h[(k, k)] += ridge;
    }
    (g, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Rows drawn from the logistic model with weights `w`.
    fn drawn(w: [f64; FEATURES], n: usize, seed: u64) -> Vec<([f64; FEATURES], bool)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let truth = Recalibration { weights: w };
        (0..n)
            .map(|_| {
                let x = features(
                    rng.gen_range(-4.0..4.0),
                    rng.gen_range(0.0..1.0),
                    rng.gen_range(48..=384),
                );
                (x, rng.r#gen::<f64>() < truth.probability(&x))
            })
            .collect()
    }

    #[test]
    fn recovers_the_weights_of_data_drawn_from_a_known_map() {
        // An overconfident classifier on long tasks: the logit counts 0.6, length −0.8 per 96
        // steps, progress +1.5. 40 000 draws; the maximum-likelihood estimate's standard error
        // is about 0.03 here, so 0.15 is five of them.
        let truth = [0.5, 0.6, 1.5, -0.8];
        let fit = Recalibration::fit(&drawn(truth, 40_000, 3), 1e-6).unwrap();
        for (a, b) in fit.weights.iter().zip(truth) {
            assert!((a - b).abs() < 0.15, "{:?} vs {truth:?}", fit.weights);
        }
    }

    #[test]
    fn the_fit_is_a_stationary_point_of_the_loss_by_finite_differences() {
        let rows = drawn([-0.3, 1.2, 0.4, -0.2], 2_000, 7);
        let ridge = 0.5;
        let fit = Recalibration::fit(&rows, ridge).unwrap();
        let w = Vector::from(fit.weights);
        let base = penalised_loss(&rows, &w, ridge);
        for k in 0..FEATURES {
            let e = 1e-5;
            let mut up = w;
            up[k] += e;
            let mut down = w;
            down[k] -= e;
            let slope = (penalised_loss(&rows, &up, ridge) - penalised_loss(&rows, &down, ridge))
                / (2.0 * e);
            assert!(slope.abs() < 1e-4, "∂L/∂w{k} = {slope}");
            // And a minimum: moving 0.05 along any axis costs loss.
            let mut away = w;
            away[k] += 0.05;
            assert!(penalised_loss(&rows, &away, ridge) > base);
        }
    }

    #[test]
    fn a_constant_label_share_is_met_by_the_intercept() {
        // Every feature but the intercept carries nothing (one value), 30 % positive: with a
        // strong ridge on the rest the map's probability is the share, 0.3.
        let x = features(0.0, 0.5, 96);
        let rows: Vec<_> = (0..100).map(|i| (x, i % 10 < 3)).collect();
        let fit = Recalibration::fit(&rows, 1e6).unwrap();
        assert!((fit.probability(&x) - 0.3).abs() < 1e-3, "{fit:?}");
        assert!(Recalibration::fit(&[], 1.0).is_none());
    }
}
