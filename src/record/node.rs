//! Recording of the ROS node: [`attach`] builds what `node::attach_recorder` returns.
//!
//! The node's real-time loop offers its events to a bounded [`Sink`] without ever waiting (it
//! counts what does not fit); a bridge thread here takes them off, maps output ticks (which
//! restart at 1 after a reset) to the recording's monotonic step numbers, and hands them to the
//! [`Recorder`]. The bridge waits for the recorder when it is busy, so nothing is lost between
//! the two; under overload the node's sink drops and counts, and the count goes into
//! `/diagnostics` and the final metadata record.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::TryRecvError;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ros2_client::ParameterValue;

use crate::model::ParamValue;
use crate::node::sink::{Event, Level, RecorderStatus, SharedRecorderStatus, Sink, SinkReceiver};
use crate::node::{RecorderHandle as NodeRecorder, RunInfo as NodeRunInfo};

use super::meta::RunInfo;
use super::recorder::{CommandRecord, RecordError, RecordOptions, Recorder, POLL};
use super::schema::Qos;
use super::topics::{Origin, TopicNames};
use super::RecorderHandle;

/// Events the node's record sink holds (about 8 s at 1 kHz).
pub const NODE_QUEUE: usize = 8192;

/// Start recording a node run. Errors (unwritable directory, full disk) come before the node
/// joins the network: the caller reports them in one line and exits 2.
pub fn attach(info: &NodeRunInfo) -> Result<NodeRecorder, RecordError> {
    let (namespace, node_name) = match info.node_fqn.rsplit_once('/') {
        Some(("", n)) => ("/".to_string(), n.to_string()),
        Some((ns, n)) => (ns.to_string(), n.to_string()),
        None => ("/".to_string(), info.node_fqn.clone()),
    };
    let t = &info.topics;
    let node = &info.config.node;
    let run = RunInfo {
        source: "node".into(),
        node_name,
        namespace,
        clock_mode: node.clock_mode.to_string(),
        params: info.config.valve.clone(),
        topics: TopicNames {
            command: t.command_voltage.clone(),
            spool_position: t.spool_position.clone(),
            mass_flow: t.mass_flow.clone(),
            chamber_pressure: t.chamber_pressure.clone(),
            state: t.state.clone(),
            schedule: format!("{}/replay_schedule", info.node_fqn.trim_end_matches('/')),
        },
        extra: BTreeMap::from([
            (
                "real_time_factor".into(),
                format!("{:?}", node.real_time_factor),
            ),
            (
                "command_timeout".into(),
                format!("{:?}", node.command_timeout),
            ),
            (
                "failsafe_voltage".into(),
                format!("{:?}", node.failsafe_voltage),
            ),
        ]),
    };
    let opts = RecordOptions {
        dir: node.record_dir.clone().into(),
        lossless: true,
        output_qos: Qos {
            depth: crate::node::DATA_DEPTH as u32,
            ..Qos::DEFAULT
        },
        ..RecordOptions::default()
    };
    let (recorder, handle) = Recorder::start(&opts, &run)?;
    let status: SharedRecorderStatus = Arc::new(Mutex::new(RecorderStatus {
        level: Level::Ok,
        message: format!("recording to {}", handle.path().display()),
    }));
    let (sink, rx) = Sink::bounded(NODE_QUEUE);
    let stop = Arc::new(AtomicBool::new(false));
    let mut bridge = Bridge {
        handle,
        status: status.clone(),
        sink: sink.clone(),
        base: 0,
        last_stamp_ns: 0,
    };
    let thread = {
        let stop = stop.clone();
        std::thread::Builder::new()
            .name("valve_sim record bridge".into())
            .spawn(move || {
                bridge.run(&rx, &stop);
                let path = bridge.handle.path().display().to_string();
                let level = match recorder.finish() {
                    Ok(s) => match s.error {
                        None => (Level::Ok, format!("finalized {path}")),
                        Some(e) => (Level::Error, format!("{path}: {e}")),
                    },
                    Err(e) => (Level::Error, e.to_string()),
                };
                bridge.set_status(level.0, level.1);
            })
            .map_err(|e| RecordError::Thread(e.to_string()))?
    };
    Ok(NodeRecorder {
        sink,
        status,
        finish: Box::new(move || {
            stop.store(true, Ordering::Release);
            let _ = thread.join();
        }),
    })
}

struct Bridge {
    handle: RecorderHandle,
    status: SharedRecorderStatus,
    sink: Sink,
    /// Steps completed before the last reset (output ticks restart at 1 after a reset).
    base: u64,
    last_stamp_ns: i64,
}

fn param_value(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::Integer(i) => ParamValue::I64(*i),
        ParameterValue::Double(x) => ParamValue::F64(*x),
        ParameterValue::String(s) => ParamValue::Str(s.clone()),
        ParameterValue::Boolean(b) => ParamValue::Str(b.to_string()),
        _ => return None,
    })
}

impl Bridge {
    fn run(&mut self, rx: &SinkReceiver, stop: &AtomicBool) {
        let mut next_status = Instant::now();
        loop {
            // Drain, then sleep (see recorder::POLL): no wake-up per event, and the loop's
            // `try_send` never has to wake this thread.
            let mut got = 0;
            let gone = loop {
                match rx.try_recv() {
                    Ok(e) => {
                        self.event(e);
                        got += 1;
                    }
                    Err(TryRecvError::Empty) => break false,
                    Err(TryRecvError::Disconnected) => break true,
                }
            };
            if gone {
                break;
            }
            if stop.load(Ordering::Acquire) {
                // The loop has stopped: take what it left in the queue.
                while let Ok(e) = rx.try_recv() {
                    self.event(e);
                }
                break;
            }
            if Instant::now() >= next_status {
                self.report();
                next_status = Instant::now() + Duration::from_millis(500);
            }
            if got == 0 {
                std::thread::sleep(POLL);
            }
        }
        self.handle.note_upstream_drops(self.sink.dropped());
    }

    fn step(&self, tick: u64) -> u64 {
        self.base + tick.saturating_sub(1)
    }

    fn event(&mut self, e: Event) {
        match e {
            Event::Tick(t) => {
                self.last_stamp_ns = t.stamp.to_nanos();
                self.handle
                    .tick(self.step(t.output.tick), &t.output, self.last_stamp_ns);
            }
            Event::Command(c) => self.handle.command(CommandRecord {
                step: self.step(c.effective_tick),
                receive_time_ns: c.receive_time.to_nanos(),
                source_time_ns: c.source_time.map_or(0, |t| t.to_nanos()),
                voltage: c.value,
                origin: Origin::Topic,
            }),
            Event::ParamChange(p) => {
                if let Some(v) = param_value(&p.value) {
                    let step = self.step(p.effective_tick);
                    self.handle.parameter(step, self.last_stamp_ns, &p.name, &v);
                }
            }
            Event::WatchdogTrip {
                effective_tick,
                failsafe_voltage,
            } => self.handle.command(CommandRecord {
                step: self.step(effective_tick),
                receive_time_ns: self.last_stamp_ns,
                source_time_ns: 0,
                voltage: failsafe_voltage,
                origin: Origin::Watchdog,
            }),
            Event::Reset { after_tick } => {
                let step = self.base + after_tick;
                self.handle.reset(step, self.last_stamp_ns);
                self.base = step;
            }
        }
    }

    fn set_status(&self, level: Level, message: String) {
        if let Ok(mut s) = self.status.lock() {
            *s = RecorderStatus { level, message };
        }
    }

    fn report(&self) {
        let s = self.handle.stats();
        let (level, message) = match &s.error {
            Some(e) => (
                Level::Error,
                format!(
                    "write failed, recording stopped (the simulation goes on): {e}; {} is \
                     readable up to the failure",
                    s.path.display()
                ),
            ),
            None => (
                Level::Ok,
                format!(
                    "recording to {}: {} ticks, {} messages, {} bytes",
                    s.path.display(),
                    s.ticks_written,
                    s.messages_written,
                    s.bytes
                ),
            ),
        };
        self.set_status(level, message);
    }
}
