//! `--rest planes` (the `--planar` default) \[R\]: neighbouring segments merge while their union
//! stays a plane.
//!
//! On a piecewise-planar scan the hierarchy finds a large plane as several salient pieces (each
//! aggregate's boundary to the next piece of the same plane is weak, so its Γᶜ is small), and
//! the connected rest of the surface joins planes that meet at an edge. Here the points no
//! feature claims take their aggregate at the coarsest level that still has 1/s1 aggregates
//! (each smaller than the smallest part), and then segments, features included, merge greedily:
//! the pair whose union's thickness grows least over the larger segment's first, while
//! - their plane normals differ by at most `max_angle`,
//! - the union is flat: √(λ₀/λ₁) ≤ `flatness`, with λ₀ ≤ λ₁ ≤ λ₂ the eigenvalues of the union's
//!   area-weighted covariance (its rms thickness over its rms width in its narrower direction),
//! - and its rms thickness is at most `max_growth` times the larger segment's (the two sides of a
//!   thin plate are parallel and flat together, but not one plane; a segment wrapping the
//!   plate's edge must not become a bridge that thickens step by step until both sides fit).
//!
//! Segments then below a tenth of s1 join a neighbour, and boundary points snap to the nearer
//! plane ([`snap_boundaries`]).
//!
//! The flatness test is relative to the union's extent, so it holds for thick real walls
//! (windows, recesses, noise) and still refuses two planes meeting at an edge. Measured on
//! `building.ply` (ARI against `segment_index`, full file and three 70% subsamples):
//! flatness 0.2 with angle 60° gives 0.76–0.79 before snapping (0.75–0.79 after); without the angle test a wide wall absorbs
//! narrow perpendicular ledges (0.72–0.74); the plane-fit residual against an absolute noise
//! scale (a multiple of the median k-NN plane residual) merges too little on thick walls (≤ 0.53).
//! On `hagg generate blocks` (its faces as truth) the growth cap keeps the ground slab's top and
//! bottom apart: at 100k points and 0.1% noise, layouts 1 and 2, ARI 0.54 / 0.53 without it,
//! 0.91 / 0.90 with it (caps 2–5 alike); over the sweep's 24 cells (25k–1M points, noise
//! 0.05–0.3%, uniform and falloff 10, layouts 1–3) the mean ARI is 0.845, 0.887 with the
//! snapping. Against the pair's
//! pooled thickness instead of the larger segment's, edge-wrapping segments bridged the two
//! sides at 0.05% noise: sweep mean 0.783, building.ply within 0.02 of these figures. Against
//! the thinner segment's, building.ply fell to 0.50–0.67.
//!
//! Complexity: O(E) to find the segments' contacts, then O(C log C) for C contacts (a heap of
//! candidate merges, stale entries skipped by version); sequential, so the same for any thread
//! count.

use crate::geometry::eigen::{eigenvalues, eigenvector};
use crate::math::Vec3;
use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap};

/// After merging, segments below this fraction of the smallest part's area (s1) join their
/// most-connected neighbour: the slivers a feature's refined boundary cuts off an aggregate.
/// On `building.ply` 0.01, 0.1 and 0.3 give the same ARI to within 0.004 (full file and three
/// subsamples) and leave 40, 32 and 26 segments (131 without).
pub const SLIVER_OF_S1: f64 = 0.1;

/// When two neighbouring segments are one plane.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PlaneMerge {
    /// Largest √(λ₀/λ₁) of a union (its rms thickness over its narrower rms width).
    pub flatness: f64,
    /// Largest angle between the two segments' plane normals, in degrees.
    pub max_angle: f64,
    /// Largest ratio of the union's rms thickness to the larger segment's.
    pub max_growth: f64,
    /// Boundary snapping sweeps after the merge ([`snap_boundaries`]; 0: none).
    pub snap_sweeps: usize,
}

impl Default for PlaneMerge {
    fn default() -> Self {
        PlaneMerge {
            flatness: 0.2,
            max_angle: 60.0,
            max_growth: 3.0,
            snap_sweeps: 3,
        }
    }
}

/// What the merge did, for the report.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PlaneMergeReport {
    /// The level whose aggregates labelled the points no feature claims.
    pub level: usize,
    /// Segments before merging (connected pieces of the features' claims and the aggregates).
    pub segments_before: usize,
    /// Merges made.
    pub merges: usize,
    /// Segments smaller than the smallest part that then joined a neighbour.
    pub absorbed: usize,
    /// Boundary nodes moved to a nearer neighbouring plane ([`snap_boundaries`]).
    pub snapped: usize,
}

/// Area-weighted moments of a segment, about a common origin.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    w: f64,
    s: [f64; 3],
    ss: [f64; 6],
}

impl Moments {
    fn add_point(&mut self, q: [f64; 3], w: f64) {
        self.w += w;
        for (s, x) in self.s.iter_mut().zip(q) {
            *s += w * x;
        }
        self.ss[0] += w * q[0] * q[0];
        self.ss[1] += w * q[0] * q[1];
        self.ss[2] += w * q[0] * q[2];
        self.ss[3] += w * q[1] * q[1];
        self.ss[4] += w * q[1] * q[2];
        self.ss[5] += w * q[2] * q[2];
    }

    fn plus(&self, o: &Moments) -> Moments {
        let mut m = *self;
        m.w += o.w;
        for a in 0..3 {
            m.s[a] += o.s[a];
        }
        for a in 0..6 {
            m.ss[a] += o.ss[a];
        }
        m
    }

    /// `(λ₀, λ₁, normal)` of the weighted covariance (per unit weight); `None` when the segment
    /// defines no plane (no weight, or its points are collinear).
    fn plane(&self) -> Option<(f64, f64, [f64; 3])> {
        if !(self.w > 0.0) {
            return None;
        }
        let m = [self.s[0] / self.w, self.s[1] / self.w, self.s[2] / self.w];
        let c = [
            self.ss[0] / self.w - m[0] * m[0],
            self.ss[1] / self.w - m[0] * m[1],
            self.ss[2] / self.w - m[0] * m[2],
            self.ss[3] / self.w - m[1] * m[1],
            self.ss[4] / self.w - m[1] * m[2],
            self.ss[5] / self.w - m[2] * m[2],
        ];
        let ev = eigenvalues(&c);
        if !(ev[1] > 1e-12 * ev[2]) {
            return None;
        }
        let n = eigenvector(&c, ev[0])?;
        Some((ev[0].max(0.0), ev[1], n))
    }
}

/// A candidate merge, ordered so that the heap pops the smallest thickness growth first (ties:
/// the smaller pair of segment ids).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    growth: f64,
    a: u32,
    b: u32,
    version: (u32, u32),
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> Ordering {
        o.growth
            .total_cmp(&self.growth)
            .then(o.a.cmp(&self.a))
            .then(o.b.cmp(&self.b))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// The `--rest planes` partition: the segments of `claimed` (the features' claims, with
/// `aggregate` for the rest) cut by `aggregate` (the starting level's aggregate of every node:
/// a feature found on a planar scan may straddle an edge), split into connected pieces, merged
/// into planes by `params`, the pieces then below `sliver_area` joined to a neighbour, and the
/// boundaries snapped to the nearer plane.
/// Returns the labels (dense, by decreasing size) and what was done (`level` left 0).
pub fn partition(
    claimed: &[i32],
    aggregate: &[u32],
    graph: (&[usize], &[u32]),
    xyz: &[Vec3],
    weight: impl Fn(usize) -> f64 + Copy + Sync,
    params: &PlaneMerge,
    sliver_area: f64,
) -> (Vec<i32>, PlaneMergeReport) {
    let pairs: Vec<(i32, u32)> = claimed
        .iter()
        .copied()
        .zip(aggregate.iter().copied())
        .collect();
    let mut label = split_connected(&pairs, graph);
    let segments_before = label.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
    let merges = merge(&mut label, graph, xyz, weight, params);
    let absorbed = absorb_small(&mut label, graph, weight, sliver_area);
    let snapped = snap_boundaries(&mut label, graph, xyz, weight, params.snap_sweeps);
    if snapped > 0 {
        // Moves change the sizes (and may empty a segment): ids dense by size again.
        label = super::partition::densify(label.iter().map(|&l| l as u64).collect());
    }
    let report = PlaneMergeReport {
        level: 0,
        segments_before,
        merges,
        absorbed,
        snapped,
    };
    (label, report)
}

/// Top-down boundary snapping for planes: the pieces' boundaries are those of hard-assigned
/// aggregates, a few spacings off the true edges. In each of `sweeps` Jacobi sweeps every node
/// with a neighbour in another segment moves to the segment, its own or a neighbour's, whose
/// plane (fitted to the segment as the sweep starts) is nearest, ties kept by its own then the
/// first met; stops early when nothing moves. Returns the moves made.
///
/// On `hagg generate blocks` (100k points, 0.1% noise, layout 1) ARI 0.906 → 0.971 and the mean
/// best IoU 0.74 → 0.88 with 3 sweeps; on building.ply the same within 0.02 (thick walls). The
/// distance scaled by each plane's thickness instead: the same on blocks, building.ply 0.01
/// lower; 10 sweeps: building.ply 0.03–0.05 lower.
///
/// Complexity: O(E) per sweep, in parallel over nodes; the same for any thread count.
pub fn snap_boundaries(
    label: &mut [i32],
    (offsets, cols): (&[usize], &[u32]),
    xyz: &[Vec3],
    weight: impl Fn(usize) -> f64 + Sync,
    sweeps: usize,
) -> usize {
    use rayon::prelude::*;
    let segments = label.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
    let mut moved = 0;
    for _ in 0..sweeps {
        let moments = moments_of(label, segments, xyz, &weight);
        // (centroid, normal) per segment; `None` where it defines no plane.
        let planes: Vec<Option<([f64; 3], [f64; 3])>> = moments
            .iter()
            .map(|m| {
                let (_, _, n) = m.plane()?;
                Some(([m.s[0] / m.w, m.s[1] / m.w, m.s[2] / m.w], n))
            })
            .collect();
        let distance = |p: [f64; 3], s: i32| match planes[s as usize] {
            Some((c, n)) => {
                ((p[0] - c[0]) * n[0] + (p[1] - c[1]) * n[1] + (p[2] - c[2]) * n[2]).abs()
            }
            None => f64::INFINITY,
        };
        let current: &[i32] = label;
        let next: Vec<i32> = (0..current.len())
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| {
                let own = current[i];
                let row = &cols[offsets[i]..offsets[i + 1]];
                if row.iter().all(|&j| current[j as usize] == own) {
                    return own;
                }
                let p = relative(xyz, i);
                let mut best = (distance(p, own), own);
                for &j in row {
                    let s = current[j as usize];
                    if s != best.1 && s != own {
                        let d = distance(p, s);
                        if d < best.0 {
                            best = (d, s);
                        }
                    }
                }
                best.1
            })
            .collect();
        let m = next.iter().zip(current).filter(|(a, b)| a != b).count();
        label.copy_from_slice(&next);
        moved += m;
        if m == 0 {
            break;
        }
    }
    moved
}

/// Merges neighbouring segments of `label` (dense ids ≥ 0, one per node) while their union is a
/// plane by `params`; returns the merges made. `label` is rewritten with dense ids ordered by
/// decreasing segment size (ties: by the segment's smallest node), as the partition's are.
///
/// # Parameters
/// - `(offsets, cols)`: the fine graph, symmetric CSR; two segments are neighbours when an edge
///   joins them.
/// - `xyz`: node positions; `weight(i)`: node i's area (its point count for point sets).
pub fn merge(
    label: &mut [i32],
    graph: (&[usize], &[u32]),
    xyz: &[Vec3],
    weight: impl Fn(usize) -> f64,
    params: &PlaneMerge,
) -> usize {
    let segments = label.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
    if segments < 2 {
        return 0;
    }
    let mut moments = moments_of(label, segments, xyz, &weight);
    // Neighbouring segments (the edge counts only say who touches whom).
    let mut contacts = contacts_of(label, segments, graph);
    let mut version = vec![0u32; segments];
    let candidate = |moments: &[Moments], version: &[u32], a: u32, b: u32| -> Option<Candidate> {
        let (a, b) = (a.min(b), a.max(b));
        let (ma, mb) = (&moments[a as usize], &moments[b as usize]);
        let (va, _, na) = ma.plane()?;
        let (vb, _, nb) = mb.plane()?;
        let d = (na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]).abs();
        if d.min(1.0).acos().to_degrees() > params.max_angle {
            return None;
        }
        let u = ma.plus(mb);
        let (vu, lu, _) = u.plane()?;
        if vu > params.flatness * params.flatness * lu {
            return None;
        }
        // The union's thickness against the larger segment's (what it grows into), floored at
        // 1e-5 of the union's width so that exactly flat pieces (noise-free data) compare their
        // rounding noise with nothing smaller.
        let reference = if ma.w >= mb.w { va } else { vb }.max(1e-10 * lu);
        let growth = (vu / reference).sqrt();
        if growth > params.max_growth {
            return None;
        }
        Some(Candidate {
            growth,
            a,
            b,
            version: (version[a as usize], version[b as usize]),
        })
    };
    let mut heap = BinaryHeap::new();
    for a in 0..segments as u32 {
        for &b in contacts[a as usize].keys() {
            if a < b {
                heap.extend(candidate(&moments, &version, a, b));
            }
        }
    }
    let mut into: Vec<u32> = (0..segments as u32).collect();
    let mut merges = 0;
    while let Some(c) = heap.pop() {
        if c.version != (version[c.a as usize], version[c.b as usize]) {
            continue;
        }
        // b joins a (the smaller id), with its moments and its contacts.
        let (a, b) = (c.a as usize, c.b as usize);
        moments[a] = moments[a].plus(&moments[b]);
        moments[b] = Moments::default();
        into[b] = c.a;
        version[a] += 1;
        version[b] += 1;
        merges += 1;
        join(&mut contacts, c.b, c.a);
        for &o in contacts[a].keys() {
            heap.extend(candidate(&moments, &version, c.a, o));
        }
    }
    if merges > 0 {
        relabel(label, &into);
    }
    merges
}

/// Per segment, its area-weighted moments (positions about `xyz[0]`).
fn moments_of(
    label: &[i32],
    segments: usize,
    xyz: &[Vec3],
    weight: impl Fn(usize) -> f64,
) -> Vec<Moments> {
    let mut moments = vec![Moments::default(); segments];
    for (i, &l) in label.iter().enumerate() {
        moments[l as usize].add_point(relative(xyz, i), weight(i));
    }
    moments
}

/// Node `i`'s position about `xyz[0]`, in f64.
fn relative(xyz: &[Vec3], i: usize) -> [f64; 3] {
    std::array::from_fn(|a| (xyz[i][a] - xyz[0][a]) as f64)
}

/// Per segment, its neighbouring segments and how many edges join them.
fn contacts_of(
    label: &[i32],
    segments: usize,
    (offsets, cols): (&[usize], &[u32]),
) -> Vec<BTreeMap<u32, u32>> {
    let mut contacts = vec![BTreeMap::new(); segments];
    for (i, &li) in label.iter().enumerate() {
        for &j in &cols[offsets[i]..offsets[i + 1]] {
            let lj = label[j as usize];
            if li != lj {
                *contacts[li as usize].entry(lj as u32).or_default() += 1;
            }
        }
    }
    contacts
}

/// Segment `from` joins `to`: its contacts become `to`'s, and its neighbours' point at `to`.
fn join(contacts: &mut [BTreeMap<u32, u32>], from: u32, to: u32) {
    let moved = std::mem::take(&mut contacts[from as usize]);
    for (&o, &count) in &moved {
        contacts[o as usize].remove(&from);
        if o != to {
            *contacts[o as usize].entry(to).or_default() += count;
            *contacts[to as usize].entry(o).or_default() += count;
        }
    }
}

/// Each node takes the segment its segment finally joined (`into`: a joined segment's target,
/// a segment's own id otherwise); ids dense by size again.
fn relabel(label: &mut [i32], into: &[u32]) {
    let root = |mut s: u32| {
        while into[s as usize] != s {
            s = into[s as usize];
        }
        s
    };
    let provisional: Vec<u64> = label.iter().map(|&l| root(l as u32) as u64).collect();
    label.copy_from_slice(&super::partition::densify(provisional));
}

/// The connected pieces of equal `key`s in the graph, dense ids by size as [`merge`] gives them
/// (an aggregate a feature cuts through, or one the interpolation left in pieces, is not one
/// plane).
pub fn split_connected<K: PartialEq + Sync>(key: &[K], graph: (&[usize], &[u32])) -> Vec<i32> {
    let root = super::partition::pieces(key.len(), graph, |i, j| key[i] == key[j]);
    super::partition::densify(root.into_iter().map(u64::from).collect())
}

/// Segments of area below `min_area` (smaller than the smallest part) join the neighbouring
/// segment they share the most edges with (ties: the smaller id), smallest first, so that a
/// sliver left between a feature's boundary and an aggregate's ends in one of them; a segment
/// touching no other stays. Returns how many joined; dense ids as [`merge`] gives them.
pub fn absorb_small(
    label: &mut [i32],
    graph: (&[usize], &[u32]),
    weight: impl Fn(usize) -> f64,
    min_area: f64,
) -> usize {
    let segments = label.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
    let mut area = vec![0.0f64; segments];
    for (i, &l) in label.iter().enumerate() {
        area[l as usize] += weight(i);
    }
    let mut contacts = contacts_of(label, segments, graph);
    let mut order: Vec<u32> = (0..segments as u32)
        .filter(|&s| area[s as usize] < min_area)
        .collect();
    order.sort_by(|&a, &b| {
        area[a as usize]
            .total_cmp(&area[b as usize])
            .then(a.cmp(&b))
    });
    let mut into: Vec<u32> = (0..segments as u32).collect();
    let mut joined = 0;
    for s in order {
        let Some((&t, _)) = contacts[s as usize]
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
        else {
            continue;
        };
        // s joins t: its area and contacts move to t.
        into[s as usize] = t;
        area[t as usize] += area[s as usize];
        joined += 1;
        join(&mut contacts, s, t);
    }
    if joined > 0 {
        relabel(label, &into);
    }
    joined
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extract::partition::tests::csr;

    /// A `side` × `side` grid of unit spacing on the plane through `origin` spanned by `u`, `v`
    /// (4-neighbour edges), appended to `xyz` and `edges`.
    fn grid(
        xyz: &mut Vec<Vec3>,
        edges: &mut Vec<(u32, u32)>,
        side: usize,
        origin: [f32; 3],
        u: [f32; 3],
        v: [f32; 3],
    ) -> std::ops::Range<usize> {
        let start = xyz.len();
        for r in 0..side {
            for c in 0..side {
                let (a, b) = (r as f32, c as f32);
                xyz.push(std::array::from_fn(|k| origin[k] + a * u[k] + b * v[k]));
                let i = (start + r * side + c) as u32;
                if c > 0 {
                    edges.push((i - 1, i));
                }
                if r > 0 {
                    edges.push((i - side as u32, i));
                }
            }
        }
        start..xyz.len()
    }

    /// A floor split into four quarter segments, with a wall standing on one edge of it (its own
    /// two segments): the floor's quarters become one plane, the wall's halves another, and the
    /// wall never joins the floor.
    #[test]
    fn coplanar_pieces_merge_and_a_wall_stays_apart() {
        let (mut xyz, mut edges) = (Vec::new(), Vec::new());
        let floor = grid(
            &mut xyz,
            &mut edges,
            20,
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        );
        let wall = grid(
            &mut xyz,
            &mut edges,
            20,
            [0.0, 19.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        // The wall's bottom row touches the floor's last row.
        for c in 0..20u32 {
            edges.push((19 * 20 + c, wall.start as u32 + c * 20));
        }
        let mut label = vec![0i32; xyz.len()];
        for i in floor.clone() {
            let (r, c) = ((i - floor.start) / 20, (i - floor.start) % 20);
            label[i] = (r / 10 * 2 + c / 10) as i32;
        }
        for i in wall.clone() {
            label[i] = 4 + ((i - wall.start) % 20 / 10) as i32;
        }
        let (o, c) = csr(xyz.len(), &edges);
        let merges = merge(&mut label, (&o, &c), &xyz, |_| 1.0, &PlaneMerge::default());
        assert_eq!(merges, 4, "{label:?}");
        assert!(floor.clone().all(|i| label[i] == label[floor.start]));
        assert!(wall.clone().all(|i| label[i] == label[wall.start]));
        assert_ne!(label[floor.start], label[wall.start]);
    }

    /// Two parallel 20 × 20 planes one unit apart, touching along a seam (the two sides of a
    /// thin plate): their union's rms thickness 0.5 over its narrower rms width 5.8 is 0.087, so
    /// flatness 0.01 refuses them and 0.1 would not; the growth cap does (each side is exactly
    /// flat: the thickness grows 10⁴-fold over the floor of 1e-5 of the width), unless lifted.
    #[test]
    fn flatness_and_growth_decide_for_parallel_offset_planes() {
        let (mut xyz, mut edges) = (Vec::new(), Vec::new());
        grid(
            &mut xyz,
            &mut edges,
            20,
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        );
        let b = grid(
            &mut xyz,
            &mut edges,
            20,
            [0.0, 20.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        );
        for c in 0..20u32 {
            edges.push((19 * 20 + c, b.start as u32 + c));
        }
        let (o, c) = csr(xyz.len(), &edges);
        let labels: Vec<i32> = (0..xyz.len()).map(|i| (i >= b.start) as i32).collect();
        let count = |flatness: f64, max_growth: f64| {
            let mut l = labels.clone();
            let p = PlaneMerge {
                flatness,
                max_angle: 1.0,
                max_growth,
                ..Default::default()
            };
            let merges = merge(&mut l, (&o, &c), &xyz, |_| 1.0, &p);
            assert_eq!(merges == 0, l == labels);
            merges
        };
        assert_eq!(count(0.01, f64::INFINITY), 0);
        assert_eq!(count(0.1, f64::INFINITY), 1);
        assert_eq!(count(0.1, PlaneMerge::default().max_growth), 0);
    }

    /// A segment in two pieces becomes two segments; a sliver (one node) joins the neighbour it
    /// shares the most edges with, and a segment above the area limit stays.
    #[test]
    fn pieces_split_and_slivers_join() {
        // Path 0-1-2-3-4-5-6 and an extra edge 3-5: labels a a b a a c c.
        let mut edges: Vec<(u32, u32)> = (0..6).map(|i| (i, i + 1)).collect();
        edges.push((3, 5));
        let (o, c) = csr(7, &edges);
        let label = split_connected(&[0, 0, 1, 0, 0, 2, 2], (&o, &c));
        // Pieces by size: {3,4}, {5,6} and {0,1} of two nodes, {2} of one.
        assert_ne!(label[0], label[3], "{label:?}");
        assert_eq!(label[3], label[4]);
        assert_eq!(label[5], label[6]);
        let mut l = label.clone();
        assert_eq!(absorb_small(&mut l, (&o, &c), |_| 1.0, 1.5), 1);
        // Node 2 touches {0,1} and {3,4} by one edge each: the smaller id wins.
        let first = label[0].min(label[3]);
        let winner = if first == label[0] { 0 } else { 3 };
        assert_eq!(l[2], l[winner], "{l:?}");
        assert_eq!(l.iter().max(), Some(&2));
        // With every segment below the limit, all end as one (each touches another).
        let mut l = label.clone();
        absorb_small(&mut l, (&o, &c), |_| 1.0, 2.5);
        assert!(l.iter().all(|&x| x == l[0]), "{l:?}");
    }

    /// A narrow ledge (40 × 2) standing on a wide floor (40 × 40) is flat enough to pass the
    /// flatness test with it (√(λ₀/λ₁) ≈ 0.03), so the angle test keeps it apart.
    #[test]
    fn the_angle_test_keeps_a_ledge_off_a_wide_plane() {
        let (mut xyz, mut edges) = (Vec::new(), Vec::new());
        grid(
            &mut xyz,
            &mut edges,
            40,
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        );
        let start = xyz.len();
        for r in 1..=2 {
            for c in 0..40 {
                xyz.push([c as f32, 39.0, r as f32]);
                let i = xyz.len() as u32 - 1;
                edges.push((if r == 1 { 39 * 40 + c } else { i - 40 }, i));
            }
        }
        let (o, c) = csr(xyz.len(), &edges);
        let labels: Vec<i32> = (0..xyz.len()).map(|i| (i >= start) as i32).collect();
        let mut l = labels.clone();
        assert_eq!(
            merge(&mut l, (&o, &c), &xyz, |_| 1.0, &PlaneMerge::default()),
            0
        );
        // Both are exactly flat, so the growth cap would refuse them too: lifted here.
        let no_angle = PlaneMerge {
            max_angle: 90.0,
            max_growth: f64::INFINITY,
            ..Default::default()
        };
        let mut l = labels.clone();
        assert_eq!(merge(&mut l, (&o, &c), &xyz, |_| 1.0, &no_angle), 1);
    }

    /// A floor whose last two rows were labelled as the wall standing behind it: each sweep moves
    /// the rows that touch the floor back to it (the floor's plane is nearer), so two sweeps
    /// restore the truth and the third finds nothing to move.
    #[test]
    fn snapping_moves_a_boundary_back_to_its_plane() {
        let (mut xyz, mut edges) = (Vec::new(), Vec::new());
        let floor = grid(
            &mut xyz,
            &mut edges,
            20,
            [0.0; 3],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
        );
        let wall = grid(
            &mut xyz,
            &mut edges,
            20,
            [0.0, 20.0, 1.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
        );
        // Floor row r is at y = r; the wall's bottom row (z = 1) touches the floor's last row.
        for c in 0..20u32 {
            edges.push((19 * 20 + c, wall.start as u32 + c));
        }
        let (o, c) = csr(xyz.len(), &edges);
        let truth: Vec<i32> = (0..xyz.len()).map(|i| (i >= wall.start) as i32).collect();
        let mut label = truth.clone();
        label[floor.start + 18 * 20..floor.end].fill(1);
        let mut one = label.clone();
        assert_eq!(snap_boundaries(&mut one, (&o, &c), &xyz, |_| 1.0, 1), 20);
        assert_ne!(one, truth, "one sweep moves one row");
        assert_eq!(snap_boundaries(&mut label, (&o, &c), &xyz, |_| 1.0, 3), 40);
        assert_eq!(label, truth);
    }
}
