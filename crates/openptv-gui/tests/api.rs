//! The GUI's routes on test_cavity, without a browser: every answer is checked against
//! the library's own functions or liboptv 0.3.2's reference files
//! (data/test_cavity/reference_liboptv/, from tools/liboptv_reference.py). The requests
//! pass the access rules as the page's do; the rules themselves and the socket are
//! tested in security.rs.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use openptv::formats::experiment::Experiment;
use openptv::formats::image::{read_image, Image};
use openptv::formats::targets::read_targets;
use openptv_gui::{Access, Gui, Request, Response, Token};

const TOKEN: &str = "test-token-8b1f0c3e";

/// The address the routers below are told they serve (no socket: [`Gui::handle`] only).
const ADDR: &str = "127.0.0.1:8765";

fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

fn access() -> Access {
    Access::new(Token::new(TOKEN).unwrap(), ADDR.parse().unwrap())
}

fn gui_with_out(out: &Path) -> Gui {
    Gui::with_out_root(
        Experiment::load(&cavity()).unwrap(),
        out.to_path_buf(),
        access(),
    )
}

/// A request as the page sends it: the served Host, the token's cookie, and for other
/// methods than GET the page's Origin.
fn call(gui: &Gui, method: &str, url: &str) -> Response {
    let mut r = Request::new(method, url)
        .header("Host", ADDR)
        .header("Cookie", &format!("openptv-gui-token-8765={TOKEN}"));
    if method != "GET" {
        r = r.header("Origin", &format!("http://{ADDR}"));
    }
    gui.handle(&r)
}

fn get(gui: &Gui, url: &str) -> Response {
    call(gui, "GET", url)
}

fn post(gui: &Gui, url: &str) -> Response {
    call(gui, "POST", url)
}

#[test]
fn experiment_image_and_detection_on_the_fly() {
    let out = tempfile::tempdir().unwrap();
    let gui = gui_with_out(out.path());
    let e = get(&gui, "/api/experiment").body_json().unwrap();
    assert_eq!(e["num_cams"], 4);
    assert_eq!(
        (e["imx"].as_u64(), e["imy"].as_u64()),
        (Some(1280), Some(1024))
    );
    assert_eq!(e["cameras"].as_array().unwrap().len(), 4);

    // The PNG holds exactly the image's pixels.
    let r = get(&gui, "/api/image?cam=2&frame=10001");
    assert_eq!((r.status, r.content_type), (200, "image/png"));
    let png = image::load_from_memory(&r.body).unwrap().to_luma8();
    let Image::U8(orig) = read_image(&cavity().join("img/cam3.10001")).unwrap() else {
        panic!("8-bit image expected")
    };
    assert_eq!(png.as_raw(), orig.data());
    let hp = get(&gui, "/api/image?cam=2&frame=10001&hp=1");
    assert_eq!(hp.status, 200);
    assert_ne!(hp.body, r.body);

    // No _targets under the results folder yet: detected on the fly, equal to liboptv's.
    let t = get(&gui, "/api/targets?cam=1&frame=10002")
        .body_json()
        .unwrap();
    assert_eq!(t["source"], "detected");
    let want = read_targets(&cavity().join("reference_liboptv/detect/cam2.10002_targets")).unwrap();
    let got = t["targets"].as_array().unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        // The reference file holds 4 decimals.
        assert!((g[0].as_f64().unwrap() - w.x).abs() < 6e-5);
        assert!((g[1].as_f64().unwrap() - w.y).abs() < 6e-5);
        assert_eq!(g[2].as_i64().unwrap(), w.n as i64);
        assert_eq!(g[3].as_i64().unwrap(), w.sumg as i64);
    }

    // Bad requests say what is wrong.
    let r = get(&gui, "/api/targets?cam=7&frame=10002");
    assert_eq!(r.status, 400);
    assert!(r.body_json().unwrap()["error"]
        .as_str()
        .unwrap()
        .contains("camera 7"));
    assert_eq!(get(&gui, "/api/image?cam=x&frame=1").status, 400);
    assert_eq!(get(&gui, "/api/image?cam=0").status, 400);
    assert_eq!(get(&gui, "/api/image?cam=0&frame=99").status, 404);
    assert_eq!(get(&gui, "/api/points?frame=10001").status, 404);
    assert_eq!(call(&gui, "DELETE", "/api/run").status, 405);
    assert_eq!(get(&gui, "/nowhere").status, 404);
    let page = get(&gui, "/");
    assert!(String::from_utf8(page.body)
        .unwrap()
        .contains("/api/experiment"));
}

/// "Run" writes what `openptv run --out` writes (liboptv's backward-pass files), and then
/// stats, points, trajectories and the exports read them back.
#[test]
fn run_then_results() {
    let out = tempfile::tempdir().unwrap();
    let gui = gui_with_out(out.path());
    let s = get(&gui, "/api/stats").body_json().unwrap();
    assert!(s["frames"][0]["points"].is_null());
    let r = post(&gui, "/api/run?first=10000&last=10004");
    assert_eq!(r.status, 202, "{:?}", r.body_json());
    // A second run is refused while one runs.
    assert_eq!(post(&gui, "/api/run").status, 409);
    let t0 = Instant::now();
    while gui.run_state().running {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "run did not finish"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = gui.run_state();
    assert!(st.error.is_none(), "{:?}", st.error);
    assert_eq!(st.stage, "track_backward");
    for f in 10000..=10004 {
        for name in ["rt_is", "ptv_is", "added"] {
            let got = std::fs::read(out.path().join(format!("res/{name}.{f}"))).unwrap();
            let want =
                std::fs::read(cavity().join(format!("reference_liboptv/backward/{name}.{f}")))
                    .unwrap();
            assert!(got == want, "{name}.{f} differs from liboptv's");
        }
    }
    let p = get(&gui, "/api/points?frame=10003").body_json().unwrap();
    let rt =
        std::fs::read_to_string(cavity().join("reference_liboptv/backward/rt_is.10003")).unwrap();
    let n: usize = rt.lines().next().unwrap().trim().parse().unwrap();
    assert_eq!(p["points"].as_array().unwrap().len(), n);
    assert_eq!(p["points"][0].as_array().unwrap().len(), 3 + 4);

    // The results of the run now feed the other routes (sequence.par's range 10001..10004).
    let s = get(&gui, "/api/stats").body_json().unwrap();
    let f0 = &s["frames"][0];
    assert_eq!(f0["frame"], 10001);
    assert!(f0["targets"]
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v.as_u64().unwrap() > 0));
    let tr = get(&gui, "/api/trajectories?first=10000&last=10004&min_len=2")
        .body_json()
        .unwrap();
    // 962 trajectories of 2+ frames: flowtracks' count on liboptv's files (export_cli.rs).
    assert_eq!(tr["trajectories"].as_array().unwrap().len(), 962);
    let csv = get(&gui, "/api/export.csv?first=10000&last=10004");
    assert_eq!(csv.download.as_deref(), Some("trajectories.csv"));
    assert_eq!(
        String::from_utf8(csv.body).unwrap().lines().count(),
        1 + 2775
    );
    let t = get(&gui, "/api/targets?cam=0&frame=10001")
        .body_json()
        .unwrap();
    assert_eq!(t["source"], "file");
    // A reversed range is refused.
    assert_eq!(post(&gui, "/api/run?first=10004&last=10000").status, 400);
}

/// Distance (px) from `p` to the polyline `pts`.
fn dist_to_polyline(p: [f64; 2], pts: &[serde_json::Value]) -> f64 {
    let xy = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    pts.windows(2)
        .map(|w| {
            let (a, b) = (xy(&w[0]), xy(&w[1]));
            let d = [b[0] - a[0], b[1] - a[1]];
            let l2 = d[0] * d[0] + d[1] * d[1];
            let t = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0);
            let q = [a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]];
            (q[0] * q[0] + q[1] * q[1]).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The epipolar curves of a target pass by its partners: for every quadruplet of liboptv's
/// frame 10001 (rt_is rows with all 4 targets), the curve of its camera-1 target in each
/// other camera passes within the correspondence band (eps0 = 0.2 mm = 16.7 px of
/// 0.012 mm pixels; liboptv matched them with that tolerance) of the partner target.
/// Trajectories projected into a camera are the library's projections.
#[test]
fn epipolar_curves_and_projected_trajectories_meet_the_targets() {
    let c = cavity();
    let out = tempfile::tempdir().unwrap();
    std::fs::create_dir(out.path().join("res")).unwrap();
    for e in std::fs::read_dir(c.join("reference_liboptv/backward")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), out.path().join("res").join(e.file_name())).unwrap();
    }
    let gui = gui_with_out(out.path());
    let targets: Vec<Vec<openptv::target::Target>> = (1..=4)
        .map(|k| {
            read_targets(&c.join(format!(
                "reference_liboptv/sequence/../detect/cam{k}.10001_targets"
            )))
            .unwrap()
        })
        .collect();
    let rt = std::fs::read_to_string(c.join("reference_liboptv/sequence/rt_is.10001")).unwrap();
    let mut dists = Vec::new();
    for line in rt.lines().skip(1) {
        let f: Vec<i64> = line
            .split_whitespace()
            .skip(4)
            .map(|v| v.parse().unwrap())
            .collect();
        if f.iter().any(|&p| p < 0) {
            continue;
        }
        let t0 = &targets[0][f[0] as usize];
        let e = get(
            &gui,
            &format!("/api/epipolar?cam=0&x={}&y={}&n=40", t0.x, t0.y),
        )
        .body_json()
        .unwrap();
        let curves = e["curves"].as_array().unwrap();
        assert_eq!(curves.len(), 3);
        for cv in curves {
            let k = cv["cam"].as_u64().unwrap() as usize;
            let tk = &targets[k][f[k] as usize];
            dists.push(dist_to_polyline(
                [tk.x, tk.y],
                cv["points"].as_array().unwrap(),
            ));
        }
        if dists.len() >= 300 {
            break;
        }
    }
    assert!(dists.len() >= 300, "{}", dists.len());
    dists.sort_by(f64::total_cmp);
    let (median, worst) = (dists[dists.len() / 2], dists[dists.len() - 1]);
    eprintln!(
        "epipolar: median {median:.2} px, worst {worst:.2} px over {} curves",
        dists.len()
    );
    assert!(worst < 0.2 / 0.012, "worst distance {worst} px");
    assert!(median < 3.0, "median distance {median} px");

    // Trajectory points projected into camera 2 (index 1): liboptv's point_to_pixel (bitwise
    // equal to optv's, crates/openptv/tests/geometry_vs_optv.rs) of each point, with that
    // camera's calibration. (How close they land to the targets is the calibration's
    // business: optv's own projection of test_cavity's quadruplets misses their targets by
    // 4.4 px in the median.)
    let tr = get(
        &gui,
        "/api/trajectories?first=10000&last=10004&min_len=2&cam=1",
    )
    .body_json()
    .unwrap();
    let exp = Experiment::load(&c).unwrap();
    let mut n = 0;
    for t in tr["trajectories"].as_array().unwrap() {
        let (pos, px) = (t["pos"].as_array().unwrap(), t["px"].as_array().unwrap());
        assert_eq!(pos.len(), px.len());
        for (p, q) in pos.iter().zip(px) {
            let p: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let (x, y) =
                openptv::projection::point_to_pixel([p[0], p[1], p[2]], &exp.cals[1], &exp.control);
            // serde_json's default float parser may miss the last bit.
            assert!((q[0].as_f64().unwrap() - x).abs() < 1e-9);
            assert!((q[1].as_f64().unwrap() - y).abs() < 1e-9);
            n += 1;
        }
    }
    assert_eq!(n, 2775);
    let plain = get(&gui, "/api/trajectories?first=10000&last=10004")
        .body_json()
        .unwrap();
    assert!(plain["trajectories"][0].get("px").is_none());
    assert_eq!(get(&gui, "/api/epipolar?cam=0&x=1&y=nan").status, 400);
    assert_eq!(get(&gui, "/api/epipolar?cam=9&x=1&y=1").status, 400);
}

/// Detection tuning: `detect=1` with overrides runs `targ_rec` with them (nothing written);
/// a higher threshold finds fewer targets, each brighter than it; the values used are
/// reported back; without overrides it equals liboptv's detection.
#[test]
fn detection_tuning_overrides_targ_rec() {
    let out = tempfile::tempdir().unwrap();
    let gui = gui_with_out(out.path());
    let base = get(&gui, "/api/targets?cam=0&frame=10001&detect=1")
        .body_json()
        .unwrap();
    let want = read_targets(&cavity().join("reference_liboptv/detect/cam1.10001_targets")).unwrap();
    assert_eq!(base["targets"].as_array().unwrap().len(), want.len());
    assert_eq!(base["targ_rec"]["gvthres"], 9);
    let tuned = get(
        &gui,
        "/api/targets?cam=0&frame=10001&detect=1&gvthres=40&sumg_min=300",
    )
    .body_json()
    .unwrap();
    let t = tuned["targets"].as_array().unwrap();
    assert!(
        !t.is_empty() && t.len() < want.len(),
        "{} vs {}",
        t.len(),
        want.len()
    );
    assert!(t.iter().all(|r| r[3].as_i64().unwrap() > 300));
    assert_eq!(tuned["targ_rec"]["gvthres"], 40);
    assert_eq!(tuned["targ_rec"]["sumg_min"], 300);
    assert_eq!(
        get(&gui, "/api/targets?cam=0&frame=10001&detect=1&nnmin=x").status,
        400
    );
    assert_eq!(
        get(&gui, "/api/targets?cam=0&frame=10001&detect=1&gvthres=-1").status,
        400
    );
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0);
}

/// "Run" with a dense method (`openptv run --method ipr`, configured from the
/// experiment) writes its rt_is under `res/`, with as many rows as the run reports; an
/// unknown method is refused and starts nothing.
#[test]
fn run_with_a_dense_method() {
    let out = tempfile::tempdir().unwrap();
    let gui = gui_with_out(out.path());
    assert_eq!(
        post(&gui, "/api/run?first=10002&last=10002&method=tomo").status,
        400
    );
    assert!(!gui.run_state().running);
    let r = post(&gui, "/api/run?first=10002&last=10002&method=ipr");
    assert_eq!(r.status, 202, "{:?}", r.body_json());
    let t0 = Instant::now();
    while gui.run_state().running {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "run did not finish"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let st = gui.run_state();
    assert!(st.error.is_none(), "{:?}", st.error);
    // The refused request started nothing: this is the first run.
    assert_eq!(st.runs, 1);
    let msg = st.message.unwrap();
    assert!(msg.contains("(ipr)"), "{msg}");
    let recs = openptv::formats::results::read_rt_is(&out.path().join("res/rt_is.10002")).unwrap();
    assert!(
        msg.contains(&format!(": {} particles", recs.len())),
        "{msg}"
    );
    assert!(recs.len() > 1000, "{}", recs.len());
    assert!(recs.iter().all(|r| r.p.iter().all(|&p| p == -1)));
}

/// An image splitter (data/pyptv_test_splitter, YAML `ptv.splitter`): the image route shows
/// the camera's view of the one image and the detection runs on it, as PyPTV's splitter
/// plugin (its `_targets` from tools/gen_splitter_fixtures.py).
#[test]
fn splitter_views_in_image_and_targets_routes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/pyptv_test_splitter");
    let exp = Experiment::load_with_params(&dir, &dir.join("parameters_Run1.yaml")).unwrap();
    assert!(exp.splitter);
    let out = tempfile::tempdir().unwrap();
    let gui = Gui::with_out_root(exp, out.path().to_path_buf(), access());
    let r = get(&gui, "/api/image?cam=2&frame=1000001");
    assert_eq!((r.status, r.content_type), (200, "image/png"));
    let png = image::load_from_memory(&r.body).unwrap().to_luma8();
    let Image::U8(whole) = read_image(&dir.join("img/C001H001S0001000001.tif")).unwrap() else {
        panic!("8-bit image expected")
    };
    // Camera 3 is the bottom-right quadrant.
    assert_eq!(png.dimensions(), (512, 512));
    for (x, y) in [(0, 0), (100, 200), (511, 511)] {
        assert_eq!(
            Some(png.get_pixel(x, y)[0]),
            whole.get(512 + x as usize, 512 + y as usize)
        );
    }
    let t = get(&gui, "/api/targets?cam=2&frame=1000001")
        .body_json()
        .unwrap();
    assert_eq!(t["source"], "detected");
    let want = read_targets(&dir.join("reference_pyptv/img/cam3.1000001_targets")).unwrap();
    let got = t["targets"].as_array().unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert!((g[0].as_f64().unwrap() - w.x).abs() < 6e-5);
        assert!((g[1].as_f64().unwrap() - w.y).abs() < 6e-5);
        assert_eq!(g[3].as_i64().unwrap(), w.sumg as i64);
    }
}
