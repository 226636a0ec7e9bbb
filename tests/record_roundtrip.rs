//! Recorder -> file -> reader/replay: round trip, schemas, fault handling, tampering.

mod record_common;

use std::collections::BTreeMap;
use std::time::Instant;

use mcap::records::{MessageHeader, Metadata, Record};
use record_common::*;
use valve_sim::model::{Valve, ValveParams};
use valve_sim::msgs::{Float64, FluidPressure, ValveState};
use valve_sim::record::cdr::encode;
use valve_sim::record::reader::{scan, Reader};
use valve_sim::record::schema::{MsgType, Qos};
use valve_sim::record::verify::{verify, Outcome};
use valve_sim::record::{
    CommandOrigin, CommandRecord, Compression, Error, RecordOptions, Recorder, Role, ScheduleEvent,
};

#[test]
fn round_trip_follows_rosbag2_conventions_and_keeps_every_value() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, outs) = record(dir, Compression::Zstd, 400);
    let s = scan(&path).unwrap();
    assert!(s.complete, "{:?}", s.problem);
    assert_eq!(s.profile, "ros2");
    let by_topic: BTreeMap<_, _> = s.channels.values().map(|c| (c.topic.as_str(), c)).collect();
    let expect = [
        ("/left/command_voltage", MsgType::Float64, 7),
        ("/left/spool_position", MsgType::Float64, 400),
        ("/left/mass_flow", MsgType::Float64, 400),
        ("/left/chamber_pressure", MsgType::FluidPressure, 400),
        ("/left/state", MsgType::ValveState, 400),
        ("/left/valve/replay_schedule", MsgType::ScheduleEvent, 9),
    ];
    for (topic, ty, count) in expect {
        let c = by_topic
            .get(topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(c.schema_name, ty.name());
        assert_eq!(c.schema_encoding, "ros2msg");
        assert_eq!(c.message_encoding, "cdr");
        assert_eq!(c.count, count, "{topic}");
        assert_eq!(
            c.metadata["offered_qos_profiles"],
            Qos::DEFAULT.offered_qos_profiles_yaml()
        );
        assert_eq!(c.metadata["topic_type_hash"], "");
        let schema = s.schemas.values().find(|(n, _, _)| n == ty.name()).unwrap();
        assert_eq!(schema.2, ty.schema().as_bytes());
    }
    let run = s.metadata("valve_sim").expect("run metadata");
    assert_eq!(run["clock_mode"], "wall");
    assert_eq!(run["topic.state"], "/left/state");
    let preset = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    assert_eq!(
        run["param.supply_pressure"],
        format!("{:?}", preset.supply_pressure)
    );
    let fin = s.metadata("valve_sim.final").expect("final metadata");
    assert_eq!(fin["dropped_ticks"], "0");
    assert_eq!(fin["parameter_changes"], "150 supply_pressure=550000.0");

    // Every message decodes to exactly the live value, with the recorded timing.
    let mut r = Reader::open(&path).unwrap();
    let topic_of: BTreeMap<u16, String> = s
        .channels
        .values()
        .map(|c| (c.id, c.topic.clone()))
        .collect();
    let (mut states, mut commands) = (0, 0);
    while let Some(rec) = r.next_record().unwrap() {
        let Record::Message { header, data } = rec else {
            continue;
        };
        let step = header.sequence as usize;
        let out = &outs.get(step).copied().unwrap_or_default();
        let stamp = (step as u64 + 1001) * PERIOD_NS as u64;
        match topic_of[&header.channel_id].as_str() {
            "/left/spool_position" => {
                assert_eq!(
                    body::<Float64>(&data).data.to_bits(),
                    out.spool_position.to_bits()
                );
                assert_eq!(header.log_time, stamp);
            }
            "/left/mass_flow" => {
                assert_eq!(
                    body::<Float64>(&data).data.to_bits(),
                    out.mass_flow.to_bits()
                )
            }
            "/left/chamber_pressure" => {
                let p: FluidPressure = body(&data);
                assert_eq!(p.fluid_pressure.to_bits(), out.pressure_a.to_bits());
                assert_eq!(p.header.frame_id, "valve");
                assert_eq!(p.header.stamp.to_nanos(), stamp as i64);
            }
            "/left/state" => {
                let st: ValveState = body(&data);
                assert_eq!(st.tick, out.tick);
                assert_eq!(st.pressure_a.to_bits(), out.pressure_a.to_bits());
                assert_eq!(st.rejected_commands, out.rejected_commands);
                states += 1;
            }
            "/left/command_voltage" => {
                let c: Float64 = body(&data);
                // log time = receive time, publish time = the sender's source time.
                assert_eq!(header.publish_time + 1017, header.log_time);
                if commands == 1 {
                    assert!(c.data.is_nan());
                }
                commands += 1;
            }
            "/left/valve/replay_schedule" => {
                let e: ScheduleEvent = body(&data);
                assert!(e.kind <= ScheduleEvent::KIND_RESET);
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    assert_eq!((states, commands), (400, 7));
}

#[test]
fn replay_is_bit_exact_with_every_compression() {
    for c in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let (path, _) = record(dir, c, 400);
        match verify(&path, false).unwrap() {
            Outcome::Identical(r) => {
                assert_eq!(r.steps, 400);
                assert_eq!(r.messages_checked, 1600);
                assert_eq!(r.commands, 7);
                assert_eq!(r.commands_applied, 7);
                assert_eq!(r.parameter_changes, 1);
                assert_eq!(r.resets, 1);
                assert!(r.complete);
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn a_tampered_value_is_reported_as_the_first_divergence() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, outs) = record(dir, Compression::Zstd, 300);
    let bad = dir.join("tampered.mcap");
    let forged = outs[123].spool_position + 1e-12;
    rewrite(&path, &bad, |topic, seq, data| {
        if topic == "/left/spool_position" && seq == 123 {
            *data = encode(&Float64 { data: forged });
        }
    });
    let Outcome::Diverged(d, _) = verify(&bad, false).unwrap() else {
        panic!("tampering not detected");
    };
    assert_eq!(d.topic, "/left/spool_position");
    assert_eq!(d.step, 123);
    assert_eq!(d.field, "data");
    assert_eq!(d.log_time_ns, 1124 * PERIOD_NS as u64);
    assert_eq!(d.recorded, serde_json::json!(forged).to_string());
    assert_eq!(
        d.recomputed,
        serde_json::json!(outs[123].spool_position).to_string()
    );
    let text = d.to_string();
    assert!(
        text.contains("/left/spool_position") && text.contains("data"),
        "{text}"
    );

    // A state field deep inside the message is named by its path.
    let bad2 = dir.join("tampered2.mcap");
    rewrite(&path, &bad2, |topic, seq, data| {
        if topic == "/left/state" && seq == 200 {
            let mut st: ValveState = body(data);
            st.pressure_b += 1.0;
            *data = encode(&st);
        }
    });
    let Outcome::Diverged(d, _) = verify(&bad2, false).unwrap() else {
        panic!("tampering not detected");
    };
    assert_eq!((d.field.as_str(), d.step), ("pressure_b", 200));
}

#[test]
fn truncated_files_fail_cleanly_and_their_readable_part_replays() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, _) = record(dir, Compression::Zstd, 3000);
    let bytes = std::fs::read(&path).unwrap();
    for cut in [3, 8, 20, bytes.len() / 3, bytes.len() / 2, bytes.len() - 30] {
        let p = dir.join(format!("cut_{cut}.mcap"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let err = verify(&p, false).unwrap_err();
        match (&err, cut) {
            (Error::NotMcap(_), c) if c < 8 => {}
            (Error::Truncated { .. }, c) if c >= 8 => {}
            _ => panic!("cut at {cut}: unexpected {err}"),
        }
        assert!(err.to_string().contains("cut_"), "{err}");
        if cut > bytes.len() / 3 {
            match verify(&p, true).unwrap() {
                Outcome::Identical(r) => {
                    assert!(!r.complete);
                    assert!(r.steps > 500, "only {} steps readable", r.steps);
                }
                other => panic!("{other:?}"),
            }
        }
    }
}

#[test]
fn empty_random_and_corrupt_files_fail_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    assert!(matches!(verify(&empty, true), Err(Error::Empty(_))));
    assert!(matches!(
        verify(&dir.join("missing.mcap"), true),
        Err(Error::Open { .. })
    ));

    // Deterministic pseudo-random bytes, with and without a valid magic in front.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let random: Vec<u8> = (0..100_000)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    let p = dir.join("random.mcap");
    std::fs::write(&p, &random).unwrap();
    assert!(matches!(verify(&p, true), Err(Error::NotMcap(_))));
    let mut with_magic = b"\x89MCAP0\r\n".to_vec();
    with_magic.extend_from_slice(&random);
    std::fs::write(&p, &with_magic).unwrap();
    let e = verify(&p, true).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NotMcap(_)
                | Error::Truncated { .. }
                | Error::Corrupt { .. }
                | Error::Read { .. }
                | Error::Foreign { .. }
        ),
        "{e}"
    );

    // Flipped bytes in the middle of a real recording: an error, never a panic or a pass.
    let (path, _) = record(dir, Compression::None, 2000);
    let bytes = std::fs::read(&path).unwrap();
    for at in [bytes.len() / 4, bytes.len() / 2, bytes.len() * 3 / 4] {
        let mut b = bytes.clone();
        for v in &mut b[at..at + 16] {
            *v ^= 0x5A;
        }
        std::fs::write(&p, &b).unwrap();
        match verify(&p, false) {
            Err(_) | Ok(Outcome::Diverged(..)) => {}
            Ok(Outcome::Identical(_) | Outcome::InputsLost(_)) => {
                panic!("corruption at {at} not detected")
            }
        }
    }
}

#[test]
fn a_valid_mcap_from_another_program_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // A JSON-encoded MCAP as Foxglove tools write them.
    let p = dir.join("json.mcap");
    {
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(std::fs::File::create(&p).unwrap()))
            .unwrap();
        let s = w
            .add_schema("Point", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let c = w
            .add_channel(s, "/points", "json", &BTreeMap::new())
            .unwrap();
        for i in 0..10u64 {
            let h = MessageHeader {
                channel_id: c,
                sequence: i as u32,
                log_time: i,
                publish_time: i,
            };
            w.write_to_known_channel(&h, br#"{"x":1}"#).unwrap();
        }
        w.finish().unwrap();
    }
    let e = verify(&p, false).unwrap_err();
    assert!(matches!(e, Error::Foreign { .. }), "{e}");
    assert!(e.to_string().contains("not a valve_sim recording"), "{e}");

    // A ros2 MCAP (as `ros2 bag record` writes) without our metadata.
    let p = dir.join("ros2.mcap");
    {
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(std::io::BufWriter::new(std::fs::File::create(&p).unwrap()))
            .unwrap();
        let s = w
            .add_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n")
            .unwrap();
        let c = w
            .add_channel(s, "/x", "cdr", &Qos::DEFAULT.channel_metadata())
            .unwrap();
        let h = MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&h, &encode(&Float64 { data: 1.0 }))
            .unwrap();
        w.write_metadata(&Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::new(),
        })
        .unwrap();
        w.finish().unwrap();
    }
    let e = verify(&p, false).unwrap_err();
    assert!(e.to_string().contains("`valve_sim` metadata"), "{e}");
}

#[test]
fn a_killed_recorder_leaves_a_file_readable_up_to_the_last_flush() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut rec = Recorder::create(&options(dir, Compression::Zstd), &info("sim")).unwrap();
    let t0 = Instant::now();
    rec.poll(t0);
    let mut valve = Valve::new(ValveParams::preset("mpye_5_1_8_hf").unwrap()).unwrap();
    valve.command(8.0);
    rec.command(&CommandRecord {
        step: 0,
        receive_time_ns: 0,
        source_time_ns: 0,
        voltage: 8.0,
        origin: CommandOrigin::LockStep,
    });
    for step in 0..500 {
        let out = valve.step();
        rec.tick(step, &out, step as i64 * PERIOD_NS);
    }
    // A flush interval passes: everything so far is in closed chunks on disk.
    rec.poll(t0 + options(dir, Compression::Zstd).flush_interval);
    // What a SIGKILL at this moment would leave behind:
    let killed = dir.join("killed.mcap");
    std::fs::copy(dir.join("run.mcap"), &killed).unwrap();
    let s = scan(&killed).unwrap();
    assert!(!s.complete);
    assert!(
        matches!(s.problem, Some(Error::Truncated { .. })),
        "{:?}",
        s.problem
    );
    assert_eq!(s.messages, 500 * 4 + 1);
    match verify(&killed, true).unwrap() {
        Outcome::Identical(r) => assert_eq!(r.steps, 500),
        other => panic!("{other:?}"),
    }
    drop(rec);
    assert!(scan(&dir.join("run.mcap")).unwrap().complete);
}

#[test]
fn an_unwritable_directory_is_a_clear_error_and_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let file = dir.join("not_a_dir");
    std::fs::write(&file, b"x").unwrap();
    let opts = RecordOptions {
        dir: file.join("sub"),
        ..RecordOptions::default()
    };
    let e = Recorder::create(&opts, &info("wall"))
        .err()
        .expect("must fail");
    assert!(e.to_string().starts_with("cannot record to"), "{e}");
    assert!(e.to_string().contains("not_a_dir"), "{e}");
    // An existing file is never overwritten.
    let opts = RecordOptions {
        dir: dir.to_path_buf(),
        file_name: Some("not_a_dir".into()),
        ..RecordOptions::default()
    };
    assert!(Recorder::create(&opts, &info("wall")).is_err());
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}

#[test]
fn roles_cover_every_channel() {
    assert_eq!(Role::ALL.len(), 6);
    assert!(Role::ALL.iter().filter(|r| r.is_output()).count() == 4);
}
