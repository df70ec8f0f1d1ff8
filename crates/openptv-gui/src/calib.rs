//! The calibration workspace's routes (`/api/calib*`), over the library's
//! [`openptv::pipeline::calibrate`] (the functions `openptv calibrate` calls).
//!
//! The server keeps, per camera, a working calibration (read from the `.ori`/`.addpar`,
//! then changed by the raw orientation, the initial pose, edits and the orientation), the
//! last detections on the calibration image and the last sortgrid/orientation result;
//! nothing is written until "Save" (`.ori`/`.addpar`, `.bck` kept), "Save clicks"
//! (`man_ori.dat` or the YAML's `man_ori_coordinates`, `.bck` kept) or "Restore". Every
//! route that changes that state is a POST (so it passes the Origin check of [`Access`]).
//! Every file read or written is named by the experiment's parameters and must lie in
//! the experiment folder: names that are absolute or climb out of it (`..`) are refused.
//!
//! [`Access`]: crate::Access

use std::path::{Component, Path};

use openptv::calibration::PlateResult;
use openptv::camera::Calibration;
use openptv::params::{OrientParams, TargetParams};
use openptv::pipeline::calibrate::{
    freed, values, with_values, CalibSetup, CalibrateError, PlateOptions, PARAM_NAMES,
};
use openptv::projection::point_to_pixel;
use openptv::target::Target;
use serde_json::{json, Value};

use crate::{num, png, Gui, Query, Request, Response};

/// The workspace's state of one camera.
#[derive(Debug, Clone, Default)]
pub(crate) struct CamState {
    /// The working calibration (`None`: the `.ori`/`.addpar` as they are).
    cal: Option<Calibration>,
    /// The last detections on the calibration image.
    det: Option<Vec<Target>>,
    /// The last sortgrid: detection per body point (`pnr < 0`: none).
    matched: Option<Vec<Target>>,
    /// The last orientation's result.
    result: Option<PlateResult>,
}

/// The workspace's state: one [`CamState`] per camera.
#[derive(Debug, Default)]
pub(crate) struct CalibState {
    cams: Vec<CamState>,
}

/// A name from the parameters, relative to the experiment folder, that stays inside it.
fn inside(name: &str) -> bool {
    let p = Path::new(name);
    !name.is_empty()
        && !p.is_absolute()
        && p.components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

fn calib_error(e: CalibrateError) -> Response {
    match e {
        CalibrateError::File(e) => crate::lib_error(e),
        CalibrateError::NoBackup { .. } => Response::error(404, e),
        CalibrateError::Refused { .. } => Response::error(403, e),
        other => Response::error(422, other),
    }
}

fn cal_json(c: &Calibration) -> Value {
    let v = values(c);
    let mut m = serde_json::Map::new();
    for (i, (name, _)) in PARAM_NAMES.iter().enumerate() {
        m.insert((*name).to_string(), json!(v[i]));
    }
    Value::Object(m)
}

fn flags_json(f: &OrientParams) -> Value {
    json!({
        "cc": f.ccflag, "xh": f.xhflag, "yh": f.yhflag, "k1": f.k1flag, "k2": f.k2flag,
        "k3": f.k3flag, "p1": f.p1flag, "p2": f.p2flag, "scx": f.scxflag, "she": f.sheflag,
        "interf": f.interfflag,
    })
}

fn tpar_json(t: &TargetParams, cam: usize) -> Value {
    json!({
        "gvthres": t.gvthres.get(cam), "discont": t.discont, "nnmin": t.nnmin,
        "nnmax": t.nnmax, "nxmin": t.nxmin, "nxmax": t.nxmax, "nymin": t.nymin,
        "nymax": t.nymax, "sumg_min": t.sumg_min, "cr_sz": t.cr_sz,
    })
}

fn body_json(req: &Request) -> Result<Value, Response> {
    if req.body.is_empty() {
        return Ok(Value::Null);
    }
    serde_json::from_slice(&req.body)
        .map_err(|e| Response::error(400, format!("the body must be JSON: {e}")))
}

/// Four `[x, y]` pixel positions.
fn four_points(v: &Value, what: &str) -> Result<[(f64, f64); 4], Response> {
    let bad = || {
        Response::error(
            400,
            format!("{what}: 4 points [x, y] (finite pixels) expected"),
        )
    };
    let a = v.as_array().filter(|a| a.len() == 4).ok_or_else(bad)?;
    let mut out = [(0.0, 0.0); 4];
    for (o, p) in out.iter_mut().zip(a) {
        let xy = p.as_array().filter(|p| p.len() == 2).ok_or_else(bad)?;
        let (x, y) = (
            xy[0].as_f64().ok_or_else(bad)?,
            xy[1].as_f64().ok_or_else(bad)?,
        );
        if !(x.is_finite() && y.is_finite()) {
            return Err(bad());
        }
        *o = (x, y);
    }
    Ok(out)
}

impl Gui {
    /// The calibration inputs as they are on disk now, with every name they hold checked to
    /// stay inside the experiment folder.
    fn calib_setup(&self) -> Result<CalibSetup, Response> {
        let exp = self.exp();
        CalibSetup::load_checked(&exp.dir, &exp.params_dir, &inside).map_err(calib_error)
    }

    fn calib_cam(&self, q: &Query, s: &CalibSetup) -> Result<usize, Response> {
        let cam: usize = crate::need(q, "cam")?;
        if cam >= s.num_cams() {
            return Err(Response::error(
                400,
                format!(
                    "camera {cam}: the experiment has cameras 0..{}",
                    s.num_cams()
                ),
            ));
        }
        Ok(cam)
    }

    /// Runs `f` on camera `cam`'s workspace state.
    fn with_cam<T>(
        &self,
        n: usize,
        cam: usize,
        f: impl FnOnce(&mut CamState) -> T,
    ) -> Result<T, Response> {
        let mut st = self
            .calib
            .lock()
            .map_err(|_| Response::error(500, "calibration state lost"))?;
        if st.cams.len() != n {
            st.cams = vec![CamState::default(); n];
        }
        Ok(f(&mut st.cams[cam]))
    }

    /// Camera `cam`'s working calibration.
    fn working(&self, s: &CalibSetup, cam: usize) -> Result<Calibration, Response> {
        if let Some(c) = self.with_cam(s.num_cams(), cam, |c| c.cal)? {
            return Ok(c);
        }
        s.read_calibration(cam).map_err(calib_error)
    }

    fn set_working(
        &self,
        s: &CalibSetup,
        cam: usize,
        cal: Option<Calibration>,
    ) -> Result<(), Response> {
        self.with_cam(s.num_cams(), cam, |c| {
            c.cal = cal;
            c.matched = None;
            c.result = None;
        })
    }

    pub(crate) fn calib_route(
        &self,
        req: &Request,
        path: &str,
        q: &Query,
    ) -> Option<Result<Response, Response>> {
        let post = req.method == "POST";
        Some(match (req.method.as_str(), path) {
            ("GET", "/api/calib") => self.calib_state(),
            ("GET", "/api/calib/image") => self.calib_image(q),
            ("GET", "/api/calib/project") => self.calib_project(q),
            ("POST", "/api/calib/detect") => self.calib_detect(q),
            ("POST", "/api/calib/clicks") => self.calib_save_clicks(req),
            ("POST", "/api/calib/init") => self.calib_init(req, q),
            ("POST", "/api/calib/ori") => self.calib_set_ori(req, q),
            ("POST", "/api/calib/sortgrid") => self.calib_sortgrid(q),
            ("POST", "/api/calib/orient") => self.calib_orient(req, q),
            ("POST", "/api/calib/save") => self.calib_save(q),
            ("POST", "/api/calib/restore") => self.calib_restore(q),
            ("POST", "/api/calib/dumbbell") => self.calib_dumbbell(q),
            (m, p) if CALIB_ROUTES.contains(&p) => Err(Response::error(
                405,
                format!(
                    "{m} {p} is not supported{}",
                    if post {
                        ""
                    } else {
                        " (state-changing routes are POST)"
                    }
                ),
            )),
            _ => return None,
        })
    }

    fn calib_state(&self) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let man = s.manual_points().map_err(calib_error);
        let cams: Vec<Value> = (0..s.num_cams())
            .map(|k| {
                let cal = self.working(&s, k);
                let (rows, clicks) = match &man {
                    Ok(m) => (
                        json!(m.rows[k]),
                        m.clicks.as_ref().map_or(Value::Null, |c| json!(c[k].map(|(x, y)| [x, y]))),
                    ),
                    Err(_) => (Value::Null, Value::Null),
                };
                let point_ids: Vec<Value> = match &man {
                    Ok(m) => m.rows[k].iter().map(|&r| json!(s.body.get(r - 1).map(|p| p.id))).collect(),
                    Err(_) => Vec::new(),
                };
                json!({
                    "image": s.cal_ori.img_names[k],
                    "ori": s.cal_ori.ori_names[k],
                    "addpar": s.cal_ori.addpar_name(k),
                    "backup": s.has_backup(k),
                    "calibration": cal.as_ref().map_or(Value::Null, cal_json),
                    "calibration_error": cal.err().and_then(|r| r.body_json()).map_or(Value::Null, |j| j["error"].clone()),
                    "man_rows": rows,
                    "man_ids": point_ids,
                    "clicks": clicks,
                    "detect_plate": tpar_json(&s.detect_plate, k),
                })
            })
            .collect();
        let body: Vec<Value> = s
            .body
            .iter()
            .map(|p| json!([p.id, p.pos[0], p.pos[1], p.pos[2]]))
            .collect();
        Ok(Response::json(
            200,
            &json!({
                "params": s.params.display().to_string(),
                "yaml": s.params.is_file(),
                "clicks_file": s.clicks_path().display().to_string(),
                "man_ori_error": man.as_ref().err().and_then(|r| r.body_json()).map_or(Value::Null, |j| j["error"].clone()),
                "body_file": s.cal_ori.fixp_name,
                "body": body,
                "sortgrid_eps": s.sortgrid_eps,
                "orient": flags_json(&s.orient),
                "hp_flag": s.control.hp_flag,
                "imx": s.control.imx,
                "imy": s.control.imy,
                "names": PARAM_NAMES.iter().map(|(n, u)| json!([n, u])).collect::<Vec<_>>(),
                "cameras": cams,
            }),
        ))
    }

    fn calib_image(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let img = s.image(cam).map_err(calib_error)?;
        let img = if q.get("hp").is_some_and(|v| v == "1") {
            openptv::image_processing::highpass_pyptv(&img, s.control.chfield)
                .map_err(crate::lib_error)?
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

    /// `detect_plate.par` with the values the query overrides.
    fn tried_detect_plate(
        &self,
        q: &Query,
        s: &CalibSetup,
        cam: usize,
    ) -> Result<TargetParams, Response> {
        crate::with_target_overrides(s.detect_plate.clone(), q, cam)
    }

    /// `POST /api/calib/detect?cam=C[&hp=0|1][&gvthres=..&discont=..]`: the detection on
    /// the calibration image with `detect_plate.par`'s values (those given replace them;
    /// nothing is written), kept for sortgrid.
    fn calib_detect(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let tpar = self.tried_detect_plate(q, &s, cam)?;
        let hp = q.get("hp").map(|v| v == "1");
        let det = s.detect(cam, &tpar, hp, false).map_err(calib_error)?;
        let rows: Vec<Value> = det.iter().map(|t| json!([t.x, t.y, t.n, t.sumg])).collect();
        self.with_cam(s.num_cams(), cam, |c| {
            c.det = Some(det);
            c.matched = None;
            c.result = None;
        })?;
        Ok(Response::json(
            200,
            &json!({ "cam": cam, "targets": rows, "detect_plate": tpar_json(&tpar, cam),
                     "highpass": hp.unwrap_or(s.control.hp_flag) }),
        ))
    }

    /// `POST /api/calib/clicks` (JSON `{"clicks": [[[x, y] x 4] per camera]}`): writes
    /// `man_ori.dat` / YAML `man_ori_coordinates` (`.bck` kept).
    fn calib_save_clicks(&self, req: &Request) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let b = body_json(req)?;
        let cams = b["clicks"]
            .as_array()
            .filter(|a| a.len() == s.num_cams())
            .ok_or_else(|| {
                Response::error(
                    400,
                    format!(
                        "clicks: 4 points for each of the {} cameras expected",
                        s.num_cams()
                    ),
                )
            })?;
        let clicks = cams
            .iter()
            .enumerate()
            .map(|(k, c)| four_points(c, &format!("camera {}", k + 1)))
            .collect::<Result<Vec<_>, _>>()?;
        let exp = self.exp();
        if !s.params.is_file() {
            let p = s.clicks_path();
            let rel = p
                .strip_prefix(&exp.dir)
                .ok()
                .and_then(|r| r.to_str())
                .map(str::to_string);
            if !(rel.as_deref().is_some_and(inside) || p.starts_with(&exp.params_dir)) {
                return Err(Response::error(
                    403,
                    format!("{}: outside the experiment: refused", p.display()),
                ));
            }
        }
        let _guard = self
            .saving
            .lock()
            .map_err(|_| Response::error(500, "save state lost"))?;
        let (path, bck) = s.save_clicks(&clicks).map_err(calib_error)?;
        Ok(Response::json(
            200,
            &json!({ "written": path.display().to_string(), "backup": bck.map(|b| b.display().to_string()) }),
        ))
    }

    /// `POST /api/calib/init?cam=C&method=raw|pose` (JSON `{"points": [[x, y] x 4]}`,
    /// default the saved clicks): the working calibration from the 4 clicked points of
    /// `man_ori.par`'s rows: liboptv's raw orientation from the working calibration
    /// (`raw`), or the initial pose from the clicks alone (`pose`).
    fn calib_init(&self, req: &Request, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let man = s.manual_points().map_err(calib_error)?;
        let b = body_json(req)?;
        let clicks = if b.get("points").is_some_and(|p| !p.is_null()) {
            four_points(&b["points"], "points")?
        } else {
            man.clicks.as_ref().map(|c| c[cam]).ok_or_else(|| {
                Response::error(
                    422,
                    "no clicks: click the 4 points (or save them to man_ori.dat) first",
                )
            })?
        };
        let rows = man.rows[cam];
        let start = self.working(&s, cam)?;
        let cal = match q.get("method").map(String::as_str) {
            None | Some("raw") => s
                .raw_orientation(&start, &rows, &clicks)
                .map_err(calib_error)?,
            Some("pose") => s
                .pose_from_clicks(&start, &rows, &clicks)
                .map_err(calib_error)?,
            Some(m) => {
                return Err(Response::error(
                    400,
                    format!("method must be raw or pose, not {m:?}"),
                ))
            }
        };
        self.set_working(&s, cam, Some(cal))?;
        // How far each click lies from its point projected with the new orientation.
        let res = s
            .click_residuals(&cal, &rows, &clicks)
            .map_err(calib_error)?;
        Ok(Response::json(
            200,
            &json!({ "cam": cam, "calibration": cal_json(&cal), "click_residuals_px": res }),
        ))
    }

    /// The working calibration with the query's / body's parameter values (names of
    /// [`PARAM_NAMES`]) in place.
    fn overridden(
        &self,
        s: &CalibSetup,
        cam: usize,
        given: &dyn Fn(&str) -> Result<Option<f64>, Response>,
    ) -> Result<Calibration, Response> {
        let base = self.working(s, cam)?;
        let mut v = values(&base);
        for (i, (name, _)) in PARAM_NAMES.iter().enumerate() {
            if let Some(x) = given(name)? {
                if !x.is_finite() {
                    return Err(Response::error(400, format!("{name}: not a finite number")));
                }
                v[i] = x;
            }
        }
        let c = with_values(&base, &v);
        if c.int.cc == 0.0 {
            return Err(Response::error(400, "cc must not be 0"));
        }
        Ok(c)
    }

    /// `GET /api/calib/project?cam=C[&x0=..&omega=..]`: the calibration body projected
    /// with the working calibration, the given values in place (nothing kept).
    fn calib_project(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let c = self.overridden(&s, cam, &|k| num::<f64>(q, k))?;
        let pts: Vec<Value> = s
            .body
            .iter()
            .map(|p| {
                let (x, y) = point_to_pixel(p.pos, &c, &s.control);
                json!([p.id, x, y])
            })
            .collect();
        Ok(Response::json(200, &json!({ "cam": cam, "points": pts })))
    }

    /// `POST /api/calib/ori?cam=C` (JSON: parameter name -> value; `{"reset": true}`: back
    /// to the files): sets the working calibration.
    fn calib_set_ori(&self, req: &Request, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let b = body_json(req)?;
        if b.get("reset").and_then(Value::as_bool) == Some(true) {
            self.set_working(&s, cam, None)?;
        } else {
            let obj = b.as_object().ok_or_else(|| {
                Response::error(400, "the body must be a JSON object: name -> value")
            })?;
            if let Some(k) = obj
                .keys()
                .find(|k| !PARAM_NAMES.iter().any(|(n, _)| n == k))
            {
                return Err(Response::error(
                    400,
                    format!("no calibration parameter {k:?}"),
                ));
            }
            let c = self.overridden(&s, cam, &|k| {
                obj.get(k)
                    .map(|v| {
                        v.as_f64()
                            .ok_or_else(|| Response::error(400, format!("{k}: not a number")))
                    })
                    .transpose()
            })?;
            self.set_working(&s, cam, Some(c))?;
        }
        let c = self.working(&s, cam)?;
        Ok(Response::json(
            200,
            &json!({ "cam": cam, "calibration": cal_json(&c) }),
        ))
    }

    fn detections(&self, s: &CalibSetup, cam: usize) -> Result<Vec<Target>, Response> {
        if let Some(d) = self.with_cam(s.num_cams(), cam, |c| c.det.clone())? {
            return Ok(d);
        }
        let d = s
            .detect(cam, &s.detect_plate, None, false)
            .map_err(calib_error)?;
        self.with_cam(s.num_cams(), cam, |c| c.det = Some(d.clone()))?;
        Ok(d)
    }

    /// `POST /api/calib/sortgrid?cam=C`: liboptv's sortgrid of the last detections around
    /// the body projected by the working calibration: `[row, id, x, y]` per matched point.
    fn calib_sortgrid(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let det = self.detections(&s, cam)?;
        let cal = self.working(&s, cam)?;
        let m = openptv::calibration::sortgrid(&cal, &s.control, &s.fix(), &det, s.sortgrid_eps);
        let rows: Vec<Value> = m
            .iter()
            .enumerate()
            .filter(|(_, t)| t.pnr >= 0)
            .map(|(i, t)| json!([i + 1, s.body[i].id, t.x, t.y]))
            .collect();
        self.with_cam(s.num_cams(), cam, |c| c.matched = Some(m))?;
        Ok(Response::json(
            200,
            &json!({ "cam": cam, "eps": s.sortgrid_eps, "matched": rows, "points": s.body.len(), "detections": det.len() }),
        ))
    }

    /// `POST /api/calib/orient?cam=C[&robust=1]` (JSON `{"flags": {"cc": bool, ...}}`,
    /// default `orient.par`'s): sortgrid + orient from the working calibration, which
    /// becomes the result's.
    fn calib_orient(&self, req: &Request, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let b = body_json(req)?;
        let mut flags = s.orient;
        if let Some(f) = b.get("flags").and_then(Value::as_object) {
            for (k, v) in f {
                let v = v.as_bool().ok_or_else(|| {
                    Response::error(400, format!("flags.{k}: true or false expected"))
                })?;
                let slot = match k.as_str() {
                    "cc" => &mut flags.ccflag,
                    "xh" => &mut flags.xhflag,
                    "yh" => &mut flags.yhflag,
                    "k1" => &mut flags.k1flag,
                    "k2" => &mut flags.k2flag,
                    "k3" => &mut flags.k3flag,
                    "p1" => &mut flags.p1flag,
                    "p2" => &mut flags.p2flag,
                    "scx" => &mut flags.scxflag,
                    "she" => &mut flags.sheflag,
                    "interf" => &mut flags.interfflag,
                    other => {
                        return Err(Response::error(
                            400,
                            format!("no orient.par flag {other:?}"),
                        ))
                    }
                };
                *slot = v;
            }
        }
        let robust = q.get("robust").is_some_and(|v| v == "1");
        let det = self.detections(&s, cam)?;
        let start = self.working(&s, cam)?;
        let opts = PlateOptions {
            robust,
            ..PlateOptions::default()
        };
        let r = s
            .calibrate(&start, &det, &flags, &opts)
            .map_err(calib_error)?;
        let res = r.pixel_residuals(&s.control, &s.fix());
        let c = r.orient.cal;
        let (v, v0, fr) = (values(&c), values(&start), freed(&flags));
        let params: Vec<Value> = (0..16)
            .map(|i| {
                json!({ "name": PARAM_NAMES[i].0, "unit": PARAM_NAMES[i].1, "value": v[i],
                        "sigma": r.orient.sigmabeta[i], "change": v[i] - v0[i], "free": fr[i] })
            })
            .collect();
        let body = json!({
            "cam": cam,
            "robust": robust,
            "used": r.orient.used.len(),
            "rms_px": s.rms_px(&r),
            "sigma0_px": r.orient.sigma0() / s.control.pix_x,
            "iterations": r.orient.iterations,
            "rounds": r.rounds,
            "params": params,
            "residuals": res.iter().map(|p| json!([p.point + 1, p.x, p.y, p.dx, p.dy])).collect::<Vec<_>>(),
            "rejected": r.rejected.iter().map(|&(i, x, y)| json!([i + 1, x, y])).collect::<Vec<_>>(),
            "calibration": cal_json(&c),
        });
        self.with_cam(s.num_cams(), cam, |st| {
            st.cal = Some(c);
            st.matched = Some(r.matched.clone());
            st.result = Some(r);
        })?;
        Ok(Response::json(200, &body))
    }

    /// `POST /api/calib/dumbbell?fixed_cam=K` (0-based, default 0): dumbbell calibration
    /// (`openptv calibrate --dumbbell`) from the working calibrations over the sequence's
    /// `_targets` files; every camera but K gets the result as its working calibration
    /// (nothing written: Save per camera).
    fn calib_dumbbell(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let n = s.num_cams();
        let fixed: usize = num(q, "fixed_cam")?.unwrap_or(0);
        if fixed >= n {
            return Err(Response::error(
                400,
                format!("fixed_cam {fixed}: the experiment has cameras 0..{n}"),
            ));
        }
        let cals = (0..n)
            .map(|k| self.working(&s, k))
            .collect::<Result<Vec<_>, _>>()?;
        let d = s.dumbbell(&cals, fixed).map_err(calib_error)?;
        for k in (0..n).filter(|&k| k != fixed) {
            self.set_working(&s, k, Some(d.result.cals[k]))?;
        }
        let cams: Vec<Value> = (0..n)
            .map(|k| {
                let (a, b) = (&d.result.cals[k].ext, &d.before[k].ext);
                json!({ "rms_px": d.result.rms_px[k], "fixed": k == fixed,
                        "position_change": [a.x0 - b.x0, a.y0 - b.y0, a.z0 - b.z0],
                        "calibration": cal_json(&d.result.cals[k]) })
            })
            .collect();
        Ok(Response::json(
            200,
            &json!({ "frames_two_targets": d.two_target_frames, "used": d.used, "dropped": d.dropped,
                     "length_mm": d.par.scale, "length_rms_mm": d.result.length_rms_mm,
                     "iterations": d.result.iterations, "cameras": cams }),
        ))
    }

    /// Reloads the experiment after its calibration files changed.
    fn reload(&self) -> Result<(), Response> {
        let exp = self.exp();
        let fresh =
            openptv::formats::experiment::Experiment::load_with_params(&exp.dir, &exp.params_dir)
                .map_err(crate::lib_error)?;
        match self.exp.write() {
            Ok(mut e) => *e = std::sync::Arc::new(fresh),
            Err(poisoned) => *poisoned.into_inner() = std::sync::Arc::new(fresh),
        }
        Ok(())
    }

    /// `POST /api/calib/save?cam=C`: writes the working calibration (`.ori`/`.addpar`, the
    /// old ones kept as `.bck`; the residual plot when it comes from an orientation).
    fn calib_save(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let _guard = self
            .saving
            .lock()
            .map_err(|_| Response::error(500, "save state lost"))?;
        if self.run_state().running {
            return Err(Response::error(
                409,
                "a run is in progress: save the calibration after it",
            ));
        }
        let cal = self.working(&s, cam)?;
        let result = self.with_cam(s.num_cams(), cam, |c| c.result.clone())?;
        let result = result.filter(|r| r.orient.cal == cal);
        let w = s
            .write_camera(cam, &cal, result.as_ref(), 20.0)
            .map_err(calib_error)?;
        self.set_working(&s, cam, None)?;
        self.reload()?;
        Ok(Response::json(
            200,
            &json!({
                "cam": cam,
                "written": [w.ori.display().to_string(), w.addpar.display().to_string()],
                "plot": w.svg.map(|p| p.display().to_string()),
                "backups": w.backups.iter().map(|b| b.display().to_string()).collect::<Vec<_>>(),
            }),
        ))
    }

    /// `POST /api/calib/restore?cam=C`: the `.bck` files back in place (the replaced ones
    /// become the backups); the working calibration is the restored one.
    fn calib_restore(&self, q: &Query) -> Result<Response, Response> {
        let s = self.calib_setup()?;
        let cam = self.calib_cam(q, &s)?;
        let _guard = self
            .saving
            .lock()
            .map_err(|_| Response::error(500, "save state lost"))?;
        if self.run_state().running {
            return Err(Response::error(
                409,
                "a run is in progress: restore after it",
            ));
        }
        let done = s.restore_backup(cam).map_err(calib_error)?;
        self.set_working(&s, cam, None)?;
        self.reload()?;
        let c = self.working(&s, cam)?;
        Ok(Response::json(
            200,
            &json!({ "cam": cam, "restored": done.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
                     "calibration": cal_json(&c) }),
        ))
    }
}

/// The calibration workspace's paths.
pub(crate) const CALIB_ROUTES: [&str; 12] = [
    "/api/calib/dumbbell",
    "/api/calib",
    "/api/calib/image",
    "/api/calib/project",
    "/api/calib/detect",
    "/api/calib/clicks",
    "/api/calib/init",
    "/api/calib/ori",
    "/api/calib/sortgrid",
    "/api/calib/orient",
    "/api/calib/save",
    "/api/calib/restore",
];

#[cfg(test)]
mod tests {
    use super::inside;

    #[test]
    fn names_must_stay_inside() {
        assert!(inside("cal/cam1.tif.ori"));
        assert!(inside("./cal/x"));
        assert!(!inside("../x.ori"));
        assert!(!inside("cal/../../x"));
        assert!(!inside("/etc/passwd"));
        assert!(!inside(""));
    }
}
