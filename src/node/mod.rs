//! The ROS 2 node shell (`valve_sim run`, the default subcommand).
//!
//! Threads and tasks:
//! - the real-time loop ([`rt`]) on its own thread owns the model;
//! - the publishing thread ([`publish`]) turns ticks into messages;
//! - tokio tasks: the `command_voltage` reader, the setpoint readers (`setpoints`), the services ([`services`], the parameter
//!   services included) and `/diagnostics` ([`diagnostics`]).
//!
//! No ros2-client `Spinner` runs: it would only subscribe `/clock` as `builtin_interfaces/msg/Time`
//! (a second type on a topic that carries `rosgraph_msgs/msg/Clock`) and track the graph
//! (`ros_discovery_info` of other nodes, DDS match events), which this node never asks about;
//! the node announces itself in `ros_discovery_info` as it creates its endpoints.
//!
//! Start-up validates everything ([`ros_args`], [`params`]) before anything joins the network;
//! a bad argument, value or params file is one line on stderr and exit code 2. A thread that
//! panics (the real-time loop, publishing) stops the node with an error and exit code 1.
//!
//! The loop hands its results to optional sinks ([`sink`]): publishing and recording. The
//! recording ([`recording`], on its own thread) attaches through [`attach_recorder`].

pub mod diagnostics;
pub mod dispose;
pub mod follow;
pub mod log;
pub mod params;
pub mod publish;
mod publishers;
pub mod recording;
pub mod ros_args;
pub mod rt;
pub mod seam;
pub mod services;
mod setpoints;
pub mod sink;
mod topics;

use std::process::ExitCode;
use std::sync::{
    atomic::{AtomicBool, Ordering::Relaxed},
    mpsc::SyncSender,
    Arc,
};
use std::thread::JoinHandle;
use std::time::Duration;

use ros2_client::{
    names::NameError,
    parameters::raw::ParameterEvent,
    qos::History,
    ros2::{CreateError, LogLevel},
    Context, ContextOptions, MessageTypeName, Name, Node, NodeCreateError, NodeName, NodeOptions,
    Publisher, QosProfile, Subscription,
};

use crate::msgs::{DiagnosticArray, Float64, Float64MultiArray};
use log::Logger;
use params::{ClockMode, Config, ParamError};
use ros_args::{RosArgs, RosArgsError};
use rt::{Control, LoopNotice, LoopStats};
use sink::{Sink, SinkReceiver, Sinks};

pub(crate) use publishers::topic_publishers;
pub use publishers::{data_depth, DATA_DEPTH, TERMINAL_DATA_DEPTH};
use publishers::{publisher, reliable_qos, terminal_publishers};
pub use topics::{TerminalTopics, Topics};

/// Arguments of `valve_sim run`: everything after it, `--ros-args ...` included, is parsed by
/// the node itself (ros2-client does not parse ROS arguments).
#[derive(Debug, clap::Args)]
#[command(after_help = ros_args::USAGE)]
pub struct RunArgs {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<String>,
}

/// Errors of the node. Bad input or configuration exits with 2, failures while running with 1.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Args(#[from] RosArgsError),
    #[error(transparent)]
    Params(#[from] ParamError),
    /// The recording could not start (unwritable directory, full disk).
    #[error(transparent)]
    Record(#[from] crate::record::Error),
    /// The real-time loop's model refused the configuration.
    #[error(transparent)]
    Loop(ParamError),
    #[error("{what} name `{name}`: {source}")]
    Name {
        what: &'static str,
        name: String,
        #[source]
        source: NameError,
    },
    #[error("ROS middleware: {what}: {source}")]
    Ros {
        what: String,
        #[source]
        source: CreateError,
    },
    #[error("ROS middleware: node {fqn}: {source}")]
    Node {
        fqn: String,
        #[source]
        source: NodeCreateError,
    },
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the {thread} thread panicked: {message}")]
    Panicked {
        thread: &'static str,
        message: String,
    },
    #[error("the {0} thread stopped unexpectedly")]
    Stopped(&'static str),
    /// The participant's dispose after shutdown ([`dispose`]) did not go out to `to`.
    #[error("sending the participant's dispose to {to}: {source}")]
    Dispose {
        to: String,
        #[source]
        source: std::io::Error,
    },
}

impl crate::ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Args(_)
            | Error::Params(_)
            | Error::Record(_)
            | Error::Loop(_)
            | Error::Name { .. } => 2,
            Error::Ros { .. }
            | Error::Node { .. }
            | Error::Io { .. }
            | Error::Panicked { .. }
            | Error::Stopped(_)
            | Error::Dispose { .. } => 1,
        }
    }
}

fn ros_err(what: &str) -> impl Fn(CreateError) -> Error + '_ {
    move |source| Error::Ros {
        what: what.to_string(),
        source,
    }
}

fn io_err(what: &str) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        what: what.to_string(),
        source,
    }
}

fn parse_name(what: &'static str, name: &str) -> Result<Name, Error> {
    Name::parse(name).map_err(|source| Error::Name {
        what,
        name: name.to_string(),
        source,
    })
}

/// Queue sizes: the publish sink holds ~0.25 s at 1 kHz, the control queue a burst of commands.
const PUBLISH_QUEUE: usize = 256;
const CONTROL_QUEUE: usize = 4096;

/// How often the main thread checks that the loop and publishing threads still run.
const THREAD_CHECK: Duration = Duration::from_millis(200);

const LOOP_THREAD: &str = "real-time loop";
const PUBLISH_THREAD: &str = "publish";
const NOTICE_THREAD: &str = "notices";
/// Notices the loop may have queued before the notice thread logs them (more are dropped).
const NOTICE_QUEUE: usize = 64;

/// The recording of this run (`record:=true`): its file is created here, before the node joins
/// the network; [`recording::Recording::start`] starts its thread.
pub fn attach_recorder(
    fqn: &str,
    topics: &Topics,
    terminal: Option<&TerminalTopics>,
    config: &Config,
) -> Result<recording::Recording, Error> {
    let layout = terminal.map(|t| recording::Layout {
        names: config.valve_names(),
        valves: t.valves.clone(),
        states: t.states.clone(),
        command_voltages: t.command_voltages.clone(),
        every: per_valve_every(config),
    });
    Ok(recording::Recording::open(
        fqn,
        &topics.recorded,
        &topics.joint_states,
        layout,
        config,
    )?)
}

/// Terminal mode: each valve's own topics go out every this many ticks (0: never), from
/// `per_valve_rate_hz`.
fn per_valve_every(config: &Config) -> u64 {
    let rate = config.node.per_valve_rate_hz;
    match rate > 0.0 {
        true => (config.rate_hz() / rate).round().max(1.0) as u64,
        false => 0,
    }
}

/// Entry point of `valve_sim run`.
pub fn run(args: RunArgs) -> Result<ExitCode, Error> {
    let domain = std::env::var("ROS_DOMAIN_ID").ok();
    let ros = RosArgs::parse(&args.args, domain.as_deref())?;
    let assignments = ros.parameter_assignments()?;
    let (config, skipped) = Config::from_assignments(&assignments)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(io_err("tokio runtime"))?;
    // Handlers first, so that a signal during start-up also shuts down cleanly.
    let signals = {
        let _guard = runtime.enter();
        use tokio::signal::unix::{signal, SignalKind};
        (
            signal(SignalKind::terminate()).map_err(io_err("SIGTERM handler"))?,
            signal(SignalKind::interrupt()).map_err(io_err("SIGINT handler"))?,
        )
    };
    Running::start(runtime, ros, config, skipped)?.wait_for_signal(signals)
}

/// Everything that runs, until a signal stops it.
struct Running {
    // Shut down in this order: tasks, then the node, then the context ([`Running::wait_for_signal`]).
    runtime: tokio::runtime::Runtime,
    stop: Arc<AtomicBool>,
    loop_thread: JoinHandle<()>,
    publish_thread: JoinHandle<()>,
    notice_thread: JoinHandle<()>,
    recorder: Option<recording::RecordingThread>,
    log: Arc<Logger>,
    node: Node,
    context: Context,
    /// Read at start: the participant's dispose goes out after `context` is gone.
    participant: dispose::Participant,
}

/// What the node publishes on: one valve's topics, or a terminal's.
enum Outputs {
    Valve(Box<publish::TopicPublishers>),
    Terminal(Box<publish::TerminalPublishers>),
}

/// The node's endpoints other than its services.
struct Endpoints {
    outputs: Outputs,
    diagnostics: Publisher<DiagnosticArray>,
    param_events: Publisher<ParameterEvent>,
    /// One per valve, in bank order.
    commands: Vec<Subscription<Float64>>,
    /// Terminal mode: `command_voltages`.
    command_arrays: Option<Subscription<crate::msgs::Float64MultiArray>>,
}

impl Endpoints {
    fn create(
        node: &mut Node,
        topics: &Topics,
        terminal: Option<&TerminalTopics>,
        (mode, joints): (ClockMode, Vec<String>),
    ) -> Result<Self, Error> {
        let wall = |depth| reliable_qos(depth, ClockMode::Wall);
        let joint_states = match joints.is_empty() {
            true => None,
            false => {
                let qos = reliable_qos(DATA_DEPTH, mode);
                let p = publisher(node, &topics.joint_states, "sensor_msgs", "JointState", qos)?;
                Some(publish::JointPublisher::new(p, joints))
            }
        };
        let (mut outputs, commands, command_arrays) = match terminal {
            None => (
                Outputs::Valve(Box::new(topic_publishers(node, topics, mode, DATA_DEPTH)?)),
                vec![command_subscription(
                    node,
                    &topics.recorded.command,
                    "std_msgs",
                    "Float64",
                )?],
                None,
            ),
            Some(t) => (
                Outputs::Terminal(Box::new(terminal_publishers(node, topics, t, mode)?)),
                t.valves
                    .iter()
                    .map(|v| command_subscription(node, &v.command, "std_msgs", "Float64"))
                    .collect::<Result<_, _>>()?,
                Some(command_subscription(
                    node,
                    &t.command_voltages,
                    "std_msgs",
                    "Float64MultiArray",
                )?),
            ),
        };
        match &mut outputs {
            Outputs::Valve(p) => p.joint_states = joint_states,
            Outputs::Terminal(p) => p.joint_states = joint_states,
        }
        Ok(Endpoints {
            outputs,
            diagnostics: publisher(
                node,
                &topics.diagnostics,
                "diagnostic_msgs",
                "DiagnosticArray",
                wall(10),
            )?,
            param_events: publisher(
                node,
                "/parameter_events",
                "rcl_interfaces",
                "ParameterEvent",
                wall(1000),
            )?,
            commands,
            command_arrays,
        })
    }
}

/// An input topic (`command_voltage`, a setpoint topic) of type `pkg/ty`. Best effort matches
/// both reliable and best-effort publishers.
fn command_subscription<M: 'static>(
    node: &mut Node,
    topic: &str,
    pkg: &str,
    ty: &str,
) -> Result<Subscription<M>, Error> {
    let qos = QosProfile::subscription_default().history(History::KeepLast { depth: 10 });
    let t = node
        .create_topic(
            &parse_name("topic", topic)?,
            MessageTypeName::new(pkg, ty),
            &qos,
        )
        .map_err(ros_err(topic))?;
    node.create_subscription(&t, Some(qos))
        .map_err(ros_err(topic))
}

/// The recording of this run, if `record` is set.
fn record_run(
    fqn: &str,
    topics: &Topics,
    terminal: Option<&TerminalTopics>,
    config: &Config,
) -> Result<Option<recording::Recording>, Error> {
    if !config.node.record {
        return Ok(None);
    }
    attach_recorder(fqn, topics, terminal, config).map(Some)
}

/// The DDS participant, the node and its logger.
fn join_network(ros: &RosArgs) -> Result<(Context, Node, Arc<Logger>), Error> {
    let fqn = ros.fully_qualified_name();
    let context = Context::with_options(ContextOptions::new().domain_id(ros.domain_id))
        .map_err(ros_err("DDS participant"))?;
    let node_name =
        NodeName::new(&ros.namespace, &ros.node_name).map_err(|source| Error::Name {
            what: "node",
            name: fqn.clone(),
            source,
        })?;
    let node = context
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(ros.rosout_logs)
                .start_parameter_services(false),
        )
        .map_err(|source| Error::Node {
            fqn: fqn.clone(),
            source,
        })?;
    let log = Arc::new(Logger::new(
        ros.rosout_logs.then(|| node.logging_handle()),
        ros.stdout_logs,
        ros.log_level,
        &ros.logger_name(),
    ));
    Ok((context, node, log))
}

fn spawn(name: &'static str, f: impl FnOnce() + Send + 'static) -> Result<JoinHandle<()>, Error> {
    std::thread::Builder::new()
        .name(format!("valve_sim {name}"))
        .spawn(f)
        .map_err(io_err(&format!("{name} thread")))
}

/// Joins a thread; a panic becomes [`Error::Panicked`].
fn joined(thread: &'static str, handle: JoinHandle<()>) -> Result<(), Error> {
    handle.join().map_err(|payload| Error::Panicked {
        thread,
        message: payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".to_string()),
    })
}

/// The start-up line: what runs and the names it uses.
fn startup_message(
    config: &Config,
    ros: &RosArgs,
    topics: &Topics,
    terminal: Option<&TerminalTopics>,
) -> String {
    let clock = match config.node.clock_mode {
        ClockMode::Sim => format!(
            " (real_time_factor {}, publishes {})",
            config.node.real_time_factor, topics.clock
        ),
        ClockMode::Lockstep => format!(
            " (advance with {}, publishes {})",
            ros.resolve("~/step"),
            topics.clock
        ),
        ClockMode::Wall => String::new(),
    };
    let mut services = vec![ros.resolve("~/reset")];
    if config.node.clock_mode == ClockMode::Lockstep {
        services.push(ros.resolve("~/step"));
    }
    let valve = &config.valves[0];
    let io = match terminal {
        None => format!(
            "subscribes {} (std_msgs/Float64, V); publishes {}, {}, {}, {}",
            topics.recorded.command,
            topics.recorded.spool_position,
            topics.recorded.mass_flow,
            topics.recorded.chamber_pressure,
            topics.recorded.state,
        ),
        Some(t) => format!(
            "valves {} (each: VALVE/command_voltage in; VALVE/spool_position, VALVE/mass_flow, \
             VALVE/chamber_pressure, VALVE/state out at {} Hz); subscribes {} \
             (std_msgs/Float64MultiArray, V per valve); publishes {} every tick",
            config.valve_names().join(", "),
            config.node.per_valve_rate_hz,
            t.command_voltages,
            t.states,
        ),
    };
    let joints: Vec<String> = config
        .actuated()
        .map(|j| {
            let valves: Vec<&str> = j
                .valves
                .iter()
                .map(|&i| config.valves[i].name.as_str())
                .collect();
            match config.terminal() {
                true => format!(
                    "{} ({} on {})",
                    j.name,
                    j.actuator.name(),
                    valves.join(", ")
                ),
                false => format!("{} ({})", j.name, j.actuator.name()),
            }
        })
        .collect();
    let io = match joints.is_empty() {
        true => io,
        false => format!(
            "{io}; publishes {} (sensor_msgs/JointState: {}) every tick; action {} \
             (control_msgs/FollowJointTrajectory)",
            topics.joint_states,
            joints.join(", "),
            ros.resolve("~/follow_joint_trajectory"),
        ),
    };
    format!(
        "valve_sim started: preset {}, flow model {}, {} Hz, {} substeps, clock {}{clock}; \
         {io}, {}; services {}",
        valve.settings.preset,
        valve.params.flow_model,
        config.rate_hz(),
        config.substeps(),
        config.node.clock_mode,
        topics.diagnostics,
        services.join(", "),
    )
}

/// The start-up lines before the start-up message: skipped wildcard entries, `use_sim_time`,
/// every parameter.
fn log_startup(log: &Logger, skipped: &[ros_args::ParamAssignment], config: &Config) {
    log_skipped(log, skipped);
    for (level, line) in config.startup_log() {
        log.log(level, &line);
    }
}

/// The recording's sink and status, and its thread once started.
type Started = (
    Option<sink::RecordSinks>,
    Option<sink::SharedRecorderStatus>,
    Option<recording::RecordingThread>,
);

/// Starts the recording thread of `recording`, if any.
fn start_recording(
    recording: Option<recording::Recording>,
    log: &Arc<Logger>,
) -> Result<Started, Error> {
    let sink = recording.as_ref().map(|r| r.sinks.clone());
    let status = recording.as_ref().map(|r| r.status.clone());
    let thread = recording
        .map(|r| r.start(log.clone()))
        .transpose()
        .map_err(io_err("recording thread"))?;
    Ok((sink, status, thread))
}

/// The thread that logs the loop's notices (naming the valves of a terminal).
fn spawn_notices(
    rx: SinkReceiver<LoopNotice>,
    log: &Arc<Logger>,
    valves: Vec<String>,
) -> Result<JoinHandle<()>, Error> {
    let log = log.clone();
    spawn(NOTICE_THREAD, move || log::log_notices(rx, &log, &valves))
}

/// Wildcard params-file entries this node does not have, at DEBUG.
fn log_skipped(log: &Logger, skipped: &[ros_args::ParamAssignment]) {
    for s in skipped {
        let msg = format!(
            "{}: `{}` is not a parameter of this node; ignored",
            s.origin, s.name
        );
        log.log(LogLevel::Debug, &msg);
    }
}

/// Starts the tokio tasks: the `command_voltage` reader, the services and `/diagnostics`.
fn spawn_tasks(
    runtime: &tokio::runtime::Runtime,
    node: &mut Node,
    ros: &RosArgs,
    (commands, arrays): (
        Vec<Subscription<Float64>>,
        Option<Subscription<Float64MultiArray>>,
    ),
    control: SyncSender<Control>,
    diag: diagnostics::DiagTask,
) -> Result<(), Error> {
    let counters = &diag.counters;
    for (valve, sub) in commands.into_iter().enumerate() {
        runtime.spawn(rt::receive_setpoints(
            sub,
            (valve, Control::Command),
            control.clone(),
            counters.undecodable.clone(),
            counters.commands_dropped.clone(),
        ));
    }
    if let Some(sub) = arrays {
        let as_control = |values, command| Control::CommandAll { values, command };
        runtime.spawn(rt::receive_arrays(
            sub,
            as_control,
            control.clone(),
            counters.undecodable.clone(),
            counters.commands_dropped.clone(),
        ));
    }
    let mut tasks = Vec::new();
    if diag.params.config().actuated().next().is_some() {
        tasks.extend(follow::create(
            node,
            &ros.resolve("~/follow_joint_trajectory"),
            diag.params.clone(),
            control.clone(),
            diag.params.log.clone(),
        )?);
    }
    tasks.extend(services::create(
        node,
        &|n| ros.resolve(n),
        diag.params.clone(),
        control,
        diag.params.log.clone(),
        ros.node_name.clone(),
    )?);
    for t in tasks {
        runtime.spawn(t);
    }
    runtime.spawn(diag.run());
    Ok(())
}

/// Starts the publishing thread on `outputs`. Terminal mode publishes each valve's own topics
/// every `round(rate_hz / per_valve_rate_hz)` ticks.
fn spawn_publisher(
    outputs: Outputs,
    rx: sink::SinkReceiver<sink::Routed>,
    (config, ros): (&Config, &RosArgs),
    failed: Arc<std::sync::atomic::AtomicU64>,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, Error> {
    let frame = ros.node_name.clone();
    match outputs {
        Outputs::Valve(pubs) => spawn(PUBLISH_THREAD, move || {
            publish::run(rx, *pubs, frame, failed, stop)
        }),
        Outputs::Terminal(pubs) => {
            let every = per_valve_every(config);
            let names = config.valve_names();
            spawn(PUBLISH_THREAD, move || {
                publish::run_terminal(rx, *pubs, (frame, names), every, failed, stop)
            })
        }
    }
}

/// Why the node stops.
enum Ended {
    Signal(&'static str),
    Thread(&'static str),
}

impl Running {
    fn start(
        runtime: tokio::runtime::Runtime,
        ros: RosArgs,
        config: Config,
        skipped: Vec<ros_args::ParamAssignment>,
    ) -> Result<Self, Error> {
        let topics = Topics::resolve(&ros);
        let terminal = TerminalTopics::of(&ros, &config);
        let fqn = ros.fully_qualified_name();
        let recording = record_run(&fqn, &topics, terminal.as_ref(), &config)?;
        let (context, mut node, log) = join_network(&ros)?;
        log_startup(&log, &skipped, &config);
        let ends = Endpoints::create(
            &mut node,
            &topics,
            terminal.as_ref(),
            (config.node.clock_mode, config.actuated_names()),
        )?;
        let setpoint_topics = topics::SetpointTopics::resolve(&ros, &config);
        let setpoints = setpoints::SetpointInputs::create(&mut node, &setpoint_topics, &config)?;

        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(LoopStats::new(config.valves.len()));
        let counters = diagnostics::ShellCounters::default();
        let (control_tx, control_rx) = std::sync::mpsc::sync_channel::<Control>(CONTROL_QUEUE);
        let (notice_tx, notice_rx) = Sink::bounded(NOTICE_QUEUE);
        let (publish_sink, publish_rx) =
            Sink::bounded(PUBLISH_QUEUE * (config.valves.len() + config.actuated().count()));
        let seam = recording.as_ref().and_then(recording::Recording::seam);
        let (record_sink, recorder_status, recorder) = start_recording(recording, &log)?;
        let sinks = Sinks::new(Some(publish_sink.clone()), record_sink.clone());

        let os = rt::OsRequests {
            cpu_dma_latency_us: config.node.cpu_dma_latency_us,
        };
        let wiring = rt::Wiring {
            sinks,
            stats: stats.clone(),
            control: control_rx,
            notices: notice_tx,
            stop: stop.clone(),
            seam,
        };
        let spec = config.bank_spec().map_err(Error::Loop)?;
        let rt_loop = rt::Loop::new(&spec, config.settings(), os, wiring);
        let publish_thread = spawn_publisher(
            ends.outputs,
            publish_rx,
            (&config, &ros),
            counters.publish_failed.clone(),
            stop.clone(),
        )?;
        let notice_thread = spawn_notices(notice_rx, &log, config.valve_names())?;

        let diag = diagnostics::DiagTask {
            publisher: ends.diagnostics,
            reporter: diagnostics::Reporter::new(&fqn),
            stats,
            params: services::ParamState::new(&config, &control_tx, ends.param_events, &fqn, &log),
            publish_sink,
            record_sink,
            recorder_status,
            counters,
        };
        let commands = (ends.commands, ends.command_arrays);
        let setpoints_line = setpoints.summary();
        setpoints.spawn(&runtime, &control_tx, &diag.counters);
        spawn_tasks(&runtime, &mut node, &ros, commands, control_tx, diag)?;

        let loop_thread = spawn(LOOP_THREAD, move || rt_loop.run())?;
        let started = startup_message(&config, &ros, &topics, terminal.as_ref());
        log.log(LogLevel::Info, &started);
        if let Some(line) = setpoints_line {
            log.log(LogLevel::Info, &line);
        }

        Ok(Running {
            runtime,
            stop,
            loop_thread,
            publish_thread,
            notice_thread,
            recorder,
            log,
            node,
            participant: dispose::Participant::of(&context),
            context,
        })
    }

    /// Waits for SIGINT or SIGTERM, or for the loop or publishing thread to end (a panic).
    fn wait(
        &self,
        (mut term, mut int): (tokio::signal::unix::Signal, tokio::signal::unix::Signal),
    ) -> Ended {
        self.runtime.block_on(async {
            let mut check = tokio::time::interval(THREAD_CHECK);
            loop {
                tokio::select! {
                    _ = term.recv() => return Ended::Signal("SIGTERM"),
                    _ = int.recv() => return Ended::Signal("SIGINT"),
                    _ = check.tick() => {
                        if self.loop_thread.is_finished() {
                            return Ended::Thread(LOOP_THREAD);
                        }
                        if self.publish_thread.is_finished() {
                            return Ended::Thread(PUBLISH_THREAD);
                        }
                    }
                }
            }
        })
    }

    /// Runs until a signal, then shuts down in order and exits 0; if a thread panicked or
    /// stopped, logs it at ERROR and returns it as the error (exit code 1).
    fn wait_for_signal(
        self,
        signals: (tokio::signal::unix::Signal, tokio::signal::unix::Signal),
    ) -> Result<ExitCode, Error> {
        let ended = self.wait(signals);
        let mut outcome = match ended {
            Ended::Signal(signal) => {
                self.log
                    .log(LogLevel::Info, &format!("{signal}: shutting down"));
                Ok(())
            }
            Ended::Thread(thread) => Err(Error::Stopped(thread)),
        };
        self.stop.store(true, Relaxed);
        let joins = [
            joined(LOOP_THREAD, self.loop_thread),
            joined(PUBLISH_THREAD, self.publish_thread),
        ];
        // A panic explains more than "stopped": it replaces that.
        for e in joins.into_iter().filter_map(Result::err) {
            self.log
                .log(LogLevel::Error, &format!("{e}; shutting down"));
            outcome = Err(e);
        }
        if let Err(e @ Error::Stopped(_)) = &outcome {
            self.log
                .log(LogLevel::Error, &format!("{e}; shutting down"));
        }
        if let Some(recorder) = self.recorder {
            if recorder.finish().is_err() {
                self.log.log(
                    LogLevel::Error,
                    "the recording thread panicked; its file may be incomplete",
                );
            }
        }
        self.runtime.shutdown_timeout(Duration::from_millis(200));
        drop(self.node);
        outcome = outcome.and(joined(NOTICE_THREAD, self.notice_thread));
        // The participant's own disposes go out as it drops (rustdds joins its event loop).
        drop(self.context);
        for e in dispose::send(&self.participant) {
            self.log.log(LogLevel::Warn, &e.to_string());
        }
        outcome.map(|()| ExitCode::SUCCESS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ExitStatus;

    #[test]
    fn panicked_thread_is_an_error_with_exit_code_1() {
        let t = spawn(LOOP_THREAD, || panic!("tick overflow")).unwrap();
        let e = joined(LOOP_THREAD, t).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the real-time loop thread panicked: tick overflow"
        );
        assert_eq!(e.exit_code(), 1);
        assert!(joined(PUBLISH_THREAD, spawn(PUBLISH_THREAD, || ()).unwrap()).is_ok());
    }

    #[test]
    fn bad_configuration_exits_2() {
        let e = Error::from(
            Config::from_assignments(&[])
                .and_then(|(c, _)| {
                    c.with(
                        "failsafe_voltage",
                        &ros2_client::ParameterValue::Double(11.0),
                        true,
                    )
                })
                .unwrap_err(),
        );
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("failsafe_voltage"), "{e}");
    }
}
