//! `openptv`: the command line of openptv-rs. Thin: parses flags, reads files through the
//! core library's `formats`, calls the core's pipeline functions, reports.
//!
//! Exit codes: 0 success, 1 runtime error, 2 usage error, 3 bad input files (see `exit.rs`
//! and docs/cli.md).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod calibrate;
mod check;
mod convert;
mod ctx;
mod detect;
mod exit;
mod export;
mod gui;
mod info;
mod ipr;
mod memory;
mod plot;
mod postprocess;
mod progress;
mod run;
mod score;
mod sequence;
mod stb;
mod synth;
mod track;

/// 3D particle tracking velocimetry (liboptv-compatible).
#[derive(Debug, Parser)]
#[command(name = "openptv", version, about, long_about = None)]
struct Cli {
    #[command(flatten)]
    global: ctx::GlobalArgs,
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
    /// Per-frame Iterative Particle Reconstruction (dense seeding): rt_is files.
    Ipr(ipr::Args),
    /// Shake-The-Box tracking over an image sequence (dense seeding): rt_is, ptv_is, trajectories.
    Stb(stb::Args),
    /// Score results (rt_is, ptv_is) against a synthetic experiment's ground truth.
    Score(score::Args),
    /// Export trajectories (from ptv_is) with velocities: CSV table, VTK polylines, ParaView files.
    Export(export::Args),
    /// Filtered trajectories (moving polynomial fit), validation flags, velocity gradients, grid statistics.
    Postprocess(postprocess::Args),
    /// Plots as PNG and SVG: trajectories coloured by speed, velocity/acceleration PDFs, counts per frame.
    Plot(plot::Args),
    /// Local browser GUI: images and targets, 3D trajectories, counts, run, downloads.
    Gui(gui::Args),
    /// Validate an experiment folder and list every problem found.
    Check(check::Args),
    /// Convert a parameter set between legacy .par files and PyPTV 0.4's YAML.
    Convert(convert::Args),
}

/// A closed stdout (`openptv ... | head`) ends the program quietly, as ripgrep does, instead
/// of `println!`'s panic.
fn quiet_broken_pipe() {
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            std::process::exit(exit::OK.into());
        }
        default_hook(info);
    }));
}

fn main() -> ExitCode {
    quiet_broken_pipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() {
                exit::USAGE
            } else {
                exit::OK
            });
        }
    };
    // Before ctx::init starts rayon's threads.
    if matches!(cli.command, Command::Track(_)) {
        memory::tune_for_tracking();
    }
    if let Err(e) = ctx::init(cli.global) {
        eprintln!("error: {e:#}");
        return ExitCode::from(exit::USAGE);
    }
    exit::report(match cli.command {
        Command::Info(a) => info::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Sequence(a) => sequence::run(a),
        Command::Track(a) => track::run(a),
        Command::Run(a) => run::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Score(a) => score::run(a),
        Command::Ipr(a) => ipr::run(a),
        Command::Stb(a) => stb::run(a),
        Command::Export(a) => export::run(a),
        Command::Postprocess(a) => postprocess::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Gui(a) => gui::run(a),
        Command::Check(a) => check::run(a),
        Command::Convert(a) => convert::run(a),
    })
}
