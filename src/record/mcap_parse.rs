//! A validating MCAP parser: every byte of a bag is checked before anything in it is believed.
//!
//! The mcap crate's readers trust a file's length fields (a flipped bit in a chunk header made
//! it allocate 2^57 bytes and abort, or overflow a capacity and panic) and its stream reader
//! checks neither the data-section nor the summary CRC. This module walks the records itself
//! ([MCAP spec](https://mcap.dev/spec): magic, then `opcode u8, length u64, body` records, then
//! the magic again) and
//!
//! - bounds every allocation by the file: a record's length must fit in what is left of the file,
//!   every field in what is left of its record; a chunk is decompressed into a buffer of exactly
//!   its declared uncompressed size, which must not exceed [`MAX_CHUNK_BYTES`] nor what zstd can
//!   physically expand its compressed bytes to ([`ZSTD_MAX_RATIO`]), and zstd never grows it;
//! - checks every CRC the format carries: each chunk's `uncompressed_crc`, each attachment's
//!   `crc`, the Data End record's `data_section_crc` (magic up to Data End) and the Footer's
//!   `summary_crc` (summary start through the Footer's offsets). A zero CRC means "not
//!   computed" in the spec and is accepted as such (our writer computes all of them);
//! - cross-checks what one record says about another: a chunk's time range, sizes and compression
//!   against its content, message indexes against the chunk's messages, and every summary record
//!   (schemas, channels, statistics, chunk, attachment and metadata indexes, summary offsets,
//!   the Footer's offsets) against the data section;
//! - refuses anything the spec does not define for the place it is in: a record with bytes
//!   left after its last field, a field running past its record, an unknown opcode (the spec lets
//!   readers skip those, but a damaged opcode would then silently swallow a chunk), a record of
//!   the wrong section, any byte after the closing magic.
//!
//! The result is all that was read before the first damage ([`McapFile::damage`] says what and
//! where): messages only ever come from chunks that decompressed to their declared size with a
//! matching CRC, so a damaged file yields an exact prefix of its messages, never changed ones.
//! Messages outside chunks and Metadata records carry no checksum of their own; only the
//! data-section CRC covers them. So in a damaged file whose data-section CRC did not verify,
//! messages outside chunks are dropped (a damaged opcode can turn a Message Index into a
//! plausible Message), and [`McapFile::metadata_verified`] is false.

use std::collections::BTreeMap;
use std::fmt;

/// The magic at both ends of an MCAP file (major version `0`).
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// The largest uncompressed chunk this reader allocates (1 GiB; writers close chunks at a few
/// hundred KiB to a few MiB, ours at 256 KiB).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;
/// The most zstd can expand its input: a 4-byte RLE block (3-byte block header, 1 byte) stands
/// for at most 128 KiB of output, so no valid frame decompresses to more than 32768 times its
/// size. A larger declared uncompressed size is damage, not data, and is refused before any
/// allocation.
pub const ZSTD_MAX_RATIO: u64 = 128 * 1024 / 4;

/// Opcode + length prefix of every record.
const RECORD_PREFIX: usize = 1 + 8;

/// The kind of an MCAP record (or the magic), by opcode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordKind {
    Magic,
    Header,
    Footer,
    Schema,
    Channel,
    Message,
    Chunk,
    MessageIndex,
    ChunkIndex,
    Attachment,
    AttachmentIndex,
    Statistics,
    Metadata,
    MetadataIndex,
    SummaryOffset,
    DataEnd,
    Unknown(u8),
}

impl RecordKind {
    pub fn from_opcode(opcode: u8) -> Self {
        match opcode {
            0x01 => Self::Header,
            0x02 => Self::Footer,
            0x03 => Self::Schema,
            0x04 => Self::Channel,
            0x05 => Self::Message,
            0x06 => Self::Chunk,
            0x07 => Self::MessageIndex,
            0x08 => Self::ChunkIndex,
            0x09 => Self::Attachment,
            0x0A => Self::AttachmentIndex,
            0x0B => Self::Statistics,
            0x0C => Self::Metadata,
            0x0D => Self::MetadataIndex,
            0x0E => Self::SummaryOffset,
            0x0F => Self::DataEnd,
            other => Self::Unknown(other),
        }
    }
}

impl fmt::Display for RecordKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Self::Magic => "magic",
            Self::Header => "Header record",
            Self::Footer => "Footer record",
            Self::Schema => "Schema record",
            Self::Channel => "Channel record",
            Self::Message => "Message record",
            Self::Chunk => "Chunk record",
            Self::MessageIndex => "Message Index record",
            Self::ChunkIndex => "Chunk Index record",
            Self::Attachment => "Attachment record",
            Self::AttachmentIndex => "Attachment Index record",
            Self::Statistics => "Statistics record",
            Self::Metadata => "Metadata record",
            Self::MetadataIndex => "Metadata Index record",
            Self::SummaryOffset => "Summary Offset record",
            Self::DataEnd => "Data End record",
            Self::Unknown(opcode) => return write!(f, "record with unknown opcode {opcode:#04x}"),
        };
        f.write_str(name)
    }
}

/// What is wrong with a record.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Problem {
    #[error("the file is empty")]
    Empty,
    #[error("it does not start with the MCAP magic: not an MCAP file")]
    NotMcap,
    /// The file ends in the middle of the magic or of a record: cut short (a killed recorder), or
    /// a length field is damaged.
    #[error(
        "the file ends inside it ({needed} bytes declared or needed, {left} left): the file was cut \
         short (e.g. the recorder was killed) or a length is damaged"
    )]
    EndsInside { needed: u64, left: u64 },
    /// The record's length is still the placeholder (all ones) a writer puts there until it
    /// closes the record: it stopped mid-chunk.
    #[error(
        "the writer never finished it (its length is still the placeholder): it stopped mid-record, e.g. it was killed"
    )]
    Unfinished,
    /// The file ends cleanly between records, before the footer.
    #[error("the file ends before its footer: the recorder did not finish (e.g. it was killed)")]
    EndsBeforeFooter,
    #[error("the closing magic is damaged")]
    BadEndMagic,
    #[error("{count} bytes follow the closing magic (e.g. something was appended to the file)")]
    TrailingBytes { count: u64 },
    #[error("a {found} where a {expected} must be")]
    Unexpected { found: RecordKind, expected: RecordKind },
    #[error("it may not appear {place}")]
    Misplaced { place: &'static str },
    #[error("this reader knows the MCAP records 0x01-0x0f only (a damaged opcode looks like this)")]
    UnknownOpcode,
    #[error("its field `{field}` needs {needed} bytes, the record has {left} left")]
    FieldOverrun { field: &'static str, needed: u64, left: u64 },
    #[error("{count} bytes are left after its last field")]
    ExtraBytes { count: u64 },
    #[error("its field `{field}` is not UTF-8")]
    NotUtf8 { field: &'static str },
    #[error("its field `{field}` holds the key {key} twice")]
    DuplicateKey { field: &'static str, key: String },
    #[error("compression `{0}` is not supported (only zstd and none)")]
    UnsupportedCompression(String),
    #[error(
        "it declares {declared} uncompressed bytes, more than {limit} (the allocation limit, or all \
         that {compressed} compressed bytes can expand to)"
    )]
    ChunkTooLarge { declared: u64, limit: u64, compressed: u64 },
    #[error("its zstd data does not decompress to the declared {declared} bytes: {detail}")]
    Decompression { declared: u64, detail: String },
    #[error("its {what} is {declared}, but {actual} is there")]
    SizeMismatch { what: &'static str, declared: u64, actual: u64 },
    #[error("the {what} CRC does not match: stored {stored:#010x}, computed {computed:#010x}")]
    CrcMismatch { what: &'static str, stored: u32, computed: u32 },
    #[error("it refers to channel {0}, which no earlier Channel record defines")]
    UnknownChannel(u16),
    #[error("it refers to schema {0}, which no earlier Schema record defines")]
    UnknownSchema(u16),
    #[error("it redefines {what} {id} differently")]
    Redefined { what: &'static str, id: u16 },
    #[error("its {what} is {stated}, but the data section has {actual}")]
    Disagrees { what: String, stated: String, actual: String },
    #[error(
        "its {listed} entries (log time, offset) are not those of the {actual} messages of channel \
         {channel} in the chunk before it"
    )]
    MessageIndexMismatch { channel: u16, listed: u64, actual: u64 },
    /// A record inside a chunk's decompressed data.
    #[error("in its decompressed data, the {record} at byte {offset}: {problem}")]
    InChunk { offset: u64, record: RecordKind, problem: Box<Problem> },
}

impl Problem {
    /// True when the file simply ends early (what a killed recorder leaves), as opposed to bytes
    /// that are there but wrong.
    pub fn is_truncation(&self) -> bool {
        matches!(self, Self::EndsInside { .. } | Self::EndsBeforeFooter | Self::Unfinished)
    }

    fn disagrees(what: impl Into<String>, stated: impl fmt::Debug, actual: impl fmt::Debug) -> Self {
        Self::Disagrees { what: what.into(), stated: format!("{stated:?}"), actual: format!("{actual:?}") }
    }
}

/// The first damage found in a file: which record, where, and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{record} at byte {offset}: {problem}")]
pub struct Damage {
    /// Byte offset of the record (its opcode) in the file.
    pub offset: u64,
    pub record: RecordKind,
    pub problem: Problem,
}

impl Damage {
    pub fn is_truncation(&self) -> bool {
        self.problem.is_truncation()
    }
}

/// The Header record.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    pub profile: String,
    pub library: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    pub id: u16,
    /// 0: no schema.
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    pub log_time: u64,
    pub create_time: u64,
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metadata {
    pub name: String,
    pub metadata: BTreeMap<String, String>,
}

/// Everything read from a file before its first damage.
#[derive(Debug, Clone, Default)]
pub struct McapFile {
    pub header: Option<Header>,
    pub schemas: BTreeMap<u16, Schema>,
    pub channels: BTreeMap<u16, Channel>,
    /// In file order; only from complete, CRC-checked chunks (or outside chunks).
    pub messages: Vec<Message>,
    /// Complete chunks read (decompressed, CRC-checked, content cross-checked).
    pub chunks: usize,
    pub attachments: Vec<Attachment>,
    pub metadata: Vec<Metadata>,
    /// True when the file has a summary section (Footer with a non-zero `summary_start`).
    pub has_summary: bool,
    /// True when a CRC covers the Metadata records: the data-section CRC matched, or the file is
    /// complete and undamaged (a writer may leave that CRC out).
    pub metadata_verified: bool,
    /// None: the whole file was read and every check passed.
    pub damage: Option<Damage>,
}

/// Reads and checks a whole MCAP file held in memory.
pub fn parse(bytes: &[u8]) -> McapFile {
    let mut parser = Parser {
        bytes,
        out: McapFile::default(),
        facts: DataFacts::default(),
        unchunked: Vec::new(),
        data_crc_verified: false,
    };
    match parser.run() {
        Ok(()) => parser.out.metadata_verified = true,
        Err(damage) => {
            parser.out.damage = Some(damage);
            parser.out.metadata_verified = parser.data_crc_verified;
            if !parser.data_crc_verified {
                let unchunked = std::mem::take(&mut parser.unchunked);
                let mut index = 0;
                parser.out.messages.retain(|_| {
                    index += 1;
                    unchunked.binary_search(&(index - 1)).is_err()
                });
            }
        }
    }
    parser.out
}

/// What the data section holds, for the summary's cross-checks.
#[derive(Debug, Default)]
struct DataFacts {
    chunks: Vec<ChunkFacts>,
    /// What an Attachment Index must state of each attachment.
    attachments: Vec<AttachmentFacts>,
    /// (offset, full record length, name) of each metadata record.
    metadata: Vec<(u64, u64, String)>,
    channel_message_counts: BTreeMap<u16, u64>,
    message_count: u64,
    time_range: Option<(u64, u64)>,
}

#[derive(Debug, PartialEq)]
struct ChunkFacts {
    offset: u64,
    /// The whole record, opcode and length prefix included (what a Chunk Index states).
    length: u64,
    message_start_time: u64,
    message_end_time: u64,
    compression: String,
    compressed_size: u64,
    uncompressed_size: u64,
    /// Per channel: (log time, offset in the decompressed data) of each message, in order.
    messages: BTreeMap<u16, Vec<(u64, u64)>>,
    /// Message Index records seen after it: channel -> file offset.
    message_index_offsets: BTreeMap<u16, u64>,
    /// Bytes from the end of the chunk to the end of its last Message Index.
    message_index_length: u64,
}

#[derive(Debug, PartialEq)]
struct AttachmentFacts {
    offset: u64,
    length: u64,
    log_time: u64,
    create_time: u64,
    data_size: u64,
    name: String,
    media_type: String,
}

/// One record's place in the file.
#[derive(Debug, Clone, Copy)]
struct RecordSpan {
    offset: u64,
    kind: RecordKind,
    /// Offset just past the record.
    end: usize,
}

/// Reads the fields of one record body, never past its end.
struct Fields<'a> {
    body: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    fn new(body: &'a [u8]) -> Self {
        Self { body, pos: 0 }
    }

    fn left(&self) -> usize {
        self.body.len() - self.pos
    }

    fn take(&mut self, n: u64, field: &'static str) -> Result<&'a [u8], Problem> {
        let left = self.left() as u64;
        if n > left {
            return Err(Problem::FieldOverrun { field, needed: n, left });
        }
        let start = self.pos;
        self.pos += n as usize;
        Ok(&self.body[start..self.pos])
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], Problem> {
        Ok(self.take(N as u64, field)?.try_into().expect("take returns N bytes"))
    }

    fn u8(&mut self, field: &'static str) -> Result<u8, Problem> {
        Ok(self.array::<1>(field)?[0])
    }

    fn u16(&mut self, field: &'static str) -> Result<u16, Problem> {
        Ok(u16::from_le_bytes(self.array(field)?))
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, Problem> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    fn u64(&mut self, field: &'static str) -> Result<u64, Problem> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }

    /// `uint32 length` then that many bytes.
    fn bytes_u32(&mut self, field: &'static str) -> Result<&'a [u8], Problem> {
        let n = self.u32(field)?;
        self.take(u64::from(n), field)
    }

    /// `uint64 length` then that many bytes.
    fn bytes_u64(&mut self, field: &'static str) -> Result<&'a [u8], Problem> {
        let n = self.u64(field)?;
        self.take(n, field)
    }

    fn string(&mut self, field: &'static str) -> Result<String, Problem> {
        let bytes = self.bytes_u32(field)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| Problem::NotUtf8 { field })
    }

    /// `Map<string, string>`: a `uint32` byte length, then key/value string pairs filling it.
    fn string_map(&mut self, field: &'static str) -> Result<BTreeMap<String, String>, Problem> {
        let mut inner = Fields::new(self.bytes_u32(field)?);
        let mut map = BTreeMap::new();
        while inner.left() > 0 {
            let key = inner.string(field)?;
            let value = inner.string(field)?;
            if map.contains_key(&key) {
                return Err(Problem::DuplicateKey { field, key });
            }
            map.insert(key, value);
        }
        Ok(map)
    }

    /// `Map<uint16, uint64>`.
    fn u16_u64_map(&mut self, field: &'static str) -> Result<BTreeMap<u16, u64>, Problem> {
        let mut inner = Fields::new(self.bytes_u32(field)?);
        let mut map = BTreeMap::new();
        while inner.left() > 0 {
            let key = inner.u16(field)?;
            let value = inner.u64(field)?;
            if map.insert(key, value).is_some() {
                return Err(Problem::DuplicateKey { field, key: key.to_string() });
            }
        }
        Ok(map)
    }

    /// The record must end exactly after its last field.
    fn end(self) -> Result<(), Problem> {
        match self.left() {
            0 => Ok(()),
            count => Err(Problem::ExtraBytes { count: count as u64 }),
        }
    }
}

/// The next record of `bytes` at `pos`: (opcode, body, offset past the record).
fn next_record(bytes: &[u8], pos: usize) -> Result<(u8, &[u8], usize), Problem> {
    let left = (bytes.len() - pos) as u64;
    if left < RECORD_PREFIX as u64 {
        return Err(Problem::EndsInside { needed: RECORD_PREFIX as u64, left });
    }
    let opcode = bytes[pos];
    let length = u64::from_le_bytes(bytes[pos + 1..pos + RECORD_PREFIX].try_into().expect("8 bytes"));
    let body_left = left - RECORD_PREFIX as u64;
    if length == u64::MAX {
        return Err(Problem::Unfinished);
    }
    if length > body_left {
        return Err(Problem::EndsInside { needed: length, left: body_left });
    }
    let start = pos + RECORD_PREFIX;
    let end = start + length as usize;
    Ok((opcode, &bytes[start..end], end))
}

fn parse_schema(body: &[u8]) -> Result<Schema, Problem> {
    let mut f = Fields::new(body);
    let id = f.u16("id")?;
    let name = f.string("name")?;
    let encoding = f.string("encoding")?;
    let data = f.bytes_u32("data")?.to_vec();
    f.end()?;
    Ok(Schema { id, name, encoding, data })
}

fn parse_channel(body: &[u8]) -> Result<Channel, Problem> {
    let mut f = Fields::new(body);
    let id = f.u16("id")?;
    let schema_id = f.u16("schema_id")?;
    let topic = f.string("topic")?;
    let message_encoding = f.string("message_encoding")?;
    let metadata = f.string_map("metadata")?;
    f.end()?;
    Ok(Channel { id, schema_id, topic, message_encoding, metadata })
}

fn parse_message(body: &[u8]) -> Result<Message, Problem> {
    let mut f = Fields::new(body);
    let channel_id = f.u16("channel_id")?;
    let sequence = f.u32("sequence")?;
    let log_time = f.u64("log_time")?;
    let publish_time = f.u64("publish_time")?;
    let left = f.left() as u64;
    let data = f.take(left, "data")?.to_vec();
    Ok(Message { channel_id, sequence, log_time, publish_time, data })
}

/// The records a summary section may hold, parsed.
enum SummaryRecord {
    Schema(Schema),
    Channel(Channel),
    Statistics(Statistics),
    ChunkIndex(ChunkIndex),
    AttachmentIndex(AttachmentFacts),
    MetadataIndex((u64, u64, String)),
    SummaryOffset { group_opcode: u8, group_start: u64, group_length: u64 },
}

#[derive(Debug)]
struct Statistics {
    message_count: u64,
    schema_count: u16,
    channel_count: u32,
    attachment_count: u32,
    metadata_count: u32,
    chunk_count: u32,
    message_start_time: u64,
    message_end_time: u64,
    channel_message_counts: BTreeMap<u16, u64>,
}

#[derive(Debug)]
struct ChunkIndex {
    message_start_time: u64,
    message_end_time: u64,
    chunk_start_offset: u64,
    chunk_length: u64,
    message_index_offsets: BTreeMap<u16, u64>,
    message_index_length: u64,
    compression: String,
    compressed_size: u64,
    uncompressed_size: u64,
}

fn parse_summary_record(kind: RecordKind, body: &[u8]) -> Result<SummaryRecord, Problem> {
    let mut f = Fields::new(body);
    let record = match kind {
        RecordKind::Schema => return parse_schema(body).map(SummaryRecord::Schema),
        RecordKind::Channel => return parse_channel(body).map(SummaryRecord::Channel),
        RecordKind::Statistics => SummaryRecord::Statistics(Statistics {
            message_count: f.u64("message_count")?,
            schema_count: f.u16("schema_count")?,
            channel_count: f.u32("channel_count")?,
            attachment_count: f.u32("attachment_count")?,
            metadata_count: f.u32("metadata_count")?,
            chunk_count: f.u32("chunk_count")?,
            message_start_time: f.u64("message_start_time")?,
            message_end_time: f.u64("message_end_time")?,
            channel_message_counts: f.u16_u64_map("channel_message_counts")?,
        }),
        RecordKind::ChunkIndex => SummaryRecord::ChunkIndex(ChunkIndex {
            message_start_time: f.u64("message_start_time")?,
            message_end_time: f.u64("message_end_time")?,
            chunk_start_offset: f.u64("chunk_start_offset")?,
            chunk_length: f.u64("chunk_length")?,
            message_index_offsets: f.u16_u64_map("message_index_offsets")?,
            message_index_length: f.u64("message_index_length")?,
            compression: f.string("compression")?,
            compressed_size: f.u64("compressed_size")?,
            uncompressed_size: f.u64("uncompressed_size")?,
        }),
        RecordKind::AttachmentIndex => SummaryRecord::AttachmentIndex(AttachmentFacts {
            offset: f.u64("offset")?,
            length: f.u64("length")?,
            log_time: f.u64("log_time")?,
            create_time: f.u64("create_time")?,
            data_size: f.u64("data_size")?,
            name: f.string("name")?,
            media_type: f.string("media_type")?,
        }),
        RecordKind::MetadataIndex => {
            SummaryRecord::MetadataIndex((f.u64("offset")?, f.u64("length")?, f.string("name")?))
        }
        RecordKind::SummaryOffset => SummaryRecord::SummaryOffset {
            group_opcode: f.u8("group_opcode")?,
            group_start: f.u64("group_start")?,
            group_length: f.u64("group_length")?,
        },
        _ => return Err(Problem::Misplaced { place: "in the summary section" }),
    };
    f.end()?;
    Ok(record)
}

struct Parser<'a> {
    bytes: &'a [u8],
    out: McapFile,
    facts: DataFacts,
    /// Indexes (into `out.messages`, increasing) of the messages read outside chunks.
    unchunked: Vec<usize>,
    /// The Data End's CRC was there and matched.
    data_crc_verified: bool,
}

impl Parser<'_> {
    fn run(&mut self) -> Result<(), Damage> {
        let bytes = self.bytes;
        let magic_damage = |problem| Damage { offset: 0, record: RecordKind::Magic, problem };
        if bytes.is_empty() {
            return Err(magic_damage(Problem::Empty));
        }
        if bytes.len() < MAGIC.len() {
            return Err(magic_damage(if MAGIC.starts_with(bytes) {
                Problem::EndsInside { needed: MAGIC.len() as u64, left: bytes.len() as u64 }
            } else {
                Problem::NotMcap
            }));
        }
        if &bytes[..MAGIC.len()] != MAGIC {
            return Err(magic_damage(Problem::NotMcap));
        }
        let mut pos = MAGIC.len();
        // The Header record.
        let (header, end) = self.record_at(pos)?;
        let damage = |problem| Damage { offset: pos as u64, record: header.kind, problem };
        if header.kind != RecordKind::Header {
            return Err(damage(Problem::Unexpected { found: header.kind, expected: RecordKind::Header }));
        }
        let mut f = Fields::new(&bytes[pos + RECORD_PREFIX..end]);
        let profile = f.string("profile").map_err(damage)?;
        let library = f.string("library").map_err(damage)?;
        f.end().map_err(damage)?;
        self.out.header = Some(Header { profile, library });
        pos = end;
        let data_end = self.data_section(pos)?;
        self.summary_section(data_end)
    }

    /// The record at `pos`, checked to lie within the file.
    fn record_at(&self, pos: usize) -> Result<(RecordSpan, usize), Damage> {
        if pos == self.bytes.len() {
            return Err(Damage {
                offset: pos as u64,
                record: RecordKind::Footer,
                problem: Problem::EndsBeforeFooter,
            });
        }
        let kind = RecordKind::from_opcode(self.bytes[pos]);
        let (_, _, end) = next_record(self.bytes, pos).map_err(|problem| Damage {
            offset: pos as u64,
            record: kind,
            problem,
        })?;
        Ok((RecordSpan { offset: pos as u64, kind, end }, end))
    }

    /// Reads the data section from `pos` through its Data End record; returns the offset just
    /// past the Data End.
    fn data_section(&mut self, mut pos: usize) -> Result<usize, Damage> {
        let bytes = self.bytes;
        // Message Index records belong to the chunk right before them.
        let mut indexed_chunk: Option<usize> = None;
        loop {
            let (span, end) = self.record_at(pos)?;
            let body = &bytes[pos + RECORD_PREFIX..end];
            let damage = |problem| Damage { offset: span.offset, record: span.kind, problem };
            if span.kind != RecordKind::MessageIndex
                && let Some(chunk) = indexed_chunk.take()
            {
                self.check_message_indexes_complete(chunk).map_err(|problem| Damage {
                    offset: self.facts.chunks[chunk].offset,
                    record: RecordKind::Chunk,
                    problem,
                })?;
            }
            match span.kind {
                RecordKind::Schema => {
                    let schema = parse_schema(body).map_err(damage)?;
                    self.define_schema(schema).map_err(damage)?;
                }
                RecordKind::Channel => {
                    let channel = parse_channel(body).map_err(damage)?;
                    self.define_channel(channel).map_err(damage)?;
                }
                RecordKind::Message => {
                    let message = parse_message(body).map_err(damage)?;
                    self.unchunked.push(self.out.messages.len());
                    self.take_message(message).map_err(damage)?;
                }
                RecordKind::Chunk => {
                    self.chunk(span.offset, body).map_err(damage)?;
                    indexed_chunk = Some(self.facts.chunks.len() - 1);
                }
                RecordKind::MessageIndex => {
                    let chunk = indexed_chunk.ok_or(damage(Problem::Misplaced {
                        place: "except right after a Chunk or another Message Index",
                    }))?;
                    self.message_index(chunk, span.offset, body).map_err(damage)?;
                }
                RecordKind::Attachment => self.attachment(span, body).map_err(damage)?,
                RecordKind::Metadata => {
                    let mut f = Fields::new(body);
                    let name = f.string("name").map_err(damage)?;
                    let metadata = f.string_map("metadata").map_err(damage)?;
                    f.end().map_err(damage)?;
                    self.facts.metadata.push((span.offset, (end as u64) - span.offset, name.clone()));
                    self.out.metadata.push(Metadata { name, metadata });
                }
                RecordKind::DataEnd => {
                    let mut f = Fields::new(body);
                    let stored = f.u32("data_section_crc").map_err(damage)?;
                    f.end().map_err(damage)?;
                    let computed = crc32fast::hash(&bytes[..pos]);
                    if stored != 0 && stored != computed {
                        return Err(damage(Problem::CrcMismatch { what: "data section", stored, computed }));
                    }
                    self.data_crc_verified = stored != 0;
                    return Ok(end);
                }
                RecordKind::Unknown(_) => return Err(damage(Problem::UnknownOpcode)),
                RecordKind::Footer => {
                    return Err(damage(Problem::Unexpected {
                        found: RecordKind::Footer,
                        expected: RecordKind::DataEnd,
                    }));
                }
                _ => return Err(damage(Problem::Misplaced { place: "in the data section" })),
            }
            pos = end;
        }
    }

    fn define_schema(&mut self, schema: Schema) -> Result<(), Problem> {
        if schema.id == 0 {
            return Err(Problem::Misplaced { place: "with id 0 (reserved for \"no schema\")" });
        }
        match self.out.schemas.get(&schema.id) {
            Some(known) if *known != schema => Err(Problem::Redefined { what: "schema", id: schema.id }),
            Some(_) => Ok(()),
            None => {
                self.out.schemas.insert(schema.id, schema);
                Ok(())
            }
        }
    }

    fn define_channel(&mut self, channel: Channel) -> Result<(), Problem> {
        if channel.schema_id != 0 && !self.out.schemas.contains_key(&channel.schema_id) {
            return Err(Problem::UnknownSchema(channel.schema_id));
        }
        match self.out.channels.get(&channel.id) {
            Some(known) if *known != channel => Err(Problem::Redefined { what: "channel", id: channel.id }),
            Some(_) => Ok(()),
            None => {
                self.out.channels.insert(channel.id, channel);
                Ok(())
            }
        }
    }

    fn take_message(&mut self, message: Message) -> Result<(), Problem> {
        if !self.out.channels.contains_key(&message.channel_id) {
            return Err(Problem::UnknownChannel(message.channel_id));
        }
        let facts = &mut self.facts;
        *facts.channel_message_counts.entry(message.channel_id).or_insert(0) += 1;
        facts.message_count += 1;
        let t = message.log_time;
        facts.time_range = Some(facts.time_range.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        self.out.messages.push(message);
        Ok(())
    }

    /// Decompresses (bounded), CRC-checks and reads one chunk; its messages are kept only when
    /// all of it is right.
    fn chunk(&mut self, offset: u64, body: &[u8]) -> Result<(), Problem> {
        let mut f = Fields::new(body);
        let message_start_time = f.u64("message_start_time")?;
        let message_end_time = f.u64("message_end_time")?;
        let uncompressed_size = f.u64("uncompressed_size")?;
        let uncompressed_crc = f.u32("uncompressed_crc")?;
        let compression = f.string("compression")?;
        let compressed = f.bytes_u64("records")?;
        f.end()?;
        let compressed_size = compressed.len() as u64;
        let decompressed;
        let records: &[u8] = match compression.as_str() {
            "" => {
                if uncompressed_size != compressed_size {
                    return Err(Problem::SizeMismatch {
                        what: "uncompressed size (of an uncompressed chunk)",
                        declared: uncompressed_size,
                        actual: compressed_size,
                    });
                }
                compressed
            }
            "zstd" => {
                let limit = MAX_CHUNK_BYTES.min(compressed_size.saturating_mul(ZSTD_MAX_RATIO));
                if uncompressed_size > limit {
                    return Err(Problem::ChunkTooLarge {
                        declared: uncompressed_size,
                        limit,
                        compressed: compressed_size,
                    });
                }
                decompressed = decompress_zstd(compressed, uncompressed_size)?;
                &decompressed
            }
            other => return Err(Problem::UnsupportedCompression(other.to_owned())),
        };
        if uncompressed_crc != 0 {
            let computed = crc32fast::hash(records);
            if computed != uncompressed_crc {
                return Err(Problem::CrcMismatch { what: "chunk", stored: uncompressed_crc, computed });
            }
        }
        // The records inside: schemas, channels, messages only. Nothing is kept until the whole
        // chunk has been read.
        let mut messages = Vec::new();
        let mut positions: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
        let (schemas_before, channels_before) = (self.out.schemas.clone(), self.out.channels.clone());
        let mut pos = 0usize;
        let result = (|| {
            while pos < records.len() {
                let kind = RecordKind::from_opcode(records[pos]);
                let inner = |problem| Problem::InChunk {
                    offset: pos as u64,
                    record: kind,
                    problem: Box::new(problem),
                };
                let (_, body, end) = next_record(records, pos).map_err(inner)?;
                match kind {
                    RecordKind::Schema => {
                        let schema = parse_schema(body).map_err(inner)?;
                        self.define_schema(schema).map_err(inner)?;
                    }
                    RecordKind::Channel => {
                        let channel = parse_channel(body).map_err(inner)?;
                        self.define_channel(channel).map_err(inner)?;
                    }
                    RecordKind::Message => {
                        let message = parse_message(body).map_err(inner)?;
                        if !self.out.channels.contains_key(&message.channel_id) {
                            return Err(inner(Problem::UnknownChannel(message.channel_id)));
                        }
                        positions.entry(message.channel_id).or_default().push((message.log_time, pos as u64));
                        messages.push(message);
                    }
                    RecordKind::Unknown(_) => return Err(inner(Problem::UnknownOpcode)),
                    _ => return Err(inner(Problem::Misplaced { place: "inside a chunk" })),
                }
                pos = end;
            }
            let range = messages.iter().fold(None, |range: Option<(u64, u64)>, m| {
                Some(range.map_or((m.log_time, m.log_time), |(a, b)| (a.min(m.log_time), b.max(m.log_time))))
            });
            let stated = (message_start_time, message_end_time);
            if range.unwrap_or((0, 0)) != stated {
                return Err(Problem::disagrees("message time range", stated, range.unwrap_or((0, 0))));
            }
            Ok(())
        })();
        if let Err(problem) = result {
            // A chunk is all or nothing: forget what its records defined.
            self.out.schemas = schemas_before;
            self.out.channels = channels_before;
            return Err(problem);
        }
        for message in messages {
            self.take_message(message)?;
        }
        self.out.chunks += 1;
        self.facts.chunks.push(ChunkFacts {
            offset,
            length: (RECORD_PREFIX + body.len()) as u64,
            message_start_time,
            message_end_time,
            compression,
            compressed_size,
            uncompressed_size,
            messages: positions,
            message_index_offsets: BTreeMap::new(),
            message_index_length: 0,
        });
        Ok(())
    }

    /// A Message Index after chunk `chunk`: it must list exactly that chunk's messages of its
    /// channel (log times and offsets).
    fn message_index(&mut self, chunk: usize, offset: u64, body: &[u8]) -> Result<(), Problem> {
        let mut f = Fields::new(body);
        let channel_id = f.u16("channel_id")?;
        let mut inner = Fields::new(f.bytes_u32("records")?);
        f.end()?;
        let mut entries = Vec::with_capacity(inner.left() / 16);
        while inner.left() > 0 {
            entries.push((inner.u64("records")?, inner.u64("records")?));
        }
        let facts = &mut self.facts.chunks[chunk];
        let mut listed = entries.clone();
        listed.sort_unstable();
        let mut actual = facts.messages.get(&channel_id).cloned().unwrap_or_default();
        actual.sort_unstable();
        if listed != actual {
            return Err(Problem::MessageIndexMismatch {
                channel: channel_id,
                listed: entries.len() as u64,
                actual: actual.len() as u64,
            });
        }
        if facts.message_index_offsets.insert(channel_id, offset).is_some() {
            return Err(Problem::Redefined { what: "the message index of channel", id: channel_id });
        }
        facts.message_index_length =
            offset + (RECORD_PREFIX + body.len()) as u64 - (facts.offset + facts.length);
        Ok(())
    }

    /// A chunk followed by Message Indexes must have one for every channel it holds messages of.
    fn check_message_indexes_complete(&self, chunk: usize) -> Result<(), Problem> {
        let facts = &self.facts.chunks[chunk];
        if facts.message_index_offsets.is_empty() {
            return Ok(()); // Written without message indexes (allowed).
        }
        let with_messages: Vec<u16> = facts.messages.keys().copied().collect();
        let indexed: Vec<u16> =
            facts.message_index_offsets.keys().copied().filter(|c| facts.messages.contains_key(c)).collect();
        if with_messages != indexed {
            return Err(Problem::disagrees(
                "Message Indexes after it cover channels",
                indexed,
                with_messages,
            ));
        }
        Ok(())
    }

    fn attachment(&mut self, span: RecordSpan, body: &[u8]) -> Result<(), Problem> {
        let mut f = Fields::new(body);
        let log_time = f.u64("log_time")?;
        let create_time = f.u64("create_time")?;
        let name = f.string("name")?;
        let media_type = f.string("media_type")?;
        let data = f.bytes_u64("data")?;
        let covered = f.pos;
        let stored = f.u32("crc")?;
        f.end()?;
        if stored != 0 {
            let computed = crc32fast::hash(&body[..covered]);
            if stored != computed {
                return Err(Problem::CrcMismatch { what: "attachment", stored, computed });
            }
        }
        self.facts.attachments.push(AttachmentFacts {
            offset: span.offset,
            length: span.end as u64 - span.offset,
            log_time,
            create_time,
            data_size: data.len() as u64,
            name: name.clone(),
            media_type: media_type.clone(),
        });
        self.out.attachments.push(Attachment {
            log_time,
            create_time,
            name,
            media_type,
            data: data.to_vec(),
        });
        Ok(())
    }

    /// Reads the summary section (from `start`, just past the Data End), the Footer and the
    /// closing magic, then cross-checks the summary against the data section.
    fn summary_section(&mut self, start: usize) -> Result<(), Damage> {
        let bytes = self.bytes;
        let mut records: Vec<(RecordSpan, SummaryRecord)> = Vec::new();
        let mut pos = start;
        let (footer, footer_end) = loop {
            let (span, end) = self.record_at(pos)?;
            if span.kind == RecordKind::Footer {
                break (span, end);
            }
            let damage = |problem| Damage { offset: span.offset, record: span.kind, problem };
            if let RecordKind::Unknown(_) = span.kind {
                return Err(damage(Problem::UnknownOpcode));
            }
            let record = parse_summary_record(span.kind, &bytes[pos + RECORD_PREFIX..end]).map_err(damage)?;
            let after_offsets =
                records.last().is_some_and(|(_, r)| matches!(r, SummaryRecord::SummaryOffset { .. }));
            if after_offsets && !matches!(record, SummaryRecord::SummaryOffset { .. }) {
                return Err(damage(Problem::Misplaced { place: "after the Summary Offset records" }));
            }
            records.push((span, record));
            pos = end;
        };
        let damage = |problem| Damage { offset: footer.offset, record: RecordKind::Footer, problem };
        let body = &self.bytes[footer.offset as usize + RECORD_PREFIX..footer_end];
        let mut f = Fields::new(body);
        let summary_start = f.u64("summary_start").map_err(damage)?;
        let summary_offset_start = f.u64("summary_offset_start").map_err(damage)?;
        let stored = f.u32("summary_crc").map_err(damage)?;
        f.end().map_err(damage)?;
        if stored != 0 {
            let computed = crc32fast::hash(&self.bytes[start..footer_end - 4]);
            if stored != computed {
                return Err(damage(Problem::CrcMismatch { what: "summary", stored, computed }));
            }
        }
        // The closing magic, and nothing after it.
        let left = (self.bytes.len() - footer_end) as u64;
        let magic_damage = |problem| Damage { offset: footer_end as u64, record: RecordKind::Magic, problem };
        if left < MAGIC.len() as u64 {
            return Err(magic_damage(if MAGIC.starts_with(&self.bytes[footer_end..]) {
                Problem::EndsInside { needed: MAGIC.len() as u64, left }
            } else {
                Problem::BadEndMagic
            }));
        }
        if &self.bytes[footer_end..footer_end + MAGIC.len()] != MAGIC {
            return Err(magic_damage(Problem::BadEndMagic));
        }
        if left > MAGIC.len() as u64 {
            return Err(Damage {
                offset: (footer_end + MAGIC.len()) as u64,
                record: RecordKind::Magic,
                problem: Problem::TrailingBytes { count: left - MAGIC.len() as u64 },
            });
        }
        // The Footer's offsets.
        let first_offset = records
            .iter()
            .find(|(_, r)| matches!(r, SummaryRecord::SummaryOffset { .. }))
            .map_or(0, |(s, _)| s.offset);
        let expected_start = if records.is_empty() { 0 } else { start as u64 };
        if summary_start != expected_start {
            return Err(damage(Problem::disagrees("summary_start", summary_start, expected_start)));
        }
        if summary_offset_start != first_offset {
            return Err(damage(Problem::disagrees(
                "summary_offset_start",
                summary_offset_start,
                first_offset,
            )));
        }
        self.out.has_summary = summary_start != 0;
        self.cross_check(&records, start as u64, first_offset)
    }

    /// Every summary record against the data section.
    fn cross_check(
        &self,
        records: &[(RecordSpan, SummaryRecord)],
        start: u64,
        offsets_start: u64,
    ) -> Result<(), Damage> {
        let facts = &self.facts;
        let (mut chunk_indexes, mut attachment_indexes, mut metadata_indexes) =
            (Vec::new(), Vec::new(), Vec::new());
        let (mut schemas, mut channels) = (BTreeMap::new(), BTreeMap::new());
        for (span, record) in records {
            let damage = |problem| Damage { offset: span.offset, record: span.kind, problem };
            match record {
                SummaryRecord::Schema(schema) => {
                    if self.out.schemas.get(&schema.id) != Some(schema) {
                        return Err(damage(Problem::disagrees(
                            format!("schema {}", schema.id),
                            &schema.name,
                            self.out.schemas.get(&schema.id).map(|s| &s.name),
                        )));
                    }
                    schemas.insert(schema.id, ());
                }
                SummaryRecord::Channel(channel) => {
                    if self.out.channels.get(&channel.id) != Some(channel) {
                        return Err(damage(Problem::disagrees(
                            format!("channel {}", channel.id),
                            &channel.topic,
                            self.out.channels.get(&channel.id).map(|c| &c.topic),
                        )));
                    }
                    channels.insert(channel.id, ());
                }
                SummaryRecord::Statistics(stats) => self.check_statistics(stats).map_err(damage)?,
                SummaryRecord::ChunkIndex(index) => chunk_indexes.push((span, index)),
                SummaryRecord::AttachmentIndex(index) => attachment_indexes.push((span, index)),
                SummaryRecord::MetadataIndex(index) => metadata_indexes.push((span, index)),
                SummaryRecord::SummaryOffset { group_opcode, group_start, group_length } => {
                    let group = RecordKind::from_opcode(*group_opcode);
                    let members: Vec<&RecordSpan> = records
                        .iter()
                        .map(|(s, _)| s)
                        .filter(|s| s.kind == group && s.offset < offsets_start)
                        .collect();
                    let actual = match (members.first(), members.last()) {
                        (Some(first), Some(last)) => (first.offset, last.end as u64 - first.offset),
                        _ => (0, 0),
                    };
                    let contiguous = records
                        .iter()
                        .map(|(s, _)| s)
                        .filter(|s| s.offset >= actual.0 && s.offset < actual.0 + actual.1)
                        .all(|s| s.kind == group);
                    if (*group_start, *group_length) != actual || members.is_empty() || !contiguous {
                        return Err(damage(Problem::disagrees(
                            format!("group of {group}s (start, length)"),
                            (group_start, group_length),
                            actual,
                        )));
                    }
                }
            }
        }
        if let Some((span, _)) = records.first()
            && (!schemas.is_empty() || !channels.is_empty())
            && (schemas.len() != self.out.schemas.len() || channels.len() != self.out.channels.len())
        {
            return Err(Damage {
                offset: span.offset,
                record: span.kind,
                problem: Problem::disagrees(
                    "number of schemas and channels",
                    (schemas.len(), channels.len()),
                    (self.out.schemas.len(), self.out.channels.len()),
                ),
            });
        }
        // Indexes: none, or exactly one per record, in file order, stating what the record is.
        let footer_damage = |what: &str, stated: usize, actual: usize| Damage {
            offset: start,
            record: records.first().map_or(RecordKind::Footer, |(s, _)| s.kind),
            problem: Problem::disagrees(what, stated, actual),
        };
        if !chunk_indexes.is_empty() && chunk_indexes.len() != facts.chunks.len() {
            return Err(footer_damage("number of Chunk Indexes", chunk_indexes.len(), facts.chunks.len()));
        }
        for ((span, index), chunk) in chunk_indexes.iter().zip(&facts.chunks) {
            let stated = (
                index.chunk_start_offset,
                index.chunk_length,
                index.message_start_time,
                index.message_end_time,
                &index.compression,
                index.compressed_size,
                index.uncompressed_size,
                &index.message_index_offsets,
                index.message_index_length,
            );
            let actual = (
                chunk.offset,
                chunk.length,
                chunk.message_start_time,
                chunk.message_end_time,
                &chunk.compression,
                chunk.compressed_size,
                chunk.uncompressed_size,
                &chunk.message_index_offsets,
                chunk.message_index_length,
            );
            if stated != actual {
                return Err(Damage {
                    offset: span.offset,
                    record: span.kind,
                    problem: Problem::disagrees(
                        "chunk (offset, length, times, compression, sizes, message indexes)",
                        stated,
                        actual,
                    ),
                });
            }
        }
        if !attachment_indexes.is_empty() && attachment_indexes.len() != facts.attachments.len() {
            return Err(footer_damage(
                "number of Attachment Indexes",
                attachment_indexes.len(),
                facts.attachments.len(),
            ));
        }
        for ((span, index), actual) in attachment_indexes.iter().zip(&facts.attachments) {
            if *index != actual {
                return Err(Damage {
                    offset: span.offset,
                    record: span.kind,
                    problem: Problem::disagrees("attachment", index, actual),
                });
            }
        }
        if !metadata_indexes.is_empty() && metadata_indexes.len() != facts.metadata.len() {
            return Err(footer_damage(
                "number of Metadata Indexes",
                metadata_indexes.len(),
                facts.metadata.len(),
            ));
        }
        for ((span, index), actual) in metadata_indexes.iter().zip(&facts.metadata) {
            if *index != actual {
                return Err(Damage {
                    offset: span.offset,
                    record: span.kind,
                    problem: Problem::disagrees("metadata record (offset, length, name)", index, actual),
                });
            }
        }
        Ok(())
    }

    fn check_statistics(&self, stats: &Statistics) -> Result<(), Problem> {
        let facts = &self.facts;
        let (start, end) = facts.time_range.unwrap_or((0, 0));
        let counts: BTreeMap<u16, u64> =
            stats.channel_message_counts.iter().filter(|(_, n)| **n > 0).map(|(c, n)| (*c, *n)).collect();
        let checks: [(&str, u64, u64); 8] = [
            ("message_count", stats.message_count, facts.message_count),
            ("schema_count", stats.schema_count.into(), self.out.schemas.len() as u64),
            ("channel_count", stats.channel_count.into(), self.out.channels.len() as u64),
            ("attachment_count", stats.attachment_count.into(), facts.attachments.len() as u64),
            ("metadata_count", stats.metadata_count.into(), facts.metadata.len() as u64),
            ("chunk_count", stats.chunk_count.into(), facts.chunks.len() as u64),
            ("message_start_time", stats.message_start_time, start),
            ("message_end_time", stats.message_end_time, end),
        ];
        for (what, stated, actual) in checks {
            if stated != actual {
                return Err(Problem::disagrees(what, stated, actual));
            }
        }
        if counts != facts.channel_message_counts {
            return Err(Problem::disagrees("channel_message_counts", counts, &facts.channel_message_counts));
        }
        Ok(())
    }
}

/// zstd data into a buffer of exactly `declared` bytes: zstd may not write more (the buffer never
/// grows), and must fill it.
fn decompress_zstd(compressed: &[u8], declared: u64) -> Result<Vec<u8>, Problem> {
    let fail = |detail: String| Problem::Decompression { declared, detail };
    let mut out = Vec::with_capacity(declared as usize);
    let mut decompressor = zstd::bulk::Decompressor::new().map_err(|e| fail(e.to_string()))?;
    let written = decompressor.decompress_to_buffer(compressed, &mut out).map_err(|e| fail(e.to_string()))?;
    if written as u64 != declared || out.len() as u64 != declared {
        return Err(Problem::SizeMismatch { what: "uncompressed size", declared, actual: written as u64 });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zstd_ratio_bound_holds_for_the_best_case_input() {
        // All zeros compress best (RLE blocks).
        let zeros = vec![0u8; 8 << 20];
        let compressed = zstd::bulk::compress(&zeros, 19).unwrap();
        assert!((compressed.len() as u64) * ZSTD_MAX_RATIO >= zeros.len() as u64, "{}", compressed.len());
        assert_eq!(decompress_zstd(&compressed, zeros.len() as u64).unwrap(), zeros);
        // One byte more or less than the data holds is refused, without growing the buffer.
        assert!(decompress_zstd(&compressed, zeros.len() as u64 - 1).is_err());
        assert!(matches!(
            decompress_zstd(&compressed, zeros.len() as u64 + 1),
            Err(Problem::SizeMismatch { .. })
        ));
    }

    #[test]
    fn not_mcap_and_cut_magic_are_told_apart() {
        assert_eq!(parse(b"").damage.unwrap().problem, Problem::Empty);
        assert_eq!(parse(b"hello").damage.unwrap().problem, Problem::NotMcap);
        assert!(parse(&MAGIC[..5]).damage.unwrap().is_truncation());
        assert!(parse(MAGIC).damage.unwrap().is_truncation());
    }
}
