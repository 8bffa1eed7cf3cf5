//! Command-line arguments (clap derive). No logic: validation and defaults are in `config`.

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
    /// already called nx, ny, nz or curvature is kept as <name>_input). Added, as float32:
    /// nx ny nz, the unit normal (covariance of the --geom-k nearest neighbours; for meshes the
    /// area-weighted face normals), oriented by the input's normals when it has them, unoriented
    /// otherwise; curvature, signed: for point sets the mean curvature H in 1/length (1/R on a
    /// sphere of radius R), for meshes the paper's ±|δ| in length units; positive where the
    /// surface is convex along the written normal. Points whose coordinates are not finite, or
    /// whose neighbourhood defines no plane, get NaN.
    Features(FeaturesArgs),
    /// Write a seeded synthetic surface (for benchmarks and experiments).
    Generate(GenerateArgs),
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
    /// Neighbours used to estimate normals, curvature and convexity (k_geom ≥ 3). Larger values
    /// smooth noise away but blur thin parts and sharp edges; separate from --k.
    #[arg(long, default_value_t = 40, value_name = "K")]
    pub geom_k: usize,
    /// Which fine graph to build.
    #[arg(long, value_enum, default_value_t = GraphArg::Auto)]
    pub graph: GraphArg,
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
    /// Standard deviation of the Gaussian noise along the normal, in units of the shape's size
    /// (radius 1, or half-width 1 for the plane).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Random seed: the same seed gives the same file.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Point order in the file.
    #[arg(long, value_enum, default_value_t = OrderArg::Shuffled)]
    pub order: OrderArg,
    /// Also write the exact (noise-free, outward) normals.
    #[arg(long)]
    pub normals: bool,
}
