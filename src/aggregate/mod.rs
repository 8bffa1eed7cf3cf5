//! The aggregation pyramid (ALGORITHM.md §2, §3): seeds, interpolation, Galerkin coarse graphs,
//! multiscale statistics and rescaled couplings, level after level.
//!
//! ```text
//!  level 0 (fine graph, ω) ──P⁰──► level 1 ──P¹──► level 2 ── … ──► top (≤ 2 nodes, or stalled)
//!  each step: seeds (§2.2) → P (§2.3) → PᵀW̄P, PᵀCntP, Pᵀa, π-moments (§2.4, §3.1) → φ (§3.2)
//! ```
//! [`Pyramid::build_from`] coarsens any level handed to it, so a tiled mode can build the first
//! levels per tile and continue globally on the same code.

pub mod area;
pub mod coarsen;
pub mod galerkin;
pub mod level;
pub mod saliency;
pub mod stats;

use crate::geometry::Geometry;
use crate::graph::NeighborGraph;
use crate::math::Vec3;
use crate::similarity::{kappa, EdgeWeights};
use coarsen::CoarsenParams;
use level::{EntryCounts, Level, SparseRows};
use rayon::prelude::*;
use stats::{KnNoise, Rescale};

/// How the pyramid is built.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PyramidConfig {
    /// Seeds and interpolation.
    pub coarsen: CoarsenParams,
    /// The coupling rescale.
    pub rescale: Rescale,
    /// Stop when a level keeps more than this fraction of the previous one's nodes.
    pub stall_ratio: f64,
    /// At most this many levels above level 0.
    pub max_levels: usize,
    /// If a coarse level's mean degree exceeds this, weak couplings are dropped (0 disables).
    pub degree_cap: f64,
    /// How the aggregates' kn is cleaned of the normals' noise (`--kn-floor`).
    pub kn_noise: KnNoise,
}

impl Default for PyramidConfig {
    fn default() -> Self {
        PyramidConfig {
            coarsen: CoarsenParams::default(),
            rescale: Rescale::default_factors(1.0, 1.0),
            stall_ratio: 0.95,
            max_levels: 40,
            degree_cap: 64.0,
            kn_noise: KnNoise::None,
        }
    }
}

/// What one level measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LevelReport {
    /// Level index.
    pub level: usize,
    /// Nodes.
    pub nodes: usize,
    /// N_s / N_{s−1}.
    pub ratio: f64,
    /// Mean couplings per node.
    pub mean_degree: f64,
    /// Whether the degree cap pruned this level.
    pub pruned: bool,
    /// Seconds to build it.
    pub seconds: f64,
}

/// The whole hierarchy: levels 0..=top and the interpolation matrices between them.
#[derive(Debug, Clone)]
pub struct Pyramid {
    /// `levels[s]`, level 0 the finest.
    pub levels: Vec<Level>,
    /// `interp[s]` = P^s, N_s × N_{s+1}.
    pub interp: Vec<SparseRows>,
    /// `seeds[s][c]`: the level-s node that became node c of level s + 1. Every level-s node
    /// that P^s interpolates from c is that seed or one of its neighbours on level s (§2.3
    /// interpolates from seed neighbours only), which is how refinement finds a coarse node's
    /// children without a transpose of P.
    pub seeds: Vec<Vec<u32>>,
    /// Per-level measurements.
    pub reports: Vec<LevelReport>,
}

/// Level 0 from the fine graph, its weights and geometry (§1, §3.1: f = κ_H / μ_κ).
///
/// Takes the graph, weights and positions by value: level 0 is the fine graph, not a copy of it
/// (the positions become its centroids; take them back from `levels[0].centroid`). Areas are the
/// geometry's vertex areas for meshes, 1 per point (implicit) for point sets.
pub fn fine_level(
    graph: NeighborGraph,
    weights: EdgeWeights,
    geometry: &Geometry,
    xyz: Vec<Vec3>,
) -> Level {
    let n = graph.len();
    // Point sets: every point has area 1, kept implicit (8 bytes a point).
    let area: Vec<f64> = match &geometry.area {
        Some(a) => a.iter().map(|&x| (x as f64).max(0.0)).collect(),
        None => Vec::new(),
    };
    let f: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|i| kappa(geometry, i) / weights.mean_kappa)
        .collect();
    Level {
        coupling: SparseRows {
            offsets: graph.offsets,
            cols: graph.targets,
            vals: weights.omega,
        },
        count: EntryCounts::Unit,
        count_cut: Vec::new(),
        internal: Vec::new(),
        count_internal: Vec::new(),
        m2: Vec::new(),
        m1: f,
        area,
        centroid: xyz,
        fine_normals: Vec::new(),
        planar: None,
    }
}

impl Pyramid {
    /// Coarsens `fine` until a stopping rule holds (§2.5): ≤ 2 nodes, a stall (the stalled level
    /// is not kept), every node isolated, or `max_levels`.
    ///
    /// Complexity: O(N) overall for bounded degrees (levels shrink geometrically); every step is
    /// deterministic for any thread count.
    pub fn build_from(fine: Level, config: &PyramidConfig) -> Pyramid {
        let mut reports = vec![LevelReport {
            level: 0,
            nodes: fine.len(),
            ratio: 1.0,
            mean_degree: fine.mean_degree(),
            pruned: false,
            seconds: 0.0,
        }];
        assert!(
            !config.rescale.needs_planar() || fine.fine_normals.len() == fine.len(),
            "the rescale reads aggregate moments: level 0 needs `fine_normals`"
        );
        // Morton keys of centroids over the fine level's bounds: the seed order's tie-break.
        let (lo, inv) = bounds(&fine.centroid);
        let mut levels = vec![fine];
        let mut interp = Vec::new();
        let mut seeds = Vec::new();
        while levels.len() <= config.max_levels {
            let t = std::time::Instant::now();
            let cur = levels
                .last()
                .unwrap_or_else(|| unreachable!("levels starts non-empty"));
            let n = cur.len();
            if n <= 2 || cur.coupling.nnz() == 0 {
                break;
            }
            let keys: Vec<u64> = cur
                .centroid
                .par_iter()
                .map(|&c| crate::math::morton(c, lo, inv))
                .collect();
            let coarse_of = coarsen::select_seeds(cur, &keys, &config.coarsen);
            let coarse = coarse_of.iter().filter(|&&c| c != u32::MAX).count();
            // Isolated nodes (a mesh's unreferenced vertices, detached components already
            // collapsed) stay singleton seeds forever; the stall test counts the others only.
            let isolated = (0..n).filter(|&i| cur.coupling.row(i).0.is_empty()).count();
            if (coarse - isolated) as f64 > config.stall_ratio * (n - isolated) as f64 {
                break;
            }
            let p = coarsen::interpolation(cur, &coarse_of, &config.coarsen);
            let mut seed_of = vec![0u32; coarse];
            for (i, &c) in coarse_of.iter().enumerate() {
                if c != u32::MAX {
                    seed_of[c as usize] = i as u32;
                }
            }
            let pt = p.transpose(coarse);
            let (area, m1, m2, centroid) = stats::coarse_moments(cur, &pt);
            let s = levels.len();
            // The §3.4 moments exist from the first level a factor reads them, computed there
            // straight from level 0 and carried upward (the levels above are small).
            // With kn from the children the moments start a level lower, so the first level a
            // factor reads has children that carry them.
            let children = config.kn_noise == KnNoise::Children;
            let planar_from =
                config
                    .rescale
                    .planar_from()
                    .map(|f| if children { (f - 1).max(1) } else { f });
            let planar = match planar_from {
                Some(first) if s == first => {
                    let chain: Vec<&SparseRows> = interp.iter().chain([&p]).collect();
                    Some(stats::planar_from_fine(
                        &levels[0],
                        &chain,
                        coarse,
                        config.kn_noise,
                    ))
                }
                Some(first) if s > first => stats::coarse_planar(cur, &p, coarse, children),
                _ => None,
            };
            // The node statistics first: the rescale φ reads them, and Galerkin applies it to
            // each coupling before rounding it to f32.
            let mut next = Level {
                coupling: SparseRows::default(),
                count: EntryCounts::Dropped,
                count_cut: Vec::new(),
                internal: Vec::new(),
                count_internal: Vec::new(),
                area,
                m1,
                m2,
                centroid,
                fine_normals: Vec::new(),
                planar,
            };
            let g = {
                let phi = config.rescale.factor(&next, s);
                galerkin::galerkin(cur, &p, pt, coarse, phi.as_ref(), config.degree_cap)
            };
            let pruned = g.pruned;
            next.coupling = g.coupling;
            next.count = EntryCounts::Values(g.count);
            next.internal = g.internal;
            next.count_internal = g.count_internal;
            next.sum_counts();
            // The finer level's per-entry counts served their only purpose.
            if let Some(prev) = levels.last_mut() {
                prev.count = EntryCounts::Dropped;
            }
            reports.push(LevelReport {
                level: s,
                nodes: coarse,
                ratio: coarse as f64 / n as f64,
                mean_degree: next.mean_degree(),
                pruned,
                seconds: t.elapsed().as_secs_f64(),
            });
            levels.push(next);
            interp.push(p);
            seeds.push(seed_of);
        }
        Pyramid {
            levels,
            interp,
            seeds,
            reports,
        }
    }

    /// The top level's index.
    pub fn top(&self) -> usize {
        self.levels.len() - 1
    }

    /// Drops every level's couplings and counts (after refinement, which is their last use);
    /// areas, moments, reports and P stay, so [`Pyramid::hard_assignment`] still works.
    pub fn drop_couplings(&mut self) {
        for level in &mut self.levels {
            level.coupling = SparseRows::default();
            level.count = EntryCounts::Dropped;
        }
    }

    /// Each level-0 node's level-`m` aggregate: the coarse node with the largest entry of
    /// P⁰⋯P^{m−1} (ties: smaller index), computed exactly top-down with sparse rows.
    ///
    /// Complexity: O(Σ_s nnz(P^s) · r) for rows of r entries; rows are kept flat per level.
    pub fn hard_assignment(&self, m: usize) -> Vec<u32> {
        let m = m.min(self.top());
        // Rows at level s: sparse (coarse-m node, weight), sorted by node, flat.
        let mut offsets: Vec<usize> = (0..=self.levels[m].len()).collect();
        let mut entries: Vec<(u32, f64)> =
            (0..self.levels[m].len()).map(|k| (k as u32, 1.0)).collect();
        for s in (0..m).rev() {
            let p = &self.interp[s];
            let n = p.rows();
            let chunk = (n / (8 * rayon::current_num_threads().max(1))).max(1 << 10);
            // Per chunk of rows: running row ends and the entries.
            type Flat = (Vec<usize>, Vec<(u32, f64)>);
            let parts: Vec<Flat> = (0..n.div_ceil(chunk))
                .into_par_iter()
                .map(|c| {
                    let mut ends = Vec::new();
                    let mut out: Vec<(u32, f64)> = Vec::new();
                    let mut acc: Vec<(u32, f64)> = Vec::new();
                    for i in c * chunk..((c + 1) * chunk).min(n) {
                        let (cs, ps) = p.row(i);
                        acc.clear();
                        for (&c, &pv) in cs.iter().zip(ps) {
                            let r = &entries[offsets[c as usize]..offsets[c as usize + 1]];
                            acc.extend(r.iter().map(|&(t, w)| (t, pv * w)));
                        }
                        level::merge_sparse_into(&mut acc, &mut out);
                        ends.push(out.len());
                    }
                    (ends, out)
                })
                .collect();
            let total: usize = parts.iter().map(|x| x.1.len()).sum();
            let mut next_offsets = Vec::with_capacity(n + 1);
            next_offsets.push(0);
            let mut next_entries = Vec::with_capacity(total);
            for (ends, out) in parts {
                let base = next_entries.len();
                next_offsets.extend(ends.iter().map(|e| base + e));
                next_entries.extend_from_slice(&out);
            }
            offsets = next_offsets;
            entries = next_entries;
        }
        (0..offsets.len() - 1)
            .map(|i| {
                entries[offsets[i]..offsets[i + 1]]
                    .iter()
                    .fold((u32::MAX, f64::NEG_INFINITY), |best, &(t, w)| {
                        if w > best.1 {
                            (t, w)
                        } else {
                            best
                        }
                    })
                    .0
            })
            .collect()
    }
}

fn bounds(c: &[[f32; 3]]) -> ([f32; 3], f32) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in c {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let ext = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max);
    (lo, if ext > 0.0 { 1.0 / ext } else { 0.0 })
}
