//! Seed selection and the interpolation matrix P (ALGORITHM.md §2.2, §2.3).

use super::level::{Level, SparseRows};
use rayon::prelude::*;

/// Parameters of one coarsening step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CoarsenParams {
    /// θ: a node becomes a seed when its coupling to the seeds so far is below θ · its degree
    /// (SWA's 0.2; larger gives more seeds and slower coarsening).
    pub theta: f64,
    /// τ_P: interpolation weights below τ_P · the row's largest are dropped (0 keeps all).
    pub truncate_relative: f64,
    /// m_P: at most this many interpolation weights per row.
    pub truncate_max: usize,
}

impl Default for CoarsenParams {
    fn default() -> Self {
        CoarsenParams {
            theta: 0.2,
            truncate_relative: 0.1,
            truncate_max: 6,
        }
    }
}

/// The seeds of `level`, as a map fine node → coarse index (`u32::MAX` for non-seeds).
///
/// Nodes are scanned by area descending, ties by the Morton code of the centroid, then index
/// (`order_key`), and a node becomes a seed when it is isolated or its coupling to the seeds
/// chosen so far is below θ times its degree (§2.2). Coarse indices follow fine index order.
///
/// Complexity: O(N log N) for the order, O(E) for the scan (sequential, deterministic).
pub fn select_seeds(level: &Level, order_key: &[u64], theta: f64) -> Vec<u32> {
    let n = level.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.par_sort_unstable_by(|&a, &b| {
        let (a, b) = (a as usize, b as usize);
        level
            .area_at(b)
            .total_cmp(&level.area_at(a))
            .then(order_key[a].cmp(&order_key[b]))
            .then(a.cmp(&b))
    });
    let degree: Vec<f64> = (0..n).into_par_iter().map(|i| level.cut(i)).collect();
    let mut to_seeds = vec![0.0f64; n];
    let mut seed = vec![false; n];
    crate::with_couplings!(&level.coupling, w => {
        for &i in &order {
            let i = i as usize;
            if degree[i] == 0.0 || to_seeds[i] < theta * degree[i] {
                seed[i] = true;
                let (cols, vals) = w.row(i);
                for (&j, &v) in cols.iter().zip(vals) {
                    to_seeds[j as usize] += f64::from(v);
                }
            }
        }
    });
    let mut next = 0u32;
    seed.iter()
        .map(|&s| {
            if s {
                next += 1;
                next - 1
            } else {
                u32::MAX
            }
        })
        .collect()
}

/// The interpolation matrix P (N_s × N_{s+1}) of §2.3: a seed interpolates from itself; a
/// non-seed from its adjacent seeds in proportion to its couplings to them, truncated (drop below
/// τ_P of the row's largest, keep at most m_P) and renormalised so every row sums to 1.
pub fn interpolation(level: &Level, coarse_of: &[u32], params: &CoarsenParams) -> SparseRows {
    let n = level.len();
    let chunk = (n / (8 * rayon::current_num_threads().max(1))).max(1024);
    // Flat per-chunk output (no per-row allocation): entries and running row ends.
    let chunks: Vec<(Vec<u32>, Vec<f64>, Vec<usize>)> = crate::with_couplings!(&level.coupling, wc => (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let mut cols = Vec::new();
            let mut vals = Vec::new();
            let mut ends = Vec::new();
            let mut entries: Vec<(u32, f64)> = Vec::new();
            for i in c * chunk..((c + 1) * chunk).min(n) {
                if coarse_of[i] != u32::MAX {
                    cols.push(coarse_of[i]);
                    vals.push(1.0);
                    ends.push(cols.len());
                    continue;
                }
                let (js, ws) = wc.row(i);
                entries.clear();
                entries.extend(
                    js.iter()
                        .zip(ws)
                        .map(|(&j, &w)| (j, f64::from(w)))
                        .filter(|&(j, w)| coarse_of[j as usize] != u32::MAX && w > 0.0)
                        .map(|(j, w)| (coarse_of[j as usize], w)),
                );
                // A non-seed always has a seed neighbour (its coupling to seeds is ≥ θ·degree).
                let max = entries.iter().map(|e| e.1).fold(0.0f64, f64::max);
                entries.retain(|e| e.1 >= params.truncate_relative * max);
                let m = params.truncate_max.max(1);
                if entries.len() > m {
                    // The m largest, ties by coarse index: a total order, so selecting them
                    // (O(r)) keeps the same set a full sort would.
                    entries.select_nth_unstable_by(m - 1, |a, b| {
                        b.1.total_cmp(&a.1).then(a.0.cmp(&b.0))
                    });
                    entries.truncate(m);
                }
                entries.sort_unstable_by_key(|e| e.0);
                let total: f64 = entries.iter().map(|e| e.1).sum();
                for &(c, w) in &entries {
                    cols.push(c);
                    vals.push(w / total);
                }
                ends.push(cols.len());
            }
            (cols, vals, ends)
        })
        .collect());
    let nnz: usize = chunks.iter().map(|c| c.0.len()).sum();
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0);
    let mut cols = Vec::with_capacity(nnz);
    let mut vals = Vec::with_capacity(nnz);
    for (c, v, ends) in chunks {
        let base = cols.len();
        offsets.extend(ends.iter().map(|e| base + e));
        cols.extend_from_slice(&c);
        vals.extend_from_slice(&v);
    }
    SparseRows {
        offsets,
        cols,
        vals,
    }
}
