//! Fine-level edge similarity ω (ALGORITHM.md §1.2, §5.2; the paper's §3.1 and §5).
//!
//! ```text
//!  κ_ij = |κ_H(i) − κ_H(j)|            θ_ij = angle between the normals
//!  ξ_ij = max(0, 1 + λ · concave_ij · θ_ij)     concave_ij = −1 same convexity, +1 otherwise
//!  ω_ij = exp(−α (η κ_ij/μ_κ + (1 − η) ξ_ij/μ_ξ))        μ = means over the undirected edges
//! ```
//! Oriented normals (input normals, mesh winding, `--orient propagate`) use the mesh formulas,
//! and on point sets a point counts as concave only below −T × the median |H|
//! ([`CONVEX_TOLERANCE`]); unoriented PCA normals use the orientation-free test of §5.2
//! (θ ∈ [0, π/2], convexity compared after flipping n_j to agree with n_i). A point whose geometry is undefined (NaN) counts as flat and same-convex.

use crate::geometry::{edge_convexity, Geometry};
use crate::graph::{row_blocks_mut, NeighborGraph, ROW_BLOCK};
use crate::math::dot;
use rayon::prelude::*;

/// The paper's similarity parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SimilarityParams {
    /// α, the similarity scale (paper 0.5).
    pub alpha: f64,
    /// η, the mix of curvature difference against the crease term (paper 0.6).
    pub eta: f64,
    /// λ, the weight of the normal angle in the crease term (paper 0.5).
    pub lambda: f64,
    /// With oriented normals on a point set, a point is concave only where its curvature is
    /// below −`convex_tolerance` × the median |curvature| ([`convex_threshold`]); 0 is the
    /// paper's sign test.
    pub convex_tolerance: f64,
}

impl Default for SimilarityParams {
    fn default() -> Self {
        SimilarityParams {
            alpha: 0.5,
            eta: 0.6,
            lambda: 0.5,
            convex_tolerance: CONVEX_TOLERANCE,
        }
    }
}

/// Edge weights aligned with the graph's CSR entries, plus the global means they used.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeWeights {
    /// ω per CSR entry (bitwise symmetric: entry (i, j) equals entry (j, i)), computed in f64 and
    /// stored in f32 (§9 allows it for level 0; it halves the largest matrix).
    pub omega: Vec<f32>,
    /// μ_κ: mean curvature difference over undirected edges (also normalises the statistics).
    pub mean_kappa: f64,
    /// μ_ξ: mean crease term.
    pub mean_xi: f64,
}

/// The curvature magnitude κ_H(i), 0 where undefined.
#[inline]
pub fn kappa(geometry: &Geometry, i: usize) -> f64 {
    let c = geometry.curvature[i].abs() as f64;
    if c.is_finite() {
        c
    } else {
        0.0
    }
}

/// The default [`SimilarityParams::convex_tolerance`].
///
/// The paper's convexity is the sign of δ·n (§1.1), and on a noisy flat surface that sign is a
/// coin flip: a convex crease's band then borders as many "concave" points as a concave one's,
/// and ξ cuts both alike, so a box on a slab (both flat, joined by a concave crease) is not told
/// from the slab. Counting points flat within the noise as convex makes only concave creases
/// cut (the minima rule). It needs an inside: input normals, or normals oriented by propagation
/// ([`crate::geometry::orient`]). Measured on the issue-4 grid's 100k and 400k cells (mean ARI /
/// mean worst / parts found; unoriented normals, the default: 0.692 / 0.554 / 45): the
/// scenes' true normals with the paper's sign test 0.711 / 0.549 / 41, with tolerance 1 0.722 /
/// 0.635 / 49, 2 0.730 / 0.629 / 48; propagated normals with tolerance 1 0.680 / 0.571 / 46, 2
/// 0.738 / 0.591 / 46.
pub const CONVEX_TOLERANCE: f64 = 2.0;

/// The curvature below which a point of `geometry` counts as concave: −tolerance × the median
/// |curvature| for oriented point sets, 0 (the paper's sign test) for meshes and unoriented
/// normals.
pub fn convex_threshold(geometry: &Geometry, tolerance: f64) -> f32 {
    convex_threshold_with(geometry, tolerance, None)
}

/// [`convex_threshold`] with the median |curvature| already known (`median`, from
/// [`median_abs`], which orienting does not change).
fn convex_threshold_with(geometry: &Geometry, tolerance: f64, median: Option<f32>) -> f32 {
    if !geometry.oriented || geometry.area.is_some() || tolerance <= 0.0 {
        return 0.0;
    }
    match median.or_else(|| median_abs(&geometry.curvature)) {
        Some(median) => -(tolerance as f32) * median,
        None => 0.0,
    }
}

/// The median of the finite |c| (the upper one of an even count); `None` if there is none.
fn median_abs(curvature: &[f32]) -> Option<f32> {
    let mut h: Vec<f32> = curvature
        .iter()
        .map(|c| c.abs())
        .filter(|c| c.is_finite())
        .collect();
    if h.is_empty() {
        return None;
    }
    let m = h.len() / 2;
    Some(*h.select_nth_unstable_by(m, f32::total_cmp).1)
}

/// Writes the full rows of a symmetric matrix into `full` from its upper entries in `upper`
/// (the entries (i, j), j ≥ i, of `graph`'s rows; the others are not read): each upper entry
/// copied, each lower entry (j, i) the copy of its mirror (i, j).
///
/// In `parts` ranges of rows, in parallel: a range scans its own rows' upper entries and writes
/// their mirrors that land in its own rows, in ascending source row, after the row's entries
/// from earlier ranges (so the place of each is a running count, not a search); the mirrors
/// that cross into a later range (few: the nodes are in Morton order) are placed afterwards by
/// binary search in the sorted row. Finding every mirror by binary search took 0.06–0.09 s at
/// 1M points.
fn mirror_rows(graph: &NeighborGraph, upper: &[f32], full: &mut [f32], parts: usize) {
    let n = graph.len();
    let offsets = &graph.offsets;
    let m = graph.targets.len();
    let parts = parts.clamp(1, n.max(1));
    let bounds: Vec<usize> = (0..=parts)
        .map(|p| match p {
            0 => 0,
            p if p == parts => n,
            p => offsets.partition_point(|&o| o < m * p / parts).min(n),
        })
        .collect();
    let mut slices = Vec::with_capacity(parts);
    let mut rest = &mut *full;
    for p in 0..parts {
        let len = offsets[bounds[p + 1]] - offsets[bounds[p]];
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
        slices.push((p, head));
        rest = tail;
    }
    let crossing: Vec<Vec<(usize, u32, u32)>> = slices
        .into_par_iter()
        .map(|(p, out)| {
            let (lo, hi) = (bounds[p], bounds[p + 1]);
            let base = offsets[lo];
            // Row i's next own lower entry: after its neighbours below `lo`.
            let mut fill: Vec<usize> = (lo..hi)
                .map(|i| {
                    let row = graph.neighbors(i);
                    offsets[i] - base + row.partition_point(|&t| (t as usize) < lo)
                })
                .collect();
            let mut crossing = Vec::new();
            for j in lo..hi {
                let row = graph.neighbors(j);
                for (e, &i) in (offsets[j]..offsets[j + 1]).zip(row) {
                    let i = i as usize;
                    if i < j {
                        continue;
                    }
                    out[e - base] = upper[e];
                    if i == j {
                        continue;
                    }
                    if i < hi {
                        let at = &mut fill[i - lo];
                        out[*at] = upper[e];
                        *at += 1;
                    } else {
                        crossing.push((e, i as u32, j as u32));
                    }
                }
            }
            crossing
        })
        .collect();
    for &(e, i, j) in crossing.iter().flatten() {
        let at = graph
            .neighbors(i as usize)
            .binary_search(&j)
            .unwrap_or_else(|_| unreachable!("the graph is symmetric"));
        full[offsets[i as usize] + at] = upper[e];
    }
}

/// The normals' angles over the graph's edges before the normals are oriented: per upper CSR
/// entry (i, j), j > i, `acos(|c|)` and `acos(−|c|)` with c = n_i·n_j. Orienting only negates
/// normals, and negating a normal negates its dot products exactly, so once oriented an edge's
/// angle is one of the two, to the bit: [`edge_weights_with`] then picks it by the sign of the
/// oriented dot product instead of calling acos.
///
/// `segment` makes the table while the orientation's trees grow
/// ([`propagate_beside`](crate::geometry::orient::propagate_beside)), on the core they leave
/// idle: at 1M points the similarity stage went 0.28–0.31 → 0.23–0.26 s and `segment` 4.62 →
/// 4.51 s (medians of 5 alternated runs).
#[derive(Debug, Clone, PartialEq)]
pub struct AngleTable {
    /// `acos(|c|)` per CSR entry (upper entries only; the others are 0).
    near: Vec<f32>,
    /// `acos(−|c|)` per CSR entry (likewise).
    far: Vec<f32>,
    /// The median |curvature| that [`convex_threshold`] reads (orienting only flips signs).
    median_abs_curvature: Option<f32>,
}

/// Makes the [`AngleTable`] of `graph` for `normals` and `curvature` (any orientation of them).
///
/// # Complexity
/// O(E), parallel over rows; the median O(N).
pub fn angle_table(graph: &NeighborGraph, normals: &[[f32; 3]], curvature: &[f32]) -> AngleTable {
    let mut near = vec![0.0f32; graph.targets.len()];
    let mut far = vec![0.0f32; graph.targets.len()];
    let o = &graph.offsets;
    row_blocks_mut(&mut near, o, ROW_BLOCK)
        .into_par_iter()
        .zip(row_blocks_mut(&mut far, o, ROW_BLOCK))
        .for_each(|((first, bn), (_, bf))| {
            let base = o[first];
            for i in first..(first + ROW_BLOCK).min(graph.len()) {
                let (s, e) = (o[i] - base, o[i + 1] - base);
                for ((a, b), &j) in bn[s..e]
                    .iter_mut()
                    .zip(&mut bf[s..e])
                    .zip(graph.neighbors(i))
                {
                    if j as usize > i {
                        let c = dot(normals[i], normals[j as usize]).clamp(-1.0, 1.0).abs();
                        (*a, *b) = (c.acos(), (-c).acos());
                    }
                }
            }
        });
    AngleTable {
        near,
        far,
        median_abs_curvature: median_abs(curvature),
    }
}

/// Computes ω for every edge of `graph`.
///
/// # Complexity
/// O(E), parallel over rows; deterministic, and bitwise symmetric (each entry is computed from
/// its edge's smaller end).
pub fn edge_weights(
    graph: &NeighborGraph,
    geometry: &Geometry,
    params: &SimilarityParams,
) -> EdgeWeights {
    edge_weights_with(graph, geometry, params, None)
}

/// [`edge_weights`], reading the oriented normals' angles from `table` (made from the same
/// normals before they were oriented, [`angle_table`]) instead of computing them: the same bits.
/// Unoriented normals ignore the table.
pub fn edge_weights_with(
    graph: &NeighborGraph,
    geometry: &Geometry,
    params: &SimilarityParams,
    table: Option<AngleTable>,
) -> EdgeWeights {
    let oriented = geometry.oriented;
    let table = table.filter(|t| oriented && t.near.len() == graph.targets.len());
    let median = table.as_ref().and_then(|t| t.median_abs_curvature);
    let concave_below = convex_threshold_with(geometry, params.convex_tolerance, median);
    let convex = |i: usize| !(geometry.curvature[i] < concave_below);
    // (κ_ij, ξ_ij) for entries with j > i; other entries filled from the mirror.
    // `angle`: the table's two angles for the edge, when there is a table.
    let terms = |i: usize, j: usize, angle: Option<(f32, f32)>| -> (f64, f64) {
        let k = (kappa(geometry, i) - kappa(geometry, j)).abs();
        let (ni, nj) = (geometry.normals[i], geometry.normals[j]);
        if ni[0].is_nan() || nj[0].is_nan() {
            return (k, 1.0);
        }
        let (same, theta) = if oriented {
            let c = dot(ni, nj).clamp(-1.0, 1.0);
            let theta = match angle {
                // c is ±|c| of the table's edge exactly, so its sign bit says which of the
                // two acos(c) is (−0 included).
                Some((near, far)) => {
                    if c.is_sign_negative() {
                        far
                    } else {
                        near
                    }
                }
                None => c.acos(),
            };
            (convex(i) == convex(j), theta)
        } else {
            edge_convexity(ni, geometry.curvature[i], nj, geometry.curvature[j])
        };
        let concave = if same { -1.0 } else { 1.0 };
        (k, (1.0 + params.lambda * concave * theta as f64).max(0.0))
    };
    // Terms per CSR entry, each computed from the edge's smaller end so (i, j) and (j, i) are
    // the same bits.
    // Two passes over the terms (cheap to recompute) rather than a stored (κ, ξ) per entry:
    // that buffer was 16 bytes per entry, 350 MB at 1M points.
    // Pass 1: means over undirected edges (the entries with j > i), in a fixed order.
    // Each undirected edge is evaluated once, from its upper entry (j > i): pass 1 keeps its two
    // terms (κ in `omega`, ξ in `xi`, f32) and sums them in f64 for the means; pass 2 turns the
    // upper entries into ω; pass 3 writes the full rows into `xi`, the lower entries mirrored
    // (found by binary search in the sorted row j), so ω is bitwise symmetric. Evaluating every
    // directed entry instead took 0.40 s for 1M points; this took 0.28 s.
    // With a table, its two arrays become `omega` and `xi`: each upper entry reads its angles
    // before its terms overwrite them.
    let with_table = table.is_some();
    let (mut omega, mut xi) = match table {
        Some(t) => (t.near, t.far),
        None => (
            vec![0.0f32; graph.targets.len()],
            vec![0.0f32; graph.targets.len()],
        ),
    };
    // Per block of SUM_BLOCK rows: each row's sums from zero, folded over the block's rows in
    // order; then the blocks folded in order. A fixed-shape reduction: the same sums for any
    // thread count.
    const SUM_BLOCK: usize = 1 << 14;
    let o = &graph.offsets;
    let partial: Vec<(f64, f64, usize)> = row_blocks_mut(&mut omega, o, SUM_BLOCK)
        .into_par_iter()
        .zip(row_blocks_mut(&mut xi, o, SUM_BLOCK))
        .map(|((first, bk), (_, bx))| {
            let base = o[first];
            let mut block = (0.0f64, 0.0f64, 0usize);
            for i in first..(first + SUM_BLOCK).min(graph.len()) {
                let (s, e) = (o[i] - base, o[i + 1] - base);
                let mut acc = (0.0f64, 0.0f64, 0usize);
                for ((k, x), &j) in bk[s..e]
                    .iter_mut()
                    .zip(&mut bx[s..e])
                    .zip(graph.neighbors(i))
                {
                    if j as usize > i {
                        let t = terms(i, j as usize, with_table.then_some((*k, *x)));
                        acc.0 += t.0;
                        acc.1 += t.1;
                        acc.2 += 1;
                        (*k, *x) = (t.0 as f32, t.1 as f32);
                    }
                }
                block = (block.0 + acc.0, block.1 + acc.1, block.2 + acc.2);
            }
            block
        })
        .collect();
    let (sum_k, sum_x, m) = partial
        .iter()
        .fold((0.0, 0.0, 0usize), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    drop(partial);
    let m = m.max(1) as f64;
    let mean_kappa = (sum_k / m).max(1e-30);
    let mean_xi = (sum_x / m).max(1e-30);
    row_blocks_mut(&mut omega, o, ROW_BLOCK)
        .into_par_iter()
        .zip(row_blocks_mut(&mut xi, o, ROW_BLOCK))
        .for_each(|((first, bk), (_, bx))| {
            let base = o[first];
            for i in first..(first + ROW_BLOCK).min(graph.len()) {
                let (s, e) = (o[i] - base, o[i + 1] - base);
                for ((k, &x), &j) in bk[s..e].iter_mut().zip(&bx[s..e]).zip(graph.neighbors(i)) {
                    if j as usize > i {
                        *k = (-params.alpha
                            * (params.eta * *k as f64 / mean_kappa
                                + (1.0 - params.eta) * x as f64 / mean_xi))
                            .exp() as f32;
                    }
                }
            }
        });
    // The full rows in `xi` (free now), `xi` then is ω: each upper entry its own, each lower
    // entry ω_ij = ω_ji (the same bits). (Staging the lower entries and copying them back into
    // `omega` took a second pass over the rows.)
    mirror_rows(graph, &omega, &mut xi, rayon::current_num_threads());
    drop(omega);
    let omega = xi;
    EdgeWeights {
        omega,
        mean_kappa,
        mean_xi,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrored_rows_are_the_same_in_any_number_of_parts() {
        // A random symmetric graph with long edges between the parts.
        let n = 400;
        let mut x = 5u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut rows: Vec<Vec<u32>> = vec![Vec::new(); n];
        for i in 0..n {
            for _ in 0..3 {
                let j = if next() % 5 == 0 {
                    (next() % n as u64) as usize
                } else {
                    (i + 1 + (next() % 4) as usize).min(n - 1)
                };
                if j != i && !rows[i].contains(&(j as u32)) {
                    rows[i].push(j as u32);
                    rows[j].push(i as u32);
                }
            }
        }
        let mut graph = NeighborGraph {
            offsets: vec![0],
            ..Default::default()
        };
        for r in &mut rows {
            r.sort_unstable();
            graph.targets.extend_from_slice(r);
            graph.offsets.push(graph.targets.len());
        }
        // Upper entries hold distinct values; lower ones garbage that must not be read.
        let upper: Vec<f32> = (0..graph.targets.len())
            .map(|e| {
                let i = graph.offsets.partition_point(|&o| o <= e) - 1;
                if (graph.targets[e] as usize) > i {
                    e as f32 + 0.5
                } else {
                    f32::NAN
                }
            })
            .collect();
        for parts in [1, 2, 3, 7, 1000] {
            let mut full = vec![-1.0f32; upper.len()];
            mirror_rows(&graph, &upper, &mut full, parts);
            for i in 0..n {
                for (e, &j) in (graph.offsets[i]..graph.offsets[i + 1]).zip(graph.neighbors(i)) {
                    let j = j as usize;
                    let want = if j > i {
                        upper[e]
                    } else {
                        let at = graph.neighbors(j).binary_search(&(i as u32)).unwrap();
                        upper[graph.offsets[j] + at]
                    };
                    assert_eq!(
                        full[e].to_bits(),
                        want.to_bits(),
                        "parts {parts} ({i}, {j})"
                    );
                }
            }
        }
    }
}
