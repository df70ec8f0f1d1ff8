//! The calibration workspace's routes (`/api/calib*`) through [`Gui::handle`] (no network),
//! on copies of test_cavity: each answer is checked against the library functions that
//! `openptv calibrate` calls (`openptv::pipeline::calibrate`), the writes against the files
//! (atomic, `.bck`), and the refusals (GET on a state-changing route, a POST without or with
//! a foreign Origin, names in cal_ori.par that leave the experiment folder) change nothing.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::Experiment;
use openptv::pipeline::calibrate::{values, CalibSetup, PlateOptions};
use openptv::projection::point_to_pixel;
use openptv_gui::{Access, Gui, Request, Response, Token};
use serde_json::{json, Value};

const TOKEN: &str = "test-token-5c2e9a71";
const ADDR: &str = "127.0.0.1:8765";

fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

/// A copy of test_cavity's parameters, calibrations, images and YAML file, inside a
/// parent folder (so a name climbing out of the experiment lands in the parent).
fn experiment_copy() -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let exp = d.path().join("exp");
    for sub in ["parameters", "cal", "img"] {
        copy_dir(&cavity().join(sub), &exp.join(sub));
    }
    std::fs::copy(
        cavity().join("parameters_Run1.yaml"),
        exp.join("parameters_Run1.yaml"),
    )
    .unwrap();
    (d, exp)
}

fn gui(exp: &Path, params: Option<&Path>) -> Gui {
    let e = match params {
        Some(p) => Experiment::load_with_params(exp, p).unwrap(),
        None => Experiment::load(exp).unwrap(),
    };
    let access = Access::new(Token::new(TOKEN).unwrap(), ADDR.parse().unwrap());
    Gui::with_out_root(e, exp.join("out"), access)
}

fn request(method: &str, url: &str) -> Request {
    Request::new(method, url)
        .header("Host", ADDR)
        .header("Cookie", &format!("openptv-gui-token-8765={TOKEN}"))
}

fn get(g: &Gui, url: &str) -> Response {
    g.handle(&request("GET", url))
}

/// A POST as the page sends it (its Origin, a JSON body).
fn post(g: &Gui, url: &str, body: &Value) -> Response {
    g.handle(
        &request("POST", url)
            .header("Origin", &format!("http://{ADDR}"))
            .header("Content-Type", "application/json")
            .with_body(body.to_string()),
    )
}

fn ok(r: Response) -> Value {
    let j = r.body_json().unwrap_or(Value::Null);
    assert_eq!(r.status, 200, "{j}");
    j
}

/// Every file under `dir`, recursively, with its bytes.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_dir() {
                stack.push(e.path());
            } else {
                v.push((e.path(), std::fs::read(e.path()).unwrap()));
            }
        }
    }
    v.sort();
    v
}

/// Equal up to the JSON round trip of the numbers.
fn close(a: [f64; 16], b: [f64; 16]) -> bool {
    a.iter()
        .zip(&b)
        .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
}

fn cal_values(j: &Value) -> [f64; 16] {
    let names = [
        "x0", "y0", "z0", "omega", "phi", "kappa", "cc", "xh", "yh", "k1", "k2", "k3", "p1", "p2",
        "scx", "she",
    ];
    let mut v = [0.0; 16];
    for (o, n) in v.iter_mut().zip(names) {
        *o = j[n].as_f64().unwrap();
    }
    v
}

#[test]
fn detect_sort_orient_save_restore_equal_the_library() {
    let (_d, exp) = experiment_copy();
    let g = gui(&exp, None);
    let setup = CalibSetup::load(&exp, &exp.join("parameters")).unwrap();
    let s = ok(get(&g, "/api/calib"));
    assert_eq!(s["cameras"].as_array().unwrap().len(), 4);
    assert_eq!(s["body"].as_array().unwrap().len(), 73);
    assert_eq!(s["cameras"][0]["man_rows"], json!([3, 5, 72, 73]));
    assert_eq!(s["cameras"][0]["clicks"][0], json!([1009.0, 608.0]));
    // The image: a PNG of the calibration image.
    let img = get(&g, "/api/calib/image?cam=0&hp=1");
    assert_eq!((img.status, img.content_type), (200, "image/png"));

    // Detection with detect_plate.par, and with a threshold tried in its place.
    let cam = 1;
    let det = ok(post(&g, "/api/calib/detect?cam=1", &json!({})));
    let lib = setup.detect(cam, &setup.detect_plate, None, false).unwrap();
    assert_eq!(det["targets"].as_array().unwrap().len(), lib.len());
    assert!(lib.len() > 40);
    let tried = ok(post(&g, "/api/calib/detect?cam=1&gvthres=120", &json!({})));
    let mut t = setup.detect_plate.clone();
    t.gvthres[cam] = 120;
    let lib_tried = setup.detect(cam, &t, None, false).unwrap();
    assert_eq!(tried["targets"].as_array().unwrap().len(), lib_tried.len());
    assert!(lib_tried.len() < lib.len());
    let det = ok(post(&g, "/api/calib/detect?cam=1", &json!({})));
    assert_eq!(det["targets"].as_array().unwrap().len(), lib.len());

    // Sortgrid and orient from the shipped .ori: as the library (and the CLI).
    let start = setup.read_calibration(cam).unwrap();
    let sorted = ok(post(&g, "/api/calib/sortgrid?cam=1", &json!({})));
    let m = openptv::calibration::sortgrid(
        &start,
        &setup.control,
        &setup.fix(),
        &lib,
        setup.sortgrid_eps,
    );
    assert_eq!(
        sorted["matched"].as_array().unwrap().len(),
        m.iter().filter(|t| t.pnr >= 0).count()
    );
    let r = ok(post(&g, "/api/calib/orient?cam=1", &json!({})));
    let want = setup
        .calibrate(&start, &lib, &setup.orient, &PlateOptions::default())
        .unwrap();
    assert_eq!(r["used"].as_u64().unwrap() as usize, want.orient.used.len());
    assert!(close(
        cal_values(&r["calibration"]),
        values(&want.orient.cal)
    ));
    assert!((r["rms_px"].as_f64().unwrap() - setup.rms_px(&want)).abs() < 1e-12);
    assert_eq!(
        r["residuals"].as_array().unwrap().len(),
        want.orient.used.len()
    );
    // Nothing written yet.
    assert!(!setup.has_backup(cam));
    let old = std::fs::read(setup.ori_path(cam)).unwrap();
    let saved = ok(post(&g, "/api/calib/save?cam=1", &json!({})));
    assert_eq!(saved["backups"].as_array().unwrap().len(), 2);
    assert!(saved["plot"]
        .as_str()
        .unwrap()
        .ends_with("cam2.tif.residuals.svg"));
    let written = setup.read_calibration(cam).unwrap();
    let (a, b) = (values(&written), values(&want.orient.cal));
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-7));
    assert_eq!(
        std::fs::read(openptv::formats::atomic::backup_path(&setup.ori_path(cam))).unwrap(),
        old
    );
    // The GUI's experiment follows (the viewer's projections use the new file).
    assert!((g.experiment().cals[cam].ext.x0 - written.ext.x0).abs() < 1e-9);
    // Restore puts the backup back.
    let back = ok(post(&g, "/api/calib/restore?cam=1", &json!({})));
    assert_eq!(back["restored"].as_array().unwrap().len(), 2);
    assert_eq!(std::fs::read(setup.ori_path(cam)).unwrap(), old);
    assert!(close(cal_values(&back["calibration"]), values(&start)));
    // Robust mode, with cc freed by a checkbox (orient.par keeps it fixed): as the
    // library's; orient.par unchanged.
    let orient_par = std::fs::read(exp.join("parameters/orient.par")).unwrap();
    let r = ok(post(
        &g,
        "/api/calib/orient?cam=1&robust=1",
        &json!({ "flags": { "cc": true } }),
    ));
    let mut flags = setup.orient;
    flags.ccflag = true;
    let opts = PlateOptions {
        robust: true,
        ..PlateOptions::default()
    };
    let want = setup.calibrate(&start, &lib, &flags, &opts).unwrap();
    assert_eq!(r["robust"], true);
    assert!(close(
        cal_values(&r["calibration"]),
        values(&want.orient.cal)
    ));
    assert_eq!(r["params"][6]["name"], "cc");
    assert_eq!(r["params"][6]["free"], true);
    assert!(r["params"][6]["sigma"].as_f64().unwrap() > 0.0);
    assert_eq!(
        std::fs::read(exp.join("parameters/orient.par")).unwrap(),
        orient_par
    );
    let bad = post(
        &g,
        "/api/calib/orient?cam=1",
        &json!({ "flags": { "nope": true } }),
    );
    assert_eq!(bad.status, 400);
}

#[test]
fn clicks_raw_orientation_and_live_projection() {
    let (_d, exp) = experiment_copy();
    let g = gui(&exp, None);
    let setup = CalibSetup::load(&exp, &exp.join("parameters")).unwrap();
    let man = setup.manual_points().unwrap();
    let clicks = man.clicks.clone().unwrap();
    // Raw orientation from the clicks of camera 3, as the library's.
    let pts: Vec<[f64; 2]> = clicks[2].iter().map(|&(x, y)| [x, y]).collect();
    let r = ok(post(
        &g,
        "/api/calib/init?cam=2&method=raw",
        &json!({ "points": pts }),
    ));
    let start = setup.read_calibration(2).unwrap();
    let want = setup
        .raw_orientation(&start, &man.rows[2], &clicks[2])
        .unwrap();
    assert!(close(cal_values(&r["calibration"]), values(&want)));
    // The initial pose from the same clicks, from a default start: as the library's.
    let r = ok(post(
        &g,
        "/api/calib/init?cam=2&method=pose",
        &json!({ "points": pts }),
    ));
    let pose = setup
        .pose_from_clicks(&want, &man.rows[2], &clicks[2])
        .unwrap();
    let res = setup
        .click_residuals(&pose, &man.rows[2], &clicks[2])
        .unwrap();
    assert!(close(cal_values(&r["calibration"]), values(&pose)));
    assert!(res.iter().all(|&d| d < 5.0), "{res:?}");
    let got: Vec<f64> = r["click_residuals_px"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        got.iter().zip(&res).all(|(a, b)| (a - b).abs() < 1e-9),
        "{got:?} {res:?}"
    );
    let _ = ok(post(&g, "/api/calib/ori?cam=2", &json!({ "reset": true })));
    let r = ok(post(
        &g,
        "/api/calib/init?cam=2&method=raw",
        &json!({ "points": pts }),
    ));
    assert!(close(cal_values(&r["calibration"]), values(&want)));
    // The projection follows the working orientation and the values given in the query.
    let p = ok(get(&g, "/api/calib/project?cam=2"));
    let (x, y) = point_to_pixel(setup.body[10].pos, &want, &setup.control);
    assert!((p["points"][10][1].as_f64().unwrap() - x).abs() < 1e-9);
    assert!((p["points"][10][2].as_f64().unwrap() - y).abs() < 1e-9);
    let moved = ok(get(
        &g,
        &format!("/api/calib/project?cam=2&x0={}", want.ext.x0 + 20.0),
    ));
    let mut c = want;
    c.ext.x0 += 20.0;
    let (x2, _) = point_to_pixel(setup.body[10].pos, &c, &setup.control);
    assert!((moved["points"][10][1].as_f64().unwrap() - x2).abs() < 1e-9);
    assert!((x2 - x).abs() > 1.0);
    // An edit sets the working orientation; reset goes back to the file.
    let e = ok(post(
        &g,
        "/api/calib/ori?cam=2",
        &json!({ "omega": want.ext.omega + 0.01 }),
    ));
    assert!((e["calibration"]["omega"].as_f64().unwrap() - want.ext.omega - 0.01).abs() < 1e-12);
    let bad = post(&g, "/api/calib/ori?cam=2", &json!({ "nope": 1 }));
    assert_eq!(bad.status, 400);
    let e = ok(post(&g, "/api/calib/ori?cam=2", &json!({ "reset": true })));
    assert!(close(cal_values(&e["calibration"]), values(&start)));
    // Clicks saved to man_ori.dat, the old file kept.
    let dat = exp.join("parameters/man_ori.dat");
    let old = std::fs::read(&dat).unwrap();
    let mut all: Vec<Vec<[f64; 2]>> = clicks
        .iter()
        .map(|c| c.iter().map(|&(x, y)| [x, y]).collect())
        .collect();
    all[3][1] = [500.5, 400.25];
    let w = ok(post(&g, "/api/calib/clicks", &json!({ "clicks": all })));
    assert_eq!(w["written"], dat.display().to_string());
    assert_eq!(
        std::fs::read(exp.join("parameters/man_ori.dat.bck")).unwrap(),
        old
    );
    let again = setup.manual_points().unwrap().clicks.unwrap();
    assert_eq!(again[3][1], (500.5, 400.25));
    assert_eq!(again[0], clicks[0]);
    // 3 cameras only: refused, nothing written.
    let before = std::fs::read(&dat).unwrap();
    let r = post(&g, "/api/calib/clicks", &json!({ "clicks": &all[..3] }));
    assert_eq!(r.status, 400);
    assert_eq!(std::fs::read(&dat).unwrap(), before);
}

#[test]
fn yaml_experiment_saves_clicks_as_man_ori_coordinates() {
    let (_d, exp) = experiment_copy();
    let yaml = exp.join("parameters_Run1.yaml");
    let g = gui(&exp, Some(&yaml));
    let s = ok(get(&g, "/api/calib"));
    assert_eq!(s["yaml"], true);
    let mut all: Vec<Value> = s["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["clicks"].clone())
        .collect();
    all[0][2] = json!([250.0, 621.5]);
    let dat = std::fs::read(exp.join("parameters/man_ori.dat")).unwrap();
    let w = ok(post(&g, "/api/calib/clicks", &json!({ "clicks": all })));
    assert_eq!(w["written"], yaml.display().to_string());
    assert!(exp.join("parameters_Run1.yaml.bck").exists());
    let text = std::fs::read_to_string(&yaml).unwrap();
    assert!(text.contains("man_ori_coordinates"), "{text}");
    let m = CalibSetup::load(&exp, &yaml)
        .unwrap()
        .manual_points()
        .unwrap();
    assert_eq!(m.clicks.unwrap()[0][2], (250.0, 621.5));
    // The .par folder is not the YAML experiment's: untouched.
    assert_eq!(
        std::fs::read(exp.join("parameters/man_ori.dat")).unwrap(),
        dat
    );
}

#[test]
fn state_changing_routes_need_post_with_the_origin() {
    let (_d, exp) = experiment_copy();
    let g = gui(&exp, None);
    let before = tree(&exp);
    for route in [
        "/api/calib/save?cam=0",
        "/api/calib/restore?cam=0",
        "/api/calib/clicks",
        "/api/calib/orient?cam=0",
        "/api/calib/detect?cam=0",
        "/api/calib/init?cam=0",
    ] {
        // GET: not allowed.
        assert_eq!(get(&g, route).status, 405, "GET {route}");
        // POST without Origin (a browser form of another site sends one; here none, and
        // the token only in the cookie): refused.
        let r = g.handle(&request("POST", route).with_body("{}"));
        assert_eq!(r.status, 403, "POST {route} without Origin");
        let r = g.handle(
            &request("POST", route)
                .header("Origin", "http://evil.example")
                .with_body("{}"),
        );
        assert_eq!(r.status, 403, "POST {route} with a foreign Origin");
        // Without the token: refused.
        let r = g.handle(
            &Request::new("POST", route)
                .header("Host", ADDR)
                .header("Origin", &format!("http://{ADDR}")),
        );
        assert_eq!(r.status, 403, "POST {route} without the token");
    }
    assert_eq!(tree(&exp), before, "a refused request changed a file");
    // The working orientation did not change either.
    let s = ok(get(&g, "/api/calib"));
    let start = CalibSetup::load(&exp, &exp.join("parameters"))
        .unwrap()
        .read_calibration(0)
        .unwrap();
    assert!(close(
        cal_values(&s["cameras"][0]["calibration"]),
        values(&start)
    ));
}

#[test]
fn writes_stay_inside_the_experiment_folder() {
    let (d, exp) = experiment_copy();
    let g = gui(&exp, None);
    // cal_ori.par naming an .ori outside the experiment folder.
    let cal_ori = exp.join("parameters/cal_ori.par");
    let text = std::fs::read_to_string(&cal_ori).unwrap();
    std::fs::write(
        &cal_ori,
        text.replacen("cal/cam1.tif.ori", "../cam1.tif.ori", 1),
    )
    .unwrap();
    let before = tree(d.path());
    for (method, route) in [
        ("GET", "/api/calib"),
        ("POST", "/api/calib/save?cam=0"),
        ("POST", "/api/calib/save?cam=1"),
        ("POST", "/api/calib/orient?cam=1"),
        ("POST", "/api/calib/clicks"),
    ] {
        let r = if method == "GET" {
            get(&g, route)
        } else {
            post(&g, route, &json!({}))
        };
        assert_eq!(r.status, 403, "{method} {route}: {:?}", r.body_json());
    }
    assert_eq!(tree(d.path()), before);
    assert!(!d.path().join("cam1.tif.ori").exists());
    // An absolute body file: refused as well.
    std::fs::write(
        &cal_ori,
        text.replacen("cal/target_on_a_side.txt", "/etc/passwd", 1),
    )
    .unwrap();
    assert_eq!(get(&g, "/api/calib").status, 403);
    // Back to the shipped names: allowed again.
    std::fs::write(&cal_ori, &text).unwrap();
    assert_eq!(get(&g, "/api/calib").status, 200);
    // Bad camera numbers.
    assert_eq!(post(&g, "/api/calib/save?cam=4", &json!({})).status, 400);
    assert_eq!(get(&g, "/api/calib/image?cam=x").status, 400);
    // Restore without a backup: 404, nothing written.
    let before = tree(d.path());
    assert_eq!(post(&g, "/api/calib/restore?cam=0", &json!({})).status, 404);
    assert_eq!(tree(d.path()), before);
}

/// Dumbbell calibration through the workspace: as the library's (which `openptv calibrate
/// --dumbbell` calls), on targets projected from the shipped calibrations of a dumbbell
/// moving through the volume, with cameras 2..4 moved away; only the working calibrations
/// change, no file.
#[test]
fn dumbbell_sets_the_working_calibrations_as_the_library() {
    use openptv::formats::targets::format_targets;
    use openptv::target::Target;
    let (_d, exp) = experiment_copy();
    let setup = CalibSetup::load(&exp, &exp.join("parameters")).unwrap();
    let truth: Vec<_> = (0..4).map(|k| setup.read_calibration(k).unwrap()).collect();
    std::fs::write(
        exp.join("parameters/sequence.par"),
        "img/cam1.%d\nimg/cam2.%d\nimg/cam3.%d\nimg/cam4.%d\n20001\n20020\n",
    )
    .unwrap();
    for (i, frame) in (20001..=20020).enumerate() {
        let t = i as f64;
        let c = [
            15.0 * (0.7 * t).sin(),
            10.0 * (0.4 * t).cos(),
            10.0 * (0.9 * t).sin(),
        ];
        let dir = [
            (0.5 * t).cos(),
            (0.5 * t).sin() * (0.3 * t).cos(),
            (0.3 * t).sin(),
        ];
        let nd = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let end = |s: f64| [0, 1, 2].map(|j| c[j] + s * 12.5 * dir[j] / nd);
        for (k, cal) in truth.iter().enumerate() {
            let ts: Vec<Target> = [end(1.0), end(-1.0)]
                .iter()
                .enumerate()
                .map(|(j, &p)| {
                    let (x, y) = point_to_pixel(p, cal, &setup.control);
                    Target {
                        pnr: j as i32,
                        x,
                        y,
                        n: 20,
                        nx: 5,
                        ny: 5,
                        sumg: 2000,
                        tnr: -1,
                    }
                })
                .collect();
            std::fs::write(
                exp.join(format!("img/cam{}.{frame}_targets", k + 1)),
                format_targets(&ts),
            )
            .unwrap();
        }
    }
    let g = gui(&exp, None);
    let mut start = truth.clone();
    for (k, c) in start.iter_mut().enumerate().skip(1) {
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        let x0 = c.ext.x0 + s;
        let _ = ok(post(
            &g,
            &format!("/api/calib/ori?cam={k}"),
            &json!({ "x0": x0 }),
        ));
        c.ext.x0 = x0;
        c.ext.update_rotation();
    }
    let before = tree(&exp);
    let r = ok(post(&g, "/api/calib/dumbbell?fixed_cam=0", &json!({})));
    let want = CalibSetup::load(&exp, &exp.join("parameters"))
        .unwrap()
        .dumbbell(&start, 0)
        .unwrap();
    assert_eq!(r["used"], 20);
    assert_eq!(r["cameras"][0]["fixed"], true);
    for k in 0..4 {
        assert!(close(
            cal_values(&r["cameras"][k]["calibration"]),
            values(&want.result.cals[k])
        ));
        let s = ok(get(&g, "/api/calib"));
        assert!(close(
            cal_values(&s["cameras"][k]["calibration"]),
            values(&want.result.cals[k])
        ));
        // Back near the truth the targets were made with.
        assert!(
            (want.result.cals[k].ext.x0 - truth[k].ext.x0).abs() < 0.05,
            "cam{k}"
        );
    }
    assert_eq!(tree(&exp), before, "dumbbell wrote a file");
}
