//! The mesh graph (ALGORITHM.md §1.1): the triangles' edges, weighted by cotangents.
//!
//! c_ij = cot α_ij + cot β_ij over the (one, two, or for non-manifold edges more) angles opposite
//! edge (i, j); each cotangent is clamped at `max(cot, 1e-6)` so obtuse and degenerate angles
//! cannot make a weight negative. Zero-area triangles add no edge.

use super::NeighborGraph;
use crate::math::{cross, dot, norm, sub, Vec3};
use rayon::prelude::*;

/// The smallest cotangent weight an angle contributes (§1.1).
pub const MIN_COT: f32 = 1e-6;

/// What building the mesh graph noticed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct MeshDiagnostics {
    /// Triangles used.
    pub triangles: usize,
    /// Triangles of zero area (or touching an invalid vertex), skipped.
    pub degenerate_triangles: usize,
    /// Edges with one adjacent triangle.
    pub boundary_edges: usize,
    /// Edges with more than two adjacent triangles.
    pub non_manifold_edges: usize,
}

/// Builds the cotangent-weighted edge graph of `triangles` over `xyz`.
///
/// # Parameters
/// - `xyz`: vertex positions (the graph has `xyz.len()` nodes; a vertex in no triangle is isolated).
/// - `triangles`: vertex-index triples, all `< xyz.len()`; those touching a non-finite vertex are
///   skipped.
///
/// # Complexity
/// O(F log F) for the edge sort; deterministic (stable sort, fixed summation order).
pub fn cotangent_graph(xyz: &[Vec3], triangles: &[[u32; 3]]) -> (NeighborGraph, MeshDiagnostics) {
    let n = xyz.len();
    let mut diag = MeshDiagnostics::default();
    let mut entries: Vec<(u64, f32)> = Vec::with_capacity(triangles.len() * 3);
    for t in triangles {
        let p = [xyz[t[0] as usize], xyz[t[1] as usize], xyz[t[2] as usize]];
        let twice_area = norm(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        if !(twice_area > 0.0 && twice_area.is_finite()) {
            diag.degenerate_triangles += 1;
            continue;
        }
        diag.triangles += 1;
        for c in 0..3 {
            let (a, b) = ((c + 1) % 3, (c + 2) % 3);
            let u = sub(p[a], p[c]);
            let v = sub(p[b], p[c]);
            let cot = (dot(u, v) / norm(cross(u, v))).max(MIN_COT);
            let (i, j) = (t[a].min(t[b]) as u64, t[a].max(t[b]) as u64);
            entries.push((i << 32 | j, if cot.is_finite() { cot } else { MIN_COT }));
        }
    }
    entries.par_sort_by_key(|e| e.0);
    let mut edges: Vec<(u32, u32, f32)> = Vec::with_capacity(entries.len() / 2 + 1);
    let mut r = 0;
    while r < entries.len() {
        let key = entries[r].0;
        let mut w = 0.0f32;
        let mut faces = 0;
        while r < entries.len() && entries[r].0 == key {
            w += entries[r].1;
            faces += 1;
            r += 1;
        }
        match faces {
            1 => diag.boundary_edges += 1,
            2 => {}
            _ => diag.non_manifold_edges += 1,
        }
        edges.push(((key >> 32) as u32, key as u32, w));
    }
    drop(entries);
    let mut degree = vec![0usize; n];
    for &(i, j, _) in &edges {
        degree[i as usize] += 1;
        degree[j as usize] += 1;
    }
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0);
    for i in 0..n {
        offsets.push(offsets[i] + degree[i]);
    }
    let mut fill = offsets[..n].to_vec();
    let mut targets = vec![0u32; offsets[n]];
    let mut weights = vec![0f32; offsets[n]];
    // Edges are sorted by (i, j): pushing j into row i and i into row j in this order leaves
    // every row ascending (row x receives its smaller neighbours first, then its larger ones).
    for &(i, j, w) in &edges {
        for (a, b) in [(i, j), (j, i)] {
            let a = a as usize;
            targets[fill[a]] = b;
            weights[fill[a]] = w;
            fill[a] += 1;
        }
    }
    (
        NeighborGraph {
            offsets,
            targets,
            weights,
        },
        diag,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_of_two_triangles() {
        // Unit square split along the diagonal 0-2: right angles at 1 and 3, 45° elsewhere.
        let xyz = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let (g, d) = cotangent_graph(&xyz, &[[0, 1, 2], [0, 2, 3]]);
        g.check_invariants().unwrap();
        assert_eq!(d.triangles, 2);
        assert_eq!(d.boundary_edges, 4);
        assert_eq!(g.edge_count(), 5);
        // Diagonal 0-2: opposite angles are the two right angles, cot 90° = 0 → clamped.
        let row0 = g.neighbors(0);
        let diag = row0.iter().position(|&j| j == 2).unwrap();
        assert!((g.row_weights(0)[diag] - 2.0 * MIN_COT).abs() < 1e-9);
        // Edge 0-1: opposite angle at 2 is 45°, cot = 1.
        let e01 = row0.iter().position(|&j| j == 1).unwrap();
        assert!((g.row_weights(0)[e01] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn degenerate_triangles_are_skipped() {
        let xyz = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let (g, d) = cotangent_graph(&xyz, &[[0, 1, 2]]);
        assert_eq!(d.degenerate_triangles, 1);
        assert_eq!(g.edge_count(), 0);
    }
}
