//! The `shearcell` command line: parses the arguments and hands them to the command's module
//! (`commands/`), which calls into the crates and prints its report.
//! Exit status: 0 success, 1 runtime failure, 2 bad input or usage ([`exit`]).

use std::process::ExitCode;

use clap::Parser;

#[macro_use]
mod say;
mod cli;
mod commands;
mod exit;

use cli::{Cli, Command};

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) if say::stdout_failed() => {
            eprintln!("error: standard output could not be written: results were lost");
            ExitCode::from(exit::RUNTIME)
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {:#}", failure.error);
            ExitCode::from(failure.status)
        }
    }
}

fn dispatch(command: Command) -> exit::Outcome {
    match command {
        Command::Check(args) => commands::check::run(args),
        Command::Sim(args) => commands::sim::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Simrig(args) => commands::simrig::run(args),
        Command::Campaign(args) => commands::campaign::run(args),
        Command::Demo(args) => commands::demo::run(args),
        Command::Analyze(args) => commands::analyze::run(args),
        Command::Replay(args) => commands::replay::run(args),
        Command::Recover(args) => commands::recover::run(args),
        Command::Export(args) => commands::export::run(args),
        Command::Study(what) => commands::study::run(what),
        Command::Bench(what) => commands::bench::run(what),
    }
}
