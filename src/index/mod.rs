//! k-nearest-neighbour search: hagg's API over kiddo (no other module names kiddo).
//!
//! Queries run block by block so that a caller can consume a large neighbourhood (the geometry's
//! k_geom = 40) without ever holding it for every point: a block of neighbour lists lives only
//! while the caller turns it into normals and graph edges.
//!
//! ```text
//!  KnnBlock (rows = points start..start+len, row width = k)
//!  idx:   [ j0 j1 .. j(k-1) | j0 j1 .. | ... ]   nearest first, self removed, u32::MAX padding
//!  dist2: [ d0 d1 .. d(k-1) | ...             ]   squared distances, ascending
//!  count: [ c | c | ... ]                          valid entries per row (< k when N - 1 < k)
//! ```

pub mod brute_force;

use crate::math::Vec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::num::NonZeroUsize;

/// Points per query block.
pub const BLOCK: usize = 1 << 16;

/// Consecutive points one worker queries in order, reusing the previous radius as a bound.
const RUN: usize = 256;

/// The radius tried first, relative to the previous point's (k + 1)-th distance.
const RADIUS_MARGIN: f32 = 1.1;

/// Radius searches tried before falling back to a k-NN search.
const RADIUS_TRIES: usize = 3;

/// A spatial index over a fixed set of points.
pub struct KnnIndex {
    tree: Option<ImmutableKdTree<f32, 3>>,
    len: usize,
}

/// The neighbour lists of one block of points.
#[derive(Debug, Default)]
pub struct KnnBlock {
    /// Index of the block's first point.
    pub start: usize,
    /// Number of points in the block.
    pub len: usize,
    /// Row width.
    pub k: usize,
    /// `len * k` neighbour indices, nearest first, self removed; `u32::MAX` past `count`.
    pub idx: Vec<u32>,
    /// `len * k` squared distances matching `idx`.
    pub dist2: Vec<f32>,
    /// Valid entries per row.
    pub count: Vec<u32>,
}

impl KnnBlock {
    /// The neighbours of the block's `r`-th point: indices and squared distances.
    #[inline]
    pub fn row(&self, r: usize) -> (&[u32], &[f32]) {
        let c = self.count[r] as usize;
        let a = r * self.k;
        (&self.idx[a..a + c], &self.dist2[a..a + c])
    }
}

impl KnnIndex {
    /// Builds the index over `points` (all finite).
    ///
    /// Complexity: O(N log N), parallel.
    pub fn build(points: &[Vec3]) -> KnnIndex {
        let tree = if points.is_empty() {
            None
        } else {
            // Construction only fails for empty input or coordinates at f32::MAX, which the
            // relative-coordinate invariant excludes; fall back to "no neighbours" if it ever does.
            ImmutableKdTree::new_from_slice_parallel(points).ok()
        };
        KnnIndex {
            tree,
            len: points.len(),
        }
    }

    /// For every point of `points` (the indexed set itself), finds its `k` nearest other points,
    /// block by block, and hands each block to `consume` in order.
    ///
    /// Self is removed by index, so duplicates of a point are neighbours at distance 0. When more
    /// than `k` points coincide and self is not among the `k + 1` returned, the farthest is
    /// dropped instead. Rows hold fewer than `k` entries when `N - 1 < k`.
    ///
    /// Complexity: O(N k log N), parallel within each block; deterministic.
    pub fn knn_blocks(&self, points: &[Vec3], k: usize, consume: impl FnMut(&KnnBlock)) {
        self.knn_rows(points, None, k, consume)
    }

    /// [`KnnIndex::knn_blocks`] for the points `queries` (indices into `points`, best in Morton
    /// order) only: row r of a block starting at `start` is `queries[start + r]`'s neighbours.
    pub fn knn_blocks_of(
        &self,
        points: &[Vec3],
        queries: &[u32],
        k: usize,
        consume: impl FnMut(&KnnBlock),
    ) {
        self.knn_rows(points, Some(queries), k, consume)
    }

    fn knn_rows(
        &self,
        points: &[Vec3],
        queries: Option<&[u32]>,
        k: usize,
        mut consume: impl FnMut(&KnnBlock),
    ) {
        let n = queries.map_or(points.len(), |q| q.len());
        let mut block = KnnBlock {
            k,
            ..Default::default()
        };
        let want = (k + 1).min(self.len.max(1));
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            block.start = start;
            block.len = len;
            block.idx.clear();
            block.idx.resize(len * k, u32::MAX);
            block.dist2.clear();
            block.dist2.resize(len * k, f32::INFINITY);
            block.count.clear();
            block.count.resize(len, 0);
            if let (Some(tree), Some(want)) = (&self.tree, NonZeroUsize::new(want)) {
                let width = k.max(1);
                block
                    .idx
                    .par_chunks_mut(width * RUN)
                    .zip(block.dist2.par_chunks_mut(width * RUN))
                    .zip(block.count.par_chunks_mut(RUN))
                    .enumerate()
                    .for_each(|(c, ((idx, sq), count))| {
                        let mut scratch = tree.create_scratch::<SquaredEuclidean<f32>>();
                        let want = want.get();
                        // (squared distance bits << 32 | index): distances are ≥ 0, so their bits order as
                        // integers do, and one u64 comparison orders by distance, then index.
                        let mut found: Vec<u64> = Vec::with_capacity(4 * want);
                        let key = |d: f32, j: u32| (d.to_bits() as u64) << 32 | j as u64;
                        // The previous point's distance to its (k + 1)-th nearest (itself
                        // included): points are in Morton order, so it predicts this one's.
                        let mut predicted: Option<f32> = None;
                        for (r, count) in count.iter_mut().enumerate() {
                            let i = start + c * RUN + r;
                            let i = queries.map_or(i, |q| q[i] as usize);
                            let p = points[i];
                            found.clear();
                            // A radius search is several times cheaper in kiddo than a k-NN
                            // search at k ≈ 40. It is exact whenever it returns at least k + 1
                            // points: everything outside the radius is farther than all of them.
                            let mut radius = predicted.map(|d| d * RADIUS_MARGIN);
                            for _ in 0..RADIUS_TRIES {
                                let Some(rad) = radius else { break };
                                found.clear();
                                tree.query(&p)
                                    .within::<SquaredEuclidean<f32>>(rad * rad)
                                    .unsorted()
                                    .with_scratch(&mut scratch)
                                    .visit(|item| found.push(key(item.distance, item.item)));
                                if found.len() >= want {
                                    break;
                                }
                                // On a surface the count grows with the radius squared.
                                let grow = if found.is_empty() {
                                    2.0
                                } else {
                                    (want as f32 / found.len() as f32).sqrt() * RADIUS_MARGIN
                                };
                                radius = Some(rad * grow.max(1.25));
                            }
                            if found.len() < want {
                                found.clear();
                                found.extend(
                                    tree.query(&p)
                                        .nearest_n::<SquaredEuclidean<f32>>(
                                            NonZeroUsize::new(want).unwrap_or(NonZeroUsize::MIN),
                                        )
                                        .with_scratch(&mut scratch)
                                        .execute()
                                        .into_iter()
                                        .map(|item| key(item.distance, item.item)),
                                );
                            }
                            // Nearest first, ties by index: deterministic whatever the tree's
                            // traversal order.
                            if found.len() > want {
                                found.select_nth_unstable(want - 1);
                                found.truncate(want);
                            }
                            found.sort_unstable();
                            predicted = found
                                .last()
                                .map(|&f| f32::from_bits((f >> 32) as u32).sqrt())
                                .filter(|d| *d > 0.0);
                            let row_idx = &mut idx[r * width..(r + 1) * width];
                            let row_d = &mut sq[r * width..(r + 1) * width];
                            let mut n = 0;
                            let mut skipped_self = false;
                            for &f in &found {
                                let (d, j) = (f32::from_bits((f >> 32) as u32), f as u32);
                                if !skipped_self && j as usize == i {
                                    skipped_self = true;
                                    continue;
                                }
                                if n < k {
                                    row_idx[n] = j;
                                    row_d[n] = d;
                                    n += 1;
                                }
                            }
                            *count = n as u32;
                        }
                    });
            }
            consume(&block);
            start += len;
        }
    }
}
