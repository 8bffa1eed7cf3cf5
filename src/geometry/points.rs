//! Covariance normals and the signed point-set curvature of ALGORITHM.md §5.1.
//!
//! For point i with neighbours j (self excluded), in f64 around p_i:
//! ```text
//!  C     = Σ_{j ∪ i} (p − p̄)(p − p̄)ᵀ, eigenvalues λ0 ≤ λ1 ≤ λ2, n = eigenvector of λ0
//!  σ     = λ0 / (λ0 + λ1 + λ2)                         surface variation
//!  δ     = p_i − (1/k) Σ_j p_j
//!  ρ̄²    = (1/k) Σ_j ‖(p_j − p_i) − ((p_j − p_i)·n) n‖²  tangential spread
//!  H     = 2 (δ·n) / ρ̄²                                 ≈ mean curvature, 1/length
//! ```

use super::eigen::{eigenvalues, eigenvector, Sym3};
use crate::math::Vec3;

/// The geometry of one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointGeometry {
    /// Unit normal, NaN when undefined.
    pub normal: Vec3,
    /// Signed curvature H along `normal`, NaN when undefined.
    pub curvature: f32,
    /// Surface variation, NaN when undefined.
    pub surface_variation: f32,
}

impl PointGeometry {
    /// The value for a neighbourhood that defines no plane.
    pub const UNDEFINED: PointGeometry = PointGeometry {
        normal: [f32::NAN; 3],
        curvature: f32::NAN,
        surface_variation: f32::NAN,
    };

    /// True when the neighbourhood defined a normal.
    pub fn is_defined(&self) -> bool {
        !self.normal[0].is_nan()
    }
}

/// Estimates normal, curvature and surface variation of point `i` from its neighbours `nbrs`.
///
/// # Parameters
/// - `xyz`: all points; `nbrs`: indices into `xyz`, self excluded (duplicates allowed).
/// - `orient`: a reference direction (the input's normal); the estimate is flipped to agree.
///
/// # Returns
/// [`PointGeometry::UNDEFINED`] when fewer than 2 neighbours are given or they are collinear.
///
/// # Complexity
/// O(k).
pub fn estimate(xyz: &[Vec3], i: usize, nbrs: &[u32], orient: Option<Vec3>) -> PointGeometry {
    let k = nbrs.len();
    if k < 2 {
        return PointGeometry::UNDEFINED;
    }
    let (s, ss, cov) = scatter(xyz, i, nbrs);
    let Some((n, variation)) = plane(&cov, orient) else {
        return PointGeometry::UNDEFINED;
    };
    // δ = p_i − centroid of the neighbours = −(mean of q over the k neighbours).
    let kf = k as f64;
    let delta_n = -(s[0] * n[0] + s[1] * n[1] + s[2] * n[2]) / kf;
    // Σ (q·n)² = nᵀ (Σ q qᵀ) n.
    let rho2 = (ss[0] + ss[3] + ss[5] - quadratic(n, &ss)) / kf;
    geometry_of(n, delta_n, rho2, variation)
}

/// The plane of a scatter or covariance matrix: its normal (the eigenvector of the smallest
/// eigenvalue, flipped to agree with `orient`) and its surface variation λ0 / tr; `None` when
/// it defines no plane (zero or collinear spread).
fn plane(cov: &Sym3, orient: Option<Vec3>) -> Option<([f64; 3], f64)> {
    let ev = eigenvalues(cov);
    let trace = ev[0].max(0.0) + ev[1].max(0.0) + ev[2].max(0.0);
    if !(trace > 0.0) || ev[1] <= 1e-12 * ev[2] {
        return None;
    }
    let mut n = eigenvector(cov, ev[0])?;
    if let Some(o) = orient {
        if (n[0] * o[0] as f64 + n[1] * o[1] as f64 + n[2] * o[2] as f64) < 0.0 {
            n = [-n[0], -n[1], -n[2]];
        }
    }
    Some((n, ev[0].max(0.0) / trace))
}

/// nᵀ S n.
fn quadratic(n: [f64; 3], s: &Sym3) -> f64 {
    n[0] * n[0] * s[0]
        + n[1] * n[1] * s[3]
        + n[2] * n[2] * s[5]
        + 2.0 * (n[0] * n[1] * s[1] + n[0] * n[2] * s[2] + n[1] * n[2] * s[4])
}

/// The point's geometry from its plane: H = 2 (δ·n) / ρ̄² (0 where ρ̄² is 0).
fn geometry_of(n: [f64; 3], delta_n: f64, rho2: f64, variation: f64) -> PointGeometry {
    let curvature = if rho2 > 0.0 {
        2.0 * delta_n / rho2
    } else {
        0.0
    };
    PointGeometry {
        normal: [n[0] as f32, n[1] as f32, n[2] as f32],
        curvature: curvature as f32,
        surface_variation: variation as f32,
    }
}

/// Sums over the neighbours of q = p_j − p_i (`s`), of q qᵀ (`ss`), and the scatter matrix of
/// point `i` with its neighbours about their mean (self counts in the mean: it is the origin of q).
fn scatter(xyz: &[Vec3], i: usize, nbrs: &[u32]) -> ([f64; 3], Sym3, Sym3) {
    let pi = xyz[i];
    let mut s = [0.0f64; 3];
    let mut ss = [0.0f64; 6];
    for &j in nbrs {
        let p = xyz[j as usize];
        let q = [
            (p[0] - pi[0]) as f64,
            (p[1] - pi[1]) as f64,
            (p[2] - pi[2]) as f64,
        ];
        s[0] += q[0];
        s[1] += q[1];
        s[2] += q[2];
        ss[0] += q[0] * q[0];
        ss[1] += q[0] * q[1];
        ss[2] += q[0] * q[2];
        ss[3] += q[1] * q[1];
        ss[4] += q[1] * q[2];
        ss[5] += q[2] * q[2];
    }
    let m = (nbrs.len() + 1) as f64;
    let mean = [s[0] / m, s[1] / m, s[2] / m];
    let cov = [
        ss[0] - m * mean[0] * mean[0],
        ss[1] - m * mean[0] * mean[1],
        ss[2] - m * mean[0] * mean[2],
        ss[3] - m * mean[1] * mean[1],
        ss[4] - m * mean[1] * mean[2],
        ss[5] - m * mean[2] * mean[2],
    ];
    (s, ss, cov)
}

/// The rms distance of point `i` and its neighbours `nbrs` to their best-fit plane, √(λ₀/(k+1))
/// (λ₀ the smallest eigenvalue of their scatter matrix): on a smooth surface sampled densely it
/// measures the noise along the normal (ALGORITHM.md §13 σ̂). `None` for fewer than 2 neighbours.
pub fn plane_residual(xyz: &[Vec3], i: usize, nbrs: &[u32]) -> Option<f64> {
    if nbrs.len() < 2 {
        return None;
    }
    let (_, _, cov) = scatter(xyz, i, nbrs);
    let m = (nbrs.len() + 1) as f64;
    Some((eigenvalues(&cov)[0].max(0.0) / m).sqrt())
}

/// Normals and curvature from the moments of each point's neighbourhood of `hops` steps in
/// `graph`, for a neighbourhood larger than a k-NN query should pay for (ALGORITHM.md §13, the
/// automatic k_geom above [`crate::pipeline::HOPS_ABOVE`]).
///
/// Every point carries the moments (1, q, q qᵀ) of q = p − o (o the bounding box's centre, in
/// f64); one hop replaces each point's moments by the sum of its own and its graph neighbours',
/// so after h hops a point holds the moments of its h-step neighbourhood, each point counted by
/// the number of paths that reach it (the nearer, the more: a smooth weighting that falls off
/// with graph distance). The plane fit, δ and ρ̄² of [`estimate`] are then read from those
/// moments: the weighted centroid c, the covariance E[q qᵀ] − c cᵀ, δ = p − c,
/// ρ̄² = E‖q − p‖² − E((q − p)·n)² and H = 2 (δ·n) / ρ̄². The point itself is part of its own
/// moments (where [`estimate`] leaves it out).
///
/// # Parameters
/// - `graph`: symmetric, over the same points; `hops` ≥ 1.
/// - `orient`: per-point reference directions (input normals) the normals are flipped to agree
///   with.
///
/// # Complexity
/// O(N · degree · hops) additions of 10 numbers, parallel over points; each sum adds its terms
/// in row order, so the result is the same for any thread count. Memory: one array of 80 bytes
/// a point (two for hops ≥ 3); the last hop is fused with the fit.
pub fn from_graph_hops(
    xyz: &[Vec3],
    graph: &crate::graph::NeighborGraph,
    hops: usize,
    orient: Option<&[Vec3]>,
) -> (Vec<Vec3>, Vec<f32>) {
    use rayon::prelude::*;
    type Moments = [f64; 10];
    let n = xyz.len();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in xyz {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a] as f64);
            hi[a] = hi[a].max(p[a] as f64);
        }
    }
    let o: [f64; 3] = std::array::from_fn(|a| if n > 0 { 0.5 * (lo[a] + hi[a]) } else { 0.0 });
    let rel = |i: usize| -> [f64; 3] { std::array::from_fn(|a| xyz[i][a] as f64 - o[a]) };
    let own = |i: usize| -> Moments {
        let q = rel(i);
        let qq = super::eigen::outer(q);
        [
            1.0, q[0], q[1], q[2], qq[0], qq[1], qq[2], qq[3], qq[4], qq[5],
        ]
    };
    let add = |acc: &mut Moments, m: &Moments| {
        for (a, b) in acc.iter_mut().zip(m) {
            *a += b;
        }
    };
    // One hop from moments given per point by `m`.
    let hop = |i: usize, m: &dyn Fn(usize) -> Moments| -> Moments {
        let mut acc = m(i);
        for &j in graph.neighbors(i) {
            add(&mut acc, &m(j as usize));
        }
        acc
    };
    let mut carried: Option<Vec<Moments>> = None;
    for _ in 1..hops.max(1) {
        let next: Vec<Moments> = match &carried {
            None => (0..n)
                .into_par_iter()
                .with_min_len(2048)
                .map(|i| hop(i, &own))
                .collect(),
            Some(m) => (0..n)
                .into_par_iter()
                .with_min_len(2048)
                .map(|i| hop(i, &|j| m[j]))
                .collect(),
        };
        carried = Some(next);
    }
    let fits: Vec<(Vec3, f32)> = (0..n)
        .into_par_iter()
        .with_min_len(2048)
        .map(|i| {
            let m = match &carried {
                None => hop(i, &own),
                Some(c) => hop(i, &|j| c[j]),
            };
            let g = from_moments(&m, rel(i), orient.map(|o| o[i]));
            (g.normal, g.curvature)
        })
        .collect();
    fits.into_iter().unzip()
}

/// The geometry of a point at `p` (in the moments' frame) from the weighted moments
/// `[Σw, Σw q (3), Σw q qᵀ (6: xx xy xz yy yz zz)]` of its neighbourhood, as [`estimate`]
/// defines it; [`PointGeometry::UNDEFINED`] for fewer than 3 points' weight or a degenerate
/// spread.
fn from_moments(m: &[f64; 10], p: [f64; 3], orient: Option<Vec3>) -> PointGeometry {
    let w = m[0];
    if !(w > 2.0) {
        return PointGeometry::UNDEFINED;
    }
    let c = [m[1] / w, m[2] / w, m[3] / w];
    let e2 = [m[4] / w, m[5] / w, m[6] / w, m[7] / w, m[8] / w, m[9] / w];
    let Some((n, variation)) = plane(&super::eigen::covariance(&c, &e2), orient) else {
        return PointGeometry::UNDEFINED;
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // With r = q − p: E r = c − p, E‖r‖² = tr E2 − 2 p·c + ‖p‖², E(r·n)² = nᵀE2n − 2(p·n)(c·n)
    // + (p·n)²; δ = p − c.
    let delta_n = dot(p, n) - dot(c, n);
    let r2 = e2[0] + e2[3] + e2[5] - 2.0 * dot(p, c) + dot(p, p);
    let (pn, cn) = (dot(p, n), dot(c, n));
    let rn2 = quadratic(n, &e2) - 2.0 * pn * cn + pn * pn;
    geometry_of(n, delta_n, r2 - rn2, variation)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paraboloid_curvature() {
        // z = -(x² + y²)/2 · κ has mean curvature κ at the apex, convex along +z.
        let kappa = 2.0f32;
        let mut xyz = vec![[0.0f32; 3]];
        for a in -4..=4 {
            for b in -4..=4 {
                if a == 0 && b == 0 {
                    continue;
                }
                let (x, y) = (a as f32 * 0.01, b as f32 * 0.01);
                xyz.push([x, y, -0.5 * kappa * (x * x + y * y)]);
            }
        }
        let nbrs: Vec<u32> = (1..xyz.len() as u32).collect();
        let g = estimate(&xyz, 0, &nbrs, Some([0.0, 0.0, 1.0]));
        assert!((g.normal[2] - 1.0).abs() < 1e-5);
        assert!(
            (g.curvature - kappa).abs() / kappa < 0.05,
            "{}",
            g.curvature
        );
        let flipped = estimate(&xyz, 0, &nbrs, Some([0.0, 0.0, -1.0]));
        assert!((flipped.curvature + g.curvature).abs() < 1e-4);
    }

    #[test]
    fn degenerate_neighbourhoods() {
        let xyz = [
            [0.0f32; 3],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ];
        assert!(!estimate(&xyz, 0, &[1], None).is_defined());
        assert!(!estimate(&xyz, 0, &[1, 2], None).is_defined(), "collinear");
        assert!(
            !estimate(&xyz, 0, &[3, 3], None).is_defined(),
            "all duplicates"
        );
    }
}
