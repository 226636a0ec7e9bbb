//! `valve_sim replay FILE_0.mcap FILE_1.mcap ...` or `valve_sim replay DIR/`: the files of a
//! split run, each re-simulated from its start state, every seam checked
//! ([`crate::record::verify::run_set`]). A directory is a whole run: file 0 to the last.

use std::io::Write as _;
use std::process::ExitCode;

use crate::record::verify::run_set::{files_of, verify_run, RunOutcome, RunReport};

use super::{identical, Args, Error, INPUTS_LOST};

pub fn run(args: &Args) -> Result<ExitCode, Error> {
    let whole = args.more.is_empty() && args.file.is_dir();
    let files = match whole {
        true => files_of(&args.file)?,
        false => std::iter::once(&args.file)
            .chain(&args.more)
            .cloned()
            .collect(),
    };
    match verify_run(&files, whole, args.allow_truncated)? {
        RunOutcome::InputsLost(_, r) => {
            let _ = std::io::stdout().lock().write_all(lines(&r).as_bytes());
            Ok(ExitCode::from(INPUTS_LOST))
        }
        RunOutcome::Identical(r) => {
            let mut o = lines(&r);
            let run = (r.files.first())
                .and_then(|(_, f)| f.start.as_ref())
                .map_or(String::new(), |s| s.run_id.clone());
            let steps = r.files.last().map_or(0, |(_, f)| f.steps);
            o.push_str(&format!(
                "replay: identical: split run `{run}`, {} files, {} seams join bit for bit, {steps} \
                 steps\n",
                r.files.len(),
                r.files.len() - 1
            ));
            let _ = std::io::stdout().lock().write_all(o.as_bytes());
            Ok(ExitCode::SUCCESS)
        }
        RunOutcome::Diverged(path, divergence, _) => Err(Error::Diverged {
            divergence,
            note: format!(" (in `{}`)", path.display()),
        }),
    }
}

/// One line per file replayed.
fn lines(r: &RunReport) -> String {
    let mut o = String::new();
    for (path, report) in &r.files {
        o.push_str(&format!("{}: {}\n", path.display(), identical(report)));
    }
    o
}
