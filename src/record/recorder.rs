//! The recorder: a synchronous, lossless MCAP writer for one run.
//!
//! [`Recorder`] writes every event it is handed at once (a tick is four messages; an input is a
//! replay-schedule event and, for a topic command, the command message too). It owns no thread
//! and no queue and drops nothing: the shell that records owns those (the node's recording
//! thread drains the node's record sinks; `simulate` writes from its own loop).
//!
//! A valve terminal ([`RunInfo::terminal`]) records, per valve, the channels of a single valve
//! under the valve's topics (its own replay schedule among them) and, terminal-wide, `states`
//! (every valve every tick, [`Recorder::states`]) and `command_voltages`
//! ([`Recorder::command_voltages`]). The per-valve plain outputs ([`Recorder::valve_tick`])
//! may be recorded at any rate (what the node publishes); replay needs the schedules and
//! `states`. Without a terminal the file is exactly a single valve's recording, and the
//! per-valve methods take valve index 0.
//!
//! A run with a valve in a closed-loop mode ([`RunInfo::has_loops`]) also records its pressure
//! setpoints and joint targets as received ([`Recorder::setpoint`]) on its setpoint schedule.
//!
//! A run with actuated joints ([`RunInfo::joints`]) also records `joint_states`
//! (`sensor_msgs/msg/JointState`, every joint every tick, [`Recorder::joint_states`]), which
//! replay checks like the valves' outputs.
//!
//! Crash safety: the shell calls [`Recorder::poll`] regularly; at least every `flush_interval`
//! (<= 1 s) it closes the current chunk, flushes and (by default) `fdatasync`s, so a SIGKILL or
//! power loss loses at most that much, and the rest reads in the mcap linear reader.
//! [`Recorder::finish`] writes the final metadata record and the summary (indexes, statistics).
//!
//! The first write failure (a full disk) stops the recording, the run goes on: the file stays
//! readable up to the last complete chunk, [`Recorder::error`] holds the failure from then on
//! and [`Recorder::finish`] returns it.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use strum::{Display, EnumString, IntoStaticStr, VariantNames};

use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use crate::model::{self, Output, ParamValue};
use crate::msgs::{
    Float64, Float64MultiArray, Header, JointState, TickMessages, Time, ValveState, ValveStateArray,
};

use super::meta::{value_text, RunInfo, FINAL_METADATA, RUN_METADATA};
use super::schema::{Qos, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};
use super::start::{Start, CONTINUES, START_STATE};
use super::topics::{
    CommandOrigin, CommandRecord, Role, ScheduleEvent, SetpointEvent, TerminalRole,
};
use super::{cdr, Error};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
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

/// How and where to record. The default is the node's long-running, crash-safe recording
/// (`fdatasync` at every flush); `simulate` turns `sync` off.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// Directory of the recording; created if missing.
    pub dir: PathBuf,
    /// File name; `None` gives `valve_sim_<UTC timestamp>.mcap`.
    pub file_name: Option<String>,
    pub compression: Compression,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size: u64,
    /// Longest time between chunk flushes; at most 1 s.
    pub flush_interval: Duration,
    /// `fdatasync` after each flush (survives power loss, not only a crash).
    pub sync: bool,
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
            flush_interval: Duration::from_millis(500),
            sync: true,
            command_qos: Qos::DEFAULT,
            output_qos: Qos::DEFAULT,
        }
    }
}

impl RecordOptions {
    /// Check every field; the error names it, its value and the allowed range.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value, allowed| {
            Err(Error::Option {
                field,
                value,
                allowed,
            })
        };
        if self.flush_interval.is_zero() || self.flush_interval > Duration::from_secs(1) {
            return bad(
                "flush_interval",
                format!("{:?}", self.flush_interval),
                "(0, 1] s",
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

    /// The node's namespace and name, then the UTC time: `<ns>_<node>_<timestamp>.mcap` with
    /// the namespace's `/` as `_`, e.g. `arm_elbow_flexor_valve_sim_20261213T150501.123Z.mcap`
    /// for `/arm/elbow/flexor/valve_sim`, `valve_sim_20261213T150501.123Z.mcap` in the root
    /// namespace. The valves of one launch file, started in the same millisecond, write files
    /// a user can tell apart (and no two of them collide).
    pub fn default_file_name(info: &RunInfo, now: chrono::DateTime<chrono::Utc>) -> String {
        let stem: Vec<&str> = info
            .namespace
            .split('/')
            .filter(|part| !part.is_empty())
            .chain([info.node_name.as_str()])
            .collect();
        format!(
            "{}_{}.mcap",
            stem.join("_"),
            now.format("%Y%m%dT%H%M%S%.3fZ")
        )
    }
}

/// What a recorder has written so far.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecorderStats {
    pub path: PathBuf,
    /// Ticks written (each is 4 messages; of a terminal, one `states` message).
    pub ticks_written: u64,
    /// MCAP messages written.
    pub messages_written: u64,
    /// Bytes handed to the file so far (at the last flush).
    pub bytes: u64,
}

/// The recording file: buffered, and `fdatasync`ed on flush if `sync`.
pub struct SyncedFile {
    w: BufWriter<File>,
    sync: bool,
}

impl Write for SyncedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.w.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.w.flush()?;
        if self.sync {
            self.w.get_ref().sync_data()?;
        }
        Ok(())
    }
}

impl Seek for SyncedFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.w.seek(pos)
    }
}

/// Counts the bytes written through it; publishes the count at each flush.
struct Counted<W> {
    inner: W,
    written: u64,
    flushed: Arc<AtomicU64>,
}

impl<W: Write> Write for Counted<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()?;
        self.flushed.store(self.written, Ordering::Relaxed);
        Ok(())
    }
}

impl<W: Seek> Seek for Counted<W> {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.inner.seek(pos)
    }
}

/// One run's MCAP file. Dropping it without [`Recorder::finish`] finalizes it too, but cannot
/// report errors.
pub struct Recorder<W: Write + Seek = SyncedFile> {
    /// `None` once finished or after the first write failure.
    writer: Option<mcap::Writer<Counted<W>>>,
    path: PathBuf,
    /// Per valve, its channel of each [`Role`] (in [`Role::ALL`] order).
    channels: Vec<[u16; 6]>,
    /// Channel of each [`TerminalRole`] (a terminal only).
    terminal: Option<[u16; 2]>,
    /// Valve names, for the final record (empty for a single valve).
    names: Vec<String>,
    /// Header frame id of the stamped messages (the node's name, as the node publishes).
    frame_id: String,
    buf: Vec<u8>,
    /// Per valve: MCAP sequence of its next command and of its next schedule entry.
    command_seq: Vec<u32>,
    schedule_seq: Vec<u32>,
    /// The `states` message, reused tick after tick.
    states: ValveStateArray,
    /// The `joint_states` channel and message, reused (a run with actuated joints only).
    joints: Option<(u16, JointState)>,
    /// The channel of the pressure setpoints and joint targets and its next MCAP sequence (a
    /// run with loops only, [`RunInfo::has_loops`]).
    setpoints: Option<(u16, u32)>,
    /// The `command_voltages` message, reused.
    voltages: Float64MultiArray,
    voltages_seq: u32,
    /// `step name=value` of every parameter change, for the final record.
    param_changes: Vec<String>,
    flush_interval: Duration,
    next_flush: Option<Instant>,
    ticks_written: u64,
    messages_written: u64,
    losses: Losses,
    /// The next file of a split run, for the final record (`record::split`).
    continues: Option<String>,
    bytes: Arc<AtomicU64>,
    error: Option<Error>,
}

impl Recorder {
    /// Create the recording file and write its header, schemas, channels and run metadata.
    /// Errors here (unwritable directory, full disk) happen before anything runs: report them
    /// and exit 2. An existing file is never overwritten.
    pub fn create(opts: &RecordOptions, info: &RunInfo) -> Result<Self, Error> {
        opts.validate()?;
        let now = chrono::Utc::now();
        let name = opts
            .file_name
            .clone()
            .unwrap_or_else(|| RecordOptions::default_file_name(info, now));
        let path = opts.dir.join(name);
        let create = |source| Error::Create {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(&opts.dir).map_err(create)?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(create)?;
        let file = SyncedFile {
            w: BufWriter::with_capacity(256 * 1024, file),
            sync: opts.sync,
        };
        let start_ns = now.timestamp_nanos_opt().unwrap_or(0);
        let res = Self::with_writer(file, path.clone(), opts, info, start_ns);
        if res.is_err() {
            // Nothing useful was written: do not leave an unreadable stub behind.
            let _ = std::fs::remove_file(&path);
        }
        res
    }
}

/// The `joint_states` message of `info`'s joints (at rest), as the node publishes it: one
/// entry per joint, its header's frame id the node's name.
pub fn joint_message(info: &RunInfo) -> JointState {
    let names: Vec<String> = info.joint_list().iter().map(|j| j.name.clone()).collect();
    let n = names.len();
    JointState {
        header: Header {
            stamp: Time::default(),
            frame_id: info.node_name.clone(),
        },
        name: names,
        position: vec![0.0; n],
        velocity: vec![0.0; n],
        effort: vec![0.0; n],
    }
}

fn channel_of(role: Role) -> usize {
    Role::ALL
        .iter()
        .position(|r| *r == role)
        .expect("role listed")
}

/// Add a channel of type `ty` on `topic` (its schema once per file).
fn add_channel<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    ty: super::schema::MsgType,
    topic: &str,
    qos: Qos,
) -> mcap::McapResult<u16> {
    let schema = writer.add_schema(ty.name(), SCHEMA_ENCODING, ty.schema().as_bytes())?;
    writer.add_channel(schema, topic, MESSAGE_ENCODING, &qos.channel_metadata())
}

/// Channel ids: per valve its six, the terminal's two.
type Channels = (Vec<[u16; 6]>, Option<[u16; 2]>);

/// Every channel of a run: per valve (in order) its six, then the terminal's two.
fn add_channels<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    opts: &RecordOptions,
    info: &RunInfo,
) -> mcap::McapResult<Channels> {
    let mut channels = Vec::with_capacity(info.valves.len());
    for valve in &info.valves {
        let mut ids = [0u16; 6];
        for (i, role) in Role::ALL.iter().enumerate() {
            let qos = match role {
                Role::Command => opts.command_qos,
                _ => opts.output_qos,
            };
            ids[i] = add_channel(writer, role.msg_type(), valve.topics.get(*role), qos)?;
        }
        channels.push(ids);
    }
    let Some(t) = &info.terminal else {
        return Ok((channels, None));
    };
    let mut ids = [0u16; 2];
    for (i, role) in TerminalRole::ALL.iter().enumerate() {
        let qos = match role {
            TerminalRole::CommandVoltages => opts.command_qos,
            TerminalRole::States => opts.output_qos,
        };
        ids[i] = add_channel(writer, role.msg_type(), role.topic(t), qos)?;
    }
    Ok((channels, Some(ids)))
}

impl<W: Write + Seek> Recorder<W> {
    /// Start a recording on `w` (shown as `path` in messages); `start_ns` is the wall time of
    /// the start, for the run metadata.
    pub fn with_writer(
        w: W,
        path: PathBuf,
        opts: &RecordOptions,
        info: &RunInfo,
        start_ns: i64,
    ) -> Result<Self, Error> {
        let werr = |source| Error::Write {
            path: path.clone(),
            source,
        };
        let bytes = Arc::new(AtomicU64::new(0));
        let counted = Counted {
            inner: w,
            written: 0,
            flushed: bytes.clone(),
        };
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("valve_sim ", env!("CARGO_PKG_VERSION")))
            .compression(opts.compression.to_mcap())
            .compression_threads(0)
            .chunk_size(Some(opts.chunk_size))
            .create(counted)
            .map_err(werr)?;
        info.validate()?;
        let (channels, terminal) = add_channels(&mut writer, opts, info).map_err(werr)?;
        let joints = match &info.joints {
            Some(j) => {
                let ty = super::schema::MsgType::JointState;
                let id = add_channel(&mut writer, ty, &j.topic, opts.output_qos).map_err(werr)?;
                Some((id, joint_message(info)))
            }
            None => None,
        };
        let setpoints = match info.has_loops() {
            true => {
                let ty = super::schema::MsgType::SetpointEvent;
                let topic = info.setpoint_topic();
                let id = add_channel(&mut writer, ty, &topic, Qos::DEFAULT).map_err(werr)?;
                Some((id, 0))
            }
            false => None,
        };
        writer
            .write_metadata(&Metadata {
                name: RUN_METADATA.to_string(),
                metadata: info.to_metadata(start_ns),
            })
            .map_err(werr)?;
        writer.flush().map_err(werr)?;
        let n = info.valves.len();
        let header = Header {
            stamp: Time::default(),
            frame_id: info.node_name.clone(),
        };
        let states = ValveStateArray {
            header: header.clone(),
            names: info.valves.iter().map(|v| v.name.clone()).collect(),
            states: vec![
                ValveState {
                    header,
                    ..ValveState::default()
                };
                n
            ],
        };
        Ok(Recorder {
            writer: Some(writer),
            path,
            channels,
            terminal,
            names: info.valves.iter().map(|v| v.name.clone()).collect(),
            frame_id: info.node_name.clone(),
            buf: Vec::with_capacity(512),
            command_seq: vec![0; n],
            schedule_seq: vec![0; n],
            states,
            joints,
            setpoints,
            voltages: Float64MultiArray::default(),
            voltages_seq: 0,
            param_changes: Vec::new(),
            flush_interval: opts.flush_interval,
            next_flush: None,
            ticks_written: 0,
            messages_written: 0,
            losses: Losses::default(),
            continues: None,
            bytes,
            error: None,
        })
    }

    /// Path of the recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Record one output tick of a single valve: `step` = steps completed before it (its MCAP
    /// sequence), `stamp_ns` = the stamp it was published with (its log and publish time).
    pub fn tick(&mut self, step: u64, out: &Output, stamp_ns: i64) {
        if self.writer.is_none() {
            return;
        }
        self.valve_tick(0, step, out, stamp_ns);
        self.ticks_written += 1;
    }

    /// Record the four plain output messages of valve `valve` (index in [`RunInfo::valves`])
    /// at one tick, as in [`Self::tick`]. A terminal may record them at any rate.
    pub fn valve_tick(&mut self, valve: usize, step: u64, out: &Output, stamp_ns: i64) {
        if self.writer.is_none() {
            return;
        }
        let msgs = TickMessages::new(out, Time::from_nanos(stamp_ns), &self.frame_id);
        let ch = self.channels[valve];
        let seq = step as u32;
        let at = |role| (ch[channel_of(role)], seq, stamp_ns, stamp_ns);
        self.write(at(Role::SpoolPosition), &msgs.spool_position);
        self.write(at(Role::MassFlow), &msgs.mass_flow);
        self.write(at(Role::ChamberPressure), &msgs.chamber_pressure);
        self.write(at(Role::State), &msgs.state);
    }

    /// Record a terminal's `states` at one tick: `outs[i]` is valve `i`'s output (every valve,
    /// in order); every state's header is the message's (stamp, node name). No allocation.
    pub fn states(&mut self, step: u64, outs: &[Output], stamp_ns: i64) {
        let Some(ch) = self.terminal else {
            return;
        };
        if self.writer.is_none() {
            return;
        }
        assert_eq!(outs.len(), self.states.states.len(), "one output per valve");
        let stamp = Time::from_nanos(stamp_ns);
        let mut msg = std::mem::take(&mut self.states);
        msg.header.stamp = stamp;
        for (state, out) in msg.states.iter_mut().zip(outs) {
            let mut header = std::mem::take(&mut state.header);
            header.stamp = stamp;
            *state = ValveState::from_output(out, header);
        }
        let id = ch[TerminalRole::States as usize];
        self.write((id, step as u32, stamp_ns, stamp_ns), &msg);
        self.states = msg;
        self.ticks_written += 1;
    }

    /// Record `joint_states` at one tick: `states[i]` is joint `i`'s (every joint, in the
    /// order of [`RunInfo::joints`]), stamped like the valves' outputs. No allocation.
    pub fn joint_states(&mut self, step: u64, states: &[model::JointState], stamp_ns: i64) {
        let Some((id, mut msg)) = self.joints.take() else {
            return;
        };
        assert_eq!(states.len(), msg.name.len(), "one state per joint");
        msg.header.stamp = Time::from_nanos(stamp_ns);
        for (i, s) in states.iter().enumerate() {
            (msg.position[i], msg.velocity[i], msg.effort[i]) = (s.position, s.velocity, s.effort);
        }
        if self.writer.is_some() {
            self.write((id, step as u32, stamp_ns, stamp_ns), &msg);
        }
        self.joints = Some((id, msg));
    }

    /// Record a command to the single valve (see [`Self::valve_command`]).
    pub fn command(&mut self, c: &CommandRecord) {
        self.valve_command(0, c);
    }

    /// Record a command to valve `valve`, also when it was clamped or rejected: on the valve's
    /// command channel if it came from the valve's command topic, and in its replay schedule.
    pub fn valve_command(&mut self, valve: usize, c: &CommandRecord) {
        if self.writer.is_none() {
            return;
        }
        let seq = self.command_seq[valve];
        self.command_seq[valve] = seq.wrapping_add(1);
        if c.origin == CommandOrigin::Topic {
            let id = self.channels[valve][channel_of(Role::Command)];
            let msg = Float64 { data: c.voltage };
            let (log, publish) = command_times(c);
            self.write((id, seq, log, publish), &msg);
        }
        self.schedule(valve, &ScheduleEvent::command(c));
    }

    /// Record a terminal's `command_voltages` message as received (`data`, V, one per valve),
    /// and the commands it gives: with one value per valve, a command (origin topic, taking
    /// effect like `c`) to each valve whose value is not NaN (NaN keeps the setpoint); a
    /// message of any other length is recorded and gives none (the node rejects it).
    /// `c.voltage` is not used.
    pub fn command_voltages(&mut self, c: &CommandRecord, data: &[f64]) {
        let Some(ch) = self.terminal else {
            return;
        };
        if self.writer.is_none() {
            return;
        }
        let mut msg = std::mem::take(&mut self.voltages);
        msg.data.clear();
        msg.data.extend_from_slice(data);
        let id = ch[TerminalRole::CommandVoltages as usize];
        let seq = self.voltages_seq;
        self.voltages_seq = seq.wrapping_add(1);
        let (log, publish) = command_times(c);
        self.write((id, seq, log, publish), &msg);
        self.voltages = msg;
        if data.len() != self.channels.len() {
            return;
        }
        for (valve, v) in data.iter().enumerate().filter(|(_, v)| !v.is_nan()) {
            let ev = ScheduleEvent::command(&CommandRecord {
                voltage: *v,
                origin: CommandOrigin::Topic,
                ..*c
            });
            self.schedule(valve, &ev);
        }
    }

    /// Record a pressure setpoint or joint target as received (also when the model limited or
    /// refused it), in the run's setpoint schedule; a run without loops has none and records
    /// nothing (every valve in `voltage` mode refuses it).
    pub fn setpoint(&mut self, ev: &SetpointEvent) {
        let Some((id, seq)) = self.setpoints else {
            return;
        };
        if self.writer.is_none() {
            return;
        }
        self.setpoints = Some((id, seq.wrapping_add(1)));
        let publish = publish_time(ev.source_time_ns, ev.receive_time_ns);
        self.write((id, seq, ev.receive_time_ns, publish), ev);
    }

    /// Record a parameter change of the single valve (see [`Self::valve_parameter`]).
    pub fn parameter(&mut self, step: u64, time_ns: i64, name: &str, value: &ParamValue) {
        self.valve_parameter(0, step, time_ns, name, value);
    }

    /// Record a parameter change of valve `valve` that takes effect before step `step`: `name`
    /// is the model's (unprefixed) name, recorded in that valve's schedule.
    pub fn valve_parameter(
        &mut self,
        valve: usize,
        step: u64,
        time_ns: i64,
        name: &str,
        value: &ParamValue,
    ) {
        if self.writer.is_none() {
            return;
        }
        let prefix = match self.names.get(valve) {
            Some(n) if !n.is_empty() => format!("{n}."),
            _ => String::new(),
        };
        self.param_changes
            .push(format!("{step} {prefix}{name}={}", value_text(value)));
        self.schedule(valve, &ScheduleEvent::parameter(step, time_ns, name, value));
    }

    /// Record a model reset (of every valve) that takes effect before step `step`.
    pub fn reset(&mut self, step: u64, time_ns: i64) {
        let ev = ScheduleEvent::reset(step, time_ns);
        for valve in 0..self.channels.len() {
            self.schedule(valve, &ev);
        }
    }

    /// Writes where in its split run this file starts (`record::split`): right after
    /// creation, before any message.
    pub fn write_start(&mut self, start: &Start) {
        let meta = Metadata {
            name: START_STATE.to_string(),
            metadata: start.to_metadata(),
        };
        self.io(|w| w.write_metadata(&meta));
    }

    /// The file of a split run the run continues in, for the final record.
    pub fn set_continues(&mut self, next: String) {
        self.continues = Some(next);
    }

    /// Declare that the outputs of `count` steps from `step` on are not all in the file (the
    /// shell thinned them under overload); replay re-simulates through them.
    pub fn gap(&mut self, step: u64, count: u64, time_ns: i64) {
        self.losses.not_recorded += count;
        self.schedule(0, &ScheduleEvent::gap(step, count, time_ns));
    }

    /// Declare that inputs were lost from `step` on: the file replays up to there.
    pub fn inputs_lost(&mut self, step: u64, time_ns: i64) {
        self.losses.inputs_lost_from.get_or_insert(step);
        self.schedule(0, &ScheduleEvent::inputs_lost(step, time_ns));
    }

    /// Events the shell's own queues dropped before they reached the recorder (the node's
    /// record sinks), `inputs` of them inputs: written to the final metadata record.
    pub fn set_dropped_upstream(&mut self, total: u64, inputs: u64) {
        (self.losses.upstream, self.losses.inputs) = (total, inputs);
    }

    /// Flush if `flush_interval` has passed since the last flush (or since the first poll).
    pub fn poll(&mut self, now: Instant) {
        match self.next_flush {
            Some(due) if now >= due => {
                self.flush();
                self.next_flush = Some(now + self.flush_interval);
            }
            Some(_) => {}
            None => self.next_flush = Some(now + self.flush_interval),
        }
    }

    /// Close the current chunk, flush and (with `sync`) `fdatasync` now.
    pub fn flush(&mut self) {
        self.io(|w| w.flush());
    }

    /// What has been written so far.
    pub fn stats(&self) -> RecorderStats {
        RecorderStats {
            path: self.path.clone(),
            ticks_written: self.ticks_written,
            messages_written: self.messages_written,
            bytes: self.bytes.load(Ordering::Relaxed),
        }
    }

    /// The write failure that stopped the recording, if one did.
    pub fn error(&self) -> Option<&Error> {
        self.error.as_ref()
    }

    /// Write the final metadata record and the summary, and close the file. Returns what was
    /// written, or the write failure that stopped the recording (during the run or now).
    pub fn finish(mut self) -> Result<RecorderStats, Error> {
        self.finalize();
        match self.error.take() {
            None => Ok(self.stats()),
            Some(e) => Err(e),
        }
    }

    /// Run a writer operation unless a previous one failed; remember the first failure.
    fn io(
        &mut self,
        f: impl FnOnce(&mut mcap::Writer<Counted<W>>) -> mcap::McapResult<()>,
    ) -> bool {
        let Some(w) = self.writer.as_mut() else {
            return false;
        };
        match f(w) {
            Ok(()) => true,
            Err(source) => {
                self.error.get_or_insert(Error::Write {
                    path: self.path.clone(),
                    source,
                });
                // Stop writing: the file stays readable up to the last complete chunk (the
                // mcap writer refuses further writes after a failed one, also when dropped).
                self.writer = None;
                false
            }
        }
    }

    /// Write one message: (channel, MCAP sequence, log time, publish time).
    fn write<T: Serialize>(
        &mut self,
        (channel_id, sequence, log, publish): (u16, u32, i64, i64),
        msg: &T,
    ) {
        cdr::encode_into(&mut self.buf, msg);
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time: log.max(0) as u64,
            publish_time: publish.max(0) as u64,
        };
        let buf = std::mem::take(&mut self.buf);
        if self.io(|w| w.write_to_known_channel(&header, &buf)) {
            self.messages_written += 1;
        }
        self.buf = buf;
    }

    fn schedule(&mut self, valve: usize, ev: &ScheduleEvent) {
        if self.writer.is_none() {
            return;
        }
        let seq = self.schedule_seq[valve];
        self.schedule_seq[valve] = seq.wrapping_add(1);
        let id = self.channels[valve][channel_of(Role::Schedule)];
        let publish = publish_time(ev.source_time_ns, ev.receive_time_ns);
        self.write((id, seq, ev.receive_time_ns, publish), ev);
    }

    fn finalize(&mut self) {
        if self.writer.is_none() {
            return;
        }
        let count = |v: u64| v.to_string();
        let mut metadata = BTreeMap::from([
            ("ticks_written".to_string(), count(self.ticks_written)),
            ("messages_written".to_string(), count(self.messages_written)),
            ("dropped_ticks".to_string(), count(self.losses.not_recorded)),
            ("dropped_events".to_string(), count(self.losses.inputs)),
            ("dropped_upstream".to_string(), count(self.losses.upstream)),
            (
                "end_time_ns".to_string(),
                chrono::Utc::now()
                    .timestamp_nanos_opt()
                    .unwrap_or(0)
                    .to_string(),
            ),
            (
                "parameter_changes".to_string(),
                self.param_changes.join("\n"),
            ),
        ]);
        if let Some(step) = self.losses.inputs_lost_from {
            metadata.insert("inputs_lost_from_step".to_string(), count(step));
        }
        if let Some(next) = self.continues.take() {
            metadata.insert(CONTINUES.to_string(), next);
        }
        let meta = Metadata {
            name: FINAL_METADATA.to_string(),
            metadata,
        };
        if self.io(|w| w.write_metadata(&meta)) && self.io(|w| w.finish().map(|_| ())) {
            if let Some(w) = self.writer.take() {
                let mut file = w.into_inner();
                if let Err(source) = file.flush() {
                    self.error.get_or_insert(Error::Write {
                        path: self.path.clone(),
                        source: source.into(),
                    });
                }
            }
        }
    }
}

/// What the shell lost before the recorder, for the final metadata record.
#[derive(Debug, Clone, Copy, Default)]
struct Losses {
    /// Events the shell's queues dropped, and the inputs among them.
    upstream: u64,
    inputs: u64,
    /// Steps declared not (fully) recorded.
    not_recorded: u64,
    /// The first step the lost inputs affected.
    inputs_lost_from: Option<u64>,
}

/// Log and publish time of a command's message.
fn command_times(c: &CommandRecord) -> (i64, i64) {
    let publish = publish_time(c.source_time_ns, c.receive_time_ns);
    (c.receive_time_ns, publish)
}

/// Publish time of a command or schedule entry: the sender's source time if known (not 0),
/// else the receive time.
fn publish_time(source_time_ns: i64, receive_time_ns: i64) -> i64 {
    if source_time_ns > 0 {
        source_time_ns
    } else {
        receive_time_ns
    }
}

impl<W: Write + Seek> Drop for Recorder<W> {
    fn drop(&mut self) {
        self.finalize();
    }
}

/// A writer that fails like a full disk, for the tests of the recorder and of its shells.
#[cfg(test)]
pub(crate) mod testing {
    use std::io::{self, Seek, SeekFrom, Write};

    use super::*;
    use crate::model::ValveParams;

    /// Fails every write that would go past `limit` bytes.
    pub struct FullDisk {
        pub inner: io::Cursor<Vec<u8>>,
        pub limit: u64,
    }

    impl Write for FullDisk {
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

    impl Seek for FullDisk {
        fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    pub fn info() -> RunInfo {
        RunInfo::simulate(
            ValveParams::preset("mpye_5_1_8_hf").unwrap(),
            BTreeMap::new(),
        )
    }

    /// A recorder (uncompressed 4 KiB chunks) on a disk that is full after `limit` bytes.
    pub fn on_full_disk(limit: u64) -> Result<Recorder<FullDisk>, Error> {
        let disk = FullDisk {
            inner: io::Cursor::new(Vec::new()),
            limit,
        };
        let opts = RecordOptions {
            chunk_size: 4096,
            compression: Compression::None,
            ..RecordOptions::default()
        };
        Recorder::with_writer(disk, "x.mcap".into(), &opts, &info(), 0)
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;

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
        o.chunk_size = 3;
        assert!(o.validate().unwrap_err().to_string().contains("chunk_size"));
        o.chunk_size = 4096;
        o.file_name = Some("a/b.mcap".into());
        assert!(o.validate().unwrap_err().to_string().contains("file_name"));
    }

    #[test]
    fn default_file_name_is_utc_stamped() {
        let t = chrono::DateTime::from_timestamp(1_800_000_000, 123_000_000).unwrap();
        assert_eq!(
            RecordOptions::default_file_name(&info(), t),
            "valve_sim_20270115T080000.123Z.mcap"
        );
    }

    /// Regression: two valves of one launch file, started in the same millisecond, both chose
    /// `valve_sim_<time>.mcap`; the second one's recording failed ("File exists") and it exited.
    #[test]
    fn two_nodes_started_in_one_millisecond_name_their_recordings_apart() {
        let t = chrono::DateTime::from_timestamp(1_800_000_000, 123_000_000).unwrap();
        let name = |ns: &str| {
            let mut run = info();
            run.namespace = ns.into();
            RecordOptions::default_file_name(&run, t)
        };
        assert_eq!(
            name("/arm/elbow/flexor"),
            "arm_elbow_flexor_valve_sim_20270115T080000.123Z.mcap"
        );
        assert_ne!(name("/arm/elbow/flexor"), name("/arm/elbow/extensor"));
    }

    #[test]
    fn full_disk_at_start_is_an_error() {
        assert!(matches!(on_full_disk(100), Err(Error::Write { .. })));
    }

    #[test]
    fn write_failure_while_running_is_reported_not_fatal() {
        let mut rec = on_full_disk(20_000).unwrap();
        for i in 0..2000 {
            rec.tick(i, &Output::default(), i as i64 * 1_000_000);
        }
        let written = rec.stats().messages_written;
        assert!(written > 0 && written < 8000, "{written}");
        let e = rec.error().expect("the disk filled up");
        assert!(crate::record::with_causes(e).contains("disk full"), "{e}");
        // Nothing is written after the failure, and finishing reports it.
        rec.tick(2000, &Output::default(), 0);
        assert_eq!(rec.stats().messages_written, written);
        let e = rec.finish().unwrap_err();
        assert!(matches!(e, Error::Write { .. }), "{e}");
    }

    #[test]
    fn poll_flushes_once_per_flush_interval() {
        let mut rec = on_full_disk(u64::MAX).unwrap();
        let t0 = Instant::now();
        let flushed = |rec: &Recorder<FullDisk>| rec.stats().bytes;
        rec.poll(t0);
        let at_start = flushed(&rec);
        for i in 0..10 {
            rec.tick(i, &Output::default(), i as i64);
        }
        rec.poll(t0 + Duration::from_millis(499));
        assert_eq!(flushed(&rec), at_start, "flushed before the interval");
        rec.poll(t0 + Duration::from_millis(500));
        let after = flushed(&rec);
        assert!(after > at_start, "the chunk was not closed and flushed");
        rec.tick(10, &Output::default(), 10);
        rec.poll(t0 + Duration::from_millis(999));
        assert_eq!(flushed(&rec), after, "the interval restarts at a flush");
        rec.poll(t0 + Duration::from_millis(1000));
        assert!(flushed(&rec) > after);
    }
}
