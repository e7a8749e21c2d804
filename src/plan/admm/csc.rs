//! A small triplet builder for clarabel's compressed-sparse-column matrices.

use clarabel::algebra::CscMatrix;

/// Accumulates (row, column, value) entries; duplicates are summed.
#[derive(Debug, Clone, Default)]
pub(crate) struct Triplets {
    entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    /// An empty builder with room for `cap` entries.
    pub fn with_capacity(cap: usize) -> Self {
        Self {
            entries: Vec::with_capacity(cap),
        }
    }

    /// Adds `v` at (`row`, `col`).
    pub fn push(&mut self, row: usize, col: usize, v: f64) {
        if v != 0.0 {
            self.entries.push((row, col, v));
        }
    }

    /// Adds `v` at (`row`, `col`) if it is on or above the diagonal (clarabel's P is upper
    /// triangular).
    pub fn push_upper(&mut self, row: usize, col: usize, v: f64) {
        if row <= col {
            self.push(row, col, v);
        }
    }

    /// The entries pushed so far.
    pub fn into_entries(self) -> Vec<(usize, usize, f64)> {
        self.entries
    }

    /// The `m × n` CSC matrix.
    pub fn into_csc(mut self, m: usize, n: usize) -> CscMatrix<f64> {
        self.entries.sort_unstable_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(self.entries.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(self.entries.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in self.entries {
            if last == Some((r, c)) {
                *nzval.last_mut().expect("a previous entry") += v;
                continue;
            }
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
            last = Some((r, c));
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        CscMatrix::new(m, n, colptr, rowval, nzval)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_sum_and_columns_are_ordered() {
        let mut t = Triplets::default();
        t.push(1, 1, 2.0);
        t.push(0, 0, 1.0);
        t.push(1, 1, 3.0);
        t.push(0, 1, 4.0);
        let m = t.into_csc(2, 2);
        assert_eq!(m.colptr, vec![0, 1, 3]);
        assert_eq!(m.rowval, vec![0, 0, 1]);
        assert_eq!(m.nzval, vec![1.0, 4.0, 5.0]);
    }
}
