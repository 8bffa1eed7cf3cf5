//! The scalar types, fixed in one place (as parry does): coordinates are `f32` relative to an
//! `f64` origin; accumulations that must be exact enough (covariances, sums over many points)
//! are done in `f64`.

/// A point or vector in the pipeline's relative coordinates.
pub type Vec3 = [f32; 3];

/// `a - b`.
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Dot product.
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Squared Euclidean distance.
#[inline]
pub fn dist2(a: Vec3, b: Vec3) -> f32 {
    let d = sub(a, b);
    dot(d, d)
}

/// Cross product.
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean norm.
#[inline]
pub fn norm(a: Vec3) -> f32 {
    dot(a, a).sqrt()
}

/// `a` scaled to unit length, or `None` when it has no length.
#[inline]
pub fn normalize(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 0.0 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// As glam's vector, for code that wants operators.
#[inline]
pub fn to_glam(a: Vec3) -> glam::Vec3 {
    glam::Vec3::from_array(a)
}

/// As nalgebra's vector (the test oracles use nalgebra).
#[inline]
pub fn to_nalgebra(a: Vec3) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// 64-bit spread of a 21-bit integer, for 3D Morton codes.
#[inline]
fn spread21(v: u32) -> u64 {
    let mut x = (v as u64) & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    x = (x | x << 2) & 0x1249249249249249;
    x
}

/// The 63-bit Morton (Z-order) code of a point inside the box `[lo, lo + extent]`.
#[inline]
pub fn morton(p: Vec3, lo: Vec3, inv_extent: f32) -> u64 {
    let q = |a: usize| {
        let t = ((p[a] - lo[a]) * inv_extent).clamp(0.0, 1.0);
        (t * 2_097_151.0) as u32
    };
    spread21(q(0)) | spread21(q(1)) << 1 | spread21(q(2)) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_bits() {
        assert_eq!(spread21(0b11), 0b1001);
        let lo = [0.0; 3];
        assert!(morton([0.0; 3], lo, 1.0) < morton([1.0, 1.0, 1.0], lo, 1.0));
        assert_eq!(morton([1.0, 1.0, 1.0], lo, 1.0), (1u64 << 63) - 1);
    }

    #[test]
    fn cross_and_normalize() {
        assert_eq!(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        assert_eq!(normalize([0.0; 3]), None);
        assert_eq!(normalize([0.0, 3.0, 0.0]), Some([0.0, 1.0, 0.0]));
        assert_eq!(to_glam([1.0, 2.0, 3.0]).y, 2.0);
        assert_eq!(to_nalgebra([1.0, 2.0, 3.0]).z, 3.0);
    }
}
