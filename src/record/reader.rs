//! Streaming reader of MCAP files: one record at a time from disk (bounded memory, any file
//! size), complete files and the readable part of truncated ones (mcap linear mode), with a
//! clear error for anything that is not a readable MCAP file. Never panics on bad input.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use super::Error;

/// MCAP magic bytes.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";
/// Largest record accepted: a corrupt length field must not make us allocate gigabytes.
const RECORD_LIMIT: usize = 1 << 28;

/// A record-by-record reader.
pub struct Reader {
    file: File,
    lr: LinearReader,
    path: PathBuf,
    offset: u64,
    messages: u64,
    done: bool,
}

impl Reader {
    /// Open `path` and check that it is an MCAP file.
    pub fn open(path: &Path) -> Result<Self, Error> {
        let open = |source| Error::Open {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::open(path).map_err(open)?;
        let len = file.metadata().map_err(open)?.len();
        if len == 0 {
            return Err(Error::Empty(path.to_path_buf()));
        }
        let mut magic = [0u8; 8];
        let n = read_full(&mut file, &mut magic).map_err(open)?;
        if n < MAGIC.len() || magic != MAGIC {
            return Err(Error::NotMcap(path.to_path_buf()));
        }
        file.seek(SeekFrom::Start(0)).map_err(open)?;
        Ok(Reader {
            file,
            lr: LinearReader::new_with_options(
                LinearReaderOptions::default()
                    .with_validate_chunk_crcs(true)
                    .with_validate_data_section_crc(true)
                    .with_validate_summary_section_crc(true)
                    .with_record_length_limit(RECORD_LIMIT),
            ),
            path: path.to_path_buf(),
            offset: 0,
            messages: 0,
            done: false,
        })
    }

    /// The next record (messages inside chunks are yielded one by one), `None` at a clean end.
    pub fn next_record(&mut self) -> Result<Option<Record<'static>>, Error> {
        if self.done {
            return Ok(None);
        }
        loop {
            let Some(event) = self.lr.next_event() else {
                self.done = true;
                return Ok(None);
            };
            match event {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let buf = self.lr.insert(n.clamp(1, 1 << 20));
                    let k = match self.file.read(buf) {
                        Ok(k) => k,
                        Err(source) => {
                            self.done = true;
                            return Err(Error::Read {
                                path: self.path.clone(),
                                source,
                            });
                        }
                    };
                    self.offset += k as u64;
                    self.lr.notify_read(k);
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    match mcap::parse_record(opcode, data) {
                        Ok(r) => {
                            if matches!(r, Record::Message { .. }) {
                                self.messages += 1;
                            }
                            return Ok(Some(r.into_owned()));
                        }
                        Err(e) => return Err(self.fail(e)),
                    }
                }
                Err(e) => return Err(self.fail(e)),
            }
        }
    }

    /// Bytes of the file read so far.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    fn fail(&mut self, e: McapError) -> Error {
        self.done = true;
        match e {
            McapError::UnexpectedEof | McapError::UnexpectedEoc => Error::Truncated {
                path: self.path.clone(),
                offset: self.offset,
                messages: self.messages,
            },
            McapError::BadMagic if self.offset <= 8 => Error::NotMcap(self.path.clone()),
            source => match chunk_containing(&self.path, self.offset) {
                Some((chunk, offset)) => Error::BadChunk {
                    path: self.path.clone(),
                    chunk,
                    offset,
                    source,
                },
                None => Error::Corrupt {
                    path: self.path.clone(),
                    offset: self.offset,
                    source,
                },
            },
        }
    }
}

/// MCAP opcode of a chunk record.
const CHUNK_OPCODE: u8 = 0x06;

/// The chunk (index from 0, start offset) whose record holds the byte just before `pos`, found
/// by walking the top-level records' (opcode, length) headers from the start; each step moves
/// at least 9 bytes forward and the walk stops at `pos`.
fn chunk_containing(path: &Path, pos: u64) -> Option<(u64, u64)> {
    let mut f = File::open(path).ok()?;
    let mut at = MAGIC.len() as u64;
    let mut index = 0;
    let mut head = [0u8; 9];
    while at < pos {
        f.seek(SeekFrom::Start(at)).ok()?;
        if read_full(&mut f, &mut head).ok()? < head.len() {
            return None;
        }
        let len = u64::from_le_bytes(head[1..].try_into().ok()?);
        let end = at.checked_add(9)?.checked_add(len)?;
        if head[0] == CHUNK_OPCODE {
            if pos <= end {
                return Some((index, at));
            }
            index += 1;
        }
        at = end;
    }
    None
}

fn read_full(f: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// One channel of a scanned file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub count: u64,
    pub first_log_time: Option<u64>,
    pub last_log_time: Option<u64>,
}

/// Everything a linear pass over a file finds (for `replay --info`).
#[derive(Debug, Default)]
pub struct Scan {
    pub profile: String,
    pub library: String,
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Schema id -> (name, encoding, data).
    pub schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    /// Metadata records in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub messages: u64,
    /// Whether the file ended with a footer and the closing magic (finalized).
    pub complete: bool,
    /// Why the pass stopped early, if it did (truncated or corrupt); what came before is kept.
    pub problem: Option<Error>,
}

impl Scan {
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }

    /// First and last log time over every channel.
    pub fn time_range(&self) -> Option<(u64, u64)> {
        let first = self
            .channels
            .values()
            .filter_map(|c| c.first_log_time)
            .min()?;
        let last = self
            .channels
            .values()
            .filter_map(|c| c.last_log_time)
            .max()?;
        Some((first, last))
    }
}

/// Read a whole file linearly. Fails only if it cannot be opened or is not MCAP at all;
/// truncation and corruption later in the file end the pass and are reported in
/// [`Scan::problem`].
pub fn scan(path: &Path) -> Result<Scan, Error> {
    let mut r = Reader::open(path)?;
    let mut s = Scan::default();
    loop {
        match r.next_record() {
            Ok(None) => {
                s.complete = true;
                break;
            }
            Err(e) => {
                s.problem = Some(e);
                break;
            }
            Ok(Some(rec)) => match rec {
                Record::Header(h) => {
                    s.profile = h.profile;
                    s.library = h.library;
                }
                Record::Schema { header, data } => {
                    s.schemas
                        .insert(header.id, (header.name, header.encoding, data.into_owned()));
                }
                Record::Channel(c) => {
                    let (schema_name, schema_encoding) = s
                        .schemas
                        .get(&c.schema_id)
                        .map(|(n, e, _)| (n.clone(), e.clone()))
                        .unwrap_or_default();
                    s.channels.entry(c.id).or_insert(ChannelInfo {
                        id: c.id,
                        topic: c.topic,
                        schema_name,
                        schema_encoding,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                        ..ChannelInfo::default()
                    });
                }
                Record::Message { header, .. } => {
                    s.messages += 1;
                    if let Some(c) = s.channels.get_mut(&header.channel_id) {
                        c.count += 1;
                        let t = header.log_time;
                        c.first_log_time = Some(c.first_log_time.map_or(t, |f| f.min(t)));
                        c.last_log_time = Some(c.last_log_time.map_or(t, |l| l.max(t)));
                    }
                }
                Record::Metadata(m) => s.metadata.push((m.name, m.metadata)),
                _ => {}
            },
        }
    }
    Ok(s)
}
