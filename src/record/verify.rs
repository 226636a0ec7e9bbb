//! Bit-exact re-simulation of a recording: rebuild the model from the `valve_sim` metadata
//! record, apply the replay schedule (commands, parameter changes, resets) at the recorded
//! steps, and compare every recorded output message byte for byte with the recomputed one.

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;

use byteorder::LittleEndian;
use mcap::records::Record;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::model::{param_specs, ConfigError, Output, Valve, ValveParams};
use crate::msgs::{Float64, FluidPressure, Header, TickMessages, Time, ValveState};

use super::meta::{MetaError, RunInfo, FINAL_METADATA, RUN_METADATA};
use super::reader::{ReadError, Reader};
use super::schema::{MESSAGE_ENCODING, PROFILE};
use super::topics::{Role, ScheduleEvent};

/// CDR little-endian encapsulation header of every ROS 2 message.
pub const CDR_HEADER: [u8; 4] = [0, 1, 0, 0];

/// Why a file cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("`{path}` is not a valve_sim recording: {reason}")]
    Foreign { path: String, reason: String },
    #[error(transparent)]
    Meta(#[from] MetaError),
    #[error("the recorded parameters do not build a model: {0}")]
    Model(#[from] ConfigError),
    #[error("cannot decode a `{topic}` message (MCAP sequence {sequence}): {reason}")]
    Decode {
        topic: String,
        sequence: u32,
        reason: String,
    },
    #[error("the replay schedule is inconsistent: {0}")]
    Schedule(String),
    #[error(
        "the recorder dropped {0} input events (commands, parameter changes or resets) while \
         recording: this run cannot be re-simulated bit for bit"
    )]
    DroppedEvents(u64),
}

/// The first recorded value that the re-simulation does not reproduce.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    pub topic: String,
    /// Log time of the recorded message, ns.
    pub log_time_ns: u64,
    /// Model step of the message (MCAP sequence, unwrapped).
    pub step: u64,
    /// Field path, e.g. `spool_position` or `header.stamp.sec`.
    pub field: String,
    pub recorded: String,
    pub recomputed: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "first divergence on `{}` at log time {}.{:09} s (step {}): field `{}` recorded {} \
             recomputed {}",
            self.topic,
            self.log_time_ns / 1_000_000_000,
            self.log_time_ns % 1_000_000_000,
            self.step,
            self.field,
            self.recorded,
            self.recomputed
        )
    }
}

/// What a replay checked.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    pub info: Option<RunInfo>,
    /// Model steps re-simulated.
    pub steps: u64,
    /// Output messages compared bit for bit.
    pub messages_checked: u64,
    pub commands: u64,
    /// Commands applied from the replay schedule (topic, lock-step, watchdog, profile).
    pub commands_applied: u64,
    pub parameter_changes: u64,
    pub resets: u64,
    /// Whether the file was finalized (summary and footer present).
    pub complete: bool,
    /// Ticks the recorder dropped (from the final record): their messages are missing, the
    /// re-simulation runs through them.
    pub dropped_ticks: u64,
    /// Events the node's own record queue dropped under overload (ticks or inputs: if inputs
    /// were among them, the re-simulation diverges).
    pub dropped_upstream: u64,
}

/// Result of a replay.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Every recorded output was reproduced bit for bit.
    Identical(Report),
    Diverged(Box<Divergence>, Report),
}

/// Replay `path`. A truncated file (not finalized) is an error unless `allow_truncated`, in
/// which case its readable part is checked.
pub fn verify(path: &Path, allow_truncated: bool) -> Result<Outcome, VerifyError> {
    let mut r = Reader::open(path)?;
    let mut st = State::new(path);
    loop {
        let rec = match r.next_record() {
            Ok(Some(rec)) => rec,
            Ok(None) => {
                st.report.complete = true;
                break;
            }
            Err(ReadError::Truncated { .. }) if allow_truncated => break,
            Err(e) => return Err(e.into()),
        };
        if let Some(d) = st.record(rec)? {
            return Ok(Outcome::Diverged(Box::new(d), st.report));
        }
    }
    if st.model.is_none() {
        return Err(st.foreign(format!("it has no `{RUN_METADATA}` metadata record")));
    }
    Ok(Outcome::Identical(st.report))
}

struct Model {
    valve: Valve,
    params: ValveParams,
    steps: u64,
    last: Option<Output>,
}

struct State {
    path: String,
    profile: Option<String>,
    /// schema id -> schema name.
    schemas: BTreeMap<u16, String>,
    /// channel id -> (topic, schema name, message encoding).
    channels: BTreeMap<u16, (String, String, String)>,
    roles: BTreeMap<u16, Role>,
    model: Option<Model>,
    pending: VecDeque<ScheduleEvent>,
    last_step: u64,
    report: Report,
}

fn decode<T: DeserializeOwned>(topic: &str, sequence: u32, data: &[u8]) -> Result<T, VerifyError> {
    let err = |reason: String| VerifyError::Decode {
        topic: topic.to_string(),
        sequence,
        reason,
    };
    let body = data
        .strip_prefix(&CDR_HEADER)
        .ok_or_else(|| err("no CDR little-endian encapsulation header".into()))?;
    rustdds::cdr_encoding::from_bytes::<T, LittleEndian>(body)
        .map(|(v, _)| v)
        .map_err(|e| err(e.to_string()))
}

/// CDR bytes of a message, header included.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    let mut buf = CDR_HEADER.to_vec();
    rustdds::cdr_encoding::to_writer::<T, LittleEndian, _>(&mut buf, msg)
        .expect("plain message structs always serialize");
    buf
}

/// First differing leaf of two JSON values, as (path, a, b).
fn first_difference(
    path: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => x.iter().find_map(|(k, va)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            first_difference(&p, va, y.get(k).unwrap_or(&Value::Null))
        }),
        _ if a != b => Some((path.to_string(), a.to_string(), b.to_string())),
        _ => None,
    }
}

impl State {
    fn new(path: &Path) -> Self {
        State {
            path: path.display().to_string(),
            profile: None,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            roles: BTreeMap::new(),
            model: None,
            pending: VecDeque::new(),
            last_step: 0,
            report: Report::default(),
        }
    }

    fn foreign(&self, reason: String) -> VerifyError {
        VerifyError::Foreign {
            path: self.path.clone(),
            reason,
        }
    }

    fn record(&mut self, rec: Record<'static>) -> Result<Option<Divergence>, VerifyError> {
        match rec {
            Record::Header(h) => {
                if h.profile != PROFILE {
                    return Err(self.foreign(format!(
                        "its MCAP profile is `{}` (library `{}`), not `{PROFILE}`",
                        h.profile, h.library
                    )));
                }
                self.profile = Some(h.profile);
            }
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels
                    .insert(c.id, (c.topic, schema, c.message_encoding));
                self.map_roles();
            }
            Record::Metadata(m) if m.name == RUN_METADATA => {
                if self.model.is_some() {
                    return Err(self.foreign(format!("it has two `{RUN_METADATA}` records")));
                }
                let info = RunInfo::from_metadata(&m.metadata)?;
                self.model = Some(Model {
                    valve: Valve::new(info.params.clone())?,
                    params: info.params.clone(),
                    steps: 0,
                    last: None,
                });
                self.report.info = Some(info);
                self.map_roles();
            }
            Record::Metadata(m) if m.name == FINAL_METADATA => {
                let n = |k: &str| {
                    m.metadata
                        .get(k)
                        .and_then(|v| v.parse::<u64>().ok())
                        .unwrap_or(0)
                };
                if n("dropped_events") > 0 {
                    return Err(VerifyError::DroppedEvents(n("dropped_events")));
                }
                self.report.dropped_ticks = n("dropped_ticks");
                self.report.dropped_upstream = n("dropped_upstream");
            }
            Record::Message { header, data } => {
                if self.model.is_none() {
                    return Err(self.foreign(format!(
                        "a message comes before any `{RUN_METADATA}` metadata record"
                    )));
                }
                let Some(role) = self.roles.get(&header.channel_id).copied() else {
                    return Ok(None); // a channel replay does not check
                };
                let topic = self.channels[&header.channel_id].0.clone();
                match role {
                    Role::Schedule => {
                        let ev: ScheduleEvent = decode(&topic, header.sequence, &data)?;
                        self.pending.push_back(ev);
                    }
                    Role::Command => self.report.commands += 1,
                    _ => {
                        let step = self.unwrap_step(header.sequence);
                        let out = self.advance(step)?;
                        return self.compare(role, &topic, header.log_time, step, &out, &data);
                    }
                }
            }
            _ => {}
        }
        Ok(None)
    }

    /// Channels whose topic and type match a role of the run.
    fn map_roles(&mut self) {
        let Some(info) = &self.report.info else {
            return;
        };
        for (id, (topic, schema, enc)) in &self.channels {
            for role in Role::ALL {
                if info.topics.get(role) == topic
                    && role.msg_type().name() == schema
                    && enc == MESSAGE_ENCODING
                {
                    self.roles.insert(*id, role);
                }
            }
        }
    }

    /// MCAP sequences are the low 32 bits of the step; steps never go backwards.
    fn unwrap_step(&mut self, seq: u32) -> u64 {
        let mut s = (self.last_step & !0xFFFF_FFFF) | seq as u64;
        if s + (1 << 31) < self.last_step {
            s += 1 << 32;
        }
        self.last_step = self.last_step.max(s);
        s
    }

    /// Run the model until its output of `step` is known and return it.
    fn advance(&mut self, step: u64) -> Result<Output, VerifyError> {
        let m = self.model.as_mut().expect("checked by caller");
        if m.steps > step + 1 {
            return Err(VerifyError::Schedule(format!(
                "an output of step {step} comes after outputs of step {}",
                m.steps - 1
            )));
        }
        while m.steps <= step {
            while let Some(ev) = self.pending.front() {
                if ev.step > m.steps {
                    break;
                }
                if ev.step < m.steps {
                    return Err(VerifyError::Schedule(format!(
                        "an event for step {} is recorded after the output of step {}",
                        ev.step,
                        m.steps - 1
                    )));
                }
                let ev = self.pending.pop_front().expect("front exists");
                match ev.kind {
                    ScheduleEvent::KIND_COMMAND => {
                        m.valve.command(ev.command_voltage);
                        self.report.commands_applied += 1;
                    }
                    ScheduleEvent::KIND_PARAMETER => {
                        let v = ev.parameter_value().ok_or_else(|| {
                            VerifyError::Schedule(format!(
                                "parameter `{}` has unknown type {}",
                                ev.parameter_name, ev.parameter_type
                            ))
                        })?;
                        // Node settings (watchdog, recording) are not model parameters: their
                        // effects (watchdog trips) are in the schedule themselves.
                        if param_specs().iter().any(|s| s.name == ev.parameter_name) {
                            m.params.set(&ev.parameter_name, &v)?;
                            m.valve.update_params(m.params.clone())?;
                        }
                        self.report.parameter_changes += 1;
                    }
                    ScheduleEvent::KIND_RESET => {
                        m.valve.reset();
                        self.report.resets += 1;
                    }
                    k => {
                        return Err(VerifyError::Schedule(format!("unknown event kind {k}")));
                    }
                }
            }
            m.last = Some(m.valve.step());
            m.steps += 1;
            self.report.steps = m.steps;
        }
        Ok(m.last.expect("stepped at least once"))
    }

    fn compare(
        &mut self,
        role: Role,
        topic: &str,
        log_time: u64,
        step: u64,
        out: &Output,
        data: &[u8],
    ) -> Result<Option<Divergence>, VerifyError> {
        let seq = step as u32;
        self.report.messages_checked += 1;
        // The recorded header is kept: stamps and frame ids are not model outputs.
        let ours = |h: &Header| TickMessages::new(out, h.stamp, &h.frame_id);
        let plain = || TickMessages::new(out, Time::default(), "");
        let (recorded, recomputed) = match role {
            Role::SpoolPosition => check::<Float64>(topic, seq, data, |_| plain().spool_position)?,
            Role::MassFlow => check::<Float64>(topic, seq, data, |_| plain().mass_flow)?,
            Role::ChamberPressure => {
                check::<FluidPressure>(topic, seq, data, |rec| ours(&rec.header).chamber_pressure)?
            }
            Role::State => check::<ValveState>(topic, seq, data, |rec| ours(&rec.header).state)?,
            Role::Command | Role::Schedule => return Ok(None),
        };
        let Some(recomputed) = recomputed else {
            return Ok(None); // identical bytes
        };
        let (field, a, b) = first_difference("", &recorded, &recomputed).unwrap_or((
            "(bytes)".into(),
            "a value".into(),
            "a different bit pattern (sign of zero or NaN payload)".into(),
        ));
        Ok(Some(Divergence {
            topic: topic.to_string(),
            log_time_ns: log_time,
            step,
            field,
            recorded: a,
            recomputed: b,
        }))
    }
}

fn to_json<T: Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// Decode the recorded message, build ours from it and compare the bytes. Returns the recorded message as
/// JSON and, if the bytes differ, ours.
fn check<T: Serialize + DeserializeOwned>(
    topic: &str,
    seq: u32,
    data: &[u8],
    ours: impl FnOnce(&T) -> T,
) -> Result<(serde_json::Value, Option<serde_json::Value>), VerifyError> {
    let rec: T = decode(topic, seq, data)?;
    let ours = ours(&rec);
    let diff = (encode(&ours) != data).then(|| to_json(&ours));
    Ok((to_json(&rec), diff))
}
