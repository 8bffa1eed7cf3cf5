//! Top-down boundary refinement (ALGORITHM.md §4): interpolate a feature's indicator down the
//! pyramid, snap it at δ1/δ2, and relax its fuzzy band with two Gauss–Seidel sweeps per level.

use crate::aggregate::Pyramid;
use std::collections::HashMap;

/// How the fuzzy band is relaxed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relax {
    /// The paper's rule: u_i ← 0 if its neighbours' average < δ1, 1 if > δ2, else unchanged.
    PaperLiteral,
    /// SWA's: u_i ← the neighbours' average, then snapped.
    SwaRelax,
}

/// Refinement parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RefineParams {
    /// δ1 (δ2 = 1 − δ1).
    pub delta: f64,
    /// Sweeps per level (paper: 2).
    pub sweeps: usize,
    /// The relaxation rule.
    pub relax: Relax,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            delta: 0.15,
            sweeps: 2,
            relax: Relax::PaperLiteral,
        }
    }
}

/// The refined indicator of aggregate `node` at `level` on the finest level: sorted
/// `(point, u)` with u > 0. `interp_t[s]` is (P^s)ᵀ for every s < `level`
/// ([`Pyramid::transposes`]).
///
/// Complexity: O(|support| · degree) per level.
pub fn refine(
    pyramid: &Pyramid,
    interp_t: &[crate::aggregate::level::SparseRows],
    level: usize,
    node: u32,
    params: &RefineParams,
) -> Vec<(u32, f64)> {
    let (d1, d2) = (params.delta, 1.0 - params.delta);
    let snap = |v: f64| {
        if v < d1 {
            0.0
        } else if v > d2 {
            1.0
        } else {
            v
        }
    };
    let mut u: Vec<(u32, f64)> = vec![(node, 1.0)];
    for s in (1..=level).rev() {
        let pt = &interp_t[s - 1];
        let mut fine: Vec<(u32, f64)> = Vec::new();
        for &(c, v) in &u {
            let (children, p) = pt.row(c as usize);
            for (&i, &pv) in children.iter().zip(p) {
                fine.push((i, pv * v));
            }
        }
        let merged = crate::aggregate::level::merge_sparse(fine);
        let mut values: HashMap<u32, f64> = merged.iter().map(|&(i, v)| (i, snap(v))).collect();
        let band: Vec<u32> = merged
            .iter()
            .map(|e| e.0)
            .filter(|i| {
                let v = values[i];
                v >= d1 && v <= d2
            })
            .collect();
        let w = &pyramid.levels[s - 1].coupling;
        for _ in 0..params.sweeps {
            for &i in &band {
                let (js, ws) = w.row(i as usize);
                let (mut num, mut den) = (0.0, 0.0);
                for (&j, &wij) in js.iter().zip(ws) {
                    let wij = f64::from(wij);
                    num += wij * values.get(&j).copied().unwrap_or(0.0);
                    den += wij;
                }
                if den <= 0.0 {
                    continue;
                }
                let avg = num / den;
                let new = match params.relax {
                    Relax::PaperLiteral => {
                        if avg < d1 {
                            0.0
                        } else if avg > d2 {
                            1.0
                        } else {
                            values[&i]
                        }
                    }
                    Relax::SwaRelax => snap(avg),
                };
                values.insert(i, new);
            }
        }
        u = merged
            .iter()
            .map(|&(i, _)| (i, values[&i]))
            .filter(|e| e.1 > 0.0)
            .collect();
    }
    u
}
