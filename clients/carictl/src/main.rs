//! carictl: caricshop's command-line client. `fit` and `edit` work on a
//! photo without a daemon; `replay` streams a recorded session to caricd
//! (through the library's client, `carictl::drive`).

mod edit;
mod edit_outputs;
mod fit;
mod replay;
mod report;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "carictl", version, about = "caricshop command-line client")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fit the 3D face to every face in a photo and print its feature curves.
    Fit(fit::FitArgs),
    /// Apply a recorded session's edits to a photo and report the exaggerated face.
    Edit(edit::EditArgs),
    /// Stream a recorded session to a daemon (caricd) over Caric.Draw, in
    /// real time or as fast as possible; print each answer's round trip and
    /// write the results.
    Replay(replay::ReplayArgs),
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Fit(args) => fit::run(&args),
        Command::Edit(args) => edit::run(&args),
        Command::Replay(args) => replay::run(&args),
    }
}
