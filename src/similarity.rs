//! Fine-level edge similarity ω (ALGORITHM.md §1.2, §5.2; the paper's §3.1 and §5).
//!
//! ```text
//!  κ_ij = |κ_H(i) − κ_H(j)|            θ_ij = angle between the normals
//!  ξ_ij = max(0, 1 + λ · concave_ij · θ_ij)     concave_ij = −1 same convexity, +1 otherwise
//!  ω_ij = exp(−α (η κ_ij/μ_κ + (1 − η) ξ_ij/μ_ξ))        μ = means over the undirected edges
//! ```
//! Oriented normals (input normals, mesh winding) use the mesh formulas; unoriented PCA normals
//! use the orientation-free test of §5.2 (θ ∈ [0, π/2], convexity compared after flipping n_j to
//! agree with n_i). A point whose geometry is undefined (NaN) counts as flat and same-convex.

use crate::geometry::{edge_convexity, Geometry};
use crate::graph::NeighborGraph;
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
}

impl Default for SimilarityParams {
    fn default() -> Self {
        SimilarityParams {
            alpha: 0.5,
            eta: 0.6,
            lambda: 0.5,
        }
    }
}

/// Edge weights aligned with the graph's CSR entries, plus the global means they used.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeWeights {
    /// ω per CSR entry (bitwise symmetric: entry (i, j) equals entry (j, i)).
    pub omega: Vec<f64>,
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
    let n = graph.len();
    let oriented = geometry.oriented;
    // (κ_ij, ξ_ij) for entries with j > i; other entries filled from the mirror.
    let terms = |i: usize, j: usize| -> (f64, f64) {
        let k = (kappa(geometry, i) - kappa(geometry, j)).abs();
        let (ni, nj) = (geometry.normals[i], geometry.normals[j]);
        if ni[0].is_nan() || nj[0].is_nan() {
            return (k, 1.0);
        }
        let (same, theta) = if oriented {
            let c = dot(ni, nj).clamp(-1.0, 1.0);
            (geometry.convex(i) == geometry.convex(j), c.acos())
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
    let (sum_k, sum_x, m) = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|i| {
            let mut acc = (0.0f64, 0.0f64, 0usize);
            for &j in graph.neighbors(i) {
                if j as usize > i {
                    let t = terms(i, j as usize);
                    acc.0 += t.0;
                    acc.1 += t.1;
                    acc.2 += 1;
                }
            }
            acc
        })
        .collect::<Vec<_>>()
        .chunks(1 << 14)
        .map(|c| {
            c.iter()
                .fold((0.0, 0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2))
        })
        .fold((0.0, 0.0, 0usize), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    let m = m.max(1) as f64;
    let mean_kappa = (sum_k / m).max(1e-30);
    let mean_xi = (sum_x / m).max(1e-30);
    // Pass 2: ω per entry, each from its edge's smaller end (bitwise symmetric).
    let mut omega = vec![0.0f64; graph.targets.len()];
    crate::graph::rows_mut(&mut omega, &graph.offsets)
        .into_par_iter()
        .enumerate()
        .with_min_len(1 << 12)
        .for_each(|(i, row)| {
            for (w, &j) in row.iter_mut().zip(graph.neighbors(i)) {
                let j = j as usize;
                let t = terms(i.min(j), i.max(j));
                *w = (-params.alpha
                    * (params.eta * t.0 / mean_kappa + (1.0 - params.eta) * t.1 / mean_xi))
                    .exp();
            }
        });
    EdgeWeights {
        omega,
        mean_kappa,
        mean_xi,
    }
}
