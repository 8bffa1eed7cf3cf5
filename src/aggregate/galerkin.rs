//! The coarse graph W^{s+1} = Pᵀ W̄^s P, its diagonal kept as internal weight, and the same product
//! of the unweighted adjacency (ALGORITHM.md §2.4).
//!
//! ```text
//!  per chunk of coarse rows k ∈ [first, end)      (parallel, scratch reused per thread)
//!    step 1  A_i = Σ_j w̃_ij P_j   for the chunk's children i, columns ≥ first only
//!    step 2  C_k = Σ_i p_ik A_i    diagonal and upper triangle (l ≥ k)
//!  batches of chunks are appended in order to one upper-triangle buffer, which is then expanded
//!  in place to full rows [mirrored lower | upper]: no second copy of the level is ever resident
//! ```

use super::level::{EntryCounts, Level, SparseRows};
use rayon::prelude::*;

/// Coarse couplings, counts and their diagonals.
pub struct CoarseGraph {
    /// Off-diagonal couplings (not yet rescaled), symmetric bitwise.
    pub coupling: SparseRows,
    /// Counts aligned with `coupling`.
    pub count: Vec<f32>,
    /// Diagonal of the coupling product: I_k.
    pub internal: Vec<f64>,
    /// Diagonal of the count product.
    pub count_internal: Vec<f64>,
}

/// The upper-triangle rows of one chunk, flat: `lens[r]` is the running entry count after row r.
#[derive(Default)]
struct ChunkRows {
    cols: Vec<u32>,
    w: Vec<f64>,
    c: Vec<f32>,
    lens: Vec<usize>,
    diag_w: Vec<f64>,
    diag_c: Vec<f64>,
}

/// One worker's reusable buffers.
#[derive(Default)]
struct Scratch {
    /// Interleaved accumulators [coupling, count] per coarse node; all zero between rows.
    acc: Vec<[f64; 2]>,
    /// Fine node → its A row in this chunk (`u32::MAX` when none); all unset between chunks.
    slot_of: Vec<u32>,
    touched: Vec<u32>,
    a_cols: Vec<u32>,
    a_w: Vec<f64>,
    a_c: Vec<f64>,
    a_lens: Vec<usize>,
    children: Vec<u32>,
}

impl Scratch {
    fn prepare(&mut self, coarse: usize, fine: usize) {
        if self.acc.len() != coarse {
            self.acc = vec![[0.0; 2]; coarse];
        }
        if self.slot_of.len() != fine {
            self.slot_of = vec![u32::MAX; fine];
        }
        self.a_cols.clear();
        self.a_w.clear();
        self.a_c.clear();
        self.a_lens.clear();
        self.children.clear();
    }
}

/// Computes Pᵀ W P and Pᵀ Cnt P (including the fine diagonals).
///
/// # Parameters
/// - `p`: N_s × N_{s+1}; `pt`: its transpose (consumed: freed before the assembly);
///   `coarse`: N_{s+1}.
///
/// # Complexity
/// Two sparse products per chunk of coarse rows, O(E·|P| + nnz(P)·|A|), linear in N for bounded
/// degrees. The direct triple product Σ p_ik w_ij p_jl costs O(E·|P|²): at level 1 of 1M points
/// it took 1.49 s where the two steps take 0.66 s. Parallel over chunks; each entry sums in a
/// fixed order, and the lower triangle is copied from the upper, so the result is symmetric to
/// the bit and the same for any thread count.
///
/// # Memory
/// The output once (cols u32, coupling f64, count f32: 16 B per entry), plus per thread one
/// dense array over the coarse nodes, one over the fine nodes and one chunk's rows.
pub fn galerkin(level: &Level, p: &SparseRows, pt: SparseRows, coarse: usize) -> CoarseGraph {
    let fine = level.len();
    let threads = rayon::current_num_threads().max(1);
    // Scratch per worker thread, reused by every chunk it runs: fresh dense arrays per chunk
    // cost page faults on every chunk (measured 0.3 s of 4 s at 1M points).
    let pool: Vec<std::sync::Mutex<Scratch>> = (0..threads)
        .map(|_| std::sync::Mutex::new(Scratch::default()))
        .collect();
    let chunk = (coarse / (64 * threads)).clamp(256, 4096);
    let nchunks = coarse.div_ceil(chunk);
    let batch = 8 * threads;
    let mut up = ChunkRows::default();
    for b in (0..nchunks).step_by(batch) {
        let outs: Vec<ChunkRows> = crate::with_couplings!(&level.coupling, w => (b..(b + batch).min(nchunks))
            .into_par_iter()
            .map(|c| {
                // A chunk never runs inside another on the same thread (the body makes no rayon
                // call), so the lock is free; a fresh scratch covers any other case.
                let slot = rayon::current_thread_index().unwrap_or(0) % threads;
                let mut own = Scratch::default();
                let mut guard = pool[slot].try_lock().ok();
                let scratch: &mut Scratch = match guard.as_deref_mut() {
                    Some(s) => s,
                    None => &mut own,
                };
                scratch.prepare(coarse, fine);
                let rows = (c * chunk, ((c + 1) * chunk).min(coarse));
                chunk_products(level, w, p, &pt, rows, scratch)
            })
            .collect());
        // Appended in chunk order: one buffer, grown by doubling (mremap for large blocks).
        for ch in outs {
            let base = up.cols.len();
            up.lens.extend(ch.lens.iter().map(|l| base + l));
            up.cols.extend_from_slice(&ch.cols);
            up.w.extend_from_slice(&ch.w);
            up.c.extend_from_slice(&ch.c);
            up.diag_w.extend_from_slice(&ch.diag_w);
            up.diag_c.extend_from_slice(&ch.diag_c);
        }
    }
    drop(pool);
    // Pᵀ's last use: free it before the assembly, the step's memory peak.
    drop(pt);
    expand_symmetric(coarse, up)
}

/// Step 1 and step 2 for coarse rows `first..end`.
fn chunk_products<V: Copy + Into<f64>>(
    level: &Level,
    w: &SparseRows<V>,
    p: &SparseRows,
    pt: &SparseRows,
    (first, end): (usize, usize),
    scratch: &mut Scratch,
) -> ChunkRows {
    let counts: Option<&[f32]> = match &level.count {
        EntryCounts::Unit => None,
        EntryCounts::Values(v) => Some(v),
        EntryCounts::Dropped => panic!("galerkin: the fine level's counts were dropped"),
    };
    let Scratch {
        acc,
        slot_of,
        touched,
        a_cols,
        a_w,
        a_c,
        a_lens,
        children,
    } = scratch;
    // Step 1: A_i = Σ_j w̃_ij P_j (W̃ = W plus the internal diagonal) for every child i of the
    // chunk's rows, keeping only columns l ≥ first: rows k ≥ first need l ≥ k only.
    for k in first..end {
        for &i in pt.row(k).0 {
            let i = i as usize;
            if slot_of[i] != u32::MAX {
                continue;
            }
            slot_of[i] = a_lens.len() as u32;
            children.push(i as u32);
            touched.clear();
            let mut add = |j: usize, wij: f64, cij: f64| {
                let (s, e) = (p.offsets[j], p.offsets[j + 1]);
                for (&l, &p_jl) in p.cols[s..e].iter().zip(&p.vals[s..e]) {
                    let l = l as usize;
                    if l < first {
                        continue;
                    }
                    let slot = &mut acc[l];
                    // All contributions are positive: a zero slot has not been touched.
                    if slot[0] == 0.0 && slot[1] == 0.0 {
                        touched.push(l as u32);
                    }
                    slot[0] += wij * p_jl;
                    slot[1] += cij * p_jl;
                }
            };
            let (wi, ci) = (level.internal_at(i), level.count_internal_at(i));
            if wi > 0.0 || ci > 0.0 {
                add(i, wi, ci);
            }
            let (s, e) = (w.offsets[i], w.offsets[i + 1]);
            for x in s..e {
                let cnt = counts.map_or(1.0, |c| c[x] as f64);
                add(w.cols[x] as usize, w.vals[x].into(), cnt);
            }
            touched.sort_unstable();
            for &l in touched.iter() {
                let [sw, sc] = acc[l as usize];
                a_cols.push(l);
                a_w.push(sw);
                a_c.push(sc);
                acc[l as usize] = [0.0, 0.0];
            }
            a_lens.push(a_cols.len());
        }
    }
    // Step 2: row k of PᵀA, diagonal and upper triangle.
    let mut out = ChunkRows::default();
    for k in first..end {
        touched.clear();
        let (kids, pk) = pt.row(k);
        for (&i, &p_ik) in kids.iter().zip(pk) {
            let r = slot_of[i as usize] as usize;
            let (s, e) = (if r == 0 { 0 } else { a_lens[r - 1] }, a_lens[r]);
            // A rows are sorted: skip the columns below k (the lower triangle) at once.
            let s = s + a_cols[s..e].partition_point(|&l| (l as usize) < k);
            for ((&l, &aw), &ac) in a_cols[s..e].iter().zip(&a_w[s..e]).zip(&a_c[s..e]) {
                let l = l as usize;
                let slot = &mut acc[l];
                if slot[0] == 0.0 && slot[1] == 0.0 {
                    touched.push(l as u32);
                }
                slot[0] += p_ik * aw;
                slot[1] += p_ik * ac;
            }
        }
        touched.sort_unstable();
        let (mut diag_w, mut diag_c) = (0.0, 0.0);
        for &l in touched.iter() {
            let l = l as usize;
            let [sw, sc] = acc[l];
            if l == k {
                diag_w = sw;
                diag_c = sc;
            } else {
                out.cols.push(l as u32);
                out.w.push(sw);
                out.c.push(sc as f32);
            }
            acc[l] = [0.0, 0.0];
        }
        out.lens.push(out.cols.len());
        out.diag_w.push(diag_w);
        out.diag_c.push(diag_c);
    }
    for &i in children.iter() {
        slot_of[i as usize] = u32::MAX;
    }
    out
}

/// The full symmetric matrix from its strict upper triangle (rows ascending), in place: row k
/// becomes the mirrored entries (l, k), l < k, in ascending l, then its own upper entries. Both
/// triangles hold the same bits, so the result is symmetric exactly.
///
/// The buffers grow to twice their length and the upper rows move right, last row first (each
/// row's destination starts at or after its source, so nothing unread is overwritten); the
/// lower parts are then filled from the moved upper rows. Sequential, O(nnz).
fn expand_symmetric(n: usize, up: ChunkRows) -> CoarseGraph {
    let m = up.cols.len();
    let mut lower_len = vec![0usize; n];
    for &l in &up.cols {
        lower_len[l as usize] += 1;
    }
    let upper_start = |k: usize| if k == 0 { 0 } else { up.lens[k - 1] };
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0usize);
    for k in 0..n {
        let next = offsets[k] + lower_len[k] + (up.lens[k] - upper_start(k));
        offsets.push(next);
    }
    drop(lower_len);
    debug_assert_eq!(offsets[n], 2 * m);
    let ChunkRows {
        mut cols,
        mut w,
        mut c,
        lens,
        diag_w,
        diag_c,
    } = up;
    cols.reserve_exact(m);
    w.reserve_exact(m);
    c.reserve_exact(m);
    cols.resize(2 * m, 0);
    w.resize(2 * m, 0.0);
    c.resize(2 * m, 0.0);
    let start = |k: usize| if k == 0 { 0 } else { lens[k - 1] };
    for k in (0..n).rev() {
        let (s, e) = (start(k), lens[k]);
        let dst = offsets[k + 1] - (e - s);
        cols.copy_within(s..e, dst);
        w.copy_within(s..e, dst);
        c.copy_within(s..e, dst);
    }
    // Lower parts: scanning rows k ascending fills each row l's lower part in ascending k.
    let mut fill: Vec<usize> = offsets[..n].to_vec();
    for k in 0..n {
        let upper = offsets[k + 1] - (lens[k] - start(k));
        for e in upper..offsets[k + 1] {
            let l = cols[e] as usize;
            let at = fill[l];
            cols[at] = k as u32;
            w[at] = w[e];
            c[at] = c[e];
            fill[l] += 1;
        }
    }
    CoarseGraph {
        coupling: SparseRows {
            offsets,
            cols,
            vals: w,
        },
        count: c,
        internal: diag_w,
        count_internal: diag_c,
    }
}
