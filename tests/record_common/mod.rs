//! Helpers shared by the record_* integration tests: a node-like run recorded with the
//! library, and a record-by-record copy that can tamper with messages.
#![allow(dead_code)] // each test binary uses a subset

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use mcap::records::{MessageHeader, Record};
use valve_sim::model::{Output, ParamValue, Valve, ValveParams};
use valve_sim::record::reader::Reader;
use valve_sim::record::{
    CommandOrigin, CommandRecord, Compression, RecordOptions, Recorder, RunInfo, TopicNames,
    ValveRun,
};

pub const PERIOD_NS: i64 = 1_000_000;

pub fn info(clock_mode: &str) -> RunInfo {
    RunInfo {
        source: "test".into(),
        node_name: "valve".into(),
        namespace: "/left".into(),
        clock_mode: clock_mode.into(),
        valves: vec![ValveRun {
            name: String::new(),
            params: ValveParams::preset("mpye_5_1_8_hf").unwrap(),
            topics: TopicNames::for_node("/left", "valve"),
        }],
        terminal: None,
        joints: None,
        extra: BTreeMap::new(),
    }
}

pub fn options(dir: &Path, compression: Compression) -> RecordOptions {
    RecordOptions {
        dir: dir.to_path_buf(),
        file_name: Some("run.mcap".into()),
        compression,
        chunk_size: 64 * 1024,
        flush_interval: Duration::from_millis(100),
        sync: false,
        ..RecordOptions::default()
    }
}

/// The clock of a node-like run of `steps` ticks: `tick(recorder, step, now)` takes the step's
/// inputs, steps the model and records its outputs; `now` is the step's start (ns), its outputs
/// are stamped `now + PERIOD_NS`.
pub fn drive_with<W: std::io::Write + std::io::Seek, T>(
    h: &mut Recorder<W>,
    steps: u64,
    mut tick: impl FnMut(&mut Recorder<W>, u64, i64) -> T,
) -> Vec<T> {
    (0..steps)
        .map(|step| tick(h, step, (step as i64 + 1000) * PERIOD_NS))
        .collect()
}

/// A command of `voltage` from `origin` at `step`, received at `now`.
pub fn command_at(step: u64, now: i64, voltage: f64, origin: CommandOrigin) -> CommandRecord {
    CommandRecord {
        step,
        receive_time_ns: now + 17,
        source_time_ns: now - 1000,
        voltage,
        origin,
    }
}

/// A topic command of `voltage` at `step`, received at `now`.
pub fn topic_command(step: u64, now: i64, voltage: f64) -> CommandRecord {
    command_at(step, now, voltage, CommandOrigin::Topic)
}

/// Drive the model the way the node does (commands, a parameter change, a reset), record it,
/// and return the outputs it produced live.
pub fn drive(h: &mut Recorder, steps: u64) -> Vec<Output> {
    let t = CommandOrigin::Topic;
    let commands = [
        (0, 7.5, t),
        (40, f64::NAN, t),
        (41, 12.0, t),
        (80, -3.0, t),
        (120, 2.5, t),
        (121, 2.5, t),
        (300, 6.0, t),
    ];
    drive_commands(h, steps, &commands)
}

/// [`drive`] with its own `(step, voltage, origin)` commands, into any writer: the default
/// preset, the commands at their steps, `supply_pressure` 5.5e5 at step 150, a reset at 250.
pub fn drive_commands<W: std::io::Write + std::io::Seek>(
    h: &mut Recorder<W>,
    steps: u64,
    commands: &[(u64, f64, CommandOrigin)],
) -> Vec<Output> {
    let mut params = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    let mut valve = Valve::new(params.clone()).unwrap();
    drive_with(h, steps, |h, step, now| {
        for &(_, voltage, origin) in commands.iter().filter(|c| c.0 == step) {
            valve.command(voltage);
            h.command(&command_at(step, now, voltage, origin));
        }
        if step == 150 {
            let v = ParamValue::F64(5.5e5);
            params.set("supply_pressure", &v).unwrap();
            valve.update_params(params.clone()).unwrap();
            h.parameter(step, now, "supply_pressure", &v);
        }
        if step == 250 {
            valve.reset();
            h.reset(step, now);
        }
        let out = valve.step();
        h.tick(step, &out, now + PERIOD_NS);
        out
    })
}

pub fn record(dir: &Path, compression: Compression, steps: u64) -> (PathBuf, Vec<Output>) {
    let mut rec = Recorder::create(&options(dir, compression), &info("wall")).unwrap();
    let outs = drive(&mut rec, steps);
    let stats = rec.finish().unwrap();
    assert_eq!(stats.ticks_written, steps);
    (dir.join("run.mcap"), outs)
}

pub fn body<T: serde::de::DeserializeOwned>(data: &[u8]) -> T {
    assert_eq!(&data[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
    rustdds::cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&data[4..])
        .unwrap()
        .0
}

/// Copy `src` to `dst` record by record, letting `edit` change a message's bytes.
pub fn rewrite(src: &Path, dst: &Path, mut edit: impl FnMut(&str, u32, &mut Vec<u8>)) {
    rewrite_messages(src, dst, |topic, h, data| edit(topic, h.sequence, data));
}

/// Copy `src` to `dst` record by record, letting `edit` change a message's header and bytes
/// (the copy is a valid file: CRCs are computed anew).
pub fn rewrite_messages(
    src: &Path,
    dst: &Path,
    edit: impl FnMut(&str, &mut MessageHeader, &mut Vec<u8>),
) {
    rewrite_records(src, dst, |_| {}, edit);
}

/// Copy `src` to `dst` with key `key` of the `valve_sim` metadata record set to `value`.
pub fn with_metadata(src: &Path, dst: &Path, key: &str, value: &str) {
    let meta = |m: &mut mcap::records::Metadata| {
        if m.name == "valve_sim" {
            m.metadata.insert(key.into(), value.into());
        }
    };
    rewrite_records(src, dst, meta, |_, _, _| {});
}

/// Copy `src` to `dst` record by record, letting `meta` change the metadata records and `edit`
/// a message's header and bytes.
pub fn rewrite_records(
    src: &Path,
    dst: &Path,
    mut meta: impl FnMut(&mut mcap::records::Metadata),
    mut edit: impl FnMut(&str, &mut MessageHeader, &mut Vec<u8>),
) {
    let mut r = Reader::open(src).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(dst).unwrap()))
        .unwrap();
    let mut schemas = BTreeMap::new();
    let mut channels = BTreeMap::new();
    let mut topics = BTreeMap::new();
    while let Some(rec) = r.next_record().unwrap() {
        match rec {
            Record::Schema { header, data } => {
                let id = w.add_schema(&header.name, &header.encoding, &data).unwrap();
                schemas.insert(header.id, id);
            }
            Record::Channel(c) => {
                let id = w
                    .add_channel(
                        schemas[&c.schema_id],
                        &c.topic,
                        &c.message_encoding,
                        &c.metadata,
                    )
                    .unwrap();
                channels.insert(c.id, id);
                topics.insert(c.id, c.topic);
            }
            Record::Metadata(mut m) => {
                meta(&mut m);
                w.write_metadata(&m).unwrap()
            }
            Record::Message { header, data } => {
                let mut data = data.into_owned();
                let mut h = header;
                edit(&topics[&header.channel_id], &mut h, &mut data);
                h.channel_id = channels[&header.channel_id];
                w.write_to_known_channel(&h, &data).unwrap();
            }
            _ => {}
        }
    }
    w.finish().unwrap();
}
