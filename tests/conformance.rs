//! Every conformance file reads correctly or fails with a clear one-line error; `*_err_*` fail.

use super::common::{conformance, run, tempdir};

fn files() -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for sub in ["ply", "ply/diverse_field_formats", "las"] {
        for e in std::fs::read_dir(conformance(sub)).unwrap() {
            let p = e.unwrap().path();
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ["ply", "las", "laz"].contains(&ext) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_file_reads_or_fails_clearly() {
    let files = files();
    assert!(files.len() >= 35, "{} conformance files", files.len());
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let r = hagg::io::read(f);
        if name.contains("_err_") {
            let e = r.expect_err(&name).to_string();
            assert!(e.contains(&name), "{e}");
        } else {
            let cloud = r.unwrap_or_else(|e| panic!("{name}: {e}"));
            let (code, out, err) = run(&[&"info", f]);
            assert_eq!(code, 0, "{name}: {err}");
            assert!(
                out.contains(&format!("points          {}", cloud.len())),
                "{out}"
            );
        }
    }
}

#[test]
fn every_point_file_runs_through_features() {
    let dir = tempdir("conformance");
    for f in files() {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let cloud = match hagg::io::read(&f) {
            Ok(c) => c,
            Err(_) => continue,
        };
        let out = dir.join(format!("{name}.ply"));
        let (code, _, err) = run(&[&"features", &f, &"-o", &out, &"-q"]);
        if cloud.valid_count() == 0 {
            assert_ne!(code, 0, "{name}");
            assert!(
                err.starts_with("hagg: error: ") && err.contains(&name),
                "{err}"
            );
            assert_eq!(err.lines().count(), 1, "{err}");
            continue;
        }
        assert_eq!(code, 0, "{name}: {err}");
        let back = hagg::io::read(&out).unwrap();
        assert_eq!(back.len(), cloud.len(), "{name}");
    }
}

#[test]
fn ply_values_are_read_exactly() {
    // The cube of the PLY specification's example, written in three encodings.
    let a = hagg::io::read(&conformance("ply/tetrahedron_ascii.ply")).unwrap();
    for other in [
        "ply/tetrahedron_big_endian.ply",
        "ply/tetrahedron_little_endian.ply",
    ] {
        let b = hagg::io::read(&conformance(other)).unwrap();
        assert_eq!(a.xyz, b.xyz, "{other}");
        assert_eq!(a.triangles, b.triangles, "{other}");
    }
    let cube = hagg::io::read(&conformance("ply/greg_turk_example1_ok_ascii.ply")).unwrap();
    assert_eq!(cube.len(), 8);
    assert_eq!(
        cube.triangles.as_ref().unwrap().len(),
        12,
        "6 quads, fan-triangulated"
    );
}
