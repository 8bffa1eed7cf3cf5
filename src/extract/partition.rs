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

/// How the points no feature claims are labelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rest {
    /// By their aggregate at the partition level (the top level unless set).
    Aggregates,
    /// By connected pieces of the fine graph once the features are cut out; pieces smaller than
    /// the smallest part (s1) join the neighbouring segment they share the most edges with.
    #[default]
    Connected,
    /// By their aggregate at the coarsest level with at least 1/s1 aggregates (or the partition
    /// level when set); then neighbouring segments, features included, merge while their union
    /// is a plane ([`super::planes`]). The default with `--planar`.
    Planes,
}

/// Provisional label per node: features in order of increasing Γᶜ (then id) claim their
/// unclaimed mask nodes (u > δ2) and get their rank; `u64::MAX` where no feature claims a node.
fn claims(n: usize, features: &[Feature], delta2: f64) -> (Vec<u64>, u64) {
    let mut order: Vec<&Feature> = features.iter().collect();
    // Smallest mask first instead let a detached table's legs win over the table, but cut its
    // top: no change on the sweep (mean ARI 0.627 against 0.628), so the paper's order stays.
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
    (provisional, order.len() as u64)
}

/// Dense ids 0.. ordered by decreasing segment size (ties: by the segment's smallest node).
pub(crate) fn densify(provisional: Vec<u64>) -> Vec<i32> {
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

/// `label` per fine node: a partition. Features in order of increasing Γᶜ (then id) claim their
/// unclaimed mask nodes; nodes no feature claims take their aggregate at the partition level
/// (`fallback`, [`Rest::Aggregates`]). Ids are dense, ordered by decreasing segment size (ties:
/// by the segment's smallest node).
pub fn labels(n: usize, features: &[Feature], delta2: f64, fallback: &[u32]) -> Vec<i32> {
    let (mut provisional, f) = claims(n, features, delta2);
    for (p, &a) in provisional.iter_mut().zip(fallback) {
        if *p == u64::MAX {
            *p = f + a as u64;
        }
    }
    densify(provisional)
}

/// The connected pieces of the graph (`offsets`, `cols`: symmetric CSR) along the edges (i, j)
/// with `joined(i, j)`: each node's root, the smallest node of its piece.
///
/// Complexity: O(N + E) (union-find with path halving); sequential.
pub(crate) fn pieces(
    n: usize,
    (offsets, cols): (&[usize], &[u32]),
    joined: impl Fn(usize, usize) -> bool,
) -> Vec<u32> {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let g = parent[parent[x as usize] as usize];
            parent[x as usize] = g;
            x = g;
        }
        x
    }
    for i in 0..n {
        for &j in &cols[offsets[i]..offsets[i + 1]] {
            if (j as usize) > i && joined(i, j as usize) {
                let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
    }
    (0..n as u32).map(|i| find(&mut parent, i)).collect()
}

/// `label` per fine node with [`Rest::Connected`]: features claim their masks as in [`labels`];
/// the nodes left are split into the connected pieces of the fine graph (`offsets`, `cols`:
/// symmetric CSR) among them, and a piece of area below `min_area` joins the neighbouring
/// segment (feature or piece) it shares the most edges with (ties: the earlier one), unless it
/// touches none.
///
/// A feature cut out of a surface leaves the rest as one piece, where the top level's two or
/// three aggregates cut it wherever the coarsest merges happened to fall.
///
/// Complexity: O(N + E) (union-find with path halving, then one pass over the pieces' edges);
/// sequential, so the same for any thread count.
pub fn labels_connected(
    features: &[Feature],
    delta2: f64,
    (offsets, cols): (&[usize], &[u32]),
    area: impl Fn(usize) -> f64,
    min_area: f64,
) -> Vec<i32> {
    let n = offsets.len() - 1;
    let (mut provisional, f) = claims(n, features, delta2);
    let free = |i: usize| provisional[i] == u64::MAX;
    let parent = pieces(n, (offsets, cols), |i, j| free(i) && free(j));
    let mut piece_area = vec![0.0f64; n];
    for i in 0..n {
        if free(i) {
            piece_area[parent[i] as usize] += area(i);
        }
    }
    for i in 0..n {
        if provisional[i] == u64::MAX {
            provisional[i] = f + parent[i] as u64;
        }
    }
    // Small pieces: (piece, neighbouring segment) per boundary edge, counted.
    let small =
        |i: usize| provisional[i] >= f && piece_area[(provisional[i] - f) as usize] < min_area;
    let mut contacts: Vec<(u64, u64)> = Vec::new();
    for i in 0..n {
        if !small(i) {
            continue;
        }
        for &j in &cols[offsets[i]..offsets[i + 1]] {
            let pj = provisional[j as usize];
            if pj != provisional[i] {
                contacts.push((provisional[i], pj));
            }
        }
    }
    contacts.sort_unstable();
    // Each small piece's most-shared neighbour (segments ascend within a piece, so on equal
    // counts the earlier segment stays).
    let mut target: std::collections::HashMap<u64, u64> = std::collections::HashMap::new();
    let mut e = 0;
    while e < contacts.len() {
        let piece = contacts[e].0;
        let mut best = (0usize, u64::MAX);
        while e < contacts.len() && contacts[e].0 == piece {
            let seg = contacts[e].1;
            let mut run = 0;
            while e < contacts.len() && contacts[e] == (piece, seg) {
                run += 1;
                e += 1;
            }
            if run > best.0 {
                best = (run, seg);
            }
        }
        target.insert(piece, best.1);
    }
    // A small piece joining another small piece follows it on (a cycle stops where it closes).
    let resolve = |p: u64| -> u64 {
        let mut t = p;
        for _ in 0..target.len() {
            match target.get(&t) {
                Some(&next) if next != p => t = next,
                _ => break,
            }
        }
        t
    };
    let resolved: std::collections::HashMap<u64, u64> =
        target.keys().map(|&p| (p, resolve(p))).collect();
    for p in provisional.iter_mut() {
        if let Some(&t) = resolved.get(p) {
            *p = t;
        }
    }
    densify(provisional)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A feature claiming `nodes` fully.
    fn feature(id: usize, nodes: &[u32]) -> Feature {
        Feature {
            id,
            level: 1,
            node: 0,
            saliency: Saliency {
                gamma: 0.0,
                contrast: id as f64,
            },
            area_fraction: 0.1,
            mask_fraction: 0.1,
            indicator: nodes.iter().map(|&i| (i, 1.0)).collect(),
        }
    }

    /// Symmetric CSR of an undirected edge list.
    pub(crate) fn csr(n: usize, edges: &[(u32, u32)]) -> (Vec<usize>, Vec<u32>) {
        let mut rows = vec![Vec::new(); n];
        for &(a, b) in edges {
            rows[a as usize].push(b);
            rows[b as usize].push(a);
        }
        let mut offsets = vec![0];
        let mut cols = Vec::new();
        for mut r in rows {
            r.sort_unstable();
            cols.extend(r);
            offsets.push(cols.len());
        }
        (offsets, cols)
    }

    fn path(n: u32) -> Vec<(u32, u32)> {
        (0..n - 1).map(|i| (i, i + 1)).collect()
    }

    #[test]
    fn a_feature_cut_out_of_a_path_leaves_two_pieces() {
        let (o, c) = csr(10, &path(10));
        let l = labels_connected(&[feature(0, &[4, 5])], 0.85, (&o, &c), |_| 1.0, 2.0);
        // Pieces {0..3} and {6..9} (4 nodes each), the feature {4, 5}.
        assert_eq!(l, vec![0, 0, 0, 0, 2, 2, 1, 1, 1, 1]);
    }

    #[test]
    fn small_pieces_join_their_neighbour() {
        let (o, c) = csr(10, &path(10));
        // Both pieces (area 4) are below the smallest part (5): they join the feature.
        let l = labels_connected(&[feature(0, &[4, 5])], 0.85, (&o, &c), |_| 1.0, 5.0);
        assert_eq!(l, vec![0; 10]);
        // A lone node between two features joins the one it shares more edges with.
        let mut edges = path(7);
        edges.push((3, 5));
        let (o, c) = csr(7, &edges);
        let f = [feature(0, &[0, 1, 2]), feature(1, &[4, 5, 6])];
        let l = labels_connected(&f, 0.85, (&o, &c), |_| 1.0, 2.0);
        assert_eq!(l[3], l[4], "{l:?}");
        assert_ne!(l[3], l[2], "{l:?}");
    }

    #[test]
    fn with_no_feature_each_component_is_a_segment() {
        let mut edges = path(4);
        edges.extend([(4, 5), (5, 6)]);
        let (o, c) = csr(7, &edges);
        let l = labels_connected(&[], 0.85, (&o, &c), |_| 1.0, 1.0);
        assert_eq!(l, vec![0, 0, 0, 0, 1, 1, 1]);
    }
}
