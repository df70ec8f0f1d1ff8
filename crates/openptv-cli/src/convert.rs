//! `openptv convert EXP_DIR --to yaml|par [--out PATH]`: legacy `.par` folder <-> PyPTV 0.4
//! YAML, lossless both ways. Inputs are never modified; the output is written atomically
//! (a YAML file through a temp file + rename, a `.par` folder built in a temp folder and
//! renamed into place) and read back and compared before it is put in place.

use std::path::{Path, PathBuf};

use anyhow::Context;
use openptv::formats::parameter_set::{ParameterSet, EXTRA_FILE, OPTIONAL_FILES};
use openptv::formats::yaml;

use crate::ctx;
use crate::exit::{BadInput, OutputFailed, Usage};

/// Output format of `convert`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One PyPTV 0.4 YAML file (`parameters_<Run>.yaml`).
    Yaml,
    /// A folder of legacy `.par` files (`parameters<Run>/`).
    Par,
}

/// Arguments of `openptv convert`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder. The source is --params, else `parameters/` (for --to yaml) or the
    /// only `parameters_*.yaml` of the folder (for --to par).
    pub exp_dir: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    pub to: Format,
    /// Output file (yaml) or folder (par) [default: PyPTV's name in EXP_DIR:
    /// `parameters/` <-> `parameters_Run1.yaml`, `parametersX/` <-> `parameters_X.yaml`].
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Replace an existing output (never one of the inputs).
    #[arg(long)]
    pub force: bool,
}

/// PyPTV's run name of a parameter source: `parameters` -> `Run1`, `parametersRun2` ->
/// `Run2`, `parameters_Run1.yaml` -> `Run1`.
fn run_name(source: &Path) -> Option<String> {
    let stem = source.file_stem()?.to_str()?;
    let rest = stem.strip_prefix("parameters")?;
    let rest = rest.strip_prefix('_').unwrap_or(rest);
    Some(if rest.is_empty() {
        "Run1".into()
    } else {
        rest.into()
    })
}

fn default_source(exp_dir: &Path, to: Format) -> anyhow::Result<PathBuf> {
    if ctx::global().params.is_some() {
        return Ok(ctx::params_source(exp_dir));
    }
    match to {
        Format::Yaml => Ok(exp_dir.join("parameters")),
        Format::Par => {
            let mut found: Vec<PathBuf> = std::fs::read_dir(exp_dir)
                .with_context(|| format!("{}: cannot list the folder", exp_dir.display()))
                .map_err(|e| e.context(BadInput("experiment folder not readable".into())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && p.file_name()
                            .and_then(|n| n.to_str())
                            .is_some_and(|n| n.starts_with("parameters_") && n.ends_with(".yaml"))
                })
                .collect();
            found.sort();
            match found.len() {
                1 => Ok(found.remove(0)),
                0 => Err(Usage(format!(
                    "{}: no parameters_*.yaml; give one with --params FILE.yaml",
                    exp_dir.display()
                ))
                .into()),
                _ => Err(Usage(format!(
                    "{}: several YAML parameter sets ({}); choose one with --params",
                    exp_dir.display(),
                    found
                        .iter()
                        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
                .into()),
            }
        }
    }
}

fn default_out(exp_dir: &Path, source: &Path, to: Format) -> anyhow::Result<PathBuf> {
    let name = run_name(source).ok_or_else(|| {
        Usage(format!(
            "cannot derive an output name from {}; give --out",
            source.display()
        ))
    })?;
    Ok(match to {
        Format::Yaml => exp_dir.join(format!("parameters_{name}.yaml")),
        Format::Par if name == "Run1" && !exp_dir.join("parameters").exists() => {
            exp_dir.join("parameters")
        }
        Format::Par => exp_dir.join(format!("parameters{name}")),
    })
}

fn same_path(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

fn output_error(e: impl Into<anyhow::Error>, out: &Path) -> anyhow::Error {
    e.into()
        .context(OutputFailed(format!("cannot write {}", out.display())))
}

/// Runs `openptv convert`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let source = default_source(&args.exp_dir, args.to)?;
    let ps = ParameterSet::load(&source)?;
    let out = match &args.out {
        Some(o) => o.clone(),
        None => default_out(&args.exp_dir, &source, args.to)?,
    };
    if same_path(&out, &source) {
        return Err(Usage(format!(
            "{} is the input; the output must be another path",
            out.display()
        ))
        .into());
    }
    if out.exists() && !args.force {
        return Err(Usage(format!(
            "{} exists; use --force to replace it, or --out PATH",
            out.display()
        ))
        .into());
    }
    match args.to {
        Format::Yaml => write_yaml(&ps, &out)?,
        Format::Par => write_par(&ps, &out)?,
    }
    ctx::say(format!(
        "wrote {} (from {})",
        out.display(),
        source.display()
    ));
    Ok(())
}

fn write_yaml(ps: &ParameterSet, out: &Path) -> anyhow::Result<()> {
    let text = ps.to_yaml()?;
    let back = yaml::parse_yaml(out, &text)?;
    anyhow::ensure!(
        &back == ps,
        "internal error: the YAML written does not read back to the same values"
    );
    if out.is_dir() {
        return Err(output_error(anyhow::anyhow!("is a folder"), out));
    }
    openptv::formats::atomic::write_atomic(out, text.as_bytes()).map_err(|e| output_error(e, out))
}

fn write_par(ps: &ParameterSet, out: &Path) -> anyhow::Result<()> {
    if out.exists() {
        if !out.is_dir() {
            return Err(output_error(
                anyhow::anyhow!("exists and is not a folder"),
                out,
            ));
        }
        // --force into an existing folder: each file atomically, others left untouched; a
        // parameter file the new set lacks would change its meaning, so it is refused.
        let names: Vec<&str> = ps.par_files()?.iter().map(|(n, _)| *n).collect();
        let stale: Vec<&str> = OPTIONAL_FILES
            .iter()
            .copied()
            .chain([EXTRA_FILE])
            .filter(|f| !names.contains(f) && out.join(f).exists())
            .collect();
        if !stale.is_empty() {
            return Err(Usage(format!(
                "{} holds {} that the converted set does not have; remove them or choose another --out",
                out.display(),
                stale.join(", ")
            ))
            .into());
        }
        ps.save_dir(out).map_err(|e| output_error(e, out))?;
        verify_dir(ps, out)?;
        return Ok(());
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| output_error(e, out))?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "parameters".into());
    let tmp = parent.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| -> anyhow::Result<()> {
        ps.save_dir(&tmp).map_err(|e| output_error(e, out))?;
        verify_dir(ps, &tmp)?;
        std::fs::rename(&tmp, out).map_err(|e| output_error(e, out))?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

fn verify_dir(ps: &ParameterSet, dir: &Path) -> anyhow::Result<()> {
    let back = ParameterSet::load_dir(dir)?;
    anyhow::ensure!(
        &back == ps,
        "internal error: the .par files written do not read back to the same values"
    );
    Ok(())
}
