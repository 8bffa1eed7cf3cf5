//! Per-aggregate saliency (ALGORITHM.md §2.6): the paper's energy Γ and the contrast form Γᶜ.

use super::level::Level;

/// Saliency of one aggregate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Saliency {
    /// Γ = cut / (½ I): the paper's Eq. 1 with U = e_k (+∞ when I = 0).
    pub gamma: f64,
    /// Γᶜ = (cut / cut count) / (I / internal count): mean boundary coupling over mean internal
    /// coupling (+∞ when the internal count is 0, 0 for a detached component).
    pub contrast: f64,
}

/// The saliency of aggregate `k` of `level`.
pub fn saliency(level: &Level, k: usize) -> Saliency {
    let cut = level.cut(k);
    let internal = level.internal[k];
    let gamma = if internal > 0.0 {
        cut / (0.5 * internal)
    } else {
        f64::INFINITY
    };
    let (ci, ce) = (level.count_internal[k], level.cut_count(k));
    let contrast = if ci <= 0.0 || internal <= 0.0 {
        f64::INFINITY
    } else if ce <= 0.0 {
        0.0
    } else {
        (cut / ce) / (internal / ci)
    };
    Saliency { gamma, contrast }
}

/// The factor a Γ threshold calibrated on the 20-NN graph takes on a graph of this mean degree
/// ([`REFERENCE_DEGREE`] / `mean_degree`; 1 for an empty graph).
pub fn degree_scale(mean_degree: f64) -> f64 {
    if mean_degree > 0.0 {
        REFERENCE_DEGREE / mean_degree
    } else {
        1.0
    }
}

/// The energy condition.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Γ < gamma and Γᶜ < contrast (the spec's default: 0.05 and 0.30; hagg's 0.25 and 0.35,
    /// with a concave boundary above 0.05, and 0.05 and 0.30 with `--planar`).
    Both {
        /// τ_Γ.
        gamma: f64,
        /// τ_c.
        contrast: f64,
    },
    /// The paper's Γ < τ_Γ alone.
    Gamma(f64),
    /// Γᶜ < τ_c alone.
    Contrast(f64),
}

/// The fine graph's mean degree the default τ_Γ was calibrated on: the symmetric 20-NN graph.
pub const REFERENCE_DEGREE: f64 = 22.0;

impl Rule {
    /// The rule with τ_Γ scaled by [`REFERENCE_DEGREE`] / `mean_degree` (Γᶜ, a ratio of means,
    /// needs no scaling). Γ = cut / (½ I) sums couplings, and a graph of lower degree has
    /// proportionally less internal weight per boundary edge: on the elephant's cotangent mesh
    /// graph (degree 6) the legs, trunk and ears sit at Γ 0.09–0.2, on the 20-NN graph of the same
    /// vertices at 0.02–0.07, and the unscaled 0.05 detected nothing on any of the three meshes.
    pub fn for_degree(self, mean_degree: f64) -> Rule {
        let scale = degree_scale(mean_degree);
        match self {
            Rule::Both { gamma, contrast } => Rule::Both {
                gamma: gamma * scale,
                contrast,
            },
            Rule::Gamma(t) => Rule::Gamma(t * scale),
            Rule::Contrast(t) => Rule::Contrast(t),
        }
    }

    /// True when `s` passes.
    pub fn passes(&self, s: &Saliency) -> bool {
        match *self {
            Rule::Both { gamma, contrast } => s.gamma < gamma && s.contrast < contrast,
            Rule::Gamma(t) => s.gamma < t,
            Rule::Contrast(t) => s.contrast < t,
        }
    }
}

/// Σ_k cut_k and Σ_k cut count_k over `level`: the level's boundary coupling and its count, every
/// boundary counted from both sides.
pub fn boundary_sums(level: &Level) -> (f64, f64) {
    (0..level.len()).fold((0.0, 0.0), |(c, n), k| {
        (c + level.cut(k), n + level.cut_count(k))
    })
}

/// Aggregate k's mean boundary coupling (per fine edge) over the mean of the level's other
/// boundaries (`sums` from [`boundary_sums`], k's own boundaries removed from both sides);
/// `None` when k has no boundary or no other boundary is left (a level of two nodes).
///
/// Γ and Γᶜ compare a boundary with the aggregate's internal weight, which was summed when its
/// pieces merged, while the boundary has been rescaled (φ ≤ 1) at every level since: near the top
/// any large aggregate has Γ ≈ 0.001 and Γᶜ ≈ 0.01, part or not. The level's other boundaries
/// have been through the same rescales, so this ratio does not drift.
pub fn relative_boundary(level: &Level, k: usize, sums: (f64, f64)) -> Option<f64> {
    let (c, n) = (level.cut(k), level.cut_count(k));
    let (rest_c, rest_n) = (sums.0 - 2.0 * c, sums.1 - 2.0 * n);
    if n <= 0.0 || rest_c <= 0.0 || rest_n <= 1e-9 * sums.1 {
        return None;
    }
    Some((c / n) / (rest_c / rest_n))
}

/// The condition `relative_boundary < max_relative` for aggregate `k`, as detection and the
/// salient seeds apply it: true when there is no threshold or nothing to compare with. `sums`
/// are the level's [`boundary_sums`], computed only when there is a threshold.
pub fn relative_passes(
    level: &Level,
    k: usize,
    max_relative: Option<f64>,
    sums: Option<(f64, f64)>,
) -> bool {
    match (max_relative, sums) {
        (Some(t), Some(sums)) => relative_boundary(level, k, sums).is_none_or(|r| r < t),
        _ => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aggregate::level::SparseRows;

    /// A path 0 – 1 – 2 – 3 with couplings 1, 1, 0.125 (exact in f32) and unit counts.
    fn path() -> Level {
        Level {
            coupling: SparseRows {
                offsets: vec![0, 1, 3, 5, 6],
                cols: vec![1, 0, 2, 1, 3, 2],
                vals: vec![1.0, 1.0, 1.0, 1.0, 0.125, 0.125],
            },
            count_cut: vec![1.0, 2.0, 2.0, 1.0],
            m1: vec![0.0; 4],
            ..Default::default()
        }
    }

    #[test]
    fn a_boundary_is_weak_against_the_levels_other_boundaries() {
        let level = path();
        let sums = boundary_sums(&level);
        assert!((sums.0 - 4.25).abs() < 1e-12 && sums.1 == 6.0, "{sums:?}");
        // Node 3: its one boundary (0.125) against the others (1, 1): 0.125.
        let r3 = relative_boundary(&level, 3, sums).unwrap();
        assert!((r3 - 0.125).abs() < 1e-12, "{r3}");
        // Node 0: 1 against (1 + 0.125) / 2.
        let r0 = relative_boundary(&level, 0, sums).unwrap();
        assert!((r0 - 1.0 / 0.5625).abs() < 1e-12, "{r0}");
        // Two nodes: nothing to compare with.
        let two = Level {
            coupling: SparseRows {
                offsets: vec![0, 1, 2],
                cols: vec![1, 0],
                vals: vec![0.5, 0.5],
            },
            count_cut: vec![1.0, 1.0],
            m1: vec![0.0; 2],
            ..Default::default()
        };
        assert_eq!(relative_boundary(&two, 0, boundary_sums(&two)), None);
    }
}
