//! # openptv-gui: the local browser GUI of openptv-rs
//!
//! `openptv gui EXP_DIR` starts this HTTP server on 127.0.0.1 (another address only with
//! `--host`) and the user opens the printed address, which holds the token
//! (`http://127.0.0.1:PORT/?token=T`), in a browser. The page (`index.html`, plain JavaScript,
//! no network access needed) shows each camera's image of a frame with its detected
//! targets, the 3D trajectories, per-frame counts, runs the whole pipeline with a progress
//! bar and downloads the trajectory exports. Like the CLI it is a thin front end: every
//! answer comes from the `openptv` library (the same reading, detection, pipeline and
//! export functions), and nothing is written except by "Run", which writes what
//! `openptv run EXP_DIR [--out DIR]` writes ([`Gui::with_out_root`]), by the
//! Parameters workspace's "Save", which writes the experiment's parameter files through the
//! library's writers ([`params`]), and by the Calibration workspace's "Save", "Save clicks"
//! and "Restore" (`openptv::pipeline::calibrate`, the functions of `openptv calibrate`).
//!
//! The routing is a plain function, [`Gui::handle`] ([`Request`]: method, URL, headers) ->
//! [`Response`], so it is tested without a network; [`Server`] only moves requests and
//! responses.
//!
//! Every request must pass the rules of [`Access`] first (module `access`: a random
//! token, the served address in `Host`, the served origin in `Origin` of a POST), else it is
//! answered 403 and changes nothing. No route names a file: cameras are indices checked
//! against the experiment, frames are numbers, and the files read or written are the
//! experiment's own names (images, `_targets`, `res/`) under the experiment folder and the
//! results folder.
//!
//! HTTP API (GET unless noted; JSON unless noted; positions world mm, image positions
//! pixels):
//!
//! | route | answer |
//! |---|---|
//! | `/?token=T` | the page, with a cookie holding the token (later loads of `/` need no `?token=`) |
//! | `/api/experiment` | folder, cameras (positions), image size, frame range |
//! | `/api/image?cam=C&frame=F[&hp=1]` | PNG of camera C (0-based) at frame F, highpassed as the detection sees it with `hp=1` |
//! | `/api/targets?cam=C&frame=F` | the frame's `_targets` file, or a detection run on the image when there is none: `[x, y, n, sumg, tnr]` rows |
//! | `/api/targets?cam=C&frame=F&detect=1[&gvthres=G&discont=D&nnmin=..&nnmax=..&nxmin=..&nxmax=..&nymin=..&nymax=..&sumg_min=..]` | a detection run now, with `targ_rec.par`'s values overridden by the given ones (for tuning them; nothing is written) |
//! | `/api/points?frame=F` | `res/rt_is.F`: `[x, y, z, p1..pn]` rows |
//! | `/api/trajectories?first=F&last=L&min_len=N[&cam=C]` | trajectories from `res/ptv_is.*`; with `cam`, also each point projected into camera C (pixels, `px`) |
//! | `/api/epipolar?cam=C&x=X&y=Y[&n=N]` | the epipolar curves (pixels) of camera C's pixel point (X, Y) in every other camera |
//! | `/api/stats` | per frame: targets per camera, 3D points, links (null where a file is missing) |
//! | `POST /api/run?first=F&last=L` | starts the pipeline in the background (409 while one runs) |
//! | `/api/run` | the run's state: stage, done, total, message or error |
//! | `/api/params` | every parameter of the experiment's set (`.par` folder or PyPTV YAML), per file: id, value, kind, meaning, unit, range ([`params`]) |
//! | `POST /api/params` (JSON body: field id -> value) | checks every value; 400 with `fields` (id -> message) and nothing written when one is invalid, else writes the changed files in their format (atomically, old ones kept as `.bck`) and reloads the experiment (409 while a run is in progress) |
//! | `/api/export.csv`, `/api/export.vtk` (`first`, `last`, `min_len`) | the files of `openptv export` |
//! | `/api/calib` | the calibration workspace (module `calib`): body points, `orient.par` flags, sortgrid radius, per camera the calibration image, `.ori`, working calibration (16 values), `man_ori.par` rows and their point ids, saved clicks, `detect_plate.par` values, whether a `.bck` exists |
//! | `/api/calib/image?cam=C[&hp=1]` | PNG of camera C's calibration image (highpassed with `hp=1`) |
//! | `/api/calib/project?cam=C[&x0=..&y0=..&z0=..&omega=..&phi=..&kappa=..]` | the body projected (pixels, `[id, x, y]`) with the working calibration, the given values in place (nothing kept) |
//! | `POST /api/calib/detect?cam=C[&hp=0/1][&gvthres=..&discont=..&nnmin=..&nnmax=..&nxmin=..&nxmax=..&nymin=..&nymax=..&sumg_min=..]` | detection on the calibration image with `detect_plate.par`'s values, the given ones in place (kept for sortgrid; nothing written) |
//! | `POST /api/calib/clicks` (JSON `{"clicks": [[[x, y] x 4] per camera]}`) | writes `man_ori.dat` / YAML `man_ori_coordinates` (atomic, `.bck`) |
//! | `POST /api/calib/init?cam=C&method=raw/pose` (JSON `{"points": [[x, y] x 4]}`, default the saved clicks) | working calibration from liboptv's raw orientation, or the initial pose from the clicks (`pose_from_points`), and each click's distance from its projected point (px) |
//! | `POST /api/calib/ori?cam=C` (JSON name -> value, or `{"reset": true}`) | sets the working calibration |
//! | `POST /api/calib/sortgrid?cam=C` | liboptv's sortgrid with the working calibration: `[row, id, x, y]` per match |
//! | `POST /api/calib/orient?cam=C[&robust=1]` (JSON `{"flags": {"cc": bool, ..}}`, default `orient.par`) | sortgrid + orient: points used, RMS and sigma0 (px), each parameter with standard error and change, residual vectors; the working calibration becomes the result |
//! | `POST /api/calib/save?cam=C` | writes the working calibration (`.ori`/`.addpar`, `.bck` kept; residual SVG after an orientation) and reloads the experiment |
//! | `POST /api/calib/restore?cam=C` | the `.bck` files back in place (the replaced ones become the backups) |
//! | `POST /api/calib/dumbbell?fixed_cam=K` | dumbbell calibration (`openptv calibrate --dumbbell`) from the working calibrations and the sequence's `_targets`: every camera but K gets the result as its working calibration (nothing written) |

use std::collections::HashMap;
use std::io::Cursor;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, RwLock};

use openptv::epipolar::epipolar_curve;
use openptv::formats::experiment::Experiment;
use openptv::formats::export::{format_csv, format_vtk};
use openptv::formats::image::Image;
use openptv::formats::results::{parse_links, read_rt_is, result_name};
use openptv::formats::targets::read_targets;
use openptv::formats::tokens::read_text;
use openptv::image_processing::{highpass_pyptv, GreyImage};
use openptv::pipeline::dense::{run_dense, DenseMethod, DenseOptions, DenseProgress};
use openptv::pipeline::detect::{detect_in_image, targets_file, DetectOptions};
use openptv::pipeline::export::load_trajectories;
use openptv::pipeline::run::{run_pipeline, PipelineOptions, Progress};
use openptv::projection::point_to_pixel;
use openptv::trajectories::{Derivatives, Trajectory};
use serde_json::{json, Value};

mod access;
mod calib;
pub mod params;
pub use access::{Access, Request, Token};

/// Errors of the server itself (the routes answer errors as JSON instead).
#[derive(Debug, thiserror::Error)]
pub enum GuiError {
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {message}")]
    Bind {
        /// The address asked for.
        addr: String,
        /// Why.
        message: String,
    },
    /// A token given by the user is not usable.
    #[error("bad token: {0}")]
    Token(String),
    /// The operating system's random generator failed.
    #[error("no random token: {0}")]
    Random(String),
}

/// One HTTP answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// HTTP status code.
    pub status: u16,
    /// MIME type of the body.
    pub content_type: &'static str,
    /// Body bytes.
    pub body: Vec<u8>,
    /// A file name to download the body as (`Content-Disposition: attachment`).
    pub download: Option<String>,
    /// More headers (`Set-Cookie`).
    pub headers: Vec<(String, String)>,
}

impl Response {
    fn json(status: u16, v: &Value) -> Self {
        Response {
            status,
            content_type: "application/json",
            body: v.to_string().into_bytes(),
            download: None,
            headers: Vec::new(),
        }
    }

    fn error(status: u16, message: impl std::fmt::Display) -> Self {
        Self::json(status, &json!({ "error": message.to_string() }))
    }

    /// The body as JSON (tests and tools).
    pub fn body_json(&self) -> Option<Value> {
        serde_json::from_slice(&self.body).ok()
    }
}

/// The state of the background pipeline run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunState {
    /// A run is in progress.
    pub running: bool,
    /// Its current stage ("detect", "sequence", "track_forward", "track_backward").
    pub stage: String,
    /// Frames done of the stage.
    pub done: usize,
    /// Frames in the stage.
    pub total: usize,
    /// The summary of the last finished run.
    pub message: Option<String>,
    /// The error of the last failed run.
    pub error: Option<String>,
    /// Runs started since the GUI started (a client tells its run's end from an earlier
    /// one's by it: two runs may end with the same message).
    pub runs: u64,
}

/// The GUI's view of one experiment folder.
#[derive(Debug)]
pub struct Gui {
    exp: RwLock<Arc<Experiment>>,
    access: Access,
    out_root: PathBuf,
    res_dir: PathBuf,
    run: Arc<Mutex<RunState>>,
    /// Held while the parameters are written (one save at a time).
    saving: Mutex<()>,
    /// The calibration workspace's working state (module `calib`).
    calib: Mutex<calib::CalibState>,
}

/// The largest request body read (`POST /api/params`), bytes.
pub const MAX_BODY: usize = 1 << 20;

type Query = HashMap<String, String>;

/// The most frames one request may name (`first..last`).
const MAX_FRAMES: i64 = 1_000_000;

/// The paths [`Gui::handle`] answers (with other methods: 405).
const ROUTES: [&str; 13] = [
    "/",
    "/index.html",
    "/api/experiment",
    "/api/image",
    "/api/targets",
    "/api/points",
    "/api/trajectories",
    "/api/epipolar",
    "/api/stats",
    "/api/run",
    "/api/params",
    "/api/export.csv",
    "/api/export.vtk",
];

fn parse_query(q: &str) -> Query {
    q.split('&')
        .filter(|kv| !kv.is_empty())
        .map(|kv| match kv.split_once('=') {
            Some((k, v)) => (k.to_string(), v.to_string()),
            None => (kv.to_string(), String::new()),
        })
        .collect()
}

/// A query parameter as a number: `Ok(None)` when absent, an error answer when malformed.
fn num<T: std::str::FromStr>(q: &Query, key: &str) -> Result<Option<T>, Response> {
    match q.get(key) {
        None => Ok(None),
        Some(v) => v.parse().map(Some).map_err(|_| {
            Response::error(400, format!("query parameter {key}: not a number: {v:?}"))
        }),
    }
}

/// Detection parameters `t` (`targ_rec.par` or `detect_plate.par`) with the values the
/// query gives in their place: `gvthres` (camera `cam`'s, 0..65535) and the sizes and sums
/// (`discont`, `nnmin` .. `nymax`, `sumg_min`, each >= 0). A value out of range is a 400.
pub(crate) fn with_target_overrides(
    mut t: openptv::params::TargetParams,
    q: &Query,
    cam: usize,
) -> Result<openptv::params::TargetParams, Response> {
    if let Some(g) = num::<i32>(q, "gvthres")? {
        if !(0..=65535).contains(&g) {
            return Err(Response::error(
                400,
                format!("gvthres {g}: must be 0..65535"),
            ));
        }
        if let Some(slot) = t.gvthres.get_mut(cam) {
            *slot = g;
        }
    }
    for (key, field) in [
        ("discont", &mut t.discont),
        ("nnmin", &mut t.nnmin),
        ("nnmax", &mut t.nnmax),
        ("nxmin", &mut t.nxmin),
        ("nxmax", &mut t.nxmax),
        ("nymin", &mut t.nymin),
        ("nymax", &mut t.nymax),
        ("sumg_min", &mut t.sumg_min),
    ] {
        if let Some(v) = num::<i32>(q, key)? {
            if v < 0 {
                return Err(Response::error(400, format!("{key} {v}: must be >= 0")));
            }
            *field = v;
        }
    }
    Ok(t)
}

fn need<T: std::str::FromStr>(q: &Query, key: &str) -> Result<T, Response> {
    num(q, key)?.ok_or_else(|| Response::error(400, format!("missing query parameter {key}")))
}

/// An error of the parameter editor as an answer: invalid values 400 with `fields` (id ->
/// message), else as [`lib_error`].
fn params_error(e: params::ParamsError) -> Response {
    match e {
        params::ParamsError::Invalid(fields) => Response::json(
            400,
            &json!({
                "error": format!("{} invalid value(s); nothing written", fields.len()),
                "fields": fields,
            }),
        ),
        params::ParamsError::Library(e) => lib_error(e),
        params::ParamsError::Internal(m) => Response::error(500, m),
    }
}

/// An error of the library as an answer: missing files 404, bad input 422, else 500.
fn lib_error(e: openptv::Error) -> Response {
    let status = match &e {
        openptv::Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => 404,
        openptv::Error::Io { .. } => 500,
        _ => 422,
    };
    Response::error(status, e)
}

fn grey_u8(img: Image) -> GreyImage<u8> {
    match img {
        Image::U8(g) => g,
        other => other.into_u8_pyptv(),
    }
}

fn png(img: &GreyImage<u8>) -> Result<Vec<u8>, Response> {
    use image::ImageEncoder;
    let mut out = Cursor::new(Vec::new());
    image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::NoFilter,
    )
    .write_image(
        img.data(),
        img.width() as u32,
        img.height() as u32,
        image::ExtendedColorType::L8,
    )
    .map_err(|e| Response::error(500, format!("PNG encoding: {e}")))?;
    Ok(out.into_inner())
}

impl Gui {
    /// The GUI of `exp`, with its results (`_targets`, `res/`) in the experiment folder, as
    /// liboptv and `openptv run EXP_DIR` keep them, answering the requests that `access`
    /// allows.
    pub fn new(exp: Experiment, access: Access) -> Self {
        let root = exp.dir.clone();
        Self::with_out_root(exp, root, access)
    }

    /// The GUI of `exp` with its results under `out_root` (as `openptv run --out
    /// OUT_ROOT` writes them: `_targets` at the images' relative paths, `res/`): read from
    /// there, and written there by "Run". The experiment folder is then only read.
    pub fn with_out_root(exp: Experiment, out_root: PathBuf, access: Access) -> Self {
        let res_dir = out_root.join("res");
        Gui {
            exp: RwLock::new(Arc::new(exp)),
            access,
            out_root,
            res_dir,
            run: Arc::new(Mutex::new(RunState::default())),
            saving: Mutex::new(()),
            calib: Mutex::new(calib::CalibState::default()),
        }
    }

    /// The experiment shown (reloaded after the parameters are saved).
    pub fn experiment(&self) -> Arc<Experiment> {
        self.exp()
    }

    fn exp(&self) -> Arc<Experiment> {
        match self.exp.read() {
            Ok(e) => Arc::clone(&e),
            Err(poisoned) => Arc::clone(&poisoned.into_inner()),
        }
    }

    /// The access rules (token, address served).
    pub fn access(&self) -> &Access {
        &self.access
    }

    /// The state of the background run.
    pub fn run_state(&self) -> RunState {
        self.run.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Answers one request: 403 unless [`Access`] allows it, else its route's answer.
    pub fn handle(&self, req: &Request) -> Response {
        let (path, query) = req.url.split_once('?').unwrap_or((&req.url, ""));
        let q = parse_query(query);
        let page = matches!(path, "/" | "/index.html");
        let proof = match self.access.check(req, q.get("token").map(String::as_str)) {
            Ok(p) => p,
            Err(access::Refused(why)) if page => {
                return Response {
                    status: 403,
                    content_type: "text/plain; charset=utf-8",
                    body: format!("403 Forbidden: {why}\n").into_bytes(),
                    download: None,
                    headers: Vec::new(),
                }
            }
            Err(access::Refused(why)) => return Response::error(403, why),
        };
        let mut r = self.route(req, path, &q);
        if page && r.status == 200 && proof == access::Proof::Query {
            r.headers
                .push(("Set-Cookie".into(), self.access.set_cookie()));
        }
        r
    }

    fn route(&self, req: &Request, path: &str, q: &Query) -> Response {
        let method = req.method.as_str();
        if path.starts_with("/api/calib") {
            if let Some(r) = self.calib_route(req, path, q) {
                return r.unwrap_or_else(|e| e);
            }
        }
        let r = match (method, path) {
            ("GET", "/") | ("GET", "/index.html") => Ok(Response {
                status: 200,
                content_type: "text/html; charset=utf-8",
                body: include_str!("index.html").as_bytes().to_vec(),
                download: None,
                headers: Vec::new(),
            }),
            ("GET", "/api/experiment") => Ok(self.experiment_json()),
            ("GET", "/api/image") => self.image(q),
            ("GET", "/api/targets") => self.targets(q),
            ("GET", "/api/points") => self.points(q),
            ("GET", "/api/trajectories") => self.trajectories(q),
            ("GET", "/api/epipolar") => self.epipolar(q),
            ("GET", "/api/stats") => Ok(self.stats()),
            ("GET", "/api/run") => Ok(Response::json(200, &run_json(&self.run_state()))),
            ("POST", "/api/run") => self.start_run(q),
            ("GET", "/api/params") => params::describe(&self.params_source())
                .map(|v| Response::json(200, &v))
                .map_err(params_error),
            ("POST", "/api/params") => self.save_params(req),
            ("GET", "/api/export.csv") => self.export(q, false),
            ("GET", "/api/export.vtk") => self.export(q, true),
            (_, p) if ROUTES.contains(&p) => Err(Response::error(
                405,
                format!("{method} {p} is not supported"),
            )),
            (_, p) => Err(Response::error(404, format!("no page {p}"))),
        };
        r.unwrap_or_else(|e| e)
    }

    fn experiment_json(&self) -> Response {
        let e = self.exp();
        let cams: Vec<Value> = e
            .cals
            .iter()
            .enumerate()
            .map(|(k, c)| {
                json!({
                    "name": e.sequence.img_base_names.get(k),
                    "pos": [c.ext.x0, c.ext.y0, c.ext.z0],
                })
            })
            .collect();
        Response::json(
            200,
            &json!({
                "dir": e.dir.display().to_string(),
                "results": self.out_root.display().to_string(),
                "params": e.params_dir.display().to_string(),
                "num_cams": e.control.num_cams,
                "imx": e.control.imx,
                "imy": e.control.imy,
                "first": e.sequence.first,
                "last": e.sequence.last,
                "hp_flag": e.control.hp_flag,
                "cameras": cams,
                "volume": {
                    "x": [e.volume.x_lay[0], e.volume.x_lay[1]],
                    "zmin": [e.volume.zmin_lay[0], e.volume.zmin_lay[1]],
                    "zmax": [e.volume.zmax_lay[0], e.volume.zmax_lay[1]],
                },
            }),
        )
    }

    fn cam_frame(&self, q: &Query) -> Result<(usize, i32), Response> {
        let cam = self.camera(need(q, "cam")?)?;
        let frame: i32 = need(q, "frame")?;
        Ok((cam, frame))
    }

    fn read_image(&self, cam: usize, frame: i32) -> Result<Image, Response> {
        // The camera's image, or its view of an image splitter's image.
        self.exp().read_camera_image(cam, frame).map_err(lib_error)
    }

    fn image(&self, q: &Query) -> Result<Response, Response> {
        let (cam, frame) = self.cam_frame(q)?;
        let img = grey_u8(self.read_image(cam, frame)?);
        let img = if q.get("hp").is_some_and(|v| v == "1") {
            highpass_pyptv(&img, self.exp().control.chfield).map_err(lib_error)?
        } else {
            img
        };
        Ok(Response {
            status: 200,
            content_type: "image/png",
            body: png(&img)?,
            download: None,
            headers: Vec::new(),
        })
    }

    fn targets(&self, q: &Query) -> Result<Response, Response> {
        let (cam, frame) = self.cam_frame(q)?;
        let file = targets_file(&self.exp(), &self.out_root, cam, frame);
        let detect = q.get("detect").is_some_and(|v| v == "1");
        let tpar = self.tuned_targ_rec(q, cam)?;
        let (source, targets) = if file.exists() && !detect {
            ("file", read_targets(&file).map_err(lib_error)?)
        } else {
            let img = self.read_image(cam, frame)?;
            let opts = DetectOptions::default();
            let t = match &img {
                Image::U8(g) => detect_in_image(g, None, &self.exp().control, &tpar, cam, &opts),
                Image::U16(g) => detect_in_image(g, None, &self.exp().control, &tpar, cam, &opts),
            }
            .map_err(lib_error)?;
            ("detected", t)
        };
        let rows: Vec<Value> = targets
            .iter()
            .map(|t| json!([t.x, t.y, t.n, t.sumg, t.tnr]))
            .collect();
        Ok(Response::json(
            200,
            &json!({
                "source": source,
                "file": file.display().to_string(),
                "targets": rows,
                "targ_rec": {
                    "gvthres": tpar.gvthres[cam],
                    "discont": tpar.discont,
                    "nnmin": tpar.nnmin,
                    "nnmax": tpar.nnmax,
                    "nxmin": tpar.nxmin,
                    "nxmax": tpar.nxmax,
                    "nymin": tpar.nymin,
                    "nymax": tpar.nymax,
                    "sumg_min": tpar.sumg_min,
                },
            }),
        ))
    }

    /// `targ_rec.par` with the values the query overrides (`gvthres` for camera `cam`).
    fn tuned_targ_rec(
        &self,
        q: &Query,
        cam: usize,
    ) -> Result<openptv::params::TargetParams, Response> {
        with_target_overrides(self.exp().targets.clone(), q, cam)
    }

    fn points(&self, q: &Query) -> Result<Response, Response> {
        let frame: i32 = need(q, "frame")?;
        let path = self.res_dir.join(result_name("rt_is", frame));
        let recs = read_rt_is(&path).map_err(lib_error)?;
        let rows: Vec<Value> = recs
            .iter()
            .map(|r| {
                let mut v: Vec<Value> = r.pos.iter().map(|&x| json!(x)).collect();
                v.extend(r.p.iter().map(|&p| json!(p)));
                Value::Array(v)
            })
            .collect();
        Ok(Response::json(
            200,
            &json!({ "frame": frame, "points": rows }),
        ))
    }

    fn range(&self, q: &Query) -> Result<(i32, i32, usize), Response> {
        let first = num(q, "first")?.unwrap_or(self.exp().sequence.first);
        let last = num(q, "last")?.unwrap_or(self.exp().sequence.last);
        let min_len = num(q, "min_len")?.unwrap_or(2usize).max(1);
        if last < first {
            return Err(Response::error(
                400,
                format!("first {first} is after last {last}"),
            ));
        }
        if i64::from(last) - i64::from(first) >= MAX_FRAMES {
            return Err(Response::error(
                400,
                format!("frames {first}..{last}: at most {MAX_FRAMES} frames at a time"),
            ));
        }
        Ok((first, last, min_len))
    }

    fn load(&self, q: &Query) -> Result<(i32, i32, Vec<Trajectory>), Response> {
        let (first, last, min_len) = self.range(q)?;
        let t = load_trajectories(&self.res_dir, first, last, min_len).map_err(lib_error)?;
        Ok((first, last, t))
    }

    fn camera(&self, cam: usize) -> Result<usize, Response> {
        if cam >= self.exp().control.num_cams {
            return Err(Response::error(
                400,
                format!(
                    "camera {cam}: the experiment has cameras 0..{}",
                    self.exp().control.num_cams
                ),
            ));
        }
        Ok(cam)
    }

    fn epipolar(&self, q: &Query) -> Result<Response, Response> {
        let cam = self.camera(need(q, "cam")?)?;
        let (x, y): (f64, f64) = (need(q, "x")?, need(q, "y")?);
        let n = num(q, "n")?.unwrap_or(50usize).clamp(2, 1000);
        if !(x.is_finite() && y.is_finite()) {
            return Err(Response::error(
                400,
                "x and y must be finite pixel positions",
            ));
        }
        let exp = self.exp();
        let curves: Vec<Value> = (0..exp.control.num_cams)
            .filter(|&k| k != cam)
            .map(|k| {
                let pts = epipolar_curve(
                    (x, y),
                    &exp.cals[cam],
                    &exp.cals[k],
                    &exp.control,
                    &exp.volume,
                    n,
                );
                let pts: Vec<[f64; 2]> = pts.into_iter().map(|(a, b)| [a, b]).collect();
                json!({ "cam": k, "points": pts })
            })
            .collect();
        Ok(Response::json(
            200,
            &json!({ "cam": cam, "x": x, "y": y, "curves": curves }),
        ))
    }

    fn trajectories(&self, q: &Query) -> Result<Response, Response> {
        let cam: Option<usize> = num(q, "cam")?;
        if let Some(c) = cam {
            self.camera(c)?;
        }
        let (first, last, trajs) = self.load(q)?;
        let exp = self.exp();
        let list: Vec<Value> = trajs
            .iter()
            .map(|t| {
                let d = t.derivatives();
                let speed: Vec<f64> = d
                    .vel
                    .iter()
                    .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                    .collect();
                let mut v = json!({
                    "id": t.id,
                    "frames": t.points.iter().map(|p| p.frame).collect::<Vec<_>>(),
                    "pos": t.points.iter().map(|p| p.pos).collect::<Vec<_>>(),
                    "speed": speed,
                });
                if let Some(c) = cam {
                    let px: Vec<[f64; 2]> = t
                        .points
                        .iter()
                        .map(|p| {
                            let (x, y) = point_to_pixel(p.pos, &exp.cals[c], &exp.control);
                            [x, y]
                        })
                        .collect();
                    v["px"] = json!(px);
                }
                v
            })
            .collect();
        Ok(Response::json(
            200,
            &json!({ "first": first, "last": last, "trajectories": list }),
        ))
    }

    fn stats(&self) -> Response {
        let exp = self.exp();
        let (first, last) = (exp.sequence.first, exp.sequence.last);
        let mut frames = Vec::new();
        for frame in first..=last {
            let targets: Vec<Value> = (0..exp.control.num_cams)
                .map(|cam| {
                    let f = targets_file(&exp, &self.out_root, cam, frame);
                    read_targets(&f).map_or(Value::Null, |t| json!(t.len()))
                })
                .collect();
            let points = read_rt_is(&self.res_dir.join(result_name("rt_is", frame)))
                .map_or(Value::Null, |r| json!(r.len()));
            let ptv = self.res_dir.join(result_name("ptv_is", frame));
            let links = read_text(&ptv)
                .and_then(|t| parse_links(&ptv, &t, false))
                .map_or(Value::Null, |l| {
                    json!(l.iter().filter(|r| r.next >= 0).count())
                });
            frames.push(
                json!({ "frame": frame, "targets": targets, "points": points, "links": links }),
            );
        }
        Response::json(200, &json!({ "frames": frames }))
    }

    fn params_source(&self) -> params::Source {
        params::source_of(&self.exp().params_dir)
    }

    /// `POST /api/params` (body: JSON object, field id -> new value): validates, writes the
    /// changed files (with `.bck` backups) and reloads the experiment, or answers 400 with
    /// the message of each invalid field and writes nothing.
    fn save_params(&self, req: &Request) -> Result<Response, Response> {
        let json_body = req.single_header("Content-Type").is_some_and(|t| {
            t.split(';')
                .next()
                .is_some_and(|m| m.trim().eq_ignore_ascii_case("application/json"))
        });
        if !json_body {
            return Err(Response::error(415, "the body must be application/json"));
        }
        let changes: serde_json::Map<String, Value> = match serde_json::from_slice(&req.body) {
            Ok(Value::Object(m)) => m,
            _ => {
                return Err(Response::error(
                    400,
                    "the body must be a JSON object: field id -> new value",
                ))
            }
        };
        let _guard = self
            .saving
            .lock()
            .map_err(|_| Response::error(500, "save state lost"))?;
        if self.run_state().running {
            return Err(Response::error(
                409,
                "a run is in progress: save the parameters after it",
            ));
        }
        let exp = self.exp();
        let source = params::source_of(&exp.params_dir);
        let saved = params::apply(&source, &changes).map_err(params_error)?;
        if !saved.written.is_empty() {
            let mut fresh =
                Experiment::load_with_params(&exp.dir, &exp.params_dir).map_err(lib_error)?;
            if !exp.params_dir.is_file() {
                // A .par folder cannot say "splitter": keep what the command line said.
                fresh.splitter = exp.splitter;
                fresh.cal_splitter = exp.cal_splitter;
            }
            match self.exp.write() {
                Ok(mut e) => *e = Arc::new(fresh),
                Err(poisoned) => *poisoned.into_inner() = Arc::new(fresh),
            }
        }
        let names =
            |v: &[PathBuf]| -> Vec<String> { v.iter().map(|p| p.display().to_string()).collect() };
        Ok(Response::json(
            200,
            &json!({ "written": names(&saved.written), "backups": names(&saved.backups) }),
        ))
    }

    fn start_run(&self, q: &Query) -> Result<Response, Response> {
        let (first, last, _) = self.range(q)?;
        // `method`: liboptv's pipeline (default) or a dense method configured from the
        // experiment (`openptv run --method`), writing `res/` under the output root.
        let dense = match q.get("method").map(String::as_str) {
            None | Some("liboptv") => None,
            Some("stb") => Some(DenseMethod::Stb),
            Some("ipr") => Some(DenseMethod::Ipr),
            Some(m) => {
                return Err(Response::error(
                    400,
                    format!("method must be liboptv, stb or ipr, not {m:?}"),
                ))
            }
        };
        // Not while the parameters are being saved: the run takes the experiment as it is
        // now.
        let _saving = self
            .saving
            .lock()
            .map_err(|_| Response::error(500, "save state lost"))?;
        {
            let mut s = self
                .run
                .lock()
                .map_err(|_| Response::error(500, "run state lost"))?;
            if s.running {
                return Err(Response::error(409, "a run is already in progress"));
            }
            *s = RunState {
                running: true,
                stage: "starting".into(),
                runs: s.runs + 1,
                ..RunState::default()
            };
        }
        let exp = Experiment::clone(&self.exp());
        let out = self.out_root.clone();
        let state = Arc::clone(&self.run);
        std::thread::spawn(move || {
            // The output folder is locked for the run: a CLI run on it is refused
            // meanwhile, and this one is refused while another run holds it.
            let _lock =
                match openptv::pipeline::lock::OutputLock::acquire(&out, "openptv gui (Run)") {
                    Ok(lock) => lock,
                    Err(e) => {
                        if let Ok(mut s) = state.lock() {
                            s.running = false;
                            s.error = Some(e.to_string());
                            s.message = None;
                        }
                        return;
                    }
                };
            let report = |p: Progress| {
                if let Ok(mut s) = state.lock() {
                    s.stage = p.stage.to_string();
                    s.done = p.done;
                    s.total = p.total;
                }
            };
            let r = match dense {
                None => run_pipeline(
                    &exp,
                    Some(first),
                    Some(last),
                    &out,
                    &PipelineOptions::default(),
                    &report,
                )
                .map(|sum| {
                    let points: usize = sum.sequence.iter().map(|f| f.points).sum();
                    format!(
                        "frames {first}..{last}: {points} 3D points in {:.2} s",
                        sum.seconds
                    )
                }),
                Some(m) => run_dense(
                    &exp,
                    first,
                    last,
                    &out.join("res"),
                    &DenseOptions::new(m),
                    &|p: DenseProgress| {
                        report(Progress {
                            stage: p.stage,
                            done: p.done,
                            total: p.total,
                        })
                    },
                )
                .map(|sum| {
                    let points: usize = sum.rows.iter().sum();
                    let name = if m == DenseMethod::Stb { "stb" } else { "ipr" };
                    format!(
                        "frames {first}..{last} ({name}): {points} particles, {} tracks in {:.2} s",
                        sum.tracks, sum.seconds
                    )
                }),
            };
            if let Ok(mut s) = state.lock() {
                s.running = false;
                match r {
                    Ok(msg) => {
                        s.message = Some(msg);
                        s.error = None;
                    }
                    Err(e) => {
                        s.error = Some(e.to_string());
                        s.message = None;
                    }
                }
            }
        });
        Ok(Response::json(202, &json!({ "started": [first, last] })))
    }

    fn export(&self, q: &Query, vtk: bool) -> Result<Response, Response> {
        let (first, last, trajs) = self.load(q)?;
        let derivs: Vec<Derivatives> = trajs.iter().map(Trajectory::derivatives).collect();
        let (text, name, mime) = if vtk {
            let title = format!("openptv-rs trajectories, frames {first}..{last} (mm, mm/frame)");
            (
                format_vtk(&trajs, &derivs, &title),
                "trajectories.vtk",
                "text/plain",
            )
        } else {
            (format_csv(&trajs, &derivs), "trajectories.csv", "text/csv")
        };
        Ok(Response {
            status: 200,
            content_type: mime,
            body: text.into_bytes(),
            download: Some(name.to_string()),
            headers: Vec::new(),
        })
    }
}

fn run_json(s: &RunState) -> Value {
    json!({
        "running": s.running,
        "stage": s.stage,
        "done": s.done,
        "total": s.total,
        "message": s.message,
        "error": s.error,
        "runs": s.runs,
    })
}

/// A bound, not yet serving, server.
pub struct Server {
    inner: tiny_http::Server,
    addr: SocketAddr,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server").field("addr", &self.addr).finish()
    }
}

impl Server {
    /// Binds `addr` (e.g. `127.0.0.1:8765`; port 0 picks a free one).
    pub fn bind(addr: &str) -> Result<Server, GuiError> {
        let inner = tiny_http::Server::http(addr).map_err(|e| GuiError::Bind {
            addr: addr.to_string(),
            message: e.to_string(),
        })?;
        let addr = inner.server_addr().to_ip().ok_or_else(|| GuiError::Bind {
            addr: addr.to_string(),
            message: "not an IP address".into(),
        })?;
        Ok(Server { inner, addr })
    }

    /// The address bound.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The access rules of this server with `token`: for the [`Gui`] it serves.
    pub fn access(&self, token: Token) -> Access {
        Access::new(token, self.addr)
    }

    /// Serves `gui` (built with [`Server::access`]) until the process ends; each request
    /// on its own thread.
    pub fn serve(self, gui: Gui) {
        let gui = Arc::new(gui);
        for mut req in self.inner.incoming_requests() {
            let gui = Arc::clone(&gui);
            std::thread::spawn(move || {
                let mut r = Request::new(req.method().as_str(), req.url());
                let mut body = Vec::new();
                let read = std::io::Read::read_to_end(
                    &mut std::io::Read::take(req.as_reader(), MAX_BODY as u64 + 1),
                    &mut body,
                );
                if read.is_err() || body.len() > MAX_BODY {
                    let resp =
                        tiny_http::Response::from_string("request body too large or unreadable")
                            .with_status_code(413);
                    let _ = req.respond(resp);
                    return;
                }
                r.body = body;
                r.headers = req
                    .headers()
                    .iter()
                    .map(|h| (h.field.as_str().to_string(), h.value.to_string()))
                    .collect();
                let r = gui.handle(&r);
                let mut resp = tiny_http::Response::from_data(r.body).with_status_code(r.status);
                let mut headers = vec![
                    format!("Content-Type: {}", r.content_type),
                    "Cache-Control: no-store".into(),
                    // No framing (clickjacking of "Run"), no sniffing, no Referer (the
                    // page's address may hold the token).
                    "X-Frame-Options: DENY".into(),
                    "Content-Security-Policy: frame-ancestors 'none'".into(),
                    "X-Content-Type-Options: nosniff".into(),
                    "Referrer-Policy: no-referrer".into(),
                ];
                if let Some(name) = &r.download {
                    headers.push(format!(
                        "Content-Disposition: attachment; filename=\"{name}\""
                    ));
                }
                headers.extend(r.headers.iter().map(|(k, v)| format!("{k}: {v}")));
                for h in headers {
                    if let Ok(h) = h.parse::<tiny_http::Header>() {
                        resp.add_header(h);
                    }
                }
                // A client that went away is not an error of the server.
                let _ = req.respond(resp);
            });
        }
    }
}
