//! The recorder: an MCAP writer on its own thread behind a bounded queue.
//!
//! The real-time loop only calls the non-blocking [`RecorderHandle`] methods: an event is moved
//! into a preallocated queue slot with `try_send`, or counted as dropped if the queue is full.
//! CDR serialization, compression and file I/O all happen on the recorder thread. The last
//! quarter of the queue ([`RESERVED_SLOTS`] at least) is kept for input events (commands, parameter changes, resets), so
//! an overload drops ticks first and the replay schedule stays complete.
//!
//! Crash safety: the thread closes the current chunk, flushes and (by default) `fdatasync`s at
//! least every `flush_interval` (<= 1 s), so a SIGKILL or power loss loses at most that much plus
//! what is queued, and the rest reads in the mcap linear reader. [`Recorder::finish`] writes the
//! final metadata record and the summary (indexes, statistics).

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use byteorder::LittleEndian;
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use crate::model::{Output, ParamValue};
use crate::msgs::{Float64, TickMessages, Time};

use super::meta::{value_text, RunInfo, FINAL_METADATA, RUN_METADATA};
use super::schema::{Qos, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};
use super::topics::{Origin, Role, ScheduleEvent};

/// How long the recorder thread (and the node's bridge to it) sleeps when its queue is empty.
/// Each wake-up costs 10-25 µs of CPU on these VMs; 25 ms is 40 a second, and the 8192-slot
/// queues hold 8 s of a 1 kHz run.
pub const POLL: Duration = Duration::from_millis(25);

/// Queue slots kept free of ticks for input events: a quarter of the queue, at least this many.
pub const RESERVED_SLOTS: usize = 64;

/// Slots of a queue of `capacity` that ticks may use.
fn tick_slots(capacity: usize) -> usize {
    capacity - (capacity / 4).max(RESERVED_SLOTS)
}

/// Chunk compression.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
    strum::Display,
)]
#[strum(serialize_all = "snake_case")]
pub enum Compression {
    Zstd,
    Lz4,
    None,
}

impl Compression {
    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        }
    }
}

/// How and where to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// Directory of the recording; created if missing.
    pub dir: PathBuf,
    /// File name; `None` gives `valve_sim_<UTC timestamp>.mcap`.
    pub file_name: Option<String>,
    pub compression: Compression,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size: u64,
    /// Queue length, events (one tick is one event).
    pub queue_capacity: usize,
    /// Longest time between chunk flushes; at most 1 s.
    pub flush_interval: Duration,
    /// `fdatasync` after each flush (survives power loss, not only a crash).
    pub sync: bool,
    /// Wait for queue room instead of dropping (`simulate`, lock-step: no real time to keep).
    pub lossless: bool,
    /// QoS recorded as offered for the command topic (the sender's, if known).
    pub command_qos: Qos,
    /// QoS the node offers on its output topics.
    pub output_qos: Qos,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            dir: PathBuf::from("recordings"),
            file_name: None,
            compression: Compression::Zstd,
            chunk_size: 1024 * 1024,
            queue_capacity: 8192,
            flush_interval: Duration::from_millis(500),
            sync: true,
            lossless: false,
            command_qos: Qos::DEFAULT,
            output_qos: Qos::DEFAULT,
        }
    }
}

impl RecordOptions {
    /// Check every field; the error names it, its value and the allowed range.
    pub fn validate(&self) -> Result<(), RecordError> {
        let bad = |field: &str, value: String, allowed: &str| {
            Err(RecordError::Option {
                field: field.to_string(),
                value,
                allowed: allowed.to_string(),
            })
        };
        if self.flush_interval.is_zero() || self.flush_interval > Duration::from_secs(1) {
            return bad(
                "flush_interval",
                format!("{:?}", self.flush_interval),
                "(0, 1] s",
            );
        }
        if !(RESERVED_SLOTS * 2..=1 << 22).contains(&self.queue_capacity) {
            return bad(
                "queue_capacity",
                self.queue_capacity.to_string(),
                "[128, 4194304] events",
            );
        }
        if !(4096..=1 << 30).contains(&self.chunk_size) {
            return bad(
                "chunk_size",
                self.chunk_size.to_string(),
                "[4096, 1073741824] bytes",
            );
        }
        if let Some(name) = &self.file_name {
            if name.is_empty() || name.contains('/') {
                return bad("file_name", name.clone(), "a plain file name");
            }
        }
        Ok(())
    }

    /// `valve_sim_<UTC timestamp>.mcap`, e.g. `valve_sim_20261213T150501.123Z.mcap`.
    pub fn default_file_name(now: chrono::DateTime<chrono::Utc>) -> String {
        format!("valve_sim_{}.mcap", now.format("%Y%m%dT%H%M%S%.3fZ"))
    }
}

/// Recorder errors.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("recording option `{field}` = {value} is out of range: allowed {allowed}")]
    Option {
        field: String,
        value: String,
        allowed: String,
    },
    #[error("cannot record to `{path}`: {source}")]
    Create { path: PathBuf, source: io::Error },
    #[error("cannot write recording `{path}`: {source}")]
    Write {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("the recorder thread failed: {0}")]
    Thread(String),
}

/// A command as the node (or `simulate`) applied it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRecord {
    /// Steps completed before it took effect (see msg/ScheduleEvent.msg).
    pub step: u64,
    /// When it was received, ns (node clock).
    pub receive_time_ns: i64,
    /// The sender's source timestamp, ns; 0 if unknown.
    pub source_time_ns: i64,
    /// The setpoint exactly as received, V.
    pub voltage: f64,
    pub origin: Origin,
}

enum Event {
    Tick {
        step: u64,
        out: Output,
        stamp_ns: i64,
    },
    Command(CommandRecord),
    Parameter {
        step: u64,
        time_ns: i64,
        name: String,
        value: ParamValue,
    },
    Reset {
        step: u64,
        time_ns: i64,
    },
    Stop,
}

/// Recorder health, for `/diagnostics`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecorderStats {
    pub path: PathBuf,
    /// Ticks written (each is 4 messages).
    pub ticks_written: u64,
    /// MCAP messages written.
    pub messages_written: u64,
    /// Ticks dropped because the queue was full.
    pub dropped_ticks: u64,
    /// Input events (commands, parameter changes, resets) dropped: the recording can no
    /// longer be replayed bit for bit.
    pub dropped_events: u64,
    /// Events waiting in the queue.
    pub queued: usize,
    /// The first write error; once set, nothing more is written.
    pub error: Option<String>,
    /// Bytes handed to the file so far (at the last flush).
    pub bytes: u64,
}

#[derive(Default)]
struct Shared {
    queued: AtomicUsize,
    ticks_written: AtomicU64,
    messages_written: AtomicU64,
    dropped_ticks: AtomicU64,
    dropped_events: AtomicU64,
    dropped_upstream: AtomicU64,
    bytes: AtomicU64,
    failed: AtomicBool,
    closed: AtomicBool,
    error: Mutex<Option<String>>,
}

/// The loop side of a recorder: cheap to clone, every method returns at once.
#[derive(Clone)]
pub struct RecorderHandle {
    tx: SyncSender<Event>,
    shared: Arc<Shared>,
    tick_limit: usize,
    lossless: bool,
    path: PathBuf,
}

impl RecorderHandle {
    fn push(&self, ev: Event, limit: usize) -> bool {
        if self.shared.closed.load(Ordering::Relaxed) {
            return false;
        }
        if self.lossless {
            self.shared.queued.fetch_add(1, Ordering::AcqRel);
            if self.tx.send(ev).is_ok() {
                return true;
            }
            self.shared.queued.fetch_sub(1, Ordering::AcqRel);
            return false;
        }
        if self.shared.queued.fetch_add(1, Ordering::AcqRel) >= limit {
            self.shared.queued.fetch_sub(1, Ordering::AcqRel);
            return false;
        }
        match self.tx.try_send(ev) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.shared.queued.fetch_sub(1, Ordering::AcqRel);
                false
            }
        }
    }

    /// Record one output tick: `step` = steps completed before it (its MCAP sequence),
    /// `stamp_ns` = the stamp it was published with (its log and publish time).
    pub fn tick(&self, step: u64, out: &Output, stamp_ns: i64) {
        let ev = Event::Tick {
            step,
            out: *out,
            stamp_ns,
        };
        if !self.push(ev, self.tick_limit) && !self.shared.closed.load(Ordering::Relaxed) {
            self.shared.dropped_ticks.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Record a command, also when it was clamped or rejected.
    pub fn command(&self, c: CommandRecord) {
        self.input(Event::Command(c));
    }

    /// Record a parameter change that takes effect before step `step`.
    pub fn parameter(&self, step: u64, time_ns: i64, name: &str, value: &ParamValue) {
        self.input(Event::Parameter {
            step,
            time_ns,
            name: name.to_string(),
            value: value.clone(),
        });
    }

    /// Record a model reset that takes effect before step `step`.
    pub fn reset(&self, step: u64, time_ns: i64) {
        self.input(Event::Reset { step, time_ns });
    }

    fn input(&self, ev: Event) {
        if !self.push(ev, usize::MAX) && !self.shared.closed.load(Ordering::Relaxed) {
            self.shared.dropped_events.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Events a producer's own queue dropped before they reached the recorder (the node's
    /// record sink): written to the final metadata record.
    pub fn note_upstream_drops(&self, n: u64) {
        self.shared.dropped_upstream.store(n, Ordering::Relaxed);
    }

    /// Current health.
    pub fn stats(&self) -> RecorderStats {
        let s = &self.shared;
        RecorderStats {
            path: self.path.clone(),
            ticks_written: s.ticks_written.load(Ordering::Relaxed),
            messages_written: s.messages_written.load(Ordering::Relaxed),
            dropped_ticks: s.dropped_ticks.load(Ordering::Relaxed),
            dropped_events: s.dropped_events.load(Ordering::Relaxed),
            queued: s.queued.load(Ordering::Relaxed),
            error: if s.failed.load(Ordering::Relaxed) {
                s.error.lock().map(|e| e.clone()).unwrap_or(None)
            } else {
                None
            },
            bytes: s.bytes.load(Ordering::Relaxed),
        }
    }

    /// Path of the recording.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The owner of a recording: [`Recorder::finish`] finalizes it (also call it on SIGINT/SIGTERM).
/// Dropping it without `finish` finalizes too, but cannot report errors.
pub struct Recorder {
    handle: RecorderHandle,
    thread: Option<JoinHandle<()>>,
}

/// A file that counts what it wrote and optionally `fdatasync`s on flush.
struct FileSink {
    w: BufWriter<File>,
    sync: bool,
    shared: Arc<Shared>,
    written: u64,
}

impl Write for FileSink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.w.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.w.flush()?;
        if self.sync {
            self.w.get_ref().sync_data()?;
        }
        self.shared.bytes.store(self.written, Ordering::Relaxed);
        Ok(())
    }
}

impl Seek for FileSink {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.w.seek(pos)
    }
}

impl Recorder {
    /// Create the recording and start the recorder thread. Errors here (unwritable directory,
    /// full disk) happen before anything runs: report them and exit 2.
    pub fn start(
        opts: &RecordOptions,
        info: &RunInfo,
    ) -> Result<(Recorder, RecorderHandle), RecordError> {
        opts.validate()?;
        let now = chrono::Utc::now();
        let name = opts
            .file_name
            .clone()
            .unwrap_or_else(|| RecordOptions::default_file_name(now));
        let path = opts.dir.join(name);
        let create = |source| RecordError::Create {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(&opts.dir).map_err(create)?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(create)?;
        let shared = Arc::new(Shared::default());
        let sink = FileSink {
            w: BufWriter::with_capacity(256 * 1024, file),
            sync: opts.sync,
            shared: shared.clone(),
            written: 0,
        };
        let start_ns = now.timestamp_nanos_opt().unwrap_or(0);
        let res = Self::start_with(sink, path.clone(), shared, opts, info, start_ns);
        if res.is_err() {
            // Nothing useful was written: do not leave an unreadable stub behind.
            let _ = std::fs::remove_file(&path);
        }
        res
    }

    fn start_with<W: Write + Seek + Send + 'static>(
        w: W,
        path: PathBuf,
        shared: Arc<Shared>,
        opts: &RecordOptions,
        info: &RunInfo,
        start_ns: i64,
    ) -> Result<(Recorder, RecorderHandle), RecordError> {
        let werr = |source| RecordError::Write {
            path: path.clone(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("valve_sim ", env!("CARGO_PKG_VERSION")))
            .compression(opts.compression.to_mcap())
            .compression_threads(0)
            .chunk_size(Some(opts.chunk_size))
            .create(w)
            .map_err(werr)?;
        let mut channels = [0u16; 6];
        for (i, role) in Role::ALL.iter().enumerate() {
            let ty = role.msg_type();
            let schema = writer
                .add_schema(ty.name(), SCHEMA_ENCODING, ty.schema().as_bytes())
                .map_err(werr)?;
            let qos = if *role == Role::Command {
                opts.command_qos
            } else {
                opts.output_qos
            };
            channels[i] = writer
                .add_channel(
                    schema,
                    info.topics.get(*role),
                    MESSAGE_ENCODING,
                    &qos.channel_metadata(),
                )
                .map_err(werr)?;
        }
        writer
            .write_metadata(&Metadata {
                name: RUN_METADATA.to_string(),
                metadata: info.to_metadata(start_ns),
            })
            .map_err(werr)?;
        writer.flush().map_err(werr)?;

        let (tx, rx) = mpsc::sync_channel(opts.queue_capacity);
        let handle = RecorderHandle {
            tx,
            shared: shared.clone(),
            tick_limit: tick_slots(opts.queue_capacity),
            lossless: opts.lossless,
            path: path.clone(),
        };
        let mut worker = Worker {
            writer: Some(writer),
            channels,
            frame_id: info.node_name.clone(),
            buf: Vec::with_capacity(512),
            shared,
            command_seq: 0,
            schedule_seq: 0,
            param_changes: Vec::new(),
            flush_interval: opts.flush_interval,
        };
        let thread = std::thread::Builder::new()
            .name("valve_sim-recorder".into())
            .spawn(move || worker.run(rx))
            .map_err(|e| RecordError::Thread(e.to_string()))?;
        Ok((
            Recorder {
                handle: handle.clone(),
                thread: Some(thread),
            },
            handle,
        ))
    }

    /// A handle for the loop.
    pub fn handle(&self) -> RecorderHandle {
        self.handle.clone()
    }

    /// Write what is queued, the final metadata record and the summary, and close the file.
    /// Returns the final statistics; a write error during the run is reported in them.
    pub fn finish(mut self) -> Result<RecorderStats, RecordError> {
        self.stop()?;
        Ok(self.handle.stats())
    }

    fn stop(&mut self) -> Result<(), RecordError> {
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        self.handle.shared.closed.store(true, Ordering::Release);
        // Wake the thread; if the queue is full it is busy and sees `closed` after this event.
        let _ = self.handle.tx.try_send(Event::Stop);
        thread
            .join()
            .map_err(|_| RecordError::Thread("the recorder thread panicked".into()))
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

struct Worker<W: Write + Seek> {
    writer: Option<mcap::Writer<W>>,
    channels: [u16; 6],
    /// Header frame id of the stamped messages (the node's name, as the node publishes).
    frame_id: String,
    buf: Vec<u8>,
    shared: Arc<Shared>,
    command_seq: u32,
    schedule_seq: u32,
    /// `step name=value` of every parameter change, for the final record.
    param_changes: Vec<String>,
    flush_interval: Duration,
}

fn channel_of(role: Role) -> usize {
    Role::ALL
        .iter()
        .position(|r| *r == role)
        .expect("role listed")
}

impl<W: Write + Seek> Worker<W> {
    fn run(&mut self, rx: Receiver<Event>) {
        let mut next_flush = Instant::now() + self.flush_interval;
        'run: loop {
            // Take everything queued, then sleep: the thread wakes up about 40 times a second
            // instead of once per event, and a producer's `try_send` never has a sleeping
            // receiver to wake (no syscall on the real-time loop).
            let mut got = 0;
            loop {
                match rx.try_recv() {
                    Ok(Event::Stop) => break 'run,
                    Ok(ev) => {
                        self.shared.queued.fetch_sub(1, Ordering::AcqRel);
                        self.handle(ev);
                        got += 1;
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => break 'run,
                }
            }
            if self.shared.closed.load(Ordering::Acquire) {
                break;
            }
            if Instant::now() >= next_flush {
                self.io(|w| w.flush());
                next_flush = Instant::now() + self.flush_interval;
            }
            if got == 0 {
                std::thread::sleep(POLL.min(next_flush.saturating_duration_since(Instant::now())));
            }
        }
        // Drain what the loop queued before it stopped.
        while let Ok(ev) = rx.try_recv() {
            if !matches!(ev, Event::Stop) {
                self.shared.queued.fetch_sub(1, Ordering::AcqRel);
                self.handle(ev);
            }
        }
        self.finalize();
    }

    /// Run a writer operation unless a previous one failed; remember the first failure.
    fn io(&mut self, f: impl FnOnce(&mut mcap::Writer<W>) -> mcap::McapResult<()>) -> bool {
        let Some(w) = self.writer.as_mut() else {
            return false;
        };
        match f(w) {
            Ok(()) => true,
            Err(e) => {
                self.fail(&e);
                // Stop writing: the file stays readable up to the last complete chunk (the
                // mcap writer refuses further writes after a failed one, also when dropped).
                self.writer = None;
                false
            }
        }
    }

    fn write<T: Serialize>(&mut self, role: Role, sequence: u32, log: i64, publish: i64, msg: &T) {
        self.buf.clear();
        self.buf.extend_from_slice(&[0, 1, 0, 0]);
        if rustdds::cdr_encoding::to_writer::<T, LittleEndian, _>(&mut self.buf, msg).is_err() {
            return; // cannot happen for our plain structs
        }
        let header = MessageHeader {
            channel_id: self.channels[channel_of(role)],
            sequence,
            log_time: log.max(0) as u64,
            publish_time: publish.max(0) as u64,
        };
        let buf = std::mem::take(&mut self.buf);
        if self.io(|w| w.write_to_known_channel(&header, &buf)) {
            self.shared.messages_written.fetch_add(1, Ordering::Relaxed);
        }
        self.buf = buf;
    }

    fn schedule(&mut self, ev: &ScheduleEvent) {
        let seq = self.schedule_seq;
        self.schedule_seq = seq.wrapping_add(1);
        self.write(
            Role::Schedule,
            seq,
            ev.receive_time_ns,
            if ev.source_time_ns > 0 {
                ev.source_time_ns
            } else {
                ev.receive_time_ns
            },
            ev,
        );
    }

    fn handle(&mut self, ev: Event) {
        if self.writer.is_none() {
            return;
        }
        match ev {
            Event::Tick {
                step,
                out,
                stamp_ns,
            } => {
                let msgs = TickMessages::new(&out, Time::from_nanos(stamp_ns), &self.frame_id);
                let seq = step as u32;
                self.write(
                    Role::SpoolPosition,
                    seq,
                    stamp_ns,
                    stamp_ns,
                    &msgs.spool_position,
                );
                self.write(Role::MassFlow, seq, stamp_ns, stamp_ns, &msgs.mass_flow);
                self.write(
                    Role::ChamberPressure,
                    seq,
                    stamp_ns,
                    stamp_ns,
                    &msgs.chamber_pressure,
                );
                self.write(Role::State, seq, stamp_ns, stamp_ns, &msgs.state);
                self.shared.ticks_written.fetch_add(1, Ordering::Relaxed);
            }
            Event::Command(c) => {
                let seq = self.command_seq;
                self.command_seq = seq.wrapping_add(1);
                if c.origin == Origin::Topic {
                    let publish = if c.source_time_ns > 0 {
                        c.source_time_ns
                    } else {
                        c.receive_time_ns
                    };
                    let msg = Float64 { data: c.voltage };
                    self.write(Role::Command, seq, c.receive_time_ns, publish, &msg);
                }
                self.schedule(&ScheduleEvent {
                    kind: ScheduleEvent::KIND_COMMAND,
                    origin: c.origin as u8,
                    step: c.step,
                    receive_time_ns: c.receive_time_ns,
                    source_time_ns: c.source_time_ns,
                    command_voltage: c.voltage,
                    ..ScheduleEvent::default()
                });
            }
            Event::Parameter {
                step,
                time_ns,
                name,
                value,
            } => {
                self.param_changes
                    .push(format!("{step} {name}={}", value_text(&value)));
                let mut ev = ScheduleEvent {
                    kind: ScheduleEvent::KIND_PARAMETER,
                    step,
                    receive_time_ns: time_ns,
                    source_time_ns: time_ns,
                    parameter_name: name,
                    ..ScheduleEvent::default()
                };
                match value {
                    ParamValue::I64(i) => {
                        ev.parameter_type = ScheduleEvent::TYPE_INTEGER;
                        ev.integer_value = i;
                    }
                    ParamValue::F64(x) => {
                        ev.parameter_type = ScheduleEvent::TYPE_DOUBLE;
                        ev.double_value = x;
                    }
                    ParamValue::Str(s) => {
                        ev.parameter_type = ScheduleEvent::TYPE_STRING;
                        ev.string_value = s;
                    }
                }
                self.schedule(&ev);
            }
            Event::Reset { step, time_ns } => self.schedule(&ScheduleEvent {
                kind: ScheduleEvent::KIND_RESET,
                step,
                receive_time_ns: time_ns,
                source_time_ns: time_ns,
                ..ScheduleEvent::default()
            }),
            Event::Stop => {}
        }
    }

    fn finalize(&mut self) {
        let s = &self.shared;
        let mut m: BTreeMap<String, String> = [
            ("ticks_written", &s.ticks_written),
            ("messages_written", &s.messages_written),
            ("dropped_ticks", &s.dropped_ticks),
            ("dropped_events", &s.dropped_events),
            ("dropped_upstream", &s.dropped_upstream),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.load(Ordering::Relaxed).to_string()))
        .collect();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put(
            "end_time_ns",
            chrono::Utc::now()
                .timestamp_nanos_opt()
                .unwrap_or(0)
                .to_string(),
        );
        put("parameter_changes", self.param_changes.join("\n"));
        let meta = Metadata {
            name: FINAL_METADATA.to_string(),
            metadata: m,
        };
        if self.io(|w| w.write_metadata(&meta)) && self.io(|w| w.finish().map(|_| ())) {
            if let Some(w) = self.writer.take() {
                if let Err(e) = w.into_inner().flush() {
                    self.fail(&e);
                }
            }
        }
    }

    /// Remember the first failure, with its causes.
    fn fail(&self, e: &dyn std::error::Error) {
        let mut text = e.to_string();
        let mut cause = e.source();
        while let Some(c) = cause {
            text.push_str(": ");
            text.push_str(&c.to_string());
            cause = c.source();
        }
        if let Ok(mut slot) = self.shared.error.lock() {
            slot.get_or_insert(text);
        }
        self.shared.failed.store(true, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ValveParams;

    pub(crate) fn info() -> RunInfo {
        RunInfo::simulate(
            ValveParams::preset("mpye_5_1_8_hf").unwrap(),
            BTreeMap::new(),
        )
    }

    #[test]
    fn options_are_validated_with_field_names() {
        let mut o = RecordOptions {
            flush_interval: Duration::from_secs(2),
            ..RecordOptions::default()
        };
        let e = o.validate().unwrap_err().to_string();
        assert!(
            e.contains("flush_interval") && e.contains("(0, 1] s"),
            "{e}"
        );
        o.flush_interval = Duration::from_millis(100);
        o.queue_capacity = 3;
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("queue_capacity"));
        o.queue_capacity = 1000;
        o.file_name = Some("a/b.mcap".into());
        assert!(o.validate().unwrap_err().to_string().contains("file_name"));
    }

    #[test]
    fn default_file_name_is_utc_stamped() {
        let t = chrono::DateTime::from_timestamp(1_800_000_000, 123_000_000).unwrap();
        assert_eq!(
            RecordOptions::default_file_name(t),
            "valve_sim_20270115T080000.123Z.mcap"
        );
    }

    /// A writer that fails every write after `limit` bytes.
    struct Failing {
        inner: io::Cursor<Vec<u8>>,
        limit: u64,
    }
    impl Write for Failing {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.position() + buf.len() as u64 > self.limit {
                return Err(io::Error::new(io::ErrorKind::StorageFull, "disk full"));
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }
    impl Seek for Failing {
        fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    #[test]
    fn full_disk_at_start_is_an_error() {
        let w = Failing {
            inner: io::Cursor::new(Vec::new()),
            limit: 100,
        };
        let r = Recorder::start_with(
            w,
            "x.mcap".into(),
            Arc::default(),
            &RecordOptions::default(),
            &info(),
            0,
        );
        assert!(matches!(r, Err(RecordError::Write { .. })));
    }

    #[test]
    fn write_failure_while_running_is_reported_not_fatal() {
        let w = Failing {
            inner: io::Cursor::new(Vec::new()),
            limit: 20_000,
        };
        let opts = RecordOptions {
            chunk_size: 4096,
            compression: Compression::None,
            ..RecordOptions::default()
        };
        let (rec, h) =
            Recorder::start_with(w, "x.mcap".into(), Arc::default(), &opts, &info(), 0).unwrap();
        for i in 0..2000 {
            h.tick(i, &Output::default(), i as i64 * 1_000_000);
        }
        let stats = rec.finish().unwrap();
        assert!(stats.error.unwrap().contains("disk full"));
        assert!(stats.messages_written > 0);
        assert!(stats.messages_written < 8000);
    }

    #[test]
    fn a_full_queue_drops_ticks_and_keeps_room_for_commands() {
        let dir = std::env::temp_dir().join(format!("valve_sim_rec_q_{}", std::process::id()));
        let opts = RecordOptions {
            dir: dir.clone(),
            queue_capacity: 1024,
            sync: false,
            ..RecordOptions::default()
        };
        let (rec, h) = Recorder::start(&opts, &info()).unwrap();
        // Fill the tick part of the queue faster than the thread drains it: ticks are dropped,
        // but the 200 commands always find one of the 256 reserved slots, however long the
        // recorder thread stalls.
        for i in 0..200_000 {
            h.tick(i, &Output::default(), i as i64);
            if i % 1000 == 0 {
                h.command(CommandRecord {
                    step: i,
                    receive_time_ns: i as i64,
                    source_time_ns: 0,
                    voltage: 6.0,
                    origin: Origin::Topic,
                });
            }
        }
        let s = rec.finish().unwrap();
        assert_eq!(s.dropped_events, 0);
        assert!(s.dropped_ticks > 0, "the test must overload the queue");
        assert_eq!(s.ticks_written + s.dropped_ticks, 200_000);
        assert!(s.error.is_none());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
