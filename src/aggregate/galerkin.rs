//! The coarse graph W^{s+1} = Pᵀ W̄^s P, its diagonal kept as internal weight, and the same product
//! of the unweighted adjacency (ALGORITHM.md §2.4).

use super::level::{Level, SparseRows};
use rayon::prelude::*;

/// Coarse couplings, counts and their diagonals.
pub struct CoarseGraph {
    /// Off-diagonal couplings (not yet rescaled), symmetric bitwise.
    pub coupling: SparseRows,
    /// Counts aligned with `coupling`.
    pub count: Vec<f64>,
    /// Diagonal of the coupling product: I_k.
    pub internal: Vec<f64>,
    /// Diagonal of the count product.
    pub count_internal: Vec<f64>,
}

/// The rows of one chunk of coarse nodes, flat: `lens[r]` is the running entry count after row r.
#[derive(Default)]
struct ChunkRows {
    cols: Vec<u32>,
    w: Vec<f64>,
    c: Vec<f64>,
    lens: Vec<usize>,
    diag_w: Vec<f64>,
    diag_c: Vec<f64>,
}

/// Computes Pᵀ W P and Pᵀ Cnt P (including the fine diagonals).
///
/// # Parameters
/// - `p`: N_s × N_{s+1}; `pt`: its transpose; `coarse`: N_{s+1}.
///
/// # Complexity
/// Row-wise Gustavson with a dense scatter array per worker: O(Σ_k Σ_{i∈col_k} deg(i)·|row(P)|),
/// linear in N for bounded degrees. Parallel over coarse rows; each row sums in a fixed order, and
/// the lower triangle is copied from the upper so the result is symmetric to the bit.
pub fn galerkin(level: &Level, p: &SparseRows, pt: &SparseRows, coarse: usize) -> CoarseGraph {
    let implicit_count = level.count.is_empty();
    // A dense scatter array per chunk of coarse rows (allocating one per rayon split would
    // zero N_{s+1} entries thousands of times: measured 5.8× the time for 4× the points).
    let chunk = (coarse / (8 * rayon::current_num_threads().max(1))).max(256);
    let chunks: Vec<ChunkRows> = (0..coarse.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            // One interleaved accumulator per coarse node: [coupling, count]. All contributions
            // are positive, so an entry that is still zero has not been touched.
            let mut acc = vec![[0.0f64; 2]; coarse];
            let mut touched: Vec<u32> = Vec::new();
            let (acc, touched) = (&mut acc, &mut touched);
            let mut out = ChunkRows::default();
            for k in c * chunk..((c + 1) * chunk).min(coarse) {
                touched.clear();
                let (children, pk) = pt.row(k);
                for (&i, &p_ik) in children.iter().zip(pk) {
                    let i = i as usize;
                    let mut add = |j: usize, w: f64, c: f64| {
                        let (a, b) = (p.offsets[j], p.offsets[j + 1]);
                        let (wk, ck) = (p_ik * w, p_ik * c);
                        for e in a..b {
                            let l = p.cols[e] as usize;
                            // Only the diagonal and the upper triangle are computed; the lower
                            // is the upper's mirror (exact symmetry, half the accumulation).
                            if l < k {
                                continue;
                            }
                            let p_jl = p.vals[e];
                            let slot = &mut acc[l];
                            if slot[0] == 0.0 && slot[1] == 0.0 {
                                touched.push(l as u32);
                            }
                            slot[0] += wk * p_jl;
                            slot[1] += ck * p_jl;
                        }
                    };
                    if level.internal[i] > 0.0 || level.count_internal[i] > 0.0 {
                        add(i, level.internal[i], level.count_internal[i]);
                    }
                    let (a, b) = (level.coupling.offsets[i], level.coupling.offsets[i + 1]);
                    for e in a..b {
                        let c = if implicit_count { 1.0 } else { level.count[e] };
                        add(level.coupling.cols[e] as usize, level.coupling.vals[e], c);
                    }
                }
                touched.sort_unstable();
                let (mut diag_w, mut diag_c) = (0.0, 0.0);
                for &l in touched.iter() {
                    let l = l as usize;
                    let [sw, sc] = acc[l];
                    if l == k {
                        diag_w = sw;
                        diag_c = sc;
                    } else {
                        out.cols.push(l as u32);
                        out.w.push(sw);
                        out.c.push(sc);
                    }
                    acc[l] = [0.0, 0.0];
                }
                out.lens.push(out.cols.len());
                out.diag_w.push(diag_w);
                out.diag_c.push(diag_c);
            }
            out
        })
        .collect();
    // Concatenate the chunks (one copy, no per-row allocation).
    let nnz: usize = chunks.iter().map(|c| c.cols.len()).sum();
    let mut offsets = Vec::with_capacity(coarse + 1);
    offsets.push(0usize);
    let mut cols = Vec::with_capacity(nnz);
    let mut vals = Vec::with_capacity(nnz);
    let mut count = Vec::with_capacity(nnz);
    let mut internal = Vec::with_capacity(coarse);
    let mut count_internal = Vec::with_capacity(coarse);
    for ch in chunks {
        let base = cols.len();
        offsets.extend(ch.lens.iter().map(|l| base + l));
        cols.extend_from_slice(&ch.cols);
        vals.extend_from_slice(&ch.w);
        count.extend_from_slice(&ch.c);
        internal.extend_from_slice(&ch.diag_w);
        count_internal.extend_from_slice(&ch.diag_c);
    }
    let (coupling, count) = symmetric_from_upper(coarse, &offsets, &cols, &vals, &count);
    CoarseGraph {
        coupling,
        count,
        internal,
        count_internal,
    }
}

/// The full symmetric matrix from its strict upper triangle (rows ascending): row k is the
/// mirrored entries (l, k), l < k, in ascending l, then its own upper entries. Both triangles
/// hold the same bits, so the result is symmetric exactly.
fn symmetric_from_upper(
    n: usize,
    offsets: &[usize],
    cols: &[u32],
    w: &[f64],
    c: &[f64],
) -> (SparseRows, Vec<f64>) {
    let mut lower_len = vec![0usize; n];
    for &l in cols {
        lower_len[l as usize] += 1;
    }
    let mut full_offsets = Vec::with_capacity(n + 1);
    full_offsets.push(0usize);
    for k in 0..n {
        let next = full_offsets[k] + lower_len[k] + (offsets[k + 1] - offsets[k]);
        full_offsets.push(next);
    }
    let nnz = full_offsets[n];
    let mut out_cols = vec![0u32; nnz];
    let mut out_w = vec![0f64; nnz];
    let mut out_c = vec![0f64; nnz];
    // Lower parts: scanning rows k ascending fills each row l's lower part in ascending k.
    let mut fill: Vec<usize> = full_offsets[..n].to_vec();
    for k in 0..n {
        for e in offsets[k]..offsets[k + 1] {
            let l = cols[e] as usize;
            let at = fill[l];
            out_cols[at] = k as u32;
            out_w[at] = w[e];
            out_c[at] = c[e];
            fill[l] += 1;
        }
    }
    // Upper parts follow.
    for k in 0..n {
        let (a, b) = (offsets[k], offsets[k + 1]);
        let at = fill[k];
        out_cols[at..at + (b - a)].copy_from_slice(&cols[a..b]);
        out_w[at..at + (b - a)].copy_from_slice(&w[a..b]);
        out_c[at..at + (b - a)].copy_from_slice(&c[a..b]);
    }
    (
        SparseRows {
            offsets: full_offsets,
            cols: out_cols,
            vals: out_w,
        },
        out_c,
    )
}
