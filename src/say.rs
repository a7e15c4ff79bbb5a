//! Standard output for the commands' results: `say!` is `println!`, except that a reader who
//! stopped reading (`| head`) is not an error (the rest of the output is dropped and the command
//! finishes its work: a campaign or a recording keeps going and keeps what it writes), and any
//! other failure (a full disk) makes the exit status 1 once the files are written.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// `println!` for results; see the module.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::say::print_line(format_args!($($arg)*))
    };
}

/// Set when standard output failed other than by its reader leaving: results were lost.
static STDOUT_FAILED: AtomicBool = AtomicBool::new(false);

/// Whether standard output failed other than by its reader leaving (the exit status is then 1).
pub(crate) fn stdout_failed() -> bool {
    STDOUT_FAILED.load(Ordering::Relaxed)
}

/// Write one line of results to standard output (see [`say!`]); a write error other than a
/// broken pipe is reported once on standard error and remembered ([`stdout_failed`]).
pub(crate) fn print_line(line: std::fmt::Arguments<'_>) {
    static GONE: AtomicBool = AtomicBool::new(false);
    if GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(line).and_then(|()| out.write_all(b"\n")) {
        GONE.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            STDOUT_FAILED.store(true, Ordering::Relaxed);
            eprintln!("warning: standard output: {e}; the rest of the results are not printed");
        }
    }
}
