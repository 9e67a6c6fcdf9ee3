//! Sparse matrices with a fixed pattern, for QPs solved again and again
//! with new values: Clarabel keeps its symbolic factorisation when the
//! pattern does not change.

use clarabel::algebra::CscMatrix;

/// A sparse matrix whose pattern is fixed and whose values are written in
/// the order the pattern was declared.
pub(crate) struct FixedPattern {
    pub csc: CscMatrix<f64>,
    /// Declaration order → position in `csc.nzval`.
    slot: Vec<usize>,
    pub values: Vec<f64>,
}

impl FixedPattern {
    pub fn new(m: usize, n: usize, entries: &[(usize, usize)]) -> Self {
        let k = entries.len();
        let (rows, cols): (Vec<usize>, Vec<usize>) = entries.iter().copied().unzip();
        let order: Vec<f64> = (0..k).map(|i| i as f64 + 1.0).collect();
        let csc = CscMatrix::new_from_triplets(m, n, rows, cols, order);
        assert_eq!(csc.nzval.len(), k, "duplicate entries in a QP pattern");
        let mut slot = vec![0; k];
        for (pos, v) in csc.nzval.iter().enumerate() {
            slot[*v as usize - 1] = pos;
        }
        Self {
            csc,
            slot,
            values: vec![0.0; k],
        }
    }

    pub fn scatter(&mut self) {
        for (k, v) in self.values.iter().enumerate() {
            self.csc.nzval[self.slot[k]] = *v;
        }
    }
}
