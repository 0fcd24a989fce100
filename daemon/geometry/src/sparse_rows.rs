//! A row-compressed sparse linear map from one set of vertices to another.

/// `out[i] = Σ_k w_ik · src[j_ik]`: a `#out × #src` sparse matrix in CSR form,
/// used for operators fixed by topology alone (subdivision stencils), built
/// once and applied to any per-vertex attribute.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseRows {
    row2start: Vec<usize>,
    col: Vec<usize>,
    weight: Vec<f32>,
    num_cols: usize,
}

impl SparseRows {
    /// The identity on `n` vertices.
    pub fn identity(n: usize) -> Self {
        Self {
            row2start: (0..=n).collect(),
            col: (0..n).collect(),
            weight: vec![1.0; n],
            num_cols: n,
        }
    }

    /// From one list of `(column, weight)` per row; columns must be `< num_cols`.
    pub fn from_rows(rows: impl IntoIterator<Item = Vec<(usize, f32)>>, num_cols: usize) -> Self {
        let mut out = Self {
            row2start: vec![0],
            col: Vec::new(),
            weight: Vec::new(),
            num_cols,
        };
        for row in rows {
            for (j, w) in row {
                debug_assert!(j < num_cols);
                out.col.push(j);
                out.weight.push(w);
            }
            out.row2start.push(out.col.len());
        }
        out
    }

    pub fn num_rows(&self) -> usize {
        self.row2start.len() - 1
    }

    pub fn num_cols(&self) -> usize {
        self.num_cols
    }

    /// Row `i` as `(columns, weights)`.
    pub fn row(&self, i: usize) -> (&[usize], &[f32]) {
        let r = self.row2start[i]..self.row2start[i + 1];
        (&self.col[r.clone()], &self.weight[r])
    }

    /// Applies the map to `src: #cols×D`, giving `#rows×D`.
    pub fn apply<const D: usize>(&self, src: &[[f32; D]]) -> Vec<[f32; D]> {
        assert_eq!(src.len(), self.num_cols, "attribute has the wrong number of vertices");
        (0..self.num_rows())
            .map(|i| {
                let (cols, ws) = self.row(i);
                let mut acc = [0.0f32; D];
                for (&j, &w) in cols.iter().zip(ws) {
                    for d in 0..D {
                        acc[d] += w * src[j][d];
                    }
                }
                acc
            })
            .collect()
    }

    /// The composition `self ∘ inner` (apply `inner`, then `self`), merging
    /// repeated columns in each row.
    pub fn compose(&self, inner: &SparseRows) -> SparseRows {
        assert_eq!(self.num_cols, inner.num_rows());
        let mut dense = vec![0.0f32; inner.num_cols];
        let mut touched: Vec<usize> = Vec::new();
        let rows = (0..self.num_rows()).map(|i| {
            let (cols, ws) = self.row(i);
            for (&k, &w) in cols.iter().zip(ws) {
                let (icols, iws) = inner.row(k);
                for (&j, &v) in icols.iter().zip(iws) {
                    if dense[j] == 0.0 {
                        touched.push(j);
                    }
                    dense[j] += w * v;
                }
            }
            touched.sort_unstable();
            touched.dedup();
            let row: Vec<(usize, f32)> = touched
                .iter()
                .map(|&j| (j, dense[j]))
                .filter(|&(_, w)| w != 0.0)
                .collect();
            for &j in &touched {
                dense[j] = 0.0;
            }
            touched.clear();
            row
        });
        let rows: Vec<_> = rows.collect();
        SparseRows::from_rows(rows, inner.num_cols)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_matches_applying_twice() {
        let a = SparseRows::from_rows(vec![vec![(0, 0.5), (1, 0.5)], vec![(1, 1.0)], vec![(0, 2.0)]], 2);
        let b = SparseRows::from_rows(vec![vec![(0, 1.0), (2, 1.0)], vec![(1, 3.0)]], 3);
        let src = [[1.0f32, 10.0], [2.0, 20.0], [4.0, 40.0]];
        let twice = a.apply(&b.apply(&src));
        let once = a.compose(&b).apply(&src);
        assert_eq!(twice, once);
        assert_eq!(SparseRows::identity(3).apply(&src), src.to_vec());
    }
}
