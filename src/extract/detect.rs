//! Salient-aggregate detection (ALGORITHM.md §2.7).

use crate::aggregate::saliency::{boundary_sums, relative_passes, saliency, Saliency};
use crate::aggregate::Pyramid;

/// The energy condition.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Γ < gamma and Γᶜ < contrast (the spec's default: 0.05 and 0.30).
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
        let scale = if mean_degree > 0.0 {
            REFERENCE_DEGREE / mean_degree
        } else {
            1.0
        };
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

impl DetectParams {
    /// The same test as [`SalientSeeds`](crate::aggregate::coarsen::SalientSeeds), for the
    /// pyramid: the aggregates this would detect stay seeds.
    pub fn salient_seeds(&self) -> crate::aggregate::coarsen::SalientSeeds {
        let (gamma, contrast) = match self.rule {
            Rule::Both { gamma, contrast } => (gamma, contrast),
            Rule::Gamma(t) => (t, f64::INFINITY),
            Rule::Contrast(t) => (f64::INFINITY, t),
        };
        crate::aggregate::coarsen::SalientSeeds {
            gamma,
            contrast,
            min_area: self.min_area,
            max_area: self.max_area,
            max_relative: self.max_relative,
        }
    }
}

/// Detection parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DetectParams {
    /// The energy condition.
    pub rule: Rule,
    /// s1: smallest area fraction of a feature (paper 0.01).
    pub min_area: f64,
    /// s2: largest area fraction (paper 0.5; hagg 0.3, see [`DetectParams::default`]).
    pub max_area: f64,
    /// Also require the aggregate's mean boundary coupling to be below this fraction of the
    /// level's other boundaries' ([`relative_boundary`]); `None`: no such condition.
    pub max_relative: Option<f64>,
}

impl Default for DetectParams {
    /// ALGORITHM.md §9's, but s2 = 0.3 where the paper has 0.5: with `label`'s rest in connected
    /// pieces a part larger than 30% of the surface is what is left once the smaller ones are cut
    /// out, while at 0.5 a third of a uniform ground or slab, cut where the coarsest merges fell,
    /// passes as a salient part (its boundary is small for its area). Measured: sweep mean ARI
    /// 0.628 → 0.646, held-out layouts 3–5 at 100k 0.36 / 0.81 / 0.43 → 0.82 / 0.81 / 0.43.
    fn default() -> Self {
        DetectParams {
            rule: Rule::Both {
                gamma: 0.05,
                contrast: 0.30,
            },
            min_area: 0.01,
            max_area: 0.3,
            max_relative: None,
        }
    }
}

/// A salient aggregate before refinement.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// Its level (≥ 1).
    pub level: usize,
    /// Its index in that level.
    pub node: u32,
    /// Its saliency.
    pub saliency: Saliency,
    /// Its area as a fraction of the total.
    pub area_fraction: f64,
}

/// Every aggregate of every level ≥ 1 that passes the rule and the area window, with the
/// saliency of all aggregates per level for calibration.
pub fn detect(pyramid: &Pyramid, params: &DetectParams) -> Vec<Candidate> {
    let total = pyramid.levels[0].total_area();
    let mut out = Vec::new();
    for (s, level) in pyramid.levels.iter().enumerate().skip(1) {
        let sums = params.max_relative.map(|_| boundary_sums(level));
        for k in 0..level.len() {
            let frac = level.area_at(k) / total;
            if frac < params.min_area || frac > params.max_area {
                continue;
            }
            let sal = saliency(level, k);
            if params.rule.passes(&sal) && relative_passes(level, k, params.max_relative, sums) {
                out.push(Candidate {
                    level: s,
                    node: k as u32,
                    saliency: sal,
                    area_fraction: frac,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_energy_threshold_follows_the_graph_degree() {
        let rule = Rule::Both {
            gamma: 0.05,
            contrast: 0.3,
        };
        assert_eq!(rule.for_degree(REFERENCE_DEGREE), rule);
        assert_eq!(
            rule.for_degree(REFERENCE_DEGREE / 2.0),
            Rule::Both {
                gamma: 0.1,
                contrast: 0.3
            }
        );
        assert_eq!(Rule::Contrast(0.3).for_degree(6.0), Rule::Contrast(0.3));
        assert_eq!(Rule::Gamma(0.05).for_degree(0.0), Rule::Gamma(0.05));
    }
}
