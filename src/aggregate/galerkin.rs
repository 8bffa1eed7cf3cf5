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

/// One coarse row: columns, couplings, counts, and the two diagonal values.
type CoarseRow = (Vec<u32>, Vec<f64>, Vec<f64>, f64, f64);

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
    let rows: Vec<CoarseRow> = (0..coarse)
        .into_par_iter()
        .with_min_len(64)
        .map_init(
            || {
                (
                    vec![0.0f64; coarse],
                    vec![0.0f64; coarse],
                    vec![false; coarse],
                    Vec::<u32>::new(),
                )
            },
            |(acc_w, acc_c, seen, touched), k| {
                touched.clear();
                let (children, pk) = pt.row(k);
                for (&i, &p_ik) in children.iter().zip(pk) {
                    let i = i as usize;
                    let mut add = |j: usize, w: f64, c: f64| {
                        let (ls, pls) = p.row(j);
                        for (&l, &p_jl) in ls.iter().zip(pls) {
                            let l = l as usize;
                            if !seen[l] {
                                seen[l] = true;
                                touched.push(l as u32);
                            }
                            acc_w[l] += p_ik * w * p_jl;
                            acc_c[l] += p_ik * c * p_jl;
                        }
                    };
                    add(i, level.internal[i], level.count_internal[i]);
                    let (js, ws) = level.coupling.row(i);
                    let base = level.coupling.offsets[i];
                    for (t, (&j, &w)) in js.iter().zip(ws).enumerate() {
                        add(j as usize, w, level.count[base + t]);
                    }
                }
                touched.sort_unstable();
                let mut cols = Vec::with_capacity(touched.len());
                let mut w = Vec::with_capacity(touched.len());
                let mut c = Vec::with_capacity(touched.len());
                let (mut diag_w, mut diag_c) = (0.0, 0.0);
                for &l in touched.iter() {
                    let l = l as usize;
                    if l == k {
                        diag_w = acc_w[l];
                        diag_c = acc_c[l];
                    } else if acc_w[l] > 0.0 || acc_c[l] > 0.0 {
                        cols.push(l as u32);
                        w.push(acc_w[l]);
                        c.push(acc_c[l]);
                    }
                    acc_w[l] = 0.0;
                    acc_c[l] = 0.0;
                    seen[l] = false;
                }
                (cols, w, c, diag_w, diag_c)
            },
        )
        .collect();
    let mut internal = Vec::with_capacity(coarse);
    let mut count_internal = Vec::with_capacity(coarse);
    let mut coupling_rows = Vec::with_capacity(coarse);
    let mut count_rows = Vec::with_capacity(coarse);
    for (cols, w, c, dw, dc) in rows {
        internal.push(dw);
        count_internal.push(dc);
        count_rows.push((cols.clone(), c));
        coupling_rows.push((cols, w));
    }
    let mut coupling = SparseRows::from_rows(coupling_rows);
    let count_m = SparseRows::from_rows(count_rows);
    let mut count = count_m.vals;
    mirror_lower(&mut coupling.vals, &coupling.offsets, &coupling.cols);
    mirror_lower(&mut count, &coupling.offsets, &coupling.cols);
    CoarseGraph {
        coupling,
        count,
        internal,
        count_internal,
    }
}

/// Replaces every entry (k, l) with l < k by entry (l, k), making the values bitwise symmetric.
fn mirror_lower(vals: &mut [f64], offsets: &[usize], cols: &[u32]) {
    let n = offsets.len() - 1;
    let fixed: Vec<(usize, f64)> = (0..n)
        .into_par_iter()
        .flat_map_iter(|k| {
            let (a, b) = (offsets[k], offsets[k + 1]);
            let vals = &*vals;
            cols[a..b]
                .iter()
                .enumerate()
                .filter(move |(_, &l)| (l as usize) < k)
                .filter_map(move |(t, &l)| {
                    let (la, lb) = (offsets[l as usize], offsets[l as usize + 1]);
                    cols[la..lb]
                        .binary_search(&(k as u32))
                        .ok()
                        .map(|pos| (a + t, vals[la + pos]))
                })
        })
        .collect();
    for (at, v) in fixed {
        vals[at] = v;
    }
}
