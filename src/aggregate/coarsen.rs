//! Seed selection and the interpolation matrix P (ALGORITHM.md §2.2, §2.3).

use super::level::{Level, SparseRows};
use rayon::prelude::*;

/// Parameters of one coarsening step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CoarsenParams {
    /// θ: a node becomes a seed when its coupling to the seeds so far is below θ · its degree
    /// (SWA's 0.2; larger gives more seeds and slower coarsening).
    pub theta: f64,
    /// τ_P: interpolation weights below τ_P · the row's largest are dropped (0 keeps all).
    pub truncate_relative: f64,
    /// m_P: at most this many interpolation weights per row.
    pub truncate_max: usize,
    /// Salient aggregates that stay seeds whatever their coupling to the seeds before them
    /// (`None`: the coupling test alone, as the paper).
    pub keep_salient: Option<SalientSeeds>,
}

/// Which nodes become seeds, as `segment` chooses (the pipeline turns [`SeedRule::Salient`] into
/// [`SalientSeeds`] from the detection rule).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SeedRule {
    /// The paper's coupling test alone (the default: salient seeds measured no better, see
    /// [`SalientSeeds`]).
    #[default]
    Coupling,
    /// Also every aggregate that detection would report as a part ([`SalientSeeds`]).
    Salient,
}

/// Which aggregates become seeds for being salient (ALGORITHM.md §13 item 4): an aggregate that
/// detection would report as a part (its `rule` on Γ and Γᶜ, area within [`min_area`,
/// `max_area`] of the total, the optional relative boundary) stays a node of the next level.
/// Detection applies this same test ([`SalientSeeds::passes`]).
///
/// Without it, a part once formed is all coupled to the one aggregate around it, so the coupling
/// test never makes it a seed, and the next level merges it with its surroundings: at the top of
/// the pyramid the last step merges three or four nodes into one, and the complement of a small
/// part never exists as an aggregate. On the snowman with `--rho-k 2` the big sphere was three
/// pieces at level 8 and the last step merged them with the small sphere; kept apart, the small
/// sphere leaves the big one to form at level 9.
///
/// Not the default, by measurement (issue-4 sweep, 24 cells × 3 scenes; mean ARI / mean worst /
/// parts found, default 0.646 / 0.502 / 77, seed-2 scenes 0.648 / 0.507 / 75): alone 0.638 /
/// 0.499 / 79; with `--rho-k 2`, which then passes the snowman, 0.668 / 0.539 / 87 and on seed-2
/// scenes 0.653 / 0.508 / 88, but the held-out layouts 3–5 (100k) fall from 0.82 / 0.81 / 0.43 to
/// 0.48 / 0.70 / 0.78 and the 8-part test's seed 1 from 0.66 to 0.46. Kept parts leave the
/// surface around them in large pieces whose couplings the rescale has weakened level after
/// level, and those pieces then pass detection (Γ ≈ 0.001 at level 9 for 28% of a uniform slab).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SalientSeeds {
    /// The energy condition on Γ and Γᶜ.
    pub rule: super::saliency::Rule,
    /// Smallest area, as a fraction of the total.
    pub min_area: f64,
    /// Largest area, as a fraction of the total.
    pub max_area: f64,
    /// Mean boundary coupling below this fraction of the level's other boundaries'
    /// ([`relative_boundary`](super::saliency::relative_boundary)); `None`: no condition.
    pub max_relative: Option<f64>,
}

impl SalientSeeds {
    /// Aggregate `k`'s saliency when it passes (the area window against `total_area`, the rule,
    /// the relative boundary), `None` otherwise; detection reports the same aggregates. Level 0
    /// has no internal weights, and nothing is salient there.
    /// `sums`: the level's [`boundary_sums`](super::saliency::boundary_sums), present when
    /// `max_relative` is.
    pub fn passes(
        &self,
        level: &Level,
        k: usize,
        total_area: f64,
        sums: Option<(f64, f64)>,
    ) -> Option<super::saliency::Saliency> {
        if level.internal.is_empty() {
            return None;
        }
        let a = level.area_at(k) / total_area;
        if a < self.min_area || a > self.max_area {
            return None;
        }
        let s = super::saliency::saliency(level, k);
        (self.rule.passes(&s)
            && super::saliency::relative_passes(level, k, self.max_relative, sums))
        .then_some(s)
    }
}

/// The default m_P, the most seeds a node interpolates from (`--interp-max`): ALGORITHM.md
/// §2.3/§9's 6 [R]. hypre advises "4 or 5 elements per row"; measured 2026-12-17 with
/// orientation and fC the defaults (mean ARI / mean worst / parts found, m_P 6 → 4 → 3): the
/// issue-4 grid 0.853 / 0.737 / 111 → 0.848 / 0.759 / 112 → 0.855 / 0.763 / 113; its seed-2
/// scenes 0.820 / 0.710 / 119 → 0.850 / 0.746 / 113 → 0.862 / 0.709 / 108; the held-out layouts
/// 3–5 (100k) 0.902 / 0.646 / 18 → 0.904 / 0.893 / 18 → 0.910 / 0.789 / 17; the blocks sweep
/// (`--planar`, faces as the truth) 0.930 / 0.884 / 504 → 0.895 / 0.881 / 474 → 0.891 / 0.879 /
/// 463. At 1M points level 1's mean degree goes 45 → 38 → 34, peak memory 621 → 569 → 520 MB,
/// `segment` 3% / 5% faster. But with 4 or 3 the snowman's large sphere is no longer a
/// feature (its `label` is still right, ARI 0.974): level 8 holds it in three pieces beside
/// the small sphere and the last step merges all four, where with 6 it forms at level 9; with 4
/// below level 1, 2 or 3 and 6 above, the same, and below 1 or 2 the sphere on the cube falls
/// to 0.54 / 0.25; with 4 and salient seeds (`--seeds salient`) the snowman's sphere is found
/// again (grid 0.849 / 0.764 / 112) but the sphere on the cube falls to 0.29. So 6 stays the
/// default and the others are an option for speed and memory.
///
/// Measured again 2026-12-20 under that day's detection (τ_Γ 0.25 with the concave-boundary
/// test), m_P 6 → 4 → 3: grid 0.928 / 0.837 / 135 → 0.912 / 0.841 / 128 → 0.919 / 0.835 / 132;
/// seed 2 0.918 / 0.805 / 137 → 0.921 / 0.797 / 131 → 0.919 / 0.828 / 132; held-out 0.893 /
/// 0.729 / 18 → 0.951 / 0.909 / 19 → 0.954 / 0.926 / 20; blocks (`--planar`) 0.937 / 0.897 /
/// 573 → 0.907 / 0.896 / 550 → 0.904 / 0.894 / 547. With 3 the mean ARI over the 153 scenes is
/// the same (0.921), the worst cases better, 6 fewer parts found, and at 1M points `segment`
/// against `features` 2.07× → 1.67× cold, 2.11× → 1.87× warm, peak 626 → 544 MB
/// (`scripts/ratio.sh`). But the snowman's large sphere is still not a feature with 3 or 4
/// (its `label` is right, 0.988), which ALGORITHM.md §10 check 1a requires. 3 at the first
/// step only and 6 above (an experiment, not an option) keeps the sphere but scores worse on the
/// grid (0.908 / 0.838 / 130) for the same speed (1M: 5.17–5.42 s against 5.09–5.41 s with 3
/// everywhere and 6.22–6.37 s with 6, a slow host), and as the library's default it moved seven
/// tests (among them the 400k table, whose top split: IoU 0.39).
pub const INTERP_MAX: usize = 6;

impl Default for CoarsenParams {
    fn default() -> Self {
        CoarsenParams {
            theta: 0.2,
            truncate_relative: 0.1,
            truncate_max: INTERP_MAX,
            keep_salient: None,
        }
    }
}

/// The seeds of `level`, as a map fine node → coarse index (`u32::MAX` for non-seeds).
///
/// Nodes are scanned by area descending, ties by the Morton code of the centroid, then index
/// (`order_key`), and a node becomes a seed when it is isolated or its coupling to the seeds
/// chosen so far is below θ times its degree (§2.2), or it passes `params.keep_salient`. Coarse
/// indices follow fine index order.
///
/// Complexity: O(N log N) for the order, O(E) for the scan (sequential, deterministic).
pub fn select_seeds(level: &Level, order_key: &[u64], params: &CoarsenParams) -> Vec<u32> {
    let theta = params.theta;
    let n = level.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.par_sort_unstable_by(|&a, &b| {
        let (a, b) = (a as usize, b as usize);
        level
            .area_at(b)
            .total_cmp(&level.area_at(a))
            .then(order_key[a].cmp(&order_key[b]))
            .then(a.cmp(&b))
    });
    let degree: Vec<f64> = (0..n).into_par_iter().map(|i| level.cut(i)).collect();
    let mut to_seeds = vec![0.0f64; n];
    let mut seed: Vec<bool> = match &params.keep_salient {
        Some(keep) if !level.internal.is_empty() => {
            let total = level.total_area();
            let sums = keep
                .max_relative
                .map(|_| super::saliency::boundary_sums(level));
            (0..n)
                .into_par_iter()
                .map(|k| keep.passes(level, k, total, sums).is_some())
                .collect()
        }
        _ => vec![false; n],
    };
    for &i in &order {
        let i = i as usize;
        if seed[i] || degree[i] == 0.0 || to_seeds[i] < theta * degree[i] {
            seed[i] = true;
            let (cols, vals) = level.coupling.row(i);
            for (&j, &v) in cols.iter().zip(vals) {
                to_seeds[j as usize] += f64::from(v);
            }
        }
    }
    let mut next = 0u32;
    seed.iter()
        .map(|&s| {
            if s {
                next += 1;
                next - 1
            } else {
                u32::MAX
            }
        })
        .collect()
}

/// The interpolation matrix P (N_s × N_{s+1}) of §2.3: a seed interpolates from itself; a
/// non-seed from its adjacent seeds in proportion to its couplings to them, truncated (drop below
/// τ_P of the row's largest, keep at most m_P) and renormalised so every row sums to 1.
pub fn interpolation(level: &Level, coarse_of: &[u32], params: &CoarsenParams) -> SparseRows {
    let n = level.len();
    let chunk = (n / (8 * rayon::current_num_threads().max(1))).max(1024);
    let nchunks = n.div_ceil(chunk);
    let wc = &level.coupling;
    let m = params.truncate_max.max(1);
    // Each chunk writes its rows into its own region of the output, as long as the most its
    // rows can hold (a seed 1 entry, a non-seed min(m_P, degree)); the regions are then moved
    // down to close the gaps. Per-chunk vectors copied into the output afterwards were a second
    // copy of P: 58 MB of fresh memory at level 1 of 1M points.
    let mut starts: Vec<usize> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            (c * chunk..((c + 1) * chunk).min(n))
                .map(|i| {
                    if coarse_of[i] != u32::MAX {
                        1
                    } else {
                        (wc.offsets[i + 1] - wc.offsets[i]).min(m)
                    }
                })
                .sum::<usize>()
        })
        .collect();
    let mut total = 0;
    for s in starts.iter_mut() {
        let len = *s;
        *s = total;
        total += len;
    }
    starts.push(total);
    // Zeroed by the allocator (fresh pages): only the entries written are touched.
    let mut cols = vec![0u32; total];
    let mut vals = vec![0f64; total];
    // offsets[i + 1] first holds row i's end relative to its chunk's region.
    let mut offsets = vec![0usize; n + 1];
    let row_cuts: Vec<usize> = (0..=nchunks).map(|c| (c * chunk).min(n)).collect();
    let lens: Vec<usize> = crate::graph::split_at_cuts(&mut cols, &starts)
        .into_par_iter()
        .zip(crate::graph::split_at_cuts(&mut vals, &starts))
        .zip(crate::graph::split_at_cuts(&mut offsets[1..], &row_cuts))
        .enumerate()
        .map(|(c, ((cols, vals), ends))| {
            let mut len = 0;
            let mut entries: Vec<(u32, f64)> = Vec::new();
            for (r, end) in ends.iter_mut().enumerate() {
                let i = c * chunk + r;
                if coarse_of[i] != u32::MAX {
                    cols[len] = coarse_of[i];
                    vals[len] = 1.0;
                    len += 1;
                    *end = len;
                    continue;
                }
                let (js, ws) = wc.row(i);
                // The seed neighbours with a positive coupling, in row order, without a branch per
                // neighbour (whether one is a seed is unpredictable): each is written to slot
                // `kept`, which advances only for the kept ones. The branchy filter was a fifth
                // of this function's samples at 1M points; level 2's interpolation went
                // 0.07–0.08 → 0.04–0.06 s.
                entries.clear();
                entries.resize(js.len(), (0, 0.0));
                let mut kept = 0;
                for (&j, &w) in js.iter().zip(ws) {
                    let c = coarse_of[j as usize];
                    let w = f64::from(w);
                    entries[kept] = (c, w);
                    kept += (c != u32::MAX && w > 0.0) as usize;
                }
                entries.truncate(kept);
                // A non-seed always has a seed neighbour (its coupling to seeds is ≥ θ·degree).
                let max = entries.iter().map(|e| e.1).fold(0.0f64, f64::max);
                let keep = params.truncate_relative * max;
                let mut kept = 0;
                for e in 0..entries.len() {
                    let x = entries[e];
                    entries[kept] = x;
                    kept += (x.1 >= keep) as usize;
                }
                entries.truncate(kept);
                if entries.len() > m {
                    // The m largest, ties by coarse index: a total order, so selecting them
                    // (O(r)) keeps the same set a full sort would.
                    entries.select_nth_unstable_by(m - 1, |a, b| {
                        b.1.total_cmp(&a.1).then(a.0.cmp(&b.0))
                    });
                    entries.truncate(m);
                }
                entries.sort_unstable_by_key(|e| e.0);
                let total: f64 = entries.iter().map(|e| e.1).sum();
                for &(c, w) in &entries {
                    cols[len] = c;
                    vals[len] = w / total;
                    len += 1;
                }
                *end = len;
            }
            len
        })
        .collect();
    // Close the gaps, chunks in order (each region moves down, never past its source).
    let mut at = 0;
    for (c, &len) in lens.iter().enumerate() {
        let src = starts[c];
        cols.copy_within(src..src + len, at);
        vals.copy_within(src..src + len, at);
        for end in &mut offsets[row_cuts[c] + 1..row_cuts[c + 1] + 1] {
            *end += at;
        }
        at += len;
    }
    cols.truncate(at);
    vals.truncate(at);
    cols.shrink_to_fit();
    vals.shrink_to_fit();
    SparseRows {
        offsets,
        cols,
        vals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A big node (0), a node strongly coupled to it (1), and a small one (2) tied to node 0 by a
    /// weak coupling only, with a large internal weight: a part once formed.
    fn part_beside_its_surroundings() -> Level {
        Level {
            coupling: SparseRows {
                offsets: vec![0, 2, 3, 4],
                cols: vec![1, 2, 0, 0],
                vals: vec![1.0, 0.01, 1.0, 0.01],
            },
            area: vec![6.0, 3.0, 1.0],
            internal: vec![50.0, 10.0, 100.0],
            count_internal: vec![50.0, 10.0, 100.0],
            count_cut: vec![2.0, 1.0, 1.0],
            m1: vec![0.0; 3],
            m2: vec![0.0; 3],
            ..Default::default()
        }
    }

    #[test]
    fn a_salient_aggregate_stays_a_seed_only_when_asked() {
        let level = part_beside_its_surroundings();
        let keys = [0u64, 1, 2];
        let paper = CoarsenParams::default();
        // The coupling test: node 2's coupling is all to seed 0, so it merges into it.
        assert_eq!(
            select_seeds(&level, &keys, &paper),
            vec![0, u32::MAX, u32::MAX]
        );
        let keep = CoarsenParams {
            keep_salient: Some(SalientSeeds {
                rule: crate::aggregate::saliency::Rule::Both {
                    gamma: 0.05,
                    contrast: 0.3,
                },
                min_area: 0.01,
                max_area: 0.3,
                max_relative: None,
            }),
            ..paper
        };
        // Node 2: Γ = 0.01 / 50, Γᶜ = 0.01, 10% of the area: it stays. Node 1 (Γ = 0.2) does not.
        assert_eq!(select_seeds(&level, &keys, &keep), vec![0, u32::MAX, 1]);
        // Outside the area window it is not kept.
        let small = CoarsenParams {
            keep_salient: Some(SalientSeeds {
                max_area: 0.05,
                ..keep.keep_salient.unwrap()
            }),
            ..paper
        };
        assert_eq!(
            select_seeds(&level, &keys, &small),
            vec![0, u32::MAX, u32::MAX]
        );
    }
}
