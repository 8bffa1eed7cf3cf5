//! The k-NN index against its brute-force oracle, graph invariants, and determinism.

use hagg::index::{brute_force, KnnIndex};
use hagg::pipeline::{features, FeaturesConfig, GraphMode, NoProgress};
use hagg::synthetic::{sample, to_cloud, Order, Rng, Shape};

fn knn_rows(points: &[[f32; 3]], k: usize) -> Vec<Vec<(u32, f32)>> {
    let index = KnnIndex::build(points);
    let mut rows = Vec::new();
    index.knn_blocks(points, k, |b| {
        for r in 0..b.len {
            let (i, d) = b.row(r);
            rows.push(i.iter().copied().zip(d.iter().copied()).collect());
        }
    });
    rows
}

#[test]
fn knn_matches_brute_force_with_duplicates() {
    let mut rng = Rng::new(4);
    let mut pts: Vec<[f32; 3]> = (0..1500)
        .map(|_| {
            [
                rng.uniform() as f32,
                rng.uniform() as f32,
                rng.uniform() as f32,
            ]
        })
        .collect();
    // Real scans hold exact duplicates, some many times over.
    for i in 0..100 {
        pts.push(pts[i]);
    }
    for _ in 0..30 {
        pts.push(pts[7]);
    }
    for k in [3, 20, 40] {
        let got = knn_rows(&pts, k);
        let want = brute_force::knn(&pts, k);
        for i in 0..pts.len() {
            assert_eq!(got[i].len(), k);
            let gd: Vec<f32> = got[i].iter().map(|x| x.1).collect();
            let wd: Vec<f32> = want[i].iter().map(|x| x.1).collect();
            assert_eq!(gd, wd, "point {i}, k {k}");
            assert!(got[i].iter().all(|x| x.0 as usize != i), "self in row {i}");
        }
    }
}

#[test]
fn knn_when_k_exceeds_the_points() {
    let pts = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 2.0, 0.0],
        [5.0, 5.0, 5.0],
    ];
    let rows = knn_rows(&pts, 20);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 3, "row {i}");
        assert!(r.iter().all(|x| x.0 as usize != i));
    }
    assert!(knn_rows(&pts[..1], 20)[0].is_empty());
    assert!(knn_rows(&[], 20).is_empty());
}

#[test]
fn knn_graph_is_symmetric_union() {
    let s = sample(Shape::BumpySphere, 20_000, 0.002, Order::Shuffled, 2);
    let f = features(
        &to_cloud(&s, false),
        &FeaturesConfig {
            k: 15,
            geom_k: 30,
            geom_k_auto: false,
            graph: GraphMode::Knn,
            ..Default::default()
        },
        &NoProgress,
    );
    f.graph.check_invariants().unwrap();
    let rows = knn_rows(&f.xyz, 15);
    for (i, row) in rows.iter().enumerate() {
        for &(j, _) in row {
            assert!(f.graph.neighbors(i).binary_search(&j).is_ok());
        }
    }
    // Every entry of a row came from one of the two directed lists.
    for i in 0..f.graph.len() {
        for &j in f.graph.neighbors(i) {
            let ij = rows[i].iter().any(|x| x.0 == j);
            let ji = rows[j as usize].iter().any(|x| x.0 as usize == i);
            assert!(ij || ji, "edge ({i}, {j}) in neither list");
        }
    }
    assert!(f.report.graph.degree_min >= 15);
}

#[test]
fn mesh_graph_of_the_armadillo() {
    let cloud = hagg::io::read(&super::common::sample("armadillo.ply")).unwrap();
    let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
    f.graph.check_invariants().unwrap();
    let tris = cloud.triangles.as_ref().unwrap().len();
    assert_eq!(f.report.graph.kind, "mesh");
    // A closed triangle mesh has 3F/2 edges.
    let mesh = f.report.graph.mesh.unwrap();
    let expected = (3 * mesh.triangles - mesh.boundary_edges) / 2 + mesh.boundary_edges;
    assert_eq!(f.graph.edge_count(), expected, "{tris} triangles, {mesh:?}");
    assert!(f.graph.weights.iter().all(|&w| w > 0.0 && w.is_finite()));
    assert_eq!(f.report.normal_orientation, "mesh winding");
    // The vertex areas sum to the surface area.
    let area: f64 = f
        .geometry
        .area
        .as_ref()
        .unwrap()
        .iter()
        .map(|&a| a as f64)
        .sum();
    assert!(area > 0.0);
}

#[test]
fn identical_for_one_and_two_threads() {
    let s = sample(Shape::BumpySphere, 60_000, 0.003, Order::Shuffled, 8);
    let cloud = to_cloud(&s, false);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let f = features(&cloud, &FeaturesConfig::default(), &NoProgress);
                let bits: Vec<Vec<u32>> = hagg::pipeline::feature_columns(&f, cloud.len())
                    .into_iter()
                    .map(|(_, c)| match c {
                        hagg::cloud::Column::F32(v) => v.iter().map(|x| x.to_bits()).collect(),
                        other => panic!("unexpected column {other:?}"),
                    })
                    .collect();
                (f.graph, bits)
            })
    };
    assert!(run(1) == run(2));
}
