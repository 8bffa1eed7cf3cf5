//! Per-point geometry (ALGORITHM.md §1.1 meshes, §5.1 point sets): normals, signed curvature,
//! convexity, surface variation, vertex areas.
//!
//! Everything here is computed from a neighbourhood handed in by the caller (the k_geom nearest
//! neighbours, or a mesh's 1-ring); this module knows no index and no file.

pub mod eigen;
pub mod mesh;
pub mod orient;
pub mod points;

use crate::math::Vec3;

/// Per-point geometry, in the pipeline's (Morton) order.
#[derive(Debug, Clone, Default)]
pub struct Geometry {
    /// Unit normals; NaN where the neighbourhood does not define a plane.
    pub normals: Vec<Vec3>,
    /// Signed curvature: points, H = 2 (δ·n) / ρ̄² (1/length, §5.1); meshes, ±|δ| with the
    /// sign of δ·n (length, the paper's normalised mean curvature, §1.1). Positive = convex
    /// along the stored normal. NaN where undefined.
    pub curvature: Vec<f32>,
    /// Vertex areas (meshes: a third of the adjacent triangles' area, §1.1); `None` for point
    /// sets, whose area is the point count (§5.1).
    pub area: Option<Vec<f32>>,
    /// True when the normals were oriented by the input's normals or by the mesh's winding.
    pub oriented: bool,
    /// Points whose neighbourhood did not define a normal (too few or collinear neighbours).
    pub degenerate: usize,
}

impl Geometry {
    /// True when point `i` is convex along its stored normal (§1.1: δ·n ≥ 0).
    #[inline]
    pub fn convex(&self, i: usize) -> bool {
        !(self.curvature[i] < 0.0)
    }
}

/// The orientation-free convexity comparison of ALGORITHM.md §5.2 for edge (i, j).
///
/// Flips `n_j` to agree with `n_i` (a common flip of both changes nothing), then compares the
/// convexity signs. Returns `(same_convexity, θ_ij)` with θ ∈ [0, π/2].
#[inline]
pub fn edge_convexity(ni: Vec3, hi: f32, nj: Vec3, hj: f32) -> (bool, f32) {
    let d = crate::math::dot(ni, nj);
    let s = if d < 0.0 { -1.0 } else { 1.0 };
    let conv_i = !(hi < 0.0);
    let conv_j = !(s * hj < 0.0);
    (conv_i == conv_j, d.abs().min(1.0).acos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convexity_is_invariant_to_a_common_flip() {
        let (n, m) = ([0.0, 0.0, 1.0], [0.0, 0.1, 0.995]);
        assert!(edge_convexity(n, 1.0, m, 1.0).0);
        // j's normal flipped: its curvature sign flips with it; still the same convexity.
        assert!(edge_convexity(n, 1.0, [0.0, -0.1, -0.995], -1.0).0);
        assert!(!edge_convexity(n, 1.0, m, -1.0).0);
        let theta = edge_convexity(n, 1.0, [0.0, -1.0, 0.0], 1.0).1;
        assert!((theta - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    }
}
