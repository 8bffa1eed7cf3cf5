//! From the pyramid to parts: salient-aggregate detection (§2.7), top-down boundary refinement
//! (§4), per-point output (§4.1), and the merging of segments into planes (`--rest planes`).

pub mod detect;
pub mod partition;
pub mod planes;
pub mod refine;
pub mod refit;
