//! The coarse graph W^{s+1} = Pᵀ W̄^s P, its diagonal kept as internal weight, and the same product
//! of the unweighted adjacency (ALGORITHM.md §2.4).
//!
//! ```text
//!  per chunk of coarse rows k ∈ [first, end)      (parallel, scratch reused per thread)
//!    step 1  A_i = Σ_j w̃_ij P_j   for the chunk's children i, columns ≥ first only
//!    step 2  C_k = Σ_i p_ik A_i    diagonal and upper triangle (l ≥ k), summed in f64; each
//!                                  coupling times the rescale φ(k, l), then rounded to f32
//!  batches of chunks are appended in order to one upper-triangle buffer, pruned in place where
//!  the degree cap applies, then expanded in place to full rows [mirrored lower | upper]: no
//!  second copy of the level is ever resident, nor the unpruned level whole
//! ```

use super::level::{EntryCounts, Level, SparseRows};
use crate::graph::split_at_cuts;
use rayon::prelude::*;

/// Coarse couplings, counts and their diagonals.
pub struct CoarseGraph {
    /// Off-diagonal couplings, rescaled by φ, symmetric bitwise.
    pub coupling: SparseRows<f32>,
    /// Counts aligned with `coupling`.
    pub count: Vec<f32>,
    /// Diagonal of the coupling product: I_k.
    pub internal: Vec<f64>,
    /// Diagonal of the count product.
    pub count_internal: Vec<f64>,
    /// Whether the degree cap pruned the couplings ([`galerkin`]'s `degree_cap`).
    pub pruned: bool,
}

/// The upper-triangle rows of one chunk, flat: `lens[r]` is the running entry count after row r.
#[derive(Default)]
struct ChunkRows {
    cols: Vec<u32>,
    w: Vec<f32>,
    c: Vec<f32>,
    lens: Vec<usize>,
    diag_w: Vec<f64>,
    diag_c: Vec<f64>,
}

impl ChunkRows {
    /// Empties the rows, keeping the buffers.
    fn clear(&mut self) {
        self.cols.clear();
        self.w.clear();
        self.c.clear();
        self.lens.clear();
        self.diag_w.clear();
        self.diag_c.clear();
    }
}

/// One worker's reusable buffers.
#[derive(Default)]
struct Scratch {
    /// Coarse node → its place in the row being accumulated (`u32::MAX` when absent); all
    /// unset between rows. 4 bytes a coarse node, so it stays in cache where a dense array of
    /// accumulators (16 bytes a node) did not.
    pos: Vec<u32>,
    /// Fine node → its A row in this chunk (`u32::MAX` when none); all unset between chunks.
    slot_of: Vec<u32>,
    a_cols: Vec<u32>,
    /// The A rows' (coupling, count) sums, interleaved as the row's are.
    a_s: Vec<[f64; 2]>,
    a_lens: Vec<usize>,
    children: Vec<u32>,
    /// The row being accumulated (an A row, or row k of PᵀA).
    row: RowBuf,
    /// The row's entries in column order, as (column << 32 | entry): sorting the keys
    /// themselves, not entries by a key looked up in the row.
    order: Vec<u64>,
}

impl Scratch {
    fn prepare(&mut self, coarse: usize, fine: usize) {
        if self.pos.len() != coarse {
            self.pos = vec![u32::MAX; coarse];
        }
        if self.slot_of.len() != fine {
            self.slot_of = vec![u32::MAX; fine];
        }
        self.a_cols.clear();
        self.a_s.clear();
        self.a_lens.clear();
        self.children.clear();
    }
}

/// Computes Pᵀ W P and Pᵀ Cnt P (including the fine diagonals).
///
/// # Parameters
/// - `p`: N_s × N_{s+1}; `pt`: its transpose (consumed: freed before the assembly);
///   `coarse`: N_{s+1}; `phi`: the rescale φ(k, l) of §3.2 that multiplies each off-diagonal
///   coupling before it is stored (`None`: none), as
///   [`Rescale::factor`](super::stats::Rescale::factor) gives it; `degree_cap`: where the
///   coarse level's mean degree would exceed it, §2.4's cap drops the couplings below 1e-3 of
///   either end's degree (`pruned`), before the rows are made full (0 disables it).
///
/// # Complexity
/// Two sparse products per chunk of coarse rows, O(E·|P| + nnz(P)·|A|), linear in N for bounded
/// degrees. The direct triple product Σ p_ik w_ij p_jl costs O(E·|P|²): at level 1 of 1M points
/// it took 1.49 s where the two steps take 0.66 s. Parallel over chunks; each entry sums in a
/// fixed order, and the lower triangle is copied from the upper, so the result is symmetric to
/// the bit and the same for any thread count.
///
/// # Memory
/// The output once (cols u32, coupling f32, count f32: 12 B per entry), plus per thread one
/// array over the coarse nodes, one over the fine nodes (4 B a node each) and one chunk's rows.
/// Where the cap prunes, the unpruned upper triangle (half the unpruned level) and then the
/// pruned level: the unpruned level is never made whole.
pub fn galerkin<F: Fn(usize, usize) -> f64 + Sync>(
    level: &Level,
    p: &SparseRows,
    pt: SparseRows,
    coarse: usize,
    phi: Option<&F>,
    degree_cap: f64,
) -> CoarseGraph {
    let fine = level.len();
    let threads = rayon::current_num_threads().max(1);
    // Scratch per worker thread, reused by every chunk it runs: fresh dense arrays per chunk
    // cost page faults on every chunk (measured 0.3 s of 4 s at 1M points).
    let pool: Vec<std::sync::Mutex<Scratch>> = (0..threads)
        .map(|_| std::sync::Mutex::new(Scratch::default()))
        .collect();
    // Larger chunks would compute fewer A rows twice (a child whose parents lie in two chunks:
    // at 1M points 8% / 16% more rows than children at levels 1 / 2), but each thread's A rows
    // grow with the chunk, and at 250k points level 2's products are the peak: 512 rows at
    // least raised it by 4–6 MB (669–681 against 648–656 B/pt). ARCHITECTURE.md has the rest.
    let chunk = (coarse / (64 * threads)).clamp(256, 4096);
    let nchunks = coarse.div_ceil(chunk);
    let batch = 8 * threads;
    let mut up = ChunkRows::default();
    // One output buffer per chunk of a batch, kept for the next batch: fresh ones were grown
    // from empty by doubling and freed after each batch, and refilling freed heap pages took
    // page faults on every batch.
    let mut outs: Vec<ChunkRows> = (0..batch).map(|_| ChunkRows::default()).collect();
    for b in (0..nchunks).step_by(batch) {
        let count = (b + batch).min(nchunks) - b;
        outs[..count]
            .par_iter_mut()
            .enumerate()
            .for_each(|(o, out)| {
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
                let c = b + o;
                let rows = (c * chunk, ((c + 1) * chunk).min(coarse));
                chunk_products(level, p, &pt, rows, phi, scratch, out);
            });
        // Appended in chunk order: one buffer, grown by doubling (mremap for large blocks),
        // each chunk's entries copied in parallel. The copy first touches the new pages, and
        // done serially it was 0.08–0.10 s of level 1's products at 1M points.
        for ch in &outs[..count] {
            let base = up.cols.len();
            up.lens.extend(ch.lens.iter().map(|l| base + l));
            up.cols.par_extend(ch.cols.par_iter().copied());
            up.w.par_extend(ch.w.par_iter().copied());
            up.c.par_extend(ch.c.par_iter().copied());
            up.diag_w.extend_from_slice(&ch.diag_w);
            up.diag_c.extend_from_slice(&ch.diag_c);
        }
    }
    drop(pool);
    drop(outs);
    // Pᵀ's last use: free it before the assembly, the step's memory peak.
    drop(pt);
    // The full level's mean degree: each upper entry stands for two.
    let pruned = degree_cap > 0.0 && (2 * up.cols.len()) as f64 / coarse.max(1) as f64 > degree_cap;
    if pruned {
        prune_upper(&mut up);
    }
    CoarseGraph {
        pruned,
        ..expand_symmetric(coarse, up)
    }
}

/// §2.4's degree cap on the upper triangle: drops the couplings below 1e-3 of either end's
/// degree, the sum of its full row. Both triangles hold the same bits, so pruning the upper
/// one and then mirroring it gives exactly the full rows pruned, with each degree summed as
/// [`Level::cut`] sums the full row (ascending column: the lower part, then the upper).
///
/// Until 2026-12-21 the cap pruned the full level after this function made it: on the 8-part
/// scene at 1M points and 0.3% noise (falloff 10, seed 1) level 2's unpruned full rows (mean
/// degree 87.7, pruned to 36.1; level 1 69.4 → 49.4) set `segment`'s peak RSS, 731 MB.
///
/// O(nnz), serial: two passes over the entries.
fn prune_upper(up: &mut ChunkRows) {
    let n = up.lens.len();
    let start = |lens: &[usize], k: usize| if k == 0 { 0 } else { lens[k - 1] };
    // Before row k is reached, degree[k] holds Σ_{j<k} w_jk in ascending j: its full row's
    // lower part, summed first as the full row begins with it.
    let mut degree = vec![0f64; n];
    for k in 0..n {
        let mut d = degree[k];
        for e in start(&up.lens, k)..up.lens[k] {
            let x = f64::from(up.w[e]);
            d += x;
            degree[up.cols[e] as usize] += x;
        }
        degree[k] = d;
    }
    let mut at = 0;
    let mut from = 0;
    for k in 0..n {
        let end = up.lens[k];
        for e in from..end {
            let x = f64::from(up.w[e]);
            if x >= 1e-3 * degree[k] && x >= 1e-3 * degree[up.cols[e] as usize] {
                up.cols[at] = up.cols[e];
                up.w[at] = up.w[e];
                up.c[at] = up.c[e];
                at += 1;
            }
        }
        from = end;
        up.lens[k] = at;
    }
    up.cols.truncate(at);
    up.cols.shrink_to_fit();
    up.w.truncate(at);
    up.w.shrink_to_fit();
    up.c.truncate(at);
    up.c.shrink_to_fit();
}

/// A row being accumulated: columns in first-touch order and their two sums (coupling, count),
/// plus [`SPARES`] spare slots at the end for the terms [`scatter`] filters out. The sums are
/// zero between rows. Each entry's two sums are one `[f64; 2]` (and so are the A rows'): one
/// cache line a term and one two-lane add and multiply, where two arrays took two of each. The
/// same sums to the bit; on the 100k-point bumpy sphere, single-threaded under cachegrind, the
/// products' instructions went 1,464M → 1,311M and their data reads 409M → 316M, writes 136M →
/// 106M (`segment` in all 5,859M → 5,683M instructions); wall time moved within this host's
/// noise.
#[derive(Default)]
struct RowBuf {
    cols: Vec<u32>,
    s: Vec<[f64; 2]>,
}

/// Spare slots a row keeps for filtered terms, taken in turn. With one, consecutive filtered
/// terms added to the same slot one after another, each waiting for the last (a chain through
/// memory): about a third of step 2's terms are filtered.
const SPARES: usize = 8;

impl RowBuf {
    /// Makes room for a row of at most `distinct` columns (and the spare slots).
    fn reserve(&mut self, distinct: usize) {
        let n = distinct + SPARES;
        if self.cols.len() < n {
            self.cols.resize(n, 0);
            self.s.resize(n, [0.0; 2]);
        }
    }

    /// Unsets the first `len` columns in `pos`.
    fn unmark(&self, len: usize, pos: &mut [u32]) {
        for &l in &self.cols[..len] {
            pos[l as usize] = u32::MAX;
        }
    }

    /// Zeroes the first `len` sums and the spare slots, for the next row.
    fn clear(&mut self, len: usize) {
        self.s[..len].fill([0.0; 2]);
        let spare = self.s.len().saturating_sub(SPARES);
        self.s[spare..].fill([0.0; 2]);
    }
}

/// Adds the `terms` (a coupling and a count per entry) of a sparse row, for the entries whose
/// column l is ≥ `floor`, to the row `buf` of length `len`, where `pos` maps a column to its
/// place (`u32::MAX` when absent). Every sum adds its terms in the
/// order they arrive: the same bits as a dense accumulator. The slices are plain locals so the
/// loop keeps its pointers in registers.
///
/// Branch-free: the first-touch test and the column filter are data-dependent and unpredictable,
/// so both select an index instead of a path (with the short list instead of a dense array,
/// level 1's products at 1M points went from 1.27 to 1.01 s single-threaded). A new column takes
/// slot `len`, a seen one its own, a filtered one the next spare slot ([`RowBuf::reserve`] makes
/// room for them).
#[inline(always)]
fn scatter(
    row_cols: &[u32],
    terms: impl Iterator<Item = [f64; 2]>,
    floor: usize,
    pos: &mut [u32],
    buf: &mut RowBuf,
    len: &mut usize,
) {
    let (cols, sums) = (&mut buf.cols[..], &mut buf.s[..]);
    let spare = cols.len() - SPARES;
    for (t, (&l, [tw, tc])) in row_cols.iter().zip(terms).enumerate() {
        let keep = l as usize >= floor;
        let q = pos[l as usize];
        let new = q == u32::MAX;
        let at = if !keep {
            spare + (t & (SPARES - 1))
        } else if new {
            *len
        } else {
            q as usize
        };
        cols[at] = l;
        let sum = &mut sums[at];
        sum[0] += tw;
        sum[1] += tc;
        pos[l as usize] = if keep { at as u32 } else { u32::MAX };
        *len += (keep && new) as usize;
    }
}

/// Step 1 and step 2 for coarse rows `first..end`.
///
/// Each entry is accumulated in a short list in the order its contributions arrive (`pos` maps a
/// column to its place), so every sum adds the same terms in the same order as a dense
/// accumulator would: A rows stay unsorted (step 2 only filters them), and only the output rows
/// are sorted.
fn chunk_products<F: Fn(usize, usize) -> f64>(
    level: &Level,
    p: &SparseRows,
    pt: &SparseRows,
    (first, end): (usize, usize),
    phi: Option<&F>,
    scratch: &mut Scratch,
    out: &mut ChunkRows,
) {
    let w = &level.coupling;
    let counts: Option<&[f32]> = match &level.count {
        EntryCounts::Unit => None,
        EntryCounts::Values(v) => Some(v),
        EntryCounts::Dropped => panic!("galerkin: the fine level's counts were dropped"),
    };
    let Scratch {
        pos,
        slot_of,
        a_cols,
        a_s,
        a_lens,
        children,
        row,
        order,
    } = scratch;
    let p_len = |j: usize| p.offsets[j + 1] - p.offsets[j];
    // Step 1: A_i = Σ_j w̃_ij P_j (W̃ = W plus the internal diagonal) for every child i of the
    // chunk's rows, keeping only the columns that one of them reads (below).
    for k in first..end {
        for &i in pt.row(k).0 {
            let i = i as usize;
            if slot_of[i] != u32::MAX {
                continue;
            }
            slot_of[i] = a_lens.len() as u32;
            children.push(i as u32);
            // Only i's parents in the chunk read A_i, and parent k reads the columns l ≥ k: the
            // smallest such parent (P's rows are sorted) bounds the columns kept. With `first`
            // as the bound, level 1's step 2 at 1M points read 90M terms, 70M with this; storing
            // A_i split by its parents, so each reads only its own l ≥ k (49M), was slower.
            let floor = {
                let pc = p.row(i).0;
                pc[pc.partition_point(|&c| (c as usize) < first)] as usize
            };
            let (s, e) = (w.offsets[i], w.offsets[i + 1]);
            // At most this many distinct columns.
            row.reserve(
                p_len(i)
                    + w.cols[s..e]
                        .iter()
                        .map(|&j| p_len(j as usize))
                        .sum::<usize>(),
            );
            let mut len = 0;
            let (wi, ci) = (level.internal_at(i), level.count_internal_at(i));
            if wi > 0.0 || ci > 0.0 {
                let (pc, pv) = p.row(i);
                let terms = pv.iter().map(|&x| [wi * x, ci * x]);
                scatter(pc, terms, floor, pos, row, &mut len);
            }
            for x in s..e {
                let cnt = counts.map_or(1.0, |c| c[x] as f64);
                let (pc, pv) = p.row(w.cols[x] as usize);
                let wij = f64::from(w.vals[x]);
                let terms = pv.iter().map(|&x| [wij * x, cnt * x]);
                scatter(pc, terms, floor, pos, row, &mut len);
            }
            row.unmark(len, pos);
            a_cols.extend_from_slice(&row.cols[..len]);
            a_s.extend_from_slice(&row.s[..len]);
            a_lens.push(a_cols.len());
            row.clear(len);
        }
    }
    let a_row = |r: usize| (if r == 0 { 0 } else { a_lens[r - 1] }, a_lens[r]);
    // Step 2: row k of PᵀA, diagonal and upper triangle.
    out.clear();
    for k in first..end {
        let (kids, pk) = pt.row(k);
        row.reserve(
            kids.iter()
                .map(|&i| {
                    let (s, e) = a_row(slot_of[i as usize] as usize);
                    e - s
                })
                .sum::<usize>(),
        );
        let mut len = 0;
        for (&i, &p_ik) in kids.iter().zip(pk) {
            let (s, e) = a_row(slot_of[i as usize] as usize);
            let terms = a_s[s..e].iter().map(|&[aw, ac]| [p_ik * aw, p_ik * ac]);
            scatter(&a_cols[s..e], terms, k, pos, row, &mut len);
        }
        row.unmark(len, pos);
        order.clear();
        order.extend(
            row.cols[..len]
                .iter()
                .enumerate()
                .map(|(e, &l)| (u64::from(l) << 32) | e as u64),
        );
        order.sort_unstable();
        let (mut diag_w, mut diag_c) = (0.0, 0.0);
        for &key in order.iter() {
            let e = (key & u64::from(u32::MAX)) as usize;
            let (l, [sw, sc]) = (row.cols[e], row.s[e]);
            if l as usize == k {
                diag_w = sw;
                diag_c = sc;
            } else {
                let scaled = match phi {
                    Some(phi) => sw * phi(k, l as usize),
                    None => sw,
                };
                out.cols.push(l);
                out.w.push(scaled as f32);
                out.c.push(sc as f32);
            }
        }
        out.lens.push(out.cols.len());
        out.diag_w.push(diag_w);
        out.diag_c.push(diag_c);
        row.clear(len);
    }
    for &i in children.iter() {
        slot_of[i as usize] = u32::MAX;
    }
}

/// The full symmetric matrix from its strict upper triangle (rows ascending), in place: row k
/// becomes the mirrored entries (l, k), l < k, in ascending l, then its own upper entries. Both
/// triangles hold the same bits, so the result is symmetric exactly.
///
/// The buffers grow to twice their length and the upper rows move right, last row first (each
/// row's destination starts at or after its source, so nothing unread is overwritten); the
/// lower parts are then filled from the moved upper rows. O(nnz), in parts (below).
fn expand_symmetric(n: usize, up: ChunkRows) -> CoarseGraph {
    expand_in_parts(n, up, 4 * rayon::current_num_threads().max(1))
}

/// [`expand_symmetric`] with the rows cut into `parts` ranges of about equal entries. The
/// counting and the mirroring of the entries whose both ends lie in one range run in parallel,
/// each range in its own slice of the buffers; the entries that cross from one range to a
/// later one (the ranges are runs of Morton-ordered nodes, so few) are mirrored afterwards, in
/// order. A mirrored row is [crossing entries | own entries], both in ascending column, so the
/// result is the same for any `parts`: the sequential expansion (`parts` = 1) was level 1's
/// largest serial step at 1M points (0.13 s of the 2-core run).
fn expand_in_parts(n: usize, up: ChunkRows, parts: usize) -> CoarseGraph {
    let m = up.cols.len();
    let ChunkRows {
        mut cols,
        mut w,
        mut c,
        lens,
        diag_w,
        diag_c,
    } = up;
    let start = |k: usize| if k == 0 { 0 } else { lens[k - 1] };
    let upper_len = |k: usize| lens[k] - start(k);
    // Row ranges [bounds[p], bounds[p + 1]) of about m / parts entries each.
    let parts = parts.clamp(1, n.max(1));
    let bounds: Vec<usize> = (0..=parts)
        .map(|p| match p {
            0 => 0,
            p if p == parts => n,
            p => lens.partition_point(|&e| e < m * p / parts),
        })
        .collect();
    // Each range counts its own entries' mirrors and lists (row, place in row) of the entries
    // that cross into a later range.
    let mut own = vec![0u32; n];
    let crossing: Vec<Vec<(u32, u32)>> = split_at_cuts(&mut own, &bounds)
        .into_par_iter()
        .enumerate()
        .map(|(p, own)| {
            let (first, end) = (bounds[p], bounds[p + 1]);
            let mut crossing = Vec::new();
            for k in first..end {
                let row = &cols[start(k)..lens[k]];
                for (r, &l) in row.iter().enumerate() {
                    let l = l as usize;
                    if l < end {
                        own[l - first] += 1;
                    } else {
                        crossing.push((k as u32, r as u32));
                    }
                }
            }
            crossing
        })
        .collect();
    let mut cross = vec![0u32; n];
    for &(k, r) in crossing.iter().flatten() {
        cross[cols[start(k as usize) + r as usize] as usize] += 1;
    }
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0usize);
    for k in 0..n {
        let next = offsets[k] + (own[k] + cross[k]) as usize + upper_len(k);
        offsets.push(next);
    }
    drop(own);
    debug_assert_eq!(offsets[n], 2 * m);
    // Twice the length: the new half written in parallel (its pages are first touched there).
    cols.reserve_exact(m);
    w.reserve_exact(m);
    c.reserve_exact(m);
    cols.par_extend(rayon::iter::repeat_n(0u32, m));
    w.par_extend(rayon::iter::repeat_n(0f32, m));
    c.par_extend(rayon::iter::repeat_n(0f32, m));
    for k in (0..n).rev() {
        let (s, e) = (start(k), lens[k]);
        let dst = offsets[k + 1] - (e - s);
        cols.copy_within(s..e, dst);
        w.copy_within(s..e, dst);
        c.copy_within(s..e, dst);
    }
    let upper_at = |k: usize| offsets[k + 1] - upper_len(k);
    // Own mirrors: each range in its own slice, its rows' lower parts after their crossing
    // entries; scanning rows k ascending fills each row l's part in ascending k.
    let cuts: Vec<usize> = bounds.iter().map(|&r| offsets[r]).collect();
    let slices = split_at_cuts(&mut cols, &cuts)
        .into_iter()
        .zip(split_at_cuts(&mut w, &cuts))
        .zip(split_at_cuts(&mut c, &cuts))
        .enumerate()
        .collect::<Vec<_>>();
    slices.into_par_iter().for_each(|(p, ((cols, w), c))| {
        let (first, end, base) = (bounds[p], bounds[p + 1], cuts[p]);
        let mut fill: Vec<usize> = (first..end)
            .map(|l| offsets[l] + cross[l] as usize - base)
            .collect();
        for k in first..end {
            for e in upper_at(k) - base..offsets[k + 1] - base {
                let l = cols[e] as usize;
                if l < end {
                    let at = fill[l - first];
                    cols[at] = k as u32;
                    w[at] = w[e];
                    c[at] = c[e];
                    fill[l - first] += 1;
                }
            }
        }
    });
    // Crossing mirrors, ranges ascending and rows ascending within each: every row's crossing
    // entries in ascending k, before its own.
    cross.fill(0);
    for &(k, r) in crossing.iter().flatten() {
        let k = k as usize;
        let e = upper_at(k) + r as usize;
        let l = cols[e] as usize;
        let at = offsets[l] + cross[l] as usize;
        cols[at] = k as u32;
        w[at] = w[e];
        c[at] = c[e];
        cross[l] += 1;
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
        pruned: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random strict upper triangle over `n` rows, rows ascending, columns ascending.
    fn random_upper(n: usize, seed: u64) -> ChunkRows {
        let mut x = seed;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut up = ChunkRows::default();
        for k in 0..n {
            for l in k + 1..n {
                // Mostly near the diagonal, some far: crossings between any ranges.
                let near = l - k <= 3;
                if next() % 100 < if near { 70 } else { 3 } {
                    up.cols.push(l as u32);
                    up.w.push((next() % 1000) as f32 * 0.5);
                    up.c.push((next() % 7) as f32);
                }
            }
            up.lens.push(up.cols.len());
            up.diag_w.push(k as f64);
            up.diag_c.push(1.0);
        }
        up
    }

    fn clone(up: &ChunkRows) -> ChunkRows {
        ChunkRows {
            cols: up.cols.clone(),
            w: up.w.clone(),
            c: up.c.clone(),
            lens: up.lens.clone(),
            diag_w: up.diag_w.clone(),
            diag_c: up.diag_c.clone(),
        }
    }

    #[test]
    fn the_degree_cap_keeps_exactly_the_full_rows_couplings_above_it_at_both_ends() {
        // Pruning the upper triangle and then mirroring it must give the full rows filtered
        // plainly: entry (k, l) kept when w ≥ 1e-3 of both rows' sums, each summed as
        // `Level::cut` sums a full row; the same columns, value bits and count bits.
        let mut dropped = 0;
        for (n, seed) in [(0, 1), (1, 2), (2, 3), (57, 4), (300, 5), (2000, 6)] {
            let mut up = random_upper(n, seed);
            // Weights over six decades, so the cap drops some.
            let mut x = seed;
            for w in &mut up.w {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *w = 10f32.powf(-6.0 * (x >> 40) as f32 / (1u64 << 24) as f32);
            }
            let full = expand_in_parts(n, clone(&up), 3);
            let degree: Vec<f64> = (0..n)
                .map(|k| full.coupling.row(k).1.iter().map(|&v| f64::from(v)).sum())
                .collect();
            prune_upper(&mut up);
            assert_eq!(up.cols.capacity(), up.cols.len());
            let pruned = expand_in_parts(n, up, 3);
            for k in 0..n {
                let entries = |g: &CoarseGraph| -> Vec<(u32, u32, u32)> {
                    let (s, e) = (g.coupling.offsets[k], g.coupling.offsets[k + 1]);
                    (s..e)
                        .map(|i| {
                            (
                                g.coupling.cols[i],
                                g.coupling.vals[i].to_bits(),
                                g.count[i].to_bits(),
                            )
                        })
                        .collect()
                };
                let all = entries(&full);
                let want: Vec<(u32, u32, u32)> = all
                    .iter()
                    .copied()
                    .filter(|&(l, v, _)| {
                        let v = f64::from(f32::from_bits(v));
                        v >= 1e-3 * degree[k] && v >= 1e-3 * degree[l as usize]
                    })
                    .collect();
                dropped += all.len() - want.len();
                assert_eq!(entries(&pruned), want, "n {n} row {k}");
            }
            assert_eq!(pruned.internal, full.internal);
        }
        assert!(dropped > 0, "the cap dropped nothing");
    }

    #[test]
    fn expanding_in_parts_gives_the_full_rows_for_any_number_of_parts() {
        for (n, seed) in [(0, 1), (1, 2), (2, 3), (57, 4), (300, 5)] {
            let up = random_upper(n, seed);
            // The full rows, made the plain way: every (k, l) and its mirror, rows sorted.
            let mut rows: Vec<Vec<(u32, f32, f32)>> = vec![Vec::new(); n];
            for k in 0..n {
                let s = if k == 0 { 0 } else { up.lens[k - 1] };
                for e in s..up.lens[k] {
                    let l = up.cols[e] as usize;
                    rows[k].push((l as u32, up.w[e], up.c[e]));
                    rows[l].push((k as u32, up.w[e], up.c[e]));
                }
            }
            for r in &mut rows {
                r.sort_by_key(|e| e.0);
            }
            for parts in [1, 2, 3, 7, 1000] {
                let g = expand_in_parts(n, clone(&up), parts);
                assert_eq!(g.coupling.rows(), n, "n {n} parts {parts}");
                for (k, want) in rows.iter().enumerate() {
                    let (cs, vs) = g.coupling.row(k);
                    let (s, e) = (g.coupling.offsets[k], g.coupling.offsets[k + 1]);
                    let got: Vec<(u32, f32, f32)> = cs
                        .iter()
                        .zip(vs)
                        .zip(&g.count[s..e])
                        .map(|((&l, &v), &c)| (l, v, c))
                        .collect();
                    assert_eq!(&got, want, "n {n} parts {parts} row {k}");
                }
                assert_eq!(g.internal, up.diag_w);
                assert_eq!(g.count_internal, up.diag_c);
            }
        }
    }
}
