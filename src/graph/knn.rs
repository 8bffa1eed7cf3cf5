//! The symmetric k-NN graph (ALGORITHM.md §5.1): (i, j) ∈ E iff j ∈ kNN(i) or i ∈ kNN(j).

use super::NeighborGraph;
use rayon::prelude::*;

/// Builds the symmetric union of directed k-NN lists.
///
/// # Parameters
/// - `n`: number of points.
/// - `k`: row width of `knn`.
/// - `knn`: `n * k` neighbour indices, self already removed, `u32::MAX` for missing entries.
///
/// # Complexity
/// O(N k²) to find the one-sided edges (k is small), a parallel sort of those, O(N k) memory
/// beyond the output. Deterministic: rows are sorted.
pub fn symmetric_union(n: usize, k: usize, knn: &[u32]) -> NeighborGraph {
    let lens: Vec<u8> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|i| {
            let r = &knn[i * k..(i + 1) * k];
            r.iter().position(|&j| j == u32::MAX).unwrap_or(k) as u8
        })
        .collect();
    let row = |i: usize| -> &[u32] { &knn[i * k..i * k + lens[i] as usize] };
    // The one-sided edges j → i (i does not list j), as sorted keys (i << 32 | j): row i gains j.
    let mut gained: Vec<u64> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 12)
        .flat_map_iter(|j| {
            row(j)
                .iter()
                .filter(move |&&i| !row(i as usize).contains(&(j as u32)))
                .map(move |&i| (i as u64) << 32 | j as u64)
        })
        .collect();
    gained.par_sort_unstable();
    // Row i's gained neighbours are gained[start[i]..start[i + 1]].
    let start: Vec<usize> = (0..n + 1)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|i| gained.partition_point(|&key| key < (i as u64) << 32))
        .collect();
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0usize);
    for i in 0..n {
        let next = offsets[i] + lens[i] as usize + (start[i + 1] - start[i]);
        offsets.push(next);
    }
    let mut targets = vec![0u32; offsets[n]];
    // Each row: its own list, then what it gained; sorted, so the result is canonical (a k-NN
    // row holds no duplicate, and a gained j is by construction not in the own list).
    super::row_blocks_mut(&mut targets, &offsets, super::ROW_BLOCK)
        .into_par_iter()
        .for_each(|(first, block)| {
            let base = offsets[first];
            for i in first..(first + super::ROW_BLOCK).min(n) {
                let out = &mut block[offsets[i] - base..offsets[i + 1] - base];
                let own = row(i);
                out[..own.len()].copy_from_slice(own);
                for (o, &key) in out[own.len()..]
                    .iter_mut()
                    .zip(&gained[start[i]..start[i + 1]])
                {
                    *o = key as u32;
                }
                out.sort_unstable();
            }
        });
    NeighborGraph {
        offsets,
        targets,
        weights: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_is_symmetric_and_complete() {
        // 0 → 1, 1 → 2, 2 → 1, 3 → (none)
        let knn = [1, u32::MAX, 2, u32::MAX, 1, u32::MAX, u32::MAX, u32::MAX];
        let g = symmetric_union(4, 2, &knn);
        g.check_invariants().unwrap();
        assert_eq!(g.neighbors(0), &[1]);
        assert_eq!(g.neighbors(1), &[0, 2]);
        assert_eq!(g.neighbors(2), &[1]);
        assert_eq!(g.neighbors(3), &[] as &[u32]);
        assert_eq!(g.edge_count(), 2);
    }

    #[test]
    fn empty_graph() {
        let g = symmetric_union(0, 20, &[]);
        assert!(g.is_empty());
        assert_eq!(g.edge_count(), 0);
    }
}
