//! Salient-aggregate detection (ALGORITHM.md §2.7).

use crate::aggregate::saliency::{boundary_sums, Saliency};
use crate::aggregate::Pyramid;
// The energy condition lives beside Γ and Γᶜ, so detection and the pyramid's salient seeds share
// one test; it is part of detection's API.
pub use crate::aggregate::saliency::{Rule, REFERENCE_DEGREE};

impl DetectParams {
    /// The detection test (rule, area window, relative boundary) as the pyramid applies it:
    /// with `--seeds salient` the aggregates it passes stay seeds.
    pub fn salient_seeds(&self) -> crate::aggregate::coarsen::SalientSeeds {
        crate::aggregate::coarsen::SalientSeeds {
            rule: self.rule,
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
    /// level's other boundaries'
    /// ([`relative_boundary`](crate::aggregate::saliency::relative_boundary)); `None`: no such
    /// condition.
    pub max_relative: Option<f64>,
}

impl Default for DetectParams {
    /// ALGORITHM.md §9's, but s2 = 0.3 where the paper has 0.5: with `label`'s rest in connected
    /// pieces a part larger than 30% of the surface is what is left once the smaller ones are cut
    /// out, while at 0.5 a third of a uniform ground or slab, cut where the coarsest merges fell,
    /// passes as a salient part (its boundary is small for its area). Measured: sweep mean ARI
    /// 0.628 → 0.646, held-out layouts 3–5 at 100k 0.36 / 0.81 / 0.43 → 0.82 / 0.81 / 0.43.
    ///
    /// τ_Γ is 0.07 where the spec has 0.05 (2026-12-20). Noise blurs a part's crease, so more of
    /// the coupling crosses it: on layout 1 at 100k points and noise 0.3% of the scene's size, a
    /// box's aggregate (IoU 0.87) had Γ 0.20 and Γᶜ 0.27, where parts of clean scenes have Γ
    /// 0.001–0.004, and was not detected (pieces of the slab beside it: Γ ≥ 0.6, Γᶜ ≥ 0.37; that
    /// box needs τ_Γ 0.25, and 0.07 finds the parts just above 0.05, such as two of layout 2's at
    /// 25k points, a test). But a box's side face, bounded by convex creases, can look the same:
    /// Γ 0.097, Γᶜ 0.259 on the 8-part scene at 400k points and 0.1% noise, a false part from τ_Γ
    /// 0.1 on (`hagg generate eight-parts -n 100000 --noise 0.00068717 --seed 6`: from 0.08). Issue-4 grid (mean ARI / mean worst / parts found): 0.05 0.886 /
    /// 0.777 / 121, 0.07 0.903 / 0.790 / 126, 0.1 0.908 / 0.819 / 130, 0.15 0.900 / 0.769 / 135,
    /// 0.25 0.856 / 0.727 / 134 (the noisiest cells gain most from 0.25, the clean 25k–100k ones
    /// lose to spurious parts). README has the rest.
    fn default() -> Self {
        DetectParams {
            rule: Rule::Both {
                gamma: 0.07,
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
    let test = params.salient_seeds();
    let mut out = Vec::new();
    for (s, level) in pyramid.levels.iter().enumerate().skip(1) {
        let sums = params.max_relative.map(|_| boundary_sums(level));
        for k in 0..level.len() {
            if let Some(sal) = test.passes(level, k, total, sums) {
                out.push(Candidate {
                    level: s,
                    node: k as u32,
                    saliency: sal,
                    area_fraction: level.area_at(k) / total,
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
