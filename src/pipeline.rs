//! The one place that knows the stage order: sort → graph → geometry → output columns, with
//! per-stage timings and diagnostics.
//!
//! Points are processed in Morton order (valid points only); every per-point result is mapped
//! back to input order when output columns are made, and invalid points get NaN.

use crate::cloud::{Column, PointCloud};
use crate::error::{Error, Result};
use crate::geometry::{self, Geometry};
use crate::graph::{self, NeighborGraph};
use crate::index::KnnIndex;
use crate::math::{self, Vec3};
use rayon::prelude::*;
use std::time::Instant;

/// Which graph the fine level uses (ALGORITHM.md §1, §5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GraphMode {
    /// The symmetric k-NN graph.
    Knn,
    /// The mesh's edges (needs faces).
    Mesh,
    /// Mesh when the input has faces, k-NN otherwise.
    Auto,
}

/// Parameters of `features`; every default lives here.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FeaturesConfig {
    /// Neighbours per point in the k-NN graph (the paper's k, 15–25).
    pub k: usize,
    /// Neighbours for normals, curvature and convexity (ALGORITHM.md §5.1: k_geom).
    pub geom_k: usize,
    /// Choose k_geom from the data instead (§13's rule, [`choose_geom_k`]; the default): `geom_k`
    /// is then ignored, and a neighbourhood above [`HOPS_ABOVE`] is gathered by graph hops.
    pub geom_k_auto: bool,
    /// The rule's feature radius (absolute units): the smallest curvature that must separate
    /// parts is 1 / this. `None`: a sixth of the bounding-box diagonal.
    pub feature_radius: Option<f64>,
    /// Which graph to build.
    pub graph: GraphMode,
    /// Orient the normals of a point set without input normals consistently, by propagation
    /// over the graph ([`geometry::orient::propagate`]; the default, `--orient none` turns it
    /// off). `false` leaves the PCA normals unoriented: similarity then uses the
    /// orientation-free convexity test (§5.2) and the rescale drops fC.
    ///
    /// The default by measurement (mean ARI / mean worst / parts found): with the concavity
    /// factor it reads ([`crate::aggregate::stats::Factor::Concavity`]), issue-4 grid 0.853 /
    /// 0.737 / 111 against 0.673 / 0.501 / 81 unoriented, seed-2 scenes 0.820 / 0.710 / 119
    /// against 0.663 / 0.557 / 82. Alone, with only the convex tolerance of
    /// [`crate::similarity::CONVEX_TOLERANCE`] to use it, it was 0.695 / 0.564 / 82 and 0.649 /
    /// 0.526 / 77. It costs 1.0 s of `features`' 3.4 s at 1M points on this machine (mostly
    /// sequential): `--orient none` for speed.
    pub orient: bool,
}

impl Default for FeaturesConfig {
    fn default() -> Self {
        FeaturesConfig {
            k: 20,
            geom_k: 40,
            geom_k_auto: true,
            feature_radius: None,
            graph: GraphMode::Auto,
            orient: true,
        }
    }
}

/// The largest automatic k_geom gathered by a k-NN query; above it the geometry is fitted to the
/// moments of ⌈√(k_geom / k)⌉ hops of the fine graph instead
/// ([`geometry::points::from_graph_hops`]), which costs a fraction of a larger query (3 hops:
/// 0.25 s at 1M points, where 40 neighbours instead of 20 cost 0.4 s more).
///
/// Measured (issue-4 sweep, mean ARI / mean worst / parts found; seed-2 scenes; held-out layouts
/// 3–5 at 100k, 0.05 / 0.1 / 0.3% noise): k_geom 40 fixed 0.646 / 0.502 / 77, 0.648 / 0.507 /
/// 75, 0.82 / 0.81 / 0.43; the rule by k-NN 0.680 / 0.489 / 88, 0.687 / 0.501 / 85, 0.67 /
/// 0.93 / 0.65, but it asked for 124 neighbours on a 1M-point sphere and `segment` took 5.2 s
/// against 4.0; hops everywhere 0.642 / 0.497 / 84 (and lost the snowman's big sphere); hops
/// above 40 (this) 0.673 / 0.501 / 81, 0.663 / 0.557 / 82, 0.67 / 0.93 / 0.37, with `segment`
/// at 4.02 s against 4.09 s for k_geom 40 (1M, alternated).
pub const HOPS_ABOVE: usize = 40;

/// The bounding-box diagonal over which [`FeaturesConfig::feature_radius`] defaults to a sixth.
pub const FEATURE_RADIUS_OF_DIAGONAL: f64 = 1.0 / 6.0;

/// The scale of a k-NN graph's points and the k_geom the data-driven rule picks from it
/// (ALGORITHM.md §13), measured for every k-NN graph: under `--geom-k auto` the rule's choice is
/// the neighbourhood used, and `segment`'s boundary refit reads σ̂ and h̄² either way.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct ScaleReport {
    /// σ̂: median rms residual of the plane fits over `noise_k` neighbours (absolute units), on a
    /// subsample.
    pub noise: f64,
    /// h̄²: median area per point, π r₂₀² / 20.
    pub area_per_point: f64,
    /// The feature radius R (H_min = 1/R).
    pub feature_radius: f64,
    /// ⌈π σ̂ R / h̄²⌉ before clamping.
    pub rule: f64,
    /// The rule clamped to [20, [`GEOM_K_MAX`]]: the k_geom used under `--geom-k auto`.
    pub geom_k: usize,
    /// How that neighbourhood is gathered: 0 for the `geom_k` nearest neighbours, else this many
    /// hops of the fine graph (`geom_k` above [`HOPS_ABOVE`]). A fixed `--geom-k` is always its
    /// nearest neighbours.
    pub hops: usize,
    /// Points the estimate was made on (h̄², and σ̂ at 20 neighbours; wider fits use every fourth
    /// of them).
    pub sampled: usize,
    /// The neighbours σ̂ was fitted over ([`NOISE_KS`], [`NOISE_FIT_RATIO`]).
    pub noise_k: usize,
}

/// The neighbourhood sizes σ̂ may be fitted over, smallest first ([`choose_geom_k`]).
pub const NOISE_KS: [usize; 3] = [20, 80, 320];

/// The largest median ratio of a plane fit's rms residual to the distance of its farthest
/// neighbour at which [`choose_geom_k`] reads σ̂ from fits of that size.
///
/// A plane fitted to a patch not much wider than the noise follows the noise: on the plane
/// [-1, 1]² with σ 0.006 the 20-nearest fits give σ̂ 0.0054 at 10,000 points (their farthest
/// neighbour about eight σ away) but 0.0040 at 160,000 (two σ), so σ̂ fell as the density rose
/// and the rule with it. On the issue-4 layouts at noise 0.3% (σ 0.016) the 20-nearest σ̂ was
/// 0.015, 0.0125, 0.0091, 0.0070 and 0.0045 at 25k, 100k, 400k, 1M and 4M points; read from
/// the first of 20, 80 and 320 neighbours whose ratio is at most 0.2 it is 0.015, 0.0157, 0.0156,
/// 0.0146 and 0.0118 (320 neighbours at 4M are still too few). Fits are accurate to about 0.16
/// (the 25k and 100k cases) and low from about 0.21. On the issue-4 grid the 20 nearest serve
/// every scene at noise 0.05% and those below 400k points at 0.1%; 80 neighbours serve the
/// others at 0.1% (σ̂ 0.0049–0.0057, against σ about 0.0054 on the layouts and 0.0058 on the
/// 8-part scene).
pub const NOISE_FIT_RATIO: f64 = 0.2;

/// The largest automatic k_geom ([`choose_geom_k`]): 25 times the graph's 20, five hops.
///
/// Until 2026-12-21 (sixth session) 160, three hops. With σ̂ measured where the 20 nearest
/// follow the noise ([`NOISE_FIT_RATIO`]) the rule asks for 300–1,200 neighbours at 400k–4M points
/// and noise 0.3%, where three hops left the normals too noisy: layout 1 at 1M points, noise 0.3%,
/// falloff 10 lost a box into the slab (ARI 0.699; 0.956 with five hops). Six hops (a cap of
/// 1,000) lost a box of layout 2 at 1M / 0.3% / uniform (0.959 → 0.846), which five keep (0.955).
/// Each hop costs one pass of moment sums over the graph (README).
pub const GEOM_K_MAX: usize = 500;

/// §13's rule for the geometry neighbourhood: the curvature signal δ·n ≈ H ρ̄²/2 of the smallest
/// curvature H_min = 1/R that must separate parts has to exceed the noise σ̂, which with the
/// neighbourhood's area k·h̄² gives k_geom = ⌈4π σ̂ / (h̄² · 4 · H_min)⌉ = ⌈π σ̂ R / h̄²⌉, clamped to
/// [20, [`GEOM_K_MAX`]]. h̄² is the median of π r₂₀² / 20 over at most 20,000 points (every
/// ⌈N/20000⌉-th in Morton order), σ̂ the median rms residual of their 20-neighbour plane fits, or,
/// where those fits follow the noise (their median residual above [`NOISE_FIT_RATIO`] of the
/// distance to the 20th neighbour), of the 80- or 320-neighbour fits of every fourth of those
/// points, the first size that does not. ALGORITHM.md §13 reads σ̂ from the 20-neighbour fits
/// alone, which underestimates it on dense noisy scans (figures at [`NOISE_FIT_RATIO`]). Above
/// [`HOPS_ABOVE`], the neighbourhood is ⌈√(k_geom / k)⌉ hops of the k-NN graph (k: the graph's).
///
/// Complexity: O(S · 20 log N) for S sampled points, and O(S/4 · (80 + 320) log N) more on dense
/// noisy input.
pub fn choose_geom_k(xyz: &[Vec3], index: &KnnIndex, feature_radius: f64, k: usize) -> ScaleReport {
    let n = xyz.len();
    let stride = n.div_ceil(20_000).max(1);
    let sample: Vec<u32> = (0..n).step_by(stride).map(|i| i as u32).collect();
    let median = |v: &mut Vec<f64>| {
        if v.is_empty() {
            return 0.0;
        }
        let m = v.len() / 2;
        *v.select_nth_unstable_by(m, f64::total_cmp).1
    };
    // Each fit's rms residual, that over the distance to its farthest neighbour, and its area
    // per point π r_k² / k (read from the 20-neighbour fits only).
    let fit = |queries: &[u32], kq: usize| {
        let (mut noise, mut ratio, mut area) = (Vec::new(), Vec::new(), Vec::new());
        index.knn_blocks_of(xyz, queries, kq, |block| {
            for r in 0..block.len {
                let (idx, d2) = block.row(r);
                if idx.len() < kq {
                    continue;
                }
                let i = queries[block.start + r] as usize;
                if let Some(res) = geometry::points::plane_residual(xyz, i, idx) {
                    let far2 = f64::from(d2[kq - 1]);
                    noise.push(res);
                    ratio.push(if far2 > 0.0 { res / far2.sqrt() } else { 0.0 });
                    area.push(std::f64::consts::PI * far2 / kq as f64);
                }
            }
        });
        (noise, ratio, area)
    };
    let (mut noise, mut ratio, mut area) = fit(&sample, NOISE_KS[0]);
    let sampled = noise.len();
    let mut noise_k = NOISE_KS[0];
    let wider: Vec<u32> = sample.iter().copied().step_by(4).collect();
    for &kq in &NOISE_KS[1..] {
        if median(&mut ratio) <= NOISE_FIT_RATIO || n <= kq {
            break;
        }
        (noise, ratio, _) = fit(&wider, kq);
        noise_k = kq;
    }
    let (sigma, h2) = (median(&mut noise), median(&mut area));
    let rule = if h2 > 0.0 {
        (std::f64::consts::PI * sigma * feature_radius / h2).ceil()
    } else {
        20.0
    };
    let geom_k = rule.clamp(20.0, GEOM_K_MAX as f64) as usize;
    let hops = if geom_k > HOPS_ABOVE {
        ((geom_k as f64 / k.max(1) as f64).sqrt().ceil() as usize).max(1)
    } else {
        0
    };
    ScaleReport {
        noise: sigma,
        area_per_point: h2,
        feature_radius,
        rule,
        geom_k,
        hops,
        sampled,
        noise_k,
    }
}

/// Progress reporting, implemented by the CLI (indicatif); the library never prints.
pub trait Progress: Sync {
    /// A stage of `total` units begins.
    fn start(&self, stage: &'static str, total: u64);
    /// `n` more units are done.
    fn advance(&self, n: u64);
    /// The current stage is over.
    fn finish(&self);
}

/// Progress that shows nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&self, _: &'static str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn finish(&self) {}
}

/// Seconds spent in one stage.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Timing {
    /// The stage's name.
    pub stage: &'static str,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Wall-clock laps: each `lap` records the time since the previous one.
struct Laps {
    clock: Instant,
    timings: Vec<Timing>,
}

impl Laps {
    fn start() -> Laps {
        Laps {
            clock: Instant::now(),
            timings: Vec::new(),
        }
    }

    fn lap(&mut self, stage: &'static str) {
        self.timings.push(Timing {
            stage,
            seconds: self.clock.elapsed().as_secs_f64(),
        });
        self.clock = Instant::now();
    }
}

/// Degree statistics of the fine graph.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct GraphReport {
    /// `knn` or `mesh`.
    pub kind: &'static str,
    /// Nodes (valid points).
    pub nodes: usize,
    /// Undirected edges.
    pub edges: usize,
    /// Smallest degree.
    pub degree_min: usize,
    /// Median degree.
    pub degree_median: usize,
    /// Mean degree.
    pub degree_mean: f64,
    /// Largest degree.
    pub degree_max: usize,
    /// Points without any neighbour.
    pub isolated: usize,
    /// Mesh graphs: triangle diagnostics.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<graph::mesh::MeshDiagnostics>,
}

/// What `features` measured and noticed.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FeaturesReport {
    /// Points in the input.
    pub input_points: usize,
    /// Points with finite coordinates.
    pub valid_points: usize,
    /// Points kept but excluded from the graph (non-finite coordinates).
    pub invalid_points: usize,
    /// The fine graph.
    pub graph: GraphReport,
    /// Points whose neighbourhood defined no normal (written with NaN normals).
    pub degenerate_neighbourhoods: usize,
    /// Median distance to the nearest other point (absolute units), k-NN graphs only.
    pub median_spacing: Option<f64>,
    /// `input normals`, `mesh winding`, `propagated` (PCA normals oriented over the graph), or
    /// `unoriented` (PCA normals with no inside, `--orient none`).
    pub normal_orientation: &'static str,
    /// The geometry neighbourhood used (k-NN graphs; 0 for meshes).
    pub geom_k: usize,
    /// The scale measured on k-NN graphs (σ̂, h̄²) and the k_geom the data-driven rule picks from
    /// it, which `geom_k` is under `--geom-k auto`; absent for meshes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<ScaleReport>,
    /// Per-stage wall-clock times.
    pub timings: Vec<Timing>,
}

/// The result of `features`: everything in Morton order, plus the map back to input order.
#[derive(Debug)]
pub struct Features {
    /// `order[s]` = input index of the point at sorted position `s` (valid points only).
    pub order: Vec<u32>,
    /// Relative coordinates in sorted order.
    pub xyz: Vec<Vec3>,
    /// The fine graph over sorted positions.
    pub graph: NeighborGraph,
    /// Geometry in sorted order.
    pub geometry: Geometry,
    /// What was measured.
    pub report: FeaturesReport,
    /// The normals' angles over the graph, made while they were being oriented, for the
    /// similarity ([`features_for_segment`]); `None` from [`features`].
    pub angles: Option<crate::similarity::AngleTable>,
}

/// Decides the graph kind for `cloud`.
///
/// # Errors
/// `--graph mesh` on an input without faces.
pub fn resolve_graph(cloud: &PointCloud, mode: GraphMode) -> Result<GraphMode> {
    let has_faces = cloud.triangles.as_ref().is_some_and(|t| !t.is_empty());
    match mode {
        GraphMode::Mesh if !has_faces => Err(Error::Parameter {
            name: "--graph",
            reason: "'mesh' needs an input with faces; this one has none (use knn or auto)".into(),
        }),
        GraphMode::Auto if has_faces => Ok(GraphMode::Mesh),
        GraphMode::Auto => Ok(GraphMode::Knn),
        m => Ok(m),
    }
}

/// The valid points of `cloud` in Morton order, as input indices.
///
/// Complexity: O(N log N), parallel; ties broken by input index (deterministic).
pub fn morton_order(cloud: &PointCloud) -> Vec<u32> {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for (p, _) in cloud.xyz.iter().zip(&cloud.valid).filter(|(_, &v)| v) {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max);
    let inv = if extent > 0.0 { 1.0 / extent } else { 0.0 };
    let mut keyed: Vec<(u64, u32)> = (0..cloud.len())
        .into_par_iter()
        .with_min_len(1 << 14)
        .filter(|&i| cloud.valid[i])
        .map(|i| (math::morton(cloud.xyz[i], lo, inv), i as u32))
        .collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Builds the fine graph and per-point geometry of `cloud`.
///
/// # Parameters
/// `config` must be validated (k ≥ 3, geom_k ≥ 3) and its graph mode resolved by
/// [`resolve_graph`]; an unresolved `Auto` is resolved here.
///
/// # Complexity
/// O(N k_max log N) for the k-NN search (k_max = max(k, geom_k)), O(N k²) for the union;
/// memory O(N k) (neighbour lists beyond k are consumed block by block).
pub fn features(cloud: &PointCloud, config: &FeaturesConfig, progress: &dyn Progress) -> Features {
    features_with(cloud, config, progress, false)
}

/// [`features`], plus the [`AngleTable`](crate::similarity::AngleTable) that [`segment`]'s
/// similarity reads, made beside the orientation's sequential part (where the normals are
/// propagated; `None` otherwise). The same features to the bit.
pub fn features_for_segment(
    cloud: &PointCloud,
    config: &FeaturesConfig,
    progress: &dyn Progress,
) -> Features {
    features_with(cloud, config, progress, true)
}

fn features_with(
    cloud: &PointCloud,
    config: &FeaturesConfig,
    progress: &dyn Progress,
    want_angles: bool,
) -> Features {
    let mut laps = Laps::start();
    let mode = resolve_graph(cloud, config.graph).unwrap_or(GraphMode::Knn);
    let order = morton_order(cloud);
    let xyz: Vec<Vec3> = order.par_iter().map(|&i| cloud.xyz[i as usize]).collect();
    let orient: Option<Vec<Vec3>> = cloud
        .normals
        .as_ref()
        .map(|n| order.par_iter().map(|&i| n[i as usize]).collect());
    laps.lap("sort");
    let n = xyz.len();
    let mut scale: Option<ScaleReport> = None;
    // The k_geom used (k-NN graphs; 0 for meshes).
    let mut geom_k = 0;
    let mut angles = None;
    let (graph, geometry, mesh_diag, median_spacing) = match mode {
        GraphMode::Mesh => {
            let mut rank = vec![u32::MAX; cloud.len()];
            for (s, &i) in order.iter().enumerate() {
                rank[i as usize] = s as u32;
            }
            let tris: Vec<[u32; 3]> = cloud
                .triangles
                .as_deref()
                .unwrap_or(&[])
                .iter()
                .map(|t| t.map(|v| rank[v as usize]))
                .filter(|t| t.iter().all(|&v| v != u32::MAX))
                .collect();
            let dropped = cloud.triangles.as_ref().map_or(0, |t| t.len()) - tris.len();
            progress.start("mesh graph", 1);
            let (graph, mut diag) = graph::mesh::cotangent_graph(&xyz, &tris);
            diag.degenerate_triangles += dropped + cloud.degenerate_faces;
            laps.lap("graph");
            let geometry = geometry::mesh::estimate(&xyz, &tris, &graph, orient.as_deref());
            progress.finish();
            laps.lap("geometry");
            (graph, geometry, Some(diag), None)
        }
        _ => {
            let index = KnnIndex::build(&xyz);
            laps.lap("index");
            let k = config.k;
            // Measured with a fixed k_geom too: `segment`'s boundary refit reads σ̂ and h̄² from
            // it, and the report says what `auto` would choose. The refit read them from the
            // graph's own rows before, whose σ̂ is the 20-nearest one, low on dense noisy scans:
            // with `--geom-k 160` or `--k 15` on three issue-4 scenes at 400k–1M points and 0.3%
            // noise it now scores 0.002–0.009 ARI higher.
            let radius = config.feature_radius.unwrap_or_else(|| {
                let [lo, hi] = cloud.bounds.unwrap_or_default();
                let d: f64 = (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum();
                d.sqrt() * FEATURE_RADIUS_OF_DIAGONAL
            });
            let measured = choose_geom_k(&xyz, &index, radius, k);
            scale = Some(measured);
            laps.lap("scale");
            let (kg, hops) = if config.geom_k_auto {
                (measured.geom_k, measured.hops)
            } else {
                (config.geom_k, 0)
            };
            geom_k = kg;
            // With hops, the query serves the graph alone.
            let kmax = if hops > 0 { k } else { k.max(kg) };
            let mut knn = vec![u32::MAX; n * k];
            let mut normals = vec![[0.0f32; 3]; n];
            let mut curvature = vec![0.0f32; n];
            let mut nearest = vec![0.0f32; n];
            progress.start("neighbours and geometry", n as u64);
            index.knn_blocks(&xyz, kmax, |block| {
                let s = block.start;
                let e = s + block.len;
                knn[s * k..e * k]
                    .par_chunks_mut(k)
                    .zip(normals[s..e].par_iter_mut())
                    .zip(curvature[s..e].par_iter_mut())
                    .zip(nearest[s..e].par_iter_mut())
                    .enumerate()
                    .with_min_len(512)
                    .for_each(|(r, (((row, nrm), curv), near))| {
                        let (idx, d2) = block.row(r);
                        let take = idx.len().min(k);
                        row[..take].copy_from_slice(&idx[..take]);
                        *near = d2.first().map_or(f32::NAN, |d| d.sqrt());
                        if hops == 0 {
                            let g = geometry::points::estimate(
                                &xyz,
                                s + r,
                                &idx[..idx.len().min(kg)],
                                orient.as_ref().map(|o| o[s + r]),
                            );
                            *nrm = g.normal;
                            *curv = g.curvature;
                        }
                    });
                progress.advance(block.len as u64);
            });
            progress.finish();
            drop(index);
            laps.lap("neighbours+geometry");
            let graph = graph::knn::symmetric_union(n, k, &knn);
            drop(knn);
            laps.lap("graph");
            if hops > 0 {
                progress.start("geometry (graph hops)", 1);
                (normals, curvature) =
                    geometry::points::from_graph_hops(&xyz, &graph, hops, orient.as_deref());
                progress.finish();
                laps.lap("geometry hops");
            }
            let mut spacing: Vec<f32> = nearest.into_iter().filter(|d| d.is_finite()).collect();
            let median = if spacing.is_empty() {
                None
            } else {
                let m = spacing.len() / 2;
                let (_, v, _) = spacing.select_nth_unstable_by(m, f32::total_cmp);
                Some(*v as f64)
            };
            drop(spacing);
            let propagated = orient.is_none() && config.orient;
            if propagated {
                progress.start("orienting normals", 1);
                // The voxels' size; measured against the 90th percentile (closing the surface
                // where a falloff makes it sparse): issue-4 grid mean ARI 0.865 against 0.853,
                // mean worst 0.686 against 0.737, held-out 0.940 / 0.779 against 0.902 / 0.646.
                let spacing = median.unwrap_or(0.0) as f32;
                let noise = measured.noise as f32;
                let side = |unoriented: &[Vec3], curvature: &[f32]| {
                    want_angles
                        .then(|| crate::similarity::angle_table(&graph, unoriented, curvature))
                };
                (_, angles) = geometry::orient::propagate_beside(
                    &xyz,
                    &graph,
                    &mut normals,
                    &mut curvature,
                    spacing,
                    noise,
                    side,
                );
                progress.finish();
                laps.lap("orient");
            }
            let degenerate = normals.iter().filter(|v| v[0].is_nan()).count();
            (
                graph,
                Geometry {
                    normals,
                    curvature,
                    area: None,
                    oriented: orient.is_some() || propagated,
                    degenerate,
                },
                None,
                median,
            )
        }
    };
    let report = FeaturesReport {
        input_points: cloud.len(),
        valid_points: n,
        invalid_points: cloud.len() - n,
        graph: graph_report(&graph, mode, mesh_diag),
        degenerate_neighbourhoods: geometry.degenerate,
        median_spacing,
        normal_orientation: match (mode, orient.is_some()) {
            (_, true) => "input normals",
            (GraphMode::Mesh, false) => "mesh winding",
            _ if geometry.oriented => "propagated",
            _ => "unoriented",
        },
        geom_k,
        scale,
        timings: laps.timings,
    };
    Features {
        order,
        xyz,
        graph,
        geometry,
        report,
        angles,
    }
}

fn graph_report(
    g: &NeighborGraph,
    mode: GraphMode,
    mesh: Option<graph::mesh::MeshDiagnostics>,
) -> GraphReport {
    let n = g.len();
    let mut degrees: Vec<usize> = (0..n).map(|i| g.degree(i)).collect();
    degrees.sort_unstable();
    GraphReport {
        kind: if mode == GraphMode::Mesh {
            "mesh"
        } else {
            "knn"
        },
        nodes: n,
        edges: g.edge_count(),
        degree_min: degrees.first().copied().unwrap_or(0),
        degree_median: degrees.get(n / 2).copied().unwrap_or(0),
        degree_mean: if n > 0 {
            g.targets.len() as f64 / n as f64
        } else {
            0.0
        },
        degree_max: degrees.last().copied().unwrap_or(0),
        isolated: degrees.iter().take_while(|&&d| d == 0).count(),
        mesh,
    }
}

/// Maps a per-sorted-point column back to input order; invalid points get `missing`.
pub fn to_input_order<T: Copy>(
    features: &Features,
    n: usize,
    missing: T,
    value: impl Fn(usize) -> T,
) -> Vec<T> {
    let mut out = vec![missing; n];
    for (s, &i) in features.order.iter().enumerate() {
        out[i as usize] = value(s);
    }
    out
}

/// The columns `features` adds to the output, in input order: `nx ny nz curvature`.
pub fn feature_columns(features: &Features, n: usize) -> Vec<(String, Column)> {
    let g = &features.geometry;
    vec![
        (
            "nx".into(),
            Column::F32(to_input_order(features, n, f32::NAN, |s| g.normals[s][0])),
        ),
        (
            "ny".into(),
            Column::F32(to_input_order(features, n, f32::NAN, |s| g.normals[s][1])),
        ),
        (
            "nz".into(),
            Column::F32(to_input_order(features, n, f32::NAN, |s| g.normals[s][2])),
        ),
        (
            "curvature".into(),
            Column::F32(to_input_order(features, n, f32::NAN, |s| g.curvature[s])),
        ),
    ]
}

/// The median distance from each valid point to its nearest other point, in absolute units.
pub fn median_spacing(cloud: &PointCloud) -> Option<f64> {
    let order = morton_order(cloud);
    let xyz: Vec<Vec3> = order.iter().map(|&i| cloud.xyz[i as usize]).collect();
    let index = KnnIndex::build(&xyz);
    let mut d = Vec::with_capacity(xyz.len());
    index.knn_blocks(&xyz, 1, |b| {
        d.extend((0..b.len).filter_map(|r| b.row(r).1.first().map(|x| x.sqrt())));
    });
    if d.is_empty() {
        return None;
    }
    let m = d.len() / 2;
    let (_, v, _) = d.select_nth_unstable_by(m, f32::total_cmp);
    Some(*v as f64)
}

/// Parameters of `segment`; every default lives in its parts (ALGORITHM.md §9).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SegmentConfig {
    /// Graph and geometry.
    pub features: FeaturesConfig,
    /// A point set's level-0 areas (`--point-area`; the CLI counts points with `--planar`).
    pub point_area: crate::aggregate::area::PointArea,
    /// ω's α, η, λ.
    pub similarity: crate::similarity::SimilarityParams,
    /// Coarsening and rescale.
    pub pyramid: crate::aggregate::PyramidConfig,
    /// Whether salient aggregates stay seeds (by the detection rule below); overrides
    /// `pyramid.coarsen.keep_salient`.
    pub seeds: crate::aggregate::coarsen::SeedRule,
    /// Detection rule and area window.
    pub detect: crate::extract::detect::DetectParams,
    /// δ1, sweeps, relaxation rule.
    pub refine: crate::extract::refine::RefineParams,
    /// How the points no feature claims are labelled.
    pub rest: crate::extract::partition::Rest,
    /// With [`Rest::Aggregates`](crate::extract::partition::Rest): the level whose aggregates
    /// label the points no feature claims (`None`: the top level); with `Rest::Planes`, the
    /// level they start from (`None`: the coarsest level with at least 1/s1 aggregates).
    pub partition_level: Option<usize>,
    /// With `Rest::Connected` and `Rest::Planes`: how the label boundaries are moved onto the
    /// creases.
    pub snap: crate::extract::partition::Snap,
    /// With `Rest::Connected` on point sets with oriented normals: how the label boundaries are
    /// moved onto the surfaces their points lie on (`extract::refit`), after `snap`.
    pub refit: crate::extract::refit::Refit,
    /// With `Rest::Planes`: when two neighbouring segments are one plane.
    pub planes: crate::extract::planes::PlaneMerge,
    /// Levels to write as `level_<m>` partitions.
    pub output_levels: Vec<usize>,
}

/// One refined feature, as reported.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FeatureReport {
    /// Its id (the `feature` column's value).
    pub id: usize,
    /// The level it was detected at.
    pub level: usize,
    /// Γ.
    pub gamma: f64,
    /// Γᶜ.
    pub contrast: f64,
    /// The aggregate's area fraction.
    pub area: f64,
    /// The refined mask's area fraction.
    pub mask_area: f64,
    /// Points in the refined mask.
    pub points: usize,
    /// Mask centroid (absolute coordinates).
    pub centroid: [f64; 3],
    /// Mask bounds (absolute coordinates).
    pub bbox: [[f64; 3]; 2],
}

/// What [`crate::extract::refit::refit_boundaries`] measured and did.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct RefitReport {
    /// σ̂, the noise its distances are counted in (absolute units).
    pub noise: f64,
    /// The point spacing h̄ its radius is counted in (absolute units).
    pub spacing: f64,
    /// Points moved to another label.
    pub moved: usize,
}

/// The result of `segment`.
#[derive(Debug)]
pub struct Segmentation {
    /// Geometry and its report (its graph became the pyramid's level 0 and is empty here).
    pub features: Features,
    /// Per level: nodes, ratio, degree, seconds.
    pub levels: Vec<crate::aggregate::LevelReport>,
    /// The refined salient features.
    pub detected: Vec<FeatureReport>,
    /// Per fine (sorted) node: feature id or −1.
    pub feature: Vec<i32>,
    /// Per fine (sorted) node: partition label.
    pub label: Vec<i32>,
    /// Requested `level_<m>` partitions (per sorted node).
    pub level_labels: Vec<(usize, Vec<i32>)>,
    /// Each detected feature's refined mask (sorted nodes with u > δ2), aligned with `detected`.
    pub masks: Vec<Vec<u32>>,
    /// The detection rule as applied (τ_Γ scaled to the fine graph's degree).
    pub detect: crate::extract::detect::DetectParams,
    /// The coupling rescale as applied (without fC where the normals are unoriented).
    pub rescale: crate::aggregate::stats::Rescale,
    /// With `Rest::Planes`: the level the merge started from and what it did.
    pub plane_merge: Option<crate::extract::planes::PlaneMergeReport>,
    /// What the boundary refit measured and did (`None` when it did not run).
    pub refit: Option<RefitReport>,
    /// Seconds per stage of the hierarchy.
    pub timings: Vec<Timing>,
    /// How the level-0 areas were chosen.
    pub point_area: crate::aggregate::area::PointAreaReport,
}

/// Drops the found features that `drop` marks, and their masks (kept in step with them), and
/// numbers the rest from 0 again.
fn drop_features(
    found: &mut Vec<crate::extract::partition::Feature>,
    masks: &mut Vec<Vec<u32>>,
    drop: &[bool],
) {
    let mut marked = drop.iter();
    found.retain(|_| !marked.next().is_some_and(|&d| d));
    let mut marked = drop.iter();
    masks.retain(|_| !marked.next().is_some_and(|&d| d));
    for (id, f) in found.iter_mut().enumerate() {
        f.id = id;
    }
}

/// Runs the whole method: features, ω, pyramid, detection, refinement, partition.
///
/// # Complexity
/// Linear in N for bounded degrees (the pyramid's levels shrink geometrically; refinement costs
/// the detected features' supports times the levels).
pub fn segment(
    cloud: &PointCloud,
    config: &SegmentConfig,
    progress: &dyn Progress,
) -> Segmentation {
    use crate::aggregate::coarsen::SeedRule;
    use crate::aggregate::{fine_level, Pyramid};
    use crate::extract::{detect, partition, refine};
    let mut features = features_for_segment(cloud, &config.features, progress);
    let mut laps = Laps::start();
    progress.start("hierarchy", 1);
    let weights = crate::similarity::edge_weights_with(
        &features.graph,
        &features.geometry,
        &config.similarity,
        features.angles.take(),
    );
    // Level 0 is the fine graph itself: `Segmentation::features.graph` is left empty.
    let graph = std::mem::take(&mut features.graph);
    let xyz = std::mem::take(&mut features.xyz);
    // Meshes carry vertex areas; a point set's come from `--point-area`.
    let (point_area, point_area_report) = if features.geometry.area.is_some() {
        (
            Vec::new(),
            crate::aggregate::area::PointAreaReport {
                asked: config.point_area,
                used: "mesh",
                spread: None,
            },
        )
    } else {
        crate::aggregate::area::point_areas(
            &graph,
            &xyz,
            &features.geometry.normals,
            config.point_area,
        )
    };
    let mut fine = fine_level(graph, weights, &features.geometry, xyz);
    if !point_area.is_empty() {
        fine.area = point_area;
    }
    if config.pyramid.rescale.needs_planar() {
        // Moved, not copied, like the positions; both come back after the partition.
        fine.fine_normals = std::mem::take(&mut features.geometry.normals);
    }
    laps.lap("similarity");
    // τ_Γ is calibrated for the 20-NN graph's degree; other graphs (meshes) get it rescaled.
    let degree = fine.mean_degree();
    let detect_params = detect::DetectParams {
        rule: config.detect.rule.for_degree(degree),
        concave_above: config
            .detect
            .concave_above
            .map(|g| g * detect::degree_scale(degree)),
        concave_large: config
            .detect
            .concave_large
            .map(|(a, g)| (a, g * detect::degree_scale(degree))),
        ..config.detect
    };
    let mut pyramid_config = config.pyramid.clone();
    // fC reads the mean of the normals themselves: without an orientation it is noise.
    if !features.geometry.oriented {
        pyramid_config.rescale = pyramid_config.rescale.without_concavity();
    }
    let rescale_applied = pyramid_config.rescale.clone();
    pyramid_config.coarsen.keep_salient = match config.seeds {
        SeedRule::Coupling => None,
        SeedRule::Salient => Some(detect_params.salient_seeds()),
    };
    let mut pyramid = Pyramid::build_from(fine, &pyramid_config);
    laps.lap("pyramid");
    let candidates = detect::detect(&pyramid, &detect_params);
    let total = pyramid.levels[0].total_area();
    let delta2 = 1.0 - config.refine.delta;
    let wanted: Vec<(usize, u32)> = candidates.iter().map(|c| (c.level, c.node)).collect();
    let refined: Vec<(detect::Candidate, Vec<(u32, f64)>)> = candidates
        .iter()
        .copied()
        .zip(refine::refine_all(&pyramid, &wanted, &config.refine))
        .collect();
    // The normals, wherever the pyramid left them (it moves them in when a factor reads them).
    let normals = if features.geometry.normals.is_empty() {
        &pyramid.levels[0].fine_normals[..]
    } else {
        &features.geometry.normals[..]
    };
    let gated = |c: &detect::Candidate| detect_params.gated(c.saliency.gamma, c.area_fraction);
    // Each refined mask and its area fraction; the area window is checked on it too (§2.7).
    let masks: Vec<(Vec<u32>, f64)> = refined
        .iter()
        .map(|(_, indicator)| {
            let mask = partition::mask_of(indicator, delta2);
            let area: f64 = mask
                .iter()
                .map(|&i| pyramid.levels[0].area_at(i as usize))
                .sum();
            (mask, area / total)
        })
        .collect();
    let in_window = |f: f64| detect_params.mask_in_window(f);
    // The masks of the parts found below the gate, for the containment test below.
    let plain: Vec<Vec<u32>> = refined
        .iter()
        .zip(&masks)
        .filter(|((c, _), (_, f))| !gated(c) && in_window(*f))
        .map(|(_, (m, _))| m.clone())
        .collect();
    let oriented = features.geometry.oriented.then_some(normals);
    let mut found = Vec::new();
    let mut found_masks = Vec::new();
    // Per found feature: whether only its grown boundary passed the bend test.
    let mut grown_only = Vec::new();
    for ((c, indicator), (mask_nodes, mask)) in refined.into_iter().zip(masks) {
        if !in_window(mask) {
            continue;
        }
        // Above the gate, only a part whose boundary bends concavely (ALGORITHM.md's minima rule)
        // is kept: noise raises a true part's Γ, and a box's face can reach the same Γ and Γᶜ,
        // but it is bounded by convex creases. Nor one that holds a part found below the gate:
        // that is the part with some of the ground around it, and the ground's boundary against
        // the neighbouring parts' feet bends concavely too. Nor a flat piece, whose normals all
        // point one way (`DetectParams::flat`): a stretch of ground between parts' feet. The
        // bend is read where the mask ends or, failing that, one ring of neighbours out
        // (`DetectParams::concave_boundary`).
        let concave = if gated(&c) {
            let concave = detect_params.concave_boundary(
                &pyramid.levels[0],
                &mask_nodes,
                oriented,
                c.saliency.gamma,
            );
            let flat = || {
                detect_params.flat.is_some_and(|r| {
                    oriented.is_some_and(|n| detect::resultant(&mask_nodes, n) >= r)
                })
            };
            if concave.is_none() || detect::holds_any(&mask_nodes, &plain) || flat() {
                continue;
            }
            concave
        } else {
            None
        };
        grown_only.push(concave == Some(detect::Concave::Grown));
        found_masks.push(mask_nodes);
        found.push(partition::Feature {
            id: found.len(),
            level: c.level,
            node: c.node,
            saliency: c.saliency,
            area_fraction: c.area_fraction,
            mask_fraction: mask,
            indicator,
        });
    }
    // A feature found by its grown boundary alone inside another is that one again.
    let again = detect::again_in_others(&grown_only, &found_masks);
    drop_features(&mut found, &mut found_masks, &again);
    // Faces of a more salient feature go back to it (`detect::faces_of_others`).
    if let Some(ratio) = detect_params.faces {
        let gammas: Vec<f64> = found.iter().map(|f| f.saliency.gamma).collect();
        let faces = detect::faces_of_others(
            ratio,
            &gammas,
            &found_masks,
            &pyramid.levels[0],
            oriented,
            detect_params.concave_share,
        );
        drop_features(&mut found, &mut found_masks, &faces);
    }
    laps.lap("detect+refine");
    // `label` with connected rest pieces or planes reads the fine graph, the couplings' last
    // use; the other outputs need P only.
    let mut plane_merge = None;
    let graph_label = match config.rest {
        partition::Rest::Aggregates => None,
        partition::Rest::Connected => {
            let l0 = &pyramid.levels[0];
            let snap = (config.snap.sweeps > 0).then_some((normals, config.snap));
            Some(partition::labels_connected(
                &found,
                delta2,
                (&l0.coupling.offsets[..], &l0.coupling.cols[..]),
                |i| l0.area_at(i),
                config.detect.min_area * total,
                snap,
            ))
        }
        partition::Rest::Planes => {
            // Each aggregate of the starting level is smaller than the smallest part on average;
            // an input of fewer than 1/s1 points starts from the top level (one aggregate).
            let level = config.partition_level.map_or_else(
                || {
                    (0..=pyramid.top())
                        .rev()
                        .find(|&m| pyramid.levels[m].len() as f64 * config.detect.min_area >= 1.0)
                        .unwrap_or(pyramid.top())
                },
                |m| m.min(pyramid.top()),
            );
            let l0 = &pyramid.levels[0];
            let aggregate = pyramid.hard_assignment(level);
            let claimed = partition::labels(l0.len(), &found, delta2, &aggregate);
            let (label, report) = crate::extract::planes::partition(
                &claimed,
                &aggregate,
                (&l0.coupling.offsets[..], &l0.coupling.cols[..]),
                &l0.centroid,
                |i| l0.area_at(i),
                &config.planes,
                crate::extract::planes::SLIVER_OF_S1 * config.detect.min_area * total,
            );
            plane_merge = Some(crate::extract::planes::PlaneMergeReport { level, ..report });
            if config.snap.sweeps > 0 {
                let mut snapped: Vec<u64> = label.iter().map(|&l| l as u64).collect();
                partition::snap_boundaries(
                    &mut snapped,
                    (&l0.coupling.offsets[..], &l0.coupling.cols[..]),
                    normals,
                    config.snap,
                );
                Some(partition::densify(snapped))
            } else {
                Some(label)
            }
        }
    };
    laps.lap("label");
    // Then the boundaries onto the surfaces, on point sets with oriented normals: a mesh's rows
    // are its edges, not the k nearest the scale reads, and a move needs the side a surface faces.
    let mut refit = None;
    let graph_label = match graph_label {
        Some(label)
            if config.rest == partition::Rest::Connected
                && config.refit.sweeps > 0
                && features.report.graph.mesh.is_none()
                && features.geometry.oriented
                && label.iter().any(|&l| l != label[0]) =>
        {
            let l0 = &pyramid.levels[0];
            let graph = (&l0.coupling.offsets[..], &l0.coupling.cols[..]);
            // The scale `features` measured (`choose_geom_k`, at any k and k_geom): h̄² from the
            // 20 nearest, σ̂ from them or, where they follow the noise, from more.
            let scale = features.report.scale.map(|s| crate::extract::refit::Scale {
                noise: s.noise,
                area_per_point: s.area_per_point,
            });
            match scale {
                Some(scale) => {
                    let mut moved_labels: Vec<u64> = label.iter().map(|&l| l as u64).collect();
                    let moved = crate::extract::refit::refit_boundaries(
                        &mut moved_labels,
                        graph,
                        &l0.centroid,
                        normals,
                        scale,
                        config.refit,
                    );
                    refit = Some(RefitReport {
                        noise: scale.noise,
                        spacing: scale.area_per_point.sqrt(),
                        moved,
                    });
                    Some(partition::densify(moved_labels))
                }
                None => Some(label),
            }
        }
        other => other,
    };
    laps.lap("refit");
    pyramid.drop_couplings();
    features.xyz = std::mem::take(&mut pyramid.levels[0].centroid);
    if features.geometry.normals.is_empty() {
        features.geometry.normals = std::mem::take(&mut pyramid.levels[0].fine_normals);
    }
    let n = features.xyz.len();
    let m = config
        .partition_level
        .unwrap_or(pyramid.top())
        .min(pyramid.top());
    let feature = partition::feature_of(n, &found, delta2);
    let label = match graph_label {
        Some(l) => l,
        None => partition::labels(n, &found, delta2, &pyramid.hard_assignment(m)),
    };
    let level_labels = config
        .output_levels
        .iter()
        .filter(|&&l| l <= pyramid.top())
        .map(|&l| {
            (
                l,
                pyramid
                    .hard_assignment(l)
                    .into_iter()
                    .map(|x| x as i32)
                    .collect(),
            )
        })
        .collect();
    laps.lap("partition");
    progress.finish();
    let detected = found
        .iter()
        .map(|f| {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            let mut c = [0.0f64; 3];
            let mut points = 0usize;
            for &(i, u) in &f.indicator {
                if u <= delta2 {
                    continue;
                }
                points += 1;
                let p = features.xyz[i as usize];
                for a in 0..3 {
                    let x = cloud.origin[a] + p[a] as f64;
                    lo[a] = lo[a].min(x);
                    hi[a] = hi[a].max(x);
                    c[a] += x;
                }
            }
            let inv = 1.0 / points.max(1) as f64;
            FeatureReport {
                id: f.id,
                level: f.level,
                gamma: f.saliency.gamma,
                contrast: f.saliency.contrast,
                area: f.area_fraction,
                mask_area: f.mask_fraction,
                points,
                centroid: [c[0] * inv, c[1] * inv, c[2] * inv],
                bbox: [lo, hi],
            }
        })
        .collect();
    Segmentation {
        features,
        levels: pyramid.reports.clone(),
        detected,
        masks: found_masks,
        feature,
        label,
        level_labels,
        detect: detect_params,
        rescale: rescale_applied,
        plane_merge,
        refit,
        timings: laps.timings,
        point_area: point_area_report,
    }
}

/// Maps a per-sorted-point integer column back to input order; invalid points get −1.
pub fn int_to_input_order(features: &Features, n: usize, value: &[i32]) -> Vec<i32> {
    to_input_order(features, n, -1, |s| value[s])
}

/// The columns `segment` adds, in input order: `nx ny nz curvature feature label level_<m>…`.
pub fn segment_columns(seg: &Segmentation, n: usize) -> Vec<(String, Column)> {
    let mut cols = feature_columns(&seg.features, n);
    cols.push((
        "feature".into(),
        Column::I32(int_to_input_order(&seg.features, n, &seg.feature)),
    ));
    cols.push((
        "label".into(),
        Column::I32(int_to_input_order(&seg.features, n, &seg.label)),
    ));
    for (m, l) in &seg.level_labels {
        cols.push((
            format!("level_{m}"),
            Column::I32(int_to_input_order(&seg.features, n, l)),
        ));
    }
    cols
}
