//! The O(N²) k-NN oracle the tests check the index against.

use crate::math::{dist2, Vec3};

/// The `k` nearest other points of every point, nearest first: `(index, squared distance)`.
pub fn knn(points: &[Vec3], k: usize) -> Vec<Vec<(u32, f32)>> {
    (0..points.len())
        .map(|i| {
            let mut all: Vec<(u32, f32)> = (0..points.len())
                .filter(|&j| j != i)
                .map(|j| (j as u32, dist2(points[i], points[j])))
                .collect();
            all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            all.truncate(k);
            all
        })
        .collect()
}
