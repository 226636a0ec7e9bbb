//! The console: the program's lines on standard error (the node's log lines, the one-line
//! reports of the subcommands, the error that ends a run).
//!
//! Each line is written whole, in one write (lines of threads, and of processes that share the
//! stream, do not interleave), and a write that fails is ignored: a node whose launcher died
//! (its stderr pipe closed) or `valve_sim ... 2>&1 | head -1` keeps running and shuts down
//! cleanly, where `eprintln!` would panic. A closed pipe is an `EPIPE` error here, never a
//! signal: Rust programs ignore `SIGPIPE`. So the crate writes standard error only through
//! [`line()`] (clippy's `print_stderr` lint holds it to that).

use std::fmt;
use std::io::Write;

/// Writes `text` and a newline to standard error; a failed write is ignored.
pub fn line(text: fmt::Arguments<'_>) {
    let mut s = text.to_string();
    s.push('\n');
    let _ = std::io::stderr().lock().write_all(s.as_bytes());
}
