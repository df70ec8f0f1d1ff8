//! The GUI's access rules (token, Host, Origin) on every route, without a network and over
//! a real socket, and the routes' file handling: nothing is read or written outside the
//! experiment folder and the results folder, and a refused request changes nothing.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use openptv::formats::experiment::Experiment;
use openptv_gui::{Access, Gui, Request, RunState, Server, Token};

const TOKEN: &str = "0123456789abcdef0123456789abcdef";
const ADDR: &str = "127.0.0.1:8765";

/// Every route, with the query of a valid request.
/// (`POST /api/params` writes the experiment's parameter files: its refusals are tested on
/// a copy of test_cavity in params.rs.)
const ROUTES: [(&str, &str); 15] = [
    ("GET", "/"),
    ("GET", "/index.html"),
    ("GET", "/api/experiment"),
    ("GET", "/api/image?cam=0&frame=10001"),
    ("GET", "/api/targets?cam=0&frame=10001"),
    ("GET", "/api/targets?cam=0&frame=10001&detect=1&gvthres=20"),
    ("GET", "/api/points?frame=10001"),
    ("GET", "/api/trajectories?first=10001&last=10002"),
    ("GET", "/api/epipolar?cam=0&x=600&y=500"),
    ("GET", "/api/stats"),
    ("GET", "/api/run"),
    ("POST", "/api/run?first=10001&last=10002"),
    ("GET", "/api/params"),
    ("GET", "/api/export.csv"),
    ("GET", "/api/export.vtk"),
];

fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

fn gui(out: &Path, addr: SocketAddr) -> Gui {
    Gui::with_out_root(
        Experiment::load(&cavity()).unwrap(),
        out.to_path_buf(),
        Access::new(Token::new(TOKEN).unwrap(), addr),
    )
}

/// Every file under `dir` with its size and modification time.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, (u64, SystemTime)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let m = e.metadata().unwrap();
            if m.is_dir() {
                stack.push(e.path());
            } else {
                out.insert(e.path(), (m.len(), m.modified().unwrap()));
            }
        }
    }
    out
}

fn wait_for_run(gui: &Gui) -> RunState {
    let t0 = Instant::now();
    while gui.run_state().running {
        assert!(t0.elapsed() < Duration::from_secs(120), "run did not end");
        std::thread::sleep(Duration::from_millis(20));
    }
    gui.run_state()
}

/// The page's own requests: Host, cookie, Origin on POST.
fn page_request(method: &str, url: &str) -> Request {
    let r = Request::new(method, url)
        .header("Host", ADDR)
        .header("Cookie", &format!("openptv-gui-token-8765={TOKEN}"));
    if method == "GET" {
        r
    } else {
        r.header("Origin", &format!("http://{ADDR}"))
    }
}

/// Without the token, with a wrong one, with a foreign Host (DNS rebinding), and POSTs
/// with a foreign or no Origin: 403 on every route, before the route runs (no run
/// starts, nothing is written); the same requests done right are answered.
#[test]
fn refused_requests_change_nothing() {
    let out = tempfile::tempdir().unwrap();
    let gui = gui(out.path(), ADDR.parse().unwrap());
    let host = |r: Request| r.header("Host", ADDR);
    let cookie = |r: Request, t: &str| r.header("Cookie", &format!("openptv-gui-token-8765={t}"));
    for (method, url) in ROUTES {
        let sep = if url.contains('?') { '&' } else { '?' };
        let origin = |r: Request| {
            if method == "POST" {
                r.header("Origin", &format!("http://{ADDR}"))
            } else {
                r
            }
        };
        let bad: Vec<(&str, Request)> = vec![
            ("no token", origin(host(Request::new(method, url)))),
            (
                "wrong token in the query",
                origin(host(Request::new(
                    method,
                    &format!("{url}{sep}token={}", &TOKEN[1..]),
                ))),
            ),
            (
                "wrong token in the header",
                origin(host(Request::new(method, url)))
                    .header("Authorization", &format!("token {TOKEN}0")),
            ),
            (
                "wrong token in the cookie",
                origin(cookie(host(Request::new(method, url)), "0123")),
            ),
            (
                "empty token",
                origin(host(Request::new(method, &format!("{url}{sep}token=")))),
            ),
            (
                "foreign Host",
                origin(
                    cookie(Request::new(method, url), TOKEN).header("Host", "evil.example:8765"),
                ),
            ),
            (
                "rebound name with the port",
                origin(
                    cookie(Request::new(method, url), TOKEN)
                        .header("Host", "127.0.0.1.evil.example:8765"),
                ),
            ),
            (
                "other port in Host",
                origin(cookie(Request::new(method, url), TOKEN).header("Host", "127.0.0.1:8766")),
            ),
            ("no Host", origin(cookie(Request::new(method, url), TOKEN))),
        ];
        for (why, req) in bad {
            let r = gui.handle(&req);
            assert_eq!(r.status, 403, "{why}: {method} {url}");
            assert!(r.headers.is_empty(), "{why}: {method} {url}: no cookie");
            assert!(
                !String::from_utf8_lossy(&r.body).contains("openptv</title>"),
                "{why}: no page"
            );
        }
        if method == "POST" {
            for (why, req) in [
                (
                    "foreign Origin",
                    cookie(host(Request::post(url)), TOKEN).header("Origin", "http://evil.example"),
                ),
                (
                    "foreign Origin, token in the query",
                    host(Request::post(&format!("{url}&token={TOKEN}")))
                        .header("Origin", "http://evil.example"),
                ),
                (
                    "foreign Origin, token in the header",
                    host(Request::post(url))
                        .header("Authorization", &format!("token {TOKEN}"))
                        .header("Origin", "http://127.0.0.1:9999"),
                ),
                ("no Origin", cookie(host(Request::post(url)), TOKEN)),
                (
                    "no Origin, token in the query",
                    host(Request::post(&format!("{url}&token={TOKEN}"))),
                ),
                (
                    "Origin null",
                    cookie(host(Request::post(url)), TOKEN).header("Origin", "null"),
                ),
            ] {
                assert_eq!(gui.handle(&req).status, 403, "{why}");
            }
        }
    }
    assert_eq!(
        gui.run_state(),
        RunState::default(),
        "a refused POST started a run"
    );
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        std::fs::read_dir(out.path()).unwrap().count(),
        0,
        "a refused request wrote"
    );

    // The same routes with the token: answered (200, or 404 where the results are missing;
    // the run last, so that no route reads files it is writing).
    let (gets, posts): (Vec<_>, Vec<_>) = ROUTES.iter().partition(|(m, _)| *m == "GET");
    for &(method, url) in gets.iter().chain(&posts) {
        let r = gui.handle(&page_request(method, url));
        assert!(
            matches!(r.status, 200 | 202 | 404),
            "{method} {url}: {} {:?}",
            r.status,
            r.body_json()
        );
    }
    let st = wait_for_run(&gui);
    assert!(st.error.is_none(), "{:?}", st.error);
    assert!(out.path().join("res/rt_is.10002").exists());
    // A script: token in the Authorization header, no Origin.
    let script = Request::post("/api/run?first=10001&last=10001")
        .header("Host", "localhost:8765")
        .header("Authorization", &format!("token {TOKEN}"));
    assert_eq!(gui.handle(&script).status, 202);
    wait_for_run(&gui);
}

/// The page loaded with `?token=` sets the cookie (HttpOnly, SameSite=Strict, per port);
/// loaded with the cookie, it sets none; without either it is refused.
#[test]
fn page_sets_the_cookie() {
    let out = tempfile::tempdir().unwrap();
    let gui = gui(out.path(), ADDR.parse().unwrap());
    let r = gui.handle(&Request::get(&format!("/?token={TOKEN}")).header("Host", ADDR));
    assert_eq!(r.status, 200);
    assert!(r.content_type.starts_with("text/html"));
    assert_eq!(
        r.headers,
        vec![(
            "Set-Cookie".to_string(),
            format!("openptv-gui-token-8765={TOKEN}; Path=/; HttpOnly; SameSite=Strict")
        )]
    );
    let r = gui.handle(&page_request("GET", "/"));
    assert_eq!(r.status, 200);
    assert!(r.headers.is_empty());
    let r = gui.handle(&Request::get("/").header("Host", "localhost:8765"));
    assert_eq!(r.status, 403);
    assert!(String::from_utf8(r.body).unwrap().contains("token"));
    // An API route with ?token= answers, but sets no cookie.
    let r = gui.handle(&Request::get(&format!("/api/stats?token={TOKEN}")).header("Host", ADDR));
    assert_eq!(r.status, 200);
    assert!(r.headers.is_empty());
}

/// No route reads a file named by the request: paths other than the routes are 404 (no
/// file serving, no path resolution), cameras are indices, frames numbers; query values
/// that look like paths are refused as malformed numbers; frame ranges are bounded.
#[test]
fn no_route_names_a_file() {
    let out = tempfile::tempdir().unwrap();
    let before = snapshot(&cavity());
    let gui = gui(out.path(), ADDR.parse().unwrap());
    for path in [
        "/../Cargo.toml",
        "/..%2fCargo.toml",
        "/%2e%2e/%2e%2e/Cargo.toml",
        "//etc/passwd",
        "/etc/passwd",
        "/api/../../Cargo.toml",
        "/api/image/../../../Cargo.toml",
        "/index.html/../parameters/ptv.par",
        "/parameters/ptv.par",
        "/img/cam1.10001",
        "/res/rt_is.10001",
        "/api/",
        "/API/experiment",
        "/api/experiment/",
    ] {
        let r = gui.handle(&page_request("GET", path));
        assert_eq!(r.status, 404, "{path}");
    }
    for url in [
        "/api/image?cam=0&frame=../../../../etc/passwd",
        "/api/image?cam=0&frame=10001/../../x",
        "/api/image?cam=../0&frame=10001",
        "/api/image?cam=-1&frame=10001",
        "/api/image?cam=4&frame=10001",
        "/api/image?cam=18446744073709551616&frame=10001",
        "/api/image?cam=0&frame=%31%30%30%30%31",
        "/api/image?cam=0&frame=10001%00",
        "/api/image?cam=0&frame=2147483648",
        "/api/targets?cam=0&frame=/etc/passwd",
        "/api/targets?cam=0&frame=10001&detect=1&gvthres=../x",
        "/api/points?frame=../../Cargo.toml",
        "/api/points?frame=10001.5",
        "/api/trajectories?first=..&last=10002",
        "/api/trajectories?first=-2147483648&last=2147483647",
        "/api/export.csv?first=-2147483648&last=2147483647",
        "/api/export.vtk?first=10001&last=x",
        "/api/epipolar?cam=0&x=../1&y=1",
        "/api/trajectories?cam=9",
    ] {
        let r = gui.handle(&page_request("GET", url));
        assert_eq!(r.status, 400, "{url}: {:?}", r.body_json());
    }
    for url in [
        "/api/run?first=../../x",
        "/api/run?first=-2147483648&last=2147483647",
    ] {
        assert_eq!(gui.handle(&page_request("POST", url)).status, 400, "{url}");
    }
    // Frames outside the sequence are numbers too: the experiment's own names, missing.
    assert_eq!(
        gui.handle(&page_request("GET", "/api/image?cam=0&frame=-1"))
            .status,
        404
    );
    assert_eq!(gui.run_state(), RunState::default());
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0);
    assert_eq!(snapshot(&cavity()), before, "the experiment folder changed");
}

/// "Run" with a results folder writes only there: the experiment folder is unchanged, and
/// every file written is under the results folder.
#[test]
fn run_writes_only_the_results_folder() {
    let parent = tempfile::tempdir().unwrap();
    let out = parent.path().join("out");
    let before = snapshot(&cavity());
    let gui = gui(&out, ADDR.parse().unwrap());
    let r = gui.handle(&page_request("POST", "/api/run?first=10000&last=10004"));
    assert_eq!(r.status, 202, "{:?}", r.body_json());
    let st = wait_for_run(&gui);
    assert!(st.error.is_none(), "{:?}", st.error);
    for route in ROUTES.iter().filter(|(m, _)| *m == "GET") {
        assert_eq!(
            gui.handle(&page_request("GET", route.1)).status,
            200,
            "{route:?}"
        );
    }
    assert_eq!(snapshot(&cavity()), before, "the experiment folder changed");
    let written = snapshot(&out);
    assert!(written.len() >= 5 * 3 + 5 * 4, "{}", written.len());
    assert!(written.keys().all(|p| p.starts_with(&out)));
    assert_eq!(
        std::fs::read_dir(parent.path()).unwrap().count(),
        1,
        "written next to the results folder"
    );
}

/// "Run" on a results folder that another run holds (`OutputLock`, as `openptv run --out`
/// takes it) fails with the holder named and writes nothing; once released it runs.
#[test]
fn run_on_a_locked_results_folder_is_refused() {
    use openptv::pipeline::lock::{OutputLock, LOCK_FILE};
    let parent = tempfile::tempdir().unwrap();
    let out = parent.path().join("out");
    let lock = OutputLock::acquire(&out, "openptv run elsewhere --out out").unwrap();
    let gui = gui(&out, ADDR.parse().unwrap());
    let r = gui.handle(&page_request("POST", "/api/run?first=10000&last=10004"));
    assert_eq!(r.status, 202, "{:?}", r.body_json());
    let st = wait_for_run(&gui);
    let e = st.error.expect("refused");
    assert!(e.contains("in use by another run"), "{e}");
    assert!(e.contains("`openptv run elsewhere --out out`"), "{e}");
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, [LOCK_FILE], "written while locked");
    drop(lock);
    let r = gui.handle(&page_request("POST", "/api/run?first=10000&last=10004"));
    assert_eq!(r.status, 202, "{:?}", r.body_json());
    let st = wait_for_run(&gui);
    assert!(st.error.is_none(), "{:?}", st.error);
    assert!(out.join("res/ptv_is.10003").exists());
}

/// One HTTP/1.0 exchange: status, header lines (lower case), body.
fn http(addr: SocketAddr, request: &str) -> (u16, Vec<String>, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let mut lines = head.lines();
    let status = lines
        .next()
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("no status line: {text}"));
    let headers = lines.map(str::to_ascii_lowercase).collect();
    (status, headers, body.to_string())
}

/// The rules over a real socket, on a server bound to a free port with a random token.
#[test]
fn serves_over_http() {
    let out = tempfile::tempdir().unwrap();
    let server = Server::bind("127.0.0.1:0").unwrap();
    let addr = server.addr();
    let access = server.access(Token::random().unwrap());
    let token = access.token().as_str().to_string();
    assert_eq!(access.url(), format!("http://{addr}/?token={token}"));
    let exp = Experiment::load(&cavity()).unwrap();
    let gui = Gui::with_out_root(exp, out.path().to_path_buf(), access);
    std::thread::spawn(move || server.serve(gui));
    let port = addr.port();
    let get = |url: &str, extra: &str| {
        http(
            addr,
            &format!("GET {url} HTTP/1.0\r\nHost: {addr}\r\n{extra}\r\n"),
        )
    };

    // Without the token, with a wrong one, from a foreign Host: 403.
    assert_eq!(get("/api/experiment", "").0, 403);
    assert_eq!(get("/", "").0, 403);
    assert_eq!(
        get(&format!("/api/experiment?token={}", &token[..47]), "").0,
        403
    );
    let (status, _, body) = http(
        addr,
        &format!(
            "GET /api/experiment?token={token} HTTP/1.0\r\nHost: rebind.example:{port}\r\n\r\n"
        ),
    );
    assert_eq!(status, 403, "{body}");
    assert!(body.contains("DNS rebinding"), "{body}");

    // The page with ?token= sets the cookie; the cookie then opens the API.
    let (status, headers, body) = get(&format!("/?token={token}"), "");
    assert_eq!(status, 200);
    assert!(body.contains("/api/experiment"));
    let cookie = headers
        .iter()
        .find(|h| h.starts_with("set-cookie:"))
        .unwrap_or_else(|| panic!("no cookie: {headers:?}"));
    assert!(cookie.contains(&format!("openptv-gui-token-{port}={token}")));
    assert!(cookie.contains("httponly") && cookie.contains("samesite=strict"));
    for h in [
        "x-frame-options: deny",
        "x-content-type-options: nosniff",
        "referrer-policy: no-referrer",
    ] {
        assert!(headers.iter().any(|l| l == h), "{h}: {headers:?}");
    }
    let with_cookie = format!("Cookie: openptv-gui-token-{port}={token}\r\n");
    let (status, headers, body) = get("/api/experiment", &with_cookie);
    assert_eq!(status, 200, "{body}");
    assert!(headers
        .iter()
        .any(|h| h == "content-type: application/json"));
    assert!(body.contains("\"num_cams\":4"), "{body}");
    let auth = format!("Authorization: token {token}\r\n");
    assert_eq!(get("/api/stats", &auth).0, 200);
    assert_eq!(
        http(
            addr,
            &format!("GET /api/stats HTTP/1.0\r\nHost: localhost:{port}\r\n{auth}\r\n")
        )
        .0,
        200
    );

    // POST /api/run from a foreign origin: 403, no run, nothing written.
    let post = |origin: &str| {
        http(
            addr,
            &format!(
                "POST /api/run?first=10001&last=10002 HTTP/1.0\r\nHost: {addr}\r\n{with_cookie}{origin}Content-Length: 0\r\n\r\n"
            ),
        )
    };
    let (status, _, body) = post("Origin: http://evil.example\r\n");
    assert_eq!(status, 403, "{body}");
    assert_eq!(post("").0, 403);
    std::thread::sleep(Duration::from_millis(300));
    let (_, _, state) = get("/api/run", &with_cookie);
    assert!(
        state.contains("\"running\":false") && state.contains("\"stage\":\"\""),
        "{state}"
    );
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0);

    // From the page's origin: the run starts and ends, and its files are there.
    let (status, _, body) = post(&format!("Origin: http://{addr}\r\n"));
    assert_eq!(status, 202, "{body}");
    let t0 = Instant::now();
    loop {
        let (_, _, state) = get("/api/run", &with_cookie);
        if state.contains("\"running\":false") {
            assert!(state.contains("\"error\":null"), "{state}");
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "run did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(out.path().join("res/rt_is.10002").exists());
}
