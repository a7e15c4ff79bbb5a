//! `shearcell export`: one topic of a log on standard output, as CSV or JSON lines.

use std::io::Write;
use std::path::PathBuf;

use shearcell_format::{export, LogError};

use crate::exit::Outcome;

// Print one topic of a log as CSV or JSON lines.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The log.
    file: PathBuf,
    /// The topic, e.g. /sensor/pressure.
    #[arg(long)]
    topic: String,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    format: ExportFormat,
}

/// Formats of `export`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum ExportFormat {
    /// Comma-separated, with a header.
    Csv,
    /// One JSON object per line.
    Json,
}

pub(crate) fn run(args: Args) -> Outcome {
    let file = &args.file;
    let log = shearcell_format::read_log(file)?;
    if let Some(why) = &log.truncated {
        eprintln!("warning: {}: {why}", file.display());
    }
    let format = match args.format {
        ExportFormat::Csv => export::Format::Csv,
        ExportFormat::Json => export::Format::Json,
    };
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let written = export::export(
        &log,
        &file.display().to_string(),
        &args.topic,
        format,
        &mut out,
    )
    .map(|_| ());
    let flushed = written.and_then(|()| {
        out.flush().map_err(|source| LogError::Io {
            path: "<output>".to_string(),
            source,
        })
    });
    match flushed {
        // A reader that stopped early (`| head`) is not a failure.
        Err(LogError::Io { source, .. }) if source.kind() == std::io::ErrorKind::BrokenPipe => {
            Ok(())
        }
        other => Ok(other?),
    }
}
