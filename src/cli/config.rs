//! Validation of the command line into library configs: the only place that refuses parameters.

use super::args::{FeaturesArgs, GraphArg, RenderArgs, ViewArg};
use crate::error::{Error, Result};
use crate::io;
use crate::pipeline::{FeaturesConfig, GraphMode};
use crate::render::{RenderConfig, View};

/// Turns `hagg features` arguments into a validated config.
///
/// # Errors
/// k or geom_k below 3, an output path equal to the input or to the report, a report path equal
/// to the input.
pub fn features(args: &FeaturesArgs) -> Result<FeaturesConfig> {
    if args.k < 3 {
        return Err(Error::Parameter {
            name: "--k",
            reason: format!(
                "{} is too small: a graph needs at least 3 neighbours per point",
                args.k
            ),
        });
    }
    if args.geom_k < 3 {
        return Err(Error::Parameter {
            name: "--geom-k",
            reason: format!(
                "{} is too small: a normal needs at least 3 neighbours",
                args.geom_k
            ),
        });
    }
    if io::same_file(&args.input, &args.output) || args.input == args.output {
        return Err(Error::Parameter {
            name: "--output",
            reason: format!(
                "{} is the input file; hagg never overwrites its input",
                args.output.display()
            ),
        });
    }
    if let Some(p) = &args.png {
        if io::same_file(&args.input, p) || *p == args.input || *p == args.output {
            return Err(Error::Parameter {
                name: "--png",
                reason: format!("{} is the input or the output file", p.display()),
            });
        }
    }
    if let Some(r) = &args.report {
        if io::same_file(&args.input, r) || *r == args.input || *r == args.output {
            return Err(Error::Parameter {
                name: "--report",
                reason: format!("{} is the input or the output file", r.display()),
            });
        }
    }
    Ok(FeaturesConfig {
        k: args.k,
        geom_k: args.geom_k,
        graph: match args.graph {
            GraphArg::Auto => GraphMode::Auto,
            GraphArg::Knn => GraphMode::Knn,
            GraphArg::Mesh => GraphMode::Mesh,
        },
    })
}

fn view(v: ViewArg) -> View {
    match v {
        ViewArg::Iso => View::Iso,
        ViewArg::Top => View::Top,
        ViewArg::Front => View::Front,
        ViewArg::Side => View::Side,
    }
}

/// Parses `WIDTHxHEIGHT`.
fn size(s: &str) -> Result<(u32, u32)> {
    let bad = || Error::Parameter {
        name: "--size",
        reason: format!("'{s}' is not WIDTHxHEIGHT with both between 64 and 16384, e.g. 1600x1200"),
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(64..=16384).contains(&w) || !(64..=16384).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Turns `hagg render` arguments into a render config.
///
/// # Errors
/// A malformed size, or an output path equal to the input.
pub fn render(args: &RenderArgs) -> Result<RenderConfig> {
    if io::same_file(&args.input, &args.output) || args.input == args.output {
        return Err(Error::Parameter {
            name: "--output",
            reason: format!(
                "{} is the input file; hagg never overwrites its input",
                args.output.display()
            ),
        });
    }
    let (width, height) = size(&args.size)?;
    let views = match &args.views {
        Some(v) if !v.is_empty() => v.iter().map(|&x| view(x)).collect(),
        _ => vec![view(args.view)],
    };
    Ok(RenderConfig {
        width,
        height,
        views,
        color_by: args.color_by.clone(),
        title: args
            .input
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
    })
}
