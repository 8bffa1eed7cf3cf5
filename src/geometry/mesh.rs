//! Mesh vertex geometry (ALGORITHM.md §1.1): area-weighted normals, barycentric areas and the
//! cotangent curvature vector δ.
//!
//! ```text
//!  n_i = normalise(Σ_{f ∋ i} area(f) n_f)      a_i = (1/3) Σ_{f ∋ i} area(f)
//!  δ_i = Σ_j c_ij (v_i − v_j) / Σ_j c_ij        (uniform c_ij = 1 if Σ_j c_ij ≤ 1e-12)
//!  curvature_i = ±|δ_i|, + when δ_i·n_i ≥ 0 (convex)
//! ```

use super::Geometry;
use crate::graph::NeighborGraph;
use crate::math::{cross, dot, norm, normalize, sub, Vec3};
use rayon::prelude::*;

/// Computes the geometry of every vertex of a mesh.
///
/// # Parameters
/// - `xyz`: vertex positions; `triangles`: the faces (degenerate ones contribute nothing);
/// - `graph`: the cotangent graph of the same triangles (`graph::mesh::cotangent_graph`);
/// - `orient`: the input's normals, if any: vertex normals are flipped to agree with them.
///
/// # Complexity
/// O(V + F); the triangle scatter is sequential (deterministic), the rest parallel.
pub fn estimate(
    xyz: &[Vec3],
    triangles: &[[u32; 3]],
    graph: &NeighborGraph,
    orient: Option<&[Vec3]>,
) -> Geometry {
    let n = xyz.len();
    let mut acc = vec![[0.0f64; 3]; n];
    let mut area = vec![0.0f64; n];
    for t in triangles {
        let p = [xyz[t[0] as usize], xyz[t[1] as usize], xyz[t[2] as usize]];
        // |cross| = 2 · area, so summing the cross products weights the normals by area.
        let c = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        let a = norm(c) as f64 / 2.0;
        if !(a > 0.0 && a.is_finite()) {
            continue;
        }
        for &v in t {
            let v = v as usize;
            acc[v][0] += c[0] as f64;
            acc[v][1] += c[1] as f64;
            acc[v][2] += c[2] as f64;
            area[v] += a / 3.0;
        }
    }
    let per_vertex: Vec<(Vec3, f32)> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|i| {
            let Some(mut normal) =
                normalize([acc[i][0] as f32, acc[i][1] as f32, acc[i][2] as f32])
            else {
                return ([f32::NAN; 3], f32::NAN);
            };
            if let Some(o) = orient {
                if dot(normal, o[i]) < 0.0 {
                    normal = [-normal[0], -normal[1], -normal[2]];
                }
            }
            let nbrs = graph.neighbors(i);
            let w = graph.row_weights(i);
            let total: f64 = w.iter().map(|&c| c as f64).sum();
            let uniform = !(total > 1e-12);
            let mut d = [0.0f64; 3];
            let mut sum = 0.0f64;
            for (t, &j) in nbrs.iter().enumerate() {
                let c = if uniform { 1.0 } else { w[t] as f64 };
                let e = sub(xyz[i], xyz[j as usize]);
                d[0] += c * e[0] as f64;
                d[1] += c * e[1] as f64;
                d[2] += c * e[2] as f64;
                sum += c;
            }
            let delta = [
                (d[0] / sum) as f32,
                (d[1] / sum) as f32,
                (d[2] / sum) as f32,
            ];
            let magnitude = norm(delta);
            let curvature = if dot(delta, normal) >= 0.0 {
                magnitude
            } else {
                -magnitude
            };
            (normal, curvature)
        })
        .collect();
    let degenerate = per_vertex.iter().filter(|v| v.0[0].is_nan()).count();
    let (normals, curvature): (Vec<Vec3>, Vec<f32>) = per_vertex.into_iter().unzip();
    Geometry {
        normals,
        curvature,
        area: Some(area.into_iter().map(|a| a as f32).collect()),
        oriented: true,
        degenerate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::mesh::cotangent_graph;

    #[test]
    fn octahedron_is_convex_with_outward_normals() {
        let xyz = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        // Counter-clockwise seen from outside.
        let tris = [
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        let (g, _) = cotangent_graph(&xyz, &tris);
        let geo = estimate(&xyz, &tris, &g, None);
        for (i, p) in xyz.iter().enumerate() {
            assert!(dot(geo.normals[i], *p) > 0.99, "normal {i} outward");
            assert!(geo.curvature[i] > 0.0, "vertex {i} convex");
        }
        let total: f32 = geo.area.as_ref().unwrap().iter().sum();
        let face = 3f32.sqrt() / 2.0; // equilateral with side √2
        assert!((total - 8.0 * face).abs() < 1e-5);
    }
}
