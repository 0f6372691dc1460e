//! A compressed-sparse-column pattern built once from entries, with each entry's position in
//! the value array, so values can be rewritten in place without searching.

use clarabel::algebra::CscMatrix;

/// Collects `(row, col)` entries; [`PatternBuilder::finish`] sorts them into CSC order.
#[derive(Debug, Default)]
pub struct PatternBuilder {
    rows: usize,
    cols: usize,
    entries: Vec<(usize, usize)>,
}

/// A handle to one entry's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot(usize);

/// The finished pattern: a CSC matrix and where each [`Slot`] lives in its `nzval`.
#[derive(Debug, Clone)]
pub struct Pattern {
    /// The matrix, values all zero until written.
    pub matrix: CscMatrix<f64>,
    position: Vec<usize>,
}

impl PatternBuilder {
    /// An empty `rows × cols` pattern.
    pub fn new(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            entries: Vec::new(),
        }
    }

    /// Declares entry `(row, col)`; each pair must be declared once.
    pub fn entry(&mut self, row: usize, col: usize) -> Slot {
        debug_assert!(row < self.rows && col < self.cols);
        self.entries.push((row, col));
        Slot(self.entries.len() - 1)
    }

    /// Sorts the entries column by column.
    pub fn finish(self) -> Pattern {
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        order.sort_by_key(|&i| (self.entries[i].1, self.entries[i].0));
        let mut position = vec![0; self.entries.len()];
        let mut colptr = vec![0; self.cols + 1];
        let mut rowval = Vec::with_capacity(order.len());
        for (nz, &i) in order.iter().enumerate() {
            let (r, c) = self.entries[i];
            position[i] = nz;
            rowval.push(r);
            colptr[c + 1] += 1;
        }
        for c in 0..self.cols {
            colptr[c + 1] += colptr[c];
        }
        let nzval = vec![0.0; order.len()];
        Pattern {
            matrix: CscMatrix::new(self.rows, self.cols, colptr, rowval, nzval),
            position,
        }
    }
}

impl Pattern {
    /// Writes the value of `slot`.
    #[inline]
    pub fn set(&mut self, slot: Slot, value: f64) {
        self.matrix.nzval[self.position[slot.0]] = value;
    }
}
