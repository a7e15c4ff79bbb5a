//! `shearcell recover`: a valid, indexed log from a truncated or damaged one.

use std::path::PathBuf;

use crate::exit::{Failure, Outcome};

// Write a valid, indexed log from a truncated one.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The broken log.
    broken: PathBuf,
    /// Where the whole one goes (never BROKEN itself; an existing file needs --force).
    fixed: PathBuf,
    /// Replace an existing FIXED.
    #[arg(long)]
    force: bool,
}

pub(crate) fn run(args: Args) -> Outcome {
    let (broken, fixed) = (args.broken.as_path(), args.fixed.as_path());
    shearcell_daq::output::check_output(fixed, &[broken], args.force)?;
    let saved = shearcell_format::recover(broken, fixed)?;
    let of = match saved.claimed {
        Some(total) => total.to_string(),
        None => "an unknown total".to_string(),
    };
    let recovered = saved.log.messages.len();
    if recovered == 0 {
        say!("{}: 0 of {of} messages recovered", broken.display());
    } else {
        say!(
            "{}: {recovered} of {of} messages recovered into {}",
            broken.display(),
            fixed.display()
        );
    }
    for s in &saved.skipped {
        say!("  bytes {}..{} skipped: {}", s.start, s.end, s.why);
    }
    match &saved.log.truncated {
        Some(why) if saved.skipped.is_empty() => say!("  ({why})"),
        _ => {}
    }
    if recovered == 0 {
        return Err(Failure::runtime(format!(
            "{}: no message could be recovered; nothing was written",
            broken.display()
        )));
    }
    Ok(())
}
