//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The crate's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A bundled sample.
pub fn sample(name: &str) -> PathBuf {
    root().join("samples").join(name)
}

/// A conformance file.
pub fn conformance(rel: &str) -> PathBuf {
    root().join("tests/data/conformance").join(rel)
}

/// A fresh temporary directory for one test.
pub fn tempdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hagg-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The hagg binary built for this test run.
pub fn hagg() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_hagg"))
}

/// Runs hagg with `args`; returns (exit code, stdout, stderr).
pub fn run(args: &[&dyn AsRef<std::ffi::OsStr>]) -> (i32, String, String) {
    let out = hagg()
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Median of a slice (sorted copy).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// The `q`-quantile of a slice.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// The named vertex property of a PLY/LAS file as f64 values.
pub fn vertex_values(path: &Path, name: &str) -> Vec<f64> {
    let cloud = hagg::io::read(path).unwrap();
    match &cloud.source {
        hagg::cloud::Source::Ply(d) => {
            let v = &d.elements[d.vertex.unwrap()];
            match &v
                .property(name)
                .unwrap_or_else(|| panic!("no property {name}"))
                .values
            {
                hagg::cloud::Values::Scalar(c) => (0..c.len()).map(|i| c.get_f64(i)).collect(),
                _ => panic!("{name} is a list"),
            }
        }
        hagg::cloud::Source::Las(d) => {
            let cols = hagg::io::las::columns(d).unwrap();
            let (_, v) = cols.iter().find(|(n, _)| n == name).unwrap();
            match v {
                hagg::cloud::Values::Scalar(c) => (0..c.len()).map(|i| c.get_f64(i)).collect(),
                _ => panic!("{name} is a list"),
            }
        }
    }
}
