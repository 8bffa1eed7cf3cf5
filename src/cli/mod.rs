//! The command line: parse (args), validate (config), run the pipeline, report. The only module
//! that knows clap, indicatif and anyhow.

pub mod args;
pub mod config;
pub mod progress;

use crate::cloud::{Column, PointCloud, Source, Values};
use crate::pipeline::Progress;
use crate::{io, pipeline};
use anyhow::{Context, Result};
use args::{
    Cli, Command, FeaturesArgs, GenerateArgs, InfoArgs, RenderArgs, ScoreArgs, SegmentArgs,
};
use std::io::Write;
use std::time::Instant;

/// Runs a parsed command line.
///
/// # Errors
/// Any error from reading, validating or writing, with the file it concerns.
pub fn run(cli: Cli) -> Result<()> {
    if cli.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(cli.threads)
            .build_global()
            .context("cannot start the worker threads")?;
    }
    match &cli.command {
        Command::Info(a) => info(a),
        Command::Features(a) => features(a, cli.quiet),
        Command::Generate(a) => generate(a),
        Command::Render(a) => render(a, cli.quiet),
        Command::Segment(a) => segment(a, cli.quiet),
        Command::Score(a) => score(a),
    }
}

/// `(name, type)` of every vertex property of the input.
fn vertex_properties(cloud: &PointCloud) -> Result<Vec<(String, String)>> {
    Ok(io::vertex_columns(cloud)?
        .iter()
        .map(|(n, v)| {
            let t = match v.as_ref() {
                Values::Scalar(c) => c.scalar().ply_name().to_string(),
                Values::List { count, values, .. } => {
                    format!("list {} {}", count.ply_name(), values.scalar().ply_name())
                }
            };
            (n.clone(), t)
        })
        .collect())
}

fn info(a: &InfoArgs) -> Result<()> {
    let cloud = io::read(&a.input)?;
    let mut facts: Vec<(String, serde_json::Value)> = Vec::new();
    let mut put = |k: &str, v: serde_json::Value| facts.push((k.to_string(), v));
    match &cloud.source {
        Source::Ply(d) => {
            put(
                "format",
                format!("ply {:?}", d.encoding).to_lowercase().into(),
            );
            let others: Vec<String> = d
                .elements
                .iter()
                .filter(|e| e.name != "vertex")
                .map(|e| format!("{} {}", e.name, e.count))
                .collect();
            if !others.is_empty() {
                put("elements", others.join(", ").into());
            }
            if !d.comments.is_empty() {
                put("comments", d.comments.join(" | ").into());
            }
        }
        Source::Las(d) => {
            put("format", if d.compressed { "laz" } else { "las" }.into());
            for (k, v) in io::las::describe(d) {
                put(&k, v.into());
            }
        }
    }
    put("points", cloud.len().into());
    put("valid points", cloud.valid_count().into());
    if let Some(t) = &cloud.triangles {
        put("triangles", t.len().into());
    }
    let props: Vec<String> = vertex_properties(&cloud)?
        .into_iter()
        .map(|(n, t)| format!("{n}:{t}"))
        .collect();
    put("properties", props.join(" ").into());
    if let Some([lo, hi]) = cloud.bounds {
        put("bbox min", format!("{} {} {}", lo[0], lo[1], lo[2]).into());
        put("bbox max", format!("{} {} {}", hi[0], hi[1], hi[2]).into());
    }
    put(
        "origin",
        format!(
            "{} {} {}",
            cloud.origin[0], cloud.origin[1], cloud.origin[2]
        )
        .into(),
    );
    if let Some(s) = pipeline::median_spacing(&cloud) {
        put("median spacing", s.into());
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        let map: serde_json::Map<String, serde_json::Value> = facts
            .into_iter()
            .map(|(k, v)| (k.replace(' ', "_"), v))
            .collect();
        writeln!(out, "{}", serde_json::to_string_pretty(&map)?)?;
    } else {
        writeln!(out, "{}", a.input.display())?;
        for (k, v) in facts {
            let v = match v {
                serde_json::Value::String(s) => s,
                other => other.to_string(),
            };
            writeln!(out, "  {k:<15} {v}")?;
        }
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct FeaturesJson<'a> {
    hagg: &'static str,
    command: &'static str,
    input: String,
    output: String,
    parameters: &'a pipeline::FeaturesConfig,
    graph_used: &'static str,
    threads: usize,
    #[serde(flatten)]
    report: &'a pipeline::FeaturesReport,
    renamed_properties: &'a [(String, String)],
    output_format: &'a str,
    total_seconds: f64,
    peak_rss_bytes: Option<u64>,
}

fn features(a: &FeaturesArgs, quiet: bool) -> Result<()> {
    let start = Instant::now();
    let config = config::features(a)?;
    let bars = progress::Bars::new(quiet);
    let (cloud, read) = read_points(&a.input, &bars)?;
    let mode = pipeline::resolve_graph(&cloud, config.graph)?;
    let config = pipeline::FeaturesConfig {
        graph: mode,
        ..config
    };
    let mut result = pipeline::features(&cloud, &config, &bars);
    result.report.timings.insert(0, read);
    let columns = pipeline::feature_columns(&result, cloud.len());
    let comment = format!(
        "hagg {} features k={} geom_k={} graph={}",
        env!("CARGO_PKG_VERSION"),
        config.k,
        result.report.geom_k,
        result.report.graph.kind
    );
    let summary = write_outputs(
        a,
        &cloud,
        &columns,
        comment,
        &bars,
        quiet,
        &mut result.report.timings,
    )?;
    if let Some(path) = &a.report {
        let json = FeaturesJson {
            hagg: env!("CARGO_PKG_VERSION"),
            command: "features",
            input: a.input.display().to_string(),
            output: a.output.display().to_string(),
            parameters: &config,
            graph_used: result.report.graph.kind,
            threads: rayon::current_num_threads(),
            report: &result.report,
            renamed_properties: &summary.renamed,
            output_format: &summary.format,
            total_seconds: start.elapsed().as_secs_f64(),
            peak_rss_bytes: io::peak_rss_bytes(),
        };
        io::json::write(path, &json)?;
    }
    Ok(())
}

/// Reads the input of `features` or `segment`, refusing a file without usable points; returns
/// the cloud and the read's timing.
fn read_points(
    input: &std::path::Path,
    bars: &progress::Bars,
) -> Result<(PointCloud, pipeline::Timing)> {
    bars.message("reading");
    let t = Instant::now();
    let cloud = io::read(input)?;
    let timing = pipeline::Timing {
        stage: "read",
        seconds: t.elapsed().as_secs_f64(),
    };
    bars.finish();
    check_points(&cloud, input)?;
    Ok((cloud, timing))
}

/// Writes the output cloud (and the picture, with --png), says which input properties were
/// renamed, and appends the timings.
fn write_outputs(
    a: &FeaturesArgs,
    cloud: &PointCloud,
    columns: &[(String, crate::cloud::Column)],
    comment: String,
    bars: &progress::Bars,
    quiet: bool,
    timings: &mut Vec<pipeline::Timing>,
) -> Result<io::WriteSummary> {
    bars.message("writing");
    let t = Instant::now();
    let options = io::WriteOptions {
        ascii: a.ascii,
        comments: vec![comment],
    };
    let summary = io::write_cloud(&a.output, cloud, columns, &options)?;
    timings.push(pipeline::Timing {
        stage: "write",
        seconds: t.elapsed().as_secs_f64(),
    });
    bars.finish();
    if let Some(png) = &a.png {
        bars.message("drawing");
        let t = Instant::now();
        let config = crate::render::RenderConfig {
            title: a
                .output
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default(),
            ..Default::default()
        };
        let image = crate::render::render(cloud, columns, &config)?;
        io::write_png(png, image.width, image.height, &image.rgb)?;
        timings.push(pipeline::Timing {
            stage: "render",
            seconds: t.elapsed().as_secs_f64(),
        });
        bars.finish();
    }
    if !quiet {
        for (from, to) in &summary.renamed {
            eprintln!("hagg: input property '{from}' kept as '{to}'");
        }
    }
    Ok(summary)
}

fn generate(a: &GenerateArgs) -> Result<()> {
    use crate::synthetic::{self, Order, Shape};
    if !(a.noise >= 0.0 && a.noise.is_finite()) {
        anyhow::bail!(
            "invalid parameter --noise: {} must be a finite value >= 0",
            a.noise
        );
    }
    if !(a.falloff >= 1.0 && a.falloff.is_finite()) {
        anyhow::bail!(
            "invalid parameter --falloff: {} must be a finite ratio >= 1 (1 = uniform density)",
            a.falloff
        );
    }
    if !a.rotate.is_finite() {
        anyhow::bail!(
            "invalid parameter --rotate: {} must be a finite angle in degrees",
            a.rotate
        );
    }
    let scene = match a.shape {
        args::ShapeArg::Snowman => Some(synthetic::snowman()),
        args::ShapeArg::SphereOnCube => Some(synthetic::sphere_on_cube()),
        args::ShapeArg::EightParts => Some(synthetic::eight_parts()),
        args::ShapeArg::Layout => Some(synthetic::random_layout(a.layout)),
        args::ShapeArg::Blocks => Some(synthetic::random_blocks(a.layout)),
        _ => None,
    };
    if let Some(parts) = scene {
        let noise = a.noise * synthetic::scene_diagonal(&parts);
        let mut scene = synthetic::scene_with(&parts, a.n, noise, a.falloff, a.seed);
        if a.rotate != 0.0 {
            synthetic::rotate_z(&mut scene.sample, a.rotate);
        }
        if a.order == args::OrderArg::Morton {
            let perm = synthetic::morton_permutation(&scene.sample.xyz);
            scene = synthetic::permute(&scene, &perm);
        }
        let cloud = synthetic::to_cloud(&scene.sample, a.normals);
        let part = vec![
            ("part".to_string(), Column::I32(scene.labels)),
            ("face".to_string(), Column::I32(scene.faces)),
        ];
        io::write_cloud(&a.output, &cloud, &part, &io::WriteOptions::default())?;
        return Ok(());
    }
    let shape = match a.shape {
        args::ShapeArg::Sphere => Shape::Sphere,
        args::ShapeArg::Plane => Shape::Plane,
        _ => Shape::BumpySphere,
    };
    let order = match a.order {
        args::OrderArg::Shuffled => Order::Shuffled,
        args::OrderArg::Morton => Order::Morton,
    };
    let mut sample = synthetic::sample(shape, a.n, a.noise, order, a.seed);
    if a.rotate != 0.0 {
        synthetic::rotate_z(&mut sample, a.rotate);
        if order == Order::Morton {
            sample = sample.permuted(&synthetic::morton_permutation(&sample.xyz));
        }
    }
    let cloud = synthetic::to_cloud(&sample, a.normals);
    io::write_cloud(&a.output, &cloud, &[], &io::WriteOptions::default())?;
    Ok(())
}

fn render(a: &RenderArgs, quiet: bool) -> Result<()> {
    let config = config::render(a)?;
    let bars = progress::Bars::new(quiet);
    bars.message("reading");
    let cloud = io::read(&a.input)?;
    bars.message("drawing");
    let image = crate::render::render(&cloud, &[], &config)
        .with_context(|| a.input.display().to_string())?;
    io::write_png(&a.output, image.width, image.height, &image.rgb)?;
    bars.finish();
    Ok(())
}

#[derive(serde::Serialize)]
struct SegmentJson<'a> {
    hagg: &'static str,
    command: &'static str,
    input: String,
    output: String,
    parameters: &'a pipeline::SegmentConfig,
    threads: usize,
    #[serde(flatten)]
    features: &'a pipeline::FeaturesReport,
    levels: &'a [crate::aggregate::LevelReport],
    detection_applied: &'a crate::extract::detect::DetectParams,
    rescale_applied: &'a crate::aggregate::stats::Rescale,
    point_area: crate::aggregate::area::PointAreaReport,
    salient_features: &'a [pipeline::FeatureReport],
    segments: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    plane_merge: Option<crate::extract::planes::PlaneMergeReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    boundary_refit: Option<pipeline::RefitReport>,
    hierarchy_timings: &'a [pipeline::Timing],
    renamed_properties: &'a [(String, String)],
    output_format: &'a str,
    total_seconds: f64,
    peak_rss_bytes: Option<u64>,
}

fn segment(a: &SegmentArgs, quiet: bool) -> Result<()> {
    let start = Instant::now();
    let mut config = config::segment(a)?;
    let bars = progress::Bars::new(quiet);
    let (cloud, read) = read_points(&a.base.input, &bars)?;
    config.features.graph = pipeline::resolve_graph(&cloud, config.features.graph)?;
    let mut seg = pipeline::segment(&cloud, &config, &bars);
    seg.features.report.timings.insert(0, read);
    let columns = pipeline::segment_columns(&seg, cloud.len());
    let h = &a.hierarchy;
    let comment = format!(
            "hagg {} segment k={} geom_k={} graph={} alpha={} eta={} lambda={} rho={} varsigma={} theta={} s1={} s2={} delta1={} detect={:?} max_energy={} max_contrast={}",
            env!("CARGO_PKG_VERSION"),
            config.features.k,
            seg.features.report.geom_k,
            seg.features.report.graph.kind,
            h.alpha, h.eta, h.lambda, h.rho, h.varsigma, h.theta, h.s1, h.s2, h.delta1,
            h.detect, h.max_energy(), h.max_contrast()
        );
    let summary = write_outputs(
        &a.base,
        &cloud,
        &columns,
        comment,
        &bars,
        quiet,
        &mut seg.features.report.timings,
    )?;
    let segments = seg
        .label
        .iter()
        .copied()
        .max()
        .map_or(0, |m| m as usize + 1);
    if let Some(path) = &a.base.report {
        let json = SegmentJson {
            hagg: env!("CARGO_PKG_VERSION"),
            command: "segment",
            input: a.base.input.display().to_string(),
            output: a.base.output.display().to_string(),
            parameters: &config,
            threads: rayon::current_num_threads(),
            features: &seg.features.report,
            levels: &seg.levels,
            detection_applied: &seg.detect,
            rescale_applied: &seg.rescale,
            point_area: seg.point_area,
            salient_features: &seg.detected,
            segments,
            plane_merge: seg.plane_merge,
            boundary_refit: seg.refit,
            hierarchy_timings: &seg.timings,
            renamed_properties: &summary.renamed,
            output_format: &summary.format,
            total_seconds: start.elapsed().as_secs_f64(),
            peak_rss_bytes: io::peak_rss_bytes(),
        };
        io::json::write(path, &json)?;
    }
    Ok(())
}

/// The integer values of property `name`, or an error listing the properties there are.
fn int_property(cloud: &PointCloud, path: &std::path::Path, name: &str) -> Result<Vec<i64>> {
    let cols = io::vertex_columns(cloud)?;
    match cols.iter().find(|(n, _)| n == name) {
        Some((_, v)) => match v.as_ref() {
            Values::Scalar(c) => Ok((0..c.len()).map(|i| c.get_f64(i) as i64).collect()),
            Values::List { .. } => anyhow::bail!("{}: property '{name}' is a list", path.display()),
        },
        None => {
            let names: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
            anyhow::bail!(
                "{}: no property '{name}'; it has: {}",
                path.display(),
                names.join(", ")
            )
        }
    }
}

fn score(a: &ScoreArgs) -> Result<()> {
    let cloud = io::read(&a.input)?;
    let truth_cloud = io::read(&a.truth)?;
    if cloud.len() != truth_cloud.len() {
        anyhow::bail!(
            "{} has {} points but {} has {}: score needs the same points in the same order",
            a.input.display(),
            cloud.len(),
            a.truth.display(),
            truth_cloud.len()
        );
    }
    let predicted = int_property(&cloud, &a.input, &a.property)?;
    let truth = int_property(&truth_cloud, &a.truth, &a.truth_property)?;
    let s = crate::score::score(&predicted, &truth, a.ignore);
    let normals = if a.normals {
        fn of<'a>(c: &'a PointCloud, path: &std::path::Path) -> Result<&'a [[f32; 3]]> {
            c.normals.as_deref().ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: no normals (nx ny nz) to compare (--normals)",
                    path.display()
                )
            })
        }
        let (estimated, true_normals) = (of(&cloud, &a.input)?, of(&truth_cloud, &a.truth)?);
        Some(crate::score::normal_score(
            estimated,
            true_normals,
            &truth,
            a.ignore,
        ))
    } else {
        None
    };
    let mut out = std::io::stdout().lock();
    if a.json {
        let mut v = serde_json::to_value(&s)?;
        if let Some(n) = &normals {
            v["normals"] = serde_json::to_value(n)?;
        }
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        writeln!(
            out,
            "{} against {} ({}), {} points scored",
            a.property,
            a.truth_property,
            a.truth.display(),
            s.points
        )?;
        writeln!(out, "  adjusted Rand index  {:.4}", s.ari)?;
        writeln!(
            out,
            "  mean best IoU        {:.4} over {} parts",
            s.mean_best_iou,
            s.parts.len()
        )?;
        writeln!(out, "  purity               {:.4}", s.purity)?;
        writeln!(out, "  coverage             {:.4}", s.coverage)?;
        writeln!(out, "  segments             {}", s.segments)?;
        writeln!(out, "  part      points  best IoU")?;
        for (p, n, iou) in &s.parts {
            writeln!(out, "  {p:>4} {n:>11}  {iou:.3}")?;
        }
        if let Some(n) = &normals {
            writeln!(
                out,
                "normals against the truth's, {} points compared",
                n.compared
            )?;
            writeln!(
                out,
                "  inside out           {} ({:.2}%)",
                n.inside_out,
                100.0 * n.share_inside_out
            )?;
            writeln!(
                out,
                "  median line angle    {:.2}°",
                n.median_line_angle_degrees
            )?;
            writeln!(out, "  part    compared  inside out")?;
            for (p, c, i) in &n.parts {
                writeln!(out, "  {p:>4} {c:>11}  {i}")?;
            }
        }
    }
    Ok(())
}

fn check_points(cloud: &PointCloud, input: &std::path::Path) -> Result<()> {
    if let Source::Ply(d) = &cloud.source {
        if d.vertex.is_none() {
            let names: Vec<&str> = d.elements.iter().map(|e| e.name.as_str()).collect();
            anyhow::bail!(
                "{}: no 'vertex' element (the file has: {})",
                input.display(),
                if names.is_empty() {
                    "no elements".into()
                } else {
                    names.join(", ")
                }
            );
        }
    }
    if cloud.is_empty() {
        anyhow::bail!("{}: the file holds no points", input.display());
    }
    if cloud.valid_count() == 0 {
        anyhow::bail!("{}: no point has finite coordinates", input.display());
    }
    Ok(())
}
