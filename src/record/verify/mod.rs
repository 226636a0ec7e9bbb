//! Bit-exact re-simulation of a recording: rebuild the model from the `valve_sim` metadata
//! record, apply the replay schedule (commands, parameter changes, resets, and a run with
//! loops' pressure setpoints and joint targets) at the recorded steps, and compare every recorded output message byte for byte with the recomputed one.
//! A valve terminal's recording re-simulates every valve, each from its own schedule, and
//! checks `states` (every valve) and whatever per-valve outputs were recorded; a divergence
//! names the valve.
//!
//! The re-simulation is a [`Bank`], the type the node and `simulate` step: built from the
//! recorded valves and joints (each joint's actuator from its recorded kind, preset and
//! parameters by the model's [`table`]), fed the schedule entries of every valve and the
//! setpoints in file order
//! (the order the shell took them; a runtime actuator parameter such as `load_force` comes in
//! the schedule of the joint's first valve), and stepped once per recorded step. The outputs
//! of a step are compared once every input of that step is read: a shell records a step's
//! inputs before any output of the next step, not always before the step's own outputs (a
//! watchdog trips while the terminal's earlier valves are already out). `joint_states` is
//! compared bit for bit like the valves' outputs.
//!
//! A node that fell behind declares what it did not record in the first valve's schedule:
//! the steps whose outputs were thinned (`KIND_GAP`: re-simulated, counted in
//! [`Report::ticks_not_recorded`]) and the step from which inputs were lost
//! (`KIND_INPUTS_LOST`: outputs from there on are not checked, the outcome is
//! [`Outcome::InputsLost`]).
//!
//! [`table`]: crate::model::actuator::table

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;

use mcap::records::{MessageHeader, Record};
use serde::de::DeserializeOwned;

use crate::model::actuator::table;
use crate::model::{
    Bank, BankError, BankSpec, BankState, Change, JointDraft, SpecError, ValveSpec,
};

use super::meta::{RunInfo, FINAL_METADATA, RUN_METADATA};
use super::reader::{scan, Reader};
use super::schema::{MsgType, MESSAGE_ENCODING, PROFILE};
use super::start::{Start, CONTINUES, START_STATE};
use super::topics::{Role, ScheduleEvent, SetpointEvent, TerminalRole};
use super::{cdr, Error};

mod compare;
pub mod run_set;

use compare::{compare, compare_joints, compare_states};

/// The first recorded value that the re-simulation does not reproduce.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// The valve of a terminal whose output diverged (`None` for a single valve).
    pub valve: Option<String>,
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
        if let Some(v) = &self.valve {
            write!(f, "valve `{v}`: ")?;
        }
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
    /// Pressure setpoints and joint targets applied from the setpoint schedule.
    pub setpoints_applied: u64,
    pub resets: u64,
    /// Whether the file was finalized (summary and footer present).
    pub complete: bool,
    /// Steps the file declares not (fully) recorded: their outputs are missing, the
    /// re-simulation runs through them.
    pub ticks_not_recorded: u64,
    /// The step from which the file declares inputs lost: outputs from there on are not
    /// checked.
    pub inputs_lost_from: Option<u64>,
    /// Output messages of steps after the loss of inputs, not checked.
    pub outputs_unchecked: u64,
    /// Events the node's own record queues dropped under overload (from the final record).
    pub dropped_upstream: u64,
    /// A file of a split run: where it starts, its state completed with the parameters in
    /// force ([`run_set`]).
    pub start: Option<Start>,
    /// A split run's file that is not its last: the file the run continues in.
    pub continues: Option<String>,
    /// The re-simulated bank's state at the end (what the next file of a split run starts
    /// from).
    pub end_state: Option<BankState>,
}

/// Result of a replay.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Every recorded output was reproduced bit for bit.
    Identical(Report),
    /// Inputs were lost from [`Report::inputs_lost_from`] on; every recorded output before that
    /// step was reproduced bit for bit.
    InputsLost(Report),
    Diverged(Box<Divergence>, Report),
}

/// Replay `path`. A truncated file (not finalized) is an error unless `allow_truncated`, in
/// which case its readable part is checked. Damage (a CRC that does not match, a record that
/// does not parse) is an error, found before any re-simulation, never a divergence.
pub fn verify(path: &Path, allow_truncated: bool) -> Result<Outcome, Error> {
    run(path, allow_truncated)
}

fn run(path: &Path, allow_truncated: bool) -> Result<Outcome, Error> {
    let limit = step_limit(path, allow_truncated)?;
    let mut r = Reader::open(path)?;
    let mut st = State::new(path, limit);
    loop {
        st.offset = r.offset();
        let rec = match r.next_record() {
            Ok(Some(rec)) => rec,
            Ok(None) => {
                st.report.complete = true;
                break;
            }
            Err(Error::Truncated { .. }) if allow_truncated => break,
            Err(e) => return Err(e),
        };
        if let Some(d) = st.record(rec)? {
            return Ok(Outcome::Diverged(Box::new(d), st.report));
        }
    }
    if st.bank.is_none() {
        return Err(st.foreign(format!("it has no `{RUN_METADATA}` metadata record")));
    }
    if let Some(d) = st.flush()? {
        return Ok(Outcome::Diverged(Box::new(d), st.report));
    }
    // Through the steps declared not recorded at the end (a split file ends at its seam).
    if st.report.inputs_lost_from.is_none() && st.steps < st.gaps_until {
        st.advance(st.gaps_until - 1)?;
    }
    st.report.end_state = st.bank.as_ref().map(Bank::state);
    match st.report.inputs_lost_from {
        None => Ok(Outcome::Identical(st.report)),
        Some(_) => Ok(Outcome::InputsLost(st.report)),
    }
}

/// A first linear pass over `path`: every CRC is checked (chunks, data section, summary), and
/// the re-simulation is bounded by the ticks the file holds: the most messages of any one
/// channel (every written tick has one message per output channel), raised by each gap the
/// file declares before the outputs that follow it. A step beyond that is damage.
fn step_limit(path: &Path, allow_truncated: bool) -> Result<u64, Error> {
    let mut s = scan(path)?;
    match s.problem.take() {
        None => {}
        Some(Error::Truncated { .. }) if allow_truncated => {}
        Some(e) => return Err(e),
    }
    Ok(s.channels.values().map(|c| c.count).max().unwrap_or(0))
}

/// A recorded output waiting for every input of its step: (channel, topic, log time, step,
/// data).
type Deferred = (Channel, String, u64, u64, Vec<u8>);

/// What a recorded channel is to replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Channel {
    /// A channel of valve `.0` (index in [`RunInfo::valves`]).
    Valve(usize, Role),
    Terminal(TerminalRole),
    JointStates,
    /// The pressure setpoints and joint targets (a run with loops).
    Setpoints,
}

/// An input not applied yet: valve `.0`'s schedule entry, or a setpoint.
#[derive(Debug, Clone, PartialEq)]
enum Input {
    Schedule(usize, ScheduleEvent),
    Setpoint(SetpointEvent),
}

impl Input {
    /// The step before which it takes effect.
    fn step(&self) -> u64 {
        match self {
            Input::Schedule(_, ev) => ev.step,
            Input::Setpoint(ev) => ev.step,
        }
    }
}

struct State {
    path: String,
    profile: Option<String>,
    /// schema id -> schema name.
    schemas: BTreeMap<u16, String>,
    /// channel id -> (topic, schema name, message encoding).
    channels: BTreeMap<u16, (String, String, String)>,
    roles: BTreeMap<u16, Channel>,
    /// The valves' names, in bank order; empty until the `valve_sim` metadata record.
    names: Vec<String>,
    /// The re-simulation, from the `valve_sim` metadata record on.
    bank: Option<Bank>,
    /// Every valve's schedule entries and the setpoints not applied yet, in file order.
    pending: VecDeque<Input>,
    /// Steps done (the next step's index).
    steps: u64,
    /// The outputs of the last step seen, not compared yet.
    deferred: Vec<Deferred>,
    last_step: u64,
    /// Steps the file can justify (see [`step_limit`]).
    limit: u64,
    /// The end of the last step the file declares not recorded.
    gaps_until: u64,
    /// Bytes of the file read so far.
    offset: u64,
    report: Report,
}

fn decode<T: DeserializeOwned>(topic: &str, sequence: u32, data: &[u8]) -> Result<T, Error> {
    cdr::decode(data).map_err(|e| Error::Decode {
        topic: topic.to_string(),
        sequence,
        source: Box::new(e),
    })
}

fn foreign(path: &str, reason: String) -> Error {
    Error::Foreign {
        path: path.to_string(),
        reason,
    }
}

impl State {
    fn new(path: &Path, limit: u64) -> Self {
        State {
            path: path.display().to_string(),
            profile: None,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            roles: BTreeMap::new(),
            names: Vec::new(),
            bank: None,
            pending: VecDeque::new(),
            steps: 0,
            deferred: Vec::new(),
            last_step: 0,
            limit,
            gaps_until: 0,
            offset: 0,
            report: Report::default(),
        }
    }

    fn foreign(&self, reason: String) -> Error {
        foreign(&self.path, reason)
    }

    fn record(&mut self, rec: Record<'static>) -> Result<Option<Divergence>, Error> {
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
                if self.bank.is_some() {
                    return Err(self.foreign(format!("it has two `{RUN_METADATA}` records")));
                }
                let info = RunInfo::from_metadata(&m.metadata)?;
                let legacy = info.legacy_joints();
                if !legacy.is_empty() {
                    return Err(Error::Actuated(legacy.join(", ")));
                }
                self.build(&info)?;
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
                if n("dropped_events") > 0 && self.report.inputs_lost_from.is_none() {
                    return Err(Error::DroppedEvents(n("dropped_events")));
                }
                self.report.dropped_upstream = n("dropped_upstream");
                self.report.continues = m.metadata.get(CONTINUES).cloned();
            }
            Record::Metadata(m) if m.name == START_STATE => {
                self.start(Start::from_metadata(&m.metadata)?)?;
            }
            Record::Message { header, data } => return self.message(&header, &data),
            _ => {}
        }
        Ok(None)
    }

    /// The bank of `info`: each joint's actuator from its kind's preset and the recorded
    /// parameters ([`table::build`]), checked as every bank is ([`BankSpec::new`]).
    fn build(&mut self, info: &RunInfo) -> Result<(), Error> {
        let mut joints = Vec::new();
        for j in info.joint_list() {
            let params = j.params.iter().map(|(n, x)| (n.as_str(), *x));
            let actuator = table::build(&j.actuator, j.preset.as_deref(), params).map_err(|e| {
                Error::Joint {
                    joint: j.name.clone(),
                    reason: e.to_string(),
                }
            })?;
            let valves = j.valves.iter().map(|&v| info.valves[v].name.clone());
            joints.push(JointDraft {
                name: j.name.clone(),
                valves: valves.collect(),
                actuator,
            });
        }
        let valves = (info.valves.iter())
            .map(|v| ValveSpec {
                name: v.name.clone(),
                params: v.params.clone(),
            })
            .collect();
        let spec = BankSpec::new(valves, joints).map_err(|e| match e {
            SpecError::Valve { source, .. } => Error::Model(source),
            SpecError::Actuator { joint, source } => Error::Actuator {
                joint: info.joint_list()[joint].name.clone(),
                source: Box::new(source),
            },
            e => Error::Spec(e),
        })?;
        self.names = info.valves.iter().map(|v| v.name.clone()).collect();
        self.bank = Some(Bank::new(&spec));
        Ok(())
    }

    /// Channels whose topic and type match a role of the run.
    fn map_roles(&mut self) {
        let Some(info) = &self.report.info else {
            return;
        };
        for (id, (topic, schema, enc)) in &self.channels {
            if enc != MESSAGE_ENCODING {
                continue;
            }
            for (i, valve) in info.valves.iter().enumerate() {
                for role in Role::ALL {
                    if valve.topics.get(role) == topic && role.msg_type().name() == schema {
                        self.roles.insert(*id, Channel::Valve(i, role));
                    }
                }
            }
            for role in TerminalRole::ALL {
                let ours = info.terminal.as_ref().map(|t| role.topic(t));
                if ours == Some(topic.as_str()) && role.msg_type().name() == schema {
                    self.roles.insert(*id, Channel::Terminal(role));
                }
            }
            let joints = info.joints.as_ref().map(|j| j.topic.as_str());
            if joints == Some(topic.as_str()) && MsgType::JointState.name() == schema {
                self.roles.insert(*id, Channel::JointStates);
            }
            if *topic == info.setpoint_topic() && MsgType::SetpointEvent.name() == schema {
                self.roles.insert(*id, Channel::Setpoints);
            }
        }
    }

    /// A recorded message: schedule entries are queued, outputs deferred until every input
    /// of their step is read ([`State::flush`]).
    fn message(
        &mut self,
        header: &MessageHeader,
        data: &[u8],
    ) -> Result<Option<Divergence>, Error> {
        if self.bank.is_none() {
            return Err(foreign(
                &self.path,
                format!("a message comes before any `{RUN_METADATA}` metadata record"),
            ));
        }
        let Some(channel) = self.roles.get(&header.channel_id).copied() else {
            return Ok(None); // a channel replay does not check
        };
        let topic = self.channels[&header.channel_id].0.clone();
        match channel {
            Channel::Valve(v, Role::Schedule) => {
                let ev: ScheduleEvent = decode(&topic, header.sequence, data)?;
                match ev.kind {
                    // Declarations: they precede the outputs they concern.
                    ScheduleEvent::KIND_GAP => {
                        let n = u64::try_from(ev.integer_value).unwrap_or(0);
                        self.limit = self.limit.saturating_add(n);
                        self.gaps_until = self.gaps_until.max(ev.step.saturating_add(n));
                        self.report.ticks_not_recorded += n;
                    }
                    ScheduleEvent::KIND_INPUTS_LOST => {
                        let from = self.report.inputs_lost_from.get_or_insert(ev.step);
                        *from = (*from).min(ev.step);
                    }
                    _ => self.pending.push_back(Input::Schedule(v, ev)),
                }
                return Ok(None);
            }
            Channel::Setpoints => {
                let ev: SetpointEvent = decode(&topic, header.sequence, data)?;
                self.pending.push_back(Input::Setpoint(ev));
                return Ok(None);
            }
            Channel::Valve(_, Role::Command) | Channel::Terminal(TerminalRole::CommandVoltages) => {
                self.report.commands += 1;
                return Ok(None);
            }
            _ => {}
        }
        let step = self.output_step(header.sequence)?;
        if self
            .report
            .inputs_lost_from
            .is_some_and(|from| step >= from)
        {
            self.report.outputs_unchecked += 1;
            return Ok(None);
        }
        let mut found = None;
        if self.deferred.first().is_some_and(|d| d.3 != step) {
            found = self.flush()?;
        }
        self.report.messages_checked += 1;
        let d = (channel, topic, header.log_time, step, data.to_vec());
        self.deferred.push(d);
        Ok(found)
    }

    /// Re-simulates the deferred outputs' step and compares them, in file order.
    fn flush(&mut self) -> Result<Option<Divergence>, Error> {
        let Some(step) = self.deferred.first().map(|d| d.3) else {
            return Ok(None);
        };
        self.advance(step)?;
        let deferred = std::mem::take(&mut self.deferred);
        let bank = self.bank.as_ref().expect("outputs come after the metadata");
        let outs = bank.outputs();
        for (channel, topic, log_time, step, data) in &deferred {
            let at = (topic.as_str(), *log_time, *step);
            let d = match *channel {
                Channel::Valve(v, role) => {
                    let named = |d: Divergence| Divergence {
                        valve: (!self.names[v].is_empty()).then(|| self.names[v].clone()),
                        ..d
                    };
                    compare(role, at, &outs[v], data)?.map(named)
                }
                Channel::Terminal(_) => compare_states(&self.names, at, outs, data)?,
                Channel::JointStates => {
                    let info = self.report.info.as_ref().expect("metadata read");
                    compare_joints(info, at, bank.joint_states(), data)?
                }
                Channel::Setpoints => unreachable!("an input, not deferred"),
            };
            if d.is_some() {
                return Ok(d);
            }
        }
        Ok(None)
    }

    /// Runs the bank until its output of `step` is known, applying the schedule entries of
    /// each step before it.
    fn advance(&mut self, step: u64) -> Result<(), Error> {
        if self.steps > step + 1 {
            return Err(Error::Schedule(format!(
                "an output of step {step} comes after outputs of step {}",
                self.steps - 1
            )));
        }
        let bank = self.bank.as_mut().expect("outputs come after the metadata");
        while self.steps <= step {
            while let Some(input) = self.pending.pop_front() {
                let at = input.step();
                if at > self.steps {
                    self.pending.push_front(input);
                    break;
                }
                if at < self.steps {
                    return Err(Error::Schedule(format!(
                        "an event for step {at} is recorded after the output of step {}",
                        self.steps - 1
                    )));
                }
                match input {
                    Input::Schedule(v, ev) => {
                        apply(bank, (v, &ev), &mut self.pending, &mut self.report)?
                    }
                    Input::Setpoint(ev) => apply_setpoint(bank, &ev, &mut self.report)?,
                }
            }
            bank.step(&mut ());
            self.steps += 1;
            self.report.steps = self.steps;
        }
        Ok(())
    }

    /// The model step of an output message (its MCAP sequence, unwrapped), checked against
    /// what the file can justify.
    fn output_step(&mut self, sequence: u32) -> Result<u64, Error> {
        let step = unwrap_step(&mut self.last_step, sequence);
        if step >= self.limit {
            return Err(Error::StepBeyondFile {
                path: self.path.clone(),
                offset: self.offset,
                step,
                limit: self.limit,
            });
        }
        Ok(step)
    }
}

/// MCAP sequences are the low 32 bits of the step; steps never go backwards.
fn unwrap_step(last_step: &mut u64, seq: u32) -> u64 {
    let mut s = (*last_step & !0xFFFF_FFFF) | seq as u64;
    if s + (1 << 31) < *last_step {
        s += 1 << 32;
    }
    *last_step = (*last_step).max(s);
    s
}

/// Applies schedule entry `ev` of valve `v` before the bank's next step; a parameter change
/// takes the parameter changes of the same step that follow it in `pending` along (the shell
/// applied them as one set).
fn apply(
    bank: &mut Bank,
    (v, ev): (usize, &ScheduleEvent),
    pending: &mut VecDeque<Input>,
    report: &mut Report,
) -> Result<(), Error> {
    match ev.kind {
        ScheduleEvent::KIND_COMMAND => {
            // A command array gives every valve a command; the shell refused those to valves
            // a loop drives.
            if bank.takes_voltage(v) {
                bank.command(v, ev.command_voltage);
                report.commands_applied += 1;
            }
        }
        ScheduleEvent::KIND_PARAMETER => {
            let mut set = vec![(v, ev.clone())];
            while let Some(Input::Schedule(w, next)) = pending.front() {
                if next.kind != ScheduleEvent::KIND_PARAMETER || next.step != ev.step {
                    break;
                }
                set.push((*w, next.clone()));
                pending.pop_front();
            }
            let values = (set.iter())
                .map(|(_, e)| {
                    e.parameter_value().ok_or_else(|| {
                        Error::Schedule(format!(
                            "parameter `{}` has unknown type {}",
                            e.parameter_name, e.parameter_type
                        ))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            let changes = set.iter().zip(&values).map(|((valve, e), value)| Change {
                valve: *valve,
                name: &e.parameter_name,
                value,
            });
            bank.set_params(changes).map_err(|e| match e {
                BankError::Valve { source, .. } => Error::Model(source),
                BankError::Joint { joint, source } => Error::Actuator {
                    joint,
                    source: Box::new(source),
                },
                e @ BankError::NoValve { .. } => Error::Schedule(e.to_string()),
            })?;
            report.parameter_changes += set.len() as u64;
        }
        ScheduleEvent::KIND_RESET => {
            // The bank's reset is in every valve's schedule, one after the other: resetting
            // twice is resetting once; the first valve's counts.
            bank.reset();
            report.resets += u64::from(v == 0);
        }
        k => return Err(Error::Schedule(format!("unknown event kind {k}"))),
    }
    Ok(())
}

/// Applies setpoint `ev` before the bank's next step, as the shell handed it over (the bank
/// limits or refuses it again as it did then).
fn apply_setpoint(bank: &mut Bank, ev: &SetpointEvent, report: &mut Report) -> Result<(), Error> {
    let index = ev.index as usize;
    let (what, count) = match ev.kind {
        SetpointEvent::KIND_PRESSURE => ("valve", bank.len()),
        SetpointEvent::KIND_TARGET => ("joint", bank.joints().len()),
        k => return Err(Error::Schedule(format!("unknown setpoint kind {k}"))),
    };
    if index >= count {
        return Err(Error::Schedule(format!(
            "a setpoint for {what} {index} of a run with {count}"
        )));
    }
    match ev.kind {
        SetpointEvent::KIND_PRESSURE => bank.set_pressure(index, ev.value),
        _ => bank.set_target(index, ev.joint_target()),
    };
    report.setpoints_applied += 1;
    Ok(())
}
