//! Multiscale statistics and the coupling rescale (ALGORITHM.md §3.1, §3.2).
//!
//! Each statistic that enters the rescale is a factor in (1, 2] chosen by configuration, so the
//! quality work can compare them one by one (issue: "build every statistic that enters the
//! coupling rescale as a small, separately testable factor"). φ_kl is the product of the active
//! factors, divided by 2 per factor in the normalised form (the spec's ÷4 for fG·fQ), so that
//! aggregates with identical statistics keep their coupling.

use super::level::{Level, SparseRows};
use rayon::prelude::*;

/// A statistic that rescales coarse couplings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Factor {
    /// fG = 1 + exp(−ρ |G_k − G_l|): mean curvature of the aggregates (paper's ρ).
    CurvatureMean {
        /// ρ.
        rho: f64,
        /// First level it applies at (below, it counts as neutral).
        from_level: usize,
    },
    /// fQ = 1 + exp(−ς |Q_k − Q_l|): total curvature variance inside the aggregates (paper's ς).
    CurvatureVariance {
        /// ς.
        varsigma: f64,
        /// First level it applies at.
        from_level: usize,
    },
}

impl Factor {
    /// The factor for coupling (k, l) at level `s`, in (1, 2]; 2 (neutral) before its level.
    #[inline]
    pub fn value(&self, level: &Level, s: usize, k: usize, l: usize) -> f64 {
        match *self {
            Factor::CurvatureMean { rho, from_level } => {
                if s < from_level {
                    2.0
                } else {
                    1.0 + (-rho * (level.mean(k) - level.mean(l)).abs()).exp()
                }
            }
            Factor::CurvatureVariance {
                varsigma,
                from_level,
            } => {
                if s < from_level {
                    2.0
                } else {
                    1.0 + (-varsigma * (level.variance(k) - level.variance(l)).abs()).exp()
                }
            }
        }
    }
}

/// How couplings are rescaled at each coarse level.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rescale {
    /// φ ≡ 1: plain Galerkin couplings (for tests of exactness).
    None,
    /// The paper's literal φ = Π factors ∈ (1, 2^n].
    Paper(Vec<Factor>),
    /// φ = Π factors / 2^n ∈ (2^-n, 1] (default; §3.2 says why).
    Normalized(Vec<Factor>),
}

impl Rescale {
    /// The spec's default: fG from level 1, fQ from level 2, ρ = ς = 1, normalised.
    pub fn default_factors(rho: f64, varsigma: f64) -> Rescale {
        Rescale::Normalized(vec![
            Factor::CurvatureMean { rho, from_level: 1 },
            Factor::CurvatureVariance {
                varsigma,
                from_level: 2,
            },
        ])
    }

    /// Multiplies every off-diagonal coupling of `level` (at level index `s`) by φ.
    pub fn apply(&self, level: &mut Level, s: usize) {
        let (factors, normalise) = match self {
            Rescale::None => return,
            Rescale::Paper(f) => (f, false),
            Rescale::Normalized(f) => (f, true),
        };
        let norm = if normalise {
            0.5f64.powi(factors.len() as i32)
        } else {
            1.0
        };
        let mut w = std::mem::take(level.coupling.coarse_mut());
        let lv = &*level;
        crate::graph::rows_mut(&mut w.vals, &w.offsets)
            .into_par_iter()
            .enumerate()
            .with_min_len(1 << 10)
            .for_each(|(k, row)| {
                let cols = &w.cols[w.offsets[k]..w.offsets[k + 1]];
                for (v, &l) in row.iter_mut().zip(cols) {
                    let l = l as usize;
                    // φ is symmetric in (k, l) by construction: evaluate it from the smaller end.
                    let (a, b) = (k.min(l), k.max(l));
                    let phi: f64 = factors
                        .iter()
                        .map(|f| f.value(lv, s, a, b))
                        .product::<f64>()
                        * norm;
                    *v *= phi;
                }
            });
        *level.coupling.coarse_mut() = w;
    }
}

/// Area and moments of the coarse level: a = Pᵀa, and the π-weighted averages
/// π_ik = p_ik a_i / a_k of m1, m2 and the centroid (§3.1).
pub fn coarse_moments(
    fine: &Level,
    pt: &SparseRows,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<[f32; 3]>) {
    let per: Vec<(f64, f64, f64, [f32; 3])> = (0..pt.rows())
        .into_par_iter()
        .with_min_len(1 << 10)
        .map(|k| {
            let (children, p) = pt.row(k);
            let mut area = 0.0;
            let (mut m1, mut m2, mut c) = (0.0, 0.0, [0.0f64; 3]);
            for (&i, &p_ik) in children.iter().zip(p) {
                let i = i as usize;
                let w = p_ik * fine.area[i];
                area += w;
                m1 += w * fine.m1[i];
                m2 += w * fine.m2_at(i);
                for (ca, fa) in c.iter_mut().zip(fine.centroid[i]) {
                    *ca += w * fa as f64;
                }
            }
            let inv = if area > 0.0 { 1.0 / area } else { 0.0 };
            (
                area,
                m1 * inv,
                m2 * inv,
                [
                    (c[0] * inv) as f32,
                    (c[1] * inv) as f32,
                    (c[2] * inv) as f32,
                ],
            )
        })
        .collect();
    let mut a = Vec::with_capacity(per.len());
    let mut m1 = Vec::with_capacity(per.len());
    let mut m2 = Vec::with_capacity(per.len());
    let mut c = Vec::with_capacity(per.len());
    for (x, y, z, w) in per {
        a.push(x);
        m1.push(y);
        m2.push(z);
        c.push(w);
    }
    (a, m1, m2, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_are_neutral_for_equal_statistics_and_before_their_level() {
        let level = Level {
            m1: vec![1.0, 1.0, 3.0],
            m2: vec![2.0, 2.0, 9.5],
            ..Default::default()
        };
        let f = Factor::CurvatureMean {
            rho: 1.0,
            from_level: 1,
        };
        assert_eq!(f.value(&level, 1, 0, 1), 2.0);
        assert!((f.value(&level, 1, 0, 2) - (1.0 + (-2.0f64).exp())).abs() < 1e-15);
        assert_eq!(f.value(&level, 0, 0, 2), 2.0);
        let q = Factor::CurvatureVariance {
            varsigma: 1.0,
            from_level: 2,
        };
        assert_eq!(q.value(&level, 1, 0, 2), 2.0);
        assert!((q.value(&level, 2, 0, 2) - (1.0 + (-0.5f64).exp())).abs() < 1e-15);
    }
}
