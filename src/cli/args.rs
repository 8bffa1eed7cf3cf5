//! Command-line arguments (clap derive). No logic: validation and defaults are in `config`.

use crate::aggregate::coarsen::INTERP_MAX as INTERP_MAX_DEFAULT;
use crate::extract::partition::{SNAP_NU as SNAP_NU_DEFAULT, SNAP_SWEEPS as SNAP_SWEEPS_DEFAULT};
use crate::extract::refit::{
    REFIT_BEYOND as REFIT_BEYOND_DEFAULT, REFIT_RADIUS as REFIT_RADIUS_DEFAULT,
    REFIT_SWEEPS as REFIT_SWEEPS_DEFAULT, REFIT_WITHIN as REFIT_WITHIN_DEFAULT,
};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Segment raw 3D scans into meaningful parts by hierarchical aggregation (Xiao, Fu, Tai).
///
/// Reads PLY (ascii or binary, points or meshes) and LAS/LAZ; writes every input point, in input
/// order, with every property it carried, plus what hagg computed.
#[derive(Debug, Parser)]
#[command(name = "hagg", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Worker threads (0 = one per core). Output is identical for any value.
    #[arg(long, global = true, default_value_t = 0, value_name = "N")]
    pub threads: usize,
    /// Do not show progress bars on stderr.
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

/// hagg's commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Describe a file: format, point count, properties, faces, bounding box, origin, median
    /// point spacing (and for LAS: version, point format, scale, offset, CRS).
    Info(InfoArgs),
    /// Compute the neighbourhood graph and per-point geometry, and write every input point with
    /// `nx ny nz curvature` added.
    ///
    /// Every input point is written, in input order, with every property it had (a property
    /// already called nx, ny, nz or curvature is kept as `<name>_input`). Added, as float32:
    /// nx ny nz, the unit normal (covariance of the --geom-k neighbourhood; for meshes the
    /// area-weighted face normals), oriented by the input's normals when it has them, by
    /// propagation over the graph otherwise (--orient none: unoriented); curvature, signed: for point sets the mean curvature H in 1/length (1/R on a
    /// sphere of radius R), for meshes the paper's ±|δ| in length units; positive where the
    /// surface is convex along the written normal. Points whose coordinates are not finite, or
    /// whose neighbourhood defines no plane, get NaN.
    Features(FeaturesArgs),
    /// Write a seeded synthetic surface (for benchmarks and experiments).
    Generate(GenerateArgs),
    /// Segment a scan or mesh into parts by hierarchical aggregation (Xiao, Fu, Tai): every input
    /// point is written with `nx ny nz curvature feature label` (and `level_<m>` with --levels).
    ///
    /// feature: the salient part (refined to the finest level) the point belongs to, -1 for none;
    /// parts may be found at several levels and overlap, the point takes the one it belongs to
    /// most. label: a partition of all valid points: the salient parts, most salient first, then
    /// what no part claims, as connected pieces (see --rest); ids ordered by decreasing size.
    Segment(Box<SegmentArgs>),
    /// Compare a segmentation with ground truth carried as a property of another file with the
    /// same points in the same order: adjusted Rand index, per-part best IoU, purity, coverage.
    Score(ScoreArgs),
    /// Draw a cloud or a segmentation to PNG: orthographic views fitted to the cloud, splats sized
    /// from the point spacing, shaded from normals when the file has them (eye-dome lighting
    /// otherwise), coloured by any property.
    Render(RenderArgs),
}

/// `hagg info`.
#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// The file to describe (.ply, .las, .laz; detected from its content).
    pub input: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Which fine graph to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GraphArg {
    /// The mesh's edges when the input has faces, the k-NN graph otherwise.
    Auto,
    /// The symmetric k-nearest-neighbour graph, even for meshes.
    Knn,
    /// The mesh's edges with cotangent weights (the paper's original path); needs faces.
    Mesh,
}

/// How normals without an input orientation are oriented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrientArg {
    /// Consistently: each closed object outward from its own enclosed volume (found by flooding
    /// a voxel grid from outside), the rest along a spanning tree of the most parallel normals,
    /// each piece with no enclosed volume turned to point away from its centre (an open sheet
    /// facing mostly up or down, such as terrain, up).
    Propagate,
    /// Not at all: PCA normals keep arbitrary signs, and convexity is compared edge by edge
    /// (ALGORITHM.md §5.2).
    None,
}

/// How a point set's points are weighed as area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PointAreaArg {
    /// From the local spacing where the density varies (a scan's density falling with range),
    /// else one per point.
    Auto,
    /// One per point, however dense the sampling (the paper's point count).
    Count,
    /// From the local spacing always: each point weighs the surface area it samples.
    Spacing,
}

/// `hagg features`.
#[derive(Debug, clap::Args)]
pub struct FeaturesArgs {
    /// The scan or mesh to read (.ply, .las, .laz; detected from its content).
    pub input: PathBuf,
    /// Where to write the result: PLY (binary unless --ascii), or LAS/LAZ when the name ends in
    /// .las/.laz (LAS input only: its point format, header and VLRs are kept and the new fields
    /// added as extra bytes). Written to a temporary file, then renamed; never the input itself.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Neighbours per point in the graph (the paper's k; 15–25 is typical). Larger k joins
    /// more of the surface into each point's neighbourhood and slows everything linearly.
    #[arg(long, default_value_t = 20, value_name = "K")]
    pub k: usize,
    /// Neighbours used to estimate normals, curvature and convexity (k_geom ≥ 3), or `auto` (the
    /// default) to choose them from the data: enough that the curvature of a part of
    /// --feature-radius stands above the measured noise at the measured point spacing
    /// (ALGORITHM.md §13; 20–500, written to the report's `scale`; the noise is measured over 80
    /// or 320 neighbours where the 20 nearest are too few to tell it from the surface). Up to 40
    /// they are the nearest neighbours; beyond, the points within ⌈√(k_geom/k)⌉ steps of the
    /// graph (weighted by the paths that reach them), which costs less than a larger query. A
    /// number K always means the K nearest; the report's `scale` still says what `auto` would
    /// choose, and `segment`'s boundary refit (--refit-sweeps) reads the noise measured there.
    /// Larger neighbourhoods smooth noise away but blur thin parts and sharp edges; separate
    /// from --k.
    #[arg(long, default_value = "auto", value_name = "K|auto", value_parser = parse_geom_k)]
    pub geom_k: GeomK,
    /// With --geom-k auto: the radius of the smallest rounded part that must stand out, in the
    /// input's units (default: a sixth of the bounding box's diagonal).
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub feature_radius: Option<f64>,
    /// Which fine graph to build.
    #[arg(long, value_enum, default_value_t = GraphArg::Auto)]
    pub graph: GraphArg,
    /// How the normals of a point set without input normals are oriented (input normals and a
    /// mesh's winding orient them otherwise). Oriented normals are written as such, and let
    /// `segment` tell convex from concave points (--convex-tolerance) and aggregates meeting at
    /// concave joints (--concavity). Default `propagate`, but `none` for `segment --planar`
    /// (measured better on planar scenes, README).
    #[arg(long, value_enum, value_name = "HOW")]
    pub orient: Option<OrientArg>,
    /// Write PLY as ascii instead of binary little-endian.
    #[arg(long)]
    pub ascii: bool,
    /// Also write a JSON report: counts, graph degrees, timings per stage, peak memory,
    /// diagnostics.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Also draw the result to this PNG (iso view, coloured as `hagg render` would by default).
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
}

/// `--geom-k`: a neighbour count or `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomK {
    /// This many neighbours.
    Fixed(usize),
    /// Chosen from the data.
    Auto,
}

fn parse_geom_k(s: &str) -> Result<GeomK, String> {
    if s.eq_ignore_ascii_case("auto") {
        return Ok(GeomK::Auto);
    }
    s.parse::<usize>()
        .map(GeomK::Fixed)
        .map_err(|_| format!("'{s}' is neither a neighbour count nor 'auto'"))
}

/// A view for `hagg render`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ViewArg {
    /// From above, front and right, z up.
    Iso,
    /// From above (+z), looking down.
    Top,
    /// From the front (−y), z up.
    Front,
    /// From the side (+x), z up.
    Side,
}

/// `hagg render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// The cloud to draw (.ply, .las, .laz).
    pub input: PathBuf,
    /// The PNG to write.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// The property to colour by: integer properties get a categorical palette (-1 grey), floats
    /// viridis over their 2nd–98th percentiles, `rgb` the file's colours. Default: label, then
    /// feature, then rgb, then curvature, else shading only.
    #[arg(long, value_name = "PROPERTY")]
    pub color_by: Option<String>,
    /// The view, when --views is not given.
    #[arg(long, value_enum, default_value_t = ViewArg::Iso)]
    pub view: ViewArg,
    /// Several views as one sheet, e.g. iso,top,front,side (a 2x2 grid).
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    pub views: Option<Vec<ViewArg>>,
    /// Image size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1200x900", value_name = "WxH")]
    pub size: String,
}

/// Surfaces `hagg generate` can sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ShapeArg {
    /// The unit sphere.
    Sphere,
    /// The square [-1, 1]² at z = 0.
    Plane,
    /// A unit sphere with smooth bumps of height 0.1.
    BumpySphere,
    /// Scene: spheres of radius 1 and 0.6, touching (ALGORITHM.md §10 test 1a). Scenes write
    /// `part` (the primitive a point lies on) and `face` (8 × part + the primitive's face).
    Snowman,
    /// Scene: a cube with a sphere resting on it (§10 test 1b).
    SphereOnCube,
    /// Scene: a box, a sphere and an upright torus on it, a table on four thin legs beside it
    /// (8 parts).
    EightParts,
    /// Scene: a slab with six random primitives on it, chosen by --layout (7 parts).
    Layout,
    /// Scene: a city block, a slab with six box buildings of random size and height on it,
    /// chosen by --layout (7 parts; its 36 planes are the faces).
    Blocks,
}

/// Point orders `hagg generate` can write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrderArg {
    /// Random order: the hard case for k-NN caches (and what scanners' merges often look like).
    Shuffled,
    /// Sorted along the Morton curve.
    Morton,
}

/// `hagg generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// The surface to sample.
    #[arg(value_enum)]
    pub shape: ShapeArg,
    /// Where to write the points (binary PLY: x y z float, and nx ny nz with --normals).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Number of points.
    #[arg(short, long, default_value_t = 100_000)]
    pub n: usize,
    /// Standard deviation of the Gaussian noise along the normal: for shapes in units of their
    /// size (radius 1, or half-width 1 for the plane); for scenes as a fraction of the scene's
    /// bounding-box diagonal (0.001 = 0.1%).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Scenes only: LiDAR-like density falloff, the ratio of the densest to the sparsest point
    /// density over the scene, seen from a sensor beyond one end and above it (1 = uniform).
    #[arg(long, default_value_t = 1.0, value_name = "RATIO")]
    pub falloff: f64,
    /// Scenes only: which random layout `layout` draws (any integer; the same number gives the
    /// same arrangement, whatever --seed samples it).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub layout: u64,
    /// Random seed: the same seed gives the same file.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Point order in the file.
    #[arg(long, value_enum, default_value_t = OrderArg::Shuffled)]
    pub order: OrderArg,
    /// Also write the exact (noise-free, outward) normals.
    #[arg(long)]
    pub normals: bool,
    /// Rotate the result about the z axis through the origin by this many degrees (points and
    /// normals, before the point order is made): the same scene in another pose, for measuring
    /// how much a result depends on it (`ROTATE=1 scripts/sweep.sh`).
    #[arg(
        long,
        default_value_t = 0.0,
        allow_negative_numbers = true,
        value_name = "DEGREES"
    )]
    pub rotate: f64,
}

/// How the fine-level crease/curvature similarity and the hierarchy are computed (the paper's
/// parameters, ALGORITHM.md §9 defaults).
#[derive(Debug, clap::Args)]
pub struct HierarchyArgs {
    /// α: similarity scale of ω = exp(−α·deviation). Larger separates more aggressively.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub alpha: f64,
    /// η ∈ [0, 1]: weight of curvature difference against the crease (normal-angle) term.
    #[arg(long, default_value_t = 0.6, allow_negative_numbers = true)]
    pub eta: f64,
    /// λ: how strongly a normal angle across a concave crease lowers similarity.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub lambda: f64,
    /// With oriented normals on a point set: a point counts as concave only where its curvature
    /// is below −T × the median |curvature| (the noise level on scenes that are mostly smooth),
    /// so noisy flat surfaces count as convex and only concave creases cut. 0: the paper's sign
    /// test.
    #[arg(
        long,
        default_value_t = 2.0,
        allow_negative_numbers = true,
        value_name = "T"
    )]
    pub convex_tolerance: f64,
    /// ρ: sensitivity of coarse couplings to the aggregates' mean curvature difference.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rho: f64,
    /// ς: sensitivity of coarse couplings to the aggregates' curvature variance difference.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub varsigma: f64,
    /// θ ∈ (0, 1): strong-coupling threshold for seeds. Larger keeps more nodes per level.
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true)]
    pub theta: f64,
    /// m_P: each point (each aggregate, above level 0) interpolates from at most this many
    /// seeds, its strongest (ALGORITHM.md §2.3's truncation of P). Fewer make every coarse level
    /// sparser, and the hierarchy faster and smaller (3: 16% less memory at 1M points, the same
    /// mean scores on the quality sweep), but can change which large parts the top levels form
    /// (README).
    #[arg(long, default_value_t = INTERP_MAX_DEFAULT, value_name = "M")]
    pub interp_max: usize,
    /// Which aggregates become nodes of the next level: coupling (the paper's test: a part,
    /// coupled only to what surrounds it, is merged with that at the next level) or salient (also
    /// every aggregate that passes the detection rule below stays a node, so a part once formed
    /// stays apart and the rest can still form its own aggregates; with --rho-k 2 it finds more
    /// parts, but it can also leave large pieces of a plain surface that pass as parts).
    #[arg(long, value_enum, default_value_t = SeedsArg::Coupling)]
    pub seeds: SeedsArg,
    /// s1: smallest part, as a fraction of the whole surface.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub s1: f64,
    /// s2: largest part, as a fraction of the whole surface (the paper's 0.5; raise it to let a
    /// dominant part count, e.g. 0.8). Larger regions are labelled as what is left once the
    /// parts are cut out.
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub s2: f64,
    /// δ1 ∈ (0, 0.5): boundary snapping band; values below δ1 snap to 0, above 1 − δ1 to 1.
    #[arg(long, default_value_t = 0.15, allow_negative_numbers = true)]
    pub delta1: f64,
    /// Detection rule: both (Γ < --max-energy and Γᶜ < --max-contrast), gamma (the paper's
    /// energy alone) or contrast (Γᶜ alone).
    #[arg(long, value_enum, default_value_t = DetectArg::Both)]
    pub detect: DetectArg,
    /// τ_Γ: largest saliency energy Γ (boundary coupling over half the internal weight), for a
    /// fine graph of mean degree 22 (the 20-NN graph); scaled by 22 / the graph's mean degree
    /// otherwise (×3.7 on a triangle mesh). The report's `detection_applied` has the value used.
    /// Lower finds fewer parts; higher finds parts whose creases noise has blurred (the spec's
    /// 0.05 loses parts at noise 0.3% of a scene's size), and above --concave-above only those
    /// with a concave boundary. Default: 0.25; 0.05 with --planar.
    #[arg(long, allow_negative_numbers = true)]
    pub max_energy: Option<f64>,
    /// Parts with Γ above this need a concave boundary: the mean bend of the normals across the
    /// edges leaving the part must be negative (a part rests on or joins what surrounds it along
    /// a concave crease; a box's face, bounded by convex creases, is not a part). Needs oriented
    /// normals; without them such parts are dropped. Nor may such a part hold nine tenths of a
    /// part found below this Γ (that is the part with some ground around it). Scaled with the
    /// graph's degree like --max-energy; at or above --max-energy it has no effect.
    #[arg(long, default_value_t = CONCAVE_ABOVE, allow_negative_numbers = true)]
    pub concave_above: f64,
    /// Parts covering more than this fraction of the surface need the same concave boundary
    /// from Γ 0.001 on: a face of the scene (a slab's bottom, a wall, a box's side) can pass the
    /// energy test with a small Γ but meets its surroundings along convex creases only. At or
    /// above --s2 it has no effect, nor with --planar.
    #[arg(long, default_value_t = CONCAVE_LARGE, allow_negative_numbers = true, value_name = "A")]
    pub concave_large: f64,
    /// For a part that only --concave-large holds to the boundary test, the boundary also
    /// counts as concave when at least this share of its edges bend concavely, whatever their
    /// mean: where a sphere sinks into a box the normals in the wedge between them mix, and
    /// under noise the mean bend can come out positive. Above 1: the mean alone.
    #[arg(long, default_value_t = CONCAVE_SHARE, allow_negative_numbers = true, value_name = "S")]
    pub concave_share: f64,
    /// Where a part's refined boundary does not bend concavely, the boundary one ring of
    /// neighbours further out still passes when it bends concavely by more than this (a mean
    /// bend below minus this value): a refined mask can end on the inner edge of the band over
    /// which the normals smear a crease. Bends lie in [-2, 2], so 2 or more turns it off.
    #[arg(long, default_value_t = GROWN_BEND, allow_negative_numbers = true, value_name = "B")]
    pub grown_bend: f64,
    /// A part held to the boundary test (above --concave-above, or large) is refused when its
    /// normals nearly all point one way: the mean resultant length of its unit normals is at
    /// least this (1 for a flat patch, near 0 for a closed object). Such a part is a flat piece
    /// of a larger surface, a stretch of ground between other parts' feet whose boundary bends
    /// concavely where it meets them. Above 1 turns it off; off with --planar, whose parts are
    /// flat.
    #[arg(long, default_value_t = FLAT, allow_negative_numbers = true, value_name = "R")]
    pub flat: f64,
    /// A part's refined mask may cover from this share of --s1 on, when its aggregate covers
    /// --s1 itself: refinement trims a thin part's mask (a table's leg, 1.1% of its scene,
    /// often had a mask just under 1%). 1: the mask must reach --s1 too.
    #[arg(long, default_value_t = MASK_OF_S1, allow_negative_numbers = true, value_name = "F")]
    pub mask_of_s1: f64,
    /// A part nested in another this many times more salient (Γ), covering at least a quarter
    /// of it and not bounded concavely, is a face of it and goes back to it (a thin slab's top
    /// and bottom faces). 0 keeps such faces as parts; --planar, whose parts are faces, never
    /// applies it.
    #[arg(long, default_value_t = FACE_RATIO, allow_negative_numbers = true, value_name = "R")]
    pub face_ratio: f64,
    /// τ_c: largest contrast Γᶜ (mean boundary coupling over mean internal coupling). Higher
    /// keeps parts whose boundary noise has blurred (a low box at noise 0.3% of its scene's
    /// size reached Γᶜ 0.32). Default: 0.35; 0.30 with --planar.
    #[arg(long, allow_negative_numbers = true)]
    pub max_contrast: Option<f64>,
    /// Also require a part's mean boundary coupling to be below this fraction of the mean of
    /// the other boundaries at its level (e.g. 0.5). Γ and Γᶜ compare a boundary with the
    /// part's internal weight, and near the top of the hierarchy both are small for any large
    /// piece of a surface; this compares boundaries with boundaries. Off by default.
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub max_relative: Option<f64>,
    /// Coupling rescale between levels: normalized (the spec's default, φ/4), paper (the
    /// literal φ ∈ (1, 4]) or none.
    #[arg(long, value_enum, default_value_t = RescaleArg::Normalized)]
    pub rescale: RescaleArg,
    /// Which statistics rescale coarse couplings: aggregate (ALGORITHM.md §3.5: the points'
    /// mean curvature on levels 1–2 and their curvature variance from level 2 on, then from level 3 each
    /// aggregate's own normal-spread curvature and surface variation, which point noise does not
    /// reach) or curvature (the paper's: mean and variance of point curvature, fG·fQ, at every
    /// level; it stops separating parts as noise or density grows).
    #[arg(long, value_enum, default_value_t = MultiscaleArg::Aggregate)]
    pub multiscale: MultiscaleArg,
    /// With --multiscale aggregate: last level at which the point-curvature mean still compares
    /// aggregates (fG), or `all`. Default 2.
    #[arg(long, value_name = "M|all", value_parser = parse_level_or_all)]
    pub curvature_until: Option<usize>,
    /// With --multiscale aggregate: last level at which the point-curvature variance still
    /// compares aggregates (fQ, from level 2), or `all`. Default all.
    #[arg(long, value_name = "M|all", value_parser = parse_level_or_all)]
    pub variance_until: Option<usize>,
    /// With --multiscale aggregate: first level at which aggregates are compared by their own
    /// normal-spread curvature (fK) and surface variation (fr). Default 3.
    #[arg(long, value_name = "M")]
    pub shape_from: Option<usize>,
    /// With --multiscale aggregate: sensitivity ρ_K of fK to the aggregates' normal-spread
    /// curvature difference, relative to the level's mean. Default 1.
    #[arg(long, value_name = "RHO", allow_negative_numbers = true)]
    pub rho_k: Option<f64>,
    /// With --multiscale aggregate: sensitivity ν_r of fr to the aggregates' surface variation
    /// difference (0 turns fr off). Default 10.
    #[arg(long, value_name = "NU", allow_negative_numbers = true)]
    pub nu_r: Option<f64>,
    /// With --multiscale aggregate and oriented normals (input normals, a mesh's winding, or
    /// --orient propagate, the default): how strongly two aggregates that meet at a concave
    /// joint, each on the outer side of the other (a box's base on a slab, a leg under a
    /// table), are pulled apart (fC, from --shape-from on); convex and flat joints keep their
    /// coupling, so a box stays whole across its edges. 0 turns it off; it is off anyway for
    /// unoriented normals (--orient none). Default 5, but 0 with --planar (whose parts are the
    /// faces it would keep together).
    #[arg(long, value_name = "NU", allow_negative_numbers = true)]
    pub concavity: Option<f64>,
    /// With --multiscale aggregate: take the normals' noise out of the aggregates'
    /// normal-spread curvature. Noisy normals give any flat patch a spread, so without it a
    /// plane's pieces differ by their sizes and fK cuts them apart. A number Q in [0, 1]
    /// subtracts that quantile (e.g. 0.5, the median) of the spread at the first level that
    /// measures it (level 3) from every aggregate's, which also removes some real curvature on
    /// scenes curved everywhere; `children` measures how the spread grows from an aggregate's
    /// children to itself, which curvature does and noise does not. Off by default.
    #[arg(long, value_name = "Q|children", allow_negative_numbers = true)]
    pub kn_floor: Option<String>,
    /// For piecewise-planar scenes (buildings, rooms, CAD): also compare neighbouring aggregates'
    /// mean normals and how planar their union is (ALGORITHM.md §3.4), from level 2, so facets
    /// split along their edges. The paper's curvature statistics alone do not split planes.
    #[arg(long)]
    pub planar: bool,
    /// How points weigh as area (part sizes --s1 and --s2, aggregate areas): auto uses the
    /// local spacing when the density varies across the scan (the squared tangent spacing's
    /// 90th/10th percentile ratio at least 2 after one pass of neighbour averaging, as with
    /// LiDAR range falloff; uniform scans give about 1.5) and one per point otherwise; count and spacing force either. Meshes use their vertex areas. The report's
    /// `point_area` says what was used. Default: auto; count with --planar.
    #[arg(long, value_enum)]
    pub point_area: Option<PointAreaArg>,
    /// Boundary relaxation: paper (snap by the neighbours' average) or swa (assign it).
    #[arg(long, value_enum, default_value_t = RelaxArg::Paper)]
    pub relax: RelaxArg,
    /// Also write these levels' partitions as `level_<m>` properties, e.g. 6,7,9.
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub levels: Vec<usize>,
    /// How points no part claims are labelled: connected (each connected piece of what is left
    /// once the parts are cut out is one segment; pieces smaller than --s1 join their
    /// neighbour), aggregates (their aggregate at --partition-level), or planes (their
    /// aggregate at the coarsest level with at least 1/s1 aggregates, then neighbouring
    /// segments, parts included, merge while their union is a plane: see --plane-flatness and
    /// --plane-angle and --plane-growth). Default: connected; planes with --planar.
    #[arg(long, value_enum)]
    pub rest: Option<RestArg>,
    /// With --rest connected or planes: sweeps that pull the label boundaries back onto the
    /// creases. A boundary comes from curvature, which a crease raises over the whole --geom-k
    /// neighbourhood, so it often runs a few point spacings off the crease; each sweep moves
    /// every boundary point to the neighbouring label whose points' normals agree best with its
    /// own (by at most one graph edge). It can erode strips only one or two spacings wide.
    /// 0 leaves the boundaries where the refinement (and the plane merge) put them
    #[arg(long, value_name = "N", default_value_t = SNAP_SWEEPS_DEFAULT)]
    pub snap_sweeps: usize,
    /// How sharply --snap-sweeps weighs the normals: a neighbour votes exp(−ν θ) for its
    /// label, θ the angle between the two normals (radians, unoriented; must be > 0)
    #[arg(long, value_name = "NU", default_value_t = SNAP_NU_DEFAULT)]
    pub snap_nu: f64,
    /// With --rest connected, on point sets: sweeps that move label boundaries onto the surfaces
    /// the points lie on, after --snap-sweeps. Where a part meets its neighbour at a shallow
    /// angle, noise leaves the part's foot to the neighbour; near every boundary, each label's
    /// surface is fitted (a quadric, over --refit-radius), and a point moves to a neighbouring
    /// label when it lies on that label's surface (--refit-within) and outside its own
    /// (--refit-beyond), both in units of the noise the input was measured to have. Points move
    /// only within about a radius of the boundaries as the hierarchy drew them. Needs oriented
    /// normals (not with --orient none); meshes are left as they are. 0 leaves the boundaries
    /// where --snap-sweeps put them
    #[arg(long, value_name = "N", default_value_t = REFIT_SWEEPS_DEFAULT)]
    pub refit_sweeps: usize,
    /// The radius of the surface fits of --refit-sweeps, in point spacings (√ of the area per
    /// point; must be ≥ 2). Larger fits are steadier under noise but bend less with the surface
    #[arg(long, value_name = "SPACINGS", default_value_t = REFIT_RADIUS_DEFAULT)]
    pub refit_radius: f64,
    /// --refit-sweeps moves a point onto a label's surface only when it lies within this many
    /// noise standard deviations of it (> 0)
    #[arg(long, value_name = "SIGMAS", default_value_t = REFIT_WITHIN_DEFAULT)]
    pub refit_within: f64,
    /// ... and only off its own label's surface when it lies more than this many noise standard
    /// deviations outside it, on the side its normals face (> 0)
    #[arg(long, value_name = "SIGMAS", default_value_t = REFIT_BEYOND_DEFAULT)]
    pub refit_beyond: f64,
    /// With --rest aggregates: the level whose aggregates label the points no part claims
    /// (default: the top level). With --rest planes: the level the merging starts from
    /// (default: the coarsest level with at least 1/s1 aggregates; the top level if none has).
    #[arg(long, value_name = "M")]
    pub partition_level: Option<usize>,
    /// With --rest planes: two neighbouring segments merge only while their union's rms
    /// thickness is at most F times its rms width in its narrower direction (√(λ0/λ1) of its
    /// covariance). Relative to the union's size, so thick real walls (windows, recesses,
    /// noise) merge and two planes meeting at an edge do not. Default 0.2.
    #[arg(long, value_name = "F")]
    pub plane_flatness: Option<f64>,
    /// With --rest planes: and only while their plane normals differ by at most this many
    /// degrees (stops a wide wall from absorbing a narrow perpendicular ledge). Default 60.
    #[arg(long, value_name = "DEGREES")]
    pub plane_angle: Option<f64>,
    /// With --rest planes: and only while the union's rms thickness is at most G times the
    /// larger segment's (keeps the two sides of a thin plate apart). Default 3.
    #[arg(long, value_name = "G")]
    pub plane_growth: Option<f64>,
    /// With --rest planes: boundary sweeps after the merge; in each, a point on a segment's
    /// boundary moves to the neighbouring segment whose plane is nearest (0: none). Default 3.
    #[arg(long, value_name = "N")]
    pub plane_snap: Option<usize>,
}

/// A level index, or `all` (every level: `usize::MAX`).
fn parse_level_or_all(s: &str) -> Result<usize, String> {
    if s == "all" {
        Ok(usize::MAX)
    } else {
        s.parse()
            .map_err(|_| format!("`{s}` is neither a level number nor `all`"))
    }
}

/// Labels of the points no part claims.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RestArg {
    /// Connected pieces of the rest of the surface.
    Connected,
    /// Aggregates of one level of the hierarchy.
    Aggregates,
    /// Aggregates smaller than the smallest part, merged with their neighbours into planes.
    Planes,
}

/// Seed rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeedsArg {
    /// The paper's coupling test alone.
    Coupling,
    /// The coupling test, and salient aggregates stay seeds.
    Salient,
}

/// Detection rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DetectArg {
    /// Γ < τ_Γ and Γᶜ < τ_c.
    Both,
    /// Γ < τ_Γ (the paper).
    Gamma,
    /// Γᶜ < τ_c.
    Contrast,
}

/// Statistics of the coupling rescale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MultiscaleArg {
    /// fG·fQ at every level (the paper's).
    Curvature,
    /// fG on levels 1–2, fQ at every level, fK·fr from level 3 (§3.5).
    Aggregate,
}

/// Coupling rescale forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RescaleArg {
    /// φ = fG·fQ/4.
    Normalized,
    /// φ = fG·fQ.
    Paper,
    /// φ = 1.
    None,
}

/// Relaxation rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RelaxArg {
    /// The paper's snapping rule.
    Paper,
    /// SWA's weighted average.
    Swa,
}

impl HierarchyArgs {
    /// τ_Γ as given, or the default: 0.25 (with the concave-boundary test above 0.05), and the
    /// spec's 0.05 with --planar, whose normals are unoriented (τ_Γ 0.07 there: the blocks sweep
    /// the same, `building.ply` 0.792 → 0.753 on one feature whose Γ lies between them).
    pub fn max_energy(&self) -> f64 {
        self.max_energy.unwrap_or(if self.planar {
            PLANAR_MAX_ENERGY
        } else {
            MAX_ENERGY
        })
    }

    /// τ_c as given, or the default: 0.35, and 0.30 with --planar, where it was calibrated
    /// (`DetectParams::default` has the figures).
    pub fn max_contrast(&self) -> f64 {
        self.max_contrast.unwrap_or(if self.planar {
            PLANAR_MAX_CONTRAST
        } else {
            MAX_CONTRAST
        })
    }
}

/// The default τ_Γ (see [`HierarchyArgs::max_energy`]; `DetectParams::default` has the figures).
pub const MAX_ENERGY: f64 = crate::extract::detect::MAX_ENERGY;
/// The default τ_Γ with --planar.
pub const PLANAR_MAX_ENERGY: f64 = 0.05;
/// The default τ_c (see [`HierarchyArgs::max_contrast`]).
pub const MAX_CONTRAST: f64 = crate::extract::detect::MAX_CONTRAST;
/// The default τ_c with --planar: the spec's 0.30.
pub const PLANAR_MAX_CONTRAST: f64 = 0.30;
/// The default --concave-large.
pub const CONCAVE_LARGE: f64 = crate::extract::detect::CONCAVE_LARGE_AREA;
/// The default --concave-above.
pub const CONCAVE_ABOVE: f64 = crate::extract::detect::CONCAVE_ABOVE;
/// The default --concave-share.
pub const CONCAVE_SHARE: f64 = crate::extract::detect::CONCAVE_SHARE;
/// The default --grown-bend.
pub const GROWN_BEND: f64 = crate::extract::detect::GROWN_BEND;
/// The default --flat.
pub const FLAT: f64 = crate::extract::detect::FLAT_RESULTANT;
/// The default --mask-of-s1.
pub const MASK_OF_S1: f64 = crate::extract::detect::MASK_OF_S1;
/// The default --face-ratio.
pub const FACE_RATIO: f64 = crate::extract::detect::FACE_GAMMA_RATIO;

/// `hagg segment`.
#[derive(Debug, clap::Args)]
pub struct SegmentArgs {
    /// Input, output, graph and geometry options (as for `features`).
    #[command(flatten)]
    pub base: FeaturesArgs,
    /// The paper's parameters.
    #[command(flatten)]
    pub hierarchy: HierarchyArgs,
}

/// `hagg score`.
#[derive(Debug, clap::Args)]
pub struct ScoreArgs {
    /// The segmented file (hagg's output).
    pub input: PathBuf,
    /// The file carrying ground truth (same points, same order).
    #[arg(long, value_name = "FILE")]
    pub truth: PathBuf,
    /// The ground-truth property in --truth.
    #[arg(long, value_name = "NAME")]
    pub truth_property: String,
    /// The predicted property in the input.
    #[arg(long, default_value = "label", value_name = "NAME")]
    pub property: String,
    /// Truth value meaning "no ground truth" (such points are not scored), e.g. -1.
    #[arg(long, allow_negative_numbers = true, value_name = "VALUE")]
    pub ignore: Option<i64>,
    /// Also compare the input's normals with the truth file's (nx ny nz in both, e.g. from
    /// `hagg generate --normals`): how many point against the truth (inside out), overall and
    /// per part, and the median angle between them as lines.
    #[arg(long)]
    pub normals: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}
