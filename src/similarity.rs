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
/// O(E), parallel over rows; deterministic (each undirected edge is computed once, from its
/// smaller end, and mirrored).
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
    let upper: Vec<(f64, f64)> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .flat_map_iter(|i| {
            graph
                .neighbors(i)
                .iter()
                .filter(move |&&j| j as usize > i)
                .map(move |&j| terms(i, j as usize))
        })
        .collect();
    let m = upper.len().max(1) as f64;
    // Fixed-order sums (deterministic): chunked partial sums added in order.
    let sum = |f: fn(&(f64, f64)) -> f64| -> f64 {
        upper
            .par_chunks(1 << 14)
            .map(|c| c.iter().map(f).sum::<f64>())
            .collect::<Vec<f64>>()
            .iter()
            .sum()
    };
    let mean_kappa = (sum(|t| t.0) / m).max(1e-30);
    let mean_xi = (sum(|t| t.1) / m).max(1e-30);
    let weight = |t: &(f64, f64)| {
        (-params.alpha * (params.eta * t.0 / mean_kappa + (1.0 - params.eta) * t.1 / mean_xi)).exp()
    };
    let upper_w: Vec<f64> = upper.par_iter().map(weight).collect();
    // Where each row's upper entries start in `upper`.
    let mut start = Vec::with_capacity(n + 1);
    start.push(0usize);
    for i in 0..n {
        let above = graph
            .neighbors(i)
            .iter()
            .filter(|&&j| j as usize > i)
            .count();
        start.push(start[i] + above);
    }
    let omega: Vec<f64> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .flat_map_iter(|i| {
            let row = graph.neighbors(i);
            let start = &start;
            let upper_w = &upper_w;
            let mut next_upper = start[i];
            row.iter()
                .map(move |&j| {
                    let j = j as usize;
                    if j > i {
                        let w = upper_w[next_upper];
                        next_upper += 1;
                        w
                    } else {
                        // Entry (j, i) of row j, j < i: its index among row j's upper entries.
                        let rj = graph.neighbors(j);
                        let pos = rj.partition_point(|&x| (x as usize) < i);
                        let first_upper = rj.partition_point(|&x| (x as usize) <= j);
                        upper_w[start[j] + pos - first_upper]
                    }
                })
                .collect::<Vec<f64>>()
        })
        .collect();
    EdgeWeights {
        omega,
        mean_kappa,
        mean_xi,
    }
}
