//! Consistent normal orientation for point sets that come without normals (Hoppe et al. 1992).
//!
//! ```text
//!  anchors: voxelise the points (side 2.5 spacings, at most 256 a side), flood the empty voxels
//!    from outside the bounding box; a point whose normal leads to an outside voxel one way and
//!    to an enclosed one the other way votes for that sign; a point whose graph neighbourhood
//!    (itself included) votes 60% one way is an anchor with that orientation
//!  the points reached from the anchors, and the regions without anchors smaller than the
//!    larger of 256 points and 0.5% of all: a spanning forest grown from all anchors at once,
//!    most parallel normals first (Prim's order, the angle between the two normals in 64
//!    buckets); each normal flipped to agree with the one it was reached from, or, where the
//!    neighbour lies more than 3√2 σ̂ off the point's tangent plane (across a crease, or on the
//!    far face of a slab thinner than the neighbourhood), with that normal reflected in the
//!    plane that bisects the step, n − 2 (n·e) e (König and Gumhold 2009); such steps wait in
//!    the back half of the buckets, after every plain step of up to 45°
//!  every other connected region (no enclosed volume: open sheets, scans of one side, parts too
//!    thin or too sparse for one): the same tree from its first point; then an open sheet
//!    facing mostly up or down (|Σ n| > N/2, |Σ n_z| ≥ |Σ n|/2) is turned up (terrain, towards
//!    an airborne sensor), and anything else flipped whole if its normals point towards its
//!    centroid: Σ (p − c)·n < 0
//!  the curvature's sign follows its normal (H = 2 δ·n / ρ̄²)
//! ```
//! Why anchors: where two surfaces touch tangentially (a sphere resting on a plane), a tree
//! crosses the contact with the normals agreeing, and the surface reached second comes out
//! inside out; every closed object's own enclosed volume orients it whatever it touches. Known
//! limit: objects too thin for an enclosed voxel (a leg a few spacings wide), or whose sampling
//! leaves gaps wider than a voxel, get no anchors and rely on the tree.

use crate::graph::NeighborGraph;
use crate::math::{dot, Vec3};

/// Angle buckets of the tree's priority queue.
const BUCKETS: usize = 64;

/// A step of the tree leaves its point's tangent plane where the neighbour lies more than this
/// many σ̂ off it (3√2: the difference of two points' noise at three standard deviations).
const REFLECT_NOISE: f32 = 3.0 * std::f32::consts::SQRT_2;

/// ... and at least this many point spacings (noise-free scans).
const REFLECT_SPACING: f32 = 0.1;

/// A bucket entry's code for a root of the forest (its own orientation is its anchor's vote).
const ROOT: u32 = u32::MAX;

/// A component whose oriented normals sum to more than this share of their count is an open
/// sheet (a closed surface's nearly cancel; a flat patch's sum to 1).
const SHEET: f64 = 0.5;

/// The voxel side of [`exterior_votes`] in point spacings: wide enough that the sampled
/// surface closes the voxels it crosses (gaps between samples stay inside a voxel).
const VOXEL_SPACINGS: f32 = 2.5;

/// At most this many voxels along the grid's longest side (2 bits a voxel: 4 MB at most).
const GRID_MAX: usize = 256;

/// The share of a neighbourhood's votes (the point's own included) that makes an anchor.
const ANCHOR_MAJORITY: f32 = 0.6;

/// A connected region of points without anchors this large (or [`FREE_SHARE`]) is oriented on
/// its own rather than from the anchors beside it.
const FREE_REGION: usize = 256;

/// ... or at least 1 / this of the points.
const FREE_SHARE: usize = 200;

/// Anchors count only in connected regions of agreeing anchors at least this large: a few
/// stray anchors on a flat face would otherwise claim the whole face before the tree reaches it
/// from a well-anchored neighbour (the table top of the 8-part scene: 5 anchors, 2 wrong).
const ANCHOR_REGION: usize = 64;

/// Per point: +1 where its normal points out of an enclosed volume (stepping along n reaches an
/// empty voxel connected to the outside of the bounding box, stepping against it an empty voxel
/// that is not), −1 where it points in, 0 where neither holds (an open sheet, a part too thin for
/// an enclosed voxel, an undefined normal). `spacing`: the median distance to the nearest
/// neighbour.
///
/// # Complexity
/// O(N + V) for V voxels (at most 256³, 2 bits each); the flood fill goes row by row (a stack of
/// row spans), sequential; the votes in parallel. Deterministic.
pub fn exterior_votes(xyz: &[Vec3], normals: &[Vec3], spacing: f32) -> Vec<i8> {
    use rayon::prelude::*;
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in xyz.iter().filter(|p| p.iter().all(|c| c.is_finite())) {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max);
    if !(extent > 0.0) || !(spacing > 0.0) {
        return vec![0; xyz.len()];
    }
    let v = (VOXEL_SPACINGS * spacing).max(extent / (GRID_MAX - 5) as f32);
    // Two layers on every side, the outer one never occupied (the dilation below reaches one
    // voxel out), so the outside is connected around everything.
    let origin: [f32; 3] = std::array::from_fn(|a| lo[a] - 2.0 * v);
    let dims: [usize; 3] = std::array::from_fn(|a| ((hi[a] - lo[a]) / v) as usize + 5);
    let cells = dims[0] * dims[1] * dims[2];
    let index = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
    let cell_of = |p: [f32; 3]| -> Option<[usize; 3]> {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let t = ((p[a] - origin[a]) / v).floor();
            if !(t >= 0.0 && (t as usize) < dims[a]) {
                return None;
            }
            c[a] = t as usize;
        }
        Some(c)
    };
    let words = cells.div_ceil(64);
    // The voxels holding points, dilated by one voxel (their 26 neighbours): random sampling
    // leaves single empty voxels in a surface (a fifth of them at 2.5 spacings), and one is
    // enough for the flood to leak inside.
    let mut occupied = vec![0u64; words];
    for p in xyz {
        if let Some(c) = cell_of(*p) {
            for dz in 0..3 {
                for dy in 0..3 {
                    for dx in 0..3 {
                        let d = [dx, dy, dz];
                        let q: [usize; 3] =
                            std::array::from_fn(|a| (c[a] + d[a]).saturating_sub(1));
                        if (0..3).all(|a| q[a] < dims[a]) {
                            let i = index(q);
                            occupied[i / 64] |= 1 << (i % 64);
                        }
                    }
                }
            }
        }
    }
    let get = |bits: &[u64], i: usize| bits[i / 64] >> (i % 64) & 1 == 1;
    // Flood the empty voxels from the corner (the padding layer reaches every side), a row span
    // at a time.
    let mut outside = vec![0u64; words];
    let mut stack: Vec<(usize, usize, usize)> = vec![(0, 0, 0)];
    while let Some((x0, y, z)) = stack.pop() {
        let row = (z * dims[1] + y) * dims[0];
        let free = |x: usize, outside: &[u64]| !get(&occupied, row + x) && !get(outside, row + x);
        if !free(x0, &outside) {
            continue;
        }
        let (mut a, mut b) = (x0, x0);
        while a > 0 && free(a - 1, &outside) {
            a -= 1;
        }
        while b + 1 < dims[0] && free(b + 1, &outside) {
            b += 1;
        }
        for x in a..=b {
            outside[(row + x) / 64] |= 1 << ((row + x) % 64);
        }
        let next = |ny: usize, nz: usize, stack: &mut Vec<(usize, usize, usize)>| {
            let r = (nz * dims[1] + ny) * dims[0];
            let mut run = false;
            for x in a..=b {
                let f = !get(&occupied, r + x) && !get(&outside, r + x);
                if f && !run {
                    stack.push((x, ny, nz));
                }
                run = f;
            }
        };
        if y > 0 {
            next(y - 1, z, &mut stack);
        }
        if y + 1 < dims[1] {
            next(y + 1, z, &mut stack);
        }
        if z > 0 {
            next(y, z - 1, &mut stack);
        }
        if z + 1 < dims[2] {
            next(y, z + 1, &mut stack);
        }
    }
    // Along ±n, the first empty voxel within 4 voxels (the dilated surface is about 3 thick):
    // Some(true) outside, Some(false) enclosed, None if every step stays in occupied voxels (or
    // leaves the grid: outside).
    let side = |p: Vec3, n: Vec3| -> Option<bool> {
        for t in [1.0f32, 1.5, 2.0, 2.5, 3.0, 4.0] {
            let q = [
                p[0] + t * v * n[0],
                p[1] + t * v * n[1],
                p[2] + t * v * n[2],
            ];
            match cell_of(q) {
                None => return Some(true),
                Some(c) => {
                    let i = index(c);
                    if !get(&occupied, i) {
                        return Some(get(&outside, i));
                    }
                }
            }
        }
        None
    };
    xyz.par_iter()
        .zip(normals)
        .with_min_len(1 << 12)
        .map(|(&p, &n)| {
            if !n.iter().all(|c| c.is_finite()) || !p.iter().all(|c| c.is_finite()) {
                return 0;
            }
            let back = [-n[0], -n[1], -n[2]];
            match (side(p, n), side(p, back)) {
                (Some(true), Some(false)) => 1,
                (Some(false), Some(true)) => -1,
                _ => 0,
            }
        })
        .collect()
}

/// Calls `each(members, touches)` for every connected region of the points where `member`
/// holds, joined along the graph's edges where `joined` holds; `touches` says whether some
/// member has a neighbour, outside the region, where `touch` holds. Sequential, O(E).
fn for_each_region(
    graph: &NeighborGraph,
    member: impl Fn(usize) -> bool,
    joined: impl Fn(usize, usize) -> bool,
    touch: impl Fn(usize) -> bool,
    mut each: impl FnMut(&[usize], bool),
) {
    let n = graph.len();
    let mut seen = vec![false; n];
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for s in 0..n {
        if seen[s] || !member(s) {
            continue;
        }
        members.clear();
        let mut touches = false;
        seen[s] = true;
        stack.push(s);
        while let Some(i) = stack.pop() {
            members.push(i);
            for &j in graph.neighbors(i) {
                let j = j as usize;
                if !member(j) {
                    touches |= touch(j);
                } else if !seen[j] && joined(i, j) {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        each(&members, touches);
    }
}

/// Anchors from [`exterior_votes`]: +1 / −1 where at least [`ANCHOR_MAJORITY`] of the point's
/// graph neighbourhood (itself included) votes for that sign of its normal (a neighbour's vote
/// counted for the point's own normal by the sign of their dot product) and the point lies in
/// a region of at least [`ANCHOR_REGION`] agreeing anchors, 0 elsewhere.
fn anchors(graph: &NeighborGraph, normals: &[Vec3], votes: &[i8]) -> Vec<i8> {
    use rayon::prelude::*;
    let mut anchor: Vec<i8> = (0..votes.len())
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|i| {
            let ni = normals[i];
            if !ni[0].is_finite() {
                return 0;
            }
            let mut sum = votes[i] as f32;
            let mut count = 1.0f32;
            for &j in graph.neighbors(i) {
                let j = j as usize;
                let d = dot(ni, normals[j]);
                if d.is_finite() {
                    sum += votes[j] as f32 * d.signum();
                    count += 1.0;
                }
            }
            if sum >= ANCHOR_MAJORITY * count {
                1
            } else if sum <= -ANCHOR_MAJORITY * count {
                -1
            } else {
                0
            }
        })
        .collect();
    // Regions: anchors joined by edges along which their orientations agree.
    let mut small = Vec::new();
    for_each_region(
        graph,
        |i| anchor[i] != 0,
        |i, j| anchor[i] as f32 * anchor[j] as f32 * dot(normals[i], normals[j]) > 0.0,
        |_| false,
        |members, _| {
            if members.len() < ANCHOR_REGION {
                small.extend_from_slice(members);
            }
        },
    );
    for i in small {
        anchor[i] = 0;
    }
    anchor
}

/// Orients `normals` (NaN where undefined, left alone) consistently over `graph`, negating
/// `curvature` with each flipped normal; `spacing` is the median nearest-neighbour distance (0:
/// no anchors, every component by its tree and vote), `noise` the noise σ̂ (the tree's steps
/// off the tangent plane: beyond 3√2 σ̂, and at least a tenth of `spacing`). Returns the number
/// of points flipped.
///
/// The reflection (2026-12-24): the 8-part scene's tabletop, a slab 0.1 thick, had its
/// underside inside out in 12 of its 18 sweep scenes at 25k–400k points (seed 1), and the legs
/// with it or half and half: the tree crossed from the top face straight to the underside, the
/// normals parallel, before it went round the rim. On the 100k / 0.05% / falloff 10 scene the
/// tabletop's inside-out points go 3,163 → 1 of 6,712 and the legs' 1,038 → 0 of 1,806. Without
/// the deferral to the back half the 100k / 0.3% sphere fell 0.947 → 0.690 (2026-12-21's
/// first experiment build).
///
/// # Complexity
/// O(E + V) (a bucket queue instead of a heap; each edge is pushed at most once from each end;
/// V voxels for the anchors), the trees sequential, deterministic: the same result for any
/// thread count.
pub fn propagate(
    xyz: &[Vec3],
    graph: &NeighborGraph,
    normals: &mut [Vec3],
    curvature: &mut [f32],
    spacing: f32,
    noise: f32,
) -> usize {
    propagate_beside(xyz, graph, normals, curvature, spacing, noise, |_, _| ()).0
}

/// [`propagate`], running `beside` on the normals and curvatures as they were before
/// (unoriented) while the trees grow: the trees are sequential, so `beside` fills the core they
/// leave idle. (Run beside the whole orientation, a side job slowed the parallel anchor votes by
/// as much as it saved.) Returns the points flipped and what `beside` returned.
pub fn propagate_beside<R: Send>(
    xyz: &[Vec3],
    graph: &NeighborGraph,
    normals: &mut [Vec3],
    curvature: &mut [f32],
    spacing: f32,
    noise: f32,
    beside: impl FnOnce(&[Vec3], &[f32]) -> R + Send,
) -> (usize, R) {
    let n = xyz.len();
    let anchor = if spacing > 0.0 {
        anchors(graph, normals, &exterior_votes(xyz, normals, spacing))
    } else {
        vec![0; n]
    };
    let (flip, side) = {
        let (normals, curvature): (&[Vec3], &[f32]) = (normals, curvature);
        rayon::join(
            || tree_flips(xyz, graph, normals, &anchor, spacing, noise),
            || beside(normals, curvature),
        )
    };
    let mut flipped = 0;
    for (i, &f) in flip.iter().enumerate() {
        if f {
            normals[i] = [-normals[i][0], -normals[i][1], -normals[i][2]];
            curvature[i] = -curvature[i];
            flipped += 1;
        }
    }
    (flipped, side)
}

/// Which normals [`propagate`] flips: the trees grown from the anchors, then each free region
/// and component on its own (sequential).
fn tree_flips(
    xyz: &[Vec3],
    graph: &NeighborGraph,
    normals: &[Vec3],
    anchor: &[i8],
    spacing: f32,
    noise: f32,
) -> Vec<bool> {
    let n = xyz.len();
    let off_plane = (REFLECT_NOISE * noise).max(REFLECT_SPACING * spacing);
    // How n_u agrees with n_v along the step v → u, and whether the step leaves v's tangent
    // plane: a neighbour more than `off_plane` off it lies across a crease or a thin part (the
    // far face of a slab), where n_v is reflected in the plane normal to the step first.
    let agree = |v: usize, u: usize| -> (f32, bool) {
        let nv = normals[v];
        let d = std::array::from_fn::<f32, 3, _>(|a| xyz[u][a] - xyz[v][a]);
        let off = dot(d, nv);
        if off_plane > 0.0 && off.abs() > off_plane {
            let len2 = dot(d, d);
            let r: Vec3 = std::array::from_fn(|a| nv[a] - 2.0 * off / len2 * d[a]);
            (dot(r, normals[u]), true)
        } else {
            (dot(nv, normals[u]), false)
        }
    };
    let defined = |i: usize| !normals[i][0].is_nan();
    // The points that are no anchor, in connected regions: a small region beside anchors (a
    // crease band, a spot of unsure votes) takes its orientation from them; a large one, or
    // one beside none, is oriented on its own like a component without anchors (a box whose
    // enclosed volume leaked through a sparsely sampled face, touching an anchored sphere,
    // would otherwise be reached through the contact and come out inside out).
    let mut free = vec![false; n];
    let large = FREE_REGION.max(n / FREE_SHARE);
    for_each_region(
        graph,
        |i| anchor[i] == 0 && defined(i),
        |_, _| true,
        |j| anchor[j] != 0,
        |members, touches| {
            if !touches || members.len() >= large {
                for &i in members {
                    free[i] = true;
                }
            }
        },
    );
    let mut visited = free.clone();
    let mut flip = vec![false; n];
    // Each bucket: (point, whether it flips: 1 or 0, decided from the point it was reached from
    // when the step was pushed; `ROOT` for a root), FIFO through `heads`.
    let mut buckets: Vec<Vec<(u32, u32)>> = vec![Vec::new(); BUCKETS];
    let mut heads = vec![0usize; BUCKETS];
    let mut component: Vec<u32> = Vec::new();
    // Grows the forest from what `buckets` holds, appending each point reached to `component`.
    let mut grow = |buckets: &mut Vec<Vec<(u32, u32)>>,
                    visited: &mut Vec<bool>,
                    flip: &mut Vec<bool>,
                    component: &mut Vec<u32>| {
        let mut low = 0usize;
        loop {
            while low < BUCKETS && heads[low] == buckets[low].len() {
                buckets[low].clear();
                heads[low] = 0;
                low += 1;
            }
            if low == BUCKETS {
                break;
            }
            let (v, code) = buckets[low][heads[low]];
            heads[low] += 1;
            let v = v as usize;
            if visited[v] {
                continue;
            }
            visited[v] = true;
            component.push(v as u32);
            flip[v] = if code == ROOT {
                anchor[v] < 0
            } else {
                code == 1
            };
            let s = if flip[v] { -1.0 } else { 1.0 };
            for &u in graph.neighbors(v) {
                let u = u as usize;
                if visited[u] || !defined(u) {
                    continue;
                }
                let (agreement, reflected) = agree(v, u);
                let c = agreement.abs().min(1.0);
                let b = (c.acos() / std::f32::consts::FRAC_PI_2 * BUCKETS as f32) as usize;
                let b = b.min(BUCKETS - 1);
                // Reflected steps after every plain one of the same angle or less.
                let b = if reflected { BUCKETS / 2 + b / 2 } else { b };
                buckets[b].push((u as u32, u32::from(s * agreement < 0.0)));
                low = low.min(b);
            }
        }
    };
    // Every anchor is a root, in index order, all before any point they reach (bucket 0 is
    // FIFO): their own orientation is their vote's.
    for (i, &a) in anchor.iter().enumerate() {
        if a != 0 {
            buckets[0].push((i as u32, ROOT));
        }
    }
    grow(&mut buckets, &mut visited, &mut flip, &mut component);
    // The free regions, each on its own (the anchored points around them are visited).
    for (v, &f) in visited.iter_mut().zip(&free) {
        if f {
            *v = false;
        }
    }
    drop(free);
    for start in 0..n {
        if visited[start] || !defined(start) {
            continue;
        }
        component.clear();
        buckets[0].push((start as u32, ROOT));
        grow(&mut buckets, &mut visited, &mut flip, &mut component);
        // An open sheet (terrain, a facade: the normals' sum is a large share of their count,
        // where it nearly cancels on a closed surface) facing mostly up or down is turned up,
        // towards an airborne sensor; anything else outward, away from its centroid.
        let m = component.len() as f64;
        let mut sum = [0.0f64; 3];
        for &v in &component {
            let s = if flip[v as usize] { -1.0 } else { 1.0 };
            for (a, sa) in sum.iter_mut().enumerate() {
                *sa += s * normals[v as usize][a] as f64;
            }
        }
        let len = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
        if len > SHEET * m && sum[2].abs() >= 0.5 * len {
            if sum[2] < 0.0 {
                for &v in &component {
                    flip[v as usize] = !flip[v as usize];
                }
            }
            continue;
        }
        let mut c = [0.0f64; 3];
        for &v in &component {
            for (a, ca) in c.iter_mut().enumerate() {
                *ca += xyz[v as usize][a] as f64 / m;
            }
        }
        let vote: f64 = component
            .iter()
            .map(|&v| {
                let v = v as usize;
                let d: f64 = (0..3)
                    .map(|a| (xyz[v][a] as f64 - c[a]) * normals[v][a] as f64)
                    .sum();
                if flip[v] {
                    -d
                } else {
                    d
                }
            })
            .sum();
        if vote < 0.0 {
            for &v in &component {
                flip[v as usize] = !flip[v as usize];
            }
        }
    }
    flip
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 4-neighbour grid graph of `w × h` points.
    fn grid(w: usize, h: usize) -> NeighborGraph {
        let mut rows: Vec<Vec<u32>> = vec![Vec::new(); w * h];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if x + 1 < w {
                    rows[i].push((i + 1) as u32);
                    rows[i + 1].push(i as u32);
                }
                if y + 1 < h {
                    rows[i].push((i + w) as u32);
                    rows[i + w].push(i as u32);
                }
            }
        }
        let mut offsets = vec![0usize];
        let mut targets = Vec::new();
        for mut r in rows {
            r.sort_unstable();
            targets.extend(r);
            offsets.push(targets.len());
        }
        NeighborGraph {
            offsets,
            targets,
            weights: Vec::new(),
        }
    }

    /// `n` points on the unit sphere (a Fibonacci spiral) with outward normals.
    fn fibonacci_sphere(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        let xyz: Vec<Vec3> = (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
                let r = (1.0 - z * z).sqrt();
                let t = golden * i as f32;
                [r * t.cos(), r * t.sin(), z]
            })
            .collect();
        (xyz.clone(), xyz)
    }

    #[test]
    fn enclosed_volumes_vote_for_outward_normals_and_open_sheets_abstain() {
        let n = 20_000;
        let (xyz, outward) = fibonacci_sphere(n);
        // Random signs: each vote is for the sign of the normal as given.
        let normals: Vec<Vec3> = outward
            .iter()
            .enumerate()
            .map(|(i, v)| if i % 3 == 0 { v.map(|c| -c) } else { *v })
            .collect();
        let spacing = (4.0 * std::f32::consts::PI / n as f32).sqrt();
        let votes = exterior_votes(&xyz, &normals, spacing);
        let cast = votes.iter().filter(|&&v| v != 0).count();
        assert!(cast as f64 >= 0.95 * n as f64, "{cast} of {n} voted");
        for (i, &v) in votes.iter().enumerate() {
            let agrees = normals[i][0] * outward[i][0]
                + normals[i][1] * outward[i][1]
                + normals[i][2] * outward[i][2]
                > 0.0;
            assert!(v == 0 || (v > 0) == agrees, "point {i}: vote {v}");
        }
        // A square sheet has no inside: no votes.
        let (w, h) = (100, 100);
        let sheet: Vec<Vec3> = (0..w * h)
            .map(|i| [(i % w) as f32 * 0.01, (i / w) as f32 * 0.01, 0.0])
            .collect();
        let up = vec![[0.0, 0.0, 1.0]; w * h];
        assert!(exterior_votes(&sheet, &up, 0.01).iter().all(|&v| v == 0));
    }

    #[test]
    fn terrain_faces_up() {
        // An open valley, normals with random signs: up. Away from its centroid would be down
        // (a valley's normals lean towards its axis).
        let (w, h) = (30, 30);
        let (mut xyz, mut normals) = (Vec::new(), Vec::new());
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = (x as f32 * 0.1 - 1.45, y as f32 * 0.1);
                xyz.push([fx, fy, 0.3 * fx * fx]);
                let (gx, gz) = (-0.6 * fx, 1.0);
                let l = (gx * gx + gz * gz).sqrt();
                let s = if (x * 5 + y * 11) % 3 == 0 { -1.0 } else { 1.0 };
                normals.push([s * gx / l, 0.0, s * gz / l]);
            }
        }
        let mut curvature = vec![0.0f32; w * h];
        propagate(&xyz, &grid(w, h), &mut normals, &mut curvature, 0.0, 0.0);
        assert!(
            normals.iter().all(|n| n[2] > 0.0),
            "{:?}",
            normals.iter().find(|n| n[2] <= 0.0)
        );
    }

    #[test]
    fn a_bent_sheet_gets_one_side() {
        // A sheet bent over a cylinder of radius 1 (z = cos t), normals with random signs.
        let (w, h) = (40, 10);
        let mut xyz = Vec::new();
        let mut normals = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let t = (x as f32 / (w - 1) as f32 - 0.5) * 2.5;
                xyz.push([t.sin(), y as f32 * 0.1, t.cos()]);
                let s = if (x * 7 + y * 3) % 5 < 2 { -1.0 } else { 1.0 };
                normals.push([s * t.sin(), 0.0, s * t.cos()]);
            }
        }
        let mut curvature: Vec<f32> = normals.iter().map(|n| n[2].signum()).collect();
        let before = curvature.clone();
        propagate(&xyz, &grid(w, h), &mut normals, &mut curvature, 0.0, 0.0);
        for (i, nv) in normals.iter().enumerate() {
            let outward = [xyz[i][0], 0.0, xyz[i][2]];
            assert!(
                nv[0] * outward[0] + nv[2] * outward[2] > 0.99,
                "point {i}: {nv:?}"
            );
            let flipped = (curvature[i] != before[i]) as i32;
            assert_eq!(
                flipped,
                (before[i] * nv[2].signum() < 0.0) as i32,
                "point {i}"
            );
        }
    }
}
