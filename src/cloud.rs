//! `PointCloud`: what every reader produces and every stage reads.
//!
//! ```text
//!  PointCloud
//!  ├─ origin: [f64; 3]          bbox minimum of the valid points (added back on write)
//!  ├─ xyz:    Vec<[f32; 3]>     relative coordinates, input order; NaN where invalid
//!  ├─ valid:  Vec<bool>         false for non-finite coordinates (kept, excluded from the graph)
//!  ├─ normals: Option<..>       input normals (orientation only), input order
//!  ├─ triangles: Option<..>     triangulated faces (indices into input order)
//!  └─ source: Source            everything the file carried, for lossless write-back
//!       ├─ Ply(PlyData)         every element and property as typed columns, comments, obj_info
//!       └─ Las(LasData)         the header with its VLRs and every raw point record
//! ```
//! The cloud knows no file format beyond what it must keep to write the input back.

/// A PLY scalar type. Names are the classic ones (`char uchar short ushort int uint float double`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// Signed 8-bit (`char`).
    I8,
    /// Unsigned 8-bit (`uchar`).
    U8,
    /// Signed 16-bit (`short`).
    I16,
    /// Unsigned 16-bit (`ushort`).
    U16,
    /// Signed 32-bit (`int`).
    I32,
    /// Unsigned 32-bit (`uint`).
    U32,
    /// 32-bit float (`float`).
    F32,
    /// 64-bit float (`double`).
    F64,
}

impl Scalar {
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// The classic PLY type name, which every downstream tool reads.
    pub fn ply_name(self) -> &'static str {
        match self {
            Scalar::I8 => "char",
            Scalar::U8 => "uchar",
            Scalar::I16 => "short",
            Scalar::U16 => "ushort",
            Scalar::I32 => "int",
            Scalar::U32 => "uint",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }
}

/// A column of scalar values.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Signed 8-bit values.
    I8(Vec<i8>),
    /// Unsigned 8-bit values.
    U8(Vec<u8>),
    /// Signed 16-bit values.
    I16(Vec<i16>),
    /// Unsigned 16-bit values.
    U16(Vec<u16>),
    /// Signed 32-bit values.
    I32(Vec<i32>),
    /// Unsigned 32-bit values.
    U32(Vec<u32>),
    /// 32-bit float values.
    F32(Vec<f32>),
    /// 64-bit float values.
    F64(Vec<f64>),
}

macro_rules! each_column {
    ($c:expr, $v:ident => $e:expr) => {
        match $c {
            Column::I8($v) => $e,
            Column::U8($v) => $e,
            Column::I16($v) => $e,
            Column::U16($v) => $e,
            Column::I32($v) => $e,
            Column::U32($v) => $e,
            Column::F32($v) => $e,
            Column::F64($v) => $e,
        }
    };
}
pub(crate) use each_column;

impl Column {
    /// An empty column of type `t` with room for `n` values.
    pub fn with_capacity(t: Scalar, n: usize) -> Column {
        match t {
            Scalar::I8 => Column::I8(Vec::with_capacity(n)),
            Scalar::U8 => Column::U8(Vec::with_capacity(n)),
            Scalar::I16 => Column::I16(Vec::with_capacity(n)),
            Scalar::U16 => Column::U16(Vec::with_capacity(n)),
            Scalar::I32 => Column::I32(Vec::with_capacity(n)),
            Scalar::U32 => Column::U32(Vec::with_capacity(n)),
            Scalar::F32 => Column::F32(Vec::with_capacity(n)),
            Scalar::F64 => Column::F64(Vec::with_capacity(n)),
        }
    }

    /// The column's type.
    pub fn scalar(&self) -> Scalar {
        match self {
            Column::I8(_) => Scalar::I8,
            Column::U8(_) => Scalar::U8,
            Column::I16(_) => Scalar::I16,
            Column::U16(_) => Scalar::U16,
            Column::I32(_) => Scalar::I32,
            Column::U32(_) => Scalar::U32,
            Column::F32(_) => Scalar::F32,
            Column::F64(_) => Scalar::F64,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        each_column!(self, v => v.len())
    }

    /// True when the column holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` as `f64` (exact for every PLY scalar type).
    #[inline]
    #[allow(
        clippy::unnecessary_cast,
        reason = "the macro casts every type, f64 included"
    )]
    pub fn get_f64(&self, i: usize) -> f64 {
        each_column!(self, v => v[i] as f64)
    }

    /// Appends `x`, converted to the column's type (the caller has checked its range).
    pub fn push_f64(&mut self, x: f64) {
        match self {
            Column::I8(v) => v.push(x as i8),
            Column::U8(v) => v.push(x as u8),
            Column::I16(v) => v.push(x as i16),
            Column::U16(v) => v.push(x as u16),
            Column::I32(v) => v.push(x as i32),
            Column::U32(v) => v.push(x as u32),
            Column::F32(v) => v.push(x as f32),
            Column::F64(v) => v.push(x),
        }
    }
}

/// The values a property holds: one scalar per item, or a list per item.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// One value per item.
    Scalar(Column),
    /// A list per item: item `i` holds `values[offsets[i]..offsets[i + 1]]`.
    List {
        /// Type of the per-item length in the file.
        count: Scalar,
        /// `len + 1` offsets into `values`.
        offsets: Vec<usize>,
        /// The concatenated lists.
        values: Column,
    },
}

/// A named property of a PLY element.
#[derive(Debug, Clone, PartialEq)]
pub struct Property {
    /// Its name in the file.
    pub name: String,
    /// Its values, one entry per item.
    pub values: Values,
}

/// A PLY element (`vertex`, `face`, `camera`, ...), with all its items.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// Its name in the file.
    pub name: String,
    /// Number of items.
    pub count: usize,
    /// Its properties in file order.
    pub properties: Vec<Property>,
}

impl Element {
    /// The property called `name`.
    pub fn property(&self, name: &str) -> Option<&Property> {
        self.properties.iter().find(|p| p.name == name)
    }
}

/// The PLY encodings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyEncoding {
    /// `format ascii 1.0`.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
    /// `format binary_big_endian 1.0`.
    BinaryBigEndian,
}

/// Everything a PLY file carried.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyData {
    /// The input's encoding.
    pub encoding: PlyEncoding,
    /// `comment` lines, without the keyword.
    pub comments: Vec<String>,
    /// `obj_info` lines, without the keyword.
    pub obj_infos: Vec<String>,
    /// All elements in file order.
    pub elements: Vec<Element>,
    /// Index of the `vertex` element in `elements`, when there is one.
    pub vertex: Option<usize>,
}

/// Everything a LAS/LAZ file carried; opaque outside `io::las`.
pub struct LasData {
    /// The input header with its VLRs and EVLRs.
    pub header: las::Header,
    /// Raw point records, `record_len` bytes each, in input order (decompressed for LAZ).
    pub records: Vec<u8>,
    /// Bytes per record.
    pub record_len: usize,
    /// True when the input was LAZ.
    pub compressed: bool,
}

impl std::fmt::Debug for LasData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LasData")
            .field("format", &self.header.point_format().to_u8().ok())
            .field("version", &self.header.version())
            .field("records", &(self.records.len() / self.record_len.max(1)))
            .finish()
    }
}

/// What a cloud was read from, kept for lossless write-back.
#[derive(Debug)]
pub enum Source {
    /// A PLY file.
    Ply(PlyData),
    /// A LAS or LAZ file.
    Las(Box<LasData>),
}

/// Relative coordinates and what they are relative to (see [`PointCloud::place`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The f64 origin.
    pub origin: [f64; 3],
    /// Coordinates relative to `origin`; NaN where invalid.
    pub xyz: Vec<[f32; 3]>,
    /// False where the coordinates were not finite.
    pub valid: Vec<bool>,
    /// Exact absolute bounds `[min, max]` of the valid points, when there is one.
    pub bounds: Option<[[f64; 3]; 2]>,
}

/// A point set (or a mesh's vertices) ready for the pipeline.
#[derive(Debug)]
pub struct PointCloud {
    /// The f64 origin the coordinates are relative to.
    pub origin: [f64; 3],
    /// Coordinates relative to `origin`, input order; NaN for invalid points.
    pub xyz: Vec<[f32; 3]>,
    /// False where the input's coordinates were not finite.
    pub valid: Vec<bool>,
    /// Exact absolute bounds `[min, max]` of the valid points (from the f64 input values).
    pub bounds: Option<[[f64; 3]; 2]>,
    /// The input's normals, when it carried `nx ny nz`: used to orient the estimated ones.
    pub normals: Option<Vec<[f32; 3]>>,
    /// Faces triangulated as fans, vertex indices in input order.
    pub triangles: Option<Vec<[u32; 3]>>,
    /// Faces that referenced the same vertex twice or had fewer than 3 vertices.
    pub degenerate_faces: usize,
    /// Everything the file carried.
    pub source: Source,
}

impl PointCloud {
    /// Number of points (valid and invalid).
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    /// True when the cloud has no point.
    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// Number of points with finite coordinates.
    pub fn valid_count(&self) -> usize {
        self.valid.iter().filter(|&&v| v).count()
    }

    /// Builds the relative coordinates, validity mask and exact bounds from absolute f64
    /// coordinates given by `get(i)`; the origin is the bounding-box minimum of the finite points.
    pub fn place(n: usize, get: impl Fn(usize) -> [f64; 3] + Sync) -> Placement {
        use rayon::prelude::*;
        let finite = |p: &[f64; 3]| p.iter().all(|c| c.is_finite());
        let (lo, hi) = (0..n)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(&get)
            .filter(finite)
            .fold(
                || ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
                |(lo, hi), p| {
                    (
                        [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                        [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
                    )
                },
            )
            .reduce(
                || ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
                |(a, b), (c, d)| {
                    (
                        [a[0].min(c[0]), a[1].min(c[1]), a[2].min(c[2])],
                        [b[0].max(d[0]), b[1].max(d[1]), b[2].max(d[2])],
                    )
                },
            );
        let bounds = lo[0].is_finite().then_some([lo, hi]);
        let origin = bounds.map_or([0.0; 3], |b| b[0]);
        let (xyz, valid): (Vec<[f32; 3]>, Vec<bool>) = (0..n)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|i| {
                let p = get(i);
                if finite(&p) {
                    let r = [
                        (p[0] - origin[0]) as f32,
                        (p[1] - origin[1]) as f32,
                        (p[2] - origin[2]) as f32,
                    ];
                    if r.iter().all(|c| c.is_finite()) {
                        return (r, true);
                    }
                }
                ([f32::NAN; 3], false)
            })
            .unzip();
        Placement {
            origin,
            xyz,
            valid,
            bounds,
        }
    }
}
