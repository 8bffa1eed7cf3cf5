//! Reading and writing files: the only module that touches the file system.
//!
//! Formats are detected by their magic bytes (`ply`, `LASF`), not by the extension. Outputs are
//! chosen by extension (`.las`/`.laz`, else PLY), written to a temporary file beside the target
//! and renamed into place, so a failed run never leaves a truncated output.
//!
//! `io` knows `cloud` (what it builds) and nothing above it: `json` writes any serde value.

pub mod json;
pub mod las;
mod mmap;
pub mod ply;

use crate::cloud::{Column, Element, PlyData, PointCloud, Source, Values};
use crate::error::{Error, Result};
use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// The kinds of file hagg reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Stanford PLY.
    Ply,
    /// ASPRS LAS or LAZ.
    Las,
}

/// Detects the format from the first bytes of a file.
pub fn detect(path: &Path, head: &[u8]) -> Result<Format> {
    if head.starts_with(b"ply\n") || head.starts_with(b"ply\r") {
        Ok(Format::Ply)
    } else if head.starts_with(b"LASF") {
        Ok(Format::Las)
    } else if head.is_empty() {
        Err(Error::UnknownFormat {
            path: path.into(),
            reason: "the file is empty".into(),
        })
    } else {
        let shown: String = head
            .iter()
            .take(8)
            .map(|&b| {
                if b.is_ascii_graphic() {
                    (b as char).to_string()
                } else {
                    format!("\\x{b:02x}")
                }
            })
            .collect();
        Err(Error::UnknownFormat {
            path: path.into(),
            reason: format!("not a ply or las/laz file (it starts with \"{shown}\")"),
        })
    }
}

/// Reads a PLY, LAS or LAZ file into a [`PointCloud`].
///
/// # Errors
/// An unreadable file, an unknown format, a malformed header, truncated data, a count the data
/// does not match, a missing `x`/`y`/`z`, or faces that reference missing vertices.
pub fn read(path: &Path) -> Result<PointCloud> {
    let map = mmap::Mapped::open(path)?;
    let bytes = map.bytes();
    match detect(path, &bytes[..bytes.len().min(16)])? {
        Format::Ply => cloud_from_ply(path, ply::read(path, bytes)?),
        Format::Las => {
            // LAZ is flagged in the point data format byte (bit 7), at offset 104.
            let compressed = bytes.get(104).is_some_and(|b| b & 0x80 != 0);
            drop(map);
            let (data, abs) = las::read(path, compressed)?;
            let placed = PointCloud::place(abs.len(), |i| abs[i]);
            Ok(PointCloud {
                origin: placed.origin,
                xyz: placed.xyz,
                valid: placed.valid,
                bounds: placed.bounds,
                normals: None,
                triangles: None,
                degenerate_faces: 0,
                source: Source::Las(Box::new(data)),
            })
        }
    }
}

fn scalar<'a>(path: &Path, e: &'a Element, name: &str) -> Result<Option<&'a Column>> {
    match e.property(name).map(|p| &p.values) {
        None => Ok(None),
        Some(Values::Scalar(c)) => Ok(Some(c)),
        Some(Values::List { .. }) => Err(Error::format(
            path,
            format!("vertex property '{name}' is a list, expected a scalar"),
        )),
    }
}

fn cloud_from_ply(path: &Path, data: PlyData) -> Result<PointCloud> {
    let Some(vi) = data.vertex else {
        // A PLY without vertices (only other elements) is valid: an empty cloud that keeps them.
        return Ok(PointCloud {
            origin: [0.0; 3],
            xyz: Vec::new(),
            valid: Vec::new(),
            bounds: None,
            normals: None,
            triangles: None,
            degenerate_faces: 0,
            source: Source::Ply(data),
        });
    };
    let v = &data.elements[vi];
    let coord = |name: &str| -> Result<&Column> {
        scalar(path, v, name)?
            .ok_or_else(|| Error::format(path, format!("vertex element has no '{name}' property")))
    };
    let (x, y, z) = (coord("x")?, coord("y")?, coord("z")?);
    let n = v.count;
    let placed = PointCloud::place(n, |i| [x.get_f64(i), y.get_f64(i), z.get_f64(i)]);
    let normals = match (
        scalar(path, v, "nx")?,
        scalar(path, v, "ny")?,
        scalar(path, v, "nz")?,
    ) {
        (Some(a), Some(b), Some(c)) => Some(
            (0..n)
                .map(|i| {
                    [
                        a.get_f64(i) as f32,
                        b.get_f64(i) as f32,
                        c.get_f64(i) as f32,
                    ]
                })
                .collect(),
        ),
        _ => None,
    };
    let (triangles, degenerate_faces) = triangles(path, &data, n)?;
    Ok(PointCloud {
        origin: placed.origin,
        xyz: placed.xyz,
        valid: placed.valid,
        bounds: placed.bounds,
        normals,
        triangles,
        degenerate_faces,
        source: Source::Ply(data),
    })
}

/// Fan-triangulates the `face` element, checking every index.
fn triangles(path: &Path, data: &PlyData, n: usize) -> Result<(Option<Vec<[u32; 3]>>, usize)> {
    let Some(face) = data.elements.iter().find(|e| e.name == "face") else {
        return Ok((None, 0));
    };
    let Some(prop) = face
        .properties
        .iter()
        .find(|p| p.name == "vertex_indices" || p.name == "vertex_index")
    else {
        return Ok((None, 0));
    };
    let Values::List {
        offsets, values, ..
    } = &prop.values
    else {
        return Err(Error::format(
            path,
            format!("face property '{}' is not a list", prop.name),
        ));
    };
    let mut tris = Vec::with_capacity(face.count * 2);
    let mut degenerate = 0;
    for f in 0..face.count {
        let (a, b) = (offsets[f], offsets[f + 1]);
        let mut idx = Vec::with_capacity(b - a);
        for k in a..b {
            let raw = values.get_f64(k);
            if raw < 0.0 || raw >= n as f64 || raw.fract() != 0.0 {
                return Err(Error::format(
                    path,
                    format!("face {f} references vertex {raw}, but there are only {n} vertices"),
                ));
            }
            idx.push(raw as u32);
        }
        if idx.len() < 3 {
            degenerate += 1;
            continue;
        }
        for t in 1..idx.len() - 1 {
            let tri = [idx[0], idx[t], idx[t + 1]];
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                degenerate += 1;
            } else {
                tris.push(tri);
            }
        }
    }
    Ok((Some(tris), degenerate))
}

/// Every vertex property of the input as named columns: PLY vertex properties as they are (borrowed),
/// LAS records decoded into their standard attributes and extra-bytes dimensions.
///
/// # Errors
/// A LAS record that cannot be decoded.
pub fn vertex_columns(cloud: &PointCloud) -> Result<Vec<(String, Cow<'_, Values>)>> {
    match &cloud.source {
        Source::Ply(d) => Ok(d
            .vertex
            .map(|v| {
                d.elements[v]
                    .properties
                    .iter()
                    .map(|p| (p.name.clone(), Cow::Borrowed(&p.values)))
                    .collect()
            })
            .unwrap_or_default()),
        Source::Las(d) => Ok(las::columns(d)
            .map_err(|e| Error::format("las records", format!("cannot decode: {e}")))?
            .into_iter()
            .map(|(n, v)| (n, Cow::Owned(v)))
            .collect()),
    }
}

/// Writes an 8-bit RGB image as PNG (temporary file, then rename).
///
/// # Errors
/// The file cannot be created or written.
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    atomic_write(path, |file| {
        let w = std::io::BufWriter::new(file);
        let mut enc = png::Encoder::new(w, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let err = |e: png::EncodingError| Error::io(path, std::io::Error::other(e));
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(rgb).map_err(err)?;
        writer.finish().map_err(err)
    })
}

/// How to write an output.
#[derive(Debug, Clone, Default)]
pub struct WriteOptions {
    /// PLY: ascii instead of binary little-endian.
    pub ascii: bool,
    /// PLY: comment lines added after the input's (version, parameters).
    pub comments: Vec<String>,
}

/// What a write did that the user should know.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct WriteSummary {
    /// Input properties renamed because hagg writes a property of the same name: (from, to).
    pub renamed: Vec<(String, String)>,
    /// The format written.
    pub format: String,
}

/// True when the output path names a LAS/LAZ file.
pub fn is_las_path(path: &Path) -> bool {
    matches!(
        path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()),
        Some(ref e) if e == "las" || e == "laz"
    )
}

fn unique_name(taken: &dyn Fn(&str) -> bool, base: &str) -> String {
    let first = format!("{base}_input");
    if !taken(&first) {
        return first;
    }
    (2..)
        .map(|i| format!("{base}_input{i}"))
        .find(|c| !taken(c))
        .unwrap_or(first)
}

/// Writes `cloud` with hagg's per-point columns `added` (input order) to `path`: PLY, or LAS/LAZ
/// when the extension says so. Input properties whose names collide with added ones are renamed
/// `<name>_input`.
///
/// # Errors
/// The output cannot be created, or LAS output was asked for a PLY input.
pub fn write_cloud(
    path: &Path,
    cloud: &PointCloud,
    added: &[(String, Column)],
    options: &WriteOptions,
) -> Result<WriteSummary> {
    let las_out = is_las_path(path);
    let compress = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("laz"));
    let added_names: Vec<&str> = added.iter().map(|(n, _)| n.as_str()).collect();
    let mut summary = WriteSummary::default();
    atomic_write(path, |file| {
        if las_out {
            let Source::Las(data) = &cloud.source else {
                return Err(Error::format(
                    path,
                    "las/laz output needs a las/laz input (this input is ply); write .ply instead",
                ));
            };
            let existing = las::extra_names(data);
            for name in &added_names {
                if existing.iter().any(|e| e == name) {
                    let new = unique_name(
                        &|c| existing.iter().any(|e| e == c) || added_names.contains(&c),
                        name,
                    );
                    summary.renamed.push((name.to_string(), new));
                }
            }
            let cols: Vec<(String, &Column)> = added.iter().map(|(n, c)| (n.clone(), c)).collect();
            las::write(path, file, data, &cols, &summary.renamed, compress)?;
            summary.format = if compress { "laz" } else { "las" }.into();
            Ok(())
        } else {
            let (comments, obj_infos, mut elements): (
                Vec<String>,
                Vec<String>,
                Vec<ply::OutElement>,
            ) = match &cloud.source {
                Source::Ply(data) => (
                    data.comments.clone(),
                    data.obj_infos.clone(),
                    data.elements
                        .iter()
                        .map(|e| ply::OutElement {
                            name: e.name.clone(),
                            count: e.count,
                            properties: e
                                .properties
                                .iter()
                                .map(|p| ply::OutProperty {
                                    name: p.name.clone(),
                                    values: Cow::Borrowed(&p.values),
                                })
                                .collect(),
                        })
                        .collect(),
                ),
                Source::Las(data) => {
                    let cols = las::columns(data).map_err(|e| {
                        Error::format(path, format!("cannot decode las records: {e}"))
                    })?;
                    let mut info = vec![format!(
                        "converted from las {} point format {}",
                        data.header.version(),
                        data.header.point_format().to_u8().unwrap_or(0)
                    )];
                    info.extend(
                        las::describe(data)
                            .into_iter()
                            .filter(|(k, _)| k == "scale" || k == "offset")
                            .map(|(k, v)| format!("las {k} {v}")),
                    );
                    (
                        info,
                        Vec::new(),
                        vec![ply::OutElement {
                            name: "vertex".into(),
                            count: cloud.len(),
                            properties: cols
                                .into_iter()
                                .map(|(name, values)| ply::OutProperty {
                                    name,
                                    values: Cow::Owned(values),
                                })
                                .collect(),
                        }],
                    )
                }
            };
            let vi = elements
                .iter()
                .position(|e| e.name == "vertex")
                .unwrap_or(0);
            let vertex = &mut elements[vi];
            let names: Vec<String> = vertex.properties.iter().map(|p| p.name.clone()).collect();
            for p in vertex.properties.iter_mut() {
                if added_names.contains(&p.name.as_str()) {
                    let new = unique_name(
                        &|c| names.iter().any(|e| e == c) || added_names.contains(&c),
                        &p.name,
                    );
                    summary.renamed.push((p.name.clone(), new.clone()));
                    p.name = new;
                }
            }
            for (name, col) in added {
                vertex.properties.push(ply::OutProperty {
                    name: name.clone(),
                    values: Cow::Owned(Values::Scalar(col.clone())),
                });
            }
            let mut all_comments = comments;
            all_comments.extend(options.comments.iter().cloned());
            let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
            ply::write(&mut w, options.ascii, &all_comments, &obj_infos, &elements)
                .and_then(|_| std::io::Write::flush(&mut w))
                .map_err(|e| Error::io(path, e))?;
            summary.format = if options.ascii {
                "ply ascii"
            } else {
                "ply binary_little_endian"
            }
            .into();
            Ok(())
        }
    })?;
    Ok(summary)
}

/// Runs `write` on a temporary file beside `path`, then renames it over `path`; on failure the
/// temporary file is removed and `path` is left as it was.
///
/// Where `path` already names something other than a regular file or a directory (`/dev/null`,
/// `/dev/stdout`, a named pipe), `write` writes to it directly: a rename would replace the device
/// or pipe with a regular file. Run as root, `-o /dev/null` did that to this machine's
/// `/dev/null` (2026-12-21), and every later reader of it read what the last writer had left.
pub fn atomic_write(path: &Path, write: impl FnOnce(std::fs::File) -> Result<()>) -> Result<()> {
    if let Ok(meta) = std::fs::metadata(path) {
        if !meta.is_file() && !meta.is_dir() {
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| Error::io(path, e))?;
            return write(file);
        }
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.hagg-{}.tmp", std::process::id()));
    let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    let result =
        write(file).and_then(|_| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// True when `a` and `b` name the same existing file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The process's peak resident set size in bytes (Linux `VmHWM`), when known.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
