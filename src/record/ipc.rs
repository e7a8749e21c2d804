//! Arrow IPC streams (a schema message, one record batch, the end-of-stream marker) for the
//! few Arrow types a recording holds: fixed-size binary, integers, floats, durations, lists and
//! fixed-size lists, never null. The layout follows the Arrow columnar format (flatbuffer
//! `Message` headers, 64-byte aligned body buffers, depth-first field nodes).

use flatbuffers::{FlatBufferBuilder, Push, WIPOffset};

/// Arrow's `MetadataVersion::V5`.
const METADATA_V5: i16 = 4;
/// `MessageHeader` union tags.
const HEADER_SCHEMA: u8 = 1;
const HEADER_RECORD_BATCH: u8 = 3;
/// Body buffers start at multiples of this [bytes].
const BODY_ALIGNMENT: usize = 64;

/// The Arrow type of a field.
#[derive(Debug, Clone, PartialEq)]
pub enum DataType {
    /// Binary values of this many bytes each.
    FixedSizeBinary(i32),
    /// Integers of `bits` bits.
    Int {
        /// 8, 32 or 64.
        bits: i32,
        /// Signed or not.
        signed: bool,
    },
    /// 32-bit floats.
    Float32,
    /// 64-bit floats.
    Float64,
    /// Durations in nanoseconds (64-bit).
    DurationNs,
    /// Variable-length lists of the child field.
    List(Box<Field>),
    /// Lists of exactly this many values of the child field.
    FixedSizeList(Box<Field>, i32),
}

/// A named, typed field with its metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Whether values may be null (none ever are here).
    pub nullable: bool,
    /// Its type.
    pub data_type: DataType,
    /// Key–value metadata.
    pub metadata: Vec<(String, String)>,
}

impl Field {
    /// A field without metadata.
    pub fn new(name: &str, nullable: bool, data_type: DataType) -> Self {
        Self {
            name: name.to_string(),
            nullable,
            data_type,
            metadata: Vec::new(),
        }
    }
}

/// The values of one column (or of a nested child), none null.
#[derive(Debug, Clone, PartialEq)]
pub enum Array {
    /// Values of a fixed-width type, little-endian, `len` of them.
    Fixed {
        /// Number of values.
        len: usize,
        /// Their bytes.
        bytes: Vec<u8>,
    },
    /// Lists: `offsets` (one more than lists) into the child's values.
    List {
        /// Start of every list, then the end of the last.
        offsets: Vec<i32>,
        /// The concatenated values.
        child: Box<Array>,
    },
    /// `len` lists of a fixed size over the child's values.
    FixedSizeList {
        /// Number of lists.
        len: usize,
        /// The concatenated values.
        child: Box<Array>,
    },
}

impl Array {
    /// Number of values at this level.
    fn len(&self) -> usize {
        match self {
            Array::Fixed { len, .. } | Array::FixedSizeList { len, .. } => *len,
            Array::List { offsets, .. } => offsets.len().saturating_sub(1),
        }
    }

    /// Appends this array's field nodes and buffers (validity first, always empty) depth-first,
    /// their bytes to `body`.
    fn write(&self, nodes: &mut Vec<Pair>, buffers: &mut Vec<Pair>, body: &mut Vec<u8>) {
        nodes.push(Pair(self.len() as i64, 0));
        buffers.push(Pair(body.len() as i64, 0));
        match self {
            Array::Fixed { bytes, .. } => body_buffer(buffers, body, bytes),
            Array::List { offsets, child } => {
                let bytes: Vec<u8> = offsets.iter().flat_map(|o| o.to_le_bytes()).collect();
                body_buffer(buffers, body, &bytes);
                child.write(nodes, buffers, body);
            }
            Array::FixedSizeList { child, .. } => child.write(nodes, buffers, body),
        }
    }
}

/// Appends `bytes` to `body` as one buffer, padded to [`BODY_ALIGNMENT`].
fn body_buffer(buffers: &mut Vec<Pair>, body: &mut Vec<u8>, bytes: &[u8]) {
    buffers.push(Pair(body.len() as i64, bytes.len() as i64));
    body.extend_from_slice(bytes);
    body.resize(body.len().next_multiple_of(BODY_ALIGNMENT), 0);
}

/// Two 64-bit integers: the layout of Arrow's `FieldNode` (length, null count) and `Buffer`
/// (offset, length) structs.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
struct Pair(i64, i64);

impl Push for Pair {
    type Output = Pair;

    unsafe fn push(&self, dst: &mut [u8], _written_len: usize) {
        dst[..8].copy_from_slice(&self.0.to_le_bytes());
        dst[8..16].copy_from_slice(&self.1.to_le_bytes());
    }
}

/// The vtable offset of a table's field number `id`.
fn slot(id: u16) -> u16 {
    4 + 2 * id
}

/// A vector of key–value tables.
fn key_values<'a>(
    fbb: &mut FlatBufferBuilder<'a>,
    metadata: &[(String, String)],
) -> WIPOffset<
    flatbuffers::Vector<'a, flatbuffers::ForwardsUOffset<flatbuffers::TableFinishedWIPOffset>>,
> {
    let tables: Vec<_> = metadata
        .iter()
        .map(|(k, v)| {
            let (k, v) = (fbb.create_string(k), fbb.create_string(v));
            let t = fbb.start_table();
            fbb.push_slot_always(slot(0), k);
            fbb.push_slot_always(slot(1), v);
            fbb.end_table(t)
        })
        .collect();
    fbb.create_vector(&tables)
}

/// The type table of `t` and its union tag.
fn type_table(
    fbb: &mut FlatBufferBuilder<'_>,
    t: &DataType,
) -> (u8, WIPOffset<flatbuffers::TableFinishedWIPOffset>) {
    let start = fbb.start_table();
    let tag = match t {
        DataType::Int { bits, signed } => {
            fbb.push_slot_always(slot(0), *bits);
            fbb.push_slot_always(slot(1), *signed);
            2
        }
        DataType::Float32 | DataType::Float64 => {
            let precision: i16 = if *t == DataType::Float32 { 1 } else { 2 };
            fbb.push_slot_always(slot(0), precision);
            3
        }
        DataType::List(_) => 12,
        DataType::FixedSizeBinary(width) => {
            fbb.push_slot_always(slot(0), *width);
            15
        }
        DataType::FixedSizeList(_, size) => {
            fbb.push_slot_always(slot(0), *size);
            16
        }
        DataType::DurationNs => {
            fbb.push_slot_always(slot(0), 3i16);
            18
        }
    };
    (tag, fbb.end_table(start))
}

/// The `Field` table of `f` and its children.
fn field_table(
    fbb: &mut FlatBufferBuilder<'_>,
    f: &Field,
) -> WIPOffset<flatbuffers::TableFinishedWIPOffset> {
    let children: Vec<_> = match &f.data_type {
        DataType::List(c) | DataType::FixedSizeList(c, _) => vec![field_table(fbb, c)],
        _ => Vec::new(),
    };
    let children = fbb.create_vector(&children);
    let metadata = key_values(fbb, &f.metadata);
    let name = fbb.create_string(&f.name);
    let (tag, ty) = type_table(fbb, &f.data_type);
    let start = fbb.start_table();
    fbb.push_slot_always(slot(0), name);
    fbb.push_slot_always(slot(1), f.nullable);
    fbb.push_slot_always(slot(2), tag);
    fbb.push_slot_always(slot(3), ty);
    fbb.push_slot_always(slot(5), children);
    if !f.metadata.is_empty() {
        fbb.push_slot_always(slot(6), metadata);
    }
    fbb.end_table(start)
}

/// Appends one encapsulated message: continuation marker, metadata size, the `Message`
/// flatbuffer (header `tag`, built by `header`) padded to 8 bytes, then `body`.
fn message(
    out: &mut Vec<u8>,
    tag: u8,
    body: &[u8],
    header: impl FnOnce(&mut FlatBufferBuilder<'_>) -> WIPOffset<flatbuffers::TableFinishedWIPOffset>,
) {
    let mut fbb = FlatBufferBuilder::new();
    let header = header(&mut fbb);
    let start = fbb.start_table();
    fbb.push_slot_always(slot(3), body.len() as i64);
    fbb.push_slot_always(slot(2), header);
    fbb.push_slot_always(slot(0), METADATA_V5);
    fbb.push_slot_always(slot(1), tag);
    let m = fbb.end_table(start);
    fbb.finish(m, None);
    let meta = fbb.finished_data();
    let padded = (8 + meta.len()).next_multiple_of(8) - 8;
    out.extend_from_slice(&u32::MAX.to_le_bytes());
    out.extend_from_slice(&(padded as i32).to_le_bytes());
    out.extend_from_slice(meta);
    out.resize(out.len() + padded - meta.len(), 0);
    out.extend_from_slice(body);
}

/// The IPC stream of one record batch: `fields` with schema `metadata`, and one array per field
/// (all of `rows` values at the top level).
pub fn stream(
    fields: &[Field],
    metadata: &[(String, String)],
    columns: &[Array],
    rows: usize,
) -> Vec<u8> {
    let mut out = Vec::new();
    message(&mut out, HEADER_SCHEMA, &[], |fbb| {
        let tables: Vec<_> = fields.iter().map(|f| field_table(fbb, f)).collect();
        let fields = fbb.create_vector(&tables);
        let metadata = key_values(fbb, metadata);
        let start = fbb.start_table();
        fbb.push_slot_always(slot(1), fields);
        fbb.push_slot_always(slot(2), metadata);
        fbb.end_table(start)
    });
    let (mut nodes, mut buffers, mut body) = (Vec::new(), Vec::new(), Vec::new());
    for c in columns {
        c.write(&mut nodes, &mut buffers, &mut body);
    }
    message(&mut out, HEADER_RECORD_BATCH, &body, |fbb| {
        let nodes = fbb.create_vector(&nodes);
        let buffers = fbb.create_vector(&buffers);
        let start = fbb.start_table();
        fbb.push_slot_always(slot(0), rows as i64);
        fbb.push_slot_always(slot(1), nodes);
        fbb.push_slot_always(slot(2), buffers);
        fbb.end_table(start)
    });
    out.extend_from_slice(&u32::MAX.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads the little-endian u32 at `at`.
    fn u32_at(b: &[u8], at: usize) -> u32 {
        u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }

    #[test]
    fn messages_are_framed_and_aligned() {
        let fields = [Field::new("x", false, DataType::Float64)];
        let values = Array::Fixed {
            len: 3,
            bytes: [1.0f64, 2.0, 3.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        };
        let b = stream(&fields, &[], &[values], 3);
        // Schema message: continuation, size (multiple of 8), flatbuffer.
        assert_eq!(u32_at(&b, 0), u32::MAX);
        let schema_len = u32_at(&b, 4) as usize;
        assert_eq!(schema_len % 8, 0);
        let batch = 8 + schema_len;
        assert_eq!(u32_at(&b, batch), u32::MAX);
        let batch_len = u32_at(&b, batch + 4) as usize;
        assert_eq!(batch_len % 8, 0);
        // The body: one validity buffer (empty) and 24 bytes of values padded to 64.
        let body = batch + 8 + batch_len;
        assert_eq!(&b[body..body + 8], &1.0f64.to_le_bytes());
        assert_eq!(
            b.len(),
            body + 64 + 8,
            "body, then the end-of-stream marker"
        );
        assert_eq!(&b[b.len() - 8..], &[255, 255, 255, 255, 0, 0, 0, 0]);
    }

    #[test]
    fn nested_arrays_write_nodes_depth_first() {
        let inner = Array::Fixed {
            len: 6,
            bytes: vec![0; 24],
        };
        let list = Array::List {
            offsets: vec![0, 1, 2],
            child: Box::new(Array::FixedSizeList {
                len: 2,
                child: Box::new(inner),
            }),
        };
        let (mut nodes, mut buffers, mut body) = (Vec::new(), Vec::new(), Vec::new());
        list.write(&mut nodes, &mut buffers, &mut body);
        assert_eq!(nodes, vec![Pair(2, 0), Pair(2, 0), Pair(6, 0)]);
        // list: validity + offsets; fixed-size list: validity; values: validity + data.
        assert_eq!(buffers.len(), 5);
        assert_eq!(buffers[1], Pair(0, 12));
        assert_eq!(buffers[4], Pair(64, 24));
        assert_eq!(body.len(), 128);
    }
}
