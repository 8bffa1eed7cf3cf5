//! hagg's integration tests: one binary, one module per boundary.

mod common;

mod cli;
mod conformance;
mod geometry;
mod graph;
mod hierarchy;
mod io_roundtrip;
mod render;
