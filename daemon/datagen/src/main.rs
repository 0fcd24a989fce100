//! caric-datagen: makes the data files the pipeline and its networks learn
//! from, reproducibly, from the real photos at hand.
//!
//! `caric-datagen average-face PHOTO... --out models/average_face.json`
//! `caric-datagen caricnet PHOTO... --out DIR --samples N --seed S [--view front|side|both] [--variants K]`
//! `caric-datagen detailnet PHOTO... --out DIR [--levels L] [--patches K] [--seed S]`

mod average_face;
mod caricnet;
mod detailnet;
mod evaluate;
mod neutral_faces;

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
    /// The average face: every face fitted in the photos, neutral, and its
    /// mirror image, in the canonical frame, averaged.
    AverageFace(average_face::Args),
    /// Held-out vertex error and λ-map MSE of caricNet and of naiveDeform.
    Evaluate(evaluate::Args),
    /// caricNet's synthetic training set (§4.2): random λ fields on fitted,
    /// mirrored and varied faces, their exaggerated meshes' sketches, as
    /// float16 NPY maps (models/caricnet/DATA.md).
    Caricnet(caricnet::Args),
    /// detailNet's training pairs (§5 "Dataset"): blurry and sharp renders of
    /// exaggerated faces, random patches as float16 NPY (models/detailnet/DATA.md).
    Detailnet(detailnet::Args),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::AverageFace(args) => average_face::run(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Caricnet(args) => caricnet::run(&args),
        Command::Detailnet(args) => detailnet::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("caric-datagen: {msg}");
            ExitCode::from(1)
        }
    }
}
