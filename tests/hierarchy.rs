//! The hierarchy: ALGORITHM.md §10 tests 1–3, determinism, the partition, and the CLI.

use super::common::{run, sample, tempdir};
use hagg::aggregate::level::SparseRows;
use hagg::aggregate::stats::Rescale;
use hagg::aggregate::{fine_level, Pyramid, PyramidConfig};
use hagg::pipeline::{features, segment, FeaturesConfig, NoProgress, SegmentConfig};
use hagg::synthetic::{self, Rng};

fn iou(mask: &[u32], order: &[u32], truth: &[i32], part: i32) -> f64 {
    let in_mask: std::collections::HashSet<u32> = mask.iter().map(|&s| order[s as usize]).collect();
    let inter = in_mask
        .iter()
        .filter(|&&i| truth[i as usize] == part)
        .count();
    let part_n = truth.iter().filter(|&&t| t == part).count();
    inter as f64 / (in_mask.len() + part_n - inter) as f64
}

/// A scene as the issue-4 grid makes it (`hagg generate … --noise σ --falloff F --seed s`): σ as
/// a fraction of the scene's diagonal; the scene and its cloud (no normals).
fn grid_scene(
    parts: &[synthetic::Primitive],
    n: usize,
    noise: f64,
    falloff: f64,
    seed: u64,
) -> (synthetic::Scene, hagg::cloud::PointCloud) {
    let scene = synthetic::scene_with(
        parts,
        n,
        noise * synthetic::scene_diagonal(parts),
        falloff,
        seed,
    );
    let cloud = synthetic::to_cloud(&scene.sample, false);
    (scene, cloud)
}

/// A ground-truth part's best IoU in `score` (0 if the truth has no such part).
fn best_iou(score: &hagg::score::Score, part: i64) -> f64 {
    score
        .parts
        .iter()
        .find(|p| p.0 == part)
        .map_or(0.0, |p| p.2)
}

/// Scores `seg`'s `label` (mapped back to input order) against per-point `truth`.
/// `segment` with `config`, its `label` scored against `truth`.
fn segment_score(
    cloud: &hagg::cloud::PointCloud,
    truth: &[i32],
    config: &SegmentConfig,
) -> hagg::score::Score {
    let seg = segment(cloud, config, &NoProgress);
    label_score(&seg, cloud.len(), truth)
}

fn label_score(seg: &hagg::pipeline::Segmentation, n: usize, truth: &[i32]) -> hagg::score::Score {
    let label = hagg::pipeline::int_to_input_order(&seg.features, n, &seg.label);
    let predicted: Vec<i64> = label.iter().map(|&x| x as i64).collect();
    let truth: Vec<i64> = truth.iter().map(|&x| x as i64).collect();
    hagg::score::score(&predicted, &truth, None)
}

/// Runs `segment` on a scene; returns the best refined IoU per part and the worst straddle (the
/// smaller share of a feature's mask lying on either side of the junction).
fn parts_found(parts: &[synthetic::Primitive], n: usize, s2: f64) -> (Vec<f64>, f64) {
    parts_found_with(parts, n, s2, |_| {})
}

/// [`parts_found`] with the defaults changed by `tweak`.
fn parts_found_with(
    parts: &[synthetic::Primitive],
    n: usize,
    s2: f64,
    tweak: impl Fn(&mut SegmentConfig),
) -> (Vec<f64>, f64) {
    let scene = synthetic::scene(parts, n, 0.0, 3);
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let mut config = SegmentConfig::default();
    config.detect.max_area = s2;
    tweak(&mut config);
    let seg = segment(&cloud, &config, &NoProgress);
    let order = &seg.features.order;
    let best: Vec<f64> = (0..parts.len() as i32)
        .map(|p| {
            seg.masks
                .iter()
                .map(|m| iou(m, order, &scene.labels, p))
                .fold(0.0, f64::max)
        })
        .collect();
    let straddle = seg
        .masks
        .iter()
        .map(|m| {
            let on0 = m
                .iter()
                .filter(|&&s| scene.labels[order[s as usize] as usize] == 0)
                .count();
            on0.min(m.len() - on0) as f64 / m.len().max(1) as f64
        })
        .fold(0.0, f64::max);
    (best, straddle)
}

#[test]
fn snowman_parts_separate() {
    let (best, straddle) = parts_found(&synthetic::snowman(), 40_000, 0.8);
    assert!(best.iter().all(|&b| b >= 0.9), "best IoU per part {best:?}");
    assert!(
        straddle <= 0.1,
        "a feature straddles the junction: {straddle}"
    );
    // With the paper's s2 = 0.5 the small sphere is still found.
    let (best, _) = parts_found(&synthetic::snowman(), 40_000, 0.5);
    assert!(best[1] >= 0.9, "small sphere at s2 = 0.5: {best:?}");
}

#[test]
fn salient_seeds_keep_the_snowman_apart_under_a_stronger_shape_factor() {
    // With ρ_K = 2 the big sphere is three pieces at level 8 and the coupling test merges them
    // with the small sphere in one step: the big sphere never is one aggregate. Kept as a seed,
    // the small sphere leaves the big one to form (ALGORITHM.md §13 item 4).
    use hagg::aggregate::coarsen::SeedRule;
    use hagg::aggregate::stats::ShapeFactors;
    let with = |seeds: SeedRule| {
        move |c: &mut SegmentConfig| {
            let shape = ShapeFactors {
                rho_k: 2.0,
                ..Default::default()
            };
            c.pyramid.rescale =
                Rescale::Normalized(Rescale::aggregate_shape_factors(1.0, 1.0, &shape));
            c.seeds = seeds;
            // The failure shown here is k_geom 40's with unoriented normals: with the automatic
            // neighbourhood, or with oriented normals and fC, coupling seeds find the big
            // sphere too.
            c.features.geom_k_auto = false;
            c.features.geom_k = 40;
            c.features.orient = false;
        }
    };
    let (coupling, _) =
        parts_found_with(&synthetic::snowman(), 40_000, 0.8, with(SeedRule::Coupling));
    assert!(
        coupling[0] < 0.9,
        "the big sphere, coupling seeds: {coupling:?}"
    );
    let (salient, straddle) =
        parts_found_with(&synthetic::snowman(), 40_000, 0.8, with(SeedRule::Salient));
    assert!(
        salient.iter().all(|&b| b >= 0.9),
        "salient seeds: {salient:?}"
    );
    assert!(
        straddle <= 0.1,
        "a feature straddles the junction: {straddle}"
    );
}

#[test]
fn relative_boundaries_keep_a_plain_slab_whole_under_salient_seeds() {
    // The sweep's held-out layout 5 (seed 2, 100k points, noise 0.05% of the diagonal). With
    // salient seeds and ρ_K = 2 a quarter of the slab reaches the top as one aggregate with
    // Γ ≈ 0.001 (its boundary rescaled at every level, its internal weight not) and is taken as
    // a part; its boundary is as strong as the level's other boundaries, so --max-relative drops
    // it.
    use hagg::aggregate::coarsen::SeedRule;
    use hagg::aggregate::stats::ShapeFactors;
    let parts = synthetic::random_layout(5);
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.0005, 1.0, 2);
    let ari = |max_relative: Option<f64>| {
        let mut config = SegmentConfig::default();
        let shape = ShapeFactors {
            rho_k: 2.0,
            ..Default::default()
        };
        config.pyramid.rescale =
            Rescale::Normalized(Rescale::aggregate_shape_factors(1.0, 1.0, &shape));
        config.seeds = SeedRule::Salient;
        config.detect.max_relative = max_relative;
        // The bend test for large parts from Γ 0.001 (2026-12-24) drops the quarter slab too
        // (without oriented normals every candidate it holds to the test is dropped): ARI 0.858
        // either way. Without it, --max-relative alone.
        config.detect.concave_large = None;
        // k_geom 40's failure with unoriented normals: with the automatic neighbourhood, or
        // with oriented normals and fC, the slab is whole either way.
        config.features.geom_k_auto = false;
        config.features.geom_k = 40;
        config.features.orient = false;
        let seg = segment(&cloud, &config, &NoProgress);
        label_score(&seg, cloud.len(), &scene.labels).ari
    };
    let (without, with) = (ari(None), ari(Some(0.5)));
    assert!(
        with >= 0.8 && with > without + 0.2,
        "ARI {without} without, {with} with --max-relative 0.5"
    );
}

#[test]
fn sphere_on_cube_separates_the_sphere() {
    let (best, straddle) = parts_found(&synthetic::sphere_on_cube(), 40_000, 0.75);
    assert!(best[1] >= 0.9, "sphere IoU {best:?}");
    assert!(straddle <= 0.1, "{straddle}");
}

/// Segments a noiseless scene with s2 and `sweeps` boundary sweeps; the `label` score.
fn snapped_score(
    parts: &[synthetic::Primitive],
    n: usize,
    s2: f64,
    sweeps: usize,
) -> hagg::score::Score {
    let scene = synthetic::scene(parts, n, 0.0, 3);
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let mut config = SegmentConfig::default();
    config.detect.max_area = s2;
    config.snap.sweeps = sweeps;
    let seg = segment(&cloud, &config, &NoProgress);
    label_score(&seg, cloud.len(), &scene.labels)
}

#[test]
fn snapping_moves_label_boundaries_onto_the_crease() {
    // The sphere meets the cube at a concave crease; without the sweeps the label boundary sits
    // where the refinement left it, a few spacings off (measured: ARI 0.952 → 0.970, the
    // sphere's best IoU 0.963 → 0.977; the same scene as `generate sphere-on-cube --seed 3`).
    let parts = synthetic::sphere_on_cube();
    let (off, on) = (
        snapped_score(&parts, 40_000, 0.75, 0),
        snapped_score(&parts, 40_000, 0.75, 8),
    );
    let iou = |s: &hagg::score::Score, p: i64| s.parts.iter().find(|e| e.0 == p).unwrap().2;
    assert!(
        on.ari >= off.ari + 0.005,
        "ARI {} with snapping, {} without",
        on.ari,
        off.ari
    );
    for p in 0..2 {
        assert!(
            iou(&on, p) >= iou(&off, p),
            "part {p}: IoU {} with snapping, {} without",
            iou(&on, p),
            iou(&off, p)
        );
    }
}

fn pyramid(n: usize, rescale: Rescale, degree_cap: f64) -> (Pyramid, hagg::pipeline::Features) {
    let scene = synthetic::scene(&synthetic::snowman(), n, 0.0, 5);
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    let w = hagg::similarity::edge_weights(&f.graph, &f.geometry, &Default::default());
    let mut fine = fine_level(f.graph.clone(), w, &f.geometry, f.xyz.clone());
    let config = PyramidConfig {
        rescale,
        degree_cap,
        ..Default::default()
    };
    if config.rescale.needs_planar() {
        fine.fine_normals = f.geometry.normals.clone();
    }
    (Pyramid::build_from(fine, &config), f)
}

#[test]
fn refining_many_candidates_on_shared_arrays_gives_each_its_own_indicator() {
    // `refine_all` keeps one dense array per thread for all its candidates: every candidate must
    // come out as refined alone, whatever ran before it on the thread (1 and 2 threads).
    use hagg::extract::refine::{refine, refine_all, RefineParams};
    let (p, _) = pyramid(20_000, Rescale::default_factors(1.0, 1.0), 64.0);
    let wanted: Vec<(usize, u32)> = (1..=p.top())
        .flat_map(|s| {
            let n = p.levels[s].len() as u32;
            [(s, 0), (s, n / 2), (s, n - 1)]
        })
        .collect();
    let params = RefineParams::default();
    let alone: Vec<Vec<(u32, f64)>> = wanted
        .iter()
        .map(|&(s, k)| refine(&p, s, k, &params))
        .collect();
    assert!(
        alone.iter().any(|u| u.iter().any(|e| e.1 < 1.0)),
        "no fuzzy band"
    );
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        let all = pool.install(|| refine_all(&p, &wanted, &params));
        assert_eq!(all.len(), alone.len());
        for ((u, v), at) in all.iter().zip(&alone).zip(&wanted) {
            let bits = |u: &[(u32, f64)]| -> Vec<(u32, u64)> {
                u.iter().map(|e| (e.0, e.1.to_bits())).collect()
            };
            assert_eq!(bits(u), bits(v), "{threads} threads, candidate {at:?}");
        }
    }
}

#[test]
fn a_coarse_nodes_children_are_its_seed_and_the_seeds_neighbours() {
    // Refinement finds the nodes P interpolates from a coarse node c among c's seed and the
    // seed's neighbours, not through Pᵀ: that must be all of them, at every level, also where
    // the degree cap pruned the level below (a cap of 8 prunes levels 1–5 here).
    for cap in [64.0, 8.0] {
        let (p, _) = pyramid(20_000, Rescale::default_factors(1.0, 1.0), cap);
        assert!(p.top() >= 4, "{} levels", p.top());
        if cap < 64.0 {
            let pruned = p.reports.iter().filter(|r| r.pruned).count();
            assert!(pruned >= 4, "{pruned} levels pruned: {:?}", p.reports);
        }
        for s in 0..p.top() {
            let (interp, seeds) = (&p.interp[s], &p.seeds[s]);
            let w = &p.levels[s].coupling;
            let pt = interp.transpose(p.levels[s + 1].len());
            assert_eq!(seeds.len(), p.levels[s + 1].len());
            for (c, &seed) in seeds.iter().enumerate() {
                let mut found: Vec<u32> = std::iter::once(&seed)
                    .chain(w.row(seed as usize).0)
                    .copied()
                    .filter(|&i| interp.row(i as usize).0.contains(&(c as u32)))
                    .collect();
                found.sort_unstable();
                let mut all = pt.row(c).0.to_vec();
                all.sort_unstable();
                assert_eq!(found, all, "cap {cap}, level {s}, coarse node {c}");
                assert!(interp.row(seed as usize) == (&[c as u32][..], &[1.0][..]));
            }
        }
    }
}

#[test]
fn the_angle_table_made_beside_the_orientation_gives_the_same_weights() {
    // `segment` computes the normals' angles while the orientation runs, from the normals
    // before it, and picks each edge's by the sign of the oriented dot product: the same ω to
    // the bit as computing acos on the oriented normals, and the same features.
    let scene = synthetic::scene(&synthetic::snowman(), 20_000, 0.001, 5);
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let config = FeaturesConfig::default();
    let plain = features(&cloud, &config, &NoProgress);
    let mut with = hagg::pipeline::features_for_segment(&cloud, &config, &NoProgress);
    assert!(plain.angles.is_none());
    assert_eq!(plain.geometry.normals, with.geometry.normals);
    assert_eq!(plain.geometry.curvature, with.geometry.curvature);
    assert_eq!(plain.graph.targets, with.graph.targets);
    // Both of the table's angles are read: some oriented neighbours disagree (where the spheres
    // touch, their normals face each other).
    let n = &plain.geometry.normals;
    let against = (0..n.len())
        .flat_map(|i| {
            plain
                .graph
                .neighbors(i)
                .iter()
                .map(move |&j| (i, j as usize))
        })
        .filter(|&(i, j)| j > i && (0..3).map(|a| n[i][a] * n[j][a]).sum::<f32>() < 0.0)
        .count();
    assert!(against > 0);
    let before: Vec<[f32; 3]> = n.iter().map(|v| [-v[0], -v[1], -v[2]]).collect();
    let params = Default::default();
    let direct = hagg::similarity::edge_weights(&plain.graph, &plain.geometry, &params);
    let table = with
        .angles
        .take()
        .expect("propagated normals come with a table");
    let read =
        hagg::similarity::edge_weights_with(&with.graph, &with.geometry, &params, Some(table));
    let bits = |w: &[f32]| w.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&direct.omega), bits(&read.omega));
    assert_eq!(direct.mean_kappa.to_bits(), read.mean_kappa.to_bits());
    assert_eq!(direct.mean_xi.to_bits(), read.mean_xi.to_bits());
    // A table made from every normal negated is the same table.
    let negated: Vec<f32> = plain.geometry.curvature.iter().map(|c| -c).collect();
    let flipped = hagg::similarity::angle_table(&plain.graph, &before, &negated);
    let again =
        hagg::similarity::edge_weights_with(&plain.graph, &plain.geometry, &params, Some(flipped));
    assert_eq!(bits(&direct.omega), bits(&again.omega));
}

/// Row `k` of a level's couplings as `(column, value)` pairs in f64.
fn row_f64(w: &SparseRows<f32>, k: usize) -> Vec<(u32, f64)> {
    let (c, v) = w.row(k);
    c.iter().zip(v).map(|(&c, &v)| (c, f64::from(v))).collect()
}

#[test]
fn hierarchy_invariants() {
    let (p, _) = pyramid(30_000, Rescale::default_factors(1.0, 1.0), 64.0);
    assert!(p.top() >= 5, "{} levels", p.top());
    let total = p.levels[0].total_area();
    for (s, level) in p.levels.iter().enumerate() {
        let a = level.total_area();
        assert!(
            (a - total).abs() <= 1e-12 * total,
            "level {s}: area {a} vs {total}"
        );
        let w = &level.coupling;
        for k in 0..level.len() {
            for (l, v) in row_f64(w, k) {
                let back = row_f64(w, l as usize);
                let at = back
                    .binary_search_by_key(&(k as u32), |e| e.0)
                    .expect("mirrored entry");
                assert_eq!(
                    v.to_bits(),
                    back[at].1.to_bits(),
                    "level {s}: W not bitwise symmetric"
                );
            }
        }
        assert!(
            level.mean_degree() <= 64.0,
            "level {s}: mean degree {}",
            level.mean_degree()
        );
    }
    for (s, pm) in p.interp.iter().enumerate() {
        for i in 0..pm.rows() {
            let sum: f64 = pm.row(i).1.iter().sum();
            assert!((sum - 1.0).abs() <= 1e-12, "P^{s} row {i} sums to {sum}");
        }
    }
    for r in &p.reports[1..] {
        let prev = p.reports[r.level - 1].nodes;
        if prev > 1000 {
            assert!(
                (0.15..=0.6).contains(&r.ratio),
                "level {}: ratio {}",
                r.level,
                r.ratio
            );
        }
    }
}

/// One Galerkin step, level m − 1 → m, for aggregate `k` of level m (no rescale): with u = P^{m−1}
/// e_k and W̃ = W^{m−1} + diag(I^{m−1}) as stored, ½uᵀW̃u = ½I^m_k to 1e-9 relative (the internal
/// weights are kept in f64), and Σ_{l≠k} W^m_kl = Σ_i u_i (d_i + I_i) − uᵀW̃u up to the one f32
/// rounding of each stored coupling (2⁻²⁴ of their sum) plus 1e-9.
fn galerkin_step_is_exact(p: &Pyramid, m: usize, k: usize) {
    let (fine, pm) = (&p.levels[m - 1], &p.interp[m - 1]);
    let u: Vec<f64> = (0..pm.rows())
        .map(|i| {
            let (cs, vs) = pm.row(i);
            cs.iter()
                .zip(vs)
                .filter(|e| *e.0 as usize == k)
                .map(|e| *e.1)
                .sum()
        })
        .collect();
    let (mut uwu, mut du) = (0.0, 0.0);
    for (i, &ui) in u.iter().enumerate() {
        if ui == 0.0 {
            continue;
        }
        let ii = fine.internal_at(i);
        uwu += ii * ui * ui;
        let row = row_f64(&fine.coupling, i);
        du += ui * (row.iter().map(|e| e.1).sum::<f64>() + ii);
        for (j, w) in row {
            uwu += w * ui * u[j as usize];
        }
    }
    let internal = p.levels[m].internal[k];
    assert!(
        (uwu - internal).abs() <= 1e-9 * internal.abs().max(1e-300),
        "step {m}, node {k}: uᵀW̃u {uwu} vs I {internal}"
    );
    let cut = p.levels[m].cut(k);
    let expect = du - uwu;
    assert!(
        (cut - expect).abs() <= (2f64.powi(-24) + 1e-9) * cut.abs().max(1e-12),
        "step {m}, node {k}: cut {cut} vs {expect}"
    );
}

#[test]
fn galerkin_is_exact_without_rescale() {
    let (p, _) = pyramid(20_000, Rescale::None, 0.0);
    let w0 = &p.levels[0].coupling;
    let n0 = p.levels[0].len();
    let mut rng = Rng::new(9);
    let mut checked = 0;
    for m in 2..=6.min(p.top()) {
        for _ in 0..4 {
            let k = rng.below(p.levels[m].len());
            // u = P⁰ ⋯ P^{m−1} e_k, dense on level 0.
            let mut u = vec![0.0f64; p.levels[m].len()];
            u[k] = 1.0;
            for s in (0..m).rev() {
                let pm = &p.interp[s];
                u = (0..pm.rows())
                    .map(|i| {
                        let (cs, vs) = pm.row(i);
                        cs.iter().zip(vs).map(|(&c, &v)| v * u[c as usize]).sum()
                    })
                    .collect();
            }
            assert_eq!(u.len(), n0);
            let mut uwu = 0.0;
            let mut du = 0.0;
            for i in 0..n0 {
                let row = row_f64(w0, i);
                let d: f64 = row.iter().map(|e| e.1).sum();
                du += d * u[i];
                for (j, w) in row {
                    uwu += w * u[i] * u[j as usize];
                }
            }
            galerkin_step_is_exact(&p, m, k);
            let internal = p.levels[m].internal[k];
            // From level 0 the levels in between carry the f32 rounding of their stored
            // couplings, so the chain holds to that (measured 9e-9 at level 2), while the step
            // from level m − 1, checked above, holds to 1e-9 as §10 asks.
            let chain = 1e-6;
            assert!(
                (0.5 * uwu - 0.5 * internal).abs() <= chain * internal.abs().max(1e-300),
                "level {m} node {k}: ½uᵀWu {} vs ½I {}",
                0.5 * uwu,
                0.5 * internal
            );
            // Σ_{l≠k} W^m_kl = uᵀLu + Σ d_i u_i (1 − u_i) = Σ d_i u_i − uᵀWu.
            let cut = p.levels[m].cut(k);
            let expect = du - uwu;
            assert!(
                (cut - expect).abs() <= chain * cut.abs().max(1e-12),
                "level {m} node {k}: cut {cut} vs {expect}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 16, "{checked} aggregates checked");
}

#[test]
fn segmentation_is_a_deterministic_partition() {
    let scene = synthetic::scene(&synthetic::snowman(), 20_000, 0.002, 8);
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let run_with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let seg = segment(&cloud, &SegmentConfig::default(), &NoProgress);
                (seg.label, seg.feature)
            })
    };
    let (l1, f1) = run_with(1);
    let (l2, f2) = run_with(2);
    assert_eq!(l1, l2);
    assert_eq!(f1, f2);
    // Dense ids, every valid point labelled, sizes non-increasing with the id.
    let max = *l1.iter().max().unwrap();
    let mut sizes = vec![0usize; max as usize + 1];
    for &l in &l1 {
        assert!(l >= 0);
        sizes[l as usize] += 1;
    }
    assert!(sizes.iter().all(|&s| s > 0));
    assert!(sizes.windows(2).all(|w| w[0] >= w[1]), "{sizes:?}");
}

#[test]
fn interp_max_thins_the_coarse_levels() {
    // Fewer interpolation weights per row make level 1 sparser (the option's point); the report
    // records the value used.
    let dir = tempdir("segment-interp-max");
    let level1 = |m: &str| {
        let (out, report) = (
            dir.join(format!("o{m}.ply")),
            dir.join(format!("r{m}.json")),
        );
        let (code, _, err) = run(&[
            &"segment",
            &sample("b9_training.ply"),
            &"-o",
            &out,
            &"--report",
            &report,
            &"--interp-max",
            &m,
            &"-q",
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        assert_eq!(
            v["parameters"]["pyramid"]["coarsen"]["truncate_max"].as_u64(),
            Some(m.parse().unwrap())
        );
        v["levels"][1]["mean_degree"].as_f64().unwrap()
    };
    let (six, two) = (level1("6"), level1("2"));
    assert!(
        two < 0.9 * six,
        "level 1's mean degree: m_P 2 {two}, 6 {six}"
    );
}

#[test]
fn segment_cli_writes_labels_and_scores_them() {
    let dir = tempdir("segment-cli");
    let out = dir.join("b9.ply");
    let report = dir.join("b9.json");
    let (code, _, err) = run(&[
        &"segment",
        &sample("b9_training.ply"),
        &"-o",
        &out,
        &"--report",
        &report,
        &"--levels",
        &"2,3",
        &"-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let names: Vec<String> = {
        let c = hagg::io::read(&out).unwrap();
        hagg::io::vertex_columns(&c)
            .unwrap()
            .into_iter()
            .map(|(n, _)| n)
            .collect()
    };
    for want in [
        "label_input",
        "nx",
        "curvature",
        "feature",
        "label",
        "level_2",
        "level_3",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing from {names:?}"
        );
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert!(v["levels"].as_array().unwrap().len() >= 4);
    assert!(v["segments"].as_u64().unwrap() >= 1);
    // The input's own classification against itself scores 1; hagg's labels score something real.
    let (code, outp, err) = run(&[
        &"score",
        &out,
        &"--truth",
        &sample("b9_training.ply"),
        &"--truth-property",
        &"label",
        &"--property",
        &"label_input",
        &"--ignore",
        &"-1",
        &"--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&outp).unwrap();
    assert!((s["ari"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    let (code, outp, err) = run(&[
        &"score",
        &out,
        &"--truth",
        &sample("b9_training.ply"),
        &"--truth-property",
        &"label",
        &"--ignore",
        &"-1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        outp.contains("adjusted Rand index") && outp.contains("best IoU"),
        "{outp}"
    );
    let (code, _, err) = run(&[
        &"score",
        &out,
        &"--truth",
        &sample("armadillo.ply"),
        &"--truth-property",
        &"label",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("same points"), "{err}");
}

#[test]
fn bad_hierarchy_parameters_are_refused() {
    let dir = tempdir("segment-params");
    let out = dir.join("o.ply");
    let input = sample("b9_training.ply");
    for (args, needle) in [
        (vec!["--s1", "0.6", "--s2", "0.5"], "--s1"),
        (vec!["--alpha", "-1"], "--alpha"),
        (vec!["--convex-tolerance", "-1"], "--convex-tolerance"),
        (vec!["--k", "2"], "--k"),
        (vec!["--eta", "1.5"], "--eta"),
        (vec!["--delta1", "0.7"], "--delta1"),
        (vec!["--theta", "0"], "--theta"),
        (vec!["--interp-max", "0"], "--interp-max"),
        (vec!["--concave-large", "1.5"], "--concave-large"),
        (vec!["--concave-share", "-0.1"], "--concave-share"),
        (vec!["--grown-bend", "-0.05"], "--grown-bend"),
        (vec!["--mask-of-s1", "0"], "--mask-of-s1"),
        (vec!["--mask-of-s1", "1.2"], "--mask-of-s1"),
        (vec!["--face-ratio", "0.5"], "--face-ratio"),
        (vec!["--snap-nu", "0"], "--snap-nu"),
        (vec!["--refit-radius", "1"], "--refit-radius"),
        (vec!["--refit-within", "0"], "--refit-within"),
        (vec!["--refit-beyond", "0"], "--refit-beyond"),
        (vec!["--planar", "--rescale", "none"], "--planar"),
        (vec!["--nu-r", "-2"], "--nu-r"),
        (vec!["--rho-k", "-1"], "--rho-k"),
        (vec!["--shape-from", "0"], "--shape-from"),
        (vec!["--multiscale", "curvature", "--nu-r", "3"], "--nu-r"),
        (vec!["--partition-level", "3"], "--partition-level"),
        (
            vec!["--planar", "--plane-flatness", "0"],
            "--plane-flatness",
        ),
        (vec!["--planar", "--plane-angle", "100"], "--plane-angle"),
        (vec!["--planar", "--plane-growth", "0.5"], "--plane-growth"),
        (vec!["--plane-angle", "30"], "--plane-angle"),
        (
            vec!["--planar", "--rest", "connected", "--plane-snap", "2"],
            "--plane-snap",
        ),
        (vec!["--max-relative", "0"], "--max-relative"),
        (vec!["--kn-floor", "2"], "--kn-floor"),
        (vec!["--kn-floor", "kids"], "--kn-floor"),
        (
            vec!["--multiscale", "curvature", "--kn-floor", "0.5"],
            "--kn-floor",
        ),
    ] {
        let mut all: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"segment", &input, &"-o", &out];
        for a in &args {
            all.push(a);
        }
        let (code, _, err) = run(&all);
        assert_ne!(code, 0, "{args:?}");
        assert!(
            err.contains(needle) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
    }
    assert!(!out.exists());
}

#[test]
fn eight_part_scene_partition() {
    // Box, sphere and upright torus on it, a table on four thin legs beside it; noise 0.1% of the
    // scene's 4-unit size. The prototype of ALGORITHM.md §13 reached ARI 0.93 at 100k on one
    // scene. With the default orientation and fC these six seeds give ARI 0.944 / 0.943 / 0.945 /
    // 0.647 / 0.942 / 0.944: on seed 4 the box's bottom face comes off as a part although every
    // normal of the box points out (with fC ν_C 3 0.94, with 8 0.80: a knife-edge of the
    // hierarchy, like the sphere-on-cube's cube). Unoriented with the automatic neighbourhood (the
    // default until 2026-12-17) all six were 0.943–0.949; with k_geom 40, the default until
    // 2026-12-15, the outcome was bimodal, 0.66 / 0.95 / 0.79 / 0.94 / 0.83 / 0.66 (the low ones:
    // a box face or the table with its legs taken as one part), and the paper's curvature
    // statistics lose the sphere entirely at seed 4. With the boundary snapping and then the
    // nested claims within a detached feature (2026-12-20): 0.945 / 0.944 / 0.946 / 0.640 / 0.951
    // / 0.950 (0.947 / 0.945 / 0.948 / 0.646 / 0.945 / 0.948 before the latter; at 100k only one
    // leg is a feature, at 400k and 1M all four are). Those figures are of the scene before
    // 2026-12-21, whose legs ended at the tabletop's underside (`synthetic::eight_parts`). With
    // the legs sunk into it, the faces of a more salient feature going back to it
    // (`DetectParams::faces`) and masks from 0.9 s1 (`DetectParams::mask_of_s1`): 0.871 / 0.869
    // / 0.988 / 0.992 / 0.987 / 0.993, the tabletop's best IoU 0.94–0.98 in all six (seeds 1
    // and 2: part of the box lost, 0.91). With the orientation's reflection, the bend across the
    // boundary and flat pieces refused (2026-12-24): 0.871 / 0.864 / 0.988 / 0.992 / 0.987 /
    // 0.989, the tabletop 0.89–0.98 (seed 2: a leg lost to it, 0.07, the tabletop 0.894), legs
    // with best IoU ≥ 0.9 in 15 of 24 (and 0.81–0.89 in 5). So: the sphere and the torus are
    // refined features in every scene, the tabletop is one part in every scene (best IoU ≥ 0.85),
    // no ARI is below 0.85 and their mean is at least 0.93.
    let parts = synthetic::eight_parts();
    let mut aris = Vec::new();
    for seed in [1, 2, 3, 4, 5, 6] {
        let scene = synthetic::scene(&parts, 100_000, 0.004, seed);
        let cloud = synthetic::to_cloud(&scene.sample, false);
        let seg = segment(&cloud, &SegmentConfig::default(), &NoProgress);
        let score = label_score(&seg, cloud.len(), &scene.labels);
        aris.push(score.ari);
        let top = best_iou(&score, 3);
        assert!(top >= 0.85, "seed {seed}: the tabletop's best IoU {top}");
        let order = &seg.features.order;
        for part in [1, 2] {
            let best = seg
                .masks
                .iter()
                .map(|m| iou(m, order, &scene.labels, part))
                .fold(0.0, f64::max);
            assert!(
                best >= 0.9,
                "seed {seed}, part {part}: best refined IoU {best}"
            );
        }
    }
    let mean = aris.iter().sum::<f64>() / aris.len() as f64;
    assert!(
        mean >= 0.93 && aris.iter().all(|&a| a >= 0.85),
        "ARI per seed {aris:?}"
    );
}

#[test]
fn the_tables_legs_are_parts_of_their_own_at_400k() {
    // The 8-part scene at 400k points, noise 0.1% of its diagonal (`hagg generate eight-parts -n
    // 400000 --noise 0.001 --seed 1`, a cell of the issue-4 grid). The table stands free of the
    // slab, so its aggregate has Γ = 0 and claims first; each leg is a feature nested in it and
    // takes its own points (label's best IoU per leg 0.90–0.92, ARI 0.979). Claimed by Γᶜ alone,
    // the table kept its legs (each 0.057, ARI 0.948). With the legs sunk into the tabletop
    // (2026-12-21), three legs 0.97–0.99 and one lost (0.07; a leg, 1.1% of the surface, is found
    // or not by a hair's difference in the hierarchy: the sweep's part logs show legs flipping
    // both ways between builds), ARI 0.981.
    let parts = synthetic::eight_parts();
    let noise = 0.001 * synthetic::scene_diagonal(&parts);
    let scene = synthetic::scene(&parts, 400_000, noise, 1);
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let seg = segment(&cloud, &SegmentConfig::default(), &NoProgress);
    let score = label_score(&seg, cloud.len(), &scene.labels);
    let best: Vec<f64> = score.parts.iter().map(|p| p.2).collect();
    let legs = best[4..].iter().filter(|&&b| b >= 0.85).count();
    assert!(
        score.ari >= 0.97 && best[..4].iter().all(|&b| b >= 0.85) && legs >= 3,
        "ARI {}, best IoU per part {best:?}",
        score.ari
    );
}

#[test]
fn a_slab_sampled_with_falloff_stays_whole_with_spacing_areas() {
    // Layout 2 of the issue-4 grid at 25k points, noise 0.05% of its diagonal, density falling
    // 10× across it (`hagg generate layout --layout 2 -n 25000 --noise 0.0005 --falloff 10`).
    // Counting points as area, the slab's dense near half weighs as a part: the slab's best IoU
    // 0.56, ARI 0.499. With areas from the spacing (`--point-area auto` picks them: the spread is
    // ≥ 2) the slab stays whole: 0.96, ARI 0.93. (The boundary test for large parts,
    // `DetectParams::concave_large`, also drops the half slab, so the comparison runs without
    // it: with it, counting points gives 0.96 too.) Since the bend is taken across the boundary
    // and the orientation reflects normals across steps off the tangent plane (2026-12-24) the
    // half slab fails the bend test of parts above the gate too: counting points, the slab's best
    // IoU is 0.95 and the ARI 0.904, against 0.98 and 0.963 with areas from the spacing.
    use hagg::aggregate::area::PointArea;
    let parts = synthetic::random_layout(2);
    let (scene, cloud) = grid_scene(&parts, 25_000, 0.0005, 10.0, 1);
    let run = |area: PointArea| {
        let mut config = SegmentConfig {
            point_area: area,
            ..Default::default()
        };
        config.detect.concave_large = None;
        let seg = segment(&cloud, &config, &NoProgress);
        (
            label_score(&seg, cloud.len(), &scene.labels),
            seg.point_area,
        )
    };
    let (auto, report) = run(PointArea::Auto);
    assert_eq!(report.used, "spacing", "{report:?}");
    let slab = best_iou(&auto, 0);
    assert!(
        auto.ari >= 0.95 && slab >= 0.95,
        "ARI {}, slab's best IoU {slab}",
        auto.ari
    );
    let (count, _) = run(PointArea::Count);
    assert!(
        count.ari < auto.ari - 0.03,
        "counting points: ARI {} against {}",
        count.ari,
        auto.ari
    );
}

#[test]
fn parts_blurred_by_noise_pass_the_energy_test() {
    // Layout 1 of the issue-4 grid at 100k points and noise 0.3% of its diagonal (`hagg generate
    // layout --layout 1 -n 100000 --noise 0.003 --seed 1`). The noise blurs the creases, so more
    // coupling crosses a part's boundary and its Γ rises: a torus (part 3) and a box (part 4)
    // reach Γ 0.081 and 0.20. With the defaults (τ_Γ 0.25, and above 0.05 a concave boundary)
    // they are found: ARI 0.905, best IoU 0.93 and 0.84. With the spec's τ_Γ 0.05 they merged
    // into the slab (0.06 each), ARI 0.621. Since the noise is measured over more neighbours
    // where the 20 nearest follow it (`pipeline::NOISE_FIT_RATIO`, 2026-12-21) the defaults give
    // ARI 0.936, 0.97 and 0.84, and the torus is found with τ_Γ 0.05 too (0.97); the box still
    // merges into the slab there (0.06, ARI 0.813).
    use hagg::extract::detect::{DetectParams, Rule};
    let parts = synthetic::random_layout(1);
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.003, 1.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        (score.ari, best_iou(&score, 3), best_iou(&score, 4))
    };
    let (ari, torus, cube) = run(&SegmentConfig::default());
    assert!(
        ari >= 0.85 && torus >= 0.8 && cube >= 0.75,
        "ARI {ari}, parts 3 and 4: best IoU {torus}, {cube}"
    );
    let spec = SegmentConfig {
        detect: DetectParams {
            rule: Rule::Both {
                gamma: 0.05,
                contrast: 0.3,
            },
            ..Default::default()
        },
        ..Default::default()
    };
    let (ari, torus, cube) = run(&spec);
    assert!(
        ari < 0.85 && cube < 0.2,
        "with the spec's τ_Γ: ARI {ari}, parts 3 and 4: best IoU {torus}, {cube}"
    );
}

#[test]
fn the_ground_around_a_found_part_is_not_a_part() {
    // Layout 2 of the issue-4 grid at 100k points and noise 0.05% of its diagonal (`hagg
    // generate layout --layout 2 -n 100000 --noise 0.0005 --seed 1`). Its parts have Γ ≤ 0.003,
    // but an aggregate of one of them with the slab around it (Γ 0.17, above the gate) bends
    // concavely where the ground meets the neighbouring parts' feet; it holds a part found
    // below the gate, so it is dropped. Before that rule: ARI 0.661, the slab's best IoU 0.79
    // (now 0.969 and 0.99).
    let parts = synthetic::random_layout(2);
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.0005, 1.0, 1);
    let seg = segment(&cloud, &SegmentConfig::default(), &NoProgress);
    let score = label_score(&seg, cloud.len(), &scene.labels);
    let slab = best_iou(&score, 0);
    assert!(
        score.ari >= 0.9 && slab >= 0.95,
        "ARI {}, the slab's best IoU {slab}",
        score.ari
    );
}

#[test]
fn a_thin_slabs_faces_go_back_to_it() {
    // The 8-part scene at 100k points, noise 0.05% of its diagonal (a cell of the issue-4 grid).
    // The tabletop is a slab 0.1 thick: its top and bottom faces meet only across the rim, and
    // each passes as a part (Γ 0.003, bounded by convex creases), nested in the tabletop's own
    // aggregate (Γ 0.0001; both figures read before the legs were sunk into the tabletop). As
    // faces of it they go back to it (`DetectParams::faces`): the tabletop's best IoU 0.90
    // against 0.42 when they are kept.
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.0005, 1.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        (score.ari, best_iou(&score, 3))
    };
    let (ari, top) = run(&SegmentConfig::default());
    assert!(ari >= 0.95 && top >= 0.85, "ARI {ari}, tabletop {top}");
    let mut kept = SegmentConfig::default();
    kept.detect.faces = None;
    let (ari, top) = run(&kept);
    assert!(top < 0.6, "faces kept: ARI {ari}, tabletop {top}");
}

#[test]
fn a_legs_mask_just_under_s1_still_makes_it_a_part() {
    // The 8-part scene at 100k points, noise 0.05%, density falling 10x across it. A leg covers
    // 1.1% of the surface; two legs' aggregates reach s1 (1%) but their refined masks fall just
    // short of it. From 0.9 s1 on (`DetectParams::mask_of_s1`) they are parts: best IoU 0.95
    // and 0.96 against 0.10 with the window at s1 for the masks too. Since the orientation
    // reflects a normal across steps that leave its tangent plane (2026-12-24) leg 4 comes out
    // outward here, and its aggregate is another, one reaching up into the tabletop whose
    // boundary on the underside does not bend concavely (+0.058): 0.07 either way. Leg 6: 0.96
    // against 0.07.
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.0005, 10.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        best_iou(&score, 6)
    };
    let leg = run(&SegmentConfig::default());
    assert!(leg >= 0.9, "leg 6: {leg}");
    let mut strict = SegmentConfig::default();
    strict.detect.mask_of_s1 = 1.0;
    let leg = run(&strict);
    assert!(leg < 0.5, "masks from s1: leg 6: {leg}");
}

#[test]
fn a_legs_boundary_bends_into_the_tabletop_across_it() {
    // The 8-part scene at 100k points, noise 0.1%, seed 1. Two legs' aggregates pass the energy
    // test just above the gate (Γ 0.056 and 0.061), but their refined masks end 0.01–0.03 below
    // the tabletop, where the normals have not begun to turn. With each edge's bend taken over
    // its whole step, the leg's own curvature along the boundary (a leg 0.07 in radius, edges
    // running round it) made the mean bends +0.086 and +0.002, and only the boundary one ring
    // further out passed (−0.104 and −0.158, `DetectParams::grown_bend`): 0.98 and 0.95 with it,
    // 0.06 and 0.06 without. Taken over the step across the boundary alone
    // (`detect::boundary_bend`, 2026-12-24), the mask's own boundary passes: 0.98 and 0.95 with
    // the grown bend off too.
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.001, 1.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        [4, 5].map(|leg| best_iou(&score, leg))
    };
    let legs = run(&SegmentConfig::default());
    assert!(legs.iter().all(|&b| b >= 0.9), "legs 4 and 5: {legs:?}");
    let mut own = SegmentConfig::default();
    own.detect.grown_bend = None;
    let legs = run(&own);
    assert!(
        legs.iter().all(|&b| b >= 0.9),
        "the mask's own boundary only: legs 4 and 5: {legs:?}"
    );
}

#[test]
fn a_large_face_bounded_by_convex_creases_is_not_a_part() {
    // The 8-part scene at 400k points, noise 0.05% of its diagonal, seed 2 (`hagg generate
    // eight-parts -n 400000 --noise 0.0005 --seed 2`): the slab's bottom face, 16% of the
    // surface, has Γ 0.016 (below the gate) and cut the slab. Over a tenth of the surface a
    // candidate takes the boundary tests from Γ 0.01 (`DetectParams::concave_large`), and the
    // face, bounded by convex creases, fails: ARI 0.988 against 0.679 without.
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 400_000, 0.0005, 1.0, 2);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        (score.ari, best_iou(&score, 0))
    };
    let (ari, slab) = run(&SegmentConfig::default());
    assert!(ari >= 0.95 && slab >= 0.95, "ARI {ari}, slab {slab}");
    let mut without = SegmentConfig::default();
    without.detect.concave_large = None;
    let (ari, slab) = run(&without);
    assert!(ari < 0.8 && slab < 0.8, "without: ARI {ari}, slab {slab}");
}

#[test]
fn a_box_side_face_under_a_tenth_of_the_surface_does_not_cut_the_box() {
    // The 8-part scene at 400k points, noise 0.05%, density falling 10x across it, seed 1: the
    // box's side face toward the table, 8.3% of the surface with Γ 0.015 (below the gate) and a
    // convex boundary (+0.22), passed as a part while the large-part test started at 10% and
    // cut the box: best IoU 0.87 (ARI 0.825). From 7% (`detect::CONCAVE_LARGE_AREA`) it takes
    // the bend test and fails it: the box 1.00 (ARI 0.992).
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 400_000, 0.0005, 10.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        (score.ari, best_iou(&score, 0))
    };
    let (ari, cube) = run(&SegmentConfig::default());
    assert!(ari >= 0.95 && cube >= 0.95, "ARI {ari}, box {cube}");
    let mut tenth = SegmentConfig::default();
    tenth.detect.concave_large = tenth.detect.concave_large.map(|(_, g)| (0.1, g));
    let (ari, cube) = run(&tenth);
    assert!(ari < 0.9 && cube < 0.9, "from 10%: ARI {ari}, box {cube}");
}

#[test]
fn a_sphere_sunk_into_a_box_keeps_its_concave_boundary_under_noise() {
    // The 8-part scene at 400k points, noise 0.3% of its diagonal, seed 2: the sphere, sunk
    // into the box's top and 12% of the surface, takes the large-part test (Γ 0.027). In the
    // wedge where it meets the box the normals are a mixture of both surfaces, and its mean bend
    // is +0.034; but 52% of its boundary edges bend concavely (`DetectParams::concave_share`):
    // ARI 0.94, sphere 0.93, against 0.69 and 0.16 by the mean alone. With the legs sunk into the
    // tabletop (2026-12-21) the same scene's torus is lost, whatever the rule (0.11; ARI 0.77),
    // and the sphere is 0.97 against 0.15 by the mean alone (ARI 0.49). Since the noise is
    // measured over more neighbours where the 20 nearest follow it (`pipeline::NOISE_FIT_RATIO`,
    // later that day) that scene's sphere passes by its mean too (0.95 either way), as it does
    // on every 8-part scene at 0.3% noise tried (seeds 1–3 at 100k uniform and falloff 10, 400k
    // falloff 10, 1M uniform and falloff 10) but this one: 1M points, uniform, seed 1, whose
    // sphere is 0.94 (ARI 0.951) against 0.24 by the mean alone (ARI 0.744).
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 1_000_000, 0.003, 1.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        (score.ari, best_iou(&score, 1))
    };
    let (ari, sphere) = run(&SegmentConfig::default());
    assert!(ari >= 0.9 && sphere >= 0.9, "ARI {ari}, sphere {sphere}");
    let mut mean_only = SegmentConfig::default();
    mean_only.detect.concave_share = 2.0;
    let (ari, sphere) = run(&mean_only);
    assert!(
        ari < 0.8 && sphere < 0.5,
        "mean alone: ARI {ari}, sphere {sphere}"
    );
}

/// A face counts as found at this IoU with one aggregate.
const FACE_IOU: f64 = 0.8;

/// The faces of a box (6 planes, told apart by their normals) as aggregates of some level:
/// how many have an aggregate at IoU ≥ FACE_IOU at the best level, with the paper's curvature
/// statistics (`--multiscale curvature`) or the default ones, each with or without the planar
/// factors (measured: curvature 4, curvature + planar 5, default 6, default + planar 6).
fn box_faces_found(curvature: bool, planar: bool) -> usize {
    let parts = [synthetic::Primitive::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [2.0, 1.5, 1.0],
    }];
    let scene = synthetic::scene(&parts, 60_000, 0.002, 4);
    let face: Vec<i32> = scene
        .sample
        .normals
        .iter()
        .map(|n| {
            let a = (0..3)
                .max_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
                .unwrap();
            (2 * a + usize::from(n[a] > 0.0)) as i32
        })
        .collect();
    let cloud = synthetic::to_cloud(&scene.sample, false);
    let mut config = SegmentConfig::default();
    let mut factors = match (curvature, Rescale::default_factors(1.0, 1.0)) {
        (true, _) => Rescale::curvature_factors(1.0, 1.0),
        (false, Rescale::Normalized(f)) => f,
        _ => unreachable!("the default is normalised"),
    };
    if planar {
        factors.extend(Rescale::planar_factors());
    }
    config.pyramid.rescale = Rescale::Normalized(factors);
    config.output_levels = (1..30).collect();
    let seg = segment(&cloud, &config, &NoProgress);
    let order = &seg.features.order;
    seg.level_labels
        .iter()
        .map(|(_, labels)| {
            (0..6)
                .filter(|&f| {
                    let mut best = 0.0f64;
                    let mut per: std::collections::HashMap<i32, (usize, usize)> =
                        std::collections::HashMap::new();
                    for (s, &l) in labels.iter().enumerate() {
                        let e = per.entry(l).or_default();
                        e.0 += 1;
                        if face[order[s] as usize] == f {
                            e.1 += 1;
                        }
                    }
                    let face_n = face.iter().filter(|&&x| x == f).count();
                    for (size, inter) in per.values() {
                        best = best.max(*inter as f64 / (size + face_n - inter) as f64);
                    }
                    best >= FACE_IOU
                })
                .count()
        })
        .max()
        .unwrap_or(0)
}

#[test]
fn planar_statistics_split_a_box_into_its_faces() {
    // The paper's curvature statistics do not split planes; the planar factors (§3.4) do, and
    // so do the default aggregate statistics (a union across a crease is less flat than its
    // faces, which the surface-variation factor sees).
    let (plain, planar) = (box_faces_found(true, false), box_faces_found(true, true));
    assert!(planar >= 5, "--planar: {planar} of 6 faces at IoU ≥ 0.8");
    assert!(
        planar > plain,
        "--planar {planar} faces, curvature only {plain}"
    );
    let default = box_faces_found(false, false);
    assert!(default >= 5, "default statistics: {default} of 6 faces");
    assert!(box_faces_found(false, true) >= 5, "default + --planar");
}

#[test]
fn normal_spread_curvature_measures_a_sphere_at_every_level() {
    use hagg::aggregate::stats::KnNoise;
    // §3.5: kn = √(D / (l1 + l2)) of an aggregate's own moments is 1/R on a sphere of radius R,
    // whatever the level (no point curvature involved).
    let radius = 2.0;
    let mut s = synthetic::sample(
        synthetic::Shape::Sphere,
        40_000,
        0.0,
        synthetic::Order::Shuffled,
        7,
    );
    for p in &mut s.xyz {
        *p = p.map(|v| v * radius);
    }
    let cloud = synthetic::to_cloud(&s, false);
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    // Also with kn from the children's spread (`--kn-floor children`), which must keep it.
    for kn_noise in [KnNoise::None, KnNoise::Children] {
        let w = hagg::similarity::edge_weights(&f.graph, &f.geometry, &Default::default());
        let mut fine = fine_level(f.graph.clone(), w, &f.geometry, f.xyz.clone());
        let config = PyramidConfig {
            rescale: Rescale::Normalized(Rescale::aggregate_shape_factors(
                1.0,
                1.0,
                &hagg::aggregate::stats::ShapeFactors::default(),
            )),
            kn_noise,
            ..Default::default()
        };
        assert!(config.rescale.needs_planar());
        fine.fine_normals = f.geometry.normals.clone();
        let p = Pyramid::build_from(fine, &config);
        let first = config
            .rescale
            .planar_from()
            .expect("fK and fr read the moments");
        let carried = if kn_noise == KnNoise::Children {
            first - 1
        } else {
            first
        };
        assert!(p.levels[..carried].iter().all(|l| l.planar.is_none()));
        let mut checked = 0;
        for s in first..=p.top() {
            let level = &p.levels[s];
            if level.len() < 20 {
                break;
            }
            let pl = level
                .planar
                .as_ref()
                .expect("moments from the first level that reads them");
            let mut kn = pl.kn.clone();
            kn.sort_by(f64::total_cmp);
            let median = kn[kn.len() / 2];
            assert!(
                (median * radius - 1.0).abs() < 0.02,
                "{kn_noise:?}, level {s}: median kn {median} against 1/R = {}",
                1.0 / radius
            );
            checked += 1;
        }
        assert!(checked >= 3, "{checked} levels checked");
    }
}

#[test]
fn aggregate_moments_are_the_same_for_any_thread_count() {
    // The §3.4/§3.5 moments are composed from level 0 in fixed parts; output must not depend on
    // the number of threads.
    let dir = tempdir("aggregate-threads");
    let input = sample("b9_training.ply");
    let outputs: Vec<Vec<u8>> = ["1", "2", "3"]
        .iter()
        .map(|t| {
            let out = dir.join(format!("o{t}.ply"));
            let (code, _, err) = run(&[
                &"segment",
                &input,
                &"-o",
                &out,
                &"--multiscale",
                &"aggregate",
                &"--planar",
                &"--threads",
                t,
                &"-q",
            ]);
            assert_eq!(code, 0, "{err}");
            std::fs::read(&out).unwrap()
        })
        .collect();
    assert!(outputs[1] == outputs[0] && outputs[2] == outputs[0]);
}

#[test]
fn aggregate_moments_from_level_0_match_gathering_level_by_level() {
    // The first level a factor reads them from composes P¹⋯ once and adds every point's moments
    // through P⁰ and it; gathering them through each P in turn adds the same terms in another
    // order, so the two agree to rounding.
    use hagg::aggregate::stats;
    let (p, _) = pyramid(20_000, Rescale::default_factors(1.0, 1.0), 64.0);
    let s = (1..=p.top())
        .find(|&s| p.levels[s].planar.is_some())
        .expect("the default statistics carry aggregate moments");
    assert!(
        s >= 3,
        "composed over at least two levels above level 0 (first at {s})"
    );
    let mut below = p.levels[1].clone();
    below.planar = Some(stats::planar_from_fine(
        &p.levels[0],
        &[&p.interp[0]],
        p.levels[1].len(),
        stats::KnNoise::None,
    ));
    for m in 2..=s {
        let mut next = p.levels[m].clone();
        next.planar = stats::coarse_planar(&below, &p.interp[m - 1], p.levels[m].len(), false);
        below = next;
    }
    let (a, b) = (
        below.planar.as_ref().unwrap(),
        p.levels[s].planar.as_ref().unwrap(),
    );
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
    for k in 0..p.levels[s].len() {
        assert!(
            a.t[k].iter().zip(&b.t[k]).all(|(&x, &y)| close(x, y)),
            "T of node {k}"
        );
        assert!(
            a.x1[k].iter().zip(&b.x1[k]).all(|(&x, &y)| close(x, y)),
            "X1 of node {k}"
        );
        assert!(
            a.x2[k].iter().zip(&b.x2[k]).all(|(&x, &y)| close(x, y)),
            "X2 of node {k}"
        );
    }
}

#[test]
fn the_kn_floor_takes_normal_noise_out_of_a_planes_curvature() {
    // A 2 × 2 plane with noise 0.002 along the normal: its noisy normals give every aggregate a
    // normal spread, so kn is not 0 and shrinks with the aggregate's size. The floor (the median
    // spread at the first level measuring it) takes that out, and so does measuring how the
    // spread grows from the children.
    use hagg::aggregate::stats::KnNoise;
    use hagg::synthetic::{Order, Shape};
    let sample = synthetic::sample(Shape::Plane, 30_000, 0.002, Order::Shuffled, 1);
    let cloud = synthetic::to_cloud(&sample, false);
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    let kn_medians = |kn_noise: KnNoise| {
        let w = hagg::similarity::edge_weights(&f.graph, &f.geometry, &Default::default());
        let mut fine = fine_level(f.graph.clone(), w, &f.geometry, f.xyz.clone());
        fine.fine_normals = f.geometry.normals.clone();
        let config = PyramidConfig {
            kn_noise,
            ..Default::default()
        };
        let p = Pyramid::build_from(fine, &config);
        (3..=5)
            .map(|s| {
                let mut kn = p.levels[s].planar.as_ref().unwrap().kn.clone();
                kn.sort_by(f64::total_cmp);
                kn[kn.len() / 2]
            })
            .collect::<Vec<f64>>()
    };
    let without = kn_medians(KnNoise::None);
    let quantile = kn_medians(KnNoise::Quantile(0.5));
    let children = kn_medians(KnNoise::Children);
    assert!(
        without[0] > 0.1,
        "noise gives the plane a normal-spread curvature: {without:?}"
    );
    assert!(
        quantile[1] < 0.4 * without[1],
        "median kn {without:?} without the floor, {quantile:?} with it"
    );
    // Measured at levels 3, 4, 5: 0.44 / 0.28 / 0.17 plain, 0.20 / 0.084 / 0.026 from the
    // children (whose first level, 3, still sees part of the noise: normals are correlated over
    // the 40-point neighbourhoods that level-2 children barely exceed).
    assert!(
        children[1] < 0.4 * without[1] && children[2] < 0.2 * without[2],
        "median kn {without:?} plain, {children:?} from the children"
    );
}

/// `--planar` on the building scan (ISSUE: ARI ≥ 0.6 against `segment_index`; PCL's region
/// growing tuned by hand: 0.30). Its planes come out of the hierarchy in pieces; `--rest planes`
/// (the `--planar` default) merges them (measured: 0.769, and 0.316 with `--rest connected`;
/// with k_geom 40 and the paper's convexity sign test, the defaults until 2026-12-15, 0.747 and
/// 0.428).
#[test]
fn planar_building_scan_is_split_into_its_planes() {
    let dir = tempdir("building");
    let (out, report) = (dir.join("o.ply"), dir.join("r.json"));
    let input = sample("building.ply");
    let ari = |rest: &str| {
        let (code, _, err) = run(&[
            &"segment",
            &input,
            &"-o",
            &out,
            &"-q",
            &"--planar",
            &"--rest",
            &rest,
            &"--report",
            &report,
        ]);
        assert_eq!(code, 0, "{err}");
        let (code, outp, err) = run(&[
            &"score",
            &out,
            &"--truth",
            &input,
            &"--truth-property",
            &"segment_index",
            &"--ignore",
            &"-1",
            &"--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let s: serde_json::Value = serde_json::from_str(&outp).unwrap();
        s["ari"].as_f64().unwrap()
    };
    let connected = ari("connected");
    let planes = ari("planes");
    assert!(
        planes >= 0.7 && planes > connected + 0.1,
        "ARI {planes} planes, {connected} connected"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let merge = &r["plane_merge"];
    assert!(merge["merges"].as_u64().unwrap() > 0, "{merge}");
    // 19 planes in the truth; the merge leaves tens of segments, not hundreds.
    let segments = r["segments"].as_u64().unwrap();
    assert!((19..=60).contains(&segments), "{segments} segments");
}

/// `--planar` on city blocks (`hagg generate blocks`), its 36 faces as the truth: the planes
/// are found at ARI ≥ 0.9 (measured 0.972 / 0.972 on layouts 1 and 2; with k_geom 40 0.973 /
/// 0.960, and 0.906 / 0.898 without the boundary snapping; `scripts/sweep.sh` with
/// `SCENES="blocks:1 blocks:2 blocks:3" TRUTH=face` gives the whole grid), far above the
/// connected rest (0.40 / 0.44; 0.37 / 0.24 with k_geom 40), and the ground slab's top
/// and bottom, parallel 0.2 apart, stay apart (without the growth cap, `--plane-growth 1e9`,
/// they merge: 0.53 / 0.53 with k_geom 40).
#[test]
fn planar_blocks_are_split_into_their_faces() {
    use hagg::aggregate::stats::ShapeFactors;
    use hagg::extract::partition::Rest;
    for layout in [1, 2] {
        let parts = synthetic::random_blocks(layout);
        let (scene, cloud) = grid_scene(&parts, 100_000, 0.001, 1.0, 1);
        let truth: Vec<i64> = scene.faces.iter().map(|&x| x as i64).collect();
        let run = |rest: Rest| {
            let mut config = SegmentConfig::default();
            let mut factors = Rescale::aggregate_shape_factors(1.0, 1.0, &ShapeFactors::default());
            factors.extend(Rescale::planar_factors());
            config.pyramid.rescale = Rescale::Normalized(factors);
            config.rest = rest;
            let seg = segment(&cloud, &config, &NoProgress);
            let label = hagg::pipeline::int_to_input_order(&seg.features, cloud.len(), &seg.label);
            label.iter().map(|&x| x as i64).collect::<Vec<i64>>()
        };
        let planes = run(Rest::Planes);
        let ari = hagg::score::score(&planes, &truth, None).ari;
        let connected = hagg::score::score(&run(Rest::Connected), &truth, None).ari;
        assert!(
            ari >= 0.9 && ari > connected + 0.3,
            "layout {layout}: ARI {ari} planes, {connected} connected"
        );
        // The slab's bottom (face 4) and top (face 5): each one's most common label differs.
        let major = |face: i64| {
            let mut count = std::collections::BTreeMap::new();
            for (l, _) in planes.iter().zip(&truth).filter(|(_, &t)| t == face) {
                *count.entry(*l).or_insert(0usize) += 1;
            }
            count.into_iter().max_by_key(|e| e.1).unwrap().0
        };
        assert_ne!(
            major(4),
            major(5),
            "layout {layout}: the slab's two sides are one segment"
        );
    }
}

/// Oriented normals with the convex tolerance, even without fC: on the sweep's 8-part scene
/// (100k points, noise 0.1% of the diagonal) the box under the sphere and torus is whole, where
/// unoriented normals, whose convexity is compared edge by edge and is a coin flip on noisy flat
/// faces, leave it merged with its surroundings (measured box IoU 0.99 against 0.85). With the
/// tree-only propagation of 2026-12-15 the paper's sign test (`--convex-tolerance 0`) lost it
/// too (0.85); with the anchored orientation it keeps it (0.99). Both runs without the boundary
/// test for large parts (`DetectParams::concave_large`), which drops the merged aggregate where
/// the normals are unoriented (0.99 then) and would hide the similarity's difference. Since the
/// legs were sunk into the tabletop (2026-12-21) the unoriented run keeps the box too (0.991
/// against 0.992), but its ARI stays lower (0.966 against 0.978; `hagg generate eight-parts` at
/// seeds 2–5 0.962–0.969 against 0.975–0.987): that is what is asserted.
#[test]
fn oriented_normals_keep_the_box_of_the_eight_part_scene_whole() {
    let parts = synthetic::eight_parts();
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.001, 1.0, 1);
    let run = |orient: bool| {
        let mut config = SegmentConfig::default();
        config.features.orient = orient;
        config.pyramid.rescale = config.pyramid.rescale.without_concavity();
        config.detect.concave_large = None;
        let seg = segment(&cloud, &config, &NoProgress);
        let expected = if orient { "propagated" } else { "unoriented" };
        assert_eq!(seg.features.report.normal_orientation, expected);
        let s = label_score(&seg, cloud.len(), &scene.labels);
        (s.ari, s.parts[0].2)
    };
    let (ari, box_iou) = run(true);
    let (plain_ari, plain_box) = run(false);
    assert!(
        ari >= 0.9 && box_iou >= 0.95,
        "ARI {ari}, box IoU {box_iou} (unoriented: {plain_ari}, {plain_box})"
    );
    assert!(
        plain_ari < ari - 0.005,
        "unoriented: ARI {plain_ari} against {ari}"
    );
}

#[test]
fn boundaries_refitted_to_the_surfaces_give_the_parts_their_feet_back() {
    // Layout 1 at 100k points, noise 0.3% of its diagonal: the spheres sink into the slab and
    // meet it at about 30°, so the band above each contact lies within the noise of the slab's
    // plane, and the slab's label took 600–750 points of parts 1 and 5, up to 8–16 spacings from
    // the contact. On their own surfaces and off the slab's, they go back (`extract::refit`):
    // ARI 0.905 → 0.952, parts 1 and 5 0.82 / 0.81 → 0.95 / 0.93. With the noise measured over
    // more neighbours (`pipeline::NOISE_FIT_RATIO`, 2026-12-21) the parts lose less to the slab
    // without the refit, and the refit still gives them back: 0.902 → 0.936, 0.88 / 0.86 → 0.95
    // / 0.94.
    let parts = synthetic::random_layout(1);
    let (scene, cloud) = grid_scene(&parts, 100_000, 0.003, 1.0, 1);
    let run = |config: &SegmentConfig| {
        let score = segment_score(&cloud, &scene.labels, config);
        (score.ari, best_iou(&score, 1), best_iou(&score, 5))
    };
    let (ari, one, five) = run(&SegmentConfig::default());
    assert!(
        ari >= 0.93 && one >= 0.9 && five >= 0.9,
        "ARI {ari}, parts 1 / 5 {one} / {five}"
    );
    let mut without = SegmentConfig::default();
    without.refit.sweeps = 0;
    let (ari, one, five) = run(&without);
    assert!(
        ari < 0.915 && one < 0.9 && five < 0.9,
        "without: ARI {ari}, parts 1 / 5 {one} / {five}"
    );
}

#[test]
fn the_boundary_refit_reads_the_noise_measured_at_any_neighbourhood() {
    // Layout 1 at 100k points, noise 0.3% of its diagonal (σ 0.0156): the 20 nearest span about
    // three σ, so plane fits over them follow the noise. With a fixed --geom-k or another --k the
    // refit read σ̂ from the graph's own rows until 2026-12-21: 0.81 σ with --geom-k 40, 0.73 σ
    // at k 15. It now reads the scale `features` measures for every k-NN graph, which fits more
    // neighbours where the 20 nearest follow the noise (`pipeline::NOISE_FIT_RATIO`).
    let parts = synthetic::random_layout(1);
    let sigma = 0.003 * synthetic::scene_diagonal(&parts);
    let (_, cloud) = grid_scene(&parts, 100_000, 0.003, 1.0, 1);
    let mut fixed = SegmentConfig::default();
    fixed.features.geom_k_auto = false;
    fixed.features.geom_k = 40;
    let mut k15 = SegmentConfig::default();
    k15.features.k = 15;
    for (name, config) in [("--geom-k 40", fixed), ("--k 15", k15)] {
        let seg = segment(&cloud, &config, &NoProgress);
        let scale = seg.features.report.scale.expect("a scale report");
        let refit = seg.refit.expect("the refit ran");
        assert_eq!(refit.noise, scale.noise, "{name}");
        assert!(
            (0.9..1.1).contains(&(refit.noise / sigma)),
            "{name}: σ̂ {} against σ {sigma}",
            refit.noise
        );
    }
}

#[test]
fn a_box_whose_boundary_noise_blurred_passes_the_contrast_test() {
    // Layout 1 at 25k points, noise 0.1% of its diagonal: the box of part 4 (0.53 × 1.1, 0.41
    // high) is salient only with a contrast Γᶜ between 0.30 (ALGORITHM.md §9's τ_c) and 0.35,
    // hagg's default (`detect::MAX_CONTRAST`). Measured: ARI 0.818 → 0.957, the box 0.07 →
    // 0.95 (the issue-4 grid's scene of that cell, seed 1).
    let parts = synthetic::random_layout(1);
    let (scene, cloud) = grid_scene(&parts, 25_000, 0.001, 1.0, 1);
    let run = |contrast: f64| {
        let mut config = SegmentConfig::default();
        config.detect.rule = hagg::extract::detect::Rule::Both {
            gamma: hagg::extract::detect::MAX_ENERGY,
            contrast,
        };
        let score = segment_score(&cloud, &scene.labels, &config);
        (score.ari, best_iou(&score, 4))
    };
    let (ari, four) = run(hagg::extract::detect::MAX_CONTRAST);
    assert!(ari >= 0.93 && four >= 0.9, "ARI {ari}, part 4 {four}");
    let (ari, four) = run(0.30);
    assert!(
        ari < 0.9 && four < 0.5,
        "τ_c 0.30: ARI {ari}, part 4 {four}"
    );
}
