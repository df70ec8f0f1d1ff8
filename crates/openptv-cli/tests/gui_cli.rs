//! `openptv gui`: the address with the token on the first line of output, `--token` and
//! `OPENPTV_GUI_TOKEN`, and the token required by the running server (over a socket).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

/// A running `openptv gui`, ended when dropped.
struct Gui(Child);

impl Drop for Gui {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `openptv gui` with `args` (and `env`), returns it and its first line of stdout.
fn start(args: &[&str], env: Option<&str>) -> (Gui, String) {
    let out = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_openptv"));
    cmd.arg("gui")
        .arg(cavity())
        .args(["--port", "0", "--out"])
        .arg(out.path())
        .args(args)
        .env_remove("OPENPTV_GUI_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
    if let Some(t) = env {
        cmd.env("OPENPTV_GUI_TOKEN", t);
    }
    let mut child = cmd.spawn().unwrap();
    let stdout = child.stdout.take().unwrap();
    let gui = Gui(child);
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    (gui, line)
}

/// `http://ADDR/?token=T` at the start of `line`: (ADDR, T).
fn parse_url(line: &str) -> (SocketAddr, String) {
    let url = line.split_whitespace().next().unwrap_or("");
    let rest = url
        .strip_prefix("http://")
        .unwrap_or_else(|| panic!("no address on the first line: {line:?}"));
    let (addr, token) = rest
        .split_once("/?token=")
        .unwrap_or_else(|| panic!("no token in the address: {line:?}"));
    (addr.parse().unwrap(), token.to_string())
}

fn status(addr: SocketAddr, path: &str) -> u16 {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    text.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn first_line_is_the_address_with_a_random_token() {
    let (_gui, line) = start(&[], None);
    let (addr, token) = parse_url(&line);
    assert!(addr.ip().is_loopback(), "{line}");
    assert_ne!(addr.port(), 0);
    assert_eq!(token.len(), 48, "{line}");
    assert!(token.bytes().all(|b| b.is_ascii_hexdigit()), "{line}");
    assert_eq!(status(addr, "/api/experiment"), 403);
    assert_eq!(status(addr, "/"), 403);
    assert_eq!(status(addr, &format!("/?token={token}")), 200);
    assert_eq!(status(addr, &format!("/api/stats?token={token}")), 200);
    // Another start, another token.
    let (_gui2, line2) = start(&[], None);
    assert_ne!(parse_url(&line2).1, token);
}

#[test]
fn token_from_the_option_or_the_environment() {
    let (_gui, line) = start(&["--token", "script-token-1"], None);
    let (addr, token) = parse_url(&line);
    assert_eq!(token, "script-token-1");
    assert_eq!(status(addr, "/api/stats?token=script-token-1"), 200);
    assert_eq!(status(addr, "/api/stats?token=script-token-2"), 403);
    let (_gui, line) = start(&[], Some("env-token-7"));
    let (addr, token) = parse_url(&line);
    assert_eq!(token, "env-token-7");
    assert_eq!(status(addr, "/api/stats?token=env-token-7"), 200);
}

#[test]
fn unusable_token_is_a_usage_error() {
    for bad in ["a b", "", "x;y"] {
        let o = Command::new(env!("CARGO_BIN_EXE_openptv"))
            .arg("gui")
            .arg(cavity())
            .args(["--port", "0", "--token", bad])
            .env_remove("OPENPTV_GUI_TOKEN")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("token"),
            "{bad:?}"
        );
        assert!(o.stdout.is_empty());
    }
}
