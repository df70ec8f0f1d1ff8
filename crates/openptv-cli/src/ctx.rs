//! The global flags (`--quiet`, `--progress`, `--jobs`, `--params`), set once by `main` and
//! read by every subcommand, so subcommands keep a plain `run(args)` signature.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use openptv::formats::experiment::Experiment;
use openptv::pipeline::lock::OutputLock;

use crate::progress::ProgressMode;

/// Flags accepted by every subcommand.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct GlobalArgs {
    /// Print only errors (no progress bars, no summaries).
    #[arg(long, short, global = true, help_heading = "Global options")]
    pub quiet: bool,
    /// Progress report on stderr.
    #[arg(long, value_enum, global = true, help_heading = "Global options", default_value_t = ProgressMode::Bar)]
    pub progress: ProgressMode,
    /// Worker threads (0: one per core).
    #[arg(
        long,
        short,
        global = true,
        help_heading = "Global options",
        default_value_t = 0,
        value_name = "N"
    )]
    pub jobs: usize,
    /// Parameter set: a folder of .par files (PyPTV's parametersRun1, ...) or a PyPTV 0.4
    /// YAML file [default: EXP_DIR/parameters]. A relative path is looked up in the current
    /// folder, then in EXP_DIR.
    #[arg(
        long,
        global = true,
        help_heading = "Global options",
        value_name = "DIR|FILE.yaml"
    )]
    pub params: Option<PathBuf>,
    /// Image splitter: each image holds four views of ptv.par's imx x imy (one camera
    /// behind a four-view splitter), cut as PyPTV does (cameras 1..4: top-left, top-right,
    /// bottom-right, bottom-left) from camera 1's image names; the calibration views from
    /// cal_ori.par's first calibration image. A YAML parameter set says so itself
    /// (ptv.splitter, cal_ori.cal_splitter).
    #[arg(long, global = true, help_heading = "Global options")]
    pub splitter: bool,
}

static GLOBAL: OnceLock<GlobalArgs> = OnceLock::new();

/// Locks the output folder `dir` for this command ([`OutputLock`]: the lock file names
/// this process and its command line), before anything is written there. Another run
/// holding it makes this fail at once (exit code 1) with an error naming the folder and
/// that run's pid, command and start time.
pub fn lock_output(dir: &Path) -> anyhow::Result<OutputLock> {
    let command = std::iter::once("openptv".to_string())
        .chain(
            std::env::args_os()
                .skip(1)
                .map(|a| a.to_string_lossy().into_owned()),
        )
        .collect::<Vec<_>>()
        .join(" ");
    Ok(OutputLock::acquire(dir, &command)?)
}

/// Stores the global flags and sets up rayon's global thread pool (`--jobs`).
pub fn init(g: GlobalArgs) -> anyhow::Result<()> {
    if g.jobs > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(g.jobs)
            .build_global()
            .map_err(|e| anyhow::anyhow!("cannot start {} worker threads: {e}", g.jobs))?;
    }
    let _ = GLOBAL.set(g);
    Ok(())
}

/// The global flags (defaults before [`init`]).
pub fn global() -> &'static GlobalArgs {
    GLOBAL.get_or_init(GlobalArgs::default)
}

/// Prints a line on stdout unless `--quiet`.
pub fn say(msg: impl std::fmt::Display) {
    if !global().quiet {
        println!("{msg}");
    }
}

/// The parameter source of `exp_dir`: `--params` (relative to the current folder, else to
/// `exp_dir`) or `exp_dir/parameters`.
pub fn params_source(exp_dir: &Path) -> PathBuf {
    match &global().params {
        Some(p) if p.is_absolute() || p.exists() => p.clone(),
        Some(p) if exp_dir.join(p).exists() => exp_dir.join(p),
        Some(p) => p.clone(),
        None => exp_dir.join("parameters"),
    }
}

/// Loads the experiment in `exp_dir` with the parameter source of the global flags.
/// Its warnings (what liboptv goes on past, e.g. a missing `.addpar`) are shown by [`warn`].
pub fn load_experiment(exp_dir: &Path) -> anyhow::Result<Experiment> {
    let mut exp = Experiment::load_with_params(exp_dir, &params_source(exp_dir))?;
    if global().splitter {
        exp.splitter = true;
        exp.cal_splitter = true;
    }
    for w in &exp.warnings {
        warn(w);
    }
    Ok(exp)
}

/// Shows a warning on stderr unless `--quiet`: a `warning: ...` line, or with
/// `--progress json` a JSON line `{"warning":"..."}` (stderr then holds JSON lines only).
pub fn warn(msg: impl std::fmt::Display) {
    let g = global();
    if g.progress == crate::progress::ProgressMode::Json {
        eprintln!("{}", warning_json(&msg.to_string()));
    } else if !g.quiet {
        eprintln!("warning: {msg}");
    }
}

/// The JSON line of a warning: `{"warning":"..."}`.
pub fn warning_json(msg: &str) -> String {
    serde_json::json!({ "warning": msg }).to_string()
}

/// The `--first`/`--last` flags of the subcommands that walk the frame sequence.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct FrameRange {
    /// First frame [default: sequence.par's first].
    #[arg(long, value_name = "N")]
    pub first: Option<i32>,
    /// Last frame, inclusive [default: sequence.par's last].
    #[arg(long, value_name = "N")]
    pub last: Option<i32>,
}

impl FrameRange {
    /// The frames to process: the flags, else `sequence.par`'s first/last (read from
    /// `source`, the parameter folder or YAML file, named in the error). A reversed range
    /// is a usage error when both ends come from the flags, else bad input naming the file.
    pub fn resolve(
        &self,
        seq: &openptv::params::SequenceParams,
        source: &Path,
    ) -> anyhow::Result<(i32, i32)> {
        self.resolve_with(source, || Ok((seq.first, seq.last)))
    }

    /// [`FrameRange::resolve`] for a caller that has not read `sequence.par`: `load` gives
    /// its (first, last) and is called only when a flag is missing.
    pub fn resolve_with(
        &self,
        source: &Path,
        load: impl FnOnce() -> anyhow::Result<(i32, i32)>,
    ) -> anyhow::Result<(i32, i32)> {
        let (first, last) = match (self.first, self.last) {
            (Some(first), Some(last)) => (first, last),
            _ => {
                let (f, l) = load()?;
                (self.first.unwrap_or(f), self.last.unwrap_or(l))
            }
        };
        if last >= first {
            return Ok((first, last));
        }
        let from = |flag: Option<i32>, name: &str| match flag {
            Some(_) => format!("--{name} {}", if name == "first" { first } else { last }),
            None => format!(
                "{name} frame {} of {}",
                if name == "first" { first } else { last },
                sequence_par_name(source)
            ),
        };
        let msg = format!(
            "empty frame range: {} is after {}",
            from(self.first, "first"),
            from(self.last, "last")
        );
        Err(match (self.first, self.last) {
            (Some(_), Some(_)) => crate::exit::Usage(msg).into(),
            _ => crate::exit::BadInput(msg).into(),
        })
    }
}

/// Where `sequence.par`'s values of a parameter source live, for messages.
fn sequence_par_name(source: &Path) -> String {
    if source.is_file() {
        source.display().to_string()
    } else {
        source.join("sequence.par").display().to_string()
    }
}
