//! Sparse matrices and constraint rows for clarabel, gathered as (row, column, value) triplets.

use clarabel::algebra::CscMatrix;

/// Entries of a sparse matrix, turned into clarabel's compressed-sparse-column form by
/// [`CscMatrix::new_from_triplets`], which sums duplicates. Zeros are not stored: an explicit
/// zero would enter the sparsity pattern of the KKT system clarabel factorises.
#[derive(Debug, Clone, Default)]
pub(crate) struct Triplets {
    /// (row, column, value) in the order pushed.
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

    /// Adds every entry of `other`, `row_offset` rows further down.
    pub fn append(&mut self, other: Triplets, row_offset: usize) {
        let shifted = other
            .entries
            .into_iter()
            .map(|(r, c, v)| (r + row_offset, c, v));
        self.entries.extend(shifted);
    }

    /// The `m × n` CSC matrix. Duplicates are summed in the order of an unstable sort by
    /// (column, row) first: clarabel's own sort is stable and would add them in the order
    /// pushed, which changes the sums in their last bits and the plans with them.
    pub fn into_csc(mut self, m: usize, n: usize) -> CscMatrix<f64> {
        self.entries.sort_unstable_by_key(|&(r, c, _)| (c, r));
        let rows = self.entries.iter().map(|e| e.0).collect();
        let cols = self.entries.iter().map(|e| e.1).collect();
        let values = self.entries.iter().map(|e| e.2).collect();
        CscMatrix::new_from_triplets(m, n, rows, cols, values)
    }
}

/// Constraint rows of one cone kind, s = b − A z in the cone: the matrix A and the
/// right-hand side b, one entry per row.
#[derive(Debug, Clone, Default)]
pub(crate) struct Rows {
    /// The matrix A.
    pub a: Triplets,
    /// The right-hand side b.
    pub b: Vec<f64>,
}

impl Rows {
    /// Index of the next row.
    pub fn next(&self) -> usize {
        self.b.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_sum_zeros_drop_and_columns_are_ordered() {
        let mut t = Triplets::default();
        t.push(1, 1, 2.0);
        t.push(0, 0, 1.0);
        t.push(1, 0, 0.0);
        t.push(1, 1, 3.0);
        t.push(0, 1, 4.0);
        let m = t.into_csc(2, 2);
        assert_eq!(m.colptr, vec![0, 1, 3]);
        assert_eq!(m.rowval, vec![0, 0, 1]);
        assert_eq!(m.nzval, vec![1.0, 4.0, 5.0]);
    }

    #[test]
    fn appended_rows_move_down() {
        let mut a = Triplets::default();
        a.push(0, 0, 1.0);
        let mut b = Triplets::default();
        b.push(0, 1, 2.0);
        a.append(b, 1);
        let m = a.into_csc(2, 2);
        assert_eq!(m.colptr, vec![0, 1, 2]);
        assert_eq!(m.rowval, vec![0, 1]);
    }
}
