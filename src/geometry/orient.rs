//! Consistent normal orientation for point sets that come without normals (Hoppe et al. 1992).
//!
//! ```text
//!  per connected component of the graph:
//!    grow a spanning tree from its first point, most parallel normals first (Prim's order,
//!    the angle between the two normals in 64 buckets); each normal flipped to agree with the
//!    one it was reached from
//!    an open sheet facing mostly up or down (|Σ n| > N/2, |Σ n_z| ≥ |Σ n|/2): turn it up
//!    (terrain, towards an airborne sensor); otherwise flip the whole component if its normals
//!    point towards its centroid: Σ (p − c)·n < 0
//!  the curvature's sign follows its normal (H = 2 δ·n / ρ̄²)
//! ```
//! Known limit: where two surfaces touch tangentially (a sphere resting on a plane), the tree
//! crosses the contact with the normals agreeing, so the one reached second is turned inside out.

use crate::graph::NeighborGraph;
use crate::math::Vec3;

/// Angle buckets of the tree's priority queue.
const BUCKETS: usize = 64;

/// A component whose oriented normals sum to more than this share of their count is an open
/// sheet (a closed surface's nearly cancel; a flat patch's sum to 1).
const SHEET: f64 = 0.5;

/// Orients `normals` (NaN where undefined, left alone) consistently over `graph`, negating
/// `curvature` with each flipped normal. Returns the number of points flipped.
///
/// # Complexity
/// O(E) (a bucket queue instead of a heap; each edge is pushed at most once from each end),
/// sequential, deterministic: the same result for any thread count.
pub fn propagate(
    xyz: &[Vec3],
    graph: &NeighborGraph,
    normals: &mut [Vec3],
    curvature: &mut [f32],
) -> usize {
    let n = xyz.len();
    let defined = |i: usize| !normals[i][0].is_nan();
    let dot = |a: Vec3, b: Vec3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut visited = vec![false; n];
    let mut flip = vec![false; n];
    // Each bucket: (point, the point it was reached from), FIFO through `heads`.
    let mut buckets: Vec<Vec<(u32, u32)>> = vec![Vec::new(); BUCKETS];
    let mut heads = vec![0usize; BUCKETS];
    let mut component: Vec<u32> = Vec::new();
    for start in 0..n {
        if visited[start] || !defined(start) {
            continue;
        }
        component.clear();
        buckets[0].push((start as u32, u32::MAX));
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
            let (v, from) = buckets[low][heads[low]];
            heads[low] += 1;
            let v = v as usize;
            if visited[v] {
                continue;
            }
            visited[v] = true;
            component.push(v as u32);
            let nv = normals[v];
            if from != u32::MAX {
                let p = from as usize;
                let s = if flip[p] { -1.0 } else { 1.0 };
                flip[v] = s * dot(nv, normals[p]) < 0.0;
            }
            for &u in graph.neighbors(v) {
                let u = u as usize;
                if visited[u] || !defined(u) {
                    continue;
                }
                let c = dot(nv, normals[u]).abs().min(1.0);
                let b = (c.acos() / std::f32::consts::FRAC_PI_2 * BUCKETS as f32) as usize;
                let b = b.min(BUCKETS - 1);
                buckets[b].push((u as u32, v as u32));
                low = low.min(b);
            }
        }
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
    let mut flipped = 0;
    for (i, &f) in flip.iter().enumerate() {
        if f {
            normals[i] = [-normals[i][0], -normals[i][1], -normals[i][2]];
            curvature[i] = -curvature[i];
            flipped += 1;
        }
    }
    flipped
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
        propagate(&xyz, &grid(w, h), &mut normals, &mut curvature);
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
        propagate(&xyz, &grid(w, h), &mut normals, &mut curvature);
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
