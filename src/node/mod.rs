//! The ROS 2 node shell (`valve_sim run`, the default subcommand).
//!
//! Threads and tasks:
//! - the real-time loop ([`rt`]) on its own thread owns the model;
//! - the publishing thread ([`publish`]) turns ticks into messages;
//! - tokio tasks: the ros2-client spinner (discovery, graph), the `command_voltage` reader, the
//!   services ([`services`]), `/diagnostics` ([`diagnostics`]) and rosout notices.
//!
//! Start-up validates everything ([`ros_args`], [`params`]) before anything joins the network;
//! a bad argument, value or params file is one line on stderr and exit code 2.
//!
//! The loop hands its results to optional sinks ([`sink`]): publishing and recording. The
//! recording ([`record`], on its own thread) attaches through [`attach_recorder`].

pub mod diagnostics;
pub mod log;
pub mod params;
pub mod publish;
pub mod record;
pub mod ros_args;
pub mod rt;
pub mod services;
pub mod sink;

use std::process::ExitCode;
use std::sync::{
    atomic::{AtomicBool, AtomicU64, Ordering::Relaxed},
    mpsc::{Receiver, SyncSender},
    Arc, Mutex,
};
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{
    qos::{History, Reliability, WhenFull},
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use serde::Serialize;

use crate::msgs::{DiagnosticArray, Float64, Time};
use crate::record::TopicNames;
use log::{Logger, Severity};
use params::{ClockMode, Config};
use ros_args::{RosArgs, RosArgsError};
use rt::{Control, LoopStats, Notice};
use sink::{SharedRecorderStatus, Sink, Sinks};

/// Arguments of `valve_sim run`: everything after it, `--ros-args ...` included, is parsed by
/// the node itself (ros2-client does not parse ROS arguments).
#[derive(Debug, clap::Args)]
#[command(after_help = ros_args::USAGE)]
pub struct RunArgs {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<String>,
}

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Args(#[from] RosArgsError),
    #[error("{0}")]
    Config(String),
    #[error("ROS middleware: {0}")]
    Ros(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl crate::ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Args(_) | Error::Config(_) => 2,
            Error::Ros(_) | Error::Io(_) => 1,
        }
    }
}

fn ros_err(what: &str) -> impl Fn(ros2_client::ros2::CreateError) -> Error + '_ {
    move |e| Error::Ros(format!("{what}: {e:?}"))
}

/// Queue sizes: the publish sink holds ~0.25 s at 1 kHz, the control queue a burst of commands.
const PUBLISH_QUEUE: usize = 256;
const CONTROL_QUEUE: usize = 4096;

/// The fully resolved (namespaced, remapped) names of everything the node offers.
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    /// The topics a recording holds (the command, the outputs and the replay schedule, which
    /// is recorded but never published).
    pub recorded: TopicNames,
    pub diagnostics: String,
    pub clock: String,
}

impl Topics {
    fn resolve(ros: &RosArgs) -> Self {
        let fqn = ros.fully_qualified_name();
        Topics {
            recorded: TopicNames {
                command: ros.resolve("command_voltage"),
                spool_position: ros.resolve("spool_position"),
                mass_flow: ros.resolve("mass_flow"),
                chamber_pressure: ros.resolve("chamber_pressure"),
                state: ros.resolve("state"),
                schedule: format!("{}/replay_schedule", fqn.trim_end_matches('/')),
            },
            diagnostics: ros.resolve("/diagnostics"),
            clock: ros.resolve("/clock"),
        }
    }
}

/// The recording of this run (`record:=true`): its file is created here, before the node joins
/// the network; [`record::Recording::start`] starts its thread.
pub fn attach_recorder(
    fqn: &str,
    topics: &Topics,
    config: &Config,
) -> Result<record::Recording, Error> {
    record::Recording::open(fqn, &topics.recorded, config).map_err(|e| Error::Config(e.to_string()))
}

/// Entry point of `valve_sim run`.
pub fn run(args: RunArgs) -> Result<ExitCode, Error> {
    let domain = std::env::var("ROS_DOMAIN_ID").ok();
    let ros = RosArgs::parse(&args.args, domain.as_deref())?;
    let assignments = ros.parameter_assignments()?;
    let (config, skipped) = Config::from_assignments(&assignments).map_err(Error::Config)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    // Handlers first, so that a signal during start-up also shuts down cleanly.
    let signals = {
        let _guard = runtime.enter();
        use tokio::signal::unix::{signal, SignalKind};
        (
            signal(SignalKind::terminate())?,
            signal(SignalKind::interrupt())?,
        )
    };
    Running::start(runtime, ros, config, skipped)?.wait_for_signal(signals)
}

/// Reliable, volatile, keep-last `depth`. rustdds bounds a reliable writer's unacknowledged
/// samples by `depth`; when that window is full, `publish` fails at once (counted in
/// `/diagnostics`) instead of stalling the publishing thread, except in lock-step, which has no
/// deadline and waits up to 100 ms for acknowledgements so that bursts of ticks arrive whole.
fn reliable_qos(depth: usize, mode: ClockMode) -> QosProfile {
    let when_full = match mode {
        ClockMode::Lockstep => WhenFull::Wait(Duration::from_millis(100)),
        ClockMode::Wall | ClockMode::Sim => WhenFull::Fail,
    };
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full })
        .history(History::KeepLast { depth })
}

fn publisher<M: Serialize>(
    node: &mut Node,
    name: &str,
    pkg: &str,
    ty: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, Error> {
    let n = Name::parse(name).map_err(|e| Error::Config(format!("topic name `{name}`: {e:?}")))?;
    let topic = node
        .create_topic(&n, MessageTypeName::new(pkg, ty), &qos)
        .map_err(ros_err(name))?;
    node.create_publisher(&topic, Some(qos))
        .map_err(ros_err(name))
}

/// The node's output publishers (type names and QoS in one place): also used by
/// `valve_sim replay --publish`. `/clock` is published in `sim` and `lockstep` modes.
pub(crate) fn topic_publishers(
    node: &mut Node,
    topics: &Topics,
    mode: ClockMode,
) -> Result<publish::TopicPublishers, Error> {
    // A window of 1000 samples: a subscriber may lag a second (at 1 kHz) in acknowledging.
    let data_qos = reliable_qos(DATA_DEPTH, mode);
    let t = &topics.recorded;
    Ok(publish::TopicPublishers {
        spool_position: publisher(
            node,
            &t.spool_position,
            "std_msgs",
            "Float64",
            data_qos.clone(),
        )?,
        mass_flow: publisher(node, &t.mass_flow, "std_msgs", "Float64", data_qos.clone())?,
        chamber_pressure: publisher(
            node,
            &t.chamber_pressure,
            "sensor_msgs",
            "FluidPressure",
            data_qos.clone(),
        )?,
        state: publisher(
            node,
            &t.state,
            "valve_sim_msgs",
            "ValveState",
            data_qos.clone(),
        )?,
        clock: match mode {
            ClockMode::Wall => None,
            ClockMode::Sim | ClockMode::Lockstep => Some(publisher(
                node,
                &topics.clock,
                "rosgraph_msgs",
                "Clock",
                reliable_qos(DATA_DEPTH, mode),
            )?),
        },
    })
}

/// Keep-last depth of the output topics (also recorded as their offered QoS).
pub const DATA_DEPTH: usize = 1000;

/// Everything that runs, until a signal stops it.
struct Running {
    // Declared (and so dropped) in this order: tasks, then the node, then the context.
    runtime: tokio::runtime::Runtime,
    stop: Arc<AtomicBool>,
    loop_thread: std::thread::JoinHandle<()>,
    publish_thread: std::thread::JoinHandle<()>,
    notice_thread: std::thread::JoinHandle<()>,
    recorder: Option<record::RecordingThread>,
    log: Arc<Logger>,
    node: Node,
    _context: Context,
}

impl Running {
    fn start(
        runtime: tokio::runtime::Runtime,
        ros: RosArgs,
        config: Config,
        skipped: Vec<ros_args::ParamAssignment>,
    ) -> Result<Self, Error> {
        let topics = Topics::resolve(&ros);
        let fqn = ros.fully_qualified_name();
        let recording = if config.node.record {
            Some(attach_recorder(&fqn, &topics, &config)?)
        } else {
            None
        };

        let context = Context::with_options(ContextOptions::new().domain_id(ros.domain_id))
            .map_err(ros_err("DDS participant"))?;
        let node_name = NodeName::new(&ros.namespace, &ros.node_name)
            .map_err(|e| Error::Config(format!("node name `{fqn}`: {e:?}")))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(ros.rosout_logs)
                    .start_parameter_services(false),
            )
            .map_err(|e| Error::Ros(format!("node {fqn}: {e:?}")))?;
        let log = Arc::new(Logger::new(
            ros.rosout_logs.then(|| node.logging_handle()),
            ros.stdout_logs,
            ros.log_level,
            &fqn,
        ));
        for s in &skipped {
            log.log(
                Severity::Debug,
                &format!(
                    "{}: `{}` is not a parameter of this node; ignored",
                    s.origin, s.name
                ),
            );
        }

        let pubs = topic_publishers(&mut node, &topics, config.node.clock_mode)?;
        let diagnostics_pub: Publisher<DiagnosticArray> = publisher(
            &mut node,
            &topics.diagnostics,
            "diagnostic_msgs",
            "DiagnosticArray",
            reliable_qos(10, ClockMode::Wall),
        )?;
        let param_events = publisher(
            &mut node,
            "/parameter_events",
            "rcl_interfaces",
            "ParameterEvent",
            reliable_qos(1000, ClockMode::Wall),
        )?;
        // Best effort matches both reliable and best-effort publishers.
        let command_qos =
            QosProfile::subscription_default().history(History::KeepLast { depth: 10 });
        let cmd_name = Name::parse(&topics.recorded.command)
            .map_err(|e| Error::Config(format!("topic `{}`: {e:?}", topics.recorded.command)))?;
        let cmd_topic = node
            .create_topic(
                &cmd_name,
                MessageTypeName::new("std_msgs", "Float64"),
                &command_qos,
            )
            .map_err(ros_err("command_voltage"))?;
        let command_sub: Subscription<Float64> = node
            .create_subscription(&cmd_topic, Some(command_qos))
            .map_err(ros_err("command_voltage"))?;

        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(LoopStats::default());
        let (control_tx, control_rx) = std::sync::mpsc::sync_channel::<Control>(CONTROL_QUEUE);
        let (notice_tx, notice_rx) = std::sync::mpsc::sync_channel::<Notice>(64);
        let (publish_sink, publish_rx) = Sink::bounded(PUBLISH_QUEUE);
        let record_sink = recording.as_ref().map(|r| r.sink.clone());
        let recorder_status = recording.as_ref().map(|r| r.status.clone());
        let recorder = recording.map(|r| r.start(log.clone())).transpose()?;
        let sinks = Sinks {
            publish: Some(publish_sink.clone()),
            record: record_sink.clone(),
        };

        let rt_loop = rt::Loop::new(
            config.clone(),
            sinks,
            stats.clone(),
            control_rx,
            notice_tx,
            stop.clone(),
        )
        .map_err(Error::Config)?;
        let publish_failed = Arc::new(AtomicU64::new(0));
        let publish_thread = {
            let (failed, stop, frame) =
                (publish_failed.clone(), stop.clone(), ros.node_name.clone());
            std::thread::Builder::new()
                .name("valve_sim publish".into())
                .spawn(move || publish::run(publish_rx, pubs, frame, failed, stop))?
        };
        let notice_thread = {
            let log = log.clone();
            std::thread::Builder::new()
                .name("valve_sim notices".into())
                .spawn(move || notices(notice_rx, &log))?
        };

        let spinner = node.spinner().map_err(ros_err("spinner"))?;
        runtime.spawn(spinner.spin());

        let undecodable = Arc::new(AtomicU64::new(0));
        let commands_dropped = Arc::new(AtomicU64::new(0));
        runtime.spawn(receive_commands(
            command_sub,
            control_tx.clone(),
            undecodable.clone(),
            commands_dropped.clone(),
        ));

        let param_state = Arc::new(services::ParamState {
            config: Mutex::new(config.clone()),
            control: control_tx.clone(),
            events: param_events,
            node_fqn: fqn.clone(),
            log: log.clone(),
        });
        let tasks = services::create(
            &mut node,
            &|n| ros.resolve(n),
            param_state.clone(),
            control_tx,
            log.clone(),
            ros.node_name.clone(),
        )
        .map_err(Error::Ros)?;
        for t in tasks {
            runtime.spawn(t);
        }

        let diag = DiagTask {
            publisher: diagnostics_pub,
            reporter: diagnostics::Reporter::new(&fqn),
            stats: stats.clone(),
            params: param_state,
            publish_sink,
            record_sink,
            recorder_status,
            publish_failed,
            undecodable,
            commands_dropped,
        };
        runtime.spawn(diag.run());

        let loop_thread = std::thread::Builder::new()
            .name("valve_sim rt".into())
            .spawn(move || rt_loop.run())?;

        log.log(
            Severity::Info,
            &format!(
                "valve_sim started: preset {}, flow model {}, {} Hz, {} substeps, clock {}{}; \
                 subscribes {} (std_msgs/Float64, V); publishes {}, {}, {}, {}, {}; services {}, {}",
                config.node.preset,
                config.valve.flow_model,
                config.valve.rate_hz,
                config.valve.substeps,
                config.node.clock_mode,
                match config.node.clock_mode {
                    ClockMode::Sim => format!(" (real_time_factor {}, publishes {})", config.node.real_time_factor, topics.clock),
                    ClockMode::Lockstep => format!(" (advance with {}, publishes {})", ros.resolve("~/step"), topics.clock),
                    ClockMode::Wall => String::new(),
                },
                topics.recorded.command,
                topics.recorded.spool_position,
                topics.recorded.mass_flow,
                topics.recorded.chamber_pressure,
                topics.recorded.state,
                topics.diagnostics,
                ros.resolve("~/reset"),
                ros.resolve("~/step"),
            ),
        );

        Ok(Running {
            runtime,
            stop,
            loop_thread,
            publish_thread,
            notice_thread,
            recorder,
            log,
            node,
            _context: context,
        })
    }

    /// Runs until SIGINT or SIGTERM, then shuts down in order and exits 0.
    fn wait_for_signal(
        self,
        (mut term, mut int): (tokio::signal::unix::Signal, tokio::signal::unix::Signal),
    ) -> Result<ExitCode, Error> {
        let signal = self.runtime.block_on(async {
            tokio::select! {
                _ = term.recv() => "SIGTERM",
                _ = int.recv() => "SIGINT",
            }
        });
        self.log
            .log(Severity::Info, &format!("{signal}: shutting down"));
        self.stop.store(true, Relaxed);
        let _ = self.loop_thread.join();
        let _ = self.publish_thread.join();
        if let Some(recorder) = self.recorder {
            let _ = recorder.finish();
        }
        self.runtime.shutdown_timeout(Duration::from_millis(200));
        self.node.stop_spinner();
        drop(self.node);
        let _ = self.notice_thread.join();
        Ok(ExitCode::SUCCESS)
    }
}

fn notices(rx: Receiver<Notice>, log: &Logger) {
    for n in rx {
        let (severity, msg) = match n {
            Notice::WatchdogTripped {
                timeout_s,
                failsafe_voltage,
            } => (
                Severity::Warn,
                format!("watchdog: no command for {timeout_s} s, fail-safe setpoint {failsafe_voltage} V applied"),
            ),
            Notice::WatchdogRecovered { voltage } => (
                Severity::Info,
                format!("watchdog: command {voltage} V received, fail-safe released"),
            ),
            Notice::Resynchronised { skipped_ticks } => (
                Severity::Error,
                format!("real-time loop stalled: skipped {skipped_ticks} ticks to catch up with the clock"),
            ),
            Notice::ParamsRejectedByModel(e) => (Severity::Error, format!("model rejected new parameters: {e}")),
            Notice::Priority(Ok(p)) => (Severity::Info, format!("real-time loop thread: SCHED_FIFO priority {p}")),
            Notice::CpuLatency(Ok(us)) => (Severity::Info, format!("real-time loop: PM QoS CPU wake-up latency held at {us} us (cpu_dma_latency_us)")),
            Notice::CpuLatency(Err(e)) => (
                Severity::Warn,
                format!("real-time loop: no PM QoS CPU-latency request ({e}); the loop spins before each deadline instead (-p cpu_dma_latency_us:=-1 silences this)"),
            ),
            Notice::Priority(Err(e)) => (
                Severity::Warn,
                format!("real-time loop thread keeps the normal scheduler (SCHED_FIFO refused: {e}); expect more jitter"),
            ),
        };
        log.log(severity, &msg);
    }
}

async fn receive_commands(
    sub: Subscription<Float64>,
    control: SyncSender<Control>,
    undecodable: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
) {
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    while let Some(r) = stream.next().await {
        match r {
            Ok((msg, info)) => {
                let c = Control::Command {
                    value: msg.data,
                    receive_time: rt::now_stamp(),
                    source_time: info
                        .source_timestamp()
                        .map(|t| Time::from_nanos(t.to_nanos())),
                };
                if control.try_send(c).is_err() {
                    dropped.fetch_add(1, Relaxed);
                }
            }
            Err(_) => {
                undecodable.fetch_add(1, Relaxed);
            }
        }
    }
}

struct DiagTask {
    publisher: Publisher<DiagnosticArray>,
    reporter: diagnostics::Reporter,
    stats: Arc<LoopStats>,
    params: Arc<services::ParamState>,
    publish_sink: Sink,
    record_sink: Option<Sink>,
    recorder_status: Option<SharedRecorderStatus>,
    publish_failed: Arc<AtomicU64>,
    undecodable: Arc<AtomicU64>,
    commands_dropped: Arc<AtomicU64>,
}

impl DiagTask {
    async fn run(mut self) {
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
            let mut counters = diagnostics::Counters::read(&self.stats);
            counters.publish_dropped = self.publish_sink.dropped();
            counters.publish_failed = self.publish_failed.load(Relaxed);
            counters.record_dropped = self.record_sink.as_ref().map_or(0, Sink::dropped);
            counters.undecodable_commands = self.undecodable.load(Relaxed);
            counters.commands_dropped = self.commands_dropped.load(Relaxed);
            let stamp = match config.node.clock_mode {
                ClockMode::Wall => rt::now_stamp(),
                _ => Time::from_nanos(self.stats.last_stamp_ns.load(Relaxed)),
            };
            let inputs = diagnostics::Inputs {
                counters,
                window: self.stats.take_window(),
                watchdog_tripped: self.stats.watchdog_tripped.load(Relaxed),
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
