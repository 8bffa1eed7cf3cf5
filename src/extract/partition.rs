//! From overlapping refined features to per-point output (ALGORITHM.md §4.1).

use crate::aggregate::saliency::Saliency;
use rayon::prelude::*;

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
///
/// Inside a detached component, nested features share their nodes by u instead ([`Nesting`]):
/// a later feature takes a node from the one holding it when one's mask lies within the other's
/// and both lie within a detached feature; the smaller mask takes it while its u is at least
/// the holder's − [`NESTED_TIE`], the larger only with a u above the holder's + [`NESTED_TIE`].
/// A detached component (Γ = Γᶜ = 0: no coupling leaves it) sorts first and would otherwise
/// claim every node of its parts: the 8-part scene's table, detached from the slab, took its
/// four legs in every cell of the issue-4 grid (parts found 3/8 in each), and a leg's mask also
/// holds part of the table's corner (where the table's u is higher, so the corner stays with it).
/// Attached parts keep the paper's order: there a smaller nested feature is a piece of its part
/// (measured: letting it win everywhere cut a layout part to IoU 0.81–0.84). On the grid the
/// nesting moved the means from 0.860 / 0.744 / 119 parts to 0.863 / 0.746 / 121, with every leg
/// found at 1M points and uniform density (README).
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
    let nesting = Nesting::new(&order, delta2);
    let mut provisional = vec![u64::MAX; n];
    // The holder's u, where the nesting applies.
    let mut held = vec![0.0f64; if nesting.any() { n } else { 0 }];
    for (rank, f) in order.iter().enumerate() {
        for &(i, u) in &f.indicator {
            let i = i as usize;
            if u <= delta2 {
                continue;
            }
            let holder = provisional[i];
            let take = holder == u64::MAX
                || (nesting.any() && nesting.takes(rank, holder as usize, u, held[i]));
            if take {
                provisional[i] = rank as u64;
                if let Some(h) = held.get_mut(i) {
                    *h = u;
                }
            }
        }
    }
    (provisional, order.len() as u64)
}

/// How far below the holder's u a smaller nested feature's u may be and still take a node
/// ([`claims`]). The refined indicators are near 0 or 1 away from the boundaries: on the 8-part
/// scenes 0.02, 0.05, 0.1, 0.2, 0.3 and 0.6 gave the same labels.
pub const NESTED_TIE: f64 = 0.05;

/// A mask lies within another when this fraction of its nodes is in the other's.
pub const NESTED_WITHIN: f64 = 0.9;

/// A refined indicator's mask: its nodes with u above `delta2`, ascending (the indicator's order).
pub fn mask_of(indicator: &[(u32, f64)], delta2: f64) -> Vec<u32> {
    indicator
        .iter()
        .filter(|e| e.1 > delta2)
        .map(|e| e.0)
        .collect()
}

/// Whether at least `share` of the (non-empty) sorted mask `inner` lies in the sorted mask
/// `outer`.
pub fn lies_within(inner: &[u32], outer: &[u32], share: f64) -> bool {
    let (mut x, mut y, mut common) = (0, 0, 0usize);
    while x < inner.len() && y < outer.len() {
        match inner[x].cmp(&outer[y]) {
            std::cmp::Ordering::Less => x += 1,
            std::cmp::Ordering::Greater => y += 1,
            std::cmp::Ordering::Equal => {
                common += 1;
                x += 1;
                y += 1;
            }
        }
    }
    !inner.is_empty() && common as f64 >= share * inner.len() as f64
}

/// Which features (in claim order) lie within which, among those within a detached feature
/// (Γ = 0 exactly: the aggregate has no coupling to the rest of its level).
struct Nesting {
    /// (inner, outer) pairs: the inner mask is smaller and lies within the outer, and the outer
    /// is a detached feature or lies within one.
    within: std::collections::BTreeSet<(usize, usize)>,
}

impl Nesting {
    fn new(order: &[&Feature], delta2: f64) -> Nesting {
        let detached: Vec<usize> = (0..order.len())
            .filter(|&r| order[r].saliency.gamma == 0.0)
            .collect();
        let mut nesting = Nesting {
            within: Default::default(),
        };
        if detached.is_empty() {
            return nesting;
        }
        let masks: Vec<Vec<u32>> = order
            .iter()
            .map(|f| mask_of(&f.indicator, delta2))
            .collect();
        let lies_within = |g: usize, f: usize| lies_within(&masks[g], &masks[f], NESTED_WITHIN);
        // The features within a detached one (the detached ones included).
        let members: Vec<usize> = (0..order.len())
            .filter(|&f| detached.iter().any(|&d| f == d || lies_within(f, d)))
            .collect();
        for &f in &members {
            for g in 0..order.len() {
                if g != f && masks[g].len() < masks[f].len() && lies_within(g, f) {
                    nesting.within.insert((g, f));
                }
            }
        }
        nesting
    }

    /// Whether any pair nests (else the claims are the paper's).
    fn any(&self) -> bool {
        !self.within.is_empty()
    }

    /// Whether feature `rank`, with `u` at a node, takes it from `holder`, whose u there is
    /// `held`.
    fn takes(&self, rank: usize, holder: usize, u: f64, held: f64) -> bool {
        if self.within.contains(&(rank, holder)) {
            u >= held - NESTED_TIE
        } else if self.within.contains(&(holder, rank)) {
            u > held + NESTED_TIE
        } else {
            false
        }
    }
}

/// Dense ids 0.. ordered by decreasing segment size (ties: by the segment's smallest node).
///
/// The nodes come in Morton order, so labels run in long stretches: each map is consulted once
/// per run, not per node (the partition stage at 1M points 0.13 → 0.11 s).
pub(crate) fn densify(provisional: Vec<u64>) -> Vec<i32> {
    let mut stats: std::collections::BTreeMap<u64, (usize, usize)> =
        std::collections::BTreeMap::new();
    let mut start = 0;
    for run in provisional.chunk_by(|a, b| a == b) {
        let e = stats.entry(run[0]).or_insert((0, start));
        e.0 += run.len();
        start += run.len();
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
    let mut out = Vec::with_capacity(provisional.len());
    for run in provisional.chunk_by(|a, b| a == b) {
        let d = dense[&run[0]];
        out.extend(std::iter::repeat_n(d, run.len()));
    }
    out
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
/// Complexity: O(N + E) (union-find with path halving). Parallel over one range of nodes a
/// thread: each joins the edges inside its range in its own part of the forest, then the edges
/// between ranges (few: the nodes are in Morton order) are joined in order. A union makes the
/// smaller root the parent, so every root is its piece's smallest node, and the result is the
/// same for any thread count. Serially it was most of the `partition` stage at 1M points
/// (0.07 of 0.11 s).
pub(crate) fn pieces(
    n: usize,
    graph: (&[usize], &[u32]),
    joined: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<u32> {
    pieces_in(n, graph, joined, rayon::current_num_threads())
}

/// [`pieces`] in `parts` ranges.
fn pieces_in(
    n: usize,
    (offsets, cols): (&[usize], &[u32]),
    joined: impl Fn(usize, usize) -> bool + Sync,
    parts: usize,
) -> Vec<u32> {
    /// The root of `x` in a forest whose entries are indices from `base` on, halving the path.
    fn find(parent: &mut [u32], base: usize, mut x: u32) -> u32 {
        while parent[x as usize - base] != x {
            let g = parent[parent[x as usize - base] as usize - base];
            parent[x as usize - base] = g;
            x = g;
        }
        x
    }
    fn union(parent: &mut [u32], base: usize, i: u32, j: u32) {
        let (a, b) = (find(parent, base, i), find(parent, base, j));
        if a != b {
            parent[a.max(b) as usize - base] = a.min(b);
        }
    }
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let per = n.div_ceil(parts.max(1)).max(1);
    let between: Vec<Vec<(u32, u32)>> = parent
        .par_chunks_mut(per)
        .enumerate()
        .map(|(p, part)| {
            let (lo, hi) = (p * per, p * per + part.len());
            let mut between = Vec::new();
            for i in lo..hi {
                for &j in &cols[offsets[i]..offsets[i + 1]] {
                    let j = j as usize;
                    if j > i && joined(i, j) {
                        if j < hi {
                            union(part, lo, i as u32, j as u32);
                        } else {
                            between.push((i as u32, j as u32));
                        }
                    }
                }
            }
            between
        })
        .collect();
    for &(i, j) in between.iter().flatten() {
        union(&mut parent, 0, i, j);
    }
    let parent = &parent;
    (0..n as u32)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|mut x| {
            while parent[x as usize] != x {
                x = parent[x as usize];
            }
            x
        })
        .collect()
}

/// `label` per fine node with [`Rest::Connected`]: features claim their masks as in [`labels`];
/// the nodes left are split into the connected pieces of the fine graph (`offsets`, `cols`:
/// symmetric CSR) among them, and a piece of area below `min_area` joins the neighbouring
/// segment (feature or piece) it shares the most edges with (ties: the earlier one), unless it
/// touches none. With `snap` (the normals per node and the sweeps), the boundaries are then
/// moved onto the creases ([`snap_boundaries`]).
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
    snap: Option<(&[[f32; 3]], Snap)>,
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
    // Once per run of equal labels (the nodes are in Morton order).
    if !resolved.is_empty() {
        for run in provisional.chunk_by_mut(|a, b| a == b) {
            if let Some(&t) = resolved.get(&run[0]) {
                run.fill(t);
            }
        }
    }
    if let Some((normals, snap)) = snap {
        snap_boundaries(&mut provisional, (offsets, cols), normals, snap);
    }
    densify(provisional)
}

/// How far [`snap_boundaries`] moves the label boundaries, and how sharply it weighs normals.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Snap {
    /// Sweeps (each moves a boundary by at most one graph edge); 0 disables.
    pub sweeps: usize,
    /// ν: a neighbour's vote is exp(−ν θ), θ ∈ [0, π/2] the angle between the two normals.
    pub nu: f64,
}

/// The default [`Snap::sweeps`].
pub const SNAP_SWEEPS: usize = 8;

/// The default [`Snap::nu`].
pub const SNAP_NU: f64 = 5.0;

impl Default for Snap {
    /// Measured on the issue-4 grid (mean ARI / mean worst / parts found; without: 0.853 /
    /// 0.737 / 111): ν 5 with 8 sweeps 0.860 / 0.744 / 119, ν 10 0.859 / 0.744 / 119, ν 2
    /// 0.858 / 0.742 / 117. ν 5 on the seed-2 grid 0.827 / 0.715 / 123 (without: 0.820 / 0.710 /
    /// 119), the held-out layouts 0.913 / 0.655 / 18 (0.902 / 0.646 / 18), the blocks with
    /// `--planar` 0.937 / 0.897 / 573 faces (0.930 / 0.884 / 504). Moving only when the best
    /// label's votes exceed 1.5× the point's own: blocks 0.939 / 0.897 / 603, but the grid 0.856
    /// / 0.741 / 118 and building.ply 0.786 (0.792).
    fn default() -> Self {
        Snap {
            sweeps: SNAP_SWEEPS,
            nu: SNAP_NU,
        }
    }
}

/// Moves label boundaries onto the creases: in each sweep every point with a neighbour of another
/// label takes the neighbouring label whose points' normals agree best with its own (the sum of
/// exp(−ν θ_ij) over the neighbours of that label), when that sum beats its own label's.
/// Returns the number of moves.
///
/// Why: a boundary comes from ω, whose curvature term is raised over the whole k_geom
/// neighbourhood of a crease, and from the refinement's thresholds, so it often runs a few
/// spacings off the crease in ragged strips (parts on a slab lost 5–10% of their points to it at
/// 100k). Across a crease the normals differ by the crease's angle and a neighbour there votes
/// almost nothing; on a face they agree, so a point on the wrong side of a crease is outvoted by
/// its face's label once enough of its neighbours there carry it. A boundary moves at most one
/// edge per sweep, and a straight one across a flat face, where only the counts vote, stays put.
/// Layout 1 of the issue-4 grid at 100k points: 271, 357, 456 and 513 points change after 1, 2,
/// 4 and 8 sweeps, 434 of the 513 onto their true part, and every part's best IoU rises
/// (0.893 → 0.908 the weakest).
///
/// # Complexity
/// O(E) for the first sweep, then the moved points' neighbourhoods only; each sweep decides in
/// parallel from the labels before it (Jacobi), ties by the smaller label, so the result is the
/// same for any thread count.
pub fn snap_boundaries(
    label: &mut [u64],
    (offsets, cols): (&[usize], &[u32]),
    normals: &[[f32; 3]],
    snap: Snap,
) -> usize {
    let n = label.len();
    let row = |i: usize| &cols[offsets[i]..offsets[i + 1]];
    let on_boundary =
        |i: usize, label: &[u64]| row(i).iter().any(|&j| label[j as usize] != label[i]);
    // The label point i moves to, if any.
    let decide = |i: usize, label: &[u64]| -> Option<u64> {
        let ni = normals[i];
        if !ni[0].is_finite() || !on_boundary(i, label) {
            return None;
        }
        let mut votes: Vec<(u64, f64)> = Vec::new();
        for &j in row(i) {
            let nj = normals[j as usize];
            if !nj[0].is_finite() {
                continue;
            }
            let c = (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2])
                .abs()
                .min(1.0);
            let v = (-snap.nu * f64::from(c.acos())).exp();
            let l = label[j as usize];
            match votes.iter_mut().find(|e| e.0 == l) {
                Some(e) => e.1 += v,
                None => votes.push((l, v)),
            }
        }
        let own = label[i];
        let mine = votes.iter().find(|e| e.0 == own).map_or(0.0, |e| e.1);
        let best = votes
            .iter()
            .filter(|e| e.0 != own)
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))?;
        (best.1 > mine).then_some(best.0)
    };
    let mut active: Vec<u32> = (0..n as u32)
        .into_par_iter()
        .with_min_len(1 << 12)
        .filter(|&i| on_boundary(i as usize, label))
        .collect();
    let mut moved = 0;
    for _ in 0..snap.sweeps {
        let moves: Vec<(u32, u64)> = active
            .par_iter()
            .with_min_len(1 << 10)
            .filter_map(|&i| decide(i as usize, label).map(|l| (i, l)))
            .collect();
        if moves.is_empty() {
            break;
        }
        for &(i, l) in &moves {
            label[i as usize] = l;
        }
        moved += moves.len();
        // Only the moved points and their neighbours can decide differently next sweep.
        active.clear();
        for &(i, _) in &moves {
            active.push(i);
            active.extend_from_slice(row(i as usize));
        }
        active.par_sort_unstable();
        active.dedup();
    }
    moved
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
    fn pieces_are_the_same_in_any_number_of_parts() {
        // A random sparse symmetric graph with long edges between the parts, and a filter.
        let n = 500;
        let mut x = 11u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut rows: Vec<Vec<u32>> = vec![Vec::new(); n];
        for i in 0..n {
            for _ in 0..2 {
                let j = if next() % 4 == 0 {
                    (next() % n as u64) as usize
                } else {
                    (i + 1 + (next() % 3) as usize).min(n - 1)
                };
                if j != i && !rows[i].contains(&(j as u32)) {
                    rows[i].push(j as u32);
                    rows[j].push(i as u32);
                }
            }
        }
        let mut offsets = vec![0];
        let mut cols = Vec::new();
        for r in &mut rows {
            r.sort_unstable();
            cols.extend_from_slice(r);
            offsets.push(cols.len());
        }
        let cut: Vec<bool> = (0..n).map(|_| next() % 5 == 0).collect();
        let joined = |i: usize, j: usize| !cut[i] && !cut[j];
        let one = pieces_in(n, (&offsets, &cols), joined, 1);
        // Every root is its piece's smallest node, and joined neighbours share it.
        for i in 0..n {
            assert!(one[i] as usize <= i && one[one[i] as usize] == one[i]);
            for &j in &cols[offsets[i]..offsets[i + 1]] {
                if joined(i, j as usize) {
                    assert_eq!(one[i], one[j as usize]);
                }
            }
        }
        assert!(
            one.iter()
                .enumerate()
                .filter(|(i, &r)| *i == r as usize)
                .count()
                > 10
        );
        for parts in [2, 3, 7, 1000] {
            assert_eq!(
                pieces_in(n, (&offsets, &cols), joined, parts),
                one,
                "{parts}"
            );
        }
    }

    #[test]
    fn a_feature_cut_out_of_a_path_leaves_two_pieces() {
        let (o, c) = csr(10, &path(10));
        let l = labels_connected(&[feature(0, &[4, 5])], 0.85, (&o, &c), |_| 1.0, 2.0, None);
        // Pieces {0..3} and {6..9} (4 nodes each), the feature {4, 5}.
        assert_eq!(l, vec![0, 0, 0, 0, 2, 2, 1, 1, 1, 1]);
    }

    #[test]
    fn small_pieces_join_their_neighbour() {
        let (o, c) = csr(10, &path(10));
        // Both pieces (area 4) are below the smallest part (5): they join the feature.
        let l = labels_connected(&[feature(0, &[4, 5])], 0.85, (&o, &c), |_| 1.0, 5.0, None);
        assert_eq!(l, vec![0; 10]);
        // A lone node between two features joins the one it shares more edges with.
        let mut edges = path(7);
        edges.push((3, 5));
        let (o, c) = csr(7, &edges);
        let f = [feature(0, &[0, 1, 2]), feature(1, &[4, 5, 6])];
        let l = labels_connected(&f, 0.85, (&o, &c), |_| 1.0, 2.0, None);
        assert_eq!(l[3], l[4], "{l:?}");
        assert_ne!(l[3], l[2], "{l:?}");
    }

    /// A strip `w` points wide of an L-shaped sheet: `s` along the profile, the first `crease`
    /// rows flat (normal z), the rest upright (normal x); 8-neighbour grid. Node `s * w + y`.
    fn sheet(rows: usize, w: usize, crease: usize) -> (Vec<usize>, Vec<u32>, Vec<[f32; 3]>) {
        let mut edges = Vec::new();
        for s in 0..rows {
            for y in 0..w {
                for (ds, dy) in [(0, 1), (1, -1), (1, 0), (1, 1)] {
                    let (t, z) = (s as i64 + ds, y as i64 + dy);
                    if t < rows as i64 && (0..w as i64).contains(&z) {
                        edges.push(((s * w + y) as u32, (t as usize * w + z as usize) as u32));
                    }
                }
            }
        }
        let (o, c) = csr(rows * w, &edges);
        let normals = (0..rows * w)
            .map(|i| {
                if i / w < crease {
                    [0.0, 0.0, 1.0]
                } else {
                    [1.0, 0.0, 0.0]
                }
            })
            .collect();
        (o, c, normals)
    }

    #[test]
    fn snapping_returns_a_strip_across_a_crease_to_its_face() {
        let (rows, w, crease) = (12, 6, 6);
        let (o, c, normals) = sheet(rows, w, crease);
        // Label 0 reaches one row past the crease onto the upright face.
        let mut label: Vec<u64> = (0..rows * w).map(|i| u64::from(i / w > crease)).collect();
        let moved = snap_boundaries(&mut label, (&o, &c), &normals, Snap::default());
        let want: Vec<u64> = (0..rows * w).map(|i| u64::from(i / w >= crease)).collect();
        assert_eq!(label, want);
        assert_eq!(moved, w);
    }

    #[test]
    fn snapping_leaves_a_straight_boundary_on_a_flat_face() {
        let (rows, w) = (12, 6);
        // Every normal alike: only the counts vote, and a straight boundary keeps its place.
        let (o, c, normals) = sheet(rows, w, rows);
        let mut label: Vec<u64> = (0..rows * w).map(|i| u64::from(i / w >= 4)).collect();
        let before = label.clone();
        assert_eq!(
            snap_boundaries(&mut label, (&o, &c), &normals, Snap::default()),
            0
        );
        assert_eq!(label, before);
    }

    #[test]
    fn a_part_nested_in_a_detached_feature_takes_its_nodes() {
        // A table (nodes 0..10, no coupling to the rest: Γ = Γᶜ = 0) and a leg (6..10) whose
        // mask also reaches the table's corner (node 5, where the table's u is higher).
        let table = feature(0, &(0..10).collect::<Vec<_>>());
        let mut leg = feature(1, &[6, 7, 8, 9]);
        leg.saliency.gamma = 0.2;
        leg.indicator.insert(0, (5, 0.6));
        let (claimed, _) = claims(10, &[table.clone(), leg.clone()], 0.5);
        assert_eq!(claimed, vec![0, 0, 0, 0, 0, 0, 1, 1, 1, 1]);
        // A leg whose u is well below the table's keeps to the paper's order.
        let mut faint = leg.clone();
        faint.indicator = (5..10).map(|i| (i, 0.7)).collect();
        let (claimed, _) = claims(10, &[table.clone(), faint], 0.5);
        assert_eq!(claimed, vec![0; 10]);
        // An attached table (Γ > 0) keeps its nodes: there a nested feature is a piece of its part.
        let mut attached = table;
        attached.saliency.gamma = 0.1;
        let (claimed, _) = claims(10, &[attached, leg], 0.5);
        assert_eq!(claimed, vec![0; 10]);
    }

    #[test]
    fn with_no_feature_each_component_is_a_segment() {
        let mut edges = path(4);
        edges.extend([(4, 5), (5, 6)]);
        let (o, c) = csr(7, &edges);
        let l = labels_connected(&[], 0.85, (&o, &c), |_| 1.0, 1.0, None);
        assert_eq!(l, vec![0, 0, 0, 0, 1, 1, 1]);
    }
}
