//! One module per command: its arguments as clap reads them, what it does, and what it prints.
//! Each returns an [`Outcome`](crate::exit::Outcome); `main` maps that to the exit status.

pub(crate) mod analyze;
pub(crate) mod bench;
pub(crate) mod campaign;
pub(crate) mod check;
pub(crate) mod demo;
pub(crate) mod export;
pub(crate) mod recover;
pub(crate) mod replay;
pub(crate) mod run;
pub(crate) mod sim;
pub(crate) mod simrig;
pub(crate) mod study;

/// Tasks run at once: `--jobs`, else the number of cores.
pub(crate) fn default_jobs(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}
