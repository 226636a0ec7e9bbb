//! Recording of `valve_sim simulate`: its command-line flags and a [`TickSink`] that records
//! every tick and every profile command, losslessly (no real time to keep, so it waits for the
//! recorder rather than dropping).

use clap::builder::TypedValueParser;
use std::collections::BTreeMap;
use std::io;
use std::path::PathBuf;
use strum::VariantNames;

use crate::cli::simulate::{CommandEvent, TickSink};
use crate::model::{Output, ValveParams};

use super::meta::RunInfo;
use super::recorder::{CommandRecord, Compression, RecordError, RecordOptions, Recorder};
use super::topics::Origin;
use super::RecorderHandle;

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
            lossless: true,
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
    handle: RecorderHandle,
    step: u64,
}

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
    ) -> Result<Self, RecordError> {
        let info = RunInfo::simulate(
            params.clone(),
            BTreeMap::from([
                ("input".to_string(), input.to_string()),
                ("duration_s".to_string(), format!("{duration_s:?}")),
            ]),
        );
        let (recorder, handle) = Recorder::start(opts, &info)?;
        Ok(McapSink {
            recorder: Some(recorder),
            handle,
            step: 0,
        })
    }
}

impl TickSink for McapSink {
    fn tick(&mut self, command: Option<&CommandEvent>, out: &Output) -> io::Result<()> {
        if let Some(c) = command {
            let t = nanos(c.time_s);
            self.handle.command(CommandRecord {
                step: c.effective_tick.saturating_sub(1),
                receive_time_ns: t,
                source_time_ns: t,
                voltage: c.voltage,
                origin: Origin::Profile,
            });
        }
        self.handle.tick(self.step, out, nanos(out.time_s));
        self.step += 1;
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        let Some(rec) = self.recorder.take() else {
            return Ok(());
        };
        let path = self.handle.path().display().to_string();
        let stats = rec.finish().map_err(io::Error::other)?;
        if let Some(e) = stats.error {
            return Err(io::Error::other(format!("recording `{path}`: {e}")));
        }
        let bytes = std::fs::metadata(self.handle.path()).map_or(0, |m| m.len());
        eprintln!(
            "valve_sim simulate: recorded {} ticks ({} messages, {bytes} bytes) -> {path}",
            stats.ticks_written, stats.messages_written
        );
        Ok(())
    }
}
