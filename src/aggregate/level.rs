//! One level of the pyramid and the sparse-row matrices it is made of (ALGORITHM.md §2.1).
//!
//! ```text
//!  Level s (N_s nodes)
//!  coupling: SparseRows   off-diagonal couplings w̄_kl (rescaled, §3.2), symmetric bitwise
//!  count:    Vec<f64>     the same products of the unweighted adjacency, aligned with coupling
//!  internal: Vec<f64>     diagonal of the Galerkin product: internal weight I_k
//!  count_internal         diagonal of the count product
//!  area, m1, m2, centroid area (point count or vertex area) and area-weighted moments
//! ```

/// A sparse matrix by rows with f64 values; columns ascending within a row.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SparseRows {
    /// Row offsets (`rows + 1`).
    pub offsets: Vec<usize>,
    /// Column indices.
    pub cols: Vec<u32>,
    /// Values.
    pub vals: Vec<f64>,
}

impl SparseRows {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Row `i`: columns and values.
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let (a, b) = (self.offsets[i], self.offsets[i + 1]);
        (&self.cols[a..b], &self.vals[a..b])
    }

    /// Builds from per-row `(cols, vals)` lists.
    pub fn from_rows(rows: Vec<(Vec<u32>, Vec<f64>)>) -> SparseRows {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0);
        let total: usize = rows.iter().map(|r| r.0.len()).sum();
        let mut cols = Vec::with_capacity(total);
        let mut vals = Vec::with_capacity(total);
        for (c, v) in rows {
            cols.extend_from_slice(&c);
            vals.extend_from_slice(&v);
            offsets.push(cols.len());
        }
        SparseRows {
            offsets,
            cols,
            vals,
        }
    }

    /// The transpose, with `columns` rows; entries of each row ascending.
    pub fn transpose(&self, columns: usize) -> SparseRows {
        let mut count = vec![0usize; columns + 1];
        for &c in &self.cols {
            count[c as usize + 1] += 1;
        }
        for c in 0..columns {
            count[c + 1] += count[c];
        }
        let offsets = count.clone();
        let mut fill = count;
        let mut cols = vec![0u32; self.cols.len()];
        let mut vals = vec![0f64; self.cols.len()];
        for r in 0..self.rows() {
            let (cs, vs) = self.row(r);
            for (&c, &v) in cs.iter().zip(vs) {
                let at = fill[c as usize];
                cols[at] = r as u32;
                vals[at] = v;
                fill[c as usize] += 1;
            }
        }
        SparseRows {
            offsets,
            cols,
            vals,
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }
}

/// Sums the values of equal indices in `entries` (a sparse vector in any order, in which the
/// summation order per index is the order given); returns it sorted by index. Stable sort: the
/// result is a deterministic function of the input sequence.
pub fn merge_sparse(mut entries: Vec<(u32, f64)>) -> Vec<(u32, f64)> {
    entries.sort_by_key(|e| e.0);
    let mut out: Vec<(u32, f64)> = Vec::with_capacity(entries.len());
    for (i, v) in entries {
        match out.last_mut() {
            Some(last) if last.0 == i => last.1 += v,
            _ => out.push((i, v)),
        }
    }
    out
}

/// One level of the pyramid.
#[derive(Debug, Clone, Default)]
pub struct Level {
    /// Off-diagonal couplings w̄_kl, after the rescale of §3.2.
    pub coupling: SparseRows,
    /// Fuzzy boundary-edge counts, aligned with `coupling` entries (never rescaled); empty means
    /// every entry counts 1 (level 0, where it would only repeat the adjacency).
    pub count: Vec<f64>,
    /// Internal weight I_k (the Galerkin diagonal).
    pub internal: Vec<f64>,
    /// Fuzzy internal-edge count (the count product's diagonal).
    pub count_internal: Vec<f64>,
    /// Area (point count for point sets, vertex area for meshes).
    pub area: Vec<f64>,
    /// Area-weighted first moment of the curvature property f = κ_H/μ_κ (G = m1).
    pub m1: Vec<f64>,
    /// Area-weighted second moment (Q = m2 − m1²).
    pub m2: Vec<f64>,
    /// Area-weighted centroid (relative coordinates), for the seed order's tie-break.
    pub centroid: Vec<[f64; 3]>,
}

impl Level {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.area.len()
    }

    /// True when the level has no node.
    pub fn is_empty(&self) -> bool {
        self.area.is_empty()
    }

    /// G_k, the aggregate's mean curvature property.
    #[inline]
    pub fn mean(&self, k: usize) -> f64 {
        self.m1[k]
    }

    /// Q_k, the total curvature variance inside the aggregate.
    #[inline]
    pub fn variance(&self, k: usize) -> f64 {
        (self.m2[k] - self.m1[k] * self.m1[k]).max(0.0)
    }

    /// Σ_l w̄_kl, the coupling to the rest (the coarse Laplacian's diagonal).
    pub fn cut(&self, k: usize) -> f64 {
        self.coupling.row(k).1.iter().sum()
    }

    /// The count of coupling entry `e` (1 when counts are implicit).
    #[inline]
    pub fn count_at(&self, e: usize) -> f64 {
        if self.count.is_empty() {
            1.0
        } else {
            self.count[e]
        }
    }

    /// Σ_l Cnt_kl, the fuzzy number of boundary edges.
    pub fn cut_count(&self, k: usize) -> f64 {
        let (a, b) = (self.coupling.offsets[k], self.coupling.offsets[k + 1]);
        if self.count.is_empty() {
            (b - a) as f64
        } else {
            self.count[a..b].iter().sum()
        }
    }

    /// Mean number of couplings per node.
    pub fn mean_degree(&self) -> f64 {
        self.coupling.nnz() as f64 / self.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_round_trips() {
        let m = SparseRows::from_rows(vec![
            (vec![0, 2], vec![1.0, 2.0]),
            (vec![1], vec![3.0]),
            (vec![0, 1], vec![4.0, 5.0]),
        ]);
        let t = m.transpose(3);
        assert_eq!(t.row(0), (&[0u32, 2][..], &[1.0, 4.0][..]));
        assert_eq!(t.transpose(3), m);
    }
}
