//! Recording of `valve_sim simulate`: its command-line flags and a [`TickSink`] that records
//! every tick and every profile command. It writes from the simulation loop itself, losslessly
//! (no real time to keep): no thread, no queue.

use std::collections::BTreeMap;
use std::io;
use std::path::PathBuf;
use std::time::Instant;

use clap::builder::TypedValueParser;
use strum::VariantNames;

use crate::cli::simulate::{ProfileCommand, TickSink};
use crate::model::{Output, ValveParams};
use crate::record::{
    with_causes, CommandOrigin, CommandRecord, Compression, Error, RecordOptions, Recorder, RunInfo,
};

/// Recording flags of `simulate` (on by default).
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Do not record the run to MCAP.
    #[arg(long)]
    pub no_record: bool,
    /// Directory of the recording (file `valve_sim_<UTC timestamp>.mcap`).
    #[arg(long, value_name = "DIR", default_value = "recordings")]
    pub record_dir: PathBuf,
    /// Record to exactly this file instead (must not exist).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    pub mcap: Option<PathBuf>,
    /// Chunk compression of the recording.
    #[arg(long, value_name = "C", default_value = "zstd",
          value_parser = clap::builder::PossibleValuesParser::new(Compression::VARIANTS)
              .try_map(|s| s.parse::<Compression>()))]
    pub compression: Compression,
}

impl RecordArgs {
    /// The recording options, or `None` with `--no-record`.
    pub fn options(&self) -> Option<RecordOptions> {
        if self.no_record {
            return None;
        }
        let (dir, file_name) = match &self.mcap {
            Some(f) => (
                f.parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .map_or_else(|| PathBuf::from("."), PathBuf::from),
                f.file_name().map(|n| n.to_string_lossy().into_owned()),
            ),
            None => (self.record_dir.clone(), None),
        };
        Some(RecordOptions {
            dir,
            file_name,
            compression: self.compression,
            // A headless run is not at risk of power loss the way a long node run is; chunks
            // are still closed every flush interval (a crash loses at most that much).
            sync: false,
            ..RecordOptions::default()
        })
    }
}

/// Records a `simulate` run.
pub struct McapSink {
    recorder: Option<Recorder>,
    step: u64,
}

/// Ticks between two [`Recorder::poll`]s (keeps `Instant::now` off the per-tick path; at
/// several hundred thousand ticks a second that is still a poll every few milliseconds).
const POLL_EVERY: u64 = 1024;

fn nanos(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

impl McapSink {
    /// Create the recording (errors here come before the run: exit 2).
    pub fn start(
        opts: &RecordOptions,
        params: &ValveParams,
        input: &str,
        duration_s: f64,
    ) -> Result<Self, Error> {
        let info = RunInfo::simulate(
            params.clone(),
            BTreeMap::from([
                ("input".to_string(), input.to_string()),
                ("duration_s".to_string(), format!("{duration_s:?}")),
            ]),
        );
        Ok(McapSink {
            recorder: Some(Recorder::create(opts, &info)?),
            step: 0,
        })
    }
}

impl TickSink for McapSink {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        let Some(rec) = self.recorder.as_mut() else {
            return Ok(());
        };
        if let Some(c) = command {
            let t = nanos(c.time_s);
            rec.command(&CommandRecord {
                step: c.effective_tick.saturating_sub(1),
                receive_time_ns: t,
                source_time_ns: t,
                voltage: c.voltage,
                origin: CommandOrigin::Profile,
            });
        }
        rec.tick(self.step, out, nanos(out.time_s));
        self.step += 1;
        if self.step.is_multiple_of(POLL_EVERY) {
            rec.poll(Instant::now());
        }
        Ok(())
    }

    /// A write failure during the run stopped the recording, not the run: it is reported here
    /// (exit 1).
    fn finish(&mut self) -> io::Result<()> {
        let Some(rec) = self.recorder.take() else {
            return Ok(());
        };
        let path = rec.path().display().to_string();
        let stats = rec
            .finish()
            .map_err(|e| io::Error::other(with_causes(&e)))?;
        let bytes = std::fs::metadata(&stats.path).map_or(0, |m| m.len());
        eprintln!(
            "valve_sim simulate: recorded {} ticks ({} messages, {bytes} bytes) -> {path}",
            stats.ticks_written, stats.messages_written
        );
        Ok(())
    }
}
