//! Per-stage benchmarks on seeded synthetic surfaces (criterion).
//!
//! `cargo bench --bench stages` runs every stage on a 200k-point bumpy sphere in shuffled order.
//! `HAGG_BENCH_FILE=scan.ply cargo bench --bench stages` runs them on a real file instead.
//! End-to-end figures at 1M points with peak memory come from `scripts/bench.sh`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use hagg::cloud::PointCloud;
use hagg::index::KnnIndex;
use hagg::pipeline::{self, FeaturesConfig, GraphMode, NoProgress};
use hagg::synthetic::{sample, to_cloud, Order, Shape};
use std::path::PathBuf;

fn input() -> (String, PointCloud, PathBuf) {
    let dir = std::env::temp_dir().join(format!("hagg-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    match std::env::var_os("HAGG_BENCH_FILE") {
        Some(f) => {
            let path = PathBuf::from(f);
            let cloud = hagg::io::read(&path).expect("HAGG_BENCH_FILE must be readable");
            (path.display().to_string(), cloud, dir)
        }
        None => {
            let s = sample(Shape::BumpySphere, 200_000, 0.002, Order::Shuffled, 1);
            let cloud = to_cloud(&s, false);
            let path = dir.join("bumpy-200k.ply");
            hagg::io::write_cloud(&path, &cloud, &[], &Default::default()).unwrap();
            ("bumpy sphere 200k shuffled".into(), cloud, dir)
        }
    }
}

fn stages(c: &mut Criterion) {
    let (name, cloud, dir) = input();
    let n = cloud.len() as u64;
    let file = dir.join("input.ply");
    hagg::io::write_cloud(&file, &cloud, &[], &Default::default()).unwrap();
    let mut g = c.benchmark_group(format!("stages/{name}"));
    g.sample_size(10).throughput(Throughput::Elements(n));

    g.bench_function("read binary ply", |b| {
        b.iter(|| hagg::io::read(&file).unwrap())
    });
    g.bench_function("morton order", |b| {
        b.iter(|| pipeline::morton_order(&cloud))
    });

    let order = pipeline::morton_order(&cloud);
    let xyz: Vec<[f32; 3]> = order.iter().map(|&i| cloud.xyz[i as usize]).collect();
    g.bench_function("kd-tree build", |b| b.iter(|| KnnIndex::build(&xyz)));
    let index = KnnIndex::build(&xyz);
    for k in [20, 41] {
        g.bench_with_input(BenchmarkId::new("knn query", k), &k, |b, &k| {
            b.iter(|| {
                let mut total = 0usize;
                index.knn_blocks(&xyz, k, |blk| total += blk.len);
                total
            })
        });
    }
    let mut knn = vec![u32::MAX; xyz.len() * 20];
    index.knn_blocks(&xyz, 20, |blk| {
        for r in 0..blk.len {
            let (idx, _) = blk.row(r);
            let at = (blk.start + r) * 20;
            knn[at..at + idx.len()].copy_from_slice(idx);
        }
    });
    g.bench_function("symmetric union k=20", |b| {
        b.iter(|| hagg::graph::knn::symmetric_union(xyz.len(), 20, &knn))
    });
    let config = FeaturesConfig {
        graph: GraphMode::Knn,
        geom_k_auto: false,
        ..Default::default()
    };
    g.bench_function("features k=20 geom_k=40", |b| {
        b.iter(|| pipeline::features(&cloud, &config, &NoProgress))
    });
    let f = pipeline::features(&cloud, &config, &NoProgress);
    let cols = pipeline::feature_columns(&f, cloud.len());
    let out = dir.join("out.ply");
    g.bench_function("write binary ply", |b| {
        b.iter(|| hagg::io::write_cloud(&out, &cloud, &cols, &Default::default()).unwrap())
    });
    g.finish();
    let _ = std::fs::remove_dir_all(dir);
}

criterion_group!(benches, stages);
criterion_main!(benches);
