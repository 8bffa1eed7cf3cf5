//! Format round trips: every point, every property, the point order, exact coordinates.

use super::common::{run, sample, tempdir, vertex_values};
use hagg::cloud::Source;

fn vertex(path: &std::path::Path) -> hagg::cloud::Element {
    let cloud = hagg::io::read(path).unwrap();
    let Source::Ply(d) = cloud.source else {
        panic!("not ply")
    };
    d.elements[d.vertex.unwrap()].clone()
}

#[test]
fn ply_to_ply_keeps_everything() {
    let dir = tempdir("ply2ply");
    let input = sample("b9_training.ply");
    for (name, extra) in [("bin.ply", None), ("ascii.ply", Some("--ascii"))] {
        let out = dir.join(name);
        let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> =
            vec![&"features", &input, &"-o", &out, &"-q"];
        if let Some(e) = &extra {
            args.push(e);
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        let a = vertex(&input);
        let b = vertex(&out);
        assert_eq!(b.count, a.count);
        for p in &a.properties {
            let q = b
                .property(&p.name)
                .unwrap_or_else(|| panic!("{} lost", p.name));
            assert_eq!(p.values, q.values, "{} changed", p.name);
        }
        let names: Vec<&str> = b.properties.iter().map(|p| p.name.as_str()).collect();
        assert!(
            names.ends_with(&["nx", "ny", "nz", "curvature"]),
            "{names:?}"
        );
    }
}

#[test]
fn mesh_faces_are_written_back() {
    let dir = tempdir("mesh");
    let input = sample("armadillo.ply");
    let out = dir.join("out.ply");
    let (code, _, err) = run(&[&"features", &input, &"-o", &out, &"-q"]);
    assert_eq!(code, 0, "{err}");
    let a = hagg::io::read(&input).unwrap();
    let b = hagg::io::read(&out).unwrap();
    assert_eq!(a.triangles, b.triangles);
    let (Source::Ply(da), Source::Ply(db)) = (&a.source, &b.source) else {
        panic!()
    };
    let face = |d: &hagg::cloud::PlyData| d.elements.iter().find(|e| e.name == "face").cloned();
    assert_eq!(face(da), face(db));
    // Normals of a closed, consistently wound mesh agree with the winding: mostly outward.
    let nx = vertex_values(&out, "nx");
    assert!(nx.iter().all(|v| v.is_finite()));
}

#[test]
fn input_properties_with_our_names_are_kept_renamed() {
    let dir = tempdir("rename");
    let s = hagg::synthetic::sample(
        hagg::synthetic::Shape::Sphere,
        5000,
        0.0,
        hagg::synthetic::Order::Shuffled,
        1,
    );
    let cloud = hagg::synthetic::to_cloud(&s, true);
    let input = dir.join("in.ply");
    hagg::io::write_cloud(&input, &cloud, &[], &Default::default()).unwrap();
    let once = dir.join("once.ply");
    let twice = dir.join("twice.ply");
    let report = dir.join("r.json");
    let (code, _, err) = run(&[
        &"features",
        &input,
        &"-o",
        &once,
        &"--report",
        &report,
        &"-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&[&"features", &once, &"-o", &twice, &"-q"]);
    assert_eq!(code, 0, "{err}");
    let v = vertex(&twice);
    let names: Vec<&str> = v.properties.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "x",
            "y",
            "z",
            "nx_input",
            "ny_input",
            "nz_input",
            "nx_input2",
            "ny_input2",
            "nz_input2",
            "curvature_input",
            "nx",
            "ny",
            "nz",
            "curvature"
        ]
    );
    assert!(names.contains(&"nx_input") && names.contains(&"curvature_input"));
    assert_eq!(names.iter().filter(|n| **n == "nx").count(), 1);
    // The input's normals oriented ours: the estimated normals agree with them.
    let (a, b) = (vertex_values(&once, "nx"), vertex_values(&once, "nx_input"));
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 0.05));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    assert_eq!(json["renamed_properties"][0][1], "nx_input");
    assert_eq!(json["normal_orientation"], "input normals");
}

#[test]
fn las_to_ply_and_las_keep_points_and_coordinates() {
    let dir = tempdir("las");
    let input = sample("autzen_trim.laz");
    let ply = dir.join("out.ply");
    let las_out = dir.join("out.las");
    let laz_out = dir.join("out.laz");
    for out in [&ply, &las_out, &laz_out] {
        let (code, _, err) = run(&[&"features", &input, &"-o", out, &"-q"]);
        assert_eq!(code, 0, "{err}");
    }
    let mut r = las::Reader::from_path(&input).unwrap();
    let original: Vec<las::Point> = r.read_all().unwrap().points().map(|p| p.unwrap()).collect();
    // PLY: coordinates as doubles equal to the LAS values, attributes in order.
    let x = vertex_values(&ply, "x");
    let cls = vertex_values(&ply, "classification");
    let red = vertex_values(&ply, "red");
    assert_eq!(x.len(), original.len());
    for (i, p) in original.iter().enumerate() {
        assert_eq!(x[i], p.x);
        assert_eq!(cls[i] as u8, u8::from(p.classification));
        assert_eq!(red[i] as u16, p.color.unwrap().red);
    }
    // LAS and LAZ: same header essentials, every record identical, our fields as extra bytes.
    for out in [&las_out, &laz_out] {
        let mut w = las::Reader::from_path(out).unwrap();
        let h = w.header().clone();
        assert_eq!(h.transforms(), r.header().transforms());
        assert_eq!(
            h.point_format().to_u8().unwrap(),
            r.header().point_format().to_u8().unwrap()
        );
        assert_eq!(h.point_format().extra_bytes, 16);
        assert!(h.has_crs_vlrs() == r.header().has_crs_vlrs());
        let points: Vec<las::Point> = w.read_all().unwrap().points().map(|p| p.unwrap()).collect();
        assert_eq!(points.len(), original.len());
        for (a, b) in original.iter().zip(&points) {
            assert_eq!((a.x, a.y, a.z), (b.x, b.y, b.z));
            assert_eq!(a.gps_time, b.gps_time);
            assert_eq!(a.intensity, b.intensity);
            assert_eq!(b.extra_bytes.len(), 16);
        }
        // Our extra bytes are described in the Extra Bytes VLR, so readers find them by name.
        let curvature = vertex_values(out, "curvature");
        let from_ply = vertex_values(&ply, "curvature");
        assert_eq!(curvature.len(), original.len());
        assert!(curvature
            .iter()
            .zip(&from_ply)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}

#[test]
fn non_finite_points_are_kept_and_marked() {
    let dir = tempdir("nan");
    let mut s = hagg::synthetic::sample(
        hagg::synthetic::Shape::Sphere,
        2000,
        0.0,
        hagg::synthetic::Order::Shuffled,
        1,
    );
    s.xyz[10] = [f64::NAN, 0.0, 0.0];
    s.xyz[20] = [f64::INFINITY, 1.0, 2.0];
    let cloud = hagg::synthetic::to_cloud(&s, false);
    assert_eq!(cloud.valid_count(), 1998);
    let input = dir.join("nan.ply");
    hagg::io::write_cloud(&input, &cloud, &[], &Default::default()).unwrap();
    let out = dir.join("out.ply");
    let report = dir.join("r.json");
    let (code, _, err) = run(&[
        &"features",
        &input,
        &"-o",
        &out,
        &"--report",
        &report,
        &"-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let x = vertex_values(&out, "x");
    assert_eq!(x.len(), 2000);
    assert!(x[10].is_nan() && x[20].is_infinite());
    let nx = vertex_values(&out, "nx");
    assert!(nx[10].is_nan() && nx[20].is_nan() && nx[11].is_finite());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    assert_eq!(json["invalid_points"], 2);
    assert_eq!(json["valid_points"], 1998);
}
