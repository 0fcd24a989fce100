//! caric-datagen: makes the data files the pipeline and its networks learn
//! from, reproducibly, from the real photos at hand.
//!
//! `caric-datagen average-face PHOTO... --out models/average_face.json`

mod average_face;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "caric-datagen", version, about = "caricshop data generators")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The average face: every face fitted in the photos, and its mirror
    /// image, in the canonical frame, averaged.
    AverageFace(average_face::Args),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::AverageFace(args) => average_face::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("caric-datagen: {msg}");
            ExitCode::from(1)
        }
    }
}
