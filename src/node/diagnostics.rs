//! `/diagnostics` (diagnostic_msgs/DiagnosticArray), once a second: the real-time loop, the
//! commands, the watchdog and the recording, each with an OK/WARN/ERROR level. A level reflects
//! what happened in the last second (counters that grew), the values carry the totals.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::Duration;

use ros2_client::Publisher;

use crate::msgs::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};

use super::params::{ClockMode, Config};
use super::rt::{self, LoopStats, ValveCounts, Window};
use super::services::ParamState;
use super::sink::{Level, RecordSinks, RecorderStatus, Routed, SharedRecorderStatus, Sink};

/// Totals read once per report.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    pub ticks: u64,
    pub late_ticks: u64,
    pub missed_ticks: u64,
    pub non_finite_outputs: u64,
    pub commands: u64,
    /// `command_voltages` arrays taken and refused (wrong length).
    pub command_arrays: u64,
    pub rejected_arrays: u64,
    /// Voltage commands refused because a loop drives the valve.
    pub commands_refused: u64,
    /// Pressure setpoints and joint targets taken and refused, `pressure_setpoints` arrays
    /// refused (wrong length).
    pub pressure_setpoints: u64,
    pub pressure_setpoints_refused: u64,
    pub rejected_pressure_arrays: u64,
    pub targets: u64,
    pub targets_refused: u64,
    pub clamped: u64,
    pub rejected: u64,
    /// Commands lost because the loop's control queue was full.
    pub commands_dropped: u64,
    /// Samples on `command_voltage` that did not decode as std_msgs/Float64.
    pub undecodable_commands: u64,
    pub publish_dropped: u64,
    pub publish_failed: u64,
    /// Events the record queues dropped, and the inputs among them.
    pub record_dropped: u64,
    pub record_inputs_lost: u64,
    pub watchdog_trips: u64,
    /// SCHED_FIFO priority of the loop (0: normal scheduler).
    pub rt_priority: i32,
    /// PM QoS CPU-latency request held by the loop, µs (-1: none).
    pub cpu_latency_us: i64,
}

impl Counters {
    pub fn read(stats: &LoopStats) -> Self {
        Counters {
            ticks: stats.ticks.load(Relaxed),
            late_ticks: stats.late_ticks.load(Relaxed),
            missed_ticks: stats.missed_ticks.load(Relaxed),
            non_finite_outputs: stats.non_finite_outputs.load(Relaxed),
            commands: stats.commands.load(Relaxed),
            command_arrays: stats.command_arrays.load(Relaxed),
            rejected_arrays: stats.rejected_arrays.load(Relaxed),
            commands_refused: stats.commands_refused.load(Relaxed),
            pressure_setpoints: stats.pressure_setpoints.load(Relaxed),
            pressure_setpoints_refused: stats.pressure_setpoints_refused.load(Relaxed),
            rejected_pressure_arrays: stats.rejected_pressure_arrays.load(Relaxed),
            targets: stats.targets.load(Relaxed),
            targets_refused: stats.targets_refused.load(Relaxed),
            clamped: stats.clamped.load(Relaxed),
            rejected: stats.rejected.load(Relaxed),
            watchdog_trips: stats.watchdog_trips.load(Relaxed),
            rt_priority: stats.rt_priority.load(Relaxed),
            cpu_latency_us: stats.cpu_latency_us.load(Relaxed),
            ..Counters::default()
        }
    }
}

/// Everything one report is built from.
pub struct Inputs<'a> {
    pub counters: Counters,
    pub window: Window,
    pub watchdog_tripped: bool,
    /// Each valve's counters, in bank order.
    pub valves: Vec<ValveCounts>,
    pub config: &'a Config,
    /// `None` when no recorder is attached.
    pub recorder: Option<RecorderStatus>,
    pub stamp: Time,
}

/// Builds reports, remembering the previous totals to see what grew.
#[derive(Debug, Default)]
pub struct Reporter {
    prev: Counters,
    pub node_name: String,
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

impl Reporter {
    pub fn new(node_name: &str) -> Self {
        Reporter {
            prev: Counters::default(),
            node_name: node_name.to_string(),
        }
    }

    pub fn report(&mut self, i: &Inputs) -> DiagnosticArray {
        let (c, p) = (i.counters, self.prev);
        self.prev = c;
        let n = &self.node_name;
        let at = |what: &str, (level, message): (Level, String), values| DiagnosticStatus {
            level: level as u8,
            name: format!("{n}: {what}"),
            message,
            hardware_id: format!("valve_sim:{}", i.config.valves[0].settings.preset),
            values,
        };
        let mut commands = vec![
            kv("received", c.commands),
            kv("clamped", c.clamped),
            kv("rejected", c.rejected),
            kv("dropped", c.commands_dropped),
            kv("undecodable", c.undecodable_commands),
        ];
        if i.config.terminal() {
            commands.extend([
                kv("arrays", c.command_arrays),
                kv("rejected_arrays", c.rejected_arrays),
            ]);
        }
        let loops = i.config.has_loops();
        if loops {
            commands.push(kv("refused_loop_driven", c.commands_refused));
        }
        let mut array = DiagnosticArray {
            header: Header {
                stamp: i.stamp,
                frame_id: String::new(),
            },
            status: vec![
                at("real-time loop", loop_level(i, &p), loop_values(i, &p)),
                at("commands", commands_level(&c, &p), commands),
                at(
                    "watchdog",
                    watchdog_level(i),
                    vec![
                        kv(
                            "command_timeout_s",
                            i.config.valves[0].settings.command_timeout,
                        ),
                        kv(
                            "failsafe_voltage",
                            i.config.valves[0].settings.failsafe_voltage,
                        ),
                        kv("tripped", i.watchdog_tripped),
                        kv("trips", c.watchdog_trips),
                    ],
                ),
                at(
                    "recording",
                    recording_level(i, &p),
                    vec![
                        kv("record", i.config.node.record),
                        kv("record_dir", &i.config.node.record_dir),
                        kv("dropped", c.record_dropped),
                        kv("inputs_lost", c.record_inputs_lost),
                    ],
                ),
            ],
        };
        if loops {
            let mut values = vec![
                kv("pressure_accepted", c.pressure_setpoints),
                kv("pressure_refused", c.pressure_setpoints_refused),
                kv("targets_accepted", c.targets),
                kv("targets_refused", c.targets_refused),
            ];
            if i.config.terminal() {
                values.push(kv("rejected_pressure_arrays", c.rejected_pressure_arrays));
            }
            let at_setpoints = at("setpoints", setpoints_level(&c, &p), values);
            array.status.insert(2, at_setpoints);
        }
        array.status.extend(valve_statuses(i, n));
        array
    }
}

/// Refused setpoints, targets or voltage commands in the last second warn.
fn setpoints_level(c: &Counters, p: &Counters) -> (Level, String) {
    let new = |now: u64, before: u64| now - before.min(now);
    let (pressure, targets, commands, arrays) = (
        new(c.pressure_setpoints_refused, p.pressure_setpoints_refused),
        new(c.targets_refused, p.targets_refused),
        new(c.commands_refused, p.commands_refused),
        new(c.rejected_pressure_arrays, p.rejected_pressure_arrays),
    );
    if pressure + targets + commands + arrays == 0 {
        return (Level::Ok, "ok".to_string());
    }
    (
        Level::Warn,
        format!(
            "refused in the last second: {pressure} pressure setpoints, {arrays} \
             pressure_setpoints arrays of the wrong length, {targets} joint targets (unknown \
             joint, not finite, or not in position mode), {commands} voltage commands to \
             valves a loop drives"
        ),
    )
}

/// Terminal mode: one status per valve, `node: valve`, hardware_id the valve's name.
fn valve_statuses(i: &Inputs, node: &str) -> Vec<DiagnosticStatus> {
    if !i.config.terminal() {
        return Vec::new();
    }
    let counts = i
        .valves
        .iter()
        .copied()
        .chain(std::iter::repeat(ValveCounts::default()));
    i.config
        .valves
        .iter()
        .zip(counts)
        .map(|(v, c)| {
            let s = &v.settings;
            let (level, message) = match (c.tripped, s.command_timeout > 0.0) {
                (true, _) => (
                    Level::Warn,
                    format!(
                        "watchdog tripped: fail-safe {} V applied",
                        s.failsafe_voltage
                    ),
                ),
                (false, true) => (Level::Ok, format!("ok, watchdog {} s", s.command_timeout)),
                (false, false) => (Level::Ok, "ok, watchdog disabled".to_string()),
            };
            DiagnosticStatus {
                level: level as u8,
                name: format!("{node}: {}", v.name),
                message,
                hardware_id: v.name.clone(),
                values: vec![
                    kv("preset", &s.preset),
                    kv("commands", c.commands),
                    kv("command_timeout_s", s.command_timeout),
                    kv("failsafe_voltage", s.failsafe_voltage),
                    kv("tripped", c.tripped),
                    kv("trips", c.trips),
                ],
            }
        })
        .collect()
}

fn grew(now: u64, before: u64) -> bool {
    now > before
}

fn loop_level(i: &Inputs, p: &Counters) -> (Level, String) {
    let c = &i.counters;
    if grew(c.non_finite_outputs, p.non_finite_outputs) {
        (Level::Error, "model produced non-finite output".to_string())
    } else if grew(c.missed_ticks, p.missed_ticks) {
        (
            Level::Error,
            format!(
                "{} ticks missed (loop stalled)",
                c.missed_ticks - p.missed_ticks
            ),
        )
    } else if grew(c.late_ticks, p.late_ticks) {
        (
            Level::Warn,
            format!(
                "{} late ticks in the last second",
                c.late_ticks - p.late_ticks
            ),
        )
    } else if grew(
        c.publish_dropped + c.publish_failed,
        p.publish_dropped + p.publish_failed,
    ) {
        (
            Level::Warn,
            "publishing fell behind; messages dropped".to_string(),
        )
    } else {
        (
            Level::Ok,
            format!("running, {} mode", i.config.node.clock_mode),
        )
    }
}

fn loop_values(i: &Inputs, p: &Counters) -> Vec<KeyValue> {
    let (c, w) = (&i.counters, &i.window);
    let mut values = vec![
        kv("clock_mode", i.config.node.clock_mode),
        kv("rate_hz", i.config.rate_hz()),
        kv("ticks", c.ticks),
        kv("ticks_last_second", c.ticks - p.ticks),
        kv("late_ticks", c.late_ticks),
        kv("missed_ticks", c.missed_ticks),
    ];
    if i.config.node.clock_mode != ClockMode::Lockstep {
        let latency = c.cpu_latency_us;
        values.extend([
            kv("sched_fifo_priority", c.rt_priority),
            kv(
                "cpu_dma_latency_us",
                if latency < 0 {
                    "not held".to_string()
                } else {
                    latency.to_string()
                },
            ),
            kv("jitter_p50_us", w.p50_us),
            kv("jitter_p99_us", w.p99_us),
            kv("jitter_max_us", w.max_us),
        ]);
    }
    values.extend([
        kv("max_step_us", w.max_step_us),
        kv("non_finite_outputs", c.non_finite_outputs),
        kv("publish_dropped", c.publish_dropped),
        kv("publish_failed", c.publish_failed),
    ]);
    values
}

fn commands_level(c: &Counters, p: &Counters) -> (Level, String) {
    if grew(c.rejected_arrays, p.rejected_arrays) {
        (
            Level::Warn,
            format!(
                "{} command_voltages arrays of the wrong length rejected in the last second",
                c.rejected_arrays - p.rejected_arrays
            ),
        )
    } else if grew(c.rejected, p.rejected) || grew(c.clamped, p.clamped) {
        (
            Level::Warn,
            format!(
                "{} rejected (non-finite) and {} clamped (outside 0-10 V) commands in the last second",
                c.rejected - p.rejected.min(c.rejected),
                c.clamped - p.clamped.min(c.clamped)
            ),
        )
    } else if grew(c.commands_dropped, p.commands_dropped) {
        (
            Level::Warn,
            "commands arrive faster than the loop takes them; some dropped".to_string(),
        )
    } else if grew(c.undecodable_commands, p.undecodable_commands) {
        (
            Level::Warn,
            "undecodable samples on command_voltage ignored".to_string(),
        )
    } else {
        (Level::Ok, "ok".to_string())
    }
}

fn watchdog_level(i: &Inputs) -> (Level, String) {
    let settings = &i.config.valves[0].settings;
    let timeout = settings.command_timeout;
    if i.config.terminal() {
        let tripped = i.valves.iter().filter(|v| v.tripped).count();
        let level = if tripped > 0 { Level::Warn } else { Level::Ok };
        return (
            level,
            format!("{tripped} of {} valves tripped", i.valves.len()),
        );
    }
    if timeout <= 0.0 {
        (Level::Ok, "disabled (command_timeout = 0)".to_string())
    } else if i.watchdog_tripped {
        (
            Level::Warn,
            format!(
                "tripped: no command for {timeout} s, fail-safe {} V applied",
                settings.failsafe_voltage
            ),
        )
    } else {
        (Level::Ok, format!("armed, timeout {timeout} s"))
    }
}

fn recording_level(i: &Inputs, p: &Counters) -> (Level, String) {
    let c = &i.counters;
    match (&i.recorder, i.config.node.record) {
        (_, false) => (Level::Ok, "off (record = false)".to_string()),
        (None, true) => (
            Level::Warn,
            "record = true but no recorder is attached".to_string(),
        ),
        (Some(r), true) if r.level == Level::Ok && grew(c.record_dropped, p.record_dropped) => (
            Level::Warn,
            format!(
                "{}; {} events not recorded in the last second (replay re-simulates through \
                 them)",
                r.message,
                c.record_dropped - p.record_dropped
            ),
        ),
        (Some(r), true) => (r.level, r.message.clone()),
    }
}

/// Counters kept by the shell (the loop keeps [`LoopStats`]).
#[derive(Debug, Clone, Default)]
pub struct ShellCounters {
    /// Samples the publishing thread could not send (reliable window full).
    pub publish_failed: Arc<AtomicU64>,
    /// Samples on `command_voltage` that did not decode as std_msgs/Float64.
    pub undecodable: Arc<AtomicU64>,
    /// Commands lost because the loop's control queue was full.
    pub commands_dropped: Arc<AtomicU64>,
}

/// The `/diagnostics` task: a report a second from the loop's and the node's counters.
pub struct DiagTask {
    pub publisher: Publisher<DiagnosticArray>,
    pub reporter: Reporter,
    pub stats: Arc<LoopStats>,
    pub params: Arc<ParamState>,
    pub publish_sink: Sink<Routed>,
    pub record_sink: Option<RecordSinks>,
    pub recorder_status: Option<SharedRecorderStatus>,
    pub counters: ShellCounters,
}

impl DiagTask {
    pub async fn run(mut self) {
        let mut interval = tokio::time::interval(Duration::from_secs(1));
        interval.tick().await;
        loop {
            interval.tick().await;
            let config = self
                .params
                .config
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .clone();
            let mut counters = Counters::read(&self.stats);
            counters.publish_dropped = self.publish_sink.dropped();
            counters.publish_failed = self.counters.publish_failed.load(Relaxed);
            if let Some(r) = &self.record_sink {
                counters.record_dropped = r.dropped();
                counters.record_inputs_lost = r.inputs.dropped();
            }
            counters.undecodable_commands = self.counters.undecodable.load(Relaxed);
            counters.commands_dropped = self.counters.commands_dropped.load(Relaxed);
            let stamp = match config.node.clock_mode {
                ClockMode::Wall => rt::now_stamp(),
                _ => Time::from_nanos(self.stats.last_stamp_ns.load(Relaxed)),
            };
            let inputs = Inputs {
                counters,
                window: self.stats.take_window(),
                watchdog_tripped: self.stats.watchdog_tripped.load(Relaxed),
                valves: self.stats.valves.iter().map(|v| v.load()).collect(),
                config: &config,
                recorder: self
                    .recorder_status
                    .as_ref()
                    .map(|s| s.lock().unwrap_or_else(|e| e.into_inner()).clone()),
                stamp,
            };
            let report = self.reporter.report(&inputs);
            let _ = self.publisher.publish(report);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(config: &Config, c: Counters, tripped: bool) -> Inputs<'_> {
        Inputs {
            counters: c,
            window: Window::default(),
            watchdog_tripped: tripped,
            valves: vec![ValveCounts::default()],
            config,
            recorder: None,
            stamp: Time::default(),
        }
    }

    #[test]
    fn levels_follow_what_grew() {
        let (mut config, _) = Config::from_assignments(&[]).unwrap();
        config.node.record = false;
        let mut r = Reporter::new("/valve_sim");
        let a = r.report(&inputs(&config, Counters::default(), false));
        assert!(
            a.status.iter().all(|s| s.level == DiagnosticStatus::OK),
            "{a:?}"
        );
        let bad = Counters {
            rejected: 2,
            late_ticks: 1,
            ..Counters::default()
        };
        let b = r.report(&inputs(&config, bad, false));
        assert_eq!(b.status[0].level, DiagnosticStatus::WARN);
        assert_eq!(b.status[1].level, DiagnosticStatus::WARN);
        assert!(b.status[1].values.contains(&kv("rejected", 2)));
        // Nothing new in the next second: back to OK, totals kept.
        let c = r.report(&inputs(&config, bad, false));
        assert_eq!(c.status[1].level, DiagnosticStatus::OK);
        assert!(c.status[1].values.contains(&kv("rejected", 2)));
        let missed = Counters {
            missed_ticks: 5,
            ..bad
        };
        assert_eq!(
            r.report(&inputs(&config, missed, false)).status[0].level,
            DiagnosticStatus::ERROR
        );
        config.valves[0].settings.command_timeout = 0.5;
        assert_eq!(
            r.report(&inputs(&config, missed, true)).status[2].level,
            DiagnosticStatus::WARN
        );
        config.node.record = true;
        let mut i = inputs(&config, missed, false);
        assert_eq!(r.report(&i).status[3].level, DiagnosticStatus::WARN);
        i.recorder = Some(RecorderStatus {
            level: Level::Error,
            message: "disk full".into(),
        });
        let d = r.report(&i);
        assert_eq!(
            (d.status[3].level, d.status[3].message.as_str()),
            (DiagnosticStatus::ERROR, "disk full")
        );
    }

    #[test]
    fn a_node_with_loops_counts_its_setpoints_and_warns_of_refused_ones() {
        let (mut config, _) = Config::from_assignments(&[]).unwrap();
        let mut r = Reporter::new("/valve_sim");
        let plain = r.report(&inputs(&config, Counters::default(), false));
        assert!(!plain.status.iter().any(|s| s.name.ends_with("setpoints")));
        config.valves[0].params.control = crate::model::ControlMode::Pressure;
        let c = Counters {
            pressure_setpoints: 5,
            pressure_setpoints_refused: 1,
            commands_refused: 2,
            ..Counters::default()
        };
        let a = r.report(&inputs(&config, c, false));
        let s = &a.status[2];
        assert_eq!(s.name, "/valve_sim: setpoints");
        assert_eq!(s.level, DiagnosticStatus::WARN, "{s:?}");
        assert!(s.values.contains(&kv("pressure_accepted", 5)), "{s:?}");
        assert!(s.values.contains(&kv("pressure_refused", 1)), "{s:?}");
        assert!(s.values.contains(&kv("targets_refused", 0)), "{s:?}");
        assert!(a.status[1].values.contains(&kv("refused_loop_driven", 2)));
        let again = r.report(&inputs(&config, c, false));
        assert_eq!(again.status[2].level, DiagnosticStatus::OK);
    }

    /// The bug: a starved recording thread lost events and `/diagnostics` gave no counts of
    /// what replay can and cannot re-simulate through.
    #[test]
    fn thinned_ticks_warn_for_the_second_they_happen_and_lost_inputs_are_counted() {
        let (config, _) = Config::from_assignments(&[]).unwrap();
        let mut r = Reporter::new("/valve_sim");
        let mut i = inputs(&config, Counters::default(), false);
        i.recorder = Some(RecorderStatus {
            level: Level::Ok,
            message: "recording to x.mcap".into(),
        });
        assert_eq!(r.report(&i).status[3].level, DiagnosticStatus::OK);
        i.counters.record_dropped = 1200;
        let thinned = r.report(&i);
        let rec = &thinned.status[3];
        assert_eq!(rec.level, DiagnosticStatus::WARN);
        assert!(
            rec.message
                .contains("1200 events not recorded in the last second"),
            "{rec:?}"
        );
        assert!(rec.values.contains(&kv("dropped", 1200)));
        assert_eq!(r.report(&i).status[3].level, DiagnosticStatus::OK);
        i.counters.record_inputs_lost = 3;
        let lost = r.report(&i);
        assert!(lost.status[3].values.contains(&kv("inputs_lost", 3)));
    }
}
