//! Printing that never panics.
//!
//! std's `println!` and `eprintln!` panic when the write fails, and a closed pipe makes
//! it fail: Rust ignores SIGPIPE, so `vesica mesh 12 3 | head -1` or `vesica run S |
//! (exit 0)` would end in a panic (exit 101), in the run's case after its file is
//! complete, and a progress line to a closed stderr would panic in the middle of a run.
//! Restoring SIGPIPE's default action instead would kill a long run whose terminal or
//! log reader went away before it could write its final records.
//!
//! So this crate's `println!`, `print!`, `eprintln!` and `eprint!` are the macros below,
//! which shadow std's everywhere in the library (they are defined before every other
//! module, see lib.rs) and are imported by name in the binary: the same formatting, but
//! a failed write is dropped and the command goes on to the exit code it would have
//! had. What a command writes to a file is never printed through these.

use std::fmt::Arguments;
use std::io::Write;

/// Writes to stdout (one locked write of the text and the optional newline); a failure,
/// e.g. a reader that went away, is ignored.
pub fn out(args: Arguments<'_>, newline: bool) {
    let mut o = std::io::stdout().lock();
    let _ = o.write_fmt(args);
    if newline {
        let _ = o.write_all(b"\n");
    }
}

/// Writes to stderr; a failure is ignored.
pub fn err(args: Arguments<'_>, newline: bool) {
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args);
    if newline {
        let _ = e.write_all(b"\n");
    }
}

/// `println!` that never panics (see the module's documentation).
#[macro_export]
macro_rules! println {
    () => {
        $crate::console::out(format_args!(""), true)
    };
    ($($arg:tt)*) => {
        $crate::console::out(format_args!($($arg)*), true)
    };
}

/// `print!` that never panics.
#[macro_export]
macro_rules! print {
    ($($arg:tt)*) => {
        $crate::console::out(format_args!($($arg)*), false)
    };
}

/// `eprintln!` that never panics.
#[macro_export]
macro_rules! eprintln {
    () => {
        $crate::console::err(format_args!(""), true)
    };
    ($($arg:tt)*) => {
        $crate::console::err(format_args!($($arg)*), true)
    };
}

/// `eprint!` that never panics.
#[macro_export]
macro_rules! eprint {
    ($($arg:tt)*) => {
        $crate::console::err(format_args!($($arg)*), false)
    };
}
