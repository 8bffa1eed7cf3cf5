//! Per-aggregate saliency (ALGORITHM.md §2.6): the paper's energy Γ and the contrast form Γᶜ.

use super::level::Level;

/// Saliency of one aggregate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Saliency {
    /// Γ = cut / (½ I): the paper's Eq. 1 with U = e_k (+∞ when I = 0).
    pub gamma: f64,
    /// Γᶜ = (cut / cut count) / (I / internal count): mean boundary coupling over mean internal
    /// coupling (+∞ when the internal count is 0, 0 for a detached component).
    pub contrast: f64,
}

/// The saliency of aggregate `k` of `level`.
pub fn saliency(level: &Level, k: usize) -> Saliency {
    let cut = level.cut(k);
    let internal = level.internal[k];
    let gamma = if internal > 0.0 {
        cut / (0.5 * internal)
    } else {
        f64::INFINITY
    };
    let (ci, ce) = (level.count_internal[k], level.cut_count(k));
    let contrast = if ci <= 0.0 || internal <= 0.0 {
        f64::INFINITY
    } else if ce <= 0.0 {
        0.0
    } else {
        (cut / ce) / (internal / ci)
    };
    Saliency { gamma, contrast }
}
