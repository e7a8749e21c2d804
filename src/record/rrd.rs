//! `.rrd` files in the format of rerun 0.36 (what `scripts/setup-rerun.sh` installs): a stream
//! header, a store-info message, one Arrow message per chunk of rows, an end marker. Rows of one
//! entity on one timeline are gathered into chunks (rerun's "sorbet" schema: a row-id column,
//! the timeline's index column, one list column per component) and written when a chunk is
//! full or the file is finished. Protobuf framing is written by hand; it is a few fields.

use super::ipc::{self, Array, DataType, Field};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

/// The rerun version whose format this writes (major, minor, patch, meta).
const RERUN_VERSION: [u8; 4] = [0, 36, 3, 0];
/// The chunk schema version of that release.
const SORBET_VERSION: &str = "0.1.3";
/// Rows per chunk before it is written.
const CHUNK_ROWS: usize = 512;

/// Message kinds of the framing.
const KIND_END: u64 = 0;
const KIND_STORE_INFO: u64 = 1;
const KIND_ARROW: u64 = 2;

/// The values one row logs for one component.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// 64-bit floats (scalars).
    F64(Vec<f64>),
    /// 32-bit floats (radii).
    F32(Vec<f32>),
    /// 32-bit unsigned integers (colours as 0xRRGGBBAA).
    U32(Vec<u32>),
    /// Bytes (enumerations).
    U8(Vec<u8>),
    /// 3-vectors (positions, vectors, sizes).
    F32x3(Vec<[f32; 3]>),
    /// 4-vectors (quaternions xyzw).
    F32x4(Vec<[f32; 4]>),
    /// Byte triples (view coordinates).
    U8x3(Vec<[u8; 3]>),
    /// Polylines of 3D points.
    Strips(Vec<Vec<[f32; 3]>>),
}

/// One component of an archetype, as logged in one row.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// Archetype name, e.g. `Points3D`.
    pub archetype: &'static str,
    /// Field of the archetype, e.g. `positions`.
    pub field: &'static str,
    /// Component type, e.g. `Position3D`.
    pub component_type: &'static str,
    /// The row's values.
    pub values: Values,
}

/// Where a row sits in time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Time {
    /// A step number on a sequence timeline.
    Sequence(&'static str, i64),
    /// Seconds on a duration timeline.
    Seconds(&'static str, f64),
}

impl Time {
    fn name(self) -> &'static str {
        match self {
            Time::Sequence(n, _) | Time::Seconds(n, _) => n,
        }
    }

    fn value(self) -> i64 {
        match self {
            Time::Sequence(_, v) => v,
            Time::Seconds(_, s) => (s * 1e9).round() as i64,
        }
    }

    fn data_type(self) -> DataType {
        match self {
            Time::Sequence(..) => DataType::Int {
                bits: 64,
                signed: true,
            },
            Time::Seconds(..) => DataType::DurationNs,
        }
    }
}

/// A time-ordered unique id (rerun's TUID): nanoseconds since the epoch and a counter.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tuid {
    time_ns: u64,
    inc: u64,
}

impl Tuid {
    /// Both halves big-endian, so that bytes sort as ids do.
    fn bytes(self) -> [u8; 16] {
        let mut b = [0; 16];
        b[..8].copy_from_slice(&self.time_ns.to_be_bytes());
        b[8..].copy_from_slice(&self.inc.to_be_bytes());
        b
    }
}

/// The ids of one recording, for rows, chunks and the store-info message, in increasing order.
struct Tuids {
    last: Tuid,
}

impl Tuids {
    fn new() -> Self {
        let time_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        // The counter starts from the process id, which keeps ids of two recordings begun in
        // the same nanosecond apart.
        let inc = (std::process::id() as u64) << 32;
        Self {
            last: Tuid { time_ns, inc },
        }
    }

    fn next(&mut self) -> Tuid {
        self.last.inc += 1;
        self.last
    }
}

/// Protobuf encoding of the few messages the framing needs.
mod proto {
    /// Appends `v` as a varint.
    pub fn varint(out: &mut Vec<u8>, mut v: u64) {
        while v >= 0x80 {
            out.push((v as u8) | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }

    /// Field `field` as a varint.
    pub fn uint(out: &mut Vec<u8>, field: u64, v: u64) {
        varint(out, field << 3);
        varint(out, v);
    }

    /// Field `field` as length-delimited bytes (strings, messages).
    pub fn bytes(out: &mut Vec<u8>, field: u64, b: &[u8]) {
        varint(out, (field << 3) | 2);
        varint(out, b.len() as u64);
        out.extend_from_slice(b);
    }

    /// Field `field` as a fixed 64-bit value.
    pub fn fixed64(out: &mut Vec<u8>, field: u64, v: u64) {
        varint(out, (field << 3) | 1);
        out.extend_from_slice(&v.to_le_bytes());
    }

    /// A `Tuid` message.
    pub fn tuid(id: super::Tuid) -> Vec<u8> {
        let mut m = Vec::new();
        fixed64(&mut m, 1, id.time_ns);
        fixed64(&mut m, 2, id.inc);
        m
    }
}

/// A chunk being gathered: the rows of one entity on one timeline (or static) with one set of
/// components.
struct OpenChunk {
    entity: String,
    time: Option<Time>,
    row_ids: Vec<[u8; 16]>,
    times: Vec<i64>,
    /// Per component (in the order of the first row): its description and every row's values.
    columns: Vec<(Component, Vec<Values>)>,
}

impl OpenChunk {
    /// Whether a row of `entity` at `time` with `components` belongs here.
    fn takes(&self, entity: &str, time: Option<Time>, components: &[Component]) -> bool {
        self.entity == entity
            && self.time.map(Time::name) == time.map(Time::name)
            && self.columns.len() == components.len()
            && (self.columns.iter().zip(components)).all(|((c, _), n)| {
                (c.archetype, c.field) == (n.archetype, n.field)
                    && std::mem::discriminant(&c.values) == std::mem::discriminant(&n.values)
            })
    }
}

impl Values {
    /// Number of values (points, colours, strips…).
    fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::F32(v) => v.len(),
            Values::U32(v) => v.len(),
            Values::U8(v) => v.len(),
            Values::F32x3(v) => v.len(),
            Values::F32x4(v) => v.len(),
            Values::U8x3(v) => v.len(),
            Values::Strips(v) => v.len(),
        }
    }

    /// Appends the little-endian bytes of every number to `bytes`; for strips also the end of
    /// each strip (in points) to `strip_ends`.
    fn append(&self, bytes: &mut Vec<u8>, strip_ends: &mut Vec<i32>) {
        let f32s = |bytes: &mut Vec<u8>, v: &[f32]| {
            bytes.extend(v.iter().flat_map(|x| x.to_le_bytes()));
        };
        match self {
            Values::F64(v) => bytes.extend(v.iter().flat_map(|x| x.to_le_bytes())),
            Values::F32(v) => f32s(bytes, v),
            Values::U32(v) => bytes.extend(v.iter().flat_map(|x| x.to_le_bytes())),
            Values::U8(v) => bytes.extend(v),
            Values::F32x3(v) => f32s(bytes, v.as_flattened()),
            Values::F32x4(v) => f32s(bytes, v.as_flattened()),
            Values::U8x3(v) => bytes.extend(v.as_flattened()),
            Values::Strips(v) => {
                for s in v {
                    let end = strip_ends.last().copied().unwrap_or(0) + s.len() as i32;
                    strip_ends.push(end);
                    f32s(bytes, s.as_flattened());
                }
            }
        }
    }

    /// The Arrow type of one value of this kind and the array of `count` of them from their
    /// `bytes` (and, for strips, `strip_ends`, which starts with 0).
    fn item_array(&self, count: usize, bytes: Vec<u8>, strip_ends: Vec<i32>) -> (DataType, Array) {
        let u8_type = DataType::Int {
            bits: 8,
            signed: false,
        };
        let fixed = |len: usize, bytes: Vec<u8>| Array::Fixed { len, bytes };
        let vectors = |n: usize, width: i32, leaf: DataType, bytes: Vec<u8>| {
            (
                DataType::FixedSizeList(Box::new(Field::new("item", false, leaf)), width),
                Array::FixedSizeList {
                    len: n,
                    child: Box::new(fixed(n * width as usize, bytes)),
                },
            )
        };
        match self {
            Values::F64(_) => (DataType::Float64, fixed(count, bytes)),
            Values::F32(_) => (DataType::Float32, fixed(count, bytes)),
            Values::U32(_) => (
                DataType::Int {
                    bits: 32,
                    signed: false,
                },
                fixed(count, bytes),
            ),
            Values::U8(_) => (u8_type, fixed(count, bytes)),
            Values::F32x3(_) => vectors(count, 3, DataType::Float32, bytes),
            Values::F32x4(_) => vectors(count, 4, DataType::Float32, bytes),
            Values::U8x3(_) => vectors(count, 3, u8_type, bytes),
            Values::Strips(_) => {
                let points = strip_ends.last().copied().unwrap_or(0) as usize;
                let (point_type, point_array) = vectors(points, 3, DataType::Float32, bytes);
                (
                    DataType::List(Box::new(Field::new("item", false, point_type))),
                    Array::List {
                        offsets: strip_ends,
                        child: Box::new(point_array),
                    },
                )
            }
        }
    }
}

/// The Arrow field and array of one component column over `rows`.
fn component_column(c: &Component, rows: &[Values]) -> (Field, Array) {
    let (mut offsets, mut bytes, mut strip_ends) = (vec![0i32], Vec::new(), vec![0i32]);
    for r in rows {
        offsets.push(offsets[offsets.len() - 1] + r.len() as i32);
        r.append(&mut bytes, &mut strip_ends);
    }
    let count = offsets[offsets.len() - 1] as usize;
    let (item_type, child) = c.values.item_array(count, bytes, strip_ends);
    let name = format!("{}:{}", c.archetype, c.field);
    let field = Field {
        name: name.clone(),
        nullable: true,
        data_type: DataType::List(Box::new(Field::new("item", true, item_type))),
        metadata: vec![
            (
                "rerun:archetype".into(),
                format!("rerun.archetypes.{}", c.archetype),
            ),
            ("rerun:component".into(), name),
            (
                "rerun:component_type".into(),
                format!("rerun.components.{}", c.component_type),
            ),
            ("rerun:kind".into(), "data".into()),
        ],
    };
    let array = Array::List {
        offsets,
        child: Box::new(child),
    };
    (field, array)
}

/// The IPC payload of a chunk with id `id`.
fn chunk_payload(chunk: &OpenChunk, id: [u8; 16]) -> Vec<u8> {
    let sorted = |v: &[i64]| v.windows(2).all(|w| w[0] <= w[1]);
    let rows = chunk.row_ids.len();
    let mut fields = vec![Field {
        name: "rerun.controls.RowId".into(),
        nullable: false,
        data_type: DataType::FixedSizeBinary(16),
        metadata: vec![
            (
                "ARROW:extension:metadata".into(),
                r#"{"namespace":"row"}"#.into(),
            ),
            ("ARROW:extension:name".into(), "rerun.datatypes.TUID".into()),
            ("rerun:is_sorted".into(), "true".into()),
            ("rerun:kind".into(), "control".into()),
        ],
    }];
    let mut columns = vec![Array::Fixed {
        len: rows,
        bytes: chunk.row_ids.concat(),
    }];
    if let Some(time) = chunk.time {
        fields.push(Field {
            name: time.name().into(),
            nullable: true,
            data_type: time.data_type(),
            metadata: vec![
                ("rerun:index_name".into(), time.name().into()),
                ("rerun:is_sorted".into(), sorted(&chunk.times).to_string()),
                ("rerun:kind".into(), "index".into()),
            ],
        });
        columns.push(Array::Fixed {
            len: rows,
            bytes: chunk.times.iter().flat_map(|t| t.to_le_bytes()).collect(),
        });
    }
    for (c, values) in &chunk.columns {
        let (f, a) = component_column(c, values);
        fields.push(f);
        columns.push(a);
    }
    let metadata = vec![
        ("rerun:entity_path".into(), format!("/{}", chunk.entity)),
        ("rerun:id".into(), format!("chunk_{}", hex(&id))),
        ("sorbet:version".into(), SORBET_VERSION.into()),
    ];
    ipc::stream(&fields, &metadata, &columns, rows)
}

/// Upper-case hexadecimal of the time half and lower-case of the counter, as rerun prints ids.
fn hex(id: &[u8; 16]) -> String {
    let upper: String = id[..8].iter().map(|b| format!("{b:02X}")).collect();
    let lower: String = id[8..].iter().map(|b| format!("{b:02x}")).collect();
    upper + &lower
}

/// An `.rrd` file being written.
pub struct RrdWriter {
    out: BufWriter<File>,
    /// The encoded `StoreId` message every Arrow message names.
    store_id: Vec<u8>,
    ids: Tuids,
    open: Vec<OpenChunk>,
}

impl RrdWriter {
    /// Creates `path` and writes the stream header and the store info of a recording of
    /// application `application`.
    pub fn create(path: &Path, application: &str) -> std::io::Result<Self> {
        let mut ids = Tuids::new();
        let recording = format!("rec_{}", hex(&ids.next().bytes()).to_lowercase());
        let mut app = Vec::new();
        proto::bytes(&mut app, 1, application.as_bytes());
        let mut store_id = Vec::new();
        proto::uint(&mut store_id, 1, 1); // StoreKind::Recording
        proto::bytes(&mut store_id, 2, recording.as_bytes());
        proto::bytes(&mut store_id, 3, &app);
        let mut w = Self {
            out: BufWriter::new(File::create(path)?),
            store_id,
            ids,
            open: Vec::new(),
        };
        let mut header = b"RRF2".to_vec();
        header.extend_from_slice(&RERUN_VERSION);
        header.extend_from_slice(&[0, 2, 0, 0]); // no compression, protobuf
        w.out.write_all(&header)?;
        let info = w.store_info(application);
        w.message(KIND_STORE_INFO, &info)?;
        Ok(w)
    }

    /// The `SetStoreInfo` message.
    fn store_info(&mut self, application: &str) -> Vec<u8> {
        let mut extra = Vec::new();
        let source = format!("{application} {}", env!("CARGO_PKG_VERSION"));
        proto::bytes(&mut extra, 1, source.as_bytes());
        let mut store_source = Vec::new();
        proto::uint(&mut store_source, 1, 6); // StoreSourceKind::Other
        proto::bytes(&mut store_source, 2, &extra);
        let mut version = Vec::new();
        proto::uint(&mut version, 1, u32::from_le_bytes(RERUN_VERSION) as u64);
        let mut info = Vec::new();
        proto::bytes(&mut info, 2, &self.store_id);
        proto::bytes(&mut info, 5, &store_source);
        proto::bytes(&mut info, 6, &version);
        let mut m = Vec::new();
        proto::bytes(&mut m, 1, &proto::tuid(self.ids.next()));
        proto::bytes(&mut m, 2, &info);
        m
    }

    /// Writes one framed message.
    fn message(&mut self, kind: u64, body: &[u8]) -> std::io::Result<()> {
        self.out.write_all(&kind.to_le_bytes())?;
        self.out.write_all(&(body.len() as u64).to_le_bytes())?;
        self.out.write_all(body)
    }

    /// Logs `components` of `entity` at `time` (`None`: static, for the whole recording).
    pub fn log(
        &mut self,
        entity: &str,
        time: Option<Time>,
        components: Vec<Component>,
    ) -> std::io::Result<()> {
        let row_id = self.ids.next().bytes();
        let k = match (self.open.iter()).position(|c| c.takes(entity, time, &components)) {
            Some(k) => k,
            None => {
                self.open.push(OpenChunk {
                    entity: entity.to_string(),
                    time,
                    row_ids: Vec::new(),
                    times: Vec::new(),
                    columns: components.iter().map(|c| (c.clone(), Vec::new())).collect(),
                });
                self.open.len() - 1
            }
        };
        let chunk = &mut self.open[k];
        chunk.row_ids.push(row_id);
        chunk.times.extend(time.map(Time::value));
        for ((_, rows), c) in chunk.columns.iter_mut().zip(components) {
            rows.push(c.values);
        }
        if time.is_none() || chunk.row_ids.len() >= CHUNK_ROWS {
            let chunk = self.open.swap_remove(k);
            self.write_chunk(&chunk)?;
        }
        Ok(())
    }

    /// Writes `chunk` as one Arrow message.
    fn write_chunk(&mut self, chunk: &OpenChunk) -> std::io::Result<()> {
        let id = self.ids.next();
        let payload = chunk_payload(chunk, id.bytes());
        let mut m = Vec::with_capacity(payload.len() + 128);
        proto::bytes(&mut m, 1, &self.store_id);
        proto::uint(&mut m, 2, 1); // Compression::None
        proto::uint(&mut m, 3, payload.len() as u64);
        proto::uint(&mut m, 4, 1); // Encoding::ArrowIpc
        proto::bytes(&mut m, 5, &payload);
        proto::bytes(&mut m, 6, &proto::tuid(id));
        proto::uint(&mut m, 7, chunk.time.is_none() as u64);
        self.message(KIND_ARROW, &m)
    }

    /// Writes every open chunk and the end marker, and flushes the file to disk.
    pub fn finish(mut self) -> std::io::Result<()> {
        for chunk in std::mem::take(&mut self.open) {
            self.write_chunk(&chunk)?;
        }
        self.message(KIND_END, &[])?;
        let file = self.out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_match_the_protobuf_examples() {
        // The examples of the protobuf encoding guide: 1 and 150.
        let mut b = Vec::new();
        proto::varint(&mut b, 1);
        proto::varint(&mut b, 150);
        assert_eq!(b, vec![0x01, 0x96, 0x01]);
        let mut f = Vec::new();
        proto::uint(&mut f, 1, 150);
        assert_eq!(f, vec![0x08, 0x96, 0x01]);
    }

    #[test]
    fn row_ids_sort_as_bytes() {
        let a = Tuid {
            time_ns: 5,
            inc: 255,
        };
        let b = Tuid { inc: 256, ..a };
        let c = Tuid { time_ns: 6, inc: 0 };
        assert!(a.bytes() < b.bytes() && b.bytes() < c.bytes());
        let mut ids = Tuids::new();
        assert!(ids.next().bytes() < ids.next().bytes());
    }

    #[test]
    fn rows_of_one_entity_and_timeline_share_a_chunk() {
        let c = |v: f64| Component {
            archetype: "Scalars",
            field: "scalars",
            component_type: "Scalar",
            values: Values::F64(vec![v]),
        };
        let dir = std::env::temp_dir().join(format!("dexplan-rrd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = RrdWriter::create(&dir.join("a.rrd"), "test").unwrap();
        w.log("e", Some(Time::Sequence("step", 0)), vec![c(1.0)])
            .unwrap();
        w.log("e", Some(Time::Sequence("step", 1)), vec![c(2.0)])
            .unwrap();
        w.log("e", Some(Time::Seconds("t", 0.5)), vec![c(3.0)])
            .unwrap();
        assert_eq!(w.open.len(), 2);
        assert_eq!(w.open[0].times, vec![0, 1]);
        assert_eq!(w.open[1].times, vec![500_000_000]);
        w.finish().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
