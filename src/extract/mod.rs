//! From the pyramid to parts: salient-aggregate detection (§2.7), top-down boundary refinement
//! (§4), and per-point output (§4.1).

pub mod detect;
pub mod partition;
pub mod refine;
