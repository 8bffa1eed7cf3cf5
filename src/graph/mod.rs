//! The fine neighbourhood graph G⁰ (ALGORITHM.md §1, §5.1): symmetric, in CSR, self-free.
//!
//! ```text
//!  offsets: [0, 3, 5, ...]            len N + 1
//!  targets: [4 9 17 | 2 8 | ...]      row i = targets[offsets[i]..offsets[i+1]], ascending
//!  weights: [c c c  | c c | ...]      mesh graphs only: cotangent weights c_ij (§1.1)
//! ```
//! Architecture invariant: every edge (i, j) is stored in both rows, no row holds its own index,
//! rows are sorted ascending (so the graph is a deterministic function of its input).

pub mod knn;
pub mod mesh;

/// Splits `data` into blocks of `rows` consecutive rows (the last may be shorter), the rows
/// delimited by `offsets` (`offsets.len() - 1` rows): (the block's first row, its entries), so
/// rows can be filled in parallel a block at a time. Row i of a block starting at row r is
/// `block[offsets[i] - offsets[r]..offsets[i + 1] - offsets[r]]`.
///
/// A slice per block, not per row: at 1M points a slice per row was a fresh 16 MB for each pass
/// (six passes in `segment`), and fresh memory is slow on this machine's VM.
pub fn row_blocks_mut<'a, T>(
    data: &'a mut [T],
    offsets: &[usize],
    rows: usize,
) -> Vec<(usize, &'a mut [T])> {
    let n = offsets.len().saturating_sub(1);
    if n == 0 {
        return Vec::new();
    }
    let rows = rows.max(1);
    let firsts: Vec<usize> = (0..n).step_by(rows).collect();
    let cuts: Vec<usize> = firsts
        .iter()
        .map(|&r| offsets[r] - offsets[0])
        .chain([offsets[n] - offsets[0]])
        .collect();
    firsts.into_iter().zip(split_at_cuts(data, &cuts)).collect()
}

/// `v` cut at `cuts` (ascending, `cuts[0]` = 0 and the last `v.len()`): one mutable slice per
/// range, so ranges can be filled in parallel.
pub fn split_at_cuts<'a, T>(v: &'a mut [T], cuts: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(cuts.len().saturating_sub(1));
    let mut rest = v;
    for w in cuts.windows(2) {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(w[1] - w[0]);
        out.push(head);
        rest = tail;
    }
    out
}

/// The rows a block of [`row_blocks_mut`] holds in the parallel passes over a graph's entries.
pub const ROW_BLOCK: usize = 1 << 12;

/// A symmetric graph in compressed sparse rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NeighborGraph {
    /// Row offsets, `N + 1` of them.
    pub offsets: Vec<usize>,
    /// Neighbour indices, rows ascending.
    pub targets: Vec<u32>,
    /// Per-entry weights (cotangent weights for mesh graphs), or empty.
    pub weights: Vec<f32>,
}

impl NeighborGraph {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when the graph has no node.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The neighbours of node `i`.
    #[inline]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.targets[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The weights of node `i`'s edges (empty slice when the graph is unweighted).
    #[inline]
    pub fn row_weights(&self, i: usize) -> &[f32] {
        if self.weights.is_empty() {
            &[]
        } else {
            &self.weights[self.offsets[i]..self.offsets[i + 1]]
        }
    }

    /// The degree of node `i`.
    #[inline]
    pub fn degree(&self, i: usize) -> usize {
        self.offsets[i + 1] - self.offsets[i]
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.targets.len() / 2
    }

    /// Checks the architecture invariant (symmetric, sorted, self-free); for tests and debugging.
    pub fn check_invariants(&self) -> Result<(), String> {
        for i in 0..self.len() {
            let row = self.neighbors(i);
            if row.windows(2).any(|w| w[0] >= w[1]) {
                return Err(format!("row {i} is not strictly ascending"));
            }
            for &j in row {
                if j as usize == i {
                    return Err(format!("row {i} holds itself"));
                }
                if self
                    .neighbors(j as usize)
                    .binary_search(&(i as u32))
                    .is_err()
                {
                    return Err(format!("edge ({i}, {j}) is not mirrored"));
                }
            }
        }
        Ok(())
    }
}
