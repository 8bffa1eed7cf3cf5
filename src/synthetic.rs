//! Seeded synthetic surfaces with known geometry, for tests, benchmarks and quality sweeps.
//!
//! Every generator is a pure function of its parameters and seed (SplitMix64), so a figure
//! measured on "sphere, 1M points, seed 7" can be reproduced anywhere.

use crate::cloud::{Column, Element, PlyData, PlyEncoding, PointCloud, Property, Source, Values};

/// SplitMix64: small, fast, and good enough for sampling surfaces.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// Uniform below `n`.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// Which surface to sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// The unit sphere (radius 1) centred at the origin.
    Sphere,
    /// The square [-1, 1]² in the plane z = 0.
    Plane,
    /// A unit sphere with smooth bumps of height 0.1 (ALGORITHM.md §10 test 5).
    BumpySphere,
}

/// How the generated points are ordered in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Randomly permuted (the hard case for caches).
    Shuffled,
    /// Sorted along the Morton curve.
    Morton,
}

/// Sampled points with their exact normals.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Positions.
    pub xyz: Vec<[f64; 3]>,
    /// Unit normals of the noise-free surface (outward for spheres, +z for the plane).
    pub normals: Vec<[f64; 3]>,
}

fn bump(p: [f64; 3]) -> f64 {
    0.1 * (5.0 * p[0]).sin() * (5.0 * p[1]).sin() * (5.0 * p[2]).sin()
}

/// Samples `n` points uniformly on `shape`, moved along the normal by Gaussian noise of standard
/// deviation `noise` (absolute units), in `order`.
pub fn sample(shape: Shape, n: usize, noise: f64, order: Order, seed: u64) -> Sample {
    let mut rng = Rng::new(seed);
    let mut xyz = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for _ in 0..n {
        let (p, nrm) = match shape {
            Shape::Plane => {
                let p = [rng.uniform() * 2.0 - 1.0, rng.uniform() * 2.0 - 1.0, 0.0];
                (p, [0.0, 0.0, 1.0])
            }
            Shape::Sphere | Shape::BumpySphere => {
                let z = rng.uniform() * 2.0 - 1.0;
                let phi = rng.uniform() * std::f64::consts::TAU;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let u = [r * phi.cos(), r * phi.sin(), z];
                let s = if shape == Shape::BumpySphere {
                    1.0 + bump(u)
                } else {
                    1.0
                };
                ([u[0] * s, u[1] * s, u[2] * s], u)
            }
        };
        let e = noise * rng.normal();
        xyz.push([p[0] + e * nrm[0], p[1] + e * nrm[1], p[2] + e * nrm[2]]);
        normals.push(nrm);
    }
    let perm: Vec<usize> = match order {
        Order::Shuffled => {
            let mut perm: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                let j = rng.below(i + 1);
                perm.swap(i, j);
            }
            perm
        }
        Order::Morton => {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for p in &xyz {
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a] as f32);
                    hi[a] = hi[a].max(p[a] as f32);
                }
            }
            let ext = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max);
            let inv = if ext > 0.0 { 1.0 / ext } else { 0.0 };
            let mut keyed: Vec<(u64, usize)> = xyz
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let q = [p[0] as f32, p[1] as f32, p[2] as f32];
                    (crate::math::morton(q, lo, inv), i)
                })
                .collect();
            keyed.sort_unstable();
            keyed.into_iter().map(|(_, i)| i).collect()
        }
    };
    Sample {
        xyz: perm.iter().map(|&i| xyz[i]).collect(),
        normals: perm.iter().map(|&i| normals[i]).collect(),
    }
}

/// A PLY point cloud (`x y z` float, plus `nx ny nz` float when `with_normals`) from a sample.
pub fn to_cloud(sample: &Sample, with_normals: bool) -> PointCloud {
    let column = |name: &str, v: &[[f64; 3]], a: usize| Property {
        name: name.into(),
        values: Values::Scalar(Column::F32(v.iter().map(|p| p[a] as f32).collect())),
    };
    let mut properties: Vec<Property> = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(a, name)| column(name, &sample.xyz, a))
        .collect();
    if with_normals {
        properties.extend(
            ["nx", "ny", "nz"]
                .iter()
                .enumerate()
                .map(|(a, name)| column(name, &sample.normals, a)),
        );
    }
    let n = sample.xyz.len();
    let data = PlyData {
        encoding: PlyEncoding::BinaryLittleEndian,
        comments: vec!["hagg synthetic".into()],
        obj_infos: Vec::new(),
        elements: vec![Element {
            name: "vertex".into(),
            count: n,
            properties,
        }],
        vertex: Some(0),
    };
    let placed = PointCloud::place(n, |i| {
        let p = sample.xyz[i];
        [p[0] as f32 as f64, p[1] as f32 as f64, p[2] as f32 as f64]
    });
    PointCloud {
        origin: placed.origin,
        xyz: placed.xyz,
        valid: placed.valid,
        bounds: placed.bounds,
        normals: with_normals.then(|| {
            sample
                .normals
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
                .collect()
        }),
        triangles: None,
        degenerate_faces: 0,
        source: Source::Ply(data),
    }
}
