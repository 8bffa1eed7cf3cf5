//! Level-0 areas of a point set: unit (each point counts once) or from the local spacing, which
//! LiDAR-like density falloff needs (issue 4).
//!
//! With a point count for area, a densely sampled stretch of a surface weighs as much as a far
//! larger sparse one: on the issue-4 grid with a 10× falloff, the near half of a layout's slab
//! held 28.6% of the points and came out as a part of its own (ARI 0.558 at 1M points, 0.05%
//! noise). The spacing estimate gives each point the area it samples, up to one constant.

use crate::graph::NeighborGraph;
use crate::math::Vec3;
use rayon::prelude::*;

/// How a point set's level-0 areas are chosen (`--point-area`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PointArea {
    /// From the spacing where the density varies ([`SPREAD_AUTO`]), else unit.
    #[default]
    Auto,
    /// Every point has area 1 (the paper's point count).
    Count,
    /// Always from the local spacing.
    Spacing,
}

/// Passes of neighbour averaging over the spacing estimate. One point's squared spacing is
/// noisy: over a uniform scene its q90/q10 is 1.65–1.69, and two passes bring that to 1.31–1.34
/// while a 10× falloff keeps 3.7–4.2 (issue-4 scenes, 25k–1M points, 0.05–0.3% noise; full
/// distances, before the estimate was tangential; the spread [`SPREAD_AUTO`] reads is now taken
/// after one pass on a sample, so that uniform scans do not pay the passes). On the grid's 12
/// falloff-10 cells, with full distances: 2 passes gave ARI 0.867 / worst 0.762 / 57 parts, 4
/// passes 0.861 / 0.722 / 59, unit areas 0.816 / 0.685 / 55; no smoothing (every cell) 0.856 /
/// 0.720 / 114 against unit areas' 0.863 / 0.746 / 121; and the area ∝ d² (as here) beat ∝ d
/// (0.834 / 0.678 / 51).
pub const SMOOTHING_PASSES: usize = 2;

/// `Auto` uses the spacing when the spread (q90/q10 of the estimate after one averaging pass, at
/// every [`DECIDE_STRIDE`]-th node) reaches this: above the uniform scenes' 1.44–1.50 and below
/// the 10× falloff's 2.54–4.65 (the issue-4 grid; the least at 1M points and 0.3% noise, where
/// the noise fills the dense end's spacing). Of the real scans, `building.ply` (2.32) uses it
/// (ARI 0.257 → 0.239 with the defaults; `--planar`, which counts points unless told, 0.792 →
/// 0.786 with `--point-area auto`), the airborne `b9_training.ply` (1.94) does not, the laspy
/// Autzen sample (3.12) does. Measured before the estimate was tangential (full distances;
/// building 2.15, b9 2.27 after two passes): the building's defaults fell to 0.013 and b9's
/// `--planar` ARI against its classes 0.827 → 0.468.
/// A cost: a mesh's adaptive vertices taken as points (`--graph knn`) spread too; the elephant's
/// (6.5) then gave 3 features instead of 7 (head with ears, body, a foot, the tail). Its mesh
/// graph uses vertex areas and is not affected.
pub const SPREAD_AUTO: f64 = 2.0;

/// The spread is measured at every this-many-th node (see [`point_areas`]).
pub const DECIDE_STRIDE: usize = 16;

/// What was chosen, for the report.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PointAreaReport {
    /// As asked (`auto`, `count` or `spacing`).
    pub asked: PointArea,
    /// `count`, `spacing`, or `mesh` (vertex areas: the option does not apply).
    pub used: &'static str,
    /// The spread [`SPREAD_AUTO`] reads (`None` for a mesh, or with `count`).
    pub spread: Option<f64>,
}

/// Level-0 areas for a point set: empty (unit areas) or one per node, mean 1.
///
/// The estimate is each node's mean squared distance to its graph neighbours in its tangent
/// plane (∝ the area it samples; the full distance where its normal is NaN), averaged
/// [`SMOOTHING_PASSES`] times with its neighbours'. A node without neighbours keeps area 1.
/// The tangent plane leaves out the noise along the normal; where the sampling is dense the
/// noise still widens the 3D neighbourhoods (a 10× falloff at 1M points and 0.3% noise spreads
/// 2.5–2.9, at lower density or noise 3.3–4.7; with full distances 2.83 after two passes).
///
/// # Complexity
/// O(E) per pass, parallel over nodes; O(N) for the quantiles (selection). Deterministic.
pub fn point_areas(
    graph: &NeighborGraph,
    xyz: &[Vec3],
    normals: &[Vec3],
    asked: PointArea,
) -> (Vec<f64>, PointAreaReport) {
    let n = graph.len();
    let unit = |spread| {
        (
            Vec::new(),
            PointAreaReport {
                asked,
                used: "count",
                spread,
            },
        )
    };
    if asked == PointArea::Count || n == 0 {
        return unit(None);
    }
    let raw: Vec<f32> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|i| {
            let row = graph.neighbors(i);
            if row.is_empty() {
                return f32::NAN;
            }
            let x = xyz[i];
            let nm = normals.get(i).copied().filter(|v| v[0].is_finite());
            let s: f64 = row
                .iter()
                .map(|&j| {
                    let y = xyz[j as usize];
                    let d: [f64; 3] = std::array::from_fn(|a| f64::from(y[a] - x[a]));
                    let d2 = d.iter().map(|v| v * v).sum::<f64>();
                    // In the tangent plane: the noise runs along the normal.
                    match nm {
                        Some(v) => {
                            let h: f64 = (0..3).map(|a| d[a] * f64::from(v[a])).sum();
                            (d2 - h * h).max(0.0)
                        }
                        None => d2,
                    }
                })
                .sum();
            (s / row.len() as f64) as f32
        })
        .collect();
    // One node's estimate averaged with its neighbours'.
    let smooth = |a: &[f32], i: usize| -> f32 {
        if a[i].is_nan() {
            return f32::NAN;
        }
        let (s, c) = graph
            .neighbors(i)
            .iter()
            .map(|&j| a[j as usize])
            .filter(|v| v.is_finite())
            .fold((f64::from(a[i]), 1usize), |(s, c), v| {
                (s + f64::from(v), c + 1)
            });
        (s / c as f64) as f32
    };
    // The decision reads one pass at every DECIDE_STRIDE-th node: where it keeps unit areas,
    // the passes over every node are not paid (the estimate with its two passes and a sort
    // cost 0.09–0.1 s at 1M points, the raw pass and this sample 0.04–0.08 s).
    let mut sample: Vec<f32> = (0..n)
        .into_par_iter()
        .step_by(DECIDE_STRIDE)
        .map(|i| smooth(&raw, i))
        .filter(|v| v.is_finite())
        .collect();
    if sample.is_empty() {
        return unit(None);
    }
    let spread = {
        let m = sample.len();
        let mut q = |f: f64| {
            let k = ((m - 1) as f64 * f) as usize;
            f64::from(*sample.select_nth_unstable_by(k, f32::total_cmp).1)
        };
        let (q90, q10) = (q(0.9), q(0.1));
        q90 / q10.max(f64::MIN_POSITIVE)
    };
    drop(sample);
    if asked == PointArea::Auto && spread < SPREAD_AUTO {
        return unit(Some(spread));
    }
    let mut a = raw;
    for _ in 0..SMOOTHING_PASSES {
        a = (0..n)
            .into_par_iter()
            .with_min_len(1 << 12)
            .map(|i| smooth(&a, i))
            .collect();
    }
    // Mean 1 over the nodes with an estimate (a fixed-order sum; the sample had some, and the
    // passes keep them); the others count once.
    let (sum, count) = a
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0f64, 0usize), |(s, c), &v| (s + f64::from(v), c + 1));
    let mean = sum / count as f64;
    if !(mean > 0.0) {
        return unit(Some(spread));
    }
    let area = a
        .par_iter()
        .map(|&v| {
            if v.is_finite() {
                f64::from(v) / mean
            } else {
                1.0
            }
        })
        .collect();
    (
        area,
        PointAreaReport {
            asked,
            used: "spacing",
            spread: Some(spread),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path of points along x with the given gaps, as a graph of its consecutive pairs.
    fn path(gaps: &[f32]) -> (NeighborGraph, Vec<Vec3>) {
        let mut xyz = vec![[0.0f32; 3]];
        for &g in gaps {
            let last = xyz[xyz.len() - 1][0];
            xyz.push([last + g, 0.0, 0.0]);
        }
        let n = xyz.len();
        let mut offsets = vec![0usize];
        let mut targets = Vec::new();
        for i in 0..n {
            if i > 0 {
                targets.push(i as u32 - 1);
            }
            if i + 1 < n {
                targets.push(i as u32 + 1);
            }
            offsets.push(targets.len());
        }
        (
            NeighborGraph {
                offsets,
                targets,
                weights: Vec::new(),
            },
            xyz,
        )
    }

    #[test]
    fn a_denser_stretch_gets_smaller_areas_with_mean_one() {
        // 20 gaps of 1 then 20 of 0.25: the dense stretch samples 1/16 the squared spacing.
        let gaps: Vec<f32> = (0..40).map(|i| if i < 20 { 1.0 } else { 0.25 }).collect();
        let (g, xyz) = path(&gaps);
        let (area, report) = point_areas(&g, &xyz, &[], PointArea::Auto);
        assert_eq!(report.used, "spacing");
        assert!(report.spread.unwrap() >= SPREAD_AUTO);
        let mean = area.iter().sum::<f64>() / area.len() as f64;
        assert!((mean - 1.0).abs() < 1e-9, "mean {mean}");
        assert!(
            area[5] > 10.0 * area[35],
            "{} against {}",
            area[5],
            area[35]
        );
        // Count ignores the spacing.
        assert!(point_areas(&g, &xyz, &[], PointArea::Count).0.is_empty());
    }

    #[test]
    fn a_uniform_sampling_keeps_unit_areas_unless_asked() {
        let (g, xyz) = path(&[0.5; 30]);
        let (area, report) = point_areas(&g, &xyz, &[], PointArea::Auto);
        assert!(area.is_empty());
        assert_eq!(report.used, "count");
        let (area, report) = point_areas(&g, &xyz, &[], PointArea::Spacing);
        assert_eq!(report.used, "spacing");
        // The ends see one neighbour at the same spacing: every area is 1.
        assert!(area.iter().all(|&a| (a - 1.0).abs() < 1e-6), "{area:?}");
    }
}
