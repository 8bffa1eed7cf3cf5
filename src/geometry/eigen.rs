//! Closed-form eigen-decomposition of a symmetric 3×3 matrix, in f64.
//!
//! Eigenvalues by the trigonometric method (Smith 1961); the eigenvector of the smallest by the
//! largest cross product of two rows of `A − λ₀I` (Eberly, "A robust eigensolver for 3×3
//! symmetric matrices"). nalgebra's `SymmetricEigen` is the oracle in the tests.

/// A symmetric 3×3 matrix as `[a00, a01, a02, a11, a12, a22]`.
pub type Sym3 = [f64; 6];

/// The outer product v vᵀ.
pub fn outer(v: [f64; 3]) -> Sym3 {
    [
        v[0] * v[0],
        v[0] * v[1],
        v[0] * v[2],
        v[1] * v[1],
        v[1] * v[2],
        v[2] * v[2],
    ]
}

/// The covariance C = X2 − X1 X1ᵀ from a mean X1 and a second moment X2.
pub fn covariance(x1: &[f64; 3], x2: &Sym3) -> Sym3 {
    [
        x2[0] - x1[0] * x1[0],
        x2[1] - x1[0] * x1[1],
        x2[2] - x1[0] * x1[2],
        x2[3] - x1[1] * x1[1],
        x2[4] - x1[1] * x1[2],
        x2[5] - x1[2] * x1[2],
    ]
}

/// Eigenvalues in ascending order.
pub fn eigenvalues(m: &Sym3) -> [f64; 3] {
    let [a00, a01, a02, a11, a12, a22] = *m;
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    if p1 <= f64::MIN_POSITIVE {
        let mut e = [a00, a11, a22];
        e.sort_by(f64::total_cmp);
        return e;
    }
    let p2 = (a00 - q).powi(2) + (a11 - q).powi(2) + (a22 - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let (b00, b11, b22) = ((a00 - q) / p, (a11 - q) / p, (a22 - q) / p);
    let (b01, b02, b12) = (a01 / p, a02 / p, a12 / p);
    let det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02);
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e2 = q + 2.0 * p * phi.cos();
    let e0 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let e1 = 3.0 * q - e0 - e2;
    [e0, e1.clamp(e0, e2), e2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm2(a: [f64; 3]) -> f64 {
    a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
}

/// A unit eigenvector for eigenvalue `lambda`, or `None` when the eigenspace is not
/// one-dimensional (then any vector in it would do and none is meaningful).
pub fn eigenvector(m: &Sym3, lambda: f64) -> Option<[f64; 3]> {
    let [a00, a01, a02, a11, a12, a22] = *m;
    let r0 = [a00 - lambda, a01, a02];
    let r1 = [a01, a11 - lambda, a12];
    let r2 = [a02, a12, a22 - lambda];
    let c = [cross(r0, r1), cross(r0, r2), cross(r1, r2)];
    let n = [norm2(c[0]), norm2(c[1]), norm2(c[2])];
    let best = if n[0] >= n[1] && n[0] >= n[2] {
        0
    } else if n[1] >= n[2] {
        1
    } else {
        2
    };
    let scale = norm2(r0).max(norm2(r1)).max(norm2(r2));
    if !(n[best] > 1e-24 * scale * scale) || !n[best].is_finite() {
        return None;
    }
    let l = n[best].sqrt();
    Some([c[best][0] / l, c[best][1] / l, c[best][2] / l])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, SymmetricEigen};

    fn oracle(m: &Sym3) -> ([f64; 3], Matrix3<f64>) {
        let a = Matrix3::new(m[0], m[1], m[2], m[1], m[3], m[4], m[2], m[4], m[5]);
        let e = SymmetricEigen::new(a);
        let mut v: Vec<f64> = e.eigenvalues.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        ([v[0], v[1], v[2]], a)
    }

    #[test]
    fn matches_nalgebra_on_random_matrices() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let m = [rnd(), rnd(), rnd(), rnd(), rnd(), rnd()];
            let (want, a) = oracle(&m);
            let got = eigenvalues(&m);
            for i in 0..3 {
                assert!((got[i] - want[i]).abs() < 1e-9, "{got:?} vs {want:?}");
            }
            if (got[1] - got[0]).abs() > 1e-6 {
                let v = eigenvector(&m, got[0]).unwrap();
                let av = a * nalgebra::Vector3::new(v[0], v[1], v[2]);
                let resid = (av - nalgebra::Vector3::new(v[0], v[1], v[2]) * got[0]).norm();
                assert!(resid < 1e-7, "residual {resid}");
            }
        }
    }

    #[test]
    fn flat_covariance_gives_the_plane_normal() {
        // Points spread in x and y only.
        let m = [2.0, 0.3, 0.0, 1.0, 0.0, 0.0];
        let e = eigenvalues(&m);
        assert!(e[0].abs() < 1e-12);
        let v = eigenvector(&m, e[0]).unwrap();
        assert!((v[2].abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn diagonal_and_repeated() {
        assert_eq!(
            eigenvalues(&[3.0, 0.0, 0.0, 1.0, 0.0, 2.0]),
            [1.0, 2.0, 3.0]
        );
        // Isotropic: no one-dimensional eigenspace.
        assert!(eigenvector(&[1.0, 0.0, 0.0, 1.0, 0.0, 1.0], 1.0).is_none());
    }
}
