//! A single valve's recording is byte for byte the format it had before valve terminals: a
//! fixed run, recorded uncompressed into memory, hashes to the value the recorder
//! of commit 6abd050 produced. Everything up to the final metadata record is pinned (that
//! record holds the wall-clock end time). Re-pin only on a deliberate format change, a new
//! `MODEL_VERSION` or crate version (both are in the run metadata): the message says how.

mod common;
mod record_common;

use std::io::{Cursor, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex};

use common::fnv1a;
use record_common::*;
use valve_sim::record::{CommandOrigin, Compression, Recorder};

/// An in-memory file the test keeps a handle to.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Cursor<Vec<u8>>>>);

impl Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Shared {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.lock().unwrap().seek(pos)
    }
}

/// First pinned with the recorder of 6abd050 (model version 1; the terminal recorder passed it
/// unchanged), re-pinned for model version 2: the same bytes except the model's outputs and the
/// `model_version` metadata; re-pinned when the `ScheduleEvent` schema gained the declarations
/// of thinned ticks and lost inputs (`KIND_GAP`, `KIND_INPUTS_LOST`): the same bytes except
/// that schema's text.
const PINNED: u64 = 0x13e6_2f49_6dc1_a523;

#[test]
fn a_single_valve_recording_is_byte_for_byte_the_format_before_terminals() {
    let mut opts = options(std::path::Path::new("."), Compression::None);
    opts.chunk_size = 16 * 1024;
    let file = Shared::default();
    let mut rec =
        Recorder::with_writer(file.clone(), "pin.mcap".into(), &opts, &info("wall"), 0).unwrap();
    // Commands on the topic and from the watchdog, a parameter change, a reset, 300 ticks.
    drive_commands(
        &mut rec,
        300,
        &[
            (0, 7.5, CommandOrigin::Topic),
            (40, f64::NAN, CommandOrigin::Topic),
            (80, 5.0, CommandOrigin::Watchdog),
        ],
    );
    rec.finish().unwrap();
    let bytes = file.0.lock().unwrap().get_ref().clone();
    let end = bytes
        .windows(15)
        .position(|w| w == b"valve_sim.final")
        .expect("a final metadata record");
    let hash = fnv1a(&bytes[..end]);
    assert_eq!(
        hash, PINNED,
        "the single-valve recording format changed ({end} bytes hash to {hash:#x}); if that is \
         deliberate (a format, model or crate version change), set PINNED to {hash:#x}"
    );
}
