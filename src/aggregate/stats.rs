//! Multiscale statistics and the coupling rescale (ALGORITHM.md §3.1, §3.2).
//!
//! Each statistic that enters the rescale is a factor in (1, 2] chosen by configuration, so the
//! quality work can compare them one by one (issue: "build every statistic that enters the
//! coupling rescale as a small, separately testable factor"). φ_kl is the product of the active
//! factors, divided by 2 per factor in the normalised form (the spec's ÷4 for fG·fQ), so that
//! aggregates with identical statistics keep their coupling.

use super::level::{Level, Planar, SparseRows};
use rayon::prelude::*;

/// A statistic that rescales coarse couplings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Factor {
    /// fG = 1 + exp(−ρ |G_k − G_l|): mean curvature of the aggregates (paper's ρ).
    CurvatureMean {
        /// ρ.
        rho: f64,
        /// First level it applies at (below, it counts as neutral).
        from_level: usize,
        /// Last level it applies at (above, neutral); `usize::MAX` for all.
        until_level: usize,
    },
    /// fQ = 1 + exp(−ς |Q_k − Q_l|): total curvature variance inside the aggregates (paper's ς).
    CurvatureVariance {
        /// ς.
        varsigma: f64,
        /// First level it applies at.
        from_level: usize,
        /// Last level it applies at; `usize::MAX` for all.
        until_level: usize,
    },
    /// fK = 1 + exp(−ρ_K |kn_k − kn_l| / μ_s): the aggregates' normal-spread curvature, measured
    /// at their own scale from the planar moments (§3.5; μ_s its area-weighted mean on the level).
    ShapeCurvature {
        /// ρ_K.
        rho_k: f64,
        /// First level it applies at.
        from_level: usize,
    },
    /// fr = 1 + exp(−ν_r |r_k − r_l|): the aggregates' surface variation (§3.5).
    SurfaceVariation {
        /// ν_r.
        nu_r: f64,
        /// First level it applies at.
        from_level: usize,
    },
    /// fN = 1 + exp(−ν θ_kl), θ_kl the angle between the aggregates' mean normals (§3.4,
    /// `--planar`; needs the planar moments).
    NormalAngle {
        /// ν.
        nu: f64,
        /// First level it applies at.
        from_level: usize,
    },
    /// fR = 1 + exp(−ν_R e_kl), e_kl how much less planar the union of the two aggregates is than
    /// they are (§3.4, `--planar`): keeps fN neutral on smooth curved surfaces.
    PlaneFit {
        /// ν_R.
        nu_r: f64,
        /// First level it applies at.
        from_level: usize,
    },
    /// fC = 1 + exp(−ν_C max(0, −c_kl)), c_kl = (m_k − m_l)·(x_k − x_l)/|x_k − x_l|, m the
    /// aggregates' mean oriented normals made unit and x their centroids: c < 0 where two
    /// aggregates meet at a concave joint (each lies on the outer side of the other), c ≥ 0 at
    /// a convex or flat one, which keeps its coupling (the convexity test of PCL's LCCP, Stein
    /// et al. 2014, on aggregates). It measures convexity at the aggregates' own scale, where the
    /// point-level sign of δ·n is noise (§13), so a box stays whole across its convex edges and
    /// comes off the slab at its concave base. Needs oriented normals: the pipeline drops it
    /// otherwise ([`Rescale::without_concavity`]).
    Concavity {
        /// ν_C.
        nu_c: f64,
        /// First level it applies at.
        from_level: usize,
    },
}

/// `v` scaled to unit length (zero stays zero).
#[inline]
fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n > 0.0 {
        v.map(|x| x / n)
    } else {
        [0.0; 3]
    }
}

/// 1 + exp(−c |a − b|): 2 for equal statistics, towards 1 as they differ (the paper's form).
#[inline]
fn alike(c: f64, a: f64, b: f64) -> f64 {
    1.0 + (-c * (a - b).abs()).exp()
}

impl Factor {
    /// Whether the factor can differ from 2 on `level` (level index `s`): false where
    /// [`Factor::value`] is 2 for every coupling (outside its levels, or without the statistics
    /// it reads).
    pub fn applies(&self, level: &Level, s: usize) -> bool {
        match *self {
            Factor::CurvatureMean {
                from_level,
                until_level,
                ..
            }
            | Factor::CurvatureVariance {
                from_level,
                until_level,
                ..
            } => s >= from_level && s <= until_level,
            Factor::ShapeCurvature { from_level, .. } => {
                matches!(&level.planar, Some(pl) if s >= from_level && pl.kn_mean > 0.0)
            }
            Factor::SurfaceVariation { from_level, .. }
            | Factor::NormalAngle { from_level, .. }
            | Factor::PlaneFit { from_level, .. }
            | Factor::Concavity { from_level, .. } => level.planar.is_some() && s >= from_level,
        }
    }

    /// The factor for coupling (k, l) at level `s`, in (1, 2]; 2 (neutral) before its level.
    #[inline]
    pub fn value(&self, level: &Level, s: usize, k: usize, l: usize) -> f64 {
        match *self {
            Factor::CurvatureMean {
                rho,
                from_level,
                until_level,
            } => {
                if s < from_level || s > until_level {
                    2.0
                } else {
                    alike(rho, level.mean(k), level.mean(l))
                }
            }
            Factor::CurvatureVariance {
                varsigma,
                from_level,
                until_level,
            } => {
                if s < from_level || s > until_level {
                    2.0
                } else {
                    alike(varsigma, level.variance(k), level.variance(l))
                }
            }
            Factor::ShapeCurvature { rho_k, from_level } => match &level.planar {
                Some(pl) if s >= from_level && pl.kn_mean > 0.0 => {
                    alike(rho_k / pl.kn_mean, pl.kn[k], pl.kn[l])
                }
                _ => 2.0,
            },
            Factor::SurfaceVariation { nu_r, from_level } => match &level.planar {
                Some(pl) if s >= from_level => alike(nu_r, pl.variation[k], pl.variation[l]),
                _ => 2.0,
            },
            Factor::NormalAngle { nu, from_level } => match &level.planar {
                Some(pl) if s >= from_level => {
                    let (a, b) = (pl.normal[k], pl.normal[l]);
                    let c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).abs().min(1.0);
                    1.0 + (-nu * c.acos()).exp()
                }
                _ => 2.0,
            },
            Factor::PlaneFit { nu_r, from_level } => match &level.planar {
                Some(pl) if s >= from_level => {
                    let (ak, al) = (level.area_at(k), level.area_at(l));
                    if ak + al <= 0.0 {
                        return 2.0;
                    }
                    let w = ak / (ak + al);
                    let mu: [f64; 3] =
                        std::array::from_fn(|a| w * pl.x1[k][a] + (1.0 - w) * pl.x1[l][a]);
                    let x2: [f64; 6] =
                        std::array::from_fn(|a| w * pl.x2[k][a] + (1.0 - w) * pl.x2[l][a]);
                    let union =
                        super::level::surface_variation(&super::level::covariance(&mu, &x2));
                    let e = (union - (w * pl.variation[k] + (1.0 - w) * pl.variation[l])).max(0.0);
                    1.0 + (-nu_r * e).exp()
                }
                _ => 2.0,
            },
            Factor::Concavity { nu_c, from_level } => match &level.planar {
                Some(pl) if s >= from_level => {
                    let (mk, ml) = (unit(pl.n1[k]), unit(pl.n1[l]));
                    let d = unit(std::array::from_fn(|a| pl.x1[k][a] - pl.x1[l][a]));
                    let c: f64 = (0..3).map(|a| (mk[a] - ml[a]) * d[a]).sum();
                    1.0 + (-nu_c * (-c).max(0.0)).exp()
                }
                _ => 2.0,
            },
        }
    }
}

/// One node's moments: T (6), X1 (3), X2 (6), N1 (3).
type Moments = [f64; 18];

/// Per node: the [`Moments`] weighted and summed, then Σw (the area), w = p_ik a_i.
type Sums = [f64; 19];

/// Where [`Sums`] keeps the area.
const AREA: usize = 18;

/// Level 0's moments of point `i`: T = n nᵀ, X1 = x, X2 = x xᵀ and N1 = n (T and N1 0 where
/// the normal is undefined).
fn point_moments(fine: &Level, i: usize) -> Moments {
    use crate::geometry::eigen::outer;
    let n = fine.fine_normals[i].map(|v| v as f64);
    let (t, n) = if n[0].is_finite() {
        (outer(n), n)
    } else {
        ([0.0; 6], [0.0; 3])
    };
    let x = fine.centroid[i].map(|v| v as f64);
    let x2 = outer(x);
    std::array::from_fn(|a| match a {
        0..=5 => t[a],
        6..=8 => x[a - 6],
        9..=14 => x2[a - 9],
        _ => n[a - 15],
    })
}

fn accumulate(sum: &mut Sums, w: f64, m: &Moments) {
    for (s, v) in sum.iter_mut().zip(m) {
        *s += w * v;
    }
    sum[AREA] += w;
}

/// How the aggregates' normal-spread curvature kn = √(D / (l1 + l2)) of §3.5 is cleaned of the
/// normals' noise (`--kn-floor`).
///
/// Noisy normals give any flat patch a normal spread D of about their noise, whatever its size,
/// while l1 + l2 grows with it: a plane's pieces get kn ∝ 1/√size, and fK separates them by size.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KnNoise {
    /// kn as §3.5 defines it (the default).
    #[default]
    None,
    /// Subtract this quantile of D at the first level carrying the moments from every D
    /// (`--kn-floor Q`). On a scene curved everywhere it also removes real curvature.
    Quantile(f64),
    /// kn from how D grows over the aggregate's children (`--kn-floor children`):
    /// kn² = (D − D̄) / (S − S̄), with S = l1 + l2 and D̄, S̄ the children's, π-weighted. On a
    /// curved patch D ≈ S/R² at every size, so this is still 1/R²; the noise's share of D does
    /// not grow with the size and cancels. The denominator is kept at least
    /// [`CHILDREN_MIN_GROWTH`] · S. The moments then start one level lower (their first level
    /// keeps the plain kn: its children are points).
    Children,
}

/// With [`KnNoise::Children`], the smallest spread growth S − S̄ used, as a fraction of S (an
/// aggregate barely larger than its largest child would otherwise divide noise by almost 0).
/// Swept: 0.1 scored mean ARI 0.679 on the issue-4 grid, 0.5 0.667.
pub const CHILDREN_MIN_GROWTH: f64 = 0.1;

/// The §3.4 moments of the level whose interpolation chain from level 0 is `chain` (P⁰, P¹, …,
/// the last one this level's), from level 0's normals and positions: the raw sums Σ p a·m are
/// pushed up one matrix at a time (level 1's sums from the points through P⁰, level 2's from
/// level 1's through P¹, …), which gives the π-averages of the composed interpolation
/// (Σ_j p_ij a_i/a_j · p_jk a_j/a_k = (P⁰P¹)_ik a_i/a_k). Only the sums of the level being made
/// and the one below it exist at a time (at 1M points level 1's, 54 MB, for the first push), so
/// the large levels below the first factor that reads the moments need not carry them.
///
/// Composing the chain instead, each point's moments added through P⁰ᵢ and the rows of
/// Q = P¹⋯P^{s−1} it reaches, took 0.16–0.19 s of level 3's 0.30 s at 1M points: P⁰, P¹ and P²
/// have 4.2, 4.2 and 2.9 entries a row there, so up to ~50 terms a point against 4.2 now.
///
/// Each push is parallel over fixed ranges of the level's nodes, every node's sum taken over its
/// children in ascending order: the same bits for any thread count. Complexity
/// O(Σ_s nnz(P^s)).
///
/// `kn_noise`: how kn is cleaned of noise ([`KnNoise`]); at this first level only the quantile
/// floor applies.
pub fn planar_from_fine(
    fine: &Level,
    chain: &[&SparseRows],
    coarse: usize,
    kn_noise: KnNoise,
) -> Planar {
    let (first, rest) = chain
        .split_first()
        .unwrap_or_else(|| unreachable!("a coarse level has an interpolation"));
    let width = |s: usize| rest.get(s).map_or(coarse, |p| p.rows());
    let mut sums = push_sums(first, width(0), |i| {
        let m = point_moments(fine, i);
        let a = fine.area_at(i);
        std::array::from_fn(|x| if x == AREA { a } else { a * m[x] })
    });
    for (s, p) in rest.iter().enumerate() {
        sums = push_sums(p, width(s + 1), |j| sums[j]);
    }
    let floor = match kn_noise {
        KnNoise::Quantile(q) => Floor::Quantile(Some(q)),
        KnNoise::None | KnNoise::Children => Floor::Quantile(None),
    };
    finish_planar(sums, floor, None)
}

/// Σ_i p_ik · term(i) for each of the `coarse` columns k of `p`, over the rows i in ascending
/// order. Parallel over four fixed ranges of k; each range scans every row and takes the terms
/// whose columns fall in it (P's rows are short and sorted, and a row's columns are near each
/// other, so a term is rarely made for two ranges; with 16 ranges the scans took most of the
/// time).
fn push_sums(p: &SparseRows, coarse: usize, term: impl Fn(usize) -> Sums + Sync) -> Vec<Sums> {
    const PARTS: usize = 4;
    let mut acc = vec![[0.0f64; 19]; coarse];
    let per = coarse.div_ceil(PARTS).max(1);
    acc.par_chunks_mut(per).enumerate().for_each(|(part, acc)| {
        let (lo, hi) = (part * per, part * per + acc.len());
        for i in 0..p.rows() {
            let (cs, ps) = p.row(i);
            // The row's columns are ascending.
            let (Some(&a), Some(&b)) = (cs.first(), cs.last()) else {
                continue;
            };
            if (b as usize) < lo || a as usize >= hi {
                continue;
            }
            let t = term(i);
            for (&k, &p_ik) in cs.iter().zip(ps) {
                if let Some(sum) = (k as usize).checked_sub(lo).and_then(|k| acc.get_mut(k)) {
                    for (s, v) in sum.iter_mut().zip(&t) {
                        *s += p_ik * v;
                    }
                }
            }
        }
    });
    acc
}

/// The §3.4 moments of the coarse level from `fine`'s own (through P, in fine-node order);
/// `None` when `fine` carries none. `children`: kn from the growth of the normal spread over the
/// children ([`KnNoise::Children`]).
pub fn coarse_planar(
    fine: &Level,
    p: &SparseRows,
    coarse: usize,
    children: bool,
) -> Option<Planar> {
    let pl = fine.planar.as_ref()?;
    let mut acc = vec![[0.0f64; 19]; coarse];
    // Per coarse node: Σ w·D, Σ w·S and Σ w of its children.
    let mut kids = vec![[0.0f64; 3]; if children { coarse } else { 0 }];
    for i in 0..fine.len() {
        let m: Moments = std::array::from_fn(|a| match a {
            0..=5 => pl.t[i][a],
            6..=8 => pl.x1[i][a - 6],
            9..=14 => pl.x2[i][a - 9],
            _ => pl.n1[i][a - 15],
        });
        let a = fine.area_at(i);
        let (cs, ps) = p.row(i);
        for (&k, &p_ik) in cs.iter().zip(ps) {
            accumulate(&mut acc[k as usize], p_ik * a, &m);
            if let Some(kid) = kids.get_mut(k as usize) {
                let w = p_ik * a;
                kid[0] += w * pl.d[i];
                kid[1] += w * pl.spread[i];
                kid[2] += w;
            }
        }
    }
    let kids = children.then_some(kids);
    Some(finish_planar(acc, Floor::Value(pl.d_floor), kids))
}

/// The normal-spread floor of kn: measured on this level, or carried from the level below.
enum Floor {
    /// This quantile of the level's D (`None`: no floor).
    Quantile(Option<f64>),
    /// The floor measured below.
    Value(f64),
}

/// Normalises the sums and derives what the factors read: n̄ (principal eigenvector of T), the
/// surface variation r(C) and kn = √(max(D − D₀, 0) / (l1 + l2)) with D = 1 − λmax(T)/tr T (§3.5)
/// and D₀ the floor, or with `kids` (per node Σ w·D, Σ w·S, Σ w of its children, S = l1 + l2)
/// kn = √(max(D − D̄, 0) / max(S − S̄, [`CHILDREN_MIN_GROWTH`] · S)) ([`KnNoise::Children`]).
///
/// Without a floor, a flat patch of noisy normals has D ≈ the normals' noise whatever its size,
/// so its kn ∝ 1/√size: two pieces of one plane differ in kn by their sizes, and a strong fK
/// (`--rho-k 2`) cuts a box's faces and a slab apart. The floor (`--kn-floor Q`: the Q-quantile
/// of D at the first level carrying these moments, level 3 by default) takes that noise out. It
/// also takes out the curvature a level-3 aggregate sees, so on a noise-free sphere kn falls
/// below 1/R; that is why it is an option.
fn finish_planar(sums: Vec<Sums>, floor: Floor, kids: Option<Vec<[f64; 3]>>) -> Planar {
    // Per node: T, X1, X2, n̄, r, D, l1 + l2, area, N1.
    type Node = (
        [f64; 6],
        [f64; 3],
        [f64; 6],
        [f64; 3],
        f64,
        f64,
        f64,
        f64,
        [f64; 3],
    );
    let per: Vec<Node> = sums
        .into_par_iter()
        .with_min_len(1 << 10)
        .map(|s| {
            let area = s[AREA];
            let inv = if area > 0.0 { 1.0 / area } else { 0.0 };
            let t: [f64; 6] = std::array::from_fn(|a| s[a] * inv);
            let x1: [f64; 3] = std::array::from_fn(|a| s[6 + a] * inv);
            let x2: [f64; 6] = std::array::from_fn(|a| s[9 + a] * inv);
            let n1: [f64; 3] = std::array::from_fn(|a| s[15 + a] * inv);
            let ev = crate::geometry::eigen::eigenvalues(&t);
            let normal = crate::geometry::eigen::eigenvector(&t, ev[2]).unwrap_or([0.0; 3]);
            let c = super::level::covariance(&x1, &x2);
            let r = super::level::surface_variation(&c);
            let trace_t = t[0] + t[3] + t[5];
            let d = if trace_t > 0.0 {
                (1.0 - ev[2] / trace_t).max(0.0)
            } else {
                0.0
            };
            let l = crate::geometry::eigen::eigenvalues(&c);
            let spread = l[1].max(0.0) + l[2].max(0.0);
            (t, x1, x2, normal, r, d, spread, area, n1)
        })
        .collect();
    let d_floor = match floor {
        Floor::Value(v) => v,
        Floor::Quantile(None) => 0.0,
        Floor::Quantile(Some(q)) => {
            let mut ds: Vec<f64> = per.iter().map(|n| n.5).collect();
            ds.sort_unstable_by(f64::total_cmp);
            ds.get(((ds.len().max(1) - 1) as f64 * q) as usize)
                .copied()
                .unwrap_or(0.0)
        }
    };
    let mut out = Planar {
        d_floor,
        ..Default::default()
    };
    let (mut kn_sum, mut area_sum) = (0.0, 0.0);
    for (k, (t, x1, x2, normal, r, d, spread, area, n1)) in per.into_iter().enumerate() {
        out.n1.push(n1);
        let kn = match kids.as_ref().map(|kids| kids[k]) {
            Some([dw, sw, w]) if w > 0.0 => {
                let growth = (spread - sw / w).max(CHILDREN_MIN_GROWTH * spread);
                if growth > 0.0 {
                    ((d - dw / w).max(0.0) / growth).sqrt()
                } else {
                    0.0
                }
            }
            _ if spread > 0.0 => ((d - d_floor).max(0.0) / spread).sqrt(),
            _ => 0.0,
        };
        out.d.push(d);
        out.spread.push(spread);
        out.t.push(t);
        out.x1.push(x1);
        out.x2.push(x2);
        out.normal.push(normal);
        out.variation.push(r);
        out.kn.push(kn);
        kn_sum += area * kn;
        area_sum += area;
    }
    out.kn_mean = if area_sum > 0.0 {
        kn_sum / area_sum
    } else {
        0.0
    };
    out
}

/// Where and how strongly the aggregate statistics of §3.5 act (`--multiscale aggregate`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ShapeFactors {
    /// Last level of fG (point-curvature mean); `usize::MAX` for every level.
    pub curvature_until: usize,
    /// Last level of fQ (point-curvature variance); `usize::MAX` for every level.
    pub variance_until: usize,
    /// First level of fK and fr.
    pub from_level: usize,
    /// ρ_K of fK.
    pub rho_k: f64,
    /// ν_r of fr.
    pub nu_r: f64,
    /// ν_C of fC, from `from_level` too, where the normals are oriented (0: off).
    pub nu_c: f64,
}

impl Default for ShapeFactors {
    /// fG on levels 1–2, fQ from level 2 on, fK (ρ_K = 1) and fr (ν_r = 10) from level 3 (§13's
    /// "Knr3" keeps fQ on level 2 only; keeping it on lets the snowman's big sphere become one
    /// aggregate, see ARCHITECTURE.md and the README's sweep), and with oriented normals fC
    /// (ν_C = [`CONCAVITY`]) from level 3.
    fn default() -> Self {
        ShapeFactors {
            curvature_until: 2,
            variance_until: usize::MAX,
            from_level: 3,
            rho_k: 1.0,
            nu_r: 10.0,
            nu_c: CONCAVITY,
        }
    }
}

/// The default ν_C of [`Factor::Concavity`] (`--concavity`).
///
/// Measured on the issue-4 grid (24 cells, 25k–1M points, noise 0.05–0.3%, falloff 1 and 10;
/// mean ARI / mean worst / parts found) with `--orient propagate`: without fC 0.695 / 0.564 /
/// 82, with ν_C 5 from level 3 0.855 / 0.727 / 113, ν_C 8 0.849 / 0.728 / 114; with the
/// anchored orientation of today ([`crate::geometry::orient`]) ν_C 5 gives 0.853 / 0.737 / 111
/// (README).
pub const CONCAVITY: f64 = 5.0;

/// How couplings are rescaled at each coarse level.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rescale {
    /// φ ≡ 1: plain Galerkin couplings (for tests of exactness).
    None,
    /// The paper's literal φ = Π factors ∈ (1, 2^n].
    Paper(Vec<Factor>),
    /// φ = Π factors / 2^n ∈ (2^-n, 1] (default; §3.2 says why).
    Normalized(Vec<Factor>),
}

impl Rescale {
    /// The default: [`Rescale::aggregate_shape_factors`] with [`ShapeFactors::default`],
    /// normalised.
    ///
    /// Deviation from ALGORITHM.md §9, which makes the paper's fG·fQ at every level the default
    /// ([`Rescale::curvature_factors`]): point-curvature statistics converge as noise grows, and
    /// on the issue-4 sweep (24 cells of sizes 25k–1M, noise 0.05–0.3%, falloff 1 and 10) they
    /// average ARI 0.16 where these average 0.57 (0.63 with connected rest pieces in `label`);
    /// the §10 tests hold with both (README, ARCHITECTURE.md).
    pub fn default_factors(rho: f64, varsigma: f64) -> Rescale {
        Rescale::Normalized(Rescale::aggregate_shape_factors(
            rho,
            varsigma,
            &ShapeFactors::default(),
        ))
    }

    /// The paper's statistics (§3.2, the spec's §9 default): fG from level 1 and fQ from level
    /// 2, at every level (`--multiscale curvature`).
    pub fn curvature_factors(rho: f64, varsigma: f64) -> Vec<Factor> {
        vec![
            Factor::CurvatureMean {
                rho,
                from_level: 1,
                until_level: usize::MAX,
            },
            Factor::CurvatureVariance {
                varsigma,
                from_level: 2,
                until_level: usize::MAX,
            },
        ]
    }

    /// §3.4's fN (ν = 5) and fR (ν_R = 30), both from level 2, to add to either statistics
    /// (`--planar`).
    pub fn planar_factors() -> Vec<Factor> {
        vec![
            Factor::NormalAngle {
                nu: 5.0,
                from_level: 2,
            },
            Factor::PlaneFit {
                nu_r: 30.0,
                from_level: 2,
            },
        ]
    }

    /// §3.5's aggregate statistics: fG until `shape.curvature_until`, fQ (from level 2) until
    /// `shape.variance_until`, then fK·fr from `shape.from_level`, and fC from there when
    /// `shape.nu_c` > 0; φ = fG·fQ·fK·fr·fC / 32, each neutral (2) outside its levels.
    pub fn aggregate_shape_factors(rho: f64, varsigma: f64, shape: &ShapeFactors) -> Vec<Factor> {
        let mut factors = vec![
            Factor::CurvatureMean {
                rho,
                from_level: 1,
                until_level: shape.curvature_until,
            },
            Factor::CurvatureVariance {
                varsigma,
                from_level: 2,
                until_level: shape.variance_until,
            },
            Factor::ShapeCurvature {
                rho_k: shape.rho_k,
                from_level: shape.from_level,
            },
            Factor::SurfaceVariation {
                nu_r: shape.nu_r,
                from_level: shape.from_level,
            },
        ];
        if shape.nu_c > 0.0 {
            factors.push(Factor::Concavity {
                nu_c: shape.nu_c,
                from_level: shape.from_level,
            });
        }
        factors
    }

    /// The same rescale without [`Factor::Concavity`], for normals without an orientation: their
    /// mean is meaningless. Dropping a factor divides by one 2 less, so the other factors' φ
    /// keeps its bits (fC's neutral value is 2, and 2 / 2 is exact).
    pub fn without_concavity(&self) -> Rescale {
        let keep = |f: &Vec<Factor>| -> Vec<Factor> {
            f.iter()
                .filter(|f| !matches!(f, Factor::Concavity { .. }))
                .copied()
                .collect()
        };
        match self {
            Rescale::None => Rescale::None,
            Rescale::Paper(f) => Rescale::Paper(keep(f)),
            Rescale::Normalized(f) => Rescale::Normalized(keep(f)),
        }
    }

    /// Whether [`Factor::Concavity`] is among the factors.
    pub fn has_concavity(&self) -> bool {
        match self {
            Rescale::None => false,
            Rescale::Paper(f) | Rescale::Normalized(f) => {
                f.iter().any(|f| matches!(f, Factor::Concavity { .. }))
            }
        }
    }

    /// The first level at which a factor reads the §3.4 moments (the pyramid carries them from
    /// there on), if any does.
    pub fn planar_from(&self) -> Option<usize> {
        match self {
            Rescale::None => None,
            Rescale::Paper(f) | Rescale::Normalized(f) => f
                .iter()
                .filter_map(|f| match *f {
                    Factor::NormalAngle { from_level, .. }
                    | Factor::PlaneFit { from_level, .. }
                    | Factor::ShapeCurvature { from_level, .. }
                    | Factor::Concavity { from_level, .. }
                    | Factor::SurfaceVariation { from_level, .. } => Some(from_level.max(1)),
                    _ => None,
                })
                .min(),
        }
    }

    /// Whether a factor reads the §3.4 planar moments (the pyramid must carry them).
    pub fn needs_planar(&self) -> bool {
        self.planar_from().is_some()
    }

    /// φ(k, l), the factor that multiplies coupling (k, l) of `level` (at level index `s`);
    /// `None` when nothing is rescaled. It reads only the level's node statistics (area,
    /// moments, planar moments), so Galerkin applies it to each coupling as it is made. φ is
    /// symmetric in (k, l) by construction and is evaluated from the smaller end, so both
    /// triangles get the same bits.
    pub fn factor<'a>(
        &'a self,
        level: &'a Level,
        s: usize,
    ) -> Option<impl Fn(usize, usize) -> f64 + Sync + 'a> {
        let (factors, normalise) = match self {
            Rescale::None => return None,
            Rescale::Paper(f) => (f, false),
            Rescale::Normalized(f) => (f, true),
        };
        let norm = if normalise {
            0.5f64.powi(factors.len() as i32)
        } else {
            1.0
        };
        // The factors neutral on this level are 2 for every coupling: they leave the product
        // and their 2s join the normalisation. Doubling is exact (the partial products are in
        // [1, 32]), so φ keeps its bits; at level 1 four of the five default factors are
        // neutral, and evaluating them took about a fifth of φ's samples.
        let active: Vec<Factor> = factors
            .iter()
            .filter(|f| f.applies(level, s))
            .copied()
            .collect();
        let scale = norm * 2f64.powi((factors.len() - active.len()) as i32);
        Some(move |k: usize, l: usize| {
            let (a, b) = (k.min(l), k.max(l));
            active
                .iter()
                .map(|f| f.value(level, s, a, b))
                .product::<f64>()
                * scale
        })
    }
}

/// Area and moments of the coarse level: a = Pᵀa, and the π-weighted averages
/// π_ik = p_ik a_i / a_k of m1, m2 and the centroid (§3.1).
pub fn coarse_moments(
    fine: &Level,
    pt: &SparseRows,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<[f32; 3]>) {
    let per: Vec<(f64, f64, f64, [f32; 3])> = (0..pt.rows())
        .into_par_iter()
        .with_min_len(1 << 10)
        .map(|k| {
            let (children, p) = pt.row(k);
            let mut area = 0.0;
            let (mut m1, mut m2, mut c) = (0.0, 0.0, [0.0f64; 3]);
            for (&i, &p_ik) in children.iter().zip(p) {
                let i = i as usize;
                let w = p_ik * fine.area_at(i);
                area += w;
                m1 += w * fine.m1[i];
                m2 += w * fine.m2_at(i);
                for (ca, fa) in c.iter_mut().zip(fine.centroid[i]) {
                    *ca += w * fa as f64;
                }
            }
            let inv = if area > 0.0 { 1.0 / area } else { 0.0 };
            (
                area,
                m1 * inv,
                m2 * inv,
                [
                    (c[0] * inv) as f32,
                    (c[1] * inv) as f32,
                    (c[2] * inv) as f32,
                ],
            )
        })
        .collect();
    let mut a = Vec::with_capacity(per.len());
    let mut m1 = Vec::with_capacity(per.len());
    let mut m2 = Vec::with_capacity(per.len());
    let mut c = Vec::with_capacity(per.len());
    for (x, y, z, w) in per {
        a.push(x);
        m1.push(y);
        m2.push(z);
        c.push(w);
    }
    (a, m1, m2, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two aggregates of unit area whose moments are those of unit squares (side 1) centred at
    /// `a` and `b` with normals `na`, `nb`.
    fn patches(a: [f64; 3], na: [f64; 3], b: [f64; 3], nb: [f64; 3]) -> Level {
        let square = |c: [f64; 3], n: [f64; 3]| {
            // In-plane variance 1/12 along the two axes orthogonal to n (axis-aligned n).
            let axis = (0..3)
                .max_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs()))
                .unwrap();
            let var: [f64; 3] = std::array::from_fn(|i| if i == axis { 0.0 } else { 1.0 / 12.0 });
            let x2 = [
                var[0] + c[0] * c[0],
                c[0] * c[1],
                c[0] * c[2],
                var[1] + c[1] * c[1],
                c[1] * c[2],
                var[2] + c[2] * c[2],
            ];
            (crate::geometry::eigen::outer(n), c, x2)
        };
        let (ta, xa, x2a) = square(a, na);
        let (tb, xb, x2b) = square(b, nb);
        let mut pl = Planar {
            t: vec![ta, tb],
            x1: vec![xa, xb],
            x2: vec![x2a, x2b],
            ..Default::default()
        };
        pl.normal = vec![na, nb];
        pl.n1 = vec![na, nb];
        pl.variation = (0..2)
            .map(|k| {
                super::super::level::surface_variation(&super::super::level::covariance(
                    &pl.x1[k], &pl.x2[k],
                ))
            })
            .collect();
        Level {
            area: vec![1.0, 1.0],
            m1: vec![0.0, 0.0],
            planar: Some(pl),
            ..Default::default()
        }
    }

    #[test]
    fn factors_on_aggregate_moments_make_the_pyramid_carry_them() {
        assert!(Rescale::default_factors(1.0, 1.0).needs_planar());
        assert!(!Rescale::Normalized(Rescale::curvature_factors(1.0, 1.0)).needs_planar());
        assert!(Rescale::Normalized(Rescale::planar_factors()).needs_planar());
        let knr3 = ShapeFactors {
            variance_until: 2,
            ..Default::default()
        };
        let f = Rescale::Normalized(Rescale::aggregate_shape_factors(1.0, 1.0, &knr3));
        assert_eq!(f.planar_from(), Some(3));
    }

    #[test]
    fn planar_factors_are_neutral_on_a_plane_and_cut_a_crease() {
        let fn_ = Factor::NormalAngle {
            nu: 5.0,
            from_level: 2,
        };
        let fr = Factor::PlaneFit {
            nu_r: 30.0,
            from_level: 2,
        };
        // Two coplanar squares side by side: both factors neutral (2).
        let flat = patches(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        assert!((fn_.value(&flat, 2, 0, 1) - 2.0).abs() < 1e-12);
        assert!((fr.value(&flat, 2, 0, 1) - 2.0).abs() < 1e-9);
        // A floor and a wall meeting at a right angle: both factors near 1 (weak coupling).
        let crease = patches(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.0, 0.5],
            [1.0, 0.0, 0.0],
        );
        assert!(fn_.value(&crease, 2, 0, 1) < 1.0 + 1e-3);
        assert!(
            fr.value(&crease, 2, 0, 1) < 1.5,
            "{}",
            fr.value(&crease, 2, 0, 1)
        );
        // Below their level they count as neutral.
        assert_eq!(fn_.value(&crease, 1, 0, 1), 2.0);
        assert_eq!(fr.value(&crease, 1, 0, 1), 2.0);
    }

    #[test]
    fn the_concavity_factor_cuts_concave_joints_only() {
        let fc = Factor::Concavity {
            nu_c: 5.0,
            from_level: 3,
        };
        // A slab and the wall of a box standing on it, facing it: concave (an inside corner).
        let concave = patches(
            [0.5, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 0.5],
            [1.0, 0.0, 0.0],
        );
        let c = fc.value(&concave, 3, 0, 1);
        let expected = 1.0 + (-5.0 * 2f64.sqrt()).exp();
        assert!((c - expected).abs() < 1e-12, "{c}");
        assert_eq!(fc.value(&concave, 3, 1, 0), c);
        // A box's top and its side wall: convex, neutral; so are two coplanar pieces.
        let convex = patches(
            [0.5, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.5],
            [1.0, 0.0, 0.0],
        );
        assert_eq!(fc.value(&convex, 3, 0, 1), 2.0);
        let flat = patches(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        assert_eq!(fc.value(&flat, 3, 0, 1), 2.0);
        assert_eq!(fc.value(&concave, 2, 0, 1), 2.0);
        // On by default, and dropped (with its factor of 2) for unoriented normals.
        let d = Rescale::default_factors(1.0, 1.0);
        assert!(d.has_concavity());
        let u = d.without_concavity();
        assert!(!u.has_concavity());
        let phi_d = d.factor(&flat, 3).unwrap();
        let phi_u = u.factor(&flat, 3).unwrap();
        assert_eq!(phi_d(0, 1).to_bits(), phi_u(0, 1).to_bits());
    }

    #[test]
    fn phi_leaves_out_the_neutral_factors_with_the_same_bits() {
        // A crease between two patches with different curvature statistics and shape moments,
        // so every active factor is below 2.
        let mut level = patches(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.0, 0.5],
            [1.0, 0.0, 0.0],
        );
        level.m1 = vec![0.3, 1.7];
        level.m2 = vec![0.5, 3.5];
        if let Some(pl) = level.planar.as_mut() {
            pl.kn = vec![0.2, 0.9];
            pl.kn_mean = 0.4;
        }
        let mut without_planar = level.clone();
        without_planar.planar = None;
        let mut factors = Rescale::aggregate_shape_factors(1.0, 1.0, &ShapeFactors::default());
        factors.extend(Rescale::planar_factors());
        for rescale in [
            Rescale::Normalized(factors.clone()),
            Rescale::Paper(factors.clone()),
        ] {
            let (all, norm) = match &rescale {
                Rescale::Normalized(f) => (f.clone(), 0.5f64.powi(f.len() as i32)),
                Rescale::Paper(f) => (f.clone(), 1.0),
                Rescale::None => unreachable!(),
            };
            for lv in [&level, &without_planar] {
                for s in 0..6 {
                    let phi = rescale.factor(lv, s).unwrap();
                    let every: f64 = all.iter().map(|f| f.value(lv, s, 0, 1)).product::<f64>();
                    assert_eq!(phi(0, 1).to_bits(), (every * norm).to_bits(), "level {s}");
                    assert_eq!(phi(1, 0).to_bits(), phi(0, 1).to_bits());
                    if lv.planar.is_some() && s >= 3 {
                        // Not vacuous: the factors from level 3 are active and below 2.
                        assert!(phi(0, 1) < 0.99 * norm * 2f64.powi(all.len() as i32));
                    }
                    for f in &all {
                        if !f.applies(lv, s) {
                            assert_eq!(f.value(lv, s, 0, 1), 2.0, "{f:?} at level {s}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn factors_are_neutral_for_equal_statistics_and_before_their_level() {
        let level = Level {
            m1: vec![1.0, 1.0, 3.0],
            m2: vec![2.0, 2.0, 9.5],
            ..Default::default()
        };
        let f = Factor::CurvatureMean {
            rho: 1.0,
            from_level: 1,
            until_level: usize::MAX,
        };
        assert_eq!(f.value(&level, 1, 0, 1), 2.0);
        assert!((f.value(&level, 1, 0, 2) - (1.0 + (-2.0f64).exp())).abs() < 1e-15);
        assert_eq!(f.value(&level, 0, 0, 2), 2.0);
        let q = Factor::CurvatureVariance {
            varsigma: 1.0,
            from_level: 2,
            until_level: usize::MAX,
        };
        assert_eq!(q.value(&level, 1, 0, 2), 2.0);
        assert!((q.value(&level, 2, 0, 2) - (1.0 + (-0.5f64).exp())).abs() < 1e-15);
    }
}
