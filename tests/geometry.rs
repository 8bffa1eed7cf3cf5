//! Acceptance of the geometry estimators on surfaces with known answers (ALGORITHM.md §10 test 4).

use hagg::geometry::edge_convexity;
use hagg::pipeline::{features, FeaturesConfig, GraphMode, NoProgress};
use hagg::synthetic::{sample, to_cloud, Order, Shape};

fn config(k: usize, geom_k: usize) -> FeaturesConfig {
    FeaturesConfig {
        k,
        geom_k,
        geom_k_auto: false,
        graph: GraphMode::Knn,
        // The estimator's own signs (the pipeline orients by default).
        orient: false,
        ..Default::default()
    }
}

/// The median |H| over the points.
fn median_abs_curvature(f: &hagg::pipeline::Features) -> f64 {
    let h: Vec<f64> = f
        .geometry
        .curvature
        .iter()
        .map(|&c| c.abs() as f64)
        .collect();
    super::common::median(&h)
}

/// Absolute |H|·R and normal errors (degrees) on the unit sphere, sorted order.
fn sphere_stats(
    geom_k: usize,
    with_normals: bool,
) -> (Vec<f64>, Vec<f64>, f64, hagg::pipeline::Features) {
    let s = sample(Shape::Sphere, 100_000, 0.0, Order::Shuffled, 11);
    let cloud = to_cloud(&s, with_normals);
    let f = features(&cloud, &config(20, geom_k), &NoProgress);
    let mut h = Vec::new();
    let mut err = Vec::new();
    let mut convex = 0usize;
    for (sorted, &i) in f.order.iter().enumerate() {
        let truth = s.normals[i as usize];
        let n = f.geometry.normals[sorted];
        let c = (n[0] as f64 * truth[0] + n[1] as f64 * truth[1] + n[2] as f64 * truth[2]).abs();
        err.push(c.min(1.0).acos().to_degrees());
        h.push(f.geometry.curvature[sorted].abs() as f64);
        convex += f.geometry.convex(sorted) as usize;
    }
    (h, err, convex as f64 / f.order.len() as f64, f)
}

#[test]
fn sphere_curvature_and_normals() {
    for geom_k in [20, 40] {
        let (h, err, convex, _) = sphere_stats(geom_k, true);
        let m = super::common::median(&h);
        assert!(
            (0.9..=1.1).contains(&m),
            "geom_k {geom_k}: median |H|R = {m}"
        );
        let p95 = super::common::quantile(&err, 0.95);
        assert!(
            p95 < 1.0,
            "geom_k {geom_k}: 95th percentile normal error {p95}°"
        );
        assert!(
            convex >= 0.99,
            "geom_k {geom_k}: {convex} convex with outward normals"
        );
    }
}

#[test]
fn propagated_normals_point_out_of_closed_surfaces() {
    // A sphere and a bumpy sphere 3 apart, no input normals: each connected piece is oriented
    // along its spanning tree, then turned to point away from its centre.
    let s = sample(Shape::Sphere, 30_000, 0.0, Order::Shuffled, 4);
    let b = sample(Shape::BumpySphere, 60_000, 0.001, Order::Shuffled, 5);
    let mut xyz = s.xyz.clone();
    xyz.extend(b.xyz.iter().map(|p| [p[0] + 3.0, p[1], p[2]]));
    let mut truth = s.normals.clone();
    truth.extend(b.normals.iter().copied());
    let both = hagg::synthetic::Sample {
        xyz,
        normals: truth.clone(),
    };
    let cloud = to_cloud(&both, false);
    let propagate = FeaturesConfig {
        orient: true,
        ..Default::default()
    };
    let f = features(&cloud, &propagate, &NoProgress);
    assert_eq!(f.report.normal_orientation, "propagated");
    let (mut outward, mut convex) = (0usize, 0usize);
    for (sorted, &i) in f.order.iter().enumerate() {
        let (n, t) = (f.geometry.normals[sorted], truth[i as usize]);
        outward += (n[0] as f64 * t[0] + n[1] as f64 * t[1] + n[2] as f64 * t[2] > 0.0) as usize;
        convex += (i < 30_000 && f.geometry.convex(sorted)) as usize;
    }
    let m = f.order.len();
    assert!(
        outward as f64 >= 0.999 * m as f64,
        "{outward} of {m} normals outward"
    );
    assert!(
        convex >= 29_900,
        "{convex} of the sphere's 30000 points convex"
    );
    let unoriented = FeaturesConfig {
        orient: false,
        ..Default::default()
    };
    let f = features(&cloud, &unoriented, &NoProgress);
    assert_eq!(f.report.normal_orientation, "unoriented");
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    assert_eq!(f.report.normal_orientation, "propagated");
}

#[test]
fn propagated_normals_point_out_of_objects_touching_tangentially() {
    // The sphere rests on the cube: a spanning tree alone crosses the contact with the normals
    // agreeing and turns the sphere inside out (0.14% of its normals outward, measured). The
    // anchors from the enclosed volumes orient both: 99.95% of the cube's normals and 93.8% of
    // the sphere's outward, the rest on the sphere's cap within 0.13 of the contact.
    let parts = hagg::synthetic::sphere_on_cube();
    let scene = hagg::synthetic::scene(&parts, 40_000, 0.0, 3);
    let cloud = to_cloud(&scene.sample, false);
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    assert_eq!(f.report.normal_orientation, "propagated");
    let mut outward = [0usize; 2];
    let mut total = [0usize; 2];
    for (sorted, &i) in f.order.iter().enumerate() {
        let (n, t) = (f.geometry.normals[sorted], scene.sample.normals[i as usize]);
        let part = scene.labels[i as usize] as usize;
        total[part] += 1;
        outward[part] +=
            (n[0] as f64 * t[0] + n[1] as f64 * t[1] + n[2] as f64 * t[2] > 0.0) as usize;
    }
    for (part, share) in [(0, 0.99), (1, 0.9)] {
        assert!(
            outward[part] as f64 >= share * total[part] as f64,
            "part {part}: {} of {} normals outward",
            outward[part],
            total[part]
        );
    }
}

#[test]
fn inside_out_sphere_is_concave() {
    let mut s = sample(Shape::Sphere, 20_000, 0.0, Order::Shuffled, 5);
    for n in &mut s.normals {
        *n = [-n[0], -n[1], -n[2]];
    }
    let f = features(&to_cloud(&s, true), &config(20, 40), &NoProgress);
    let concave = (0..f.order.len())
        .filter(|&i| !f.geometry.convex(i))
        .count();
    assert!(concave as f64 >= 0.99 * f.order.len() as f64, "{concave}");
}

#[test]
fn orientation_free_convexity_on_unoriented_sphere() {
    let (_, _, _, f) = sphere_stats(40, false);
    assert_eq!(f.report.normal_orientation, "unoriented");
    let g = &f.geometry;
    let (mut same, mut total) = (0usize, 0usize);
    for i in 0..f.graph.len() {
        for &j in f.graph.neighbors(i) {
            let j = j as usize;
            let (s, _) = edge_convexity(g.normals[i], g.curvature[i], g.normals[j], g.curvature[j]);
            same += s as usize;
            total += 1;
        }
    }
    assert!(
        same as f64 >= 0.99 * total as f64,
        "{same} of {total} edges same-convexity"
    );
}

#[test]
fn plane_has_no_curvature() {
    let s = sample(Shape::Plane, 50_000, 0.0, Order::Shuffled, 3);
    let f = features(&to_cloud(&s, false), &config(20, 40), &NoProgress);
    let diag = 8f64.sqrt();
    let h: Vec<f64> = f
        .geometry
        .curvature
        .iter()
        .map(|&c| c.abs() as f64 * diag)
        .collect();
    let m = super::common::median(&h);
    assert!(m < 0.05, "median |H|·diag = {m}");
    let tilted = f
        .geometry
        .normals
        .iter()
        .filter(|n| n[2].abs() < 0.9999)
        .count();
    assert!(
        tilted < f.order.len() / 100,
        "{tilted} normals off the plane's"
    );
}

#[test]
fn noisy_sphere_is_reported_at_both_neighbourhoods() {
    // Noise σ = 0.1 × mean spacing (≈ 0.011 at 100k points on the unit sphere). Not an
    // acceptance bound: point-level noise dominates H here (2σ/ρ̄² ≈ 1.4 at k_geom 40), which is
    // ALGORITHM.md §13's open problem; this guards that the larger neighbourhood stays the more
    // robust one (§10.4 asks for the noisy case to be reported at k_geom too).
    let s = sample(Shape::Sphere, 100_000, 0.0011, Order::Shuffled, 9);
    let cloud = to_cloud(&s, true);
    let med = |geom_k| median_abs_curvature(&features(&cloud, &config(20, geom_k), &NoProgress));
    let (m20, m40) = (med(20), med(40));
    eprintln!("noisy sphere, median |H|·R: k_geom 20 → {m20:.3}, 40 → {m40:.3}");
    assert!(
        (m40 - 1.0).abs() < (m20 - 1.0).abs(),
        "k_geom 20: {m20}, 40: {m40}"
    );
}

/// The automatic scale of `n` points on the plane [-1, 1]² (area 4, so h̄² ≈ 4 / N) with noise
/// σ along z, for a feature radius of 1.
fn plane_scale(n: usize, noise: f64) -> hagg::pipeline::ScaleReport {
    let cloud = to_cloud(&sample(Shape::Plane, n, noise, Order::Shuffled, 5), false);
    let config = FeaturesConfig {
        geom_k_auto: true,
        feature_radius: Some(1.0),
        graph: GraphMode::Knn,
        ..Default::default()
    };
    let f = features(&cloud, &config, &NoProgress);
    let s = f.report.scale.expect("a scale report");
    assert_eq!(f.report.geom_k, s.geom_k);
    s
}

#[test]
fn noise_wider_than_the_twenty_nearest_is_measured_over_more_neighbours() {
    // σ 0.006: at 10,000 points the 20 nearest reach about 0.05, eight σ; at 160,000 about
    // 0.013, two σ, and a plane fitted to so few follows the noise.
    let (sparse, dense) = (plane_scale(10_000, 0.006), plane_scale(160_000, 0.006));
    eprintln!(
        "σ̂ {:.5} over {} then {:.5} over {}",
        sparse.noise, sparse.noise_k, dense.noise, dense.noise_k
    );
    assert_eq!(sparse.noise_k, 20);
    assert!(dense.noise_k > 20, "σ̂ over the {} nearest", dense.noise_k);
    for s in [sparse, dense] {
        assert!((0.8..1.1).contains(&(s.noise / 0.006)), "σ̂ {}", s.noise);
    }
}

#[test]
fn data_driven_geom_k_measures_noise_and_spacing() {
    let auto = plane_scale;
    let a = auto(40_000, 0.002);
    // The plane fit's rms residual is σ·√(18/21) on average; its median a little less.
    assert!((0.7..1.1).contains(&(a.noise / 0.002)), "σ̂ {}", a.noise);
    assert!(
        (0.7..1.4).contains(&(a.area_per_point / (4.0 / 40_000.0))),
        "h̄² {}",
        a.area_per_point
    );
    // Four times the density: about four times the neighbours; the clamp holds at both ends.
    let b = auto(160_000, 0.002);
    assert!(
        (3.0..5.0).contains(&(b.rule / a.rule)),
        "{} then {}",
        a.rule,
        b.rule
    );
    let cap = 20..=hagg::pipeline::GEOM_K_MAX;
    assert!(cap.contains(&a.geom_k) && cap.contains(&b.geom_k));
    let flat = auto(40_000, 0.0);
    assert_eq!(flat.geom_k, 20);
    // Above 40 neighbours the neighbourhood is ⌈√(k_geom / 20)⌉ hops of the graph.
    assert_eq!(
        (flat.hops, a.hops),
        (0, 2),
        "k_geom {} → {} hops",
        a.geom_k,
        a.hops
    );
    // The rule asks for about 214 there: four hops (three under the cap of 160 until 2026-12-21).
    assert_eq!(b.hops, 4, "k_geom {} → {} hops", b.geom_k, b.hops);
    assert_eq!((a.noise_k, b.noise_k), (20, 20));
}

/// |H|·R, normal errors (degrees) and the convex fraction on the unit sphere of `noise`, with
/// the geometry of `hops` hops of the 20-NN graph.
fn sphere_by_hops(noise: f64, hops: usize) -> (f64, f64, f64) {
    let s = sample(Shape::Sphere, 100_000, noise, Order::Shuffled, 11);
    let cloud = to_cloud(&s, true);
    let f = features(&cloud, &config(20, 20), &NoProgress);
    let input = cloud.normals.as_ref().expect("normals");
    let orient: Vec<[f32; 3]> = f.order.iter().map(|&i| input[i as usize]).collect();
    let (normals, curvature) =
        hagg::geometry::points::from_graph_hops(&f.xyz, &f.graph, hops, Some(&orient));
    let (mut h, mut err, mut convex) = (Vec::new(), Vec::new(), 0usize);
    for (sorted, &i) in f.order.iter().enumerate() {
        let t = s.normals[i as usize];
        let n = normals[sorted];
        let c = n[0] as f64 * t[0] + n[1] as f64 * t[1] + n[2] as f64 * t[2];
        err.push(c.abs().min(1.0).acos().to_degrees());
        h.push(curvature[sorted].abs() as f64);
        convex += (curvature[sorted] >= 0.0) as usize;
    }
    (
        super::common::median(&h),
        super::common::quantile(&err, 0.95),
        convex as f64 / f.order.len() as f64,
    )
}

#[test]
fn graph_hop_geometry_measures_the_sphere() {
    for hops in [1, 2, 3] {
        let (h, p95, convex) = sphere_by_hops(0.0, hops);
        assert!((0.9..=1.1).contains(&h), "{hops} hops: median |H|R = {h}");
        assert!(
            p95 < 1.0,
            "{hops} hops: 95th percentile normal error {p95}°"
        );
        assert!(convex >= 0.99, "{hops} hops: {convex} convex");
    }
    // Noise σ = 0.1 × the spacing, as in `noisy_sphere_is_reported_at_both_neighbourhoods`:
    // two hops (about 80 points, the nearer weighted more) are nearer 1/R than 40 neighbours.
    let (hop2, _, _) = sphere_by_hops(0.0011, 2);
    let s = sample(Shape::Sphere, 100_000, 0.0011, Order::Shuffled, 11);
    let knn40 = median_abs_curvature(&features(&to_cloud(&s, true), &config(20, 40), &NoProgress));
    eprintln!("noisy sphere, median |H|·R: k_geom 40 → {knn40:.3}, 2 hops → {hop2:.3}");
    assert!(
        (hop2 - 1.0).abs() < (knn40 - 1.0).abs(),
        "2 hops {hop2}, k_geom 40 {knn40}"
    );
}

#[test]
fn a_thin_slabs_two_faces_point_away_from_each_other() {
    // A slab 2 × 2 × 0.05, too thin for an enclosed voxel (no anchors): the spanning tree alone
    // orients it. Its k-NN graph joins the top face to the bottom one straight through the slab,
    // with the normals parallel, so a tree that compares normals directly takes those steps first
    // and turns the bottom face the top's way. Where a neighbour lies off the point's tangent
    // plane the tree compares it with the normal reflected in the plane across the step
    // (König and Gumhold 2009), and takes such steps after the plain ones.
    let parts = [hagg::synthetic::Primitive::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [2.0, 2.0, 0.05],
    }];
    let scene = hagg::synthetic::scene(&parts, 30_000, 0.0005, 1);
    let cloud = to_cloud(&scene.sample, false);
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    assert_eq!(f.report.normal_orientation, "propagated");
    let (mut outward, mut faces) = (0usize, 0usize);
    for (sorted, &i) in f.order.iter().enumerate() {
        let t = scene.sample.normals[i as usize];
        if t[2].abs() < 0.9 {
            continue;
        }
        let n = f.geometry.normals[sorted];
        faces += 1;
        outward += (n[0] as f64 * t[0] + n[1] as f64 * t[1] + n[2] as f64 * t[2] > 0.0) as usize;
    }
    assert!(
        outward as f64 >= 0.98 * faces as f64,
        "{outward} of the faces' {faces} normals outward"
    );
}
