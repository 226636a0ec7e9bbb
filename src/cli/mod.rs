//! Command-line shells around the model: `simulate`, `analyze`, `plot`, `replay`.
//! Each subcommand has its own module with a clap `Args` struct, a `run(args)` entry point
//! and a `thiserror` error type that says which exit code it maps to ([`crate::ExitStatus`]).
//! [`simulate`] holds its runs as children (one valve, a valve terminal) with the pieces they
//! share; `replay --publish` republishes through the node's publishers
//! (`node::topic_publishers`).

pub mod analyze;
pub mod plot;
pub mod profile;
pub mod replay;
pub mod simulate;
pub mod small_signal;

/// Writes `text` to standard output. A reader that closed the pipe (`| head`, `| grep -q`) has
/// what it wanted: that ends the output quietly (`Ok`, so exit code 0, as `simulate --out -`
/// does) instead of a panic; any other write error is returned.
pub fn print(text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r,
    }
}
