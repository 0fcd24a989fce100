//! carictl: caricshop's command-line client.

mod edit;
mod fit;
mod obj;
mod report;
mod synthesis;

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
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Fit(args) => fit::run(&args),
        Command::Edit(args) => edit::run(&args),
    }
}
