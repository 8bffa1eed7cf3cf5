//! The binary on bad input: one clear line naming the file and the reason, a non-zero exit code,
//! never a panic, and never a touched input.

use super::common::{run, sample, tempdir};

fn fails_with(args: &[&dyn AsRef<std::ffi::OsStr>], needles: &[&str]) {
    let (code, _, err) = run(args);
    assert_ne!(code, 0, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.starts_with("hagg: error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for n in needles {
        assert!(err.contains(n), "{err:?} lacks {n:?}");
    }
}

#[test]
fn bad_inputs_get_one_clear_line() {
    let dir = tempdir("bad");
    let out = dir.join("out.ply");
    fails_with(
        &[&"features", &dir.join("missing.ply"), &"-o", &out],
        &["missing.ply", "No such file"],
    );
    let txt = dir.join("notes.txt");
    std::fs::write(&txt, "hello world\n").unwrap();
    fails_with(
        &[&"features", &txt, &"-o", &out],
        &["notes.txt", "unknown format"],
    );
    let empty = dir.join("empty.ply");
    std::fs::write(&empty, "").unwrap();
    fails_with(&[&"features", &empty, &"-o", &out], &["empty.ply", "empty"]);

    // Truncated binary data: the header promises more vertices than the file holds.
    let bytes = std::fs::read(sample("b9_training.ply")).unwrap();
    let cut = dir.join("cut.ply");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    fails_with(
        &[&"features", &cut, &"-o", &out],
        &["cut.ply", "truncated", "22300"],
    );

    // A header that lies about the count (ascii).
    let lies = dir.join("lies.ply");
    std::fs::write(
        &lies,
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
    )
    .unwrap();
    fails_with(&[&"features", &lies, &"-o", &out], &["lies.ply", "vertex"]);

    // Faces referencing vertices that do not exist.
    let faces = dir.join("faces.ply");
    std::fs::write(
        &faces,
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
    )
    .unwrap();
    fails_with(
        &[&"features", &faces, &"-o", &out],
        &["faces.ply", "face 0 references vertex 7"],
    );

    // An unsupported property type.
    let weird = dir.join("weird.ply");
    std::fs::write(
        &weird,
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n0\n",
    )
    .unwrap();
    fails_with(&[&"info", &weird], &["weird.ply"]);

    // A LAS header that promises more points than there are.
    let las = std::fs::read(super::common::conformance("las/simple.las")).unwrap();
    let short = dir.join("short.las");
    std::fs::write(&short, &las[..las.len() - 500]).unwrap();
    fails_with(&[&"features", &short, &"-o", &out], &["short.las"]);
    assert!(!out.exists(), "no output is left behind by a failed run");
}

#[test]
fn parameters_are_checked() {
    let dir = tempdir("params");
    let input = sample("b9_training.ply");
    let out = dir.join("o.ply");
    fails_with(
        &[&"features", &input, &"-o", &out, &"--k", &"2"],
        &["--k", "2"],
    );
    fails_with(
        &[&"features", &input, &"-o", &out, &"--geom-k", &"1"],
        &["--geom-k"],
    );
    fails_with(
        &[&"features", &input, &"-o", &out, &"--graph", &"mesh"],
        &["--graph", "faces"],
    );
    fails_with(
        &[
            &"features",
            &input,
            &"-o",
            &out,
            &"--geom-k",
            &"30",
            &"--feature-radius",
            &"0.5",
        ],
        &["--feature-radius", "--geom-k auto"],
    );
    fails_with(
        &[
            &"features",
            &input,
            &"-o",
            &out,
            &"--geom-k",
            &"auto",
            &"--feature-radius",
            &"-1",
        ],
        &["--feature-radius", "-1"],
    );
    let from_ply = dir.join("o.las");
    fails_with(&[&"features", &input, &"-o", &from_ply], &["las", "ply"]);
}

#[test]
fn the_input_is_never_overwritten() {
    let dir = tempdir("overwrite");
    let input = dir.join("in.ply");
    std::fs::copy(sample("b9_training.ply"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    fails_with(&[&"features", &input, &"-o", &input], &["input"]);
    let same = dir.join(".").join("in.ply");
    fails_with(&[&"features", &input, &"-o", &same], &["input"]);
    assert_eq!(std::fs::read(&input).unwrap(), before);
}

#[cfg(unix)]
#[test]
fn writing_to_a_device_leaves_the_device() {
    // `-o /dev/null` wrote a temporary file and renamed it over the device: run as root, that
    // made `/dev/null` a regular file, and every later reader of it got what the last writer
    // had left there (cargo's own rustc probe among them).
    use std::os::unix::fs::FileTypeExt;
    let null = std::path::Path::new("/dev/null");
    let is_device = || {
        std::fs::metadata(null)
            .map(|m| m.file_type().is_char_device())
            .unwrap_or(false)
    };
    if !is_device() {
        return;
    }
    let (code, _, err) = run(&[&"features", &sample("b9_training.ply"), &"-o", &null, &"-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(is_device(), "the output made /dev/null a regular file");
    let out = tempdir("device").join("out.ply");
    let (code, _, err) = run(&[
        &"features",
        &sample("b9_training.ply"),
        &"-o",
        &out,
        &"--report",
        &null,
        &"-q",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(is_device(), "the report made /dev/null a regular file");
}

#[test]
fn output_is_byte_identical_for_one_and_two_threads() {
    let dir = tempdir("threads");
    let input = sample("armadillo.ply");
    let (a, b) = (dir.join("a.ply"), dir.join("b.ply"));
    for (t, out) in [("1", &a), ("2", &b)] {
        let (code, _, err) = run(&[
            &"features",
            &input,
            &"-o",
            out,
            &"--graph",
            &"knn",
            &"--threads",
            &t,
            &"-q",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

#[test]
fn info_describes_a_file() {
    let (code, out, err) = run(&[&"info", &sample("autzen_trim.laz")]);
    assert_eq!(code, 0, "{err}");
    for needle in [
        "laz",
        "110000",
        "point format    3",
        "classification",
        "median spacing",
        "crs",
    ] {
        assert!(out.contains(needle), "{out} lacks {needle}");
    }
    let (code, out, _) = run(&[&"info", &sample("b9_training.ply"), &"--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["points"], 22300);
}

#[test]
fn report_has_counts_graph_and_timings() {
    let dir = tempdir("report");
    let out = dir.join("o.ply");
    let report = dir.join("r.json");
    let (code, _, err) = run(&[
        &"features",
        &sample("b9_training.ply"),
        &"-o",
        &out,
        &"--k",
        &"16",
        &"--report",
        &report,
        &"-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(v["input_points"], 22300);
    assert_eq!(v["parameters"]["k"], 16);
    assert!(v["graph"]["edges"].as_u64().unwrap() > 22300 * 8);
    assert!(v["graph"]["degree_min"].as_u64().unwrap() >= 16);
    assert!(v["timings"].as_array().unwrap().len() >= 4);
    assert!(v["peak_rss_bytes"].as_u64().unwrap() > 0);
    // The PLY records how it was made.
    let text = std::fs::read(&out).unwrap();
    let head = String::from_utf8_lossy(&text[..2000]);
    assert!(
        head.contains("comment hagg") && head.contains("k=16"),
        "{head}"
    );
}

/// The `part` property `hagg generate` writes for a scene.
fn part_of(cloud: &hagg::cloud::PointCloud) -> Vec<i32> {
    use hagg::cloud::{Column, Source, Values};
    let Source::Ply(ply) = &cloud.source else {
        panic!("not a PLY source")
    };
    let vertex = &ply.elements[ply.vertex.expect("a vertex element")];
    match &vertex.property("part").expect("a part property").values {
        Values::Scalar(Column::I32(v)) => v.clone(),
        other => panic!("part is {other:?}"),
    }
}

#[test]
fn generate_writes_scenes_with_ground_truth_and_falloff() {
    let dir = tempdir("gen-scene");
    let part_and_x = |args: &[&str]| -> (Vec<i32>, Vec<f32>) {
        let out = dir.join("scene.ply");
        let mut all: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"generate"];
        for a in args {
            all.push(a);
        }
        all.push(&"-o");
        all.push(&out);
        let (code, _, err) = run(&all);
        assert_eq!(code, 0, "{err}");
        let cloud = hagg::io::read(&out).unwrap();
        (part_of(&cloud), cloud.xyz.iter().map(|p| p[0]).collect())
    };
    let (uniform, x_uniform) = part_and_x(&["eight-parts", "-n", "20000", "--noise", "0.001"]);
    let mut ids = uniform.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids, (0..8).collect::<Vec<i32>>());
    assert!(
        (19_000..=21_000).contains(&uniform.len()),
        "{}",
        uniform.len()
    );
    // Falloff: the sensor is beyond the −x end, so the near half holds more of the points.
    let (falloff, x_falloff) = part_and_x(&["eight-parts", "-n", "20000", "--falloff", "10"]);
    assert!(
        (18_000..=22_000).contains(&falloff.len()),
        "{}",
        falloff.len()
    );
    let near = |x: &[f32]| {
        let mid = x.iter().fold(f32::INFINITY, |a, &b| a.min(b))
            + 0.5
                * (x.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b))
                    - x.iter().fold(f32::INFINITY, |a, &b| a.min(b)));
        x.iter().filter(|&&v| v < mid).count() as f64 / x.len() as f64
    };
    assert!(
        near(&x_falloff) > near(&x_uniform) + 0.1,
        "near half: {} with falloff, {} uniform",
        near(&x_falloff),
        near(&x_uniform)
    );
    // A layout is the same arrangement whatever seed samples it: 7 parts, same extent.
    let (a, xa) = part_and_x(&["layout", "--layout", "3", "-n", "20000", "--seed", "1"]);
    let (_, xb) = part_and_x(&["layout", "--layout", "3", "-n", "20000", "--seed", "2"]);
    assert_eq!(a.iter().max(), Some(&6));
    let span = |x: &[f32]| x.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
    assert!((span(&xa) - span(&xb)).abs() < 0.05);
    fails_with(
        &[
            &"generate",
            &"snowman",
            &"--falloff",
            &"0.5",
            &"-o",
            &dir.join("x.ply"),
        ],
        &["--falloff", "0.5"],
    );
}

#[test]
fn score_counts_normals_inside_out_against_generated_true_normals() {
    let dir = tempdir("score-normals");
    let (truth, bare, feat) = (
        dir.join("truth.ply"),
        dir.join("bare.ply"),
        dir.join("f.ply"),
    );
    let scene = [
        "generate",
        "sphere-on-cube",
        "-n",
        "20000",
        "--seed",
        "3",
        "-q",
    ];
    for (file, extra) in [(&truth, Some("--normals")), (&bare, None)] {
        let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = scene.iter().map(|a| a as _).collect();
        args.extend([&"-o" as &dyn AsRef<std::ffi::OsStr>, file]);
        if let Some(e) = &extra {
            args.push(e);
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = run(&[&"features", &bare, &"-o", &feat, &"-q"]);
    assert_eq!(code, 0, "{err}");
    let normals = |input: &std::path::Path| -> serde_json::Value {
        let (code, out, err) = run(&[
            &"score",
            &input,
            &"--truth",
            &truth,
            &"--truth-property",
            &"part",
            &"--property",
            &"part",
            &"--normals",
            &"--json",
        ]);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()["normals"].clone()
    };
    // The truth against itself: nothing inside out, no angle.
    let own = normals(&truth);
    assert_eq!(own["inside_out"], 0);
    assert_eq!(own["median_line_angle_degrees"], 0.0);
    // The propagated normals: almost all outward (the sphere's cap at the contact is the known
    // exception), a fraction of a degree to a few off as lines, both parts listed.
    let f = normals(&feat);
    let points = own["compared"].as_u64().unwrap();
    assert_eq!(f["compared"].as_u64().unwrap(), points);
    assert!(f["share_inside_out"].as_f64().unwrap() < 0.05, "{f}");
    assert!(
        f["median_line_angle_degrees"].as_f64().unwrap() < 5.0,
        "{f}"
    );
    assert_eq!(f["parts"].as_array().unwrap().len(), 2, "{f}");
    // A file without normals is refused, naming it.
    fails_with(
        &[
            &"score",
            &bare,
            &"--truth",
            &truth,
            &"--truth-property",
            &"part",
            &"--property",
            &"part",
            &"--normals",
        ],
        &["bare.ply", "no normals"],
    );
}

#[test]
fn generate_rotates_a_scene_about_z_keeping_its_truth() {
    let dir = tempdir("gen-rotate");
    let load = |rotate: &str| {
        let out = dir.join(format!("scene-{rotate}.ply"));
        let (code, _, err) = run(&[
            &"generate",
            &"layout",
            &"-n",
            &"5000",
            &"--noise",
            &"0.001",
            &"--rotate",
            &rotate,
            &"--normals",
            &"-o",
            &out,
        ]);
        assert_eq!(code, 0, "{err}");
        let cloud = hagg::io::read(&out).unwrap();
        let xyz: Vec<[f64; 3]> = cloud
            .xyz
            .iter()
            .map(|p| std::array::from_fn(|a| cloud.origin[a] + p[a] as f64))
            .collect();
        (part_of(&cloud), xyz, cloud.normals.expect("normals"))
    };
    let (part, xyz, n) = load("0");
    let (part_r, xyz_r, n_r) = load("90");
    // The same points in the same order, a quarter turn about z: (x, y, z) → (−y, x, z).
    assert_eq!(part, part_r);
    for i in 0..xyz.len() {
        let (p, q) = (xyz[i], xyz_r[i]);
        assert!(
            (q[0] + p[1]).abs() < 1e-5 && (q[1] - p[0]).abs() < 1e-5 && (q[2] - p[2]).abs() < 1e-6,
            "point {i}: {p:?} → {q:?}"
        );
        let (m, r) = (n[i], n_r[i]);
        assert!(
            (r[0] + m[1]).abs() < 1e-6 && (r[1] - m[0]).abs() < 1e-6,
            "normal {i}"
        );
    }
    fails_with(
        &[
            &"generate",
            &"plane",
            &"--rotate",
            &"inf",
            &"-o",
            &dir.join("x.ply"),
        ],
        &["--rotate", "finite"],
    );
}
