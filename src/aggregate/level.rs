//! One level of the pyramid and the sparse-row matrices it is made of (ALGORITHM.md §2.1).
//!
//! ```text
//!  Level s (N_s nodes)
//!  coupling: SparseRows   off-diagonal couplings w̄_kl (rescaled, §3.2), symmetric bitwise, f32
//!  count:    EntryCounts  the same products of the unweighted adjacency, aligned with coupling
//!                         (f32; implicit 1 at level 0; dropped once the next level is built)
//!  count_cut, count_internal  per node: Σ_l Cnt_kl and the count product's diagonal
//!  internal: Vec<f64>     diagonal of the Galerkin product: internal weight I_k
//!  area, m1, m2, centroid area (point count or vertex area) and area-weighted moments
//! ```

use rayon::prelude::*;

/// A sparse matrix by rows; columns ascending within a row. Values are f64 unless stated (every
/// level's couplings are f32, see [`Level::coupling`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SparseRows<V = f64> {
    /// Row offsets (`rows + 1`).
    pub offsets: Vec<usize>,
    /// Column indices.
    pub cols: Vec<u32>,
    /// Values.
    pub vals: Vec<V>,
}

impl<V: Copy> SparseRows<V> {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Row `i`: columns and values.
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[V]) {
        let (a, b) = (self.offsets[i], self.offsets[i + 1]);
        (&self.cols[a..b], &self.vals[a..b])
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }

    /// Builds from per-row `(cols, vals)` lists.
    pub fn from_rows(rows: Vec<(Vec<u32>, Vec<V>)>) -> SparseRows<V> {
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
}

impl SparseRows {
    /// The transpose, with `columns` rows; entries of each row ascending.
    ///
    /// Parallel over one range of output rows a thread (about equal entries each): every range
    /// scans all the input rows and takes the entries whose column falls in it, in input row
    /// order, so the result is the same for any thread count. Level 1's transpose at 1M points
    /// took 0.03–0.05 s serially.
    pub fn transpose(&self, columns: usize) -> SparseRows {
        self.transpose_in(columns, rayon::current_num_threads())
    }

    /// [`SparseRows::transpose`] in `parts` ranges.
    fn transpose_in(&self, columns: usize, parts: usize) -> SparseRows {
        let mut offsets = vec![0usize; columns + 1];
        for &c in &self.cols {
            offsets[c as usize + 1] += 1;
        }
        for c in 0..columns {
            offsets[c + 1] += offsets[c];
        }
        let nnz = self.cols.len();
        let parts = parts.clamp(1, columns.max(1));
        let bounds: Vec<usize> = (0..=parts)
            .map(|p| match p {
                0 => 0,
                p if p == parts => columns,
                p => offsets
                    .partition_point(|&o| o < nnz * p / parts)
                    .min(columns),
            })
            .collect();
        let mut cols = vec![0u32; nnz];
        let mut vals = vec![0f64; nnz];
        let mut rest = (&mut cols[..], &mut vals[..]);
        let mut slices = Vec::with_capacity(parts);
        for p in 0..parts {
            let len = offsets[bounds[p + 1]] - offsets[bounds[p]];
            let (c, c_rest) = std::mem::take(&mut rest.0).split_at_mut(len);
            let (v, v_rest) = std::mem::take(&mut rest.1).split_at_mut(len);
            slices.push((p, c, v));
            rest = (c_rest, v_rest);
        }
        slices.into_par_iter().for_each(|(p, out_c, out_v)| {
            let (lo, hi) = (bounds[p], bounds[p + 1]);
            let base = offsets[lo];
            let mut fill: Vec<usize> = offsets[lo..hi].iter().map(|o| o - base).collect();
            for r in 0..self.rows() {
                let (cs, vs) = self.row(r);
                for (&c, &v) in cs.iter().zip(vs) {
                    let c = c as usize;
                    if (lo..hi).contains(&c) {
                        let at = fill[c - lo];
                        out_c[at] = r as u32;
                        out_v[at] = v;
                        fill[c - lo] += 1;
                    }
                }
            }
        });
        SparseRows {
            offsets,
            cols,
            vals,
        }
    }
}

/// Sums the values of equal indices in `entries` (a sparse vector in any order, in which the
/// summation order per index is the order given), sorted by index in place (a stable sort, so
/// the result is a deterministic function of the input sequence), and appends the merged
/// vector to `out`.
pub fn merge_sparse_into(entries: &mut [(u32, f64)], out: &mut Vec<(u32, f64)>) {
    entries.sort_by_key(|e| e.0);
    let start = out.len();
    for &(i, v) in entries.iter() {
        // Entries before `start` belong to earlier vectors and never merge.
        let last = out.len().checked_sub(1).filter(|&l| l >= start);
        match last {
            Some(l) if out[l].0 == i => out[l].1 += v,
            _ => out.push((i, v)),
        }
    }
}

/// The per-entry boundary-edge counts of a level.
///
/// They are needed only to build the next level's counts (Pᵀ Cnt P), so the pyramid drops them
/// once it has; the per-node sums that saliency uses stay in [`Level::count_cut`]. Stored as
/// f32: counts enter only the contrast ratio Γᶜ, never a coupling.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum EntryCounts {
    /// Every entry counts 1 (level 0, where counts would only repeat the adjacency).
    #[default]
    Unit,
    /// One count per coupling entry.
    Values(Vec<f32>),
    /// No longer kept (the next level has been built).
    Dropped,
}

/// One level of the pyramid.
#[derive(Debug, Clone, Default)]
pub struct Level {
    /// Off-diagonal couplings w̄_kl, after the rescale of §3.2, stored in f32 at every level.
    ///
    /// Level 0's ω lies in (0, 1], which §9 allows in single precision. ALGORITHM.md §2.1 keeps
    /// the coarse levels in f64; here their Galerkin sums are accumulated in f64 and rescaled
    /// before they are rounded once to f32 (a relative error of 6e-8 per entry), and every
    /// per-node sum (cut, internal weight, Γ) is taken in f64. The largest coarse level (level 1,
    /// degree ~45) then holds 12 instead of 16 bytes an entry: at 1M points the peak fell from
    /// 694–705 MB to 615 MB, the 1M bumpy sphere and three sweep scenes gave the same output
    /// bits as with f64 storage, and the issue-4 sweep the same scores.
    pub coupling: SparseRows<f32>,
    /// Fuzzy boundary-edge counts, aligned with `coupling` entries (never rescaled).
    pub count: EntryCounts,
    /// Σ_l Cnt_kl per node, the fuzzy number of boundary edges (empty at level 0, where it is
    /// the degree).
    pub count_cut: Vec<f64>,
    /// Internal weight I_k (the Galerkin diagonal); empty at level 0, where it is 0.
    pub internal: Vec<f64>,
    /// Fuzzy internal-edge count (the count product's diagonal); empty at level 0.
    pub count_internal: Vec<f64>,
    /// Area (point count for point sets, vertex area for meshes); empty at level 0 of a point
    /// set, where every point's area is 1 (read it with [`Level::area_at`]).
    pub area: Vec<f64>,
    /// Area-weighted first moment of the curvature property f = κ_H/μ_κ (G = m1).
    pub m1: Vec<f64>,
    /// Area-weighted second moment (Q = m2 − m1²); empty at level 0, where it is m1².
    pub m2: Vec<f64>,
    /// Area-weighted centroid (relative coordinates), for the seed order's tie-break (f32: it
    /// only feeds 21-bit Morton keys).
    pub centroid: Vec<[f32; 3]>,
    /// Level 0, when a factor reads the §3.4 moments: the points' normals (T⁰ = n nᵀ); empty
    /// otherwise.
    pub fine_normals: Vec<[f32; 3]>,
    /// Coarse levels with `--planar` only: the §3.4 moments.
    pub planar: Option<Planar>,
}

/// The planar moments of §3.4 per node, π-averaged like G and Q, and what the factors read.
#[derive(Debug, Clone, Default)]
pub struct Planar {
    /// T_k = Σ π n nᵀ, `[a00, a01, a02, a11, a12, a22]`.
    pub t: Vec<[f64; 6]>,
    /// X1_k: the area-weighted centroid in f64.
    pub x1: Vec<[f64; 3]>,
    /// X2_k: the area-weighted second moment of position.
    pub x2: Vec<[f64; 6]>,
    /// n̄_k: the principal eigenvector of T_k (zero when undefined).
    pub normal: Vec<[f64; 3]>,
    /// r(C_k) = λ_min(C_k) / tr(C_k), C_k = X2_k − X1_k X1_kᵀ: the aggregate's surface variation.
    pub variation: Vec<f64>,
    /// kn_k = √(D_k / (l1 + l2)): normal-spread curvature (1/length, §3.5), D_k = 1 − λmax/tr of
    /// T_k and l1 ≤ l2 the larger eigenvalues of C_k.
    pub kn: Vec<f64>,
    /// The area-weighted mean of kn over the level (fK's scale μ_s).
    pub kn_mean: f64,
    /// The normal spread D subtracted before kn is taken (`--kn-floor`; 0 when off), measured at
    /// the first level that carries these moments and carried upward.
    pub d_floor: f64,
    /// D_k, the normal spread (for the next level's [`KnNoise::Children`]).
    ///
    /// [`KnNoise::Children`]: super::stats::KnNoise::Children
    pub d: Vec<f64>,
    /// S_k = l1 + l2, the spread of the positions in the aggregate's plane.
    pub spread: Vec<f64>,
    /// N1_k = Σ π n: the mean of the normals themselves, not of their squares, so it has a
    /// sign only where level 0's normals are oriented (what [`Factor::Concavity`] reads).
    ///
    /// [`Factor::Concavity`]: super::stats::Factor::Concavity
    pub n1: Vec<[f64; 3]>,
}

/// r(C) = λ_min(C) / tr(C) of a covariance (0 when the trace is 0).
pub fn surface_variation(c: &[f64; 6]) -> f64 {
    let ev = crate::geometry::eigen::eigenvalues(c);
    let tr = c[0] + c[3] + c[5];
    if tr > 0.0 {
        ev[0].max(0.0) / tr
    } else {
        0.0
    }
}

pub use crate::geometry::eigen::covariance;

impl Level {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.m1.len()
    }

    /// True when the level has no node.
    pub fn is_empty(&self) -> bool {
        self.m1.is_empty()
    }

    /// The area of node `k` (1 where areas are implicit).
    #[inline]
    pub fn area_at(&self, k: usize) -> f64 {
        self.area.get(k).copied().unwrap_or(1.0)
    }

    /// Σ_k area.
    pub fn total_area(&self) -> f64 {
        if self.area.is_empty() {
            self.len() as f64
        } else {
            self.area.iter().sum()
        }
    }

    /// G_k, the aggregate's mean curvature property.
    #[inline]
    pub fn mean(&self, k: usize) -> f64 {
        self.m1[k]
    }

    /// Q_k, the total curvature variance inside the aggregate.
    #[inline]
    pub fn variance(&self, k: usize) -> f64 {
        (self.m2_at(k) - self.m1[k] * self.m1[k]).max(0.0)
    }

    /// The second moment of node `k` (m1² at level 0, whose nodes are points).
    #[inline]
    pub fn m2_at(&self, k: usize) -> f64 {
        self.m2.get(k).copied().unwrap_or(self.m1[k] * self.m1[k])
    }

    /// Σ_l w̄_kl, the coupling to the rest (the coarse Laplacian's diagonal).
    pub fn cut(&self, k: usize) -> f64 {
        self.coupling.row(k).1.iter().map(|&v| f64::from(v)).sum()
    }

    /// I_k, the internal weight (0 at level 0).
    #[inline]
    pub fn internal_at(&self, k: usize) -> f64 {
        self.internal.get(k).copied().unwrap_or(0.0)
    }

    /// The fuzzy internal-edge count (0 at level 0).
    #[inline]
    pub fn count_internal_at(&self, k: usize) -> f64 {
        self.count_internal.get(k).copied().unwrap_or(0.0)
    }

    /// The count of coupling entry `e`.
    ///
    /// # Panics
    /// If the per-entry counts were dropped (only the pyramid's last level is ever coarsened).
    #[inline]
    pub fn count_at(&self, e: usize) -> f64 {
        match &self.count {
            EntryCounts::Unit => 1.0,
            EntryCounts::Values(v) => v[e] as f64,
            EntryCounts::Dropped => panic!("per-entry counts of a finished level were dropped"),
        }
    }

    /// Σ_l Cnt_kl, the fuzzy number of boundary edges.
    pub fn cut_count(&self, k: usize) -> f64 {
        if self.count_cut.is_empty() {
            self.coupling.row(k).0.len() as f64
        } else {
            self.count_cut[k]
        }
    }

    /// Sets the per-node count sums from the per-entry counts.
    pub fn sum_counts(&mut self) {
        if let EntryCounts::Values(v) = &self.count {
            let o = &self.coupling.offsets;
            self.count_cut = (0..self.len())
                .into_par_iter()
                .with_min_len(1 << 12)
                .map(|k| v[o[k]..o[k + 1]].iter().map(|&c| c as f64).sum())
                .collect();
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
    fn transposing_in_parts_gives_the_same_rows() {
        let mut x = 7u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let columns = 40;
        let rows: Vec<(Vec<u32>, Vec<f64>)> = (0..200)
            .map(|_| {
                let mut cs: Vec<u32> = (0..next() % 6).map(|_| (next() % columns) as u32).collect();
                cs.sort_unstable();
                cs.dedup();
                let vs = cs.iter().map(|_| (next() % 100) as f64).collect();
                (cs, vs)
            })
            .collect();
        let m = SparseRows::from_rows(rows);
        let one = m.transpose_in(columns as usize, 1);
        assert_eq!(one.transpose_in(m.rows(), 1), m);
        for parts in [2, 3, 5, 64] {
            assert_eq!(
                m.transpose_in(columns as usize, parts),
                one,
                "{parts} parts"
            );
        }
    }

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
