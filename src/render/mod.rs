//! A software point renderer: orthographic views fitted to the cloud, a z-buffer of point splats
//! sized from the point spacing, shading from normals when there are any and eye-dome lighting
//! otherwise, coloured by any property. No GPU, no window; the image goes to `io::write_png`.
//!
//! ```text
//!  sheet (width × height)
//!  ┌──────────────────────────────────────────────────────┐
//!  │ title: file | points | colour            [legend]    │  title bar
//!  ├──────────────────────────┬───────────────────────────┤
//!  │ view 1 (iso)             │ view 2 (top)              │  cells, one per view
//!  ├──────────────────────────┼───────────────────────────┤
//!  │ view 3 (front)           │ view 4 (side)             │
//!  └──────────────────────────┴───────────────────────────┘
//! ```
//! Memory beyond the cloud is one 64-bit depth key per pixel of a cell plus the image. Splats are
//! drawn in parallel with an atomic minimum on (depth, point index), so the picture is the same
//! for any thread count.

pub mod color;
mod text;

use crate::cloud::{Column, PointCloud, Values};
use crate::error::{Error, Result};
use crate::index::KnnIndex;
use crate::math::{dot, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// A viewing direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From above-front-right, z up.
    Iso,
    /// From +z, looking down.
    Top,
    /// From −y, z up.
    Front,
    /// From +x, z up.
    Side,
}

impl View {
    /// `(right, up, towards the camera)`, orthonormal.
    fn basis(self) -> (Vec3, Vec3, Vec3) {
        let (c, up): (Vec3, Vec3) = match self {
            View::Top => ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
            View::Front => ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
            View::Side => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            View::Iso => {
                let s = 1.0 / 3f32.sqrt();
                ([s, -s, s], [0.0, 0.0, 1.0])
            }
        };
        let right = crate::math::normalize(crate::math::cross(up, c)).unwrap_or([1.0, 0.0, 0.0]);
        let cam_up = crate::math::cross(c, right);
        (right, cam_up, c)
    }

    /// The view's name.
    pub fn name(self) -> &'static str {
        match self {
            View::Iso => "iso",
            View::Top => "top",
            View::Front => "front",
            View::Side => "side",
        }
    }
}

/// What to draw.
#[derive(Debug, Clone)]
pub struct RenderConfig {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// One cell per view, laid out in a grid.
    pub views: Vec<View>,
    /// The property to colour by; `None` picks label, feature, rgb, curvature, in that order.
    pub color_by: Option<String>,
    /// The title's first part (usually the file name).
    pub title: String,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            width: 1200,
            height: 900,
            views: vec![View::Iso],
            color_by: None,
            title: String::new(),
        }
    }
}

/// An 8-bit RGB image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, rows top to bottom.
    pub rgb: Vec<u8>,
}

impl Image {
    fn new(width: u32, height: u32, fill: [u8; 3]) -> Image {
        let rgb = fill
            .iter()
            .copied()
            .cycle()
            .take(width as usize * height as usize * 3)
            .collect();
        Image { width, height, rgb }
    }

    /// The colour at `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let at = (y as usize * self.width as usize + x as usize) * 3;
        [self.rgb[at], self.rgb[at + 1], self.rgb[at + 2]]
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let at = (y as usize * self.width as usize + x as usize) * 3;
            self.rgb[at..at + 3].copy_from_slice(&c);
        }
    }
}

const BACKGROUND: [u8; 3] = [248, 248, 246];
const INK: [u8; 3] = [30, 30, 34];

/// The valid points' indices, iterated without being stored.
#[derive(Clone, Copy)]
struct Valid<'a>(&'a [bool]);

impl Valid<'_> {
    fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.0
            .iter()
            .enumerate()
            .filter(|(_, &v)| v)
            .map(|(i, _)| i)
    }

    fn par_iter(&self) -> impl ParallelIterator<Item = usize> + '_ {
        self.0
            .par_iter()
            .enumerate()
            .with_min_len(4096)
            .filter(|(_, &v)| v)
            .map(|(i, _)| i)
    }

    fn count(&self) -> usize {
        self.0.iter().filter(|&&v| v).count()
    }
}

/// How points are coloured.
enum Coloring<'a> {
    Categorical(&'a Column),
    Continuous {
        column: &'a Column,
        lo: f64,
        hi: f64,
    },
    Rgb {
        columns: [&'a Column; 3],
        scale: f64,
    },
    Plain,
}

impl Coloring<'_> {
    #[inline]
    fn color(&self, i: usize) -> [u8; 3] {
        match self {
            Coloring::Categorical(c) => {
                let v = c.get_f64(i);
                if v.is_finite() {
                    color::categorical(v as i64)
                } else {
                    color::NO_LABEL
                }
            }
            Coloring::Continuous { column, lo, hi } => {
                color::viridis(((column.get_f64(i) - lo) / (hi - lo)) as f32)
            }
            Coloring::Rgb { columns, scale } => {
                let ch = |c: &Column| (c.get_f64(i) * scale).clamp(0.0, 255.0) as u8;
                [ch(columns[0]), ch(columns[1]), ch(columns[2])]
            }
            Coloring::Plain => [200, 200, 196],
        }
    }
}

fn is_integer(c: &Column) -> bool {
    !matches!(c, Column::F32(_) | Column::F64(_))
}

/// Renders `cloud` (with hagg's added columns `extra`, which take precedence over input
/// properties of the same name) as one or more orthographic views.
///
/// # Errors
/// No valid point to draw; `color_by` names a property the cloud does not have (the message
/// lists those it has) or a list property; zero-sized image or no view.
pub fn render(
    cloud: &PointCloud,
    extra: &[(String, Column)],
    config: &RenderConfig,
) -> Result<Image> {
    if config.width < 16 || config.height < 16 || config.views.is_empty() {
        return Err(Error::Parameter {
            name: "--size",
            reason: format!(
                "{}x{} with {} views is too small to draw",
                config.width,
                config.height,
                config.views.len()
            ),
        });
    }
    // Per-point work iterates the validity mask; nothing per point is allocated beyond the cloud.
    let valid = Valid(&cloud.valid);
    if cloud.valid_count() == 0 {
        return Err(Error::format(
            &config.title,
            if cloud.is_empty() {
                "nothing to render: the cloud has no points"
            } else {
                "nothing to render: no point has finite coordinates"
            },
        ));
    }
    let input = crate::io::vertex_columns(cloud)?;
    // hagg's added columns first: they shadow input properties of the same name, as on output.
    let mut names: Vec<&str> = extra.iter().map(|(n, _)| n.as_str()).collect();
    for (n, _) in &input {
        if !names.contains(&n.as_str()) {
            names.push(n);
        }
    }
    let scalar = |name: &str| -> Option<&Column> {
        if let Some((_, c)) = extra.iter().find(|(n, _)| n == name) {
            return Some(c);
        }
        input
            .iter()
            .find(|(n, _)| n == name)
            .and_then(|(_, v)| match v.as_ref() {
                Values::Scalar(c) => Some(c),
                Values::List { .. } => None,
            })
    };
    let (coloring, described) = choose_coloring(&names, &scalar, valid, config)?;
    let normals: Option<[&Column; 3]> = match (scalar("nx"), scalar("ny"), scalar("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let spacing = spacing_estimate(cloud, valid);

    let text_scale = if config.height >= 800 { 2 } else { 1 };
    let line = 8 * text_scale + 10;
    // A second line for the colour bar of a continuous property.
    let continuous = matches!(coloring, Coloring::Continuous { .. });
    let bar = if continuous { 2 * line } else { line };
    let mut image = Image::new(config.width, config.height, BACKGROUND);
    let n = config.views.len();
    let cols = (n as f64).sqrt().ceil() as u32;
    let rows = (n as u32).div_ceil(cols);
    let cell_w = config.width / cols;
    let cell_h = config.height.saturating_sub(bar) / rows;
    if cell_w < 8 || cell_h < 8 {
        return Err(Error::Parameter {
            name: "--size",
            reason: format!(
                "{}x{} leaves no room for {n} views",
                config.width, config.height
            ),
        });
    }
    for (v, &view) in config.views.iter().enumerate() {
        let (cx, cy) = (v as u32 % cols, v as u32 / cols);
        let cell = draw_view(
            cloud, valid, view, cell_w, cell_h, spacing, &coloring, normals,
        );
        for y in 0..cell_h {
            let src = (y * cell_w * 3) as usize;
            let dst = (((bar + cy * cell_h + y) * config.width + cx * cell_w) * 3) as usize;
            image.rgb[dst..dst + (cell_w * 3) as usize]
                .copy_from_slice(&cell.rgb[src..src + (cell_w * 3) as usize]);
        }
        if n > 1 {
            text::draw(
                &mut image,
                view.name(),
                (cx * cell_w + 6) as i64,
                (bar + cy * cell_h + 6) as i64,
                text_scale,
                INK,
            );
        }
    }
    // Title bar: what this is, how many points, what the colour means; the colour bar below.
    if let Coloring::Continuous { lo, hi, .. } = &coloring {
        draw_legend(&mut image, *lo, *hi, text_scale, line as i64 + 3);
    }
    let title = format!(
        "{} | {} points | colour: {}",
        config.title,
        group_thousands(cloud.len()),
        described
    );
    let room = (config.width as i64 - 12) / (8 * text_scale) as i64;
    let title: String = title
        .chars()
        .filter(|c| c.is_ascii())
        .take(room.max(0) as usize)
        .collect();
    text::draw(&mut image, &title, 6, 5, text_scale, INK);
    Ok(image)
}

fn group_thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    out
}

type Lookup<'c> = dyn Fn(&str) -> Option<&'c Column> + 'c;

fn choose_coloring<'c>(
    names: &[&str],
    scalar: &Lookup<'c>,
    valid: Valid<'_>,
    config: &RenderConfig,
) -> Result<(Coloring<'c>, String)> {
    let rgb = |r: &'c Column, g: &'c Column, b: &'c Column| {
        let max = valid
            .par_iter()
            .map(|i| r.get_f64(i).max(g.get_f64(i)).max(b.get_f64(i)))
            .reduce(|| 0.0f64, f64::max);
        let scale = if max > 255.0 {
            255.0 / 65535.0
        } else if max <= 1.0 {
            255.0
        } else {
            1.0
        };
        Coloring::Rgb {
            columns: [r, g, b],
            scale,
        }
    };
    let by_name = |name: &str| -> Result<(Coloring<'c>, String)> {
        if name == "rgb" {
            if let (Some(r), Some(g), Some(b)) = (scalar("red"), scalar("green"), scalar("blue")) {
                return Ok((rgb(r, g, b), "rgb".into()));
            }
        }
        let Some(col) = scalar(name) else {
            let is_list = names.contains(&name);
            return Err(Error::Parameter {
                name: "--color-by",
                reason: if is_list {
                    format!(
                        "'{name}' is a list property; pick one of: {}",
                        names.join(", ")
                    )
                } else {
                    format!(
                        "the file has no property '{name}'; it has: {}{}",
                        names.join(", "),
                        if scalar("red").is_some() { ", rgb" } else { "" }
                    )
                },
            });
        };
        Ok(if is_integer(col) {
            let ids: std::collections::BTreeSet<i64> =
                valid.iter().map(|i| col.get_f64(i) as i64).collect();
            let labelled = ids.iter().filter(|&&v| v >= 0).count();
            let grey = if ids.first().is_some_and(|&v| v < 0) {
                ", grey = none"
            } else {
                ""
            };
            (
                Coloring::Categorical(col),
                format!("{name} ({labelled} values{grey})"),
            )
        } else {
            let (lo, hi) = percentiles(col, valid);
            (
                Coloring::Continuous {
                    column: col,
                    lo,
                    hi,
                },
                format!("{name} (viridis, 2nd to 98th percentile)"),
            )
        })
    };
    match &config.color_by {
        Some(name) => by_name(name),
        None => {
            for name in ["label", "feature"] {
                if scalar(name).is_some() {
                    return by_name(name);
                }
            }
            if scalar("red").is_some() && scalar("green").is_some() && scalar("blue").is_some() {
                return by_name("rgb");
            }
            if scalar("curvature").is_some() {
                return by_name("curvature");
            }
            Ok((Coloring::Plain, "none (shading only)".into()))
        }
    }
}

/// The 2nd and 98th percentiles of the finite values (from at most 200k evenly spaced points).
fn percentiles(col: &Column, valid: Valid<'_>) -> (f64, f64) {
    let step = (valid.count() / 200_000).max(1);
    let mut v: Vec<f64> = valid
        .iter()
        .step_by(step)
        .map(|i| col.get_f64(i))
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.02), at(0.98));
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    }
}

/// The median nearest-neighbour distance, estimated on a deterministic subsample of at most 50k
/// valid points and rescaled to the full density (spacing ∝ 1/√density on a surface).
fn spacing_estimate(cloud: &PointCloud, valid: Valid<'_>) -> f32 {
    const SAMPLE: usize = 50_000;
    let n = valid.count();
    let keep = |i: usize| -> bool {
        if n <= SAMPLE {
            return true;
        }
        // A multiplicative hash: a spatially unbiased subsample whatever the input order.
        let h = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 32;
        h < (SAMPLE as u64 * (1u64 << 32)) / n as u64
    };
    let mut pts: Vec<Vec3> = valid
        .iter()
        .filter(|&i| keep(i))
        .map(|i| cloud.xyz[i])
        .collect();
    let m = pts.len();
    if m < 2 {
        return 0.0;
    }
    let lo = pts.iter().fold([f32::INFINITY; 3], |a, p| {
        [a[0].min(p[0]), a[1].min(p[1]), a[2].min(p[2])]
    });
    let hi = pts.iter().fold([f32::NEG_INFINITY; 3], |a, p| {
        [a[0].max(p[0]), a[1].max(p[1]), a[2].max(p[2])]
    });
    let ext = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max);
    let inv = if ext > 0.0 { 1.0 / ext } else { 0.0 };
    pts.sort_by_key(|p| crate::math::morton(*p, lo, inv));
    let index = KnnIndex::build(&pts);
    let mut d: Vec<f32> = Vec::with_capacity(m);
    index.knn_blocks(&pts, 1, |b| {
        d.extend((0..b.len).filter_map(|r| b.row(r).1.first().map(|x| x.sqrt())));
    });
    let positive: Vec<f32> = d.into_iter().filter(|x| *x > 0.0).collect();
    if positive.is_empty() {
        return 0.0;
    }
    let mut positive = positive;
    let mid = positive.len() / 2;
    let (_, med, _) = positive.select_nth_unstable_by(mid, f32::total_cmp);
    *med * (m as f32 / n as f32).sqrt()
}

#[allow(
    clippy::too_many_arguments,
    reason = "one view of one render: all of it is needed"
)]
fn draw_view(
    cloud: &PointCloud,
    valid: Valid<'_>,
    view: View,
    w: u32,
    h: u32,
    spacing: f32,
    coloring: &Coloring<'_>,
    normals: Option<[&Column; 3]>,
) -> Image {
    let (right, up, towards) = view.basis();
    let proj = |p: Vec3| (dot(p, right), dot(p, up), dot(p, towards));
    let (u0, u1, v0, v1, d1) = valid
        .par_iter()
        .map(|i| {
            let (u, v, d) = proj(cloud.xyz[i]);
            (u, u, v, v, d)
        })
        .reduce(
            || (f32::MAX, f32::MIN, f32::MAX, f32::MIN, f32::MIN),
            |a, b| {
                (
                    a.0.min(b.0),
                    a.1.max(b.1),
                    a.2.min(b.2),
                    a.3.max(b.3),
                    a.4.max(b.4),
                )
            },
        );
    let margin = 12.0;
    let du = (u1 - u0).max(1e-12);
    let dv = (v1 - v0).max(1e-12);
    let scale = ((w as f32 - 2.0 * margin) / du).min((h as f32 - 2.0 * margin) / dv);
    let ox = (w as f32 - du * scale) / 2.0;
    let oy = (h as f32 - dv * scale) / 2.0;
    let radius = (1.0 * spacing * scale).clamp(0.5, 12.0);
    let reach = radius.ceil() as i64;
    let r2 = radius * radius;
    let depth: Vec<AtomicU64> = (0..w as usize * h as usize)
        .map(|_| AtomicU64::new(u64::MAX))
        .collect();
    valid.par_iter().for_each(|i| {
        let (u, v, d) = proj(cloud.xyz[i]);
        let x = ox + (u - u0) * scale;
        let y = h as f32 - (oy + (v - v0) * scale);
        // Distance from the camera plane (≥ 0): smaller is nearer; its bits order as integers.
        let key = ((d1 - d).max(0.0).to_bits() as u64) << 32 | i as u64;
        let (cx, cy) = (x.floor() as i64, y.floor() as i64);
        for py in cy - reach..=cy + reach {
            if py < 0 || py >= h as i64 {
                continue;
            }
            for px in cx - reach..=cx + reach {
                if px < 0 || px >= w as i64 {
                    continue;
                }
                let (fx, fy) = (px as f32 + 0.5 - x, py as f32 + 0.5 - y);
                if fx * fx + fy * fy <= r2.max(0.5) {
                    depth[py as usize * w as usize + px as usize].fetch_min(key, Ordering::Relaxed);
                }
            }
        }
    });
    let keys: Vec<u64> = depth.into_iter().map(AtomicU64::into_inner).collect();
    let z = |x: i64, y: i64| -> Option<f32> {
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            return None;
        }
        let k = keys[y as usize * w as usize + x as usize];
        (k != u64::MAX).then(|| f32::from_bits((k >> 32) as u32) * scale)
    };
    // Headlight from the upper left.
    let light = crate::math::normalize([
        towards[0] + 0.45 * up[0] - 0.35 * right[0],
        towards[1] + 0.45 * up[1] - 0.35 * right[1],
        towards[2] + 0.45 * up[2] - 0.35 * right[2],
    ])
    .unwrap_or(towards);
    let mut out = Image::new(w, h, BACKGROUND);
    out.rgb
        .par_chunks_mut(w as usize * 3)
        .enumerate()
        .for_each(|(y, row)| {
            for x in 0..w as usize {
                let k = keys[y * w as usize + x];
                if k == u64::MAX {
                    continue;
                }
                let i = (k & 0xffff_ffff) as usize;
                let base = coloring.color(i);
                let lambert = normals.and_then(|n| {
                    let v = [
                        n[0].get_f64(i) as f32,
                        n[1].get_f64(i) as f32,
                        n[2].get_f64(i) as f32,
                    ];
                    let l = dot(v, light).abs();
                    l.is_finite().then_some(0.30 + 0.70 * l)
                });
                let shade = lambert.unwrap_or_else(|| {
                    // Eye-dome lighting: darken where neighbours are nearer (edges, creases).
                    let here = f32::from_bits((k >> 32) as u32) * scale;
                    let mut occlusion = 0.0;
                    for (dx, dy) in [
                        (-2, 0),
                        (2, 0),
                        (0, -2),
                        (0, 2),
                        (-1, -1),
                        (1, 1),
                        (-1, 1),
                        (1, -1),
                    ] {
                        if let Some(zn) = z(x as i64 + dx, y as i64 + dy) {
                            occlusion += (here - zn).max(0.0) / 2.0;
                        }
                    }
                    0.25 + 0.75 * (-0.6 * occlusion / 8.0).exp()
                });
                let px = &mut row[x * 3..x * 3 + 3];
                for c in 0..3 {
                    px[c] = (base[c] as f32 * shade).round().clamp(0.0, 255.0) as u8;
                }
            }
        });
    out
}

/// Draws `lo [viridis bar] hi` at height `y` from the left.
fn draw_legend(image: &mut Image, lo: f64, hi: f64, scale: u32, y: i64) {
    let label = |v: f64| {
        let a = v.abs();
        if a != 0.0 && !(1e-3..1e5).contains(&a) {
            format!("{v:.3e}")
        } else {
            format!("{v:.4}")
        }
    };
    let (a, b) = (label(lo), label(hi));
    let glyph = 8 * scale as i64;
    let room = image.width as i64 - 12 - (a.len() + b.len()) as i64 * glyph - 16;
    let bar_w = room.min(320 * scale as i64);
    if bar_w < 16 {
        return;
    }
    let x0 = 6;
    text::draw(image, &a, x0, y, scale, INK);
    let bx = x0 + a.len() as i64 * glyph + 8;
    for x in 0..bar_w {
        let c = color::viridis(x as f32 / (bar_w - 1) as f32);
        for dy in 0..glyph {
            image.put(bx + x, y + dy, c);
        }
    }
    text::draw(image, &b, bx + bar_w + 8, y, scale, INK);
}
