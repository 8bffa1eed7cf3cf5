//! Label boundaries moved onto the surfaces they belong to (`--refit-sweeps`): the last step of
//! `label` with `Rest::Connected`, on point sets with oriented normals.
//!
//! Under noise, where a part meets its neighbour at a shallow angle (a sphere sunk into a slab
//! meets it at about 30°), the band above the contact is within a few σ of the other surface's
//! plane, and the hierarchy's boundary, blurred by the geometry neighbourhood, leaves the part's
//! foot to its neighbour: on layout 1 at 100k points and 0.3% noise the slab's label took 600–750
//! points of each of three parts, up to 8–16 spacings from the contact, and those parts had no
//! false positives. Normals cannot tell them apart there (they are a mixture of both surfaces);
//! positions can: the foot lies on the part's surface continued, and well off the neighbour's.
//!
//! ```text
//!  cells of 0.6 R (R the radius, in point spacings), each with the 3×3×3 block around it
//!  S_X     = the quadric height field fitted to label X's points of the block (trimmed), its
//!            normal turned to the side their oriented normals face
//!  S_L|M   = the same fitted to L's points farther than 2σ from S_M
//!  per sweep, parallel over the cells near a label boundary (the first sweep's cells: within
//!  one cell of a boundary as the hierarchy left it; later sweeps: those of them around a move):
//!    a point of label L moves to label M when it lies within `within`·σ of S_M and more
//!    than `beyond`·σ outside S_L|M (the nearest such M; all moves of a sweep at once)
//!  where a label's normals spread over the block (a thin cylinder, all the way round): its
//!    facet facing the point's way instead, fitted to its points whose normals lie within 60°
//!    of the nearest of 26 directions to the point's normal
//! ```
//!
//! Why each part of the rule (layout scenes, 25k–1M points):
//! - L's surface without its points near M's: with them, a fit around a point deep in a wrongly
//!   labelled foot hugs the foot (a robust plane fit of the slab's label there had the foot
//!   within 0.3σ).
//! - Outside L's surface, not merely off it: a label holding two faces across a convex crease
//!   (a slab piece with its side) gave its top to the piece beside it (25k, 0.05%: 0.741 →
//!   0.688); a foot lies outside the ground it rests on.
//! - Facets where a label's normals spread: a height field cannot hold a part that curves all
//!   the way round within a block, such as the 8-part table's legs (radius 0.07, a block 0.13–0.26
//!   across at 100k points), and the legs' tops stayed with the table (at 100k points and 0.1%
//!   noise with `--s1 0.005`, where all four legs are found: IoU 0.82–0.90, with facets
//!   0.89–0.94). For every label (the table's flat underside
//!   too) facets cost 0.942 / 0.885 / 135 on the grid against 0.949 / 0.893 / 149: under 0.3%
//!   noise and at 400k–1M points every cell fell ([`FACET_SPREAD`] has the rest).
//! - Near the boundaries the hierarchy drew only: without that cap labels crept over their
//!   neighbours sweep after sweep at 1M points and 0.3% noise (layout 1, within 1.5: ARI 0.931
//!   with 8 sweeps, 0.875 with 32; with the cap 0.932 and 0.927). Fitting M's surface without
//!   its points near L's as well changed no sweep's means with the cap.

use rayon::prelude::*;

use crate::math::Vec3;

/// The parameters of [`refit_boundaries`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Refit {
    /// Sweeps; 0 disables.
    pub sweeps: usize,
    /// The block's radius, in point spacings (√ of the area per point).
    pub radius: f64,
    /// A point moves only onto a surface it lies within this many σ of.
    pub within: f64,
    /// ... and only off its own label's surface when it lies more than this many σ outside it.
    pub beyond: f64,
}

/// The default [`Refit::sweeps`].
pub const REFIT_SWEEPS: usize = 8;
/// The default [`Refit::radius`].
pub const REFIT_RADIUS: f64 = 7.0;
/// The default [`Refit::within`]. Measured (grid / seed-2 / held-out sweeps, mean ARI / mean
/// worst / parts found): 1.5 0.946 / 0.889 / 148, 0.949 / 0.876 / 147, 0.975 / 0.883 / 21; 2.0
/// 0.948 / 0.891 / 149, 0.951 / 0.877 / 148, 0.978 / 0.887 / 21; 2.5 0.949 / 0.893 / 149, 0.952
/// / 0.878 / 148, 0.979 / 0.888 / 21; 3.0 0.949 / 0.892 / 148, 0.952 / 0.878 / 148, 0.979 /
/// 0.888 / 21; 4.0 0.947 / 0.892 / 147, 0.951 / 0.877 / 147, 0.980 / 0.889 / 21 (the trend
/// ends at 2.5). `REFIT_BEYOND` 2.0 instead of 2.5: grid 0.945 / 0.888 /
/// 148; `REFIT_RADIUS` 5 / 10 instead of 7: 0.943 / 0.886 / 145 and 0.939 / 0.880 / 141 (all
/// with within 1.5).
pub const REFIT_WITHIN: f64 = 2.5;
/// The default [`Refit::beyond`].
pub const REFIT_BEYOND: f64 = 2.5;

/// A cell's edge, as a fraction of the radius: a point's block reaches 0.6–1.2 R around it.
const CELL_OF_RADIUS: f64 = 0.6;
/// A label's points in a block fewer than this are not fitted.
const MIN_POINTS: usize = 15;
/// L's surface is fitted to its points farther than this many σ from M's.
const AWAY: f64 = 2.0;
/// A label's normals in a block spread when their mean resultant length (|Σ n| / count) is
/// below this; its surface is then fitted per facet ([`Facets`]). Measured 2026-12-21 (mean ARI
/// / mean worst / parts found, and the parts with best IoU ≥ 0.9 over each set's scenes): grid
/// 0.949 / 0.893 / 149 → 0.950 / 0.893 / 150 (408 → 412 of 528), seed 2 0.952 / 0.878 / 148 →
/// 0.953 / 0.879 / 149 (415 → 416), seed 3 0.947 / 0.886 / 144 → 0.948 / 0.887 / 145 (402 →
/// 404), the grid turned 1° 0.941 / 0.853 / 144 → 0.942 / 0.853 / 143 (399 → 402), held-out
/// layouts 0.979 / 0.888 / 21 as before; no part anywhere fell below
/// 0.9 or by more than 0.1. Grid with 0.2: 0.950 / 0.893 / 150, 410 parts (two legs lost); 0.4:
/// 0.950 / 0.893 / 149, 412 (one part gained, one lost). With an experiment build (L's surface fitted without its points
/// near M's whole surface, not its facet): 0.3 the same grid, 0.5 0.949 / 0.893 / 148, every
/// label (above 1) 0.942 / 0.885 / 135, and with L's facet never falling back to all of L
/// 0.937 / 0.880 / 132.
pub const FACET_SPREAD: f64 = 0.3;
/// A facet holds the label's points whose normals lie within this cosine (60°) of its direction.
/// Measured 2026-12-21 on the grid (parts with best IoU ≥ 0.9 against 0.5's 412 of 528): 0.35
/// (70°) 412, no part moved by more than 0.1; 0.7 (45°) 411, two gained and three lost (the
/// means 0.950 / 0.893 / 149 for both).
const FACET_COS: f64 = 0.5;
/// Trimming passes of a fit, and the residual cut-off in robust standard deviations.
const TRIMS: usize = 3;
const TRIM_AT: f64 = 2.5;

impl Default for Refit {
    fn default() -> Self {
        Refit {
            sweeps: REFIT_SWEEPS,
            radius: REFIT_RADIUS,
            within: REFIT_WITHIN,
            beyond: REFIT_BEYOND,
        }
    }
}

/// The scene's scale, as the pipeline measured it (`pipeline::choose_geom_k`): σ̂ (absolute) and
/// the area per point h̄².
#[derive(Debug, Clone, Copy)]
pub struct Scale {
    /// The noise σ̂.
    pub noise: f64,
    /// The area per point h̄².
    pub area_per_point: f64,
}

/// A quadric height field z = c·(a², ab, b², a, b, 1) over a frame (origin, tangents t1, t2,
/// normal n), in units of the frame's scale.
#[derive(Clone, Copy)]
struct Quadric {
    origin: [f64; 3],
    frame: [[f64; 3]; 3],
    inv_scale: f64,
    c: [f64; 6],
}

impl Quadric {
    /// |z − f(a, b)| in absolute units (the height field's vertical distance).
    fn distance(&self, p: Vec3) -> f64 {
        self.signed(p).abs()
    }

    /// z − f(a, b) in absolute units: positive on the side the fitted points' normals face.
    fn signed(&self, p: Vec3) -> f64 {
        let (a, b, z) = self.local(p);
        (z - self.height(a, b)) / self.inv_scale
    }

    fn local(&self, p: Vec3) -> (f64, f64, f64) {
        let q: [f64; 3] =
            std::array::from_fn(|k| (f64::from(p[k]) - self.origin[k]) * self.inv_scale);
        let d = |v: &[f64; 3]| q[0] * v[0] + q[1] * v[1] + q[2] * v[2];
        (d(&self.frame[0]), d(&self.frame[1]), d(&self.frame[2]))
    }

    fn height(&self, a: f64, b: f64) -> f64 {
        let c = &self.c;
        c[0] * a * a + c[1] * a * b + c[2] * b * b + c[3] * a + c[4] * b + c[5]
    }
}

fn monomials(a: f64, b: f64) -> [f64; 6] {
    [a * a, a * b, b * b, a, b, 1.0]
}

/// The quadric fitted to `pts` (trimmed: [`TRIMS`] refits to the points within [`TRIM_AT`]
/// robust deviations, never below `floor`), or `None` when too few points or degenerate.
fn fit(
    xyz: &[Vec3],
    normals: &[Vec3],
    pts: &[u32],
    scale: f64,
    floor: f64,
    keep: &mut Vec<bool>,
) -> Option<Quadric> {
    if pts.len() < MIN_POINTS {
        return None;
    }
    let inv = 1.0 / scale;
    // The frame: centroid and principal axes (smallest last as the normal).
    let mut mean = [0.0f64; 3];
    for &i in pts {
        for k in 0..3 {
            mean[k] += f64::from(xyz[i as usize][k]);
        }
    }
    let m = pts.len() as f64;
    mean.iter_mut().for_each(|v| *v /= m);
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for &i in pts {
        let q = nalgebra::Vector3::from_fn(|k, _| (f64::from(xyz[i as usize][k]) - mean[k]) * inv);
        cov += q * q.transpose();
    }
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut axes: [usize; 3] = [0, 1, 2];
    axes.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
    let mut frame: [[f64; 3]; 3] =
        std::array::from_fn(|r| std::array::from_fn(|k| eig.eigenvectors[(k, axes[r])]));
    // The normal axis turned to the side the points' oriented normals face.
    let facing: f64 = pts
        .iter()
        .map(|&i| normals[i as usize])
        .filter(|n| n[0].is_finite())
        .map(|n| (0..3).map(|k| f64::from(n[k]) * frame[2][k]).sum::<f64>())
        .sum();
    if facing < 0.0 {
        frame[2] = frame[2].map(|v| -v);
    }
    let mut quad = Quadric {
        origin: mean,
        frame,
        inv_scale: inv,
        c: [0.0; 6],
    };
    let local: Vec<(f64, f64, f64)> = pts.iter().map(|&i| quad.local(xyz[i as usize])).collect();
    keep.clear();
    keep.resize(pts.len(), true);
    let mut res = Vec::with_capacity(pts.len());
    for pass in 0..=TRIMS {
        let mut ata = nalgebra::Matrix6::<f64>::zeros();
        let mut atz = nalgebra::Vector6::<f64>::zeros();
        let mut used = 0;
        for (&(a, b, z), _) in local.iter().zip(keep.iter()).filter(|(_, &k)| k) {
            let v = nalgebra::Vector6::from(monomials(a, b));
            ata += v * v.transpose();
            atz += v * z;
            used += 1;
        }
        if used < MIN_POINTS {
            return (pass > 0).then_some(quad);
        }
        let c = ata.cholesky()?.solve(&atz);
        quad.c = std::array::from_fn(|k| c[k]);
        if pass == TRIMS {
            break;
        }
        res.clear();
        res.extend(
            local
                .iter()
                .zip(keep.iter())
                .filter(|(_, &k)| k)
                .map(|(&(a, b, z), _)| (z - quad.height(a, b)).abs()),
        );
        let mid = res.len() / 2;
        let median = *res.select_nth_unstable_by(mid, f64::total_cmp).1;
        let cut = TRIM_AT * (1.4826 * median).max(floor * inv);
        for (k, &(a, b, z)) in keep.iter_mut().zip(&local) {
            *k = (z - quad.height(a, b)).abs() < cut;
        }
    }
    Some(quad)
}

/// Moves boundary points of `label` (one per fine node, in Morton order) to the neighbouring
/// label whose surface they lie on (module docs). Returns the points moved.
///
/// # Parameters
/// - `graph`: the fine graph's rows, which say where the label boundaries are.
/// - `xyz`: the nodes' positions.
///
/// # Complexity
/// A sort of the nodes by cell, then per sweep a few small least-squares fits per cell near a
/// boundary, parallel over cells; each cell's moves are decided from the labels as the sweep
/// found them and collected in cell order, so the result is the same for any thread count.
pub fn refit_boundaries(
    label: &mut [u64],
    (offsets, cols): (&[usize], &[u32]),
    xyz: &[Vec3],
    normals: &[Vec3],
    scale: Scale,
    params: Refit,
) -> usize {
    let n = label.len();
    let spacing = scale.area_per_point.max(0.0).sqrt();
    let sigma = scale.noise;
    if params.sweeps == 0 || n == 0 || !(spacing > 0.0) || !(sigma > 0.0) {
        return 0;
    }
    let row = |i: usize| &cols[offsets[i]..offsets[i + 1]];
    let boundary: Vec<u32> = (0..n as u32)
        .into_par_iter()
        .with_min_len(1 << 12)
        .filter(|&i| {
            row(i as usize)
                .iter()
                .any(|&j| label[j as usize] != label[i as usize])
        })
        .collect();
    if boundary.is_empty() {
        return 0;
    }
    let radius = params.radius * spacing;
    let edge = CELL_OF_RADIUS * radius;
    let key_of = |p: Vec3| -> Option<u64> {
        let mut key = 0u64;
        for &v in &p {
            // Positions are relative to the bounding box's minimum: ≥ 0 but for rounding.
            let c = (f64::from(v) / edge).floor().max(0.0);
            if !(0.0..f64::from(1u32 << 20)).contains(&c) {
                return None;
            }
            key = (key << 21) | c as u64;
        }
        Some(key)
    };
    // Nodes sorted by cell; cells as (key, start, end).
    let keys: Vec<u64> = xyz
        .par_iter()
        .map(|&p| key_of(p).unwrap_or(u64::MAX))
        .collect();
    let mut order: Vec<u32> = (0..n as u32)
        .filter(|&i| keys[i as usize] != u64::MAX)
        .collect();
    order.par_sort_unstable_by_key(|&i| (keys[i as usize], i));
    let mut cells: Vec<(u64, usize, usize)> = Vec::new();
    for (r, &i) in order.iter().enumerate() {
        let k = keys[i as usize];
        match cells.last_mut() {
            Some(c) if c.0 == k => c.2 = r + 1,
            _ => cells.push((k, r, r + 1)),
        }
    }
    let find = |k: u64| cells.binary_search_by_key(&k, |c| c.0).ok();
    let neighbours = |k: u64| -> Vec<usize> {
        let (x, y, z) = (
            (k >> 42) as i64,
            ((k >> 21) & 0x1f_ffff) as i64,
            (k & 0x1f_ffff) as i64,
        );
        let mut out = Vec::with_capacity(27);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let (a, b, c) = (x + dx, y + dy, z + dz);
                    if a < 0 || b < 0 || c < 0 {
                        continue;
                    }
                    let key = ((a as u64) << 42) | ((b as u64) << 21) | c as u64;
                    if let Some(ci) = find(key) {
                        out.push(ci);
                    }
                }
            }
        }
        out
    };
    let mut moved = 0;
    // The cells within one cell of a boundary point.
    let mut seeds: Vec<usize> = boundary
        .iter()
        .filter_map(|&i| find(keys[i as usize]))
        .collect();
    drop(boundary);
    let mut eligible: Option<Vec<usize>> = None;
    for _ in 0..params.sweeps {
        seeds.dedup();
        seeds.par_sort_unstable();
        seeds.dedup();
        let mut near: Vec<usize> = seeds
            .par_iter()
            .flat_map_iter(|&c| neighbours(cells[c].0))
            .collect();
        near.par_sort_unstable();
        near.dedup();
        // Only the cells near the boundaries as the hierarchy left them: a label may take back
        // a band along its boundary, not creep over its neighbour sweep after sweep.
        match &eligible {
            None => eligible = Some(near.clone()),
            Some(first) => near.retain(|c| first.binary_search(c).is_ok()),
        }
        let labels: &[u64] = label;
        let moves: Vec<(u32, u64)> = near
            .par_iter()
            .flat_map_iter(|&c| {
                decide_cell(
                    c,
                    &cells,
                    &order,
                    &neighbours,
                    labels,
                    (xyz, normals),
                    sigma,
                    radius,
                    &params,
                )
            })
            .collect();
        if moves.is_empty() {
            break;
        }
        for &(i, l) in &moves {
            label[i as usize] = l;
        }
        moved += moves.len();
        // A cell whose block saw no move decided to keep all its points and would again: only
        // the blocks around the moved points can decide otherwise next sweep.
        seeds.clear();
        seeds.extend(moves.iter().filter_map(|&(i, _)| find(keys[i as usize])));
    }
    moved
}

/// The moves of cell `c`'s points.
#[allow(clippy::too_many_arguments)]
fn decide_cell(
    c: usize,
    cells: &[(u64, usize, usize)],
    order: &[u32],
    neighbours: &(dyn Fn(u64) -> Vec<usize> + Sync),
    label: &[u64],
    (xyz, normals): (&[Vec3], &[Vec3]),
    sigma: f64,
    radius: f64,
    params: &Refit,
) -> Vec<(u32, u64)> {
    let own = &order[cells[c].1..cells[c].2];
    // The block's points by label (labels ascending, points in cell order).
    let mut block: Vec<(u64, u32)> = neighbours(cells[c].0)
        .iter()
        .flat_map(|&b| {
            order[cells[b].1..cells[b].2]
                .iter()
                .map(|&i| (label[i as usize], i))
        })
        .collect();
    block.sort_unstable();
    let mut groups: Vec<(u64, Vec<u32>)> = Vec::new();
    for &(l, i) in &block {
        match groups.last_mut() {
            Some(g) if g.0 == l => g.1.push(i),
            _ => groups.push((l, vec![i])),
        }
    }
    groups.retain(|g| g.1.len() >= MIN_POINTS);
    if groups.len() < 2 {
        return Vec::new();
    }
    let mut keep = Vec::new();
    // S_X for every label X of the block; S_L|M, L's surface fitted to its points farther than
    // AWAY σ from S_M, as needed.
    let surface: Vec<Option<Quadric>> = groups
        .iter()
        .map(|g| fit(xyz, normals, &g.1, radius, sigma, &mut keep))
        .collect();
    let g = groups.len();
    let mut apart: Vec<Option<Option<Quadric>>> = vec![None; g * g];
    let mut apart_of = |x: usize, y: usize, keep: &mut Vec<bool>| -> Option<Quadric> {
        *apart[x * g + y].get_or_insert_with(|| {
            let sy = surface[y]?;
            let away: Vec<u32> = groups[x]
                .1
                .iter()
                .copied()
                .filter(|&j| sy.distance(xyz[j as usize]) > AWAY * sigma)
                .collect();
            fit(xyz, normals, &away, radius, sigma, keep)
        })
    };
    // Facets (module docs) of the labels whose normals spread, keyed (M, M, direction), and L's
    // surface without its points near M's facet, keyed (L, M, direction).
    let facets = Facets::new(&groups, normals);
    let mut facet = Fits::default();
    let mut facet_apart = Fits::default();
    let mut moves = Vec::new();
    for &i in own {
        let li = label[i as usize];
        let Some(gl) = groups.iter().position(|g| g.0 == li) else {
            continue;
        };
        let p = xyz[i as usize];
        // Only a label whose normals spread reads the direction.
        let d = if facets.any {
            facets.direction(normals[i as usize])
        } else {
            None
        };
        let mut best: Option<(f64, u64)> = None;
        for (gm, group) in groups.iter().enumerate() {
            if gm == gl {
                continue;
            }
            // M's facet facing the point's way where M's normals spread, else M's surface.
            let facet_m = match d {
                Some(d) if facets.spread[gm] => facet.get_or_fit((gm, gm, d), || {
                    let pts = facets.facing(&groups[gm].1, normals, d);
                    fit(xyz, normals, &pts, radius, sigma, &mut keep)
                }),
                _ => None,
            };
            let Some(sm) = facet_m.or(surface[gm]) else {
                continue;
            };
            let dm = sm.distance(p) / sigma;
            if dm > params.within || best.is_some_and(|b| b.0 <= dm) {
                continue;
            }
            // L's surface (its facet where its normals spread) without its points near M's.
            let sl = match d {
                Some(d) if facets.spread[gl] || facet_m.is_some() => {
                    facet_apart.get_or_fit((gl, gm, d), || {
                        let away = |pts: &[u32]| -> Vec<u32> {
                            let far = |&j: &u32| sm.distance(xyz[j as usize]) > AWAY * sigma;
                            pts.iter().copied().filter(far).collect()
                        };
                        let facing = facets.spread[gl]
                            .then(|| {
                                let pts = away(&facets.facing(&groups[gl].1, normals, d));
                                fit(xyz, normals, &pts, radius, sigma, &mut keep)
                            })
                            .flatten();
                        // Too few of L's points face this way, or its normals do not spread:
                        // all of them.
                        facing.or_else(|| {
                            fit(xyz, normals, &away(&groups[gl].1), radius, sigma, &mut keep)
                        })
                    })
                }
                _ => apart_of(gl, gm, &mut keep),
            };
            let Some(sl) = sl else {
                continue;
            };
            if sl.signed(p) / sigma > params.beyond {
                best = Some((dm, group.0));
            }
        }
        if let Some((_, l)) = best {
            moves.push((i, l));
        }
    }
    moves
}

/// Surfaces of one block fitted as first needed, by (label, label, direction): a few per cell,
/// where a table over every key was allocated and cleared for every cell.
#[derive(Default)]
struct Fits {
    done: Vec<((usize, usize, usize), Option<Quadric>)>,
}

impl Fits {
    fn get_or_fit(
        &mut self,
        key: (usize, usize, usize),
        fit: impl FnOnce() -> Option<Quadric>,
    ) -> Option<Quadric> {
        if let Some(&(_, q)) = self.done.iter().find(|e| e.0 == key) {
            return q;
        }
        let q = fit();
        self.done.push((key, q));
        q
    }
}

/// The directions a facet faces: a cube's 6 face, 12 edge and 8 corner directions.
const DIRECTIONS: usize = 26;

/// Which labels of a block have spread normals ([`FACET_SPREAD`]), and the facet directions.
struct Facets {
    /// Per label (the block's groups): whether its normals spread.
    spread: Vec<bool>,
    /// Whether any does.
    any: bool,
    /// The [`DIRECTIONS`] unit vectors.
    dirs: [[f64; 3]; DIRECTIONS],
}

impl Facets {
    fn new(groups: &[(u64, Vec<u32>)], normals: &[Vec3]) -> Facets {
        let spread: Vec<bool> = groups
            .iter()
            .map(|g| {
                let (mut sum, mut count) = ([0.0f64; 3], 0usize);
                for n in g.1.iter().map(|&j| normals[j as usize]) {
                    if n[0].is_finite() {
                        count += 1;
                        (0..3).for_each(|k| sum[k] += f64::from(n[k]));
                    }
                }
                let length = sum.iter().map(|v| v * v).sum::<f64>().sqrt();
                count > 0 && length < FACET_SPREAD * count as f64
            })
            .collect();
        let mut dirs = [[0.0; 3]; DIRECTIONS];
        let mut at = 0;
        for a in -1i32..=1 {
            for b in -1i32..=1 {
                for c in -1i32..=1 {
                    if (a, b, c) != (0, 0, 0) {
                        let len = f64::from(a * a + b * b + c * c).sqrt();
                        dirs[at] = [a, b, c].map(|v| f64::from(v) / len);
                        at += 1;
                    }
                }
            }
        }
        Facets {
            any: spread.contains(&true),
            spread,
            dirs,
        }
    }

    fn dot(&self, d: usize, n: Vec3) -> f64 {
        (0..3).map(|k| self.dirs[d][k] * f64::from(n[k])).sum()
    }

    /// The direction nearest the normal `n` (ties: the first), `None` without a normal.
    fn direction(&self, n: Vec3) -> Option<usize> {
        if !n[0].is_finite() {
            return None;
        }
        (0..DIRECTIONS).max_by(|&x, &y| self.dot(x, n).total_cmp(&self.dot(y, n)).then(y.cmp(&x)))
    }

    /// The points of `pts` whose normals lie within [`FACET_COS`] of direction `d`.
    fn facing(&self, pts: &[u32], normals: &[Vec3], d: usize) -> Vec<u32> {
        pts.iter()
            .copied()
            .filter(|&j| {
                let n = normals[j as usize];
                n[0].is_finite() && self.dot(d, n) >= FACET_COS
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small pseudo-random offset in [−1, 1] (deterministic).
    fn jitter(i: usize, k: u64) -> f64 {
        let mut x =
            (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ k.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x ^= x >> 31;
        x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
        x ^= x >> 29;
        (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Symmetric neighbours within `r` (brute force), as CSR.
    fn graph(xyz: &[Vec3], r: f32) -> (Vec<usize>, Vec<u32>) {
        let mut offsets = vec![0];
        let mut cols = Vec::new();
        for i in 0..xyz.len() {
            for j in 0..xyz.len() {
                if i != j && crate::math::dist2(xyz[i], xyz[j]) <= r * r {
                    cols.push(j as u32);
                }
            }
            offsets.push(cols.len());
        }
        (offsets, cols)
    }

    /// What [`refit_scene`] did to a two-part scene (truth 0 and 1).
    struct Outcome {
        /// Points whose label differs from the truth, before and after.
        before: usize,
        after: usize,
        /// Points moved.
        moved: usize,
        /// Part 1's points `off` says lie well off part 0's surface, still labelled 0.
        stuck: usize,
        /// Part 0's points labelled 1 after the refit.
        taken: usize,
    }

    /// Runs the refit with the defaults on points of spacing `h` and noise `sigma` (the graph
    /// within 2.5 h), starting from `label`.
    fn refit_scene(
        (xyz, normals, truth): (&[Vec3], &[Vec3], &[u64]),
        mut label: Vec<u64>,
        (h, sigma): (f64, f64),
        off: impl Fn(Vec3) -> bool,
    ) -> Outcome {
        let (o, c) = graph(xyz, 2.5 * h as f32);
        let scale = Scale {
            noise: sigma,
            area_per_point: h * h,
        };
        let wrong = |label: &[u64]| label.iter().zip(truth).filter(|(l, t)| l != t).count();
        let before = wrong(&label);
        let moved = refit_boundaries(&mut label, (&o, &c), xyz, normals, scale, Refit::default());
        let stuck = xyz
            .iter()
            .zip(truth)
            .zip(&label)
            .filter(|((&p, &t), &l)| t == 1 && l == 0 && off(p))
            .count();
        let taken = truth
            .iter()
            .zip(&label)
            .filter(|(&t, &l)| t == 0 && l == 1)
            .count();
        Outcome {
            before,
            after: wrong(&label),
            moved,
            stuck,
            taken,
        }
    }

    #[test]
    fn a_quadric_fits_a_sphere_cap_and_tells_points_off_it() {
        // A cap of a sphere of radius 1 (16° around its pole), noise-free.
        let mut xyz = Vec::new();
        for a in 0..20 {
            for b in 0..20 {
                let (u, v) = (-0.2 + 0.4 * a as f64 / 19.0, -0.2 + 0.4 * b as f64 / 19.0);
                let z = (1.0 - u * u - v * v).sqrt();
                xyz.push([(u + 2.0) as f32, (v + 2.0) as f32, z as f32]);
            }
        }
        let pts: Vec<u32> = (0..xyz.len() as u32).collect();
        let normals: Vec<Vec3> = xyz.iter().map(|p| [p[0] - 2.0, p[1] - 2.0, p[2]]).collect();
        let q = fit(&xyz, &normals, &pts, 0.2, 1e-4, &mut Vec::new()).expect("a fit");
        let worst = pts
            .iter()
            .map(|&i| q.distance(xyz[i as usize]))
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "on the cap: {worst}");
        // A plane fit would miss the cap's centre by about half its sagitta (0.04); the quadric
        // tells a point 0.01 above the sphere.
        let off = q.signed([2.0, 2.0, 1.01]);
        assert!((off - 0.01).abs() < 2e-3, "off the cap: {off}");
        // Inside is below: the signed distance follows the normals.
        assert!(q.signed([2.0, 2.0, 0.99]) < -0.008);
    }

    #[test]
    fn a_thin_leg_takes_its_top_back_from_the_plane_it_hangs_from() {
        // A plane z = 0 facing down (label 0) with a leg of radius 0.07 hanging from it (label
        // 1, 0.6 long), spacing 0.015, noise σ 0.001; the leg's top 0.12 carries the plane's
        // label. A block (about 0.19 across) holds the leg all the way round, which no height
        // field fits: only its facet facing a point's way does.
        let h = 0.015;
        let sigma = 0.001;
        let r = 0.07;
        let mut xyz = Vec::new();
        let mut normals = Vec::new();
        let mut truth = Vec::new();
        for a in -35..=35 {
            for b in -35..=35 {
                let (x, y) = (a as f64 * h, b as f64 * h);
                if x.hypot(y) > r {
                    let i = xyz.len();
                    xyz.push([x as f32, y as f32, (sigma * jitter(i, 1) * 1.7) as f32]);
                    normals.push([0.0, 0.0, -1.0]);
                    truth.push(0u64);
                }
            }
        }
        let around = (std::f64::consts::TAU * r / h).round() as usize;
        for k in 1..=(0.6 / h) as usize {
            for t in 0..around {
                let i = xyz.len();
                let phi = (t as f64 + 0.5 * (k % 2) as f64) / around as f64 * std::f64::consts::TAU;
                let rr = r + sigma * jitter(i, 1) * 1.7;
                let z = -(k as f64) * h;
                xyz.push([(rr * phi.cos()) as f32, (rr * phi.sin()) as f32, z as f32]);
                normals.push([phi.cos() as f32, phi.sin() as f32, 0.0]);
                truth.push(1);
            }
        }
        let label: Vec<u64> = xyz
            .iter()
            .zip(&truth)
            .map(|(p, &t)| u64::from(t == 1 && f64::from(p[2]) < -0.12))
            .collect();
        // The leg's points more than a few σ below the plane are back on the leg.
        let Outcome {
            before,
            stuck,
            taken,
            ..
        } = refit_scene((&xyz, &normals, &truth), label, (h, sigma), |p| {
            f64::from(p[2]) < -6.0 * sigma
        });
        assert!(before > 200, "before {before}");
        assert!(
            stuck * 10 < before,
            "leg points left with the plane: {stuck} of {before}"
        );
        assert!(taken <= 5, "plane points moved to the leg: {taken}");
    }

    #[test]
    fn a_foot_labelled_as_its_neighbour_goes_back_and_nothing_else_moves() {
        // A plane z = 0 (label 0) for x < 1.2 and a slope rising at 30° from x = 1 (label 1),
        // spacing 0.02, noise σ 0.002; the slope's first 0.1 of height carries label 0, as the
        // hierarchy leaves a part's foot under noise.
        let h = 0.02;
        let sigma = 0.002;
        let slope = 30f64.to_radians().tan();
        let mut xyz = Vec::new();
        let mut normals = Vec::new();
        let mut truth = Vec::new();
        let up = [-(30f32.to_radians().sin()), 0.0, 30f32.to_radians().cos()];
        for a in 0..100 {
            for b in 0..40 {
                let (x, y) = (a as f64 * h, b as f64 * h);
                let i = xyz.len();
                let n = sigma * jitter(i, 1) * 1.7;
                if x < 1.0 || x < 1.2 && jitter(i, 2) < 0.0 {
                    xyz.push([x as f32, y as f32, n as f32]);
                    normals.push([0.0, 0.0, 1.0]);
                    truth.push(0u64);
                }
                if x >= 1.0 {
                    let z = (x - 1.0) * slope;
                    xyz.push([x as f32, (y + h / 2.0) as f32, (z + n) as f32]);
                    normals.push(up);
                    truth.push(1);
                }
            }
        }
        let label: Vec<u64> = xyz
            .iter()
            .zip(&truth)
            .map(|(p, &t)| u64::from(t == 1 && f64::from(p[2]) > 0.1))
            .collect();
        // The slope's points more than a few σ above the plane are back on it, but for a few at
        // the strip's sides, where the blocks are half empty.
        let Outcome {
            before,
            after,
            moved,
            stuck,
            taken,
        } = refit_scene((&xyz, &normals, &truth), label, (h, sigma), |p| {
            f64::from(p[2]) > 6.0 * sigma
        });
        assert!(before > 300 && moved > 0, "before {before}, moved {moved}");
        assert!(
            stuck * 40 < before,
            "slope points left with the plane: {stuck}"
        );
        // The plane gave nothing away.
        assert!(taken <= 5, "plane points moved to the slope: {taken}");
        assert!(after * 4 < before, "wrong {before} → {after}");
    }
}
