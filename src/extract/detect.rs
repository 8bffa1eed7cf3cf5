//! Salient-aggregate detection (ALGORITHM.md §2.7).

use crate::aggregate::level::Level;
use crate::aggregate::saliency::{boundary_sums, Saliency};
use crate::aggregate::Pyramid;
// The energy condition lives beside Γ and Γᶜ, so detection and the pyramid's salient seeds share
// one test; it is part of detection's API.
pub use crate::aggregate::saliency::{degree_scale, Rule, REFERENCE_DEGREE};

impl DetectParams {
    /// The detection test (rule, area window, relative boundary) as the pyramid applies it:
    /// with `--seeds salient` the aggregates it passes stay seeds.
    ///
    /// The pyramid cannot test a boundary's bend (it needs the refined mask), so with
    /// [`DetectParams::concave_above`] set its τ_Γ is at most that.
    pub fn salient_seeds(&self) -> crate::aggregate::coarsen::SalientSeeds {
        crate::aggregate::coarsen::SalientSeeds {
            rule: self.seed_rule(),
            ..self.test()
        }
    }

    /// The test [`detect`] applies to every aggregate (the bend is tested after refinement).
    fn test(&self) -> crate::aggregate::coarsen::SalientSeeds {
        crate::aggregate::coarsen::SalientSeeds {
            rule: self.rule,
            min_area: self.min_area,
            max_area: self.max_area,
            max_relative: self.max_relative,
        }
    }

    /// Whether a candidate of Γ `gamma` whose aggregate covers `area` of the surface must pass
    /// the boundary tests ([`bends_concavely`], [`holds_any`]).
    pub fn gated(&self, gamma: f64, area: f64) -> bool {
        self.concave_above.is_some_and(|above| gamma > above)
            || self
                .concave_large
                .is_some_and(|(large, above)| area > large && gamma > above)
    }

    /// The share of concave boundary edges that makes a boundary concave for a candidate of Γ
    /// `gamma` ([`bends_concavely`]): [`DetectParams::concave_share`] for one the large-part
    /// rule alone holds to the test (Γ at most [`DetectParams::concave_above`]), none (above 1:
    /// the mean bend alone) for the others.
    pub fn share_for(&self, gamma: f64) -> f64 {
        if self.concave_above.is_some_and(|above| gamma > above) {
            f64::INFINITY
        } else {
            self.concave_share
        }
    }

    /// The bend test of a refined candidate of Γ `gamma`: [`Concave::Own`] when its mask's
    /// boundary bends concavely ([`bends_concavely`] with [`DetectParams::share_for`]), else
    /// [`Concave::Grown`] when the mask grown by one ring does so by more than
    /// [`DetectParams::grown_bend`] ([`grown_bends_concavely`]); `None` when neither.
    pub fn concave_boundary(
        &self,
        fine: &Level,
        mask: &[u32],
        normals: Option<&[[f32; 3]]>,
        gamma: f64,
    ) -> Option<Concave> {
        if bends_concavely(fine, mask, normals, self.share_for(gamma)) {
            Some(Concave::Own)
        } else if self
            .grown_bend
            .is_some_and(|margin| grown_bends_concavely(fine, mask, normals, margin))
        {
            Some(Concave::Grown)
        } else {
            None
        }
    }

    /// Whether a refined mask covering `area` of the surface fits the area window (§2.7: checked
    /// on the mask as well as on the aggregate): from [`DetectParams::mask_of_s1`] · s1 up to s2.
    pub fn mask_in_window(&self, area: f64) -> bool {
        area >= self.min_area * self.mask_of_s1 && area <= self.max_area
    }

    fn seed_rule(&self) -> Rule {
        match (self.rule, self.concave_above) {
            (Rule::Both { gamma, contrast }, Some(g)) => Rule::Both {
                gamma: gamma.min(g),
                contrast,
            },
            (Rule::Gamma(gamma), Some(g)) => Rule::Gamma(gamma.min(g)),
            (rule, _) => rule,
        }
    }
}

/// Detection parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DetectParams {
    /// The energy condition.
    pub rule: Rule,
    /// s1: smallest area fraction of a feature (paper 0.01).
    pub min_area: f64,
    /// s2: largest area fraction (paper 0.5; hagg 0.3, see [`DetectParams::default`]).
    pub max_area: f64,
    /// Also require the aggregate's mean boundary coupling to be below this fraction of the
    /// level's other boundaries'
    /// ([`relative_boundary`](crate::aggregate::saliency::relative_boundary)); `None`: no such
    /// condition.
    pub max_relative: Option<f64>,
    /// Candidates with Γ above this (for the 20-NN graph's degree, scaled like τ_Γ) are kept
    /// only if their refined mask's boundary bends concavely ([`boundary_bend`] < 0: the minima
    /// rule), which needs oriented normals (without them such candidates are dropped), and the
    /// mask holds no part found below it ([`holds_any`]); `None`: no such condition.
    pub concave_above: Option<f64>,
    /// (area, Γ): candidates whose aggregate covers more than this fraction of the surface are
    /// held to the same tests from this Γ on (scaled like τ_Γ); `None`: only `concave_above`.
    /// A face of the scene, such as a slab's bottom, can pass the energy test with Γ ~0.02 but
    /// meets its surroundings along convex creases only.
    pub concave_large: Option<(f64, f64)>,
    /// For a candidate the large-part rule alone holds to the tests ([`DetectParams::share_for`]),
    /// its boundary also counts as concave when at least this share of its edges bend concavely,
    /// whatever their mean ([`bends_concavely`]; above 1: the mean alone).
    pub concave_share: f64,
    /// A refined mask fits the area window from this share of s1 on (the aggregate must reach
    /// s1 itself; [`DetectParams::mask_in_window`], [`MASK_OF_S1`]).
    pub mask_of_s1: f64,
    /// Features nested in one at least this many times more salient, and cut from it along
    /// convex creases, are its faces and go back to it ([`faces_of_others`]); `None`: kept.
    pub faces: Option<f64>,
    /// A boundary that does not bend concavely where the mask ends still passes the bend test
    /// when the mask grown by one ring of neighbours bends concavely by more than this
    /// ([`grown_bends_concavely`], [`GROWN_BEND`]); `None`: the mask's own boundary only.
    pub grown_bend: Option<f64>,
    /// Candidates held to the bend test whose mask's normals have a mean resultant length of at
    /// least this ([`resultant`], [`FLAT_RESULTANT`]) are flat pieces of a larger surface, not
    /// parts; `None`: no such condition.
    pub flat: Option<f64>,
}

impl Default for DetectParams {
    /// ALGORITHM.md §9's, but s2 = 0.3 where the paper has 0.5: with `label`'s rest in connected
    /// pieces a part larger than 30% of the surface is what is left once the smaller ones are cut
    /// out, while at 0.5 a third of a uniform ground or slab, cut where the coarsest merges fell,
    /// passes as a salient part (its boundary is small for its area). Measured: sweep mean ARI
    /// 0.628 → 0.646, held-out layouts 3–5 at 100k 0.36 / 0.81 / 0.43 → 0.82 / 0.81 / 0.43.
    ///
    /// τ_Γ is 0.25 where the spec has 0.05, and a part with Γ above 0.05 must have a concave
    /// boundary ([`DetectParams::concave_above`], 2026-12-20). Noise blurs a part's crease, so
    /// more coupling crosses it: on layout 1 at 100k points and noise 0.3% of the scene's size, a
    /// box's aggregate (IoU 0.87) had Γ 0.20 and Γᶜ 0.27, where parts of clean scenes have Γ
    /// 0.001–0.004 (pieces of the slab beside it: Γ ≥ 0.6, Γᶜ ≥ 0.37). But a box's side face,
    /// bounded by convex creases, looks the same to Γ and Γᶜ (0.097, 0.259 on the 8-part scene at
    /// 400k points and 0.1% noise) and passed from τ_Γ 0.08–0.1 on; its boundary bends convexly
    /// ([`boundary_bend`] +0.10 to +0.14, the noisy parts −0.03 to −0.04). Issue-4 grid (mean ARI
    /// / mean worst / parts found; seed 2; held-out layouts): 0.05 0.886 / 0.777 / 121, 0.844 /
    /// 0.751 / 127, 0.913 / 0.655 / 18; 0.07 0.903 / 0.790 / 126, 0.868 / 0.755 / 130, 0.949 /
    /// 0.730 / 19; 0.25 with the test 0.928 / 0.837 / 135, 0.918 / 0.805 / 137, 0.893 / 0.729 /
    /// 18; 0.25 without it 0.856 / 0.727 / 134. With the holding rule too ([`holds_any`],
    /// later that day): 0.929 / 0.862 / 138, 0.931 / 0.832 / 138, 0.949 / 0.729 / 19. README has
    /// the rest.
    fn default() -> Self {
        DetectParams {
            rule: Rule::Both {
                gamma: MAX_ENERGY,
                contrast: MAX_CONTRAST,
            },
            min_area: 0.01,
            max_area: 0.3,
            max_relative: None,
            concave_above: Some(CONCAVE_ABOVE),
            concave_large: Some((CONCAVE_LARGE_AREA, CONCAVE_LARGE_ABOVE)),
            concave_share: CONCAVE_SHARE,
            mask_of_s1: MASK_OF_S1,
            faces: Some(FACE_GAMMA_RATIO),
            grown_bend: Some(GROWN_BEND),
            flat: Some(FLAT_RESULTANT),
        }
    }
}

/// The share of s1 a refined mask must reach, where its aggregate reaches s1 itself
/// ([`DetectParams::mask_in_window`]). ALGORITHM.md §2.7 checks the window on the mask because
/// masks measured a fifth to a half of their aggregates on the prototype; a mask just under s1
/// is not such a case. The 8-part table's legs cover 1.1% of its surface, and a leg's mask,
/// which loses a few rows of points at the tabletop, often fell just below 1%: at 100k points
/// and noise 0.1%, two legs whose aggregates covered 1.03% and 1.17% had masks just under 1%
/// (984 and 977 points; the scene before its legs were sunk into the tabletop). Measured on the issue-4 grid (parts with best IoU ≥ 0.9 of 528):
/// 0.9 408 → 411 (three legs found, none lost; the means the same), and with
/// [`faces_of_others`] 413 → 416; 0.8 416 too, but a layout part lost (25k points, 0.05%,
/// falloff 10: 0.97 → 0.72).
pub const MASK_OF_S1: f64 = 0.9;

/// A salient aggregate before refinement.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// Its level (≥ 1).
    pub level: usize,
    /// Its index in that level.
    pub node: u32,
    /// Its saliency.
    pub saliency: Saliency,
    /// Its area as a fraction of the total.
    pub area_fraction: f64,
}

/// Every aggregate of every level ≥ 1 that passes the rule and the area window, with the
/// saliency of all aggregates per level for calibration.
pub fn detect(pyramid: &Pyramid, params: &DetectParams) -> Vec<Candidate> {
    let total = pyramid.levels[0].total_area();
    let test = params.test();
    let mut out = Vec::new();
    for (s, level) in pyramid.levels.iter().enumerate().skip(1) {
        let sums = params.max_relative.map(|_| boundary_sums(level));
        for k in 0..level.len() {
            if let Some(sal) = test.passes(level, k, total, sums) {
                out.push(Candidate {
                    level: s,
                    node: k as u32,
                    saliency: sal,
                    area_fraction: level.area_at(k) / total,
                });
            }
        }
    }
    out
}

/// The default τ_Γ (see [`DetectParams::default`]).
pub const MAX_ENERGY: f64 = 0.25;

/// The default τ_c, where §9 has 0.30 (which `--planar` keeps).
///
/// Under noise a part's boundary blurs and its contrast rises with its energy: on layout 2 at
/// 100k points and noise 0.3% of the scene's size, a low box (0.35 high) never forms an
/// aggregate below both thresholds; at level 7 it has Γ 0.26 and Γᶜ 0.32. Measured 2026-12-21
/// (parts with best IoU ≥ 0.9 of 528 over the issue-4 grid's 72 scenes; mean ARI / mean worst /
/// parts found in the sweep's own count), 0.30 → 0.35: grid 429 → 429 (0.960 / 0.914 / 153 →
/// 0.960 / 0.920 / 154; layout 1 at 25k / 0.1% 0.818 → 0.957), seed 2 431 → 433 (0.959 /
/// 0.907 / 153 → 0.962 / 0.907 / 153), seed 3 421 → 421 (0.951 / 0.894 / 153 → 0.951 / 0.896 /
/// 153; layout 1 at 100k / 0.3% / falloff 10 0.871 → 0.940), turned 1° 416 → 416 (three
/// scenes up by 0.05–0.07, layout 1 at 1M / 0.05% 0.992 → 0.960, a slab piece), held-out
/// layouts 0.979 / 0.922 / 21 the same; no part lost anywhere by more than 0.03. `building.ply`
/// 0.278 the same; meshes (`--s2 0.8`) elephant / bunny / armadillo 12 / 9 / 3 → 14 / 10 / 3
/// features, as points 3 / 7 / 4 → 4 / 9 / 4. With τ_Γ 0.3 as well the held-out layouts fell
/// to 0.917 (their slab cut); README has that row.
pub const MAX_CONTRAST: f64 = 0.35;

/// The default area of [`DetectParams::concave_large`] (`--concave-large`).
///
/// Measured 2026-12-20 (with the holding rule; mean ARI / mean worst / parts found): grid 0.929 /
/// 0.862 / 138 → 0.929 / 0.874 / 138, no cell lower (100k / 0.05% / falloff 10 worst 0.714 →
/// 0.960, 25k / 0.3% / falloff 10 worst 0.623 → 0.669); seed 2 0.931 / 0.832 / 138 → 0.927 /
/// 0.855 / 139 (25k / 0.1% worst 0.420 → 0.814, 400k / 0.05% worst 0.679 → 0.977, but 400k /
/// 0.3% 0.938 / 0.838 → 0.838 / 0.688: the 8-part scene's sphere, 12% of the surface, fails
/// the bend test there, IoU 0.93 → 0.16); held-out 0.949 / 0.729 / 19 → 0.949 / 0.856 / 19
/// (worst 0.489 → 0.870). On seed 2's 8-part scene at 400k / 0.05% the slab's bottom face (Γ
/// 0.016, 16% of the surface) cut the slab: 0.679 → 0.988. Seed 2 and held-out were measured
/// with an experiment build whose Γ was not scaled by the graph's degree (1.0 on these graphs);
/// the grid with this one, the same in every cell. The bend test for every candidate from Γ
/// 0.01 instead (`--concave-above 0.01`) scored 0.926 / 0.853 / 135: small convex-bounded
/// parts, such as the 8-part table's legs (Γ up to 0.007, bend +0.09), are real. Meshes with
/// `--s2 0.8`: the bunny's features 12 → 9 (as points 6 → 5), the elephant and armadillo as
/// before.
///
/// 0.07 since 2026-12-21 (fifth session, with the grown bend): the 8-part box's side faces, 8.3%
/// of the surface with Γ 0.015 and a convex boundary (+0.22), passed as parts and cut the box
/// (400k / 0.05% / falloff 10: 0.87 and 0.83 on seeds 1 and 2). Parts with best IoU ≥ 0.9 of
/// 528, 0.1 → 0.07: grid 423 → 424 (0.958 / 0.894 / 148 → 0.961 / 0.903 / 149), seed 2 420 →
/// 421 (0.950 / 0.904 / 151 → 0.952 / 0.910 / 152), seed 3 417 → 418 (0.953 / 0.864 / 149 →
/// 0.954 / 0.875 / 149), the grid turned 1° and the held-out layouts the same (417; 60 of 63),
/// none lost. 0.05: grid 422, a layout part at 25k / 0.1% lost (0.95 → 0.25, ARI 0.818 →
/// 0.480).
pub const CONCAVE_LARGE_AREA: f64 = 0.07;

/// The Γ of [`DetectParams::concave_large`].
///
/// 0.001 since 2026-12-24 (0.01 before): with the orientation's reflection the sphere on the
/// cube (§10 1b) comes out with 99.6% of the sphere's normals outward instead of 93.8%, the
/// pyramid's top merges the sphere with three pieces of the cube, and the cube's faces (11% of
/// the surface each, Γ 0.001–0.002, convex boundaries) passed as parts: 0.970 → 0.470; from
/// 0.001 they take the bend test and fail it, 0.885 (measured on the first build of the
/// reflection, 2026-12-21; README). On the build that landed (2026-12-24) the sphere on the cube
/// scores 0.973 with 0.01 or 0.001, and 0.01 gives the same grid and held-out output and seed 2
/// one part more (440 of 528): a candidate to go back to 0.01 once seed 3 and the turned grid
/// agree.
pub const CONCAVE_LARGE_ABOVE: f64 = 0.001;

/// The default [`DetectParams::concave_share`].
///
/// A shallow or noisy concave crease can have a positive mean bend: where the surfaces meet at
/// a sharp angle the normals in the wedge between them are a mixture of both, and a few edges
/// with flipped normals bend by up to ±2 where a crease's edges bend by tenths. The share of
/// concave edges does not care how far each bends. On the 8-part scene at 400k points and 0.3%
/// noise (seed 2) the sphere, 12% of the surface and so held to the large-part test from Γ
/// 0.01, has Γ 0.027, mean bend +0.034 and share 0.52: dropped by the mean alone (IoU 0.93 →
/// 0.16, ARI 0.688), kept with the share (ARI 0.94), while the slab's faces that the large-part
/// rule is for have shares 0.04–0.09.
///
/// Only for the candidates the large-part rule alone holds to the test
/// ([`DetectParams::share_for`]): a flat boundary's share is a coin flip, and on layout 2 at 25k
/// points and 0.05% noise a piece of the slab (Γ 0.22, mean +0.013, share 0.52) passed at 0.5.
/// Measured 2026-12-20 (mean ARI / mean worst / parts found): seed 2 0.927 / 0.855 / 139 →
/// 0.931 / 0.861 / 139 (400k / 0.3% / uniform 0.838 / 0.688 → 0.938 / 0.838); grid 0.929 /
/// 0.874 / 138 → 0.929 / 0.872 / 138 (25k / 0.3% / falloff 10 worst 0.669 → 0.623); held-out
/// 0.949 / 0.856 / 19 unchanged. 0.25: the same grid, but seed 2's 25k / 0.1% / uniform worst
/// 0.814 → 0.420. For every candidate above the gate: 0.4 grid 0.922 / 0.865 / 138, 0.5 0.930 /
/// 0.874 / 138 (with that slab piece). `building.ply`, the snowman and the meshes (`--s2 0.8`)
/// are the same to the bit.
pub const CONCAVE_SHARE: f64 = 0.4;

/// The default [`DetectParams::concave_above`]: the spec's τ_Γ.
pub const CONCAVE_ABOVE: f64 = 0.05;

/// Whether a refined feature's `mask` ([`partition::mask_of`](super::partition::mask_of)) meets
/// its surroundings along a concave boundary, over `fine`'s graph ([`boundary_bend`]): its mean
/// bend is below 0, or at least `share` of its boundary edges bend concavely
/// ([`DetectParams::concave_share`]). False without oriented normals (`normals` `None`, or not
/// one per node) or without boundary edges.
///
/// Complexity: O(N) for the membership marks, O(edges of the mask) for the bend.
pub fn bends_concavely(
    fine: &Level,
    mask: &[u32],
    normals: Option<&[[f32; 3]]>,
    share: f64,
) -> bool {
    let Some(normals) = normals.filter(|n| n.len() == fine.len()) else {
        return false;
    };
    let mut inside = vec![false; fine.len()];
    for &i in mask {
        inside[i as usize] = true;
    }
    let rows = (&fine.coupling.offsets[..], &fine.coupling.cols[..]);
    boundary_bend(mask, &inside, rows, &fine.centroid, normals)
        .is_some_and(|b| b.mean < 0.0 || b.concave_share >= share)
}

/// The default [`DetectParams::grown_bend`].
///
/// A refined mask's boundary can stop where the normals begin to turn, short of the crease: the
/// normals are fitted over a neighbourhood, so near a crease they mix both surfaces and the
/// crease is smeared over a band about two neighbourhoods wide. A mask that ends on the inner
/// edge of that band has boundary edges between normals of its own surface only, and on a thin
/// curved part those bend with the part's own curvature. The 8-part table's legs (cylinders of
/// radius 0.07) end 0.01–0.03 below the tabletop's underside (100k points, noise 0.1%, seed 1):
/// Γ 0.056 and 0.061, just above the gate, mean bends +0.086 and +0.002, so both legs were
/// lost. One ring of neighbours further out the boundary lies in the band, and bends by −0.104
/// and −0.158 (shares 0.64 and 0.62). True parts found that way bent by −0.10 to −0.32; but
/// pieces of a slab around a part's foot, bounded by the slab's convex rim as well as by the
/// foot, reach −0.025 to −0.040 grown (shares 0.46–0.51): the margin keeps them out. Grown by
/// one ring with no margin, they passed: the grid lost a layout scene's ARI 0.986 → 0.878 and
/// two parts at 25k points. With the margin and [`again_in_others`], parts with best IoU ≥ 0.9
/// (issue-4 sweep, 528 a set; 2026-12-21): grid 416 → 423, seed 2 420 → 420, seed 3 409 → 417,
/// turned 1° 412 → 417, held-out layouts 60 → 60 of 63, none lost in any (README). With the
/// large-part test from 7% (grid 424): a margin of 0.08 gives the same grid, 0.03 the same parts
/// but that layout scene's slab piece again (0.986 → 0.878; mean worst 0.903 → 0.898).
pub const GROWN_BEND: f64 = 0.05;

/// The default [`DetectParams::flat`].
///
/// With the orientation's reflection (2026-12-24) the held-out layout 4 at 100k points and noise
/// 0.05% (seed 2) had its slab's top cut: a piece between the parts' feet (level 8, Γ 0.221,
/// 8.5% of the surface) bends concavely where it meets them (mean −0.050 across its boundary),
/// slab 1.00 → 0.86, ARI 0.992 → 0.778. Its normals' mean resultant length is 0.999; that of
/// the candidates that passed the bend test in four probed sweep scenes 0.03–0.85 (legs
/// 0.06–0.09). Held-out layouts 61 → 61 of 63 parts; the grid and seeds 2, 3 and turned 1° 439,
/// 439, 431, 427 of 528 with it, 439, 438, 431, 427 without (README has the rest). 0.9 gave
/// the same grid and held-out output; 0.98 let a piece with a resultant in [0.95, 0.98) through
/// on the 8-part scene at 400k / 0.3% (tabletop 0.89 → 0.76).
pub const FLAT_RESULTANT: f64 = 0.95;

/// The mean resultant length of the unit normals of `mask` (NaN normals left out; 0 when none
/// is defined): 1 when they all point one way, near 0 over a closed surface.
///
/// Complexity: O(mask).
pub fn resultant(mask: &[u32], normals: &[[f32; 3]]) -> f64 {
    let (mut s, mut m) = ([0.0f64; 3], 0usize);
    for &i in mask {
        let v = normals[i as usize];
        if !v[0].is_nan() {
            for a in 0..3 {
                s[a] += f64::from(v[a]);
            }
            m += 1;
        }
    }
    if m == 0 {
        return 0.0;
    }
    (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt() / m as f64
}

/// Whether `mask` grown by one ring of `fine`'s neighbours meets its surroundings along a clearly
/// concave boundary: the mean bend of [`grown_boundary_bend`] below −`margin`. False without
/// oriented normals (`normals` `None`, or not one per node) or without boundary edges.
///
/// Complexity: O(N) for the membership marks, O(edges of the grown mask) for the ring and the
/// bend.
pub fn grown_bends_concavely(
    fine: &Level,
    mask: &[u32],
    normals: Option<&[[f32; 3]]>,
    margin: f64,
) -> bool {
    let Some(normals) = normals.filter(|n| n.len() == fine.len()) else {
        return false;
    };
    let rows = (&fine.coupling.offsets[..], &fine.coupling.cols[..]);
    grown_boundary_bend(mask, rows, &fine.centroid, normals).is_some_and(|b| b.mean < -margin)
}

/// [`boundary_bend`] of `mask` grown by one ring: the mask and every node with an edge into it,
/// over the graph `rows` (offsets, columns) of `position.len()` nodes.
pub fn grown_boundary_bend(
    mask: &[u32],
    (offsets, cols): (&[usize], &[u32]),
    position: &[[f32; 3]],
    normals: &[[f32; 3]],
) -> Option<Bend> {
    let mut inside = vec![false; position.len()];
    for &i in mask {
        inside[i as usize] = true;
    }
    let mut grown = mask.to_vec();
    for &i in mask {
        for &j in &cols[offsets[i as usize]..offsets[i as usize + 1]] {
            if !inside[j as usize] {
                inside[j as usize] = true;
                grown.push(j);
            }
        }
    }
    grown.sort_unstable();
    boundary_bend(&grown, &inside, (offsets, cols), position, normals)
}

/// Which boundary passed [`DetectParams::concave_boundary`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Concave {
    /// The refined mask's own boundary.
    Own,
    /// Only the mask grown by one ring ([`grown_bends_concavely`]).
    Grown,
}

/// Which found features are another found feature again: feature a is, when it passed the bend
/// test by its grown boundary only (`grown[a]`), and a found feature b that did not (its own
/// boundary passed, or it took no bend test) holds it (a's mask lies within b's,
/// [`NESTED_WITHIN`](super::partition::NESTED_WITHIN)) and a is at least [`FACE_SHARE`] of b.
/// The grown boundary finds a mask that ends short of its crease; a mask nested in another
/// part's that ends short of a crease is most often that part cut where its own crease begins.
/// On layout 1 at 25k points and noise 0.1% (seed 2) a box's top three quarters (Γ 0.124, 1,001
/// points, grown bend −0.114) passed beside the whole box (Γ 0.168, 1,407 points) and claimed
/// its points first (its Γᶜ is lower): the box fell 0.96 → 0.73. A leg held by the whole table
/// (a detached component, 19,912 points) is a twentieth of it and stays. `masks[f]` is sorted.
///
/// Complexity: O(F² · mask) for the containment (F features).
pub fn again_in_others(grown: &[bool], masks: &[Vec<u32>]) -> Vec<bool> {
    (0..masks.len())
        .map(|a| {
            grown[a]
                && (0..masks.len()).any(|b| {
                    b != a
                        && !grown[b]
                        && masks[a].len() as f64 >= FACE_SHARE * masks[b].len() as f64
                        && super::partition::lies_within(
                            &masks[a],
                            &masks[b],
                            super::partition::NESTED_WITHIN,
                        )
                })
        })
        .collect()
}

/// Which found features are faces of another: feature a is, when a found feature b `ratio` times
/// more salient ([`FACE_GAMMA_RATIO`]: Γ_b · ratio < Γ_a) and a tenth larger holds it (a's
/// mask lies within b's, [`NESTED_WITHIN`](super::partition::NESTED_WITHIN)), a is at least
/// [`FACE_SHARE`] of b, and a's boundary does not bend concavely ([`bends_concavely`] with
/// `share`). Part boundaries are concave creases (the minima rule, as for the gate): a large
/// piece of a more salient feature, cut from the rest of it along convex creases, is one of its
/// faces, and the feature that holds it should claim its points. `gamma[f]` and `masks[f]` are
/// feature f's Γ and refined mask (sorted); a detached feature (Γ 0) is never a face.
///
/// The 8-part table's top is a slab 0.1 thick: its top and bottom faces meet only across the
/// narrow rim, so each passed as a part of its own (Γ 0.003, boundary bend +0.14 and +0.23), and
/// the tabletop's aggregate one level up (Γ 0.0001, a mask of 16,212 points where the tabletop
/// has 15,638) lost their points to them (these figures: 100k points, noise 0.05%, the scene
/// before its legs were sunk). On the corrected scene the tabletop's best IoU is 0.42 with the
/// faces kept and 0.90 without them. The ratio and share keep the legs: a leg is 5% of the
/// table, and a leg in an aggregate of two legs and a strip of tabletop (Γ 0.0011 against the
/// legs' 0.04) bends concavely where it meets the underside. Without the bend condition (dropping every such nested feature), legs were lost to
/// that aggregate: grid 0.949 / 0.895 / 148, no more parts found (2026-12-21, before the legs
/// were sunk into the tabletop).
///
/// Complexity: O(F² · mask) for the containment, O(N) per bend tested (F features).
pub fn faces_of_others(
    ratio: f64,
    gamma: &[f64],
    masks: &[Vec<u32>],
    fine: &Level,
    normals: Option<&[[f32; 3]]>,
    share: f64,
) -> Vec<bool> {
    (0..masks.len())
        .map(|a| {
            let held = gamma[a] > 0.0
                && (0..masks.len()).any(|b| {
                    b != a
                        && gamma[b] * ratio < gamma[a]
                        && masks[b].len() as f64 > 1.1 * masks[a].len() as f64
                        && masks[a].len() as f64 >= FACE_SHARE * masks[b].len() as f64
                        && super::partition::lies_within(
                            &masks[a],
                            &masks[b],
                            super::partition::NESTED_WITHIN,
                        )
                });
            held && !bends_concavely(fine, &masks[a], normals, share)
        })
        .collect()
}

/// How much more salient a feature must be than a nested one to make it a face
/// ([`faces_of_others`], [`DetectParams::faces`]). 5 gave the same labels on every scene of the
/// issue-4 grid (2026-12-21).
pub const FACE_GAMMA_RATIO: f64 = 10.0;

/// The smallest share of a feature a nested one covers to be its face ([`faces_of_others`]).
/// 0.1: the same parts found on the issue-4 grid, one leg lower (0.67 → 0.39).
pub const FACE_SHARE: f64 = 0.25;

/// Whether `mask` (sorted) holds most of one of `parts` (sorted masks): at least
/// [`HOLDS_WITHIN`] of its nodes ([`partition::lies_within`](super::partition::lies_within)).
///
/// `pipeline::segment` drops a candidate above [`DetectParams::concave_above`] (or
/// [`DetectParams::concave_large`]) that holds a part found below it (not so tested, in the area
/// window): it is that part with some of the ground
/// around it, and where the ground meets the neighbouring parts' feet its boundary bends
/// concavely, so the bend test passes it. Measured 2026-12-20: on layout 2 at 100k points and
/// 0.05% noise the parts have Γ ≤ 0.003 and such an aggregate Γ 0.17 (17,845 points, the
/// slab's best IoU 0.79 → 0.99, ARI 0.661 → 0.969); the held-out layout 3 at 0.1% the same with
/// Γ 0.21 (0.780 → 0.948). Over the candidates above the gate on the 25k and 100k scenes of the
/// sweep that pass the bend test, it drops 7 of those with IoU < 0.5 against every part and 19
/// with IoU ≥ 0.8 (each holding a part found below the gate: that part again at another level,
/// or a piece of it); no cell of the grid scored lower for it.
pub fn holds_any(mask: &[u32], parts: &[Vec<u32>]) -> bool {
    parts
        .iter()
        .any(|p| super::partition::lies_within(p, mask, HOLDS_WITHIN))
}

/// The share of a part's mask that a candidate must hold to hold it ([`holds_any`]).
pub const HOLDS_WITHIN: f64 = 0.9;

/// How a mask's boundary bends ([`boundary_bend`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bend {
    /// The mean of the edges' bends: negative where the boundary is mostly a concave crease.
    pub mean: f64,
    /// The share of the edges that bend concavely (bend < 0).
    pub concave_share: f64,
}

/// How a mask's boundary bends, over the fine graph's edges (i, j) leaving it (i in, j out):
/// each edge's bend (n_j − n_i)·s / |x_j − x_i| with oriented normals, where s is the step
/// x_j − x_i less its part along the boundary: its components along n_i and along g_i, the
/// direction across the boundary at i (the mean of i's unit steps out of the mask, in i's
/// tangent plane). Negative where the edge crosses a concave crease (a part resting on or joined
/// to its surroundings), positive where it crosses a convex one (a box's face against its
/// neighbours); their mean and the share of them below 0. `None` without such edges. `inside`
/// marks the mask's nodes; `rows` is the fine graph (offsets, columns).
///
/// Across, not along (2026-12-24): round a thin part (the 8-part table's legs, radius 0.07)
/// many boundary edges run along the boundary, and over the whole step their normals' turn is
/// the part's own curvature, +0.1 to +0.5 per edge on an outward leg (and as much negative on a
/// leg inside out, which then passed): legs whose masks stop short of the tabletop bent +0.086
/// and +0.002 where the across bend passes them (`tests/hierarchy.rs`). With the orientation's
/// reflection ([`propagate`](crate::geometry::orient::propagate)), which turns the legs and the
/// tabletop's underside outward, and [`FLAT_RESULTANT`], parts with best IoU ≥ 0.9 of 528 a
/// set: grid 429 → 439, seed 2 433 → 439, seed 3 421 → 431, turned 1° 416 → 427 (README).
///
/// Measured (2026-12-20, means, the bend then over the whole step): a box's side faces that
/// pass at τ_Γ 0.1 on the 8-part scene (Γ 0.097 and 0.099) +0.136 and +0.095; layout 1's primitives at 0.3% noise (Γ 0.20 and 0.081)
/// −0.042 and −0.026; clean parts on a slab −0.02 to −0.24. The share ([`CONCAVE_SHARE`]) on
/// the 8-part scene at 400k points (seed 2): faces of the slab 0.04–0.09 at 0.05% noise, the
/// sphere 0.59 there and 0.52 at 0.3% (mean +0.034), the table's legs 0.05–0.21 at 0.05% and
/// 0.38–0.42 at 0.3%.
///
/// Complexity: O(edges of the mask).
pub fn boundary_bend(
    mask: &[u32],
    inside: &[bool],
    (offsets, cols): (&[usize], &[u32]),
    position: &[[f32; 3]],
    normals: &[[f32; 3]],
) -> Option<Bend> {
    let (mut m, mut sum, mut concave) = (0usize, 0.0f64, 0usize);
    for &i in mask {
        let i = i as usize;
        if normals[i][0].is_nan() {
            continue;
        }
        let ni: [f64; 3] = std::array::from_fn(|a| f64::from(normals[i][a]));
        let step = |j: usize| -> [f64; 3] {
            std::array::from_fn(|a| f64::from(position[j][a] - position[i][a]))
        };
        let out = || {
            cols[offsets[i]..offsets[i + 1]]
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| !inside[j] && !normals[j][0].is_nan())
        };
        // The direction across the boundary at i: the mean of its outward steps in its tangent
        // plane. Each edge's bend is taken over its step less the part along the boundary, so
        // a surface curving along the boundary (round a thin leg) adds nothing.
        let mut o = [0.0f64; 3];
        for j in out() {
            let d = step(j);
            let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len > 0.0 {
                for a in 0..3 {
                    o[a] += d[a] / len;
                }
            }
        }
        let on = (0..3).map(|a| o[a] * ni[a]).sum::<f64>();
        for a in 0..3 {
            o[a] -= on * ni[a];
        }
        let olen = o.iter().map(|v| v * v).sum::<f64>().sqrt();
        let across = (olen > 0.0).then(|| o.map(|v| v / olen));
        for j in out() {
            let d = step(j);
            let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len > 0.0 {
                let dd = match across {
                    Some(o) => {
                        let dn = (0..3).map(|a| d[a] * ni[a]).sum::<f64>();
                        let dorth = (0..3).map(|a| d[a] * o[a]).sum::<f64>();
                        std::array::from_fn(|a| dn * ni[a] + dorth * o[a])
                    }
                    None => d,
                };
                let bend = (0..3)
                    .map(|a| f64::from(normals[j][a] - normals[i][a]) * dd[a])
                    .sum::<f64>()
                    / len;
                sum += bend;
                concave += usize::from(bend < 0.0);
                m += 1;
            }
        }
    }
    (m > 0).then(|| Bend {
        mean: sum / m as f64,
        concave_share: concave as f64 / m as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mask_holds_a_part_when_nine_tenths_of_it_lie_above_delta2() {
        // Nodes 0..20 at u 1, except node 5 at 0.5 (below δ2 = 0.85: not in the mask).
        let indicator: Vec<(u32, f64)> = (0..20)
            .map(|i| (i, if i == 5 { 0.5 } else { 1.0 }))
            .collect();
        let mask = super::super::partition::mask_of(&indicator, 0.85);
        assert_eq!(mask.len(), 19);
        let part: Vec<u32> = (0..10).collect();
        assert!(holds_any(&mask, &[part]), "9 of 10 nodes held");
        let part: Vec<u32> = (0..5).chain(25..27).collect();
        assert!(!holds_any(&mask, &[part]), "5 of 7 nodes held");
        let (half, empty): (Vec<u32>, Vec<u32>) = ((15..25).collect(), Vec::new());
        assert!(!holds_any(&mask, &[half, empty]));
    }

    #[test]
    fn a_feature_found_by_its_grown_boundary_inside_another_is_that_one_again() {
        // 0: a box, found by its own boundary; 1: its top three quarters, found by the grown
        // boundary only; 2: a leg-sized piece of a large detached table, grown only; 3: the
        // table, which took no bend test.
        let box_: Vec<u32> = (0..100).collect();
        let top: Vec<u32> = (25..100).collect();
        let table: Vec<u32> = (1000..3000).collect();
        let leg: Vec<u32> = (1000..1100).collect();
        let masks = vec![box_, top.clone(), leg, table];
        assert_eq!(
            again_in_others(&[false, true, true, false], &masks),
            vec![false, true, false, false]
        );
        // Found by its own boundary, the top stays; and a grown-only holder does not count.
        assert_eq!(
            again_in_others(&[false, false, true, false], &masks),
            vec![false; 4]
        );
        assert_eq!(
            again_in_others(&[true, true], &[(0..100).collect(), top]),
            vec![false, false]
        );
    }

    #[test]
    fn a_mask_that_stops_short_of_a_crease_bends_concavely_one_ring_out() {
        // Nodes 0..6 along +x, each joined to the next. The mask (0, 1, 2) ends where its own
        // surface's normals (up) still hold at node 3; the crease's normals turn from node 4 on.
        let n = 6;
        let mut offsets = vec![0usize];
        let mut cols = Vec::new();
        for i in 0..n {
            if i > 0 {
                cols.push(i as u32 - 1);
            }
            if i + 1 < n {
                cols.push(i as u32 + 1);
            }
            offsets.push(cols.len());
        }
        let position: Vec<[f32; 3]> = (0..n).map(|i| [i as f32, 0.0, 0.0]).collect();
        let up = [0.0f32, 0.0, 1.0];
        let s = 0.5f32.sqrt();
        let normals = |turn: [f32; 3]| vec![up, up, up, up, turn, turn];
        let rows = (&offsets[..], &cols[..]);
        let mask = [0u32, 1, 2];
        // A valley beyond node 3: flat where the mask ends, clearly concave one ring out.
        let valley = normals([-s, 0.0, s]);
        let mut inside = vec![false; n];
        inside[..3].fill(true);
        let own = boundary_bend(&mask, &inside, rows, &position, &valley).unwrap();
        assert_eq!(own.mean, 0.0);
        let grown = grown_boundary_bend(&mask, rows, &position, &valley).unwrap();
        assert!(grown.mean < -0.5 && grown.concave_share == 1.0, "{grown:?}");
        // A ridge there: convex one ring out as well.
        let ridge = grown_boundary_bend(&mask, rows, &position, &normals([s, 0.0, s])).unwrap();
        assert!(ridge.mean > 0.5, "{ridge:?}");
        // Barely turning: concave, but within the margin.
        let t = 0.03f32;
        let faint = normals([-t, 0.0, (1.0 - t * t).sqrt()]);
        let faint = grown_boundary_bend(&mask, rows, &position, &faint).unwrap();
        assert!(faint.mean < 0.0 && faint.mean > -GROWN_BEND, "{faint:?}");
    }

    #[test]
    fn a_boundary_bends_concavely_where_the_normals_turn_against_the_step() {
        // Node 0 inside, node 1 one unit along +x outside; node 2 inside too (its edge to 0 does
        // not leave the mask).
        let offsets = [0usize, 2, 3, 4];
        let cols = [1u32, 2, 0, 0];
        let position = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let inside = [true, false, true];
        let up = [0.0f32, 0.0, 1.0];
        let s = 0.5f32.sqrt();
        let bend = |n1: [f32; 3]| {
            boundary_bend(
                &[0, 2],
                &inside,
                (&offsets, &cols),
                &position,
                &[up, n1, up],
            )
        };
        // Outward normals of a ridge turn along the step (convex): +; of a valley, against it.
        let ridge = bend([s, 0.0, s]).unwrap();
        assert!(ridge.mean > 0.5 && ridge.concave_share == 0.0);
        let valley = bend([-s, 0.0, s]).unwrap();
        assert!(valley.mean < -0.5 && valley.concave_share == 1.0);
        assert_eq!(
            bend(up),
            Some(Bend {
                mean: 0.0,
                concave_share: 0.0
            })
        );
        assert_eq!(
            boundary_bend(
                &[0, 1, 2],
                &[true; 3],
                (&offsets, &cols),
                &position,
                &[up; 3]
            ),
            None
        );
    }

    #[test]
    fn a_boundary_bends_only_across_itself() {
        // Node 0 inside; outside: node 1 one unit across the boundary (+x), nodes 2 and 3 along
        // it (±y, a little outward). The normals turn along the boundary as round a thin
        // cylinder (convex: each along-edge alone bends +0.69), which says nothing about the
        // crease across it.
        let offsets = [0usize, 3, 4, 5, 6];
        let cols = [1u32, 2, 3, 0, 0, 0];
        let position = [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.2, 1.0, 0.0],
            [0.2, -1.0, 0.0],
        ];
        let inside = [true, false, false, false];
        let (up, s) = ([0.0f32, 0.0, 1.0], 0.5f32.sqrt());
        let bend = |n1: [f32; 3]| {
            let normals = [up, n1, [0.0, s, s], [0.0, -s, s]];
            boundary_bend(&[0], &inside, (&offsets, &cols), &position, &normals).unwrap()
        };
        let flat = bend(up);
        assert!(flat.mean.abs() < 1e-6, "{flat:?}");
        let valley = bend([-s, 0.0, s]);
        assert!(valley.mean < -0.2, "{valley:?}");
    }

    #[test]
    fn a_flat_patchs_normals_have_a_resultant_of_one() {
        let up = [0.0f32, 0.0, 1.0];
        let down = [0.0f32, 0.0, -1.0];
        let nan = [f32::NAN; 3];
        assert!((resultant(&[0, 1, 2], &[up, up, nan]) - 1.0).abs() < 1e-12);
        assert!(resultant(&[0, 1], &[up, down]).abs() < 1e-12);
        assert_eq!(resultant(&[0], &[nan]), 0.0);
    }

    #[test]
    fn the_energy_threshold_follows_the_graph_degree() {
        let rule = Rule::Both {
            gamma: 0.05,
            contrast: 0.3,
        };
        assert_eq!(rule.for_degree(REFERENCE_DEGREE), rule);
        assert_eq!(
            rule.for_degree(REFERENCE_DEGREE / 2.0),
            Rule::Both {
                gamma: 0.1,
                contrast: 0.3
            }
        );
        assert_eq!(Rule::Contrast(0.3).for_degree(6.0), Rule::Contrast(0.3));
        assert_eq!(Rule::Gamma(0.05).for_degree(0.0), Rule::Gamma(0.05));
    }
}
