//! The pieces of a run that `openptv.distributed` spreads over the workers of a Dask
//! cluster, as small calls on an experiment folder (the library's pipeline stages, no
//! algorithm here):
//! * liboptv method: the sequence step of a few frames ([`sequence_stage`], files written
//!   atomically under a staging root) on the workers, then tracking forward and backward
//!   in one place ([`track_stage`]) into the output folder;
//! * dense methods: the setup measured once over the whole range ([`dense_setup`], a
//!   JSON text handed to every chunk), STB per chunk ([`run_dense_chunk`], the chunk's
//!   tracks written as a JSON file), the chunks stitched and STB's files written
//!   ([`write_stitched`]); IPR per chunk of frames ([`run_ipr_frames`]);
//! * the output folder's lock ([`OutputLock`]), held by the process that drives the run.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::Experiment;
use openptv::pipeline::dense::{
    dense_setup, read_stb_chunk, run_dense_chunk, run_ipr_frames, write_stb_chunk, write_stitched,
    ChunkFile, DenseConfig, DenseMethod,
};
use openptv::pipeline::lock::OutputLock;
use openptv::pipeline::run::{sequence_stage, track_stage, PipelineOptions};
use openptv::stb::stitch::StitchOptions;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::to_py;
use crate::dense::dense_options;

fn load(exp_dir: &Path) -> PyResult<Experiment> {
    Experiment::load(exp_dir).map_err(to_py)
}

fn check_range(first: i32, last: i32) -> PyResult<()> {
    if last < first {
        return Err(PyValueError::new_err(format!(
            "last frame {last} is before first frame {first}"
        )));
    }
    Ok(())
}

/// Per frame (frame, targets per camera, 3D points).
type FrameCounts = Vec<(i32, Vec<usize>, usize)>;

/// `openptv run`'s sequence step (detection, correspondences, 3D positions, liboptv's
/// defaults) of frames `first..=last`, writing `_targets` (next to the image names) and
/// `res/rt_is.N` under `out_root`, each file atomically. Returns per frame (frame,
/// targets per camera, points).
#[pyfunction]
fn pipeline_sequence(
    py: Python<'_>,
    exp_dir: PathBuf,
    first: i32,
    last: i32,
    out_root: PathBuf,
) -> PyResult<FrameCounts> {
    check_range(first, last)?;
    let exp = load(&exp_dir)?;
    let opts = PipelineOptions::default();
    let (frames, _) = py
        .allow_threads(|| {
            sequence_stage(
                &exp,
                first,
                last,
                &out_root,
                &opts.detect,
                &opts.sequence,
                &|_, _| {},
            )
        })
        .map_err(to_py)?;
    Ok(frames
        .into_iter()
        .map(|f| (f.frame, f.targets, f.points))
        .collect())
}

/// `openptv run`'s tracking forward and (unless `backward` is false) backward of
/// `first..=last` on the sequence step's files under `in_root`, writing what `openptv
/// run` writes under `out_root`. Returns (forward steps, backward steps).
#[pyfunction]
#[pyo3(signature = (exp_dir, first, last, in_root, out_root, backward=true))]
fn pipeline_track(
    py: Python<'_>,
    exp_dir: PathBuf,
    first: i32,
    last: i32,
    in_root: PathBuf,
    out_root: PathBuf,
    backward: bool,
) -> PyResult<(usize, usize)> {
    check_range(first, last)?;
    let exp = load(&exp_dir)?;
    let opts = PipelineOptions {
        skip_backward: !backward,
        ..PipelineOptions::default()
    };
    let (fw, bw) = py
        .allow_threads(|| track_stage(&exp, first, last, &in_root, &out_root, &opts))
        .map_err(to_py)?;
    Ok((fw.steps.len(), bw.map_or(0, |b| b.steps.len())))
}

fn method_of(method: &str) -> PyResult<DenseMethod> {
    match method {
        "stb" => Ok(DenseMethod::Stb),
        "ipr" => Ok(DenseMethod::Ipr),
        m => Err(PyValueError::new_err(format!(
            "method must be 'stb' or 'ipr', not {m:?}"
        ))),
    }
}

/// The setup of a dense run over `first..=last` (`run_dense`'s measurements: image model,
/// volume self-calibration, STB's search radius), the refined calibrations written to
/// `out/vsc/` when used. Returns a dict: `config` (JSON text for [`dense_chunk_run`]),
/// `sigma_px`, `thresholds`, `search_px`, `self_calibrated`, `mm_per_px`.
#[pyfunction]
#[pyo3(signature = (exp_dir, method, first, last, out, sigma=None, threshold=None, search_px=None, passes=None, self_calibrate=true))]
#[allow(clippy::too_many_arguments)]
fn dense_setup_run<'py>(
    py: Python<'py>,
    exp_dir: PathBuf,
    method: &str,
    first: i32,
    last: i32,
    out: PathBuf,
    sigma: Option<f64>,
    threshold: Option<f32>,
    search_px: Option<f64>,
    passes: Option<usize>,
    self_calibrate: bool,
) -> PyResult<Bound<'py, PyDict>> {
    check_range(first, last)?;
    let opts = dense_options(
        method_of(method)?,
        sigma,
        threshold,
        search_px,
        passes,
        self_calibrate,
    );
    let exp = load(&exp_dir)?;
    let (setup, cfg) = py
        .allow_threads(|| dense_setup(&exp, first, last, &out, &opts))
        .map_err(to_py)?;
    let text = serde_json::to_string(&cfg)
        .map_err(|e| PyValueError::new_err(format!("cannot encode the setup: {e}")))?;
    let d = PyDict::new(py);
    d.set_item("config", text)?;
    d.set_item("sigma_px", setup.sigma_px)?;
    d.set_item("thresholds", setup.thresholds)?;
    d.set_item("search_px", setup.search_px)?;
    d.set_item("self_calibrated", setup.vsc_used)?;
    d.set_item("mm_per_px", setup.mm_per_px)?;
    Ok(d)
}

fn config_from(text: &str) -> PyResult<DenseConfig> {
    serde_json::from_str(text)
        .map_err(|e| PyValueError::new_err(format!("not a dense setup ({e})")))
}

/// One chunk `first..=last` of a dense run with the setup `config` ([`dense_setup_run`]'s):
/// STB's tracks written to the chunk file `out` (atomically), or IPR's `rt_is.N` into the
/// folder `out`. Returns a dict: `tracks` (STB), `rows` (IPR, per frame), `seconds`.
#[pyfunction]
#[pyo3(signature = (exp_dir, method, config, first, last, out, passes=None))]
#[allow(clippy::too_many_arguments)]
fn dense_chunk_run<'py>(
    py: Python<'py>,
    exp_dir: PathBuf,
    method: &str,
    config: &str,
    first: i32,
    last: i32,
    out: PathBuf,
    passes: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    check_range(first, last)?;
    let method = method_of(method)?;
    // The measured settings are in `config`; the method's own parameters here.
    let opts = dense_options(method, None, None, None, passes, true);
    let cfg = config_from(config)?;
    let exp = load(&exp_dir)?;
    let t0 = std::time::Instant::now();
    let d = PyDict::new(py);
    match method {
        DenseMethod::Stb => {
            let tracks = py
                .allow_threads(|| -> openptv::Result<usize> {
                    let result = run_dense_chunk(&exp, first, last, &opts, &cfg, &|_| {})?;
                    let n = result.tracks.len();
                    write_stb_chunk(
                        &out,
                        ChunkFile {
                            first,
                            last,
                            result,
                        },
                    )?;
                    Ok(n)
                })
                .map_err(to_py)?;
            d.set_item("tracks", tracks)?;
        }
        DenseMethod::Ipr => {
            let rows = py
                .allow_threads(|| run_ipr_frames(&exp, first, last, &out, &opts, &cfg, &|_| {}))
                .map_err(to_py)?;
            d.set_item("rows", rows)?;
        }
    }
    d.set_item("seconds", t0.elapsed().as_secs_f64())?;
    Ok(d)
}

/// Stitches STB chunk files (`chunks`, [`dense_chunk_run`]'s) covering `first..=last` into
/// one set of tracks and writes STB's result files into `out`. `tol_mm`: largest distance
/// of one particle's positions in the two chunks; `end_margin`: frames of a chunk after
/// its cut; `min_len`: shortest track kept. Returns a dict: `rows` (per frame),
/// `tracks`, `cuts` (per cut: frame, tracks alive before, alive after, joined).
#[pyfunction]
#[pyo3(signature = (out, first, last, ncams, chunks, tol_mm, end_margin=1, min_len=4))]
#[allow(clippy::too_many_arguments)]
fn dense_stitch<'py>(
    py: Python<'py>,
    out: PathBuf,
    first: i32,
    last: i32,
    ncams: usize,
    chunks: Vec<PathBuf>,
    tol_mm: f64,
    end_margin: usize,
    min_len: usize,
) -> PyResult<Bound<'py, PyDict>> {
    check_range(first, last)?;
    let opts = StitchOptions {
        tol_mm,
        end_margin,
        min_len,
    };
    let (rows, tracks, cuts) = py
        .allow_threads(|| -> openptv::Result<_> {
            let files: Vec<ChunkFile> = chunks
                .iter()
                .map(|p| read_stb_chunk(p))
                .collect::<openptv::Result<_>>()?;
            write_stitched(&out, first, last, ncams, &files, &opts)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("rows", rows)?;
    d.set_item("tracks", tracks)?;
    let cuts: Vec<(i32, usize, usize, usize)> = cuts
        .iter()
        .map(|c| {
            (
                first + c.frame as i32,
                c.alive_before,
                c.alive_after,
                c.joined,
            )
        })
        .collect();
    d.set_item("cuts", cuts)?;
    Ok(d)
}

/// The output folder's lock (`pipeline::lock::OutputLock`): one writer per folder. Held
/// until [`FolderLock::release`] or the object is collected.
#[pyclass(module = "openptv._openptv")]
struct FolderLock {
    lock: Option<OutputLock>,
}

#[pymethods]
impl FolderLock {
    /// Locks `folder` (created if missing) for this process running `command`; raises
    /// `FileError` naming the holder when another process holds it.
    #[new]
    fn new(folder: PathBuf, command: &str) -> PyResult<Self> {
        let lock = OutputLock::acquire(&folder, command).map_err(to_py)?;
        Ok(FolderLock { lock: Some(lock) })
    }

    /// Releases the lock (idempotent).
    fn release(&mut self) {
        self.lock = None;
    }

    /// Whether the lock is still held.
    #[getter]
    fn held(&self) -> bool {
        self.lock.is_some()
    }
}

/// Adds the distributed-run functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(pipeline_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline_track, m)?)?;
    m.add_function(wrap_pyfunction!(dense_setup_run, m)?)?;
    m.add_function(wrap_pyfunction!(dense_chunk_run, m)?)?;
    m.add_function(wrap_pyfunction!(dense_stitch, m)?)?;
    m.add_class::<FolderLock>()?;
    Ok(())
}
