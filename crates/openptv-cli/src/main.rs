//! `openptv`: the command line of openptv-rs. Thin: parses flags, reads files through the
//! core library's `formats`, calls the core's pipeline functions, reports.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod calibrate;
mod detect;
mod info;
mod run;
mod score;
mod sequence;
mod synth;
mod track;

/// 3D particle tracking velocimetry (liboptv-compatible).
#[derive(Debug, Parser)]
#[command(name = "openptv", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the cameras, image size and frame range of an experiment folder.
    Info(info::Args),
    /// Calibrate cameras from a target plate (liboptv's sortgrid + orient, or --robust).
    Calibrate(calibrate::Args),
    /// Highpass + particle detection; writes liboptv `_targets` files.
    Detect(detect::Args),
    /// Detection, correspondences and 3D positions; writes `_targets` and `res/rt_is.*`.
    Sequence(sequence::Args),
    /// The whole pipeline: detection, correspondences, 3D, tracking forward and backward.
    Run(run::Args),
    /// Track particles forward (or backward) through the sequence step's results.
    Track(track::Args),
    /// Write a synthetic experiment (images, calibration, parameters, ground truth).
    Synth(synth::Args),
    /// Score results (rt_is, ptv_is) against a synthetic experiment's ground truth.
    Score(score::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(a) => info::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Sequence(a) => sequence::run(a),
        Command::Track(a) => track::run(a),
        Command::Run(a) => run::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Score(a) => score::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
