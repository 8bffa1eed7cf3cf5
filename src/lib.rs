//! # hagg: hierarchical aggregation for shape extraction
//!
//! A Rust implementation of Xiao, Fu and Tai, *Hierarchical aggregation for efficient shape
//! extraction*: a bottom-up, multigrid-style aggregation of a neighbourhood graph that finds
//! meaningful parts of raw 3D scans at every scale, in time linear in the number of points.
//!
//! The pipeline, one module per stage, typed data between them:
//!
//! ```text
//!  io::read ──► PointCloud ──► graph (k-NN | mesh) ──► geometry (normals, curvature)
//!                    │                                        │
//!                    └──────────── io::write_cloud ◄──────────┘   (every input point and property)
//! ```
//! [`pipeline`] is the one place that knows the stage order.
//!
//! ```no_run
//! let cloud = hagg::io::read(std::path::Path::new("scan.ply")).unwrap();
//! let config = hagg::pipeline::FeaturesConfig::default();
//! let result = hagg::pipeline::features(&cloud, &config, &hagg::pipeline::NoProgress);
//! println!("{} edges", result.report.graph.edges);
//! ```
#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]
// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which the geometry uses to mean
// "undefined"; `x <= 0.0` would silently treat NaN as defined.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod aggregate;
pub mod cli;
pub mod cloud;
pub mod error;
pub mod extract;
pub mod geometry;
pub mod graph;
pub mod index;
pub mod io;
pub mod math;
pub mod pipeline;
pub mod render;
pub mod score;
pub mod similarity;
pub mod synthetic;

pub use error::{Error, Result};
