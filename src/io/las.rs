//! LAS 1.0–1.4 and LAZ, through the `las` crate.
//!
//! Reading keeps the header (with every VLR and EVLR) and every raw point record, so LAS → LAS is
//! exact to the bit: coordinates are never re-quantised. LAS → PLY decodes the records into typed
//! columns (standard attributes by their PDAL-style names, extra bytes by their descriptor names).
//! Writing LAS appends hagg's fields to every record as typed extra bytes, described in the
//! Extra Bytes VLR (LASF_Spec, record 4) so PDAL and CloudCompare show them.

use crate::cloud::{Column, LasData, Values};
use crate::error::{Error, Result};
use ::las::{PointDataBuilder, Reader};
use std::path::Path;

/// Points read per chunk.
const CHUNK: u64 = 1 << 20;

/// Reads a LAS or LAZ file; returns its data and the absolute coordinates of every point.
pub fn read(path: &Path, compressed: bool) -> Result<(LasData, Vec<[f64; 3]>)> {
    let las_err = |e: ::las::Error| Error::format(path, format!("invalid las file: {e}"));
    let mut reader = Reader::from_path(path).map_err(las_err)?;
    let header = reader.header().clone();
    let declared = header.number_of_points();
    let mut pd = PointDataBuilder::new().for_header(&header).build();
    let record_len = pd.record_len();
    let mut records = Vec::with_capacity((declared as usize).saturating_mul(record_len));
    let mut xyz = Vec::with_capacity(declared as usize);
    let mut read = 0u64;
    while read < declared {
        let n = reader
            .fill_points(CHUNK.min(declared - read), &mut pd)
            .map_err(|e| {
                Error::format(
                    path,
                    format!(
                        "truncated or corrupt point data after {read} of {declared} points: {e}"
                    ),
                )
            })?;
        if n == 0 {
            break;
        }
        records.extend_from_slice(pd.raw_bytes());
        xyz.extend(pd.x().zip(pd.y()).zip(pd.z()).map(|((x, y), z)| [x, y, z]));
        read += n;
    }
    if read != declared {
        return Err(Error::format(
            path,
            format!("header declares {declared} points but the file holds only {read}"),
        ));
    }
    Ok((
        LasData {
            header,
            records,
            record_len,
            compressed,
        },
        xyz,
    ))
}

/// A description of the file for `hagg info`: version, point format, scale and offset, CRS.
pub fn describe(data: &LasData) -> Vec<(String, String)> {
    let h = &data.header;
    let t = h.transforms();
    let format = h.point_format();
    let mut out = vec![
        ("las version".into(), format!("{}", h.version())),
        (
            "point format".into(),
            format!(
                "{} ({} bytes per record, {} extra bytes){}",
                format
                    .to_u8()
                    .map(|f| f.to_string())
                    .unwrap_or_else(|_| "?".into()),
                data.record_len,
                format.extra_bytes,
                if data.compressed { ", laz" } else { "" }
            ),
        ),
        (
            "scale".into(),
            format!("{} {} {}", t.x.scale, t.y.scale, t.z.scale),
        ),
        (
            "offset".into(),
            format!("{} {} {}", t.x.offset, t.y.offset, t.z.offset),
        ),
        (
            "vlrs".into(),
            format!("{} (+{} evlrs)", h.vlrs().len(), h.evlrs().len()),
        ),
    ];
    if h.has_crs_vlrs() {
        out.push((
            "crs".into(),
            if h.has_wkt_crs() {
                "wkt"
            } else {
                "geotiff keys"
            }
            .into(),
        ));
    }
    out
}

/// One Extra Bytes descriptor (LAS 1.4 R15 §2.5.4), as much as hagg needs of it.
#[derive(Debug, Clone)]
struct ExtraDim {
    name: String,
    /// 1..=10 typed, 0 undocumented bytes.
    data_type: u8,
    /// Bytes taken in the record.
    size: usize,
}

const EXTRA_BYTES_USER: &str = "LASF_Spec";
const EXTRA_BYTES_RECORD: u16 = 4;
const DESCRIPTOR_LEN: usize = 192;
const LASZIP_USER: &str = "laszip encoded";
const LASZIP_RECORD: u16 = 22204;

fn extra_bytes_vlr(h: &::las::Header) -> Option<&::las::Vlr> {
    h.all_vlrs()
        .find(|v| v.user_id == EXTRA_BYTES_USER && v.record_id == EXTRA_BYTES_RECORD)
}

fn type_size(data_type: u8) -> Option<usize> {
    Some(match data_type {
        1 | 2 => 1,
        3 | 4 => 2,
        5 | 6 | 9 => 4,
        7 | 8 | 10 => 8,
        _ => return None,
    })
}

/// The extra-bytes dimensions of the records, covering exactly `total` bytes: described ones
/// from the VLR, and anything undescribed as `extra_byte_<i>` uchar columns.
fn extra_dims(h: &::las::Header, total: usize) -> Vec<ExtraDim> {
    let mut dims = Vec::new();
    let mut used = 0;
    if let Some(vlr) = extra_bytes_vlr(h) {
        for d in vlr.data.chunks_exact(DESCRIPTOR_LEN) {
            let data_type = d[2];
            let raw_name = &d[4..36];
            let end = raw_name.iter().position(|&b| b == 0).unwrap_or(32);
            let name = String::from_utf8_lossy(&raw_name[..end]).trim().to_string();
            let size = descriptor_size(d);
            if size == 0 || used + size > total {
                break;
            }
            let typed = type_size(data_type).is_some();
            if typed {
                dims.push(ExtraDim {
                    name,
                    data_type,
                    size,
                });
            } else {
                for b in 0..size {
                    dims.push(ExtraDim {
                        name: format!("{name}_{b}"),
                        data_type: 0,
                        size: 1,
                    });
                }
            }
            used += size;
        }
    }
    for b in used..total {
        dims.push(ExtraDim {
            name: format!("extra_byte_{b}"),
            data_type: 0,
            size: 1,
        });
    }
    dims
}

/// The names of the extra-bytes dimensions the input carries.
pub fn extra_names(data: &LasData) -> Vec<String> {
    let total = data.header.point_format().extra_bytes as usize;
    extra_dims(&data.header, total)
        .into_iter()
        .map(|d| d.name)
        .collect()
}

/// Decodes every record into named typed columns: every standard attribute of the point format,
/// then every extra-bytes dimension.
pub fn columns(data: &LasData) -> Result<Vec<(String, Values)>, ::las::Error> {
    let format = *data.header.point_format();
    let n = data.records.len() / data.record_len.max(1);
    let pd = PointDataBuilder::new()
        .for_header(&data.header)
        .build_from_bytes(data.records.clone())?;
    let mut cols: Vec<(String, Column)> = Vec::new();
    let f64s = |name: &str, it: &mut dyn Iterator<Item = f64>| {
        (name.to_string(), Column::F64(it.collect()))
    };
    cols.push(f64s("x", &mut pd.x()));
    cols.push(f64s("y", &mut pd.y()));
    cols.push(f64s("z", &mut pd.z()));
    macro_rules! col {
        ($name:expr, $variant:ident, $ty:ty) => {
            (
                $name.to_string(),
                Column::$variant(Vec::<$ty>::with_capacity(n)),
            )
        };
    }
    let mut std_cols = vec![
        col!("intensity", U16, u16),
        col!("return_number", U8, u8),
        col!("number_of_returns", U8, u8),
        col!("scan_direction_flag", U8, u8),
        col!("edge_of_flight_line", U8, u8),
        col!("classification", U8, u8),
        col!("synthetic", U8, u8),
        col!("key_point", U8, u8),
        col!("withheld", U8, u8),
    ];
    if format.is_extended {
        std_cols.push(col!("overlap", U8, u8));
        std_cols.push(col!("scanner_channel", U8, u8));
    }
    std_cols.push(col!("scan_angle", F32, f32));
    std_cols.push(col!("user_data", U8, u8));
    std_cols.push(col!("point_source_id", U16, u16));
    if format.has_gps_time {
        std_cols.push(col!("gps_time", F64, f64));
    }
    if format.has_color {
        std_cols.push(col!("red", U16, u16));
        std_cols.push(col!("green", U16, u16));
        std_cols.push(col!("blue", U16, u16));
    }
    if format.has_nir {
        std_cols.push(col!("nir", U16, u16));
    }
    if format.has_waveform {
        std_cols.push(col!("wave_packet_descriptor_index", U8, u8));
        std_cols.push(col!("wave_byte_offset", F64, f64));
        std_cols.push(col!("wave_packet_size", U32, u32));
        std_cols.push(col!("wave_return_point_location", F32, f32));
        std_cols.push(col!("wave_x_t", F32, f32));
        std_cols.push(col!("wave_y_t", F32, f32));
        std_cols.push(col!("wave_z_t", F32, f32));
    }
    let extra = extra_dims(&data.header, format.extra_bytes as usize);
    let mut extra_cols: Vec<(String, Column)> = extra
        .iter()
        .map(|d| {
            let col = match d.data_type {
                1 => Column::U8(Vec::with_capacity(n)),
                2 => Column::I8(Vec::with_capacity(n)),
                3 => Column::U16(Vec::with_capacity(n)),
                4 => Column::I16(Vec::with_capacity(n)),
                5 => Column::U32(Vec::with_capacity(n)),
                6 => Column::I32(Vec::with_capacity(n)),
                // PLY has no 64-bit integers: written as double (exact below 2^53).
                7 | 8 | 10 => Column::F64(Vec::with_capacity(n)),
                9 => Column::F32(Vec::with_capacity(n)),
                _ => Column::U8(Vec::with_capacity(n)),
            };
            (d.name.clone(), col)
        })
        .collect();
    for p in pd.points() {
        let p = p?;
        let mut it = std_cols.iter_mut().map(|(_, c)| c);
        let mut put = |v: f64| {
            if let Some(c) = it.next() {
                c.push_f64(v)
            }
        };
        put(p.intensity as f64);
        put(p.return_number as f64);
        put(p.number_of_returns as f64);
        put(matches!(p.scan_direction, ::las::point::ScanDirection::LeftToRight) as u8 as f64);
        put(p.is_edge_of_flight_line as u8 as f64);
        put(u8::from(p.classification) as f64);
        put(p.is_synthetic as u8 as f64);
        put(p.is_key_point as u8 as f64);
        put(p.is_withheld as u8 as f64);
        if format.is_extended {
            put(p.is_overlap as u8 as f64);
            put(p.scanner_channel as f64);
        }
        put(p.scan_angle as f64);
        put(p.user_data as f64);
        put(p.point_source_id as f64);
        if format.has_gps_time {
            put(p.gps_time.unwrap_or(0.0));
        }
        if format.has_color {
            let c = p.color.unwrap_or_default();
            put(c.red as f64);
            put(c.green as f64);
            put(c.blue as f64);
        }
        if format.has_nir {
            put(p.nir.unwrap_or(0) as f64);
        }
        if format.has_waveform {
            let w = p.waveform.unwrap_or_default();
            put(w.wave_packet_descriptor_index as f64);
            put(w.byte_offset_to_waveform_data as f64);
            put(w.waveform_packet_size_in_bytes as f64);
            put(w.return_point_waveform_location as f64);
            put(w.x_t as f64);
            put(w.y_t as f64);
            put(w.z_t as f64);
        }
        let mut at = 0;
        for (d, (_, c)) in extra.iter().zip(extra_cols.iter_mut()) {
            let b = &p.extra_bytes[at..at + d.size];
            at += d.size;
            let v = match d.data_type {
                1 => b[0] as f64,
                2 => b[0] as i8 as f64,
                3 => u16::from_le_bytes([b[0], b[1]]) as f64,
                4 => i16::from_le_bytes([b[0], b[1]]) as f64,
                5 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                6 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                7 => u64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as f64,
                8 => i64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as f64,
                9 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                10 => f64::from_le_bytes(b.try_into().unwrap_or([0; 8])),
                _ => b[0] as f64,
            };
            c.push_f64(v);
        }
    }
    cols.append(&mut std_cols);
    cols.append(&mut extra_cols);
    Ok(cols
        .into_iter()
        .map(|(n, c)| (n, Values::Scalar(c)))
        .collect())
}

/// Writes `data`'s records with `added` appended to each as typed extra bytes (float32 or
/// int32), to `out`.
///
/// `added` holds `(name, values)` in input order; an existing extra-bytes dimension of the same
/// name is renamed by the caller before this is called (`renamed` maps old to new names).
pub fn write(
    out_path: &Path,
    file: std::fs::File,
    data: &LasData,
    added: &[(String, &Column)],
    renamed: &[(String, String)],
    compress: bool,
) -> Result<()> {
    let las_err = |e: ::las::Error| Error::format(out_path, format!("cannot write las: {e}"));
    let n = data.records.len() / data.record_len.max(1);
    let mut builder = ::las::Builder::from(data.header.clone());
    let old_extra = builder.point_format.extra_bytes as usize;
    let add_len = 4 * added.len();
    builder.point_format.extra_bytes = (old_extra + add_len) as u16;
    builder.point_format.is_compressed = compress;
    // The Extra Bytes VLR: the input's descriptors (renamed where needed), then ours.
    let mut descriptors: Vec<u8> = Vec::new();
    let mut kept_vlrs = Vec::new();
    let mut kept_evlrs = Vec::new();
    let mut old_desc: Option<Vec<u8>> = None;
    for v in builder.vlrs.drain(..) {
        if v.user_id == LASZIP_USER && v.record_id == LASZIP_RECORD {
            // The input's LASzip VLR describes the input's records; the las crate adds one for
            // ours, but would compress with the first it finds (a LAZ → LAZ run with extra
            // bytes then corrupts points: the compressor and the records disagree on size).
            continue;
        }
        if v.user_id == EXTRA_BYTES_USER && v.record_id == EXTRA_BYTES_RECORD {
            old_desc = Some(v.data);
        } else {
            kept_vlrs.push(v);
        }
    }
    for v in builder.evlrs.drain(..) {
        if v.user_id == EXTRA_BYTES_USER && v.record_id == EXTRA_BYTES_RECORD {
            old_desc = Some(v.data);
        } else {
            kept_evlrs.push(v);
        }
    }
    let described: usize = match &old_desc {
        Some(d) => {
            let mut sum = 0;
            for desc in d.chunks_exact(DESCRIPTOR_LEN) {
                let mut desc = desc.to_vec();
                let end = desc[4..36].iter().position(|&b| b == 0).unwrap_or(32);
                let name = String::from_utf8_lossy(&desc[4..4 + end]).to_string();
                if let Some((_, new)) = renamed.iter().find(|(old, _)| *old == name) {
                    set_name(&mut desc, new);
                }
                sum += descriptor_size(&desc);
                descriptors.extend_from_slice(&desc);
            }
            sum
        }
        None => 0,
    };
    if described < old_extra {
        // Undescribed input bytes: describe them as undocumented so ours are found after them.
        let mut d = vec![0u8; DESCRIPTOR_LEN];
        d[2] = 0;
        d[3] = (old_extra - described) as u8;
        set_name(&mut d, "input_extra_bytes");
        descriptors.extend_from_slice(&d);
    }
    for (name, col) in added {
        let mut d = vec![0u8; DESCRIPTOR_LEN];
        d[2] = if matches!(col, Column::I32(_)) { 6 } else { 9 }; // int32 or float32
        set_name(&mut d, name);
        let desc = format!("hagg {name}");
        d[160..160 + desc.len().min(32)].copy_from_slice(&desc.as_bytes()[..desc.len().min(32)]);
        descriptors.extend_from_slice(&d);
    }
    kept_vlrs.push(::las::Vlr {
        user_id: EXTRA_BYTES_USER.into(),
        record_id: EXTRA_BYTES_RECORD,
        description: "Extra Bytes Record".into(),
        data: descriptors,
    });
    builder.vlrs = kept_vlrs;
    builder.evlrs = kept_evlrs;
    let header = builder.into_header().map_err(las_err)?;
    let new_len = data.record_len + add_len;
    let mut writer = ::las::Writer::new(std::io::BufWriter::new(file), header).map_err(las_err)?;
    let chunk = CHUNK as usize;
    let mut start = 0;
    while start < n {
        let end = (start + chunk).min(n);
        let mut bytes = Vec::with_capacity((end - start) * new_len);
        for i in start..end {
            bytes.extend_from_slice(&data.records[i * data.record_len..(i + 1) * data.record_len]);
            for (_, col) in added {
                match col {
                    Column::I32(v) => bytes.extend_from_slice(&v[i].to_le_bytes()),
                    Column::F32(v) => bytes.extend_from_slice(&v[i].to_le_bytes()),
                    other => bytes.extend_from_slice(&(other.get_f64(i) as f32).to_le_bytes()),
                }
            }
        }
        let pd = PointDataBuilder::new()
            .for_header(writer.header())
            .build_from_bytes(bytes)
            .map_err(las_err)?;
        writer.write_points(&pd).map_err(las_err)?;
        start = end;
    }
    writer.close().map_err(las_err)?;
    Ok(())
}

fn set_name(desc: &mut [u8], name: &str) {
    desc[4..36].fill(0);
    let b = name.as_bytes();
    let len = b.len().min(32);
    desc[4..4 + len].copy_from_slice(&b[..len]);
}

fn descriptor_size(desc: &[u8]) -> usize {
    let (t, options) = (desc[2], desc[3]);
    match type_size(t) {
        Some(s) => s,
        None if t == 0 => options as usize,
        None => match t {
            11..=20 => 2 * type_size(t - 10).unwrap_or(1),
            21..=30 => 3 * type_size(t - 20).unwrap_or(1),
            _ => 0,
        },
    }
}
