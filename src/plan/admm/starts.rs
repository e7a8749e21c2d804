//! Where the locations of an ADMM restart begin: for restart k, every block at a point of a
//! low-discrepancy (Halton, bases 2 and 3) sequence over its region, so that the starts of
//! one sequence's restarts spread over each region's area without repeating, the same points
//! on every machine and in every run.

use super::WarmStart;
use crate::task::Task;

/// The start of restart `k` (1, 2, …) after a run that ended with `first`: the blocks of
/// `first` at the Halton points (k − 1)·B + i (B blocks, block i), duals 0 and ρ `rho`.
pub fn restart(task: &Task, first: &WarmStart, k: usize, rho: f64) -> WarmStart {
    let blocks = first.locations.len();
    let mut start = WarmStart {
        locations: first.locations.clone(),
        duals: Vec::new(),
        rho,
    };
    for (i, l) in start.locations.iter_mut().enumerate() {
        let h = task
            .region(l.block.region)
            .map_or([0.0; 2], |r| r.half_size);
        let n = k.saturating_sub(1) * blocks + i + 1;
        l.uv = [
            (2.0 * halton(n, 2) - 1.0) * h[0],
            (2.0 * halton(n, 3) - 1.0) * h[1],
        ];
    }
    start
}

/// The n-th point (n ≥ 1) of the van der Corput sequence in `base`, in (0, 1).
fn halton(mut n: usize, base: usize) -> f64 {
    let (mut scale, mut x) = (1.0, 0.0);
    while n > 0 {
        scale /= base as f64;
        x += scale * (n % base) as f64;
        n /= base;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn van_der_corput_points_are_the_digit_reversals() {
        // Base 2: 1 → 0.1b, 2 → 0.01b, 3 → 0.11b; base 3: 1 → 1/3, 2 → 2/3, 4 → 11₃ → 4/9.
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        assert!(close(halton(1, 2), 0.5));
        assert!(close(halton(2, 2), 0.25));
        assert!(close(halton(3, 2), 0.75));
        assert!(close(halton(1, 3), 1.0 / 3.0));
        assert!(close(halton(2, 3), 2.0 / 3.0));
        assert!(close(halton(4, 3), 4.0 / 9.0));
    }

    #[test]
    fn the_first_points_spread_over_the_square() {
        // The first 64 points of (base 2, base 3) put points in each of the 16 cells of a
        // 4 × 4 grid over the unit square (a low-discrepancy sequence; random draws would
        // leave some empty with probability above 1/4).
        let mut cells = [0usize; 16];
        for n in 1..=64 {
            let (a, b) = (halton(n, 2), halton(n, 3));
            assert!(a > 0.0 && a < 1.0 && b > 0.0 && b < 1.0);
            cells[(a * 4.0) as usize * 4 + (b * 4.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| c >= 2), "{cells:?}");
    }
}
