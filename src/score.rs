//! Comparing a segmentation with ground truth: adjusted Rand index, per-part best IoU, purity,
//! coverage; and, with [`normal_score`], normals with true normals (how many point inside out).
//! Pure functions over arrays of the same points.

use std::collections::HashMap;

/// How a segmentation compares with ground truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Score {
    /// Points compared (those whose truth is not ignored).
    pub points: usize,
    /// Adjusted Rand index (Hubert–Arabie): 1 identical, ≈ 0 random.
    pub ari: f64,
    /// Per ground-truth part: (part id, points, best IoU with any predicted segment).
    pub parts: Vec<(i64, usize, f64)>,
    /// Mean of the per-part best IoU.
    pub mean_best_iou: f64,
    /// Fraction of points whose predicted segment's majority truth is their own truth.
    pub purity: f64,
    /// Fraction of ground-truth points covered by a segment whose best-matching part is theirs.
    pub coverage: f64,
    /// Number of predicted segments.
    pub segments: usize,
}

/// How estimated normals compare with true ones (`hagg score --normals`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NormalScore {
    /// Points where both normals are defined (and the truth is not ignored).
    pub compared: usize,
    /// Of those, the normals pointing against the truth (negative dot product): inside out.
    pub inside_out: usize,
    /// `inside_out / compared` (0 when nothing was compared).
    pub share_inside_out: f64,
    /// The median angle between the two normals as lines (whatever their signs), in degrees:
    /// the estimate's error apart from its orientation.
    pub median_line_angle_degrees: f64,
    /// Per ground-truth part: (part id, compared, inside out).
    pub parts: Vec<(i64, usize, usize)>,
}

/// Compares `estimated` normals with `truth` normals point by point, per part of `parts`. The
/// points whose part is `ignore` are left out, and so are those where either normal has a
/// non-finite component or zero length (an undefined estimate is NaN). Unit length is not
/// assumed.
pub fn normal_score(
    estimated: &[[f32; 3]],
    truth: &[[f32; 3]],
    parts: &[i64],
    ignore: Option<i64>,
) -> NormalScore {
    let mut per: std::collections::BTreeMap<i64, (usize, usize)> = Default::default();
    let mut angles = Vec::new();
    for ((e, t), &part) in estimated.iter().zip(truth).zip(parts) {
        if Some(part) == ignore {
            continue;
        }
        let (e, t) = (e.map(f64::from), t.map(f64::from));
        let dot = e[0] * t[0] + e[1] * t[1] + e[2] * t[2];
        let (le, lt) = (
            (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(),
            (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt(),
        );
        if !(dot.is_finite() && le > 0.0 && lt > 0.0) {
            continue;
        }
        let entry = per.entry(part).or_default();
        entry.0 += 1;
        entry.1 += (dot < 0.0) as usize;
        angles.push((dot.abs() / (le * lt)).min(1.0).acos().to_degrees());
    }
    let compared: usize = per.values().map(|v| v.0).sum();
    let inside_out: usize = per.values().map(|v| v.1).sum();
    let median_line_angle_degrees = if angles.is_empty() {
        0.0
    } else {
        let m = angles.len() / 2;
        *angles.select_nth_unstable_by(m, f64::total_cmp).1
    };
    NormalScore {
        compared,
        inside_out,
        share_inside_out: inside_out as f64 / compared.max(1) as f64,
        median_line_angle_degrees,
        parts: per.into_iter().map(|(p, (c, i))| (p, c, i)).collect(),
    }
}

fn choose2(n: u64) -> f64 {
    (n as f64) * (n as f64 - 1.0) / 2.0
}

/// Scores `predicted` against `truth` over the points whose truth is not `ignore`.
pub fn score(predicted: &[i64], truth: &[i64], ignore: Option<i64>) -> Score {
    let mut table: HashMap<(i64, i64), u64> = HashMap::new();
    let mut pred_n: HashMap<i64, u64> = HashMap::new();
    let mut true_n: HashMap<i64, u64> = HashMap::new();
    let mut points = 0u64;
    for (&p, &t) in predicted.iter().zip(truth) {
        if Some(t) == ignore {
            continue;
        }
        points += 1;
        *table.entry((p, t)).or_default() += 1;
        *pred_n.entry(p).or_default() += 1;
        *true_n.entry(t).or_default() += 1;
    }
    let sum_ij: f64 = table.values().map(|&n| choose2(n)).sum();
    let sum_a: f64 = pred_n.values().map(|&n| choose2(n)).sum();
    let sum_b: f64 = true_n.values().map(|&n| choose2(n)).sum();
    let total = choose2(points);
    let expected = if total > 0.0 {
        sum_a * sum_b / total
    } else {
        0.0
    };
    let max = 0.5 * (sum_a + sum_b);
    let ari = if (max - expected).abs() < 1e-12 {
        1.0
    } else {
        (sum_ij - expected) / (max - expected)
    };
    let mut parts: Vec<(i64, usize, f64)> = true_n
        .iter()
        .map(|(&t, &nt)| {
            let best = table
                .iter()
                .filter(|((_, tt), _)| *tt == t)
                .map(|((p, _), &both)| both as f64 / (nt + pred_n[p] - both) as f64)
                .fold(0.0f64, f64::max);
            (t, nt as usize, best)
        })
        .collect();
    parts.sort_by_key(|p| p.0);
    let mean_best_iou = if parts.is_empty() {
        0.0
    } else {
        parts.iter().map(|p| p.2).sum::<f64>() / parts.len() as f64
    };
    // Purity: each predicted segment's majority truth.
    let mut majority: HashMap<i64, (i64, u64)> = HashMap::new();
    for (&(p, t), &n) in &table {
        let e = majority.entry(p).or_insert((t, 0));
        if n > e.1 || (n == e.1 && t < e.0) {
            *e = (t, n);
        }
    }
    let pure: u64 = majority.values().map(|m| m.1).sum();
    // Coverage: points in a segment whose best-IoU part is their own part.
    let best_part_of_segment: HashMap<i64, i64> = pred_n
        .iter()
        .map(|(&p, &np)| {
            let best = table
                .iter()
                .filter(|((pp, _), _)| *pp == p)
                .map(|((_, t), &both)| (both as f64 / (np + true_n[t] - both) as f64, -*t))
                .fold((0.0, i64::MIN), |a, b| if b > a { b } else { a });
            (p, -best.1)
        })
        .collect();
    let covered: u64 = table
        .iter()
        .filter(|((p, t), _)| best_part_of_segment[p] == *t)
        .map(|(_, &n)| n)
        .sum();
    let pf = points.max(1) as f64;
    Score {
        points: points as usize,
        ari,
        parts,
        mean_best_iou,
        purity: pure as f64 / pf,
        coverage: covered as f64 / pf,
        segments: pred_n.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_and_relabelled_partitions_score_one() {
        let t = [0, 0, 1, 1, 2, 2, 2];
        let p = [5, 5, 3, 3, 9, 9, 9];
        let s = score(&p, &t, None);
        assert!((s.ari - 1.0).abs() < 1e-12);
        assert_eq!(s.mean_best_iou, 1.0);
        assert_eq!(s.purity, 1.0);
        assert_eq!(s.coverage, 1.0);
    }

    #[test]
    fn known_ari_value() {
        // Classic example: ARI of these two labellings is 0.24242...
        let a = [0, 0, 0, 1, 1, 1];
        let b = [0, 0, 1, 1, 2, 2];
        let s = score(&a, &b, None);
        assert!((s.ari - 0.242_424_242).abs() < 1e-6, "{}", s.ari);
    }

    #[test]
    fn normals_against_the_truth_count_as_inside_out_per_part() {
        let truth = [[0.0, 0.0, 1.0]; 5];
        let estimated = [
            [0.0, 0.0, 2.0],  // right, not unit length
            [0.0, 0.0, -1.0], // inside out
            [1.0, 0.0, 0.0],  // perpendicular: not inside out, 90° off as a line
            [f32::NAN, 0.0, 0.0],
            [0.0, 0.0, -1.0], // ignored
        ];
        let s = normal_score(&estimated, &truth, &[0, 0, 1, 1, -1], Some(-1));
        assert_eq!((s.compared, s.inside_out), (3, 1));
        assert!((s.share_inside_out - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.parts, vec![(0, 2, 1), (1, 1, 0)]);
        // Line angles 0, 0, 90: the median is 0 (the sign does not count).
        assert_eq!(s.median_line_angle_degrees, 0.0);
    }

    #[test]
    fn ignored_points_do_not_count() {
        let t = [0, 0, -1, 1, 1];
        let p = [0, 0, 1, 1, 1];
        let s = score(&p, &t, Some(-1));
        assert_eq!(s.points, 4);
        assert!((s.ari - 1.0).abs() < 1e-12);
    }
}
