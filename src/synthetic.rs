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

impl Sample {
    /// The points in the order `perm` gives (`perm[k]` is the k-th point's index here).
    pub fn permuted(&self, perm: &[usize]) -> Sample {
        Sample {
            xyz: perm.iter().map(|&i| self.xyz[i]).collect(),
            normals: perm.iter().map(|&i| self.normals[i]).collect(),
        }
    }
}

/// Rotates `sample` (positions and normals) about the z axis through the origin by `degrees`:
/// the same surface in another pose (`hagg generate --rotate`).
pub fn rotate_z(sample: &mut Sample, degrees: f64) {
    let (s, c) = degrees.to_radians().sin_cos();
    for p in sample.xyz.iter_mut().chain(sample.normals.iter_mut()) {
        let (x, y) = (p[0], p[1]);
        p[0] = c * x - s * y;
        p[1] = s * x + c * y;
    }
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
        Order::Morton => morton_permutation(&xyz),
    };
    Sample { xyz, normals }.permuted(&perm)
}

/// The permutation that sorts `xyz` along the Morton curve (ties by index).
pub fn morton_permutation(xyz: &[[f64; 3]]) -> Vec<usize> {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in xyz {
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

/// `scene` with its points (and labels) in the order `perm`.
pub fn permute(scene: &Scene, perm: &[usize]) -> Scene {
    Scene {
        sample: scene.sample.permuted(perm),
        labels: perm.iter().map(|&i| scene.labels[i]).collect(),
        faces: perm.iter().map(|&i| scene.faces[i]).collect(),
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

/// A solid primitive of a synthetic scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// A sphere.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius.
        radius: f64,
    },
    /// A cylinder with caps, its axis along z.
    Cylinder {
        /// Centre of the bottom cap.
        base: [f64; 3],
        /// Radius.
        radius: f64,
        /// Height.
        height: f64,
    },
    /// A torus standing upright: its axis along y.
    Torus {
        /// Centre.
        center: [f64; 3],
        /// Distance from the centre to the tube's centre line.
        major: f64,
        /// The tube's radius.
        minor: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Minimum corner.
        lo: [f64; 3],
        /// Maximum corner.
        hi: [f64; 3],
    },
}

impl Primitive {
    /// Axis-aligned bounds.
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match *self {
            Primitive::Sphere {
                center: c,
                radius: r,
            } => (
                [c[0] - r, c[1] - r, c[2] - r],
                [c[0] + r, c[1] + r, c[2] + r],
            ),
            Primitive::Box { lo, hi } => (lo, hi),
            Primitive::Cylinder {
                base: b,
                radius: r,
                height: h,
            } => ([b[0] - r, b[1] - r, b[2]], [b[0] + r, b[1] + r, b[2] + h]),
            Primitive::Torus {
                center: c,
                major,
                minor,
            } => {
                let (rr, m) = (major + minor, minor);
                (
                    [c[0] - rr, c[1] - m, c[2] - rr],
                    [c[0] + rr, c[1] + m, c[2] + rr],
                )
            }
        }
    }

    fn area(&self) -> f64 {
        match *self {
            Primitive::Sphere { radius, .. } => 4.0 * std::f64::consts::PI * radius * radius,
            Primitive::Box { lo, hi } => {
                let d = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
                2.0 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2])
            }
            Primitive::Cylinder { radius, height, .. } => {
                let pi = std::f64::consts::PI;
                2.0 * pi * radius * height + 2.0 * pi * radius * radius
            }
            Primitive::Torus { major, minor, .. } => {
                4.0 * std::f64::consts::PI * std::f64::consts::PI * major * minor
            }
        }
    }

    fn inside(&self, p: [f64; 3]) -> bool {
        match *self {
            Primitive::Sphere { center, radius } => {
                let d = [p[0] - center[0], p[1] - center[1], p[2] - center[2]];
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < radius * radius * (1.0 - 1e-9)
            }
            Primitive::Box { lo, hi } => {
                (0..3).all(|a| p[a] > lo[a] + 1e-12 && p[a] < hi[a] - 1e-12)
            }
            Primitive::Cylinder {
                base,
                radius,
                height,
            } => {
                let (dx, dy, dz) = (p[0] - base[0], p[1] - base[1], p[2] - base[2]);
                dx * dx + dy * dy < radius * radius * (1.0 - 1e-9)
                    && dz > 1e-12
                    && dz < height - 1e-12
            }
            Primitive::Torus {
                center,
                major,
                minor,
            } => {
                // Axis along y: the tube circles in the x–z plane.
                let (dx, dy, dz) = (p[0] - center[0], p[1] - center[1], p[2] - center[2]);
                let q = (dx * dx + dz * dz).sqrt() - major;
                q * q + dy * dy < minor * minor * (1.0 - 1e-9)
            }
        }
    }

    /// Which face of the primitive a surface point with outward normal `n` lies on (0–5 for a
    /// box: −x, +x, −y, +y, −z, +z; 0 side, 1 bottom, 2 top for a cylinder; 0 otherwise).
    fn face(&self, n: [f64; 3]) -> i32 {
        match *self {
            Primitive::Box { .. } => {
                let axis = (0..3)
                    .max_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
                    .unwrap_or(0);
                (2 * axis + usize::from(n[axis] > 0.0)) as i32
            }
            Primitive::Cylinder { .. } if n[2].abs() > 0.5 => 1 + i32::from(n[2] > 0.0),
            _ => 0,
        }
    }

    /// A uniform surface sample and its outward normal.
    fn sample(&self, rng: &mut Rng) -> ([f64; 3], [f64; 3]) {
        match *self {
            Primitive::Sphere { center, radius } => {
                let z = rng.uniform() * 2.0 - 1.0;
                let phi = rng.uniform() * std::f64::consts::TAU;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let u = [r * phi.cos(), r * phi.sin(), z];
                (
                    [
                        center[0] + radius * u[0],
                        center[1] + radius * u[1],
                        center[2] + radius * u[2],
                    ],
                    u,
                )
            }
            Primitive::Box { lo, hi } => {
                let d = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
                let faces = [
                    d[1] * d[2],
                    d[1] * d[2],
                    d[0] * d[2],
                    d[0] * d[2],
                    d[0] * d[1],
                    d[0] * d[1],
                ];
                let total: f64 = faces.iter().sum();
                let mut t = rng.uniform() * total;
                let mut f = 0;
                while f < 5 && t >= faces[f] {
                    t -= faces[f];
                    f += 1;
                }
                let axis = f / 2;
                let mut p = [
                    lo[0] + rng.uniform() * d[0],
                    lo[1] + rng.uniform() * d[1],
                    lo[2] + rng.uniform() * d[2],
                ];
                let mut n = [0.0; 3];
                if f % 2 == 0 {
                    p[axis] = lo[axis];
                    n[axis] = -1.0;
                } else {
                    p[axis] = hi[axis];
                    n[axis] = 1.0;
                }
                (p, n)
            }
            Primitive::Cylinder {
                base,
                radius,
                height,
            } => {
                let side = 2.0 * std::f64::consts::PI * radius * height;
                let cap = std::f64::consts::PI * radius * radius;
                let t = rng.uniform() * (side + 2.0 * cap);
                let phi = rng.uniform() * std::f64::consts::TAU;
                if t < side {
                    let n = [phi.cos(), phi.sin(), 0.0];
                    let z = rng.uniform() * height;
                    (
                        [
                            base[0] + radius * n[0],
                            base[1] + radius * n[1],
                            base[2] + z,
                        ],
                        n,
                    )
                } else {
                    // Uniform on a disc: radius ∝ √u.
                    let r = radius * rng.uniform().sqrt();
                    let top = t >= side + cap;
                    let z = if top { height } else { 0.0 };
                    (
                        [
                            base[0] + r * phi.cos(),
                            base[1] + r * phi.sin(),
                            base[2] + z,
                        ],
                        [0.0, 0.0, if top { 1.0 } else { -1.0 }],
                    )
                }
            }
            Primitive::Torus {
                center,
                major,
                minor,
            } => loop {
                // Rejection: the surface density ∝ (R + r cos θ).
                let theta = rng.uniform() * std::f64::consts::TAU;
                if rng.uniform() * (major + minor) > major + minor * theta.cos() {
                    continue;
                }
                let phi = rng.uniform() * std::f64::consts::TAU;
                let ring = [phi.cos(), phi.sin()];
                let n = [theta.cos() * ring[0], theta.sin(), theta.cos() * ring[1]];
                let p = [
                    center[0] + (major + minor * theta.cos()) * ring[0],
                    center[1] + minor * theta.sin(),
                    center[2] + (major + minor * theta.cos()) * ring[1],
                ];
                break (p, n);
            },
        }
    }
}

/// A scene with ground truth: the union surface of solid primitives, labelled by primitive.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The sampled points and their normals.
    pub sample: Sample,
    /// Ground-truth part per point (the primitive whose surface it lies on).
    pub labels: Vec<i32>,
    /// Ground-truth face per point: 8 × part + the face of the primitive it lies on (a box's six
    /// faces, a cylinder's side and two caps; a sphere or torus is one face), the planes of a
    /// piecewise-planar scene.
    pub faces: Vec<i32>,
}

/// ALGORITHM.md §10 test 1a: spheres of radius 1 at the origin and 0.6 at (0, 0, 1.3).
pub fn snowman() -> Vec<Primitive> {
    vec![
        Primitive::Sphere {
            center: [0.0; 3],
            radius: 1.0,
        },
        Primitive::Sphere {
            center: [0.0, 0.0, 1.3],
            radius: 0.6,
        },
    ]
}

/// ALGORITHM.md §10 test 1b: the cube [−1, 1]³ and a sphere of radius 1 at (0, 0, 1.6).
pub fn sphere_on_cube() -> Vec<Primitive> {
    vec![
        Primitive::Box {
            lo: [-1.0; 3],
            hi: [1.0; 3],
        },
        Primitive::Sphere {
            center: [0.0, 0.0, 1.6],
            radius: 1.0,
        },
    ]
}

/// An 8-part scene of the kind ALGORITHM.md §13 measured: a box, a sphere resting on it, an
/// upright torus standing on it, and a table (top and four thin legs) beside it.
///
/// The legs reach 0.02 into the tabletop, as [`random_layout`] sinks its parts into the slab, so
/// that no face of one part lies on a face of another. Until 2026-12-21 they ended at its
/// underside: each leg's top cap (normal up) and the disc of the underside it touched (normal
/// down) were both sampled, in the same plane (at 100k points 207 cap points and 171 underside
/// points), a surface no scanner sees. On one leg looked at (100k points, noise 0.1%, falloff 10)
/// the estimated normals there pointed up and bent its boundary convexly (+0.28), and the bend
/// test dropped it; over the issue-4 grid legs were found about as often either way (32 and 30
/// of 96).
pub fn eight_parts() -> Vec<Primitive> {
    let mut parts = vec![
        Primitive::Box {
            lo: [-1.5, -1.0, 0.0],
            hi: [1.5, 1.0, 1.0],
        },
        Primitive::Sphere {
            center: [-0.7, 0.0, 1.55],
            radius: 0.6,
        },
        Primitive::Torus {
            center: [0.8, 0.0, 1.6],
            major: 0.45,
            minor: 0.16,
        },
        Primitive::Box {
            lo: [1.9, -0.8, 0.9],
            hi: [3.5, 0.8, 1.0],
        },
    ];
    for (x, y) in [(2.0, -0.7), (3.4, -0.7), (2.0, 0.7), (3.4, 0.7)] {
        parts.push(Primitive::Cylinder {
            base: [x, y, 0.0],
            radius: 0.07,
            height: 0.92,
        });
    }
    parts
}

/// A seeded layout of touching parts: a ground slab (4 × 3 × 0.3) and one primitive per cell of a
/// 3 × 2 grid on it, each a sphere, upright cylinder, upright torus or box of random size, resting
/// on the slab and sunk into it slightly so the union is one connected surface. Part 0 is the
/// slab; parts 1–6 follow the cells.
pub fn random_layout(seed: u64) -> Vec<Primitive> {
    let mut rng = Rng::new(seed ^ 0x5eed_1a70_u64);
    let top = 0.3;
    let mut parts = vec![Primitive::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [4.0, 3.0, top],
    }];
    let (cw, ch) = (4.0 / 3.0, 3.0 / 2.0);
    let mut between = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    for cell in 0..6 {
        let (cx, cy) = (
            (cell % 3) as f64 * cw + cw / 2.0,
            (cell / 3) as f64 * ch + ch / 2.0,
        );
        let kind = (between(0.0, 4.0) as usize).min(3);
        let part = match kind {
            0 => {
                let radius = between(0.3, 0.55);
                Primitive::Sphere {
                    center: [cx, cy, top + radius - 0.06],
                    radius,
                }
            }
            1 => Primitive::Cylinder {
                base: [cx, cy, top - 0.02],
                radius: between(0.12, 0.3),
                height: between(0.6, 1.4),
            },
            2 => {
                let (major, minor) = (between(0.3, 0.45), between(0.1, 0.16));
                Primitive::Torus {
                    center: [cx, cy, top + major + minor - 0.04],
                    major,
                    minor,
                }
            }
            _ => {
                let (hx, hy, h) = (between(0.25, 0.5), between(0.25, 0.55), between(0.3, 0.9));
                Primitive::Box {
                    lo: [cx - hx, cy - hy, top - 0.02],
                    hi: [cx + hx, cy + hy, top + h],
                }
            }
        };
        parts.push(part);
    }
    parts
}

/// A seeded city block, the planar counterpart of [`random_layout`]: a ground slab (6 × 4 ×
/// 0.2) and one box building per cell of a 3 × 2 grid on it, of random footprint and height
/// (0.4–1.6), sunk into the slab slightly. Its planes are the `faces` of a scene: the slab's top
/// (with the buildings' footprints cut out), its four thin sides and bottom, and each
/// building's roof and four walls.
pub fn random_blocks(seed: u64) -> Vec<Primitive> {
    let mut rng = Rng::new(seed ^ 0xb10c_5eed_u64);
    let top = 0.2;
    let mut parts = vec![Primitive::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [6.0, 4.0, top],
    }];
    let (cw, ch) = (2.0, 2.0);
    let mut between = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    for cell in 0..6 {
        let (cx, cy) = (
            (cell % 3) as f64 * cw + cw / 2.0 + between(-0.2, 0.2),
            (cell / 3) as f64 * ch + ch / 2.0 + between(-0.2, 0.2),
        );
        let (hx, hy, h) = (between(0.35, 0.7), between(0.35, 0.7), between(0.4, 1.6));
        parts.push(Primitive::Box {
            lo: [cx - hx, cy - hy, top - 0.02],
            hi: [cx + hx, cy + hy, top + h],
        });
    }
    parts
}

/// Samples about `n` points uniformly over the union surface of `parts` (points inside another
/// part are dropped), with Gaussian noise `noise` along the normal, shuffled.
pub fn scene(parts: &[Primitive], n: usize, noise: f64, seed: u64) -> Scene {
    scene_with(parts, n, noise, 1.0, seed)
}

/// [`scene`] with LiDAR-like density falloff: a sensor beyond the scene's −x end, above it, sees
/// density falling with distance r as r^−γ, γ chosen so the nearest and farthest parts of the
/// scene differ by `falloff` (1 = uniform). About `n` points are kept either way.
pub fn scene_with(parts: &[Primitive], n: usize, noise: f64, falloff: f64, seed: u64) -> Scene {
    let mut rng = Rng::new(seed);
    let total: f64 = parts.iter().map(|p| p.area()).sum();
    // The sensor and the distance range, from a pilot sample of the surface (its own stream, so
    // a uniform scene is the same for any falloff code path).
    let mut pilot_rng = Rng::new(seed ^ 0x9e37_79b9_7f4a_7c15);
    let pilot: Vec<[f64; 3]> = (0..if falloff > 1.0 { 20_000 } else { 0 })
        .map(|_| {
            let mut r = pilot_rng.uniform() * total;
            let part = parts
                .iter()
                .find(|p| {
                    r -= p.area();
                    r <= 0.0
                })
                .unwrap_or(&parts[parts.len() - 1]);
            part.sample(&mut pilot_rng).0
        })
        .collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &pilot {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let extent = (hi[0] - lo[0]).max(1e-9);
    let sensor = [
        lo[0] - 0.5 * extent,
        0.5 * (lo[1] + hi[1]),
        hi[2] + 0.5 * extent,
    ];
    let dist = |p: [f64; 3]| {
        ((p[0] - sensor[0]).powi(2) + (p[1] - sensor[1]).powi(2) + (p[2] - sensor[2]).powi(2))
            .sqrt()
    };
    let (rmin, rmax) = pilot.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &p| {
        (a.min(dist(p)), b.max(dist(p)))
    });
    let gamma = if falloff > 1.0 && rmax > rmin {
        falloff.ln() / (rmax / rmin).ln()
    } else {
        0.0
    };
    let keep = |p: [f64; 3]| (rmin / dist(p)).powf(gamma).min(1.0);
    let mean_keep = if pilot.is_empty() {
        1.0
    } else {
        pilot.iter().map(|&p| keep(p)).sum::<f64>() / pilot.len() as f64
    };
    let wanted = n as f64 / mean_keep.max(1e-6);
    let mut xyz = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    let mut faces = Vec::with_capacity(n);
    for (k, part) in parts.iter().enumerate() {
        let m = (wanted * part.area() / total).round() as usize;
        for _ in 0..m {
            let (p, nrm) = part.sample(&mut rng);
            if parts.iter().enumerate().any(|(j, q)| j != k && q.inside(p)) {
                continue;
            }
            if gamma > 0.0 && rng.uniform() >= keep(p) {
                continue;
            }
            let e = noise * rng.normal();
            xyz.push([p[0] + e * nrm[0], p[1] + e * nrm[1], p[2] + e * nrm[2]]);
            normals.push(nrm);
            labels.push(k as i32);
            faces.push(8 * k as i32 + part.face(nrm));
        }
    }
    let len = xyz.len();
    let mut perm: Vec<usize> = (0..len).collect();
    for i in (1..len).rev() {
        let j = rng.below(i + 1);
        perm.swap(i, j);
    }
    Scene {
        sample: Sample {
            xyz: perm.iter().map(|&i| xyz[i]).collect(),
            normals: perm.iter().map(|&i| normals[i]).collect(),
        },
        labels: perm.iter().map(|&i| labels[i]).collect(),
        faces: perm.iter().map(|&i| faces[i]).collect(),
    }
}

/// The diagonal of the axis-aligned box of `parts`' surfaces (noise is given relative to it).
pub fn scene_diagonal(parts: &[Primitive]) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in parts {
        let (a, b) = p.bounds();
        for i in 0..3 {
            lo[i] = lo[i].min(a[i]);
            hi[i] = hi[i].max(b[i]);
        }
    }
    ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt()
}
