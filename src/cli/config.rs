//! Validation of the command line into library configs: the only place that refuses parameters.

use super::args::{FeaturesArgs, GraphArg};
use crate::error::{Error, Result};
use crate::io;
use crate::pipeline::{FeaturesConfig, GraphMode};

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
