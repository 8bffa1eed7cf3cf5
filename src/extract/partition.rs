//! From overlapping refined features to per-point output (ALGORITHM.md §4.1).

use crate::aggregate::saliency::Saliency;

/// A refined salient feature.
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    /// Its id (detection order: level, then node).
    pub id: usize,
    /// Its level.
    pub level: usize,
    /// Its aggregate at that level.
    pub node: u32,
    /// Γ and Γᶜ.
    pub saliency: Saliency,
    /// The aggregate's area fraction.
    pub area_fraction: f64,
    /// The refined mask's area fraction.
    pub mask_fraction: f64,
    /// The refined indicator on the finest level, sorted `(node, u)`.
    pub indicator: Vec<(u32, f64)>,
}

/// `feature` per fine node: among the features whose refined mask (u > δ2) holds the node, the
/// one with the largest u, ties by smaller mask area then id; −1 where none does.
pub fn feature_of(n: usize, features: &[Feature], delta2: f64) -> Vec<i32> {
    let mut best: Vec<(f64, f64, i32)> = vec![(f64::NEG_INFINITY, f64::INFINITY, -1); n];
    for f in features {
        for &(i, u) in &f.indicator {
            if u <= delta2 {
                continue;
            }
            let b = &mut best[i as usize];
            let better = u > b.0
                || (u == b.0
                    && (f.mask_fraction < b.1 || (f.mask_fraction == b.1 && (f.id as i32) < b.2)));
            if better {
                *b = (u, f.mask_fraction, f.id as i32);
            }
        }
    }
    best.into_iter().map(|b| b.2).collect()
}

/// `label` per fine node: a partition. Features in order of increasing Γᶜ (then id) claim their
/// unclaimed mask nodes; nodes no feature claims take their top-level aggregate (`fallback`).
/// Ids are dense, ordered by decreasing segment size (ties: by the segment's smallest node).
pub fn labels(n: usize, features: &[Feature], delta2: f64, fallback: &[u32]) -> Vec<i32> {
    // Provisional ids: features 0..F, then F + top-level aggregate.
    let mut order: Vec<&Feature> = features.iter().collect();
    order.sort_by(|a, b| {
        a.saliency
            .contrast
            .total_cmp(&b.saliency.contrast)
            .then(a.id.cmp(&b.id))
    });
    let mut provisional = vec![u64::MAX; n];
    for (rank, f) in order.iter().enumerate() {
        for &(i, u) in &f.indicator {
            if u > delta2 && provisional[i as usize] == u64::MAX {
                provisional[i as usize] = rank as u64;
            }
        }
    }
    let f = order.len() as u64;
    for i in 0..n {
        if provisional[i] == u64::MAX {
            provisional[i] = f + fallback[i] as u64;
        }
    }
    // Densify by decreasing size.
    let mut stats: std::collections::BTreeMap<u64, (usize, usize)> =
        std::collections::BTreeMap::new();
    for (i, &p) in provisional.iter().enumerate() {
        let e = stats.entry(p).or_insert((0, i));
        e.0 += 1;
    }
    let mut ranked: Vec<(u64, usize, usize)> = stats
        .into_iter()
        .map(|(p, (c, first))| (p, c, first))
        .collect();
    ranked.sort_by(|a, b| b.1.cmp(&a.1).then(a.2.cmp(&b.2)));
    let dense: std::collections::HashMap<u64, i32> = ranked
        .iter()
        .enumerate()
        .map(|(d, r)| (r.0, d as i32))
        .collect();
    provisional.into_iter().map(|p| dense[&p]).collect()
}
