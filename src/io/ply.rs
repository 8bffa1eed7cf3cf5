//! PLY reading and writing.
//!
//! Reading: the header is parsed by `ply-rs-bw`. Elements whose properties are all scalars in a
//! binary little-endian file (the common large case: vertex data) are decoded by our own fast
//! path, straight from the memory mapping with unaligned reads, in parallel. Ascii elements are
//! tokenized here too (ply-rs-bw's ascii grammar rejects `nan`/`inf`, which scans and hagg's own
//! output carry). Binary elements with list properties (faces) and big-endian files go through
//! `ply-rs-bw`'s element reader, started at the element's byte offset in the mapping.
//!
//! Writing: binary little-endian (default) or ascii, classic type names, every element the input
//! carried (empty ones left out), rows formatted in parallel chunks and written in order.

use crate::cloud::{each_column, Column, Element, PlyData, PlyEncoding, Property, Scalar, Values};
use crate::error::{Error, Result};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{self as rply, DefaultElement, Encoding, PropertyType, ScalarType};
use rayon::prelude::*;
use std::borrow::Cow;
use std::io::{Cursor, Write};
use std::path::Path;

fn scalar_of(t: &ScalarType) -> Scalar {
    match t {
        ScalarType::Char => Scalar::I8,
        ScalarType::UChar => Scalar::U8,
        ScalarType::Short => Scalar::I16,
        ScalarType::UShort => Scalar::U16,
        ScalarType::Int => Scalar::I32,
        ScalarType::UInt => Scalar::U32,
        ScalarType::Float => Scalar::F32,
        ScalarType::Double => Scalar::F64,
    }
}

/// Parses a PLY file held in `bytes` (the mapping of `path`).
pub fn read(path: &Path, bytes: &[u8]) -> Result<PlyData> {
    let parser = Parser::<DefaultElement>::new();
    let mut reader = Reader::new(Cursor::new(bytes));
    let header = parser
        .read_header(&mut reader)
        .map_err(|e| Error::format(path, format!("invalid ply header: {e}")))?;
    let mut offset = reader.get_ref().position() as usize;
    let encoding = match header.encoding {
        Encoding::Ascii => PlyEncoding::Ascii,
        Encoding::BinaryLittleEndian => PlyEncoding::BinaryLittleEndian,
        Encoding::BinaryBigEndian => PlyEncoding::BinaryBigEndian,
    };
    let mut elements = Vec::with_capacity(header.elements.len());
    for def in header.elements.values() {
        let all_scalar = def
            .properties
            .values()
            .all(|p| matches!(p.data_type, PropertyType::Scalar(_)));
        let element = if encoding == PlyEncoding::BinaryLittleEndian && all_scalar {
            let (element, used) = read_fixed_le(path, def, &bytes[offset..])?;
            offset += used;
            element
        } else if encoding == PlyEncoding::Ascii {
            let (element, used) = read_ascii(path, def, &bytes[offset..])?;
            offset += used;
            element
        } else {
            let mut reader = Reader::new(Cursor::new(&bytes[offset..]));
            let items = parser
                .read_payload_for_element(&mut reader, def, &header)
                .map_err(|e| {
                    Error::format(
                        path,
                        format!(
                            "element '{}' (header declares {} items): {e}",
                            def.name, def.count
                        ),
                    )
                })?;
            offset += reader.get_ref().position() as usize;
            columns_from_items(path, def, &items)?
        };
        elements.push(element);
    }
    let vertex = elements.iter().position(|e| e.name == "vertex");
    Ok(PlyData {
        encoding,
        comments: header.comments.clone(),
        obj_infos: header.obj_infos.clone(),
        elements,
        vertex,
    })
}

/// Reads an ascii element from `bytes` as whitespace-separated tokens; returns it and the bytes
/// it used.
///
/// Our own tokenizer rather than ply-rs-bw's, whose ascii grammar rejects `nan` and `inf`: real
/// scans carry non-finite coordinates, and hagg writes NaN where geometry is undefined, so an
/// ascii file hagg wrote must read back.
fn read_ascii(path: &Path, def: &rply::ElementDef, bytes: &[u8]) -> Result<(Element, usize)> {
    let mut at = 0usize;
    let mut next = || -> Option<&[u8]> {
        while at < bytes.len() && bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        let start = at;
        while at < bytes.len() && !bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        (at > start).then(|| &bytes[start..at])
    };
    let mut columns: Vec<Values> = def
        .properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(t) => {
                Values::Scalar(Column::with_capacity(scalar_of(t), def.count))
            }
            PropertyType::List(c, t) => Values::List {
                count: scalar_of(c),
                offsets: {
                    let mut o = Vec::with_capacity(def.count + 1);
                    o.push(0);
                    o
                },
                values: Column::with_capacity(scalar_of(t), def.count * 3),
            },
        })
        .collect();
    let names: Vec<&str> = def.properties.values().map(|p| p.name.as_str()).collect();
    for item in 0..def.count {
        for (p, values) in columns.iter_mut().enumerate() {
            let mut value = |t: Scalar, what: &str| -> Result<f64> {
                let token = next().ok_or_else(|| {
                    Error::format(
                        path,
                        format!(
                            "truncated: element '{}' declares {} items but the data ends in item {item} ({what} '{}')",
                            def.name, def.count, names[p]
                        ),
                    )
                })?;
                parse_token(t, token).ok_or_else(|| {
                    Error::format(
                        path,
                        format!(
                            "element '{}' item {item}, property '{}': '{}' is not a valid {}",
                            def.name,
                            names[p],
                            String::from_utf8_lossy(token),
                            t.ply_name()
                        ),
                    )
                })
            };
            match values {
                Values::Scalar(col) => {
                    let v = value(col.scalar(), "property")?;
                    col.push_f64(v);
                }
                Values::List {
                    count,
                    offsets,
                    values,
                } => {
                    let n = value(*count, "list length of")?;
                    if !(n >= 0.0 && n.fract() == 0.0) {
                        return Err(Error::format(
                            path,
                            format!(
                                "element '{}' item {item}: list length {n} is not a count",
                                def.name
                            ),
                        ));
                    }
                    for _ in 0..n as usize {
                        let v = value(values.scalar(), "list value of")?;
                        values.push_f64(v);
                    }
                    offsets.push(values.len());
                }
            }
        }
    }
    // Consume the rest of the last item's line so the next element starts cleanly.
    if def.count > 0 {
        while at < bytes.len() && bytes[at] != b'\n' {
            at += 1;
        }
        at += 1;
    }
    let properties = def
        .properties
        .values()
        .zip(columns)
        .map(|(p, values)| Property {
            name: p.name.clone(),
            values,
        })
        .collect();
    Ok((
        Element {
            name: def.name.clone(),
            count: def.count,
            properties,
        },
        at.min(bytes.len()),
    ))
}

/// Parses one ascii token as type `t`: integers must be integral and in range, floats may be
/// `nan` / `inf`.
fn parse_token(t: Scalar, token: &[u8]) -> Option<f64> {
    let s = std::str::from_utf8(token).ok()?;
    let (lo, hi) = match t {
        Scalar::F32 | Scalar::F64 => return s.parse::<f64>().ok(),
        Scalar::I8 => (i8::MIN as f64, i8::MAX as f64),
        Scalar::U8 => (0.0, u8::MAX as f64),
        Scalar::I16 => (i16::MIN as f64, i16::MAX as f64),
        Scalar::U16 => (0.0, u16::MAX as f64),
        Scalar::I32 => (i32::MIN as f64, i32::MAX as f64),
        Scalar::U32 => (0.0, u32::MAX as f64),
    };
    let v = s.parse::<i64>().ok()? as f64;
    (lo..=hi).contains(&v).then_some(v)
}

/// Decodes a fixed-size, all-scalar, little-endian element from `bytes`; returns it and the bytes
/// it used.
fn read_fixed_le(path: &Path, def: &rply::ElementDef, bytes: &[u8]) -> Result<(Element, usize)> {
    let types: Vec<Scalar> = def
        .properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(t) => scalar_of(t),
            PropertyType::List(..) => unreachable!("caller checked all properties are scalars"),
        })
        .collect();
    let stride: usize = types.iter().map(|t| t.size()).sum();
    let need = stride.checked_mul(def.count).ok_or_else(|| {
        Error::format(
            path,
            format!(
                "element '{}' declares {} items: too many",
                def.name, def.count
            ),
        )
    })?;
    if need > bytes.len() {
        return Err(Error::format(
            path,
            format!(
                "truncated: element '{}' declares {} items of {} bytes ({} bytes) but only {} bytes remain",
                def.name,
                def.count,
                stride,
                need,
                bytes.len()
            ),
        ));
    }
    let data = &bytes[..need];
    let mut at = 0;
    let properties = def
        .properties
        .values()
        .zip(&types)
        .map(|(p, &t)| {
            let column = decode_strided(data, def.count, stride, at, t);
            at += t.size();
            Property {
                name: p.name.clone(),
                values: Values::Scalar(column),
            }
        })
        .collect();
    Ok((
        Element {
            name: def.name.clone(),
            count: def.count,
            properties,
        },
        need,
    ))
}

/// Reads `n` little-endian values of type `t` at `offset + i * stride`, in parallel.
fn decode_strided(data: &[u8], n: usize, stride: usize, offset: usize, t: Scalar) -> Column {
    macro_rules! go {
        ($ty:ty, $variant:ident) => {{
            const W: usize = std::mem::size_of::<$ty>();
            let mut out: Vec<$ty> = vec![<$ty>::default(); n];
            out.par_chunks_mut(1 << 15)
                .enumerate()
                .for_each(|(c, chunk)| {
                    let base = c << 15;
                    for (j, v) in chunk.iter_mut().enumerate() {
                        let at = (base + j) * stride + offset;
                        let mut b = [0u8; W];
                        b.copy_from_slice(&data[at..at + W]);
                        *v = <$ty>::from_le_bytes(b);
                    }
                });
            Column::$variant(out)
        }};
    }
    match t {
        Scalar::I8 => go!(i8, I8),
        Scalar::U8 => go!(u8, U8),
        Scalar::I16 => go!(i16, I16),
        Scalar::U16 => go!(u16, U16),
        Scalar::I32 => go!(i32, I32),
        Scalar::U32 => go!(u32, U32),
        Scalar::F32 => go!(f32, F32),
        Scalar::F64 => go!(f64, F64),
    }
}

/// Converts `ply-rs-bw`'s per-item maps into typed columns.
fn columns_from_items(
    path: &Path,
    def: &rply::ElementDef,
    items: &[DefaultElement],
) -> Result<Element> {
    if items.len() != def.count {
        return Err(Error::format(
            path,
            format!(
                "element '{}': header declares {} items but {} were read",
                def.name,
                def.count,
                items.len()
            ),
        ));
    }
    let mut properties = Vec::with_capacity(def.properties.len());
    for p in def.properties.values() {
        let values = match &p.data_type {
            PropertyType::Scalar(t) => {
                let mut col = Column::with_capacity(scalar_of(t), items.len());
                for item in items {
                    let v = item.get(&p.name).and_then(scalar_value).ok_or_else(|| {
                        Error::format(
                            path,
                            format!("element '{}': property '{}' missing", def.name, p.name),
                        )
                    })?;
                    col.push_f64(v);
                }
                Values::Scalar(col)
            }
            PropertyType::List(count, t) => {
                let mut col = Column::with_capacity(scalar_of(t), items.len() * 3);
                let mut offsets = Vec::with_capacity(items.len() + 1);
                offsets.push(0);
                for item in items {
                    let list = item.get(&p.name).and_then(list_values).ok_or_else(|| {
                        Error::format(
                            path,
                            format!("element '{}': list property '{}' missing", def.name, p.name),
                        )
                    })?;
                    for v in list {
                        col.push_f64(v);
                    }
                    offsets.push(col.len());
                }
                Values::List {
                    count: scalar_of(count),
                    offsets,
                    values: col,
                }
            }
        };
        properties.push(Property {
            name: p.name.clone(),
            values,
        });
    }
    Ok(Element {
        name: def.name.clone(),
        count: def.count,
        properties,
    })
}

fn scalar_value(p: &rply::Property) -> Option<f64> {
    use rply::Property as P;
    Some(match p {
        P::Char(v) => *v as f64,
        P::UChar(v) => *v as f64,
        P::Short(v) => *v as f64,
        P::UShort(v) => *v as f64,
        P::Int(v) => *v as f64,
        P::UInt(v) => *v as f64,
        P::Float(v) => *v as f64,
        P::Double(v) => *v,
        _ => return None,
    })
}

fn list_values(p: &rply::Property) -> Option<Vec<f64>> {
    use rply::Property as P;
    fn f<T: Copy + Into<f64>>(v: &[T]) -> Vec<f64> {
        v.iter().map(|&x| x.into()).collect()
    }
    Some(match p {
        P::ListChar(v) => f(v),
        P::ListUChar(v) => f(v),
        P::ListShort(v) => f(v),
        P::ListUShort(v) => f(v),
        P::ListInt(v) => f(v),
        P::ListUInt(v) => f(v),
        P::ListFloat(v) => f(v),
        P::ListDouble(v) => v.clone(),
        _ => return None,
    })
}

/// A property to write: borrowed from the input or made by hagg.
pub struct OutProperty<'a> {
    /// Its name in the output.
    pub name: String,
    /// Its values.
    pub values: Cow<'a, Values>,
}

/// An element to write.
pub struct OutElement<'a> {
    /// Its name.
    pub name: String,
    /// Number of items.
    pub count: usize,
    /// Its properties in output order.
    pub properties: Vec<OutProperty<'a>>,
}

/// Writes a PLY file (binary little-endian unless `ascii`) to `out`.
pub fn write(
    out: &mut dyn Write,
    ascii: bool,
    comments: &[String],
    obj_infos: &[String],
    elements: &[OutElement<'_>],
) -> std::io::Result<()> {
    let mut h = String::from("ply\n");
    h.push_str(if ascii {
        "format ascii 1.0\n"
    } else {
        "format binary_little_endian 1.0\n"
    });
    for c in comments {
        h.push_str(&format!("comment {}\n", one_line(c)));
    }
    for c in obj_infos {
        h.push_str(&format!("obj_info {}\n", one_line(c)));
    }
    for e in elements.iter().filter(|e| e.count > 0) {
        h.push_str(&format!("element {} {}\n", e.name, e.count));
        for p in &e.properties {
            match p.values.as_ref() {
                Values::Scalar(c) => {
                    h.push_str(&format!("property {} {}\n", c.scalar().ply_name(), p.name))
                }
                Values::List { count, values, .. } => h.push_str(&format!(
                    "property list {} {} {}\n",
                    count.ply_name(),
                    values.scalar().ply_name(),
                    p.name
                )),
            }
        }
    }
    h.push_str("end_header\n");
    out.write_all(h.as_bytes())?;
    for e in elements.iter().filter(|e| e.count > 0) {
        write_element(out, ascii, e)?;
    }
    Ok(())
}

fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}

const ROWS_PER_CHUNK: usize = 1 << 14;

fn write_element(out: &mut dyn Write, ascii: bool, e: &OutElement<'_>) -> std::io::Result<()> {
    let chunks = e.count.div_ceil(ROWS_PER_CHUNK);
    // Format a window of chunks in parallel, write them in order; bounded memory.
    let window = rayon::current_num_threads().max(1) * 4;
    let row_bytes = row_size_hint(e, ascii);
    let mut start = 0;
    while start < chunks {
        let end = (start + window).min(chunks);
        let buffers: Vec<Vec<u8>> = (start..end)
            .into_par_iter()
            .map(|c| {
                let lo = c * ROWS_PER_CHUNK;
                let hi = (lo + ROWS_PER_CHUNK).min(e.count);
                let mut buf = Vec::with_capacity((hi - lo) * row_bytes);
                for i in lo..hi {
                    if ascii {
                        format_row_ascii(&mut buf, e, i);
                    } else {
                        format_row_le(&mut buf, e, i);
                    }
                }
                buf
            })
            .collect();
        for b in buffers {
            out.write_all(&b)?;
        }
        start = end;
    }
    Ok(())
}

/// The bytes a row of `e` takes, to size each chunk's buffer once: exact for binary scalar
/// properties, with a list's mean length for lists, about 12 characters a value in ascii. A
/// guess of 32 bytes a row made every chunk of `segment`'s output (44 bytes a row and more)
/// grow by copying: 5.8% of the page faults sampled at 1M points were that copy (`perf record
/// -e page-faults --call-graph dwarf`), though the process's total moved within its noise.
fn row_size_hint(e: &OutElement<'_>, ascii: bool) -> usize {
    let per_value = |t: Scalar| if ascii { 12 } else { t.size() };
    e.properties
        .iter()
        .map(|p| match p.values.as_ref() {
            Values::Scalar(c) => per_value(c.scalar()),
            Values::List {
                count,
                offsets,
                values,
            } => {
                let rows = offsets.len().saturating_sub(1).max(1);
                let mean = offsets.last().copied().unwrap_or(0).div_ceil(rows);
                per_value(*count) + mean * per_value(values.scalar())
            }
        })
        .sum::<usize>()
        .max(1)
}

fn format_row_le(buf: &mut Vec<u8>, e: &OutElement<'_>, i: usize) {
    for p in &e.properties {
        match p.values.as_ref() {
            Values::Scalar(c) => each_column!(c, v => buf.extend_from_slice(&v[i].to_le_bytes())),
            Values::List {
                count,
                offsets,
                values,
            } => {
                let (a, b) = (offsets[i], offsets[i + 1]);
                push_count_le(buf, *count, b - a);
                each_column!(values, v => for x in &v[a..b] {
                    buf.extend_from_slice(&x.to_le_bytes())
                });
            }
        }
    }
}

fn push_count_le(buf: &mut Vec<u8>, t: Scalar, n: usize) {
    match t {
        Scalar::I8 | Scalar::U8 => buf.push(n as u8),
        Scalar::I16 | Scalar::U16 => buf.extend_from_slice(&(n as u16).to_le_bytes()),
        Scalar::I32 | Scalar::U32 => buf.extend_from_slice(&(n as u32).to_le_bytes()),
        // A list length stored as a float is legal PLY, if odd.
        Scalar::F32 => buf.extend_from_slice(&(n as f32).to_le_bytes()),
        Scalar::F64 => buf.extend_from_slice(&(n as f64).to_le_bytes()),
    }
}

fn format_row_ascii(buf: &mut Vec<u8>, e: &OutElement<'_>, i: usize) {
    use std::io::Write as _;
    let mut first = true;
    let mut sep = |buf: &mut Vec<u8>| {
        if !first {
            buf.push(b' ');
        }
        first = false;
    };
    for p in &e.properties {
        match p.values.as_ref() {
            Values::Scalar(c) => {
                sep(buf);
                each_column!(c, v => { let _ = write!(buf, "{}", v[i]); });
            }
            Values::List {
                offsets, values, ..
            } => {
                let (a, b) = (offsets[i], offsets[i + 1]);
                sep(buf);
                let _ = write!(buf, "{}", b - a);
                each_column!(values, v => for x in &v[a..b] {
                    let _ = write!(buf, " {}", x);
                });
            }
        }
    }
    buf.push(b'\n');
}
