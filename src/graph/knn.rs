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
/// O(N k²) to find the one-sided edges (k is small), O(N k) memory beyond the output.
/// Deterministic: rows are sorted.
pub fn symmetric_union(n: usize, k: usize, knn: &[u32]) -> NeighborGraph {
    let row = |i: usize| -> &[u32] {
        let r = &knn[i * k..(i + 1) * k];
        let c = r.iter().position(|&j| j == u32::MAX).unwrap_or(k);
        &r[..c]
    };
    // one_sided[j * k + t]: the edge j → knn(j)[t] = i is not listed by i, so i must gain j.
    let mut one_sided = vec![false; n * k];
    one_sided
        .par_chunks_mut(k.max(1))
        .enumerate()
        .with_min_len(1 << 12)
        .for_each(|(j, flags)| {
            for (t, &i) in row(j).iter().enumerate() {
                flags[t] = !row(i as usize).contains(&(j as u32));
            }
        });
    let mut extra = vec![0u32; n];
    for j in 0..n {
        for (t, &i) in row(j).iter().enumerate() {
            extra[i as usize] += one_sided[j * k + t] as u32;
        }
    }
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0usize);
    for i in 0..n {
        let next = offsets[i] + row(i).len() + extra[i] as usize;
        offsets.push(next);
    }
    drop(extra);
    let total = offsets[n];
    let mut targets = vec![0u32; total];
    // Own lists first, then the extras in ascending j (a sequential pass: deterministic).
    let mut fill: Vec<usize> = (0..n).map(|i| offsets[i] + row(i).len()).collect();
    for i in 0..n {
        let r = row(i);
        targets[offsets[i]..offsets[i] + r.len()].copy_from_slice(r);
    }
    for j in 0..n {
        for (t, &i) in row(j).iter().enumerate() {
            if one_sided[j * k + t] {
                let i = i as usize;
                targets[fill[i]] = j as u32;
                fill[i] += 1;
            }
        }
    }
    drop(fill);
    let mut rows: Vec<&mut [u32]> = Vec::with_capacity(n);
    let mut rest: &mut [u32] = &mut targets;
    for i in 0..n {
        let (a, b) = rest.split_at_mut(offsets[i + 1] - offsets[i]);
        rows.push(a);
        rest = b;
    }
    // Duplicate entries in one k-NN row cannot occur, so sorting alone makes rows canonical.
    rows.par_iter_mut()
        .with_min_len(1 << 12)
        .for_each(|r| r.sort_unstable());
    drop(rows);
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
