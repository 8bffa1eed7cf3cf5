//! Validation of the command line into library configs: the only place that refuses parameters.

use super::args::{
    DetectArg, FeaturesArgs, GeomK, GraphArg, MultiscaleArg, OrientArg, RelaxArg, RenderArgs,
    RescaleArg, RestArg, SeedsArg, SegmentArgs, ViewArg,
};
use crate::error::{Error, Result};
use crate::io;
use crate::pipeline::{FeaturesConfig, GraphMode};
use crate::render::{RenderConfig, View};

/// Refuses an output path that names the input.
fn refuse_input_as_output(input: &std::path::Path, output: &std::path::Path) -> Result<()> {
    if io::same_file(input, output) || input == output {
        return Err(Error::Parameter {
            name: "--output",
            reason: format!(
                "{} is the input file; hagg never overwrites its input",
                output.display()
            ),
        });
    }
    Ok(())
}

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
    if let GeomK::Fixed(g) = args.geom_k {
        if g < 3 {
            return Err(Error::Parameter {
                name: "--geom-k",
                reason: format!("{g} is too small: a normal needs at least 3 neighbours"),
            });
        }
    }
    if let Some(r) = args.feature_radius {
        if !(r > 0.0 && r.is_finite()) {
            return Err(Error::Parameter {
                name: "--feature-radius",
                reason: format!("{r} must be a finite length > 0"),
            });
        }
        if args.geom_k != GeomK::Auto {
            return Err(Error::Parameter {
                name: "--feature-radius",
                reason: "only applies with --geom-k auto".into(),
            });
        }
    }
    refuse_input_as_output(&args.input, &args.output)?;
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
        geom_k: match args.geom_k {
            GeomK::Fixed(g) => g,
            GeomK::Auto => FeaturesConfig::default().geom_k,
        },
        geom_k_auto: args.geom_k == GeomK::Auto,
        feature_radius: args.feature_radius,
        orient: args.orient.unwrap_or(OrientArg::Propagate) == OrientArg::Propagate,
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
    refuse_input_as_output(&args.input, &args.output)?;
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

fn check(name: &'static str, ok: bool, reason: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::Parameter {
            name,
            reason: reason(),
        })
    }
}

/// Refuses the first option of `set` that was given (`true`), with `reason`: options that apply
/// only to a mode the arguments did not choose.
fn only_with(set: &[(&'static str, bool)], reason: &str) -> Result<()> {
    match set.iter().find(|s| s.1) {
        Some(&(name, _)) => Err(Error::Parameter {
            name,
            reason: reason.into(),
        }),
        None => Ok(()),
    }
}

/// Turns `hagg segment` arguments into a validated config.
///
/// # Errors
/// Any parameter outside its range (negative α, s1 ≥ s2, δ1 outside (0, 0.5), ...), with which
/// and why.
pub fn segment(args: &SegmentArgs) -> Result<crate::pipeline::SegmentConfig> {
    use crate::aggregate::stats::{KnNoise, Rescale, ShapeFactors};
    use crate::extract::{detect, refine};
    let mut features = features(&args.base)?;
    let h = &args.hierarchy;
    // Planes are won without orientation: on the blocks sweep propagation lowered the mean ARI
    // from 0.930 to 0.912, and fC, which keeps a box's faces together, to 0.876 (README).
    if args.base.orient.is_none() && h.planar {
        features.orient = false;
    }
    let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
    check("--alpha", finite_nonneg(h.alpha), || {
        format!(
            "{} must be ≥ 0: it scales how fast similarity falls with deviation",
            h.alpha
        )
    })?;
    check("--eta", (0.0..=1.0).contains(&h.eta), || {
        format!(
            "{} must lie in [0, 1]: it mixes curvature against crease",
            h.eta
        )
    })?;
    check("--lambda", finite_nonneg(h.lambda), || {
        format!("{} must be ≥ 0", h.lambda)
    })?;
    check(
        "--convex-tolerance",
        finite_nonneg(h.convex_tolerance),
        || format!("{} must be ≥ 0", h.convex_tolerance),
    )?;
    check("--rho", finite_nonneg(h.rho), || {
        format!("{} must be ≥ 0", h.rho)
    })?;
    check("--varsigma", finite_nonneg(h.varsigma), || {
        format!("{} must be ≥ 0", h.varsigma)
    })?;
    check("--theta", h.theta > 0.0 && h.theta < 1.0, || {
        format!("{} must lie in (0, 1)", h.theta)
    })?;
    check(
        "--snap-nu",
        h.snap_nu > 0.0 && h.snap_nu.is_finite(),
        || format!("{} must be a positive number", h.snap_nu),
    )?;
    check(
        "--refit-radius",
        h.refit_radius >= 2.0 && h.refit_radius.is_finite(),
        || format!("{} must be a number of point spacings ≥ 2", h.refit_radius),
    )?;
    check(
        "--refit-within",
        h.refit_within > 0.0 && h.refit_within.is_finite(),
        || format!("{} must be a positive number", h.refit_within),
    )?;
    check(
        "--refit-beyond",
        h.refit_beyond > 0.0 && h.refit_beyond.is_finite(),
        || format!("{} must be a positive number", h.refit_beyond),
    )?;
    check("--interp-max", h.interp_max >= 1, || {
        format!("{} must be at least 1", h.interp_max)
    })?;
    check("--s1", h.s1 >= 0.0 && h.s1 < 1.0, || {
        format!("{} must lie in [0, 1)", h.s1)
    })?;
    check(
        "--concave-large",
        (0.0..=1.0).contains(&h.concave_large),
        || format!("{} must lie in [0, 1]", h.concave_large),
    )?;
    check(
        "--concave-share",
        h.concave_share >= 0.0 && h.concave_share.is_finite(),
        || format!("{} must be a share, 0 or more", h.concave_share),
    )?;
    check(
        "--grown-bend",
        h.grown_bend >= 0.0 && h.grown_bend.is_finite(),
        || {
            format!(
                "{} must be 0 or more (2 or more turns it off)",
                h.grown_bend
            )
        },
    )?;
    check("--flat", h.flat >= 0.0 && h.flat.is_finite(), || {
        format!("{} must be 0 or more (above 1 turns it off)", h.flat)
    })?;
    check(
        "--mask-of-s1",
        h.mask_of_s1 > 0.0 && h.mask_of_s1 <= 1.0,
        || format!("{} must lie in (0, 1]", h.mask_of_s1),
    )?;
    check(
        "--face-ratio",
        h.face_ratio == 0.0 || (h.face_ratio >= 1.0 && h.face_ratio.is_finite()),
        || format!("{} must be 0 (off) or at least 1", h.face_ratio),
    )?;
    check("--s2", h.s2 > 0.0 && h.s2 <= 1.0, || {
        format!("{} must lie in (0, 1]", h.s2)
    })?;
    check("--s1", h.s1 < h.s2, || {
        format!(
            "s1 = {} must be smaller than s2 = {}: no part could fit the area window",
            h.s1, h.s2
        )
    })?;
    check("--delta1", h.delta1 > 0.0 && h.delta1 < 0.5, || {
        format!("{} must lie in (0, 0.5)", h.delta1)
    })?;
    check("--max-energy", h.max_energy() > 0.0, || {
        format!("{} must be > 0", h.max_energy())
    })?;
    let kn_noise = match h.kn_floor.as_deref() {
        None => KnNoise::None,
        Some("children") => KnNoise::Children,
        Some(v) => {
            let q = v.parse::<f64>().ok().filter(|q| (0.0..=1.0).contains(q));
            check("--kn-floor", q.is_some(), || {
                format!("{v} must be a quantile in [0, 1] or `children`")
            })?;
            KnNoise::Quantile(q.unwrap_or_default())
        }
    };
    if let Some(r) = h.max_relative {
        check("--max-relative", r.is_finite() && r > 0.0, || {
            format!("{r} must be > 0")
        })?;
    }
    check("--max-contrast", h.max_contrast() > 0.0, || {
        format!("{} must be > 0", h.max_contrast())
    })?;
    let mut factors = match h.multiscale {
        MultiscaleArg::Curvature => Rescale::curvature_factors(h.rho, h.varsigma),
        MultiscaleArg::Aggregate => {
            let d = ShapeFactors::default();
            let shape = ShapeFactors {
                curvature_until: h.curvature_until.unwrap_or(d.curvature_until),
                variance_until: h.variance_until.unwrap_or(d.variance_until),
                from_level: h.shape_from.unwrap_or(d.from_level),
                rho_k: h.rho_k.unwrap_or(d.rho_k),
                nu_r: h.nu_r.unwrap_or(d.nu_r),
                nu_c: h.concavity.unwrap_or(if h.planar { 0.0 } else { d.nu_c }),
            };
            check("--rho-k", finite_nonneg(shape.rho_k), || {
                format!("{} must be ≥ 0", shape.rho_k)
            })?;
            check("--nu-r", finite_nonneg(shape.nu_r), || {
                format!("{} must be ≥ 0", shape.nu_r)
            })?;
            check("--concavity", finite_nonneg(shape.nu_c), || {
                format!("{} must be ≥ 0", shape.nu_c)
            })?;
            check("--shape-from", shape.from_level >= 1, || {
                "must be ≥ 1: level 0 is the points themselves".into()
            })?;
            Rescale::aggregate_shape_factors(h.rho, h.varsigma, &shape)
        }
    };
    if h.multiscale != MultiscaleArg::Aggregate {
        only_with(
            &[
                ("--curvature-until", h.curvature_until.is_some()),
                ("--variance-until", h.variance_until.is_some()),
                ("--shape-from", h.shape_from.is_some()),
                ("--rho-k", h.rho_k.is_some()),
                ("--nu-r", h.nu_r.is_some()),
                ("--concavity", h.concavity.is_some()),
                ("--kn-floor", h.kn_floor.is_some()),
            ],
            "applies to --multiscale aggregate only",
        )?;
    }
    if h.planar {
        // fN and fR on top of whichever statistics were chosen.
        factors.extend(Rescale::planar_factors());
    }
    let rest = h.rest.unwrap_or(if h.planar {
        RestArg::Planes
    } else {
        RestArg::Connected
    });
    check(
        "--partition-level",
        h.partition_level.is_none() || rest != RestArg::Connected,
        || "applies to --rest aggregates or planes only".into(),
    )?;
    if rest != RestArg::Planes {
        only_with(
            &[
                ("--plane-flatness", h.plane_flatness.is_some()),
                ("--plane-angle", h.plane_angle.is_some()),
                ("--plane-growth", h.plane_growth.is_some()),
                ("--plane-snap", h.plane_snap.is_some()),
            ],
            "applies to --rest planes only (the --planar default)",
        )?;
    }
    let defaults = crate::extract::planes::PlaneMerge::default();
    let planes = crate::extract::planes::PlaneMerge {
        flatness: h.plane_flatness.unwrap_or(defaults.flatness),
        max_angle: h.plane_angle.unwrap_or(defaults.max_angle),
        max_growth: h.plane_growth.unwrap_or(defaults.max_growth),
        snap_sweeps: h.plane_snap.unwrap_or(defaults.snap_sweeps),
    };
    check(
        "--plane-flatness",
        planes.flatness > 0.0 && planes.flatness.is_finite(),
        || format!("must be a positive number, got {}", planes.flatness),
    )?;
    check("--plane-growth", planes.max_growth >= 1.0, || {
        format!("must be at least 1, got {}", planes.max_growth)
    })?;
    check(
        "--plane-angle",
        (0.0..=90.0).contains(&planes.max_angle),
        || format!("must be between 0 and 90 degrees, got {}", planes.max_angle),
    )?;
    if h.planar && h.rescale == RescaleArg::None {
        return Err(Error::Parameter {
            name: "--planar",
            reason: "its statistics act through the rescale; --rescale none turns them off".into(),
        });
    }
    Ok(crate::pipeline::SegmentConfig {
        features,
        // With --planar the spacing areas cost the blocks sweep 0.937 / 0.897 / 573 → 0.908 /
        // 0.877 / 545 (its falloff-10 cells), so planar scenes keep counting points.
        point_area: match h.point_area.unwrap_or(if h.planar {
            super::args::PointAreaArg::Count
        } else {
            super::args::PointAreaArg::Auto
        }) {
            super::args::PointAreaArg::Auto => crate::aggregate::area::PointArea::Auto,
            super::args::PointAreaArg::Count => crate::aggregate::area::PointArea::Count,
            super::args::PointAreaArg::Spacing => crate::aggregate::area::PointArea::Spacing,
        },
        similarity: crate::similarity::SimilarityParams {
            alpha: h.alpha,
            eta: h.eta,
            lambda: h.lambda,
            convex_tolerance: h.convex_tolerance,
        },
        pyramid: crate::aggregate::PyramidConfig {
            coarsen: crate::aggregate::coarsen::CoarsenParams {
                theta: h.theta,
                truncate_max: h.interp_max,
                ..Default::default()
            },
            rescale: match h.rescale {
                RescaleArg::Normalized => Rescale::Normalized(factors),
                RescaleArg::Paper => Rescale::Paper(factors),
                RescaleArg::None => Rescale::None,
            },
            kn_noise,
            ..Default::default()
        },
        seeds: match h.seeds {
            SeedsArg::Salient => crate::aggregate::coarsen::SeedRule::Salient,
            SeedsArg::Coupling => crate::aggregate::coarsen::SeedRule::Coupling,
        },
        detect: detect::DetectParams {
            rule: match h.detect {
                DetectArg::Both => detect::Rule::Both {
                    gamma: h.max_energy(),
                    contrast: h.max_contrast(),
                },
                DetectArg::Gamma => detect::Rule::Gamma(h.max_energy()),
                DetectArg::Contrast => detect::Rule::Contrast(h.max_contrast()),
            },
            min_area: h.s1,
            max_area: h.s2,
            max_relative: h.max_relative,
            concave_above: (h.concave_above < h.max_energy()).then_some(h.concave_above),
            // Off with --planar, whose parts are faces.
            concave_large: (!h.planar && h.concave_large < h.s2)
                .then_some((h.concave_large, detect::CONCAVE_LARGE_ABOVE)),
            concave_share: h.concave_share,
            mask_of_s1: h.mask_of_s1,
            // Off with --planar too.
            faces: (!h.planar && h.face_ratio > 0.0).then_some(h.face_ratio),
            grown_bend: Some(h.grown_bend),
            flat: (!h.planar && h.flat <= 1.0).then_some(h.flat),
        },
        refine: refine::RefineParams {
            delta: h.delta1,
            relax: match h.relax {
                RelaxArg::Paper => refine::Relax::PaperLiteral,
                RelaxArg::Swa => refine::Relax::SwaRelax,
            },
            ..Default::default()
        },
        rest: match rest {
            RestArg::Connected => crate::extract::partition::Rest::Connected,
            RestArg::Aggregates => crate::extract::partition::Rest::Aggregates,
            RestArg::Planes => crate::extract::partition::Rest::Planes,
        },
        partition_level: h.partition_level,
        snap: crate::extract::partition::Snap {
            sweeps: h.snap_sweeps,
            nu: h.snap_nu,
        },
        refit: crate::extract::refit::Refit {
            sweeps: h.refit_sweeps,
            radius: h.refit_radius,
            within: h.refit_within,
            beyond: h.refit_beyond,
        },
        planes,
        output_levels: h.levels.clone(),
    })
}
