//! Top-down boundary refinement (ALGORITHM.md §4): interpolate a feature's indicator down the
//! pyramid, snap it at δ1/δ2, and relax its fuzzy band with two Gauss–Seidel sweeps per level.

use crate::aggregate::Pyramid;
use rayon::prelude::*;
use std::sync::Mutex;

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
/// `(point, u)` with u > 0.
///
/// Complexity: O(|support| · degree) per level.
pub fn refine(
    pyramid: &Pyramid,
    level: usize,
    node: u32,
    params: &RefineParams,
) -> Vec<(u32, f64)> {
    refine_with(pyramid, (level, node), params, &mut Vec::new())
}

/// [`refine`] for every `(level, node)` of `wanted`, in parallel, in order.
///
/// Each worker thread keeps one dense array of u over a level's nodes for all its candidates
/// (NaN where a node is not in the support), dropped when all are done. Until 2026-12-21 each
/// candidate gathered its terms in a list of (point, term) pairs, merged them by a sort and
/// looked u up in a hash map. On the 8-part scene at 1M points (0.1% noise, falloff 10) the
/// stage then took 0.41 s and `segment` peaked at 722 MB; with the dense arrays 0.15 s and 705 MB
/// (682 MB since refinement reads no transposes of P). The same indicators to the
/// bit: each point's terms are added in the same order.
pub fn refine_all(
    pyramid: &Pyramid,
    wanted: &[(usize, u32)],
    params: &RefineParams,
) -> Vec<Vec<(u32, f64)>> {
    let threads = rayon::current_num_threads().max(1);
    let pool: Vec<Mutex<Vec<f64>>> = (0..threads).map(|_| Mutex::new(Vec::new())).collect();
    wanted
        .par_iter()
        .map(|&at| {
            // A candidate never runs inside another on the same thread (the body makes no rayon
            // call), so the lock is free; a fresh array covers any other case.
            let slot = rayon::current_thread_index().unwrap_or(0) % threads;
            let mut own = Vec::new();
            let mut guard = pool[slot].try_lock().ok();
            let dense = match guard.as_deref_mut() {
                Some(d) => d,
                None => &mut own,
            };
            refine_with(pyramid, at, params, dense)
        })
        .collect()
}

/// [`refine`] with `dense`, u over a level's nodes: NaN where absent, on entry and on return.
fn refine_with(
    pyramid: &Pyramid,
    (level, node): (usize, u32),
    params: &RefineParams,
    dense: &mut Vec<f64>,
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
    let mut support: Vec<u32> = Vec::new();
    for s in (1..=level).rev() {
        let (p, seeds) = (&pyramid.interp[s - 1], &pyramid.seeds[s - 1]);
        let w = &pyramid.levels[s - 1].coupling;
        let n = pyramid.levels[s - 1].len();
        if dense.len() < n {
            dense.resize(n, f64::NAN);
        }
        // u on level s − 1: Σ_c p_ic u_c, each point's terms summed in ascending c. The nodes
        // that c interpolates to are its seed and some of the seed's neighbours; their rows
        // of P are short (about 4 entries at 1M points). Through Pᵀ instead, the transposes
        // of every level below the highest candidate cost 23 MB of `segment`'s peak on the
        // 8-part scene at 1M points (0.1% noise, falloff 10), where they set it (705 → 682 MB;
        // 73 MB resident while they lived).
        support.clear();
        for &(c, v) in &u {
            let seed = seeds[c as usize];
            for &i in std::iter::once(&seed).chain(w.row(seed as usize).0) {
                let (cs, ps) = p.row(i as usize);
                let Some(k) = cs.iter().position(|&x| x == c) else {
                    continue;
                };
                let pv = ps[k];
                let x = &mut dense[i as usize];
                if x.is_nan() {
                    *x = pv * v;
                    support.push(i);
                } else {
                    *x += pv * v;
                }
            }
        }
        support.sort_unstable();
        for &i in &support {
            dense[i as usize] = snap(dense[i as usize]);
        }
        let band: Vec<u32> = support
            .iter()
            .copied()
            .filter(|&i| {
                let v = dense[i as usize];
                v >= d1 && v <= d2
            })
            .collect();
        for _ in 0..params.sweeps {
            for &i in &band {
                let (js, ws) = w.row(i as usize);
                let (mut num, mut den) = (0.0, 0.0);
                for (&j, &wij) in js.iter().zip(ws) {
                    let wij = f64::from(wij);
                    let uj = dense[j as usize];
                    num += wij * if uj.is_nan() { 0.0 } else { uj };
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
                            dense[i as usize]
                        }
                    }
                    Relax::SwaRelax => snap(avg),
                };
                dense[i as usize] = new;
            }
        }
        u = support
            .iter()
            .map(|&i| (i, dense[i as usize]))
            .filter(|e| e.1 > 0.0)
            .collect();
        for &i in &support {
            dense[i as usize] = f64::NAN;
        }
    }
    u
}
