//! The parameter editor's routes (`GET/POST /api/params`) on a copy of test_cavity in a
//! temporary folder (data/ is never written): edits land in the files in their format,
//! the untouched lines and files stay byte-identical, old files are kept as `.bck`, an
//! invalid value names its field and writes nothing, and the GUI's experiment is reloaded.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::Experiment;
use openptv::formats::parameter_set::ParameterSet;
use openptv::formats::yaml::read_yaml;
use openptv_gui::{Access, Gui, Request, Response, Token};
use serde_json::{json, Value};

const TOKEN: &str = "test-token-8b1f0c3e";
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

/// A copy of test_cavity's parameters, calibrations, images and YAML files.
fn experiment_copy() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    for sub in ["parameters", "cal", "img"] {
        copy_dir(&cavity().join(sub), &d.path().join(sub));
    }
    std::fs::copy(
        cavity().join("parameters_Run1.yaml"),
        d.path().join("parameters_Run1.yaml"),
    )
    .unwrap();
    d
}

fn gui(exp: Experiment, out: &Path) -> Gui {
    let access = Access::new(Token::new(TOKEN).unwrap(), ADDR.parse().unwrap());
    Gui::with_out_root(exp, out.to_path_buf(), access)
}

fn request(method: &str, url: &str) -> Request {
    Request::new(method, url)
        .header("Host", ADDR)
        .header("Cookie", &format!("openptv-gui-token-8765={TOKEN}"))
}

fn get(gui: &Gui, url: &str) -> Response {
    gui.handle(&request("GET", url))
}

/// `POST /api/params` as the page sends it.
fn save(gui: &Gui, changes: &Value) -> Response {
    gui.handle(
        &request("POST", "/api/params")
            .header("Origin", &format!("http://{ADDR}"))
            .header("Content-Type", "application/json")
            .with_body(changes.to_string()),
    )
}

/// Every file of `dir` (not recursive) with its bytes.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn field<'a>(params: &'a Value, id: &str) -> &'a Value {
    params["groups"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|g| g["fields"].as_array().unwrap())
        .find(|f| f["id"] == id)
        .unwrap_or_else(|| panic!("no field {id}"))
}

#[test]
fn lists_every_file_and_field_with_its_meaning() {
    let d = experiment_copy();
    let out = tempfile::tempdir().unwrap();
    let g = gui(Experiment::load(d.path()).unwrap(), out.path());
    let r = get(&g, "/api/params");
    assert_eq!(r.status, 200);
    let p = r.body_json().unwrap();
    assert_eq!(p["format"], "par");
    let files: Vec<&str> = p["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["file"].as_str().unwrap())
        .collect();
    for f in [
        "ptv.par",
        "sequence.par",
        "criteria.par",
        "targ_rec.par",
        "track.par",
        "cal_ori.par",
        "detect_plate.par",
        "orient.par",
        "man_ori.par",
        "man_ori.dat",
        "sortgrid.par",
        "dumbbell.par",
        "shaking.par",
        "examine.par",
        "multi_planes.par",
        "unsharp_mask.par",
        "pft_version.par",
    ] {
        assert!(files.contains(&f), "{f} missing from {files:?}");
    }
    // Every field has its meaning from the table.
    for g in p["groups"].as_array().unwrap() {
        for f in g["fields"].as_array().unwrap() {
            assert!(
                !f["meaning"].as_str().unwrap().is_empty(),
                "no meaning for {}",
                f["id"]
            );
        }
    }
    // The fields of a file in the order of the file (the table's order).
    let track: Vec<&str> = p["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["file"] == "track.par")
        .unwrap()["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        track,
        [
            "track.dvxmin",
            "track.dvxmax",
            "track.dvymin",
            "track.dvymax",
            "track.dvzmin",
            "track.dvzmax",
            "track.angle",
            "track.dacc",
            "track.flagNewParticles"
        ]
    );
    let t = field(&p, "targ_rec.gvthres.0");
    assert_eq!(
        (t["value"].as_i64(), t["kind"].as_str()),
        (Some(9), Some("int"))
    );
    assert_eq!(t["unit"], "grey value");
    assert_eq!(t["file"], "targ_rec.par");
    let v = field(&p, "track.dvxmin");
    assert_eq!(
        (v["value"].as_f64(), v["kind"].as_str()),
        (Some(-15.5), Some("float"))
    );
    assert_eq!(v["unit"], "mm/frame");
    assert_eq!(field(&p, "num_cams")["readonly"], true);
    assert_eq!(field(&p, "ptv.splitter")["file"], "pyptv_extra.yaml");
}

#[test]
fn edits_detection_and_tracking_parameters_in_the_par_files() {
    let d = experiment_copy();
    let params = d.path().join("parameters");
    let out = tempfile::tempdir().unwrap();
    let g = gui(Experiment::load(d.path()).unwrap(), out.path());
    let before = snapshot(&params);
    let targ = lines(&params.join("targ_rec.par"));
    let track = lines(&params.join("track.par"));
    let detected = |g: &Gui| {
        get(g, "/api/targets?cam=0&frame=10001")
            .body_json()
            .unwrap()["targets"]
            .as_array()
            .unwrap()
            .len()
    };
    let n_before = detected(&g);

    let r = save(
        &g,
        &json!({ "targ_rec.gvthres.0": "40", "track.dvxmin": -12.25, "track.dvxmax": "15.5" }),
    );
    assert_eq!(r.status, 200, "{:?}", r.body_json());
    let j = r.body_json().unwrap();
    assert_eq!(j["written"].as_array().unwrap().len(), 2, "{j}");
    assert_eq!(j["backups"].as_array().unwrap().len(), 2, "{j}");

    // targ_rec.par: line 1 (camera 1's threshold) is 40, every other line as it was.
    let targ2 = lines(&params.join("targ_rec.par"));
    assert_eq!(targ2[0], "40");
    assert_eq!(targ2[1..], targ[1..]);
    // track.par: dvxmin (line 1) is -12.25; dvxmax was given unchanged: as it was.
    let track2 = lines(&params.join("track.par"));
    assert_eq!(track2[0], "-12.25");
    assert_eq!(track2[1..], track[1..]);
    // The old files are the backups; every other file is untouched and has no backup.
    let after = snapshot(&params);
    for (name, bytes) in &before {
        match name.as_str() {
            "targ_rec.par" | "track.par" => {
                let bck = after
                    .iter()
                    .find(|(n, _)| *n == format!("{name}.bck"))
                    .unwrap_or_else(|| panic!("no {name}.bck"));
                assert_eq!(&bck.1, bytes, "{name}.bck holds the old file");
            }
            _ => assert_eq!(
                after.iter().find(|(n, _)| n == name).map(|x| &x.1),
                Some(bytes),
                "{name} changed"
            ),
        }
    }
    assert_eq!(after.len(), before.len() + 2);

    // The GUI's experiment is reloaded: the new values, a detection with the new threshold.
    let e = g.experiment();
    assert_eq!(e.targets.gvthres[0], 40);
    assert_eq!(e.track.dvxmin, -12.25);
    let n_after = detected(&g);
    assert!(
        n_after < n_before,
        "{n_after} targets at threshold 40 vs {n_before} at 9"
    );
    let p = get(&g, "/api/params").body_json().unwrap();
    assert_eq!(field(&p, "targ_rec.gvthres.0")["value"], 40);
    // The library reads the folder back with the new values.
    let ps = ParameterSet::load_dir(&params).unwrap();
    assert_eq!((ps.targ_rec.gvthres[0], ps.track.dvxmin), (40, -12.25));

    // Saving the same values again writes nothing.
    let r = save(&g, &json!({ "targ_rec.gvthres.0": 40 }));
    assert_eq!(r.status, 200);
    assert_eq!(r.body_json().unwrap()["written"], json!([]));
}

#[test]
fn invalid_values_name_their_field_and_write_nothing() {
    let d = experiment_copy();
    let params = d.path().join("parameters");
    let out = tempfile::tempdir().unwrap();
    let g = gui(Experiment::load(d.path()).unwrap(), out.path());
    let before = snapshot(&params);
    let cases = [
        (
            json!({ "targ_rec.nnmin": -3, "targ_rec.gvthres.1": 10 }),
            "targ_rec.nnmin",
            "out of range",
        ),
        (
            json!({ "track.dvxmin": "abc" }),
            "track.dvxmin",
            "not a number",
        ),
        (
            json!({ "targ_rec.nnmax": "2.5" }),
            "targ_rec.nnmax",
            "not an integer",
        ),
        (
            json!({ "targ_rec.gvthres.0": 70000 }),
            "targ_rec.gvthres.0",
            "<= 65535",
        ),
        (
            json!({ "targ_rec.nnmin": 600 }),
            "targ_rec.nnmin",
            "above nnmax",
        ),
        (
            json!({ "sequence.first": 10010 }),
            "sequence.first",
            "above last",
        ),
        (
            json!({ "track.dvxmax": -20 }),
            "track.dvxmax",
            "above dvxmax",
        ),
        (
            json!({ "ptv.hp_flag": "maybe" }),
            "ptv.hp_flag",
            "not a flag",
        ),
        (
            json!({ "ptv.img_cal.0": "cal/cam 1.tif" }),
            "ptv.img_cal.0",
            "no spaces",
        ),
        (json!({ "num_cams": 3 }), "num_cams", "not editable"),
        (
            json!({ "track.nosuch": 1 }),
            "track.nosuch",
            "no such parameter",
        ),
        (
            json!({ "ptv.chfield": 1, "ptv.imx": 0 }),
            "ptv.imx",
            "out of range",
        ),
    ];
    for (changes, id, message) in cases {
        let r = save(&g, &changes);
        assert_eq!(r.status, 400, "{changes}: {:?}", r.body_json());
        let j = r.body_json().unwrap();
        let m = j["fields"][id]
            .as_str()
            .unwrap_or_else(|| panic!("{changes}: {j}"));
        assert!(m.contains(message), "{changes}: {m}");
        assert_eq!(snapshot(&params), before, "{changes} changed a file");
    }
    // The valid field of a refused request has no message, and was not written either.
    let r = save(
        &g,
        &json!({ "targ_rec.nnmin": -3, "targ_rec.gvthres.1": 10 }),
    );
    assert!(r.body_json().unwrap()["fields"]
        .get("targ_rec.gvthres.1")
        .is_none());
    assert_eq!(g.experiment().targets.gvthres[1], 9);
    // Not JSON, not an object, not application/json: refused.
    let bad = request("POST", "/api/params")
        .header("Origin", &format!("http://{ADDR}"))
        .header("Content-Type", "application/json")
        .with_body("targ_rec.nnmin=3");
    assert_eq!(g.handle(&bad).status, 400);
    let form = request("POST", "/api/params")
        .header("Origin", &format!("http://{ADDR}"))
        .header("Content-Type", "application/x-www-form-urlencoded")
        .with_body(r#"{"targ_rec.nnmin": 3}"#);
    assert_eq!(g.handle(&form).status, 415);
    // From another origin: 403 before any route runs.
    let foreign = request("POST", "/api/params")
        .header("Origin", "http://evil.example")
        .header("Content-Type", "application/json")
        .with_body(r#"{"targ_rec.gvthres.0": 50}"#);
    assert_eq!(g.handle(&foreign).status, 403);
    assert_eq!(snapshot(&params), before);
}

#[test]
fn yaml_parameters_are_edited_and_written_as_yaml() {
    let d = experiment_copy();
    let yaml = d.path().join("parameters_Run1.yaml");
    let original = std::fs::read(&yaml).unwrap();
    let folder = snapshot(&d.path().join("parameters"));
    let out = tempfile::tempdir().unwrap();
    let g = gui(
        Experiment::load_with_params(d.path(), &yaml).unwrap(),
        out.path(),
    );
    let p = get(&g, "/api/params").body_json().unwrap();
    assert_eq!(p["format"], "yaml");
    assert_eq!(
        field(&p, "targ_rec.gvthres.0")["file"],
        "parameters_Run1.yaml"
    );
    // Invalid: nothing written.
    let r = save(&g, &json!({ "track.angle": 500 }));
    assert_eq!(r.status, 400);
    assert!(r.body_json().unwrap()["fields"]["track.angle"].is_string());
    assert_eq!(std::fs::read(&yaml).unwrap(), original);

    let r = save(
        &g,
        &json!({ "targ_rec.gvthres.0": 33, "track.dvxmin": -11 }),
    );
    assert_eq!(r.status, 200, "{:?}", r.body_json());
    // Still YAML, with exactly the two values changed.
    let mut expected = read_yaml(&cavity().join("parameters_Run1.yaml")).unwrap();
    expected.targ_rec.gvthres[0] = 33;
    expected.track.dvxmin = -11.0;
    assert_eq!(read_yaml(&yaml).unwrap(), expected);
    assert!(std::fs::read_to_string(&yaml)
        .unwrap()
        .contains("targ_rec:\n"));
    assert_eq!(
        std::fs::read(d.path().join("parameters_Run1.yaml.bck")).unwrap(),
        original
    );
    // The .par folder beside it is not touched; the experiment is reloaded from the YAML.
    assert_eq!(snapshot(&d.path().join("parameters")), folder);
    assert_eq!(g.experiment().targets.gvthres[0], 33);
    assert_eq!(g.experiment().track.dvxmin, -11.0);
}

/// `POST /api/params` under the access rules: without the token, with a foreign Host or
/// Origin, or without Origin and Authorization: 403 and no file changed; a script with the
/// token in `Authorization` (no Origin) is answered.
#[test]
fn refused_saves_change_nothing() {
    let d = experiment_copy();
    let params = d.path().join("parameters");
    let out = tempfile::tempdir().unwrap();
    let g = gui(Experiment::load(d.path()).unwrap(), out.path());
    let before = snapshot(&params);
    let body = r#"{"targ_rec.gvthres.0": 50}"#;
    let post = || {
        Request::post("/api/params")
            .header("Content-Type", "application/json")
            .with_body(body)
    };
    let origin = format!("http://{ADDR}");
    let cookie = format!("openptv-gui-token-8765={TOKEN}");
    let refused = [
        (
            "no token",
            post().header("Host", ADDR).header("Origin", &origin),
        ),
        (
            "wrong token",
            post()
                .header("Host", ADDR)
                .header("Origin", &origin)
                .header("Cookie", "openptv-gui-token-8765=nope"),
        ),
        (
            "foreign Host",
            post()
                .header("Host", "evil.example:8765")
                .header("Origin", "http://evil.example:8765")
                .header("Cookie", &cookie),
        ),
        (
            "foreign Origin",
            post()
                .header("Host", ADDR)
                .header("Origin", "http://127.0.0.1:9999")
                .header("Cookie", &cookie),
        ),
        (
            "no Origin, cookie only",
            post().header("Host", ADDR).header("Cookie", &cookie),
        ),
    ];
    for (why, r) in refused {
        assert_eq!(g.handle(&r).status, 403, "{why}");
        assert_eq!(snapshot(&params), before, "{why}: a file changed");
    }
    assert_eq!(g.experiment().targets.gvthres[0], 9);
    let script = post()
        .header("Host", ADDR)
        .header("Authorization", &format!("token {TOKEN}"));
    let r = g.handle(&script);
    assert_eq!(r.status, 200, "{:?}", r.body_json());
    assert_eq!(lines(&params.join("targ_rec.par"))[0], "50");
}
