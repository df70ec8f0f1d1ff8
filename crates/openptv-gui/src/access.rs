//! Who may use the GUI: a secret token, the served address in `Host`, the served origin in
//! `Origin` of state-changing requests. The rules of local notebook servers (Jupyter):
//!
//! * Every request (the page `/` as well as `/api/*`) carries the token, as the `token`
//!   query parameter, an `Authorization: token T` (or `Bearer T`) header, or the cookie
//!   that the server sets (`HttpOnly; SameSite=Strict`) when the page is loaded with a valid
//!   `?token=T`. Tokens are compared in constant time.
//! * The `Host` header names the address served: `IP:PORT` of the bound address, and
//!   `localhost:PORT` when that is a loopback address; any IP literal with the port when the
//!   server listens on all interfaces (`0.0.0.0`, `::`). Other names are refused: a web page
//!   whose domain an attacker points at 127.0.0.1 (DNS rebinding) sends its own name.
//! * Requests other than GET and HEAD (`POST /api/run`, `POST /api/params`) need an `Origin` header naming a
//!   served origin (`http://` + an allowed host). Without `Origin` they are accepted only
//!   when the `Authorization` header carries the token: browsers send `Origin` on every
//!   such request, and a cross-site page cannot set `Authorization` without a CORS
//!   preflight, which this server never grants; scripts (`curl -X POST -H "Authorization:
//!   token T"`) send the header.
//!
//! A refused request is answered 403 before any route runs, so it changes nothing.

use std::net::{IpAddr, SocketAddr};

use crate::GuiError;

/// Bytes of randomness in a generated token (hex: twice as many characters).
const TOKEN_BYTES: usize = 24;
/// Longest token accepted from the user.
const TOKEN_MAX_LEN: usize = 512;

/// The secret that every request must carry. Its `Debug` does not show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(..)")
    }
}

impl Token {
    /// A new random token: 192 bits from the operating system's generator, as 48 hex digits.
    pub fn random() -> Result<Token, GuiError> {
        let mut bytes = [0u8; TOKEN_BYTES];
        getrandom::fill(&mut bytes).map_err(|e| GuiError::Random(e.to_string()))?;
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        Ok(Token(hex))
    }

    /// A token chosen by the user (`--token`): 1 to 512 characters of `A-Z a-z 0-9 - . _ ~`
    /// (they need no escaping in a URL, a header or a cookie).
    pub fn new(text: &str) -> Result<Token, GuiError> {
        let ok = !text.is_empty()
            && text.len() <= TOKEN_MAX_LEN
            && text
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~'));
        if !ok {
            return Err(GuiError::Token(format!(
                "a token is 1 to {TOKEN_MAX_LEN} characters of A-Z, a-z, 0-9, '-', '.', '_', '~'"
            )));
        }
        Ok(Token(text.to_string()))
    }

    /// The token's text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is this token, in time independent of where they differ.
    pub fn matches(&self, given: &str) -> bool {
        ct_eq(self.0.as_bytes(), given.as_bytes())
    }
}

/// Constant-time equality: every byte of the longer input is visited, no early exit; only
/// the lengths' equality shows in the time taken.
fn ct_eq(a: &[u8], b: &[u8]) -> bool {
    let n = a.len().max(b.len());
    let mut diff = (a.len() ^ b.len()) as u64;
    for i in 0..n {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        diff |= u64::from(x ^ y);
    }
    std::hint::black_box(diff) == 0
}

/// One request as the access rules see it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Request {
    /// The method, upper case ("GET", "POST").
    pub method: String,
    /// Path and query, as sent (`/api/image?cam=0&frame=10001`).
    pub url: String,
    /// The headers, names as sent (compared without regard to case).
    pub headers: Vec<(String, String)>,
    /// The body (`POST /api/params`: JSON).
    pub body: Vec<u8>,
}

impl Request {
    /// A request without headers.
    pub fn new(method: &str, url: &str) -> Request {
        Request {
            method: method.to_ascii_uppercase(),
            url: url.to_string(),
            headers: Vec::new(),
            body: Vec::new(),
        }
    }

    /// The request with `body`.
    pub fn with_body(mut self, body: impl Into<Vec<u8>>) -> Request {
        self.body = body.into();
        self
    }

    /// `GET url`.
    pub fn get(url: &str) -> Request {
        Self::new("GET", url)
    }

    /// `POST url`.
    pub fn post(url: &str) -> Request {
        Self::new("POST", url)
    }

    /// The request with one more header.
    pub fn header(mut self, name: &str, value: &str) -> Request {
        self.headers.push((name.to_string(), value.to_string()));
        self
    }

    /// The values of header `name`.
    pub fn header_values(&self, name: &str) -> Vec<&str> {
        self.headers
            .iter()
            .filter(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.trim())
            .collect()
    }

    /// The value of header `name` when it is sent exactly once.
    pub fn single_header(&self, name: &str) -> Option<&str> {
        match self.header_values(name).as_slice() {
            [v] => Some(v),
            _ => None,
        }
    }
}

/// How a request proved that it knows the token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Proof {
    /// The `token` query parameter.
    Query,
    /// The `Authorization` header.
    Header,
    /// The cookie set with the page.
    Cookie,
}

/// Why a request was refused (the 403 answer's message).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Refused(pub String);

/// The token and the address served: the rules of this module.
#[derive(Debug, Clone)]
pub struct Access {
    token: Token,
    addr: SocketAddr,
}

impl Access {
    /// The rules for a server bound at `addr` (its port and IP decide the allowed `Host`
    /// and `Origin` values) with `token`.
    pub fn new(token: Token, addr: SocketAddr) -> Access {
        Access { token, addr }
    }

    /// The token.
    pub fn token(&self) -> &Token {
        &self.token
    }

    /// The address served.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The address to open in a browser, with the token: `http://127.0.0.1:PORT/?token=T`
    /// (a server on all interfaces is shown at its loopback address).
    pub fn url(&self) -> String {
        let ip = match self.addr.ip() {
            IpAddr::V4(a) if a.is_unspecified() => IpAddr::from([127, 0, 0, 1]),
            IpAddr::V6(a) if a.is_unspecified() => IpAddr::from(std::net::Ipv6Addr::LOCALHOST),
            ip => ip,
        };
        format!(
            "http://{}/?token={}",
            SocketAddr::new(ip, self.addr.port()),
            self.token.as_str()
        )
    }

    /// The name of the cookie that carries the token (per port: cookies do not tell ports
    /// apart, and two GUIs may run side by side).
    pub fn cookie_name(&self) -> String {
        format!("openptv-gui-token-{}", self.addr.port())
    }

    /// The `Set-Cookie` value that hands the token to the page.
    pub(crate) fn set_cookie(&self) -> String {
        format!(
            "{}={}; Path=/; HttpOnly; SameSite=Strict",
            self.cookie_name(),
            self.token.as_str()
        )
    }

    /// Whether `host` (a `Host` header, or an origin without its scheme) names this server.
    pub fn host_allowed(&self, host: &str) -> bool {
        let (name, port) = match split_host_port(host) {
            Some(v) => v,
            None => return false,
        };
        let port_ok = match port {
            Some(p) => p == self.addr.port(),
            None => self.addr.port() == 80,
        };
        if !port_ok {
            return false;
        }
        let bound = self.addr.ip();
        if name.eq_ignore_ascii_case("localhost") {
            return bound.is_loopback() || bound.is_unspecified();
        }
        let ip = match name.parse::<IpAddr>() {
            Ok(ip) => ip,
            Err(_) => return false,
        };
        ip == bound || bound.is_unspecified()
    }

    /// Whether `origin` (an `Origin` header) is an origin this server serves.
    fn origin_allowed(&self, origin: &str) -> bool {
        match origin.strip_prefix("http://") {
            Some(rest) => !rest.contains('/') && self.host_allowed(rest),
            None => false,
        }
    }

    /// How `req` (with its parsed query `token`) proves the token, if it does.
    fn proof(&self, req: &Request, query_token: Option<&str>) -> Option<Proof> {
        if query_token.is_some_and(|t| self.token.matches(t)) {
            return Some(Proof::Query);
        }
        if self.header_proof(req) {
            return Some(Proof::Header);
        }
        let name = self.cookie_name();
        let cookie_ok = req.header_values("cookie").iter().any(|c| {
            c.split(';').any(|kv| {
                kv.trim()
                    .split_once('=')
                    .is_some_and(|(k, v)| k.trim() == name && self.token.matches(v.trim()))
            })
        });
        cookie_ok.then_some(Proof::Cookie)
    }

    /// Whether the `Authorization` header carries the token (`token T` or `Bearer T`).
    fn header_proof(&self, req: &Request) -> bool {
        req.header_values("authorization").iter().any(|v| {
            v.split_once(' ').is_some_and(|(scheme, t)| {
                (scheme.eq_ignore_ascii_case("token") || scheme.eq_ignore_ascii_case("bearer"))
                    && self.token.matches(t.trim())
            })
        })
    }

    /// Applies the rules to `req`: how it proved the token, or why it is refused.
    pub(crate) fn check(&self, req: &Request, query_token: Option<&str>) -> Result<Proof, Refused> {
        let host = req.single_header("host").unwrap_or("");
        if !self.host_allowed(host) {
            return Err(Refused(format!(
                "Host {host:?} is not this server's address ({}): refused (DNS rebinding protection)",
                self.addr
            )));
        }
        let proof = self.proof(req, query_token).ok_or_else(|| {
            Refused(
                "missing or wrong token: open the address that `openptv gui` printed \
                 (http://HOST:PORT/?token=...), or send the header `Authorization: token ...`"
                    .into(),
            )
        })?;
        if !matches!(req.method.as_str(), "GET" | "HEAD") {
            let origins = req.header_values("origin");
            let ok = match origins.as_slice() {
                [] => self.header_proof(req),
                [o] => self.origin_allowed(o),
                _ => false,
            };
            if !ok {
                return Err(Refused(format!(
                    "{} needs an Origin header naming this server (http://{}), or the token in \
                     the Authorization header: refused (cross-site request protection)",
                    req.method, self.addr
                )));
            }
        }
        Ok(proof)
    }
}

/// `name` and port of `host` (`127.0.0.1:8765`, `[::1]:8765`, `localhost`); `None` when
/// malformed.
fn split_host_port(host: &str) -> Option<(&str, Option<u16>)> {
    if host.is_empty() {
        return None;
    }
    let (name, port) = if let Some(rest) = host.strip_prefix('[') {
        let (inside, after) = rest.split_once(']')?;
        if !inside.contains(':') {
            return None;
        }
        match after {
            "" => (inside, None),
            p => (inside, Some(p.strip_prefix(':')?)),
        }
    } else {
        match host.split_once(':') {
            Some((n, p)) => (n, Some(p)),
            None => (host, None),
        }
    };
    if name.is_empty() {
        return None;
    }
    let port = match port {
        None => None,
        Some(p) if !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()) => Some(p.parse().ok()?),
        Some(_) => return None,
    };
    Some((name, port))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn access(addr: &str) -> Access {
        Access::new(Token::new("secret-token").unwrap(), addr.parse().unwrap())
    }

    #[test]
    fn tokens() {
        let a = Token::random().unwrap();
        let b = Token::random().unwrap();
        assert_eq!(a.as_str().len(), 48);
        assert!(a.as_str().bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
        assert!(a.matches(a.as_str()));
        assert!(!a.matches(b.as_str()));
        assert!(!a.matches(&a.as_str()[..47]));
        assert!(!a.matches(""));
        assert!(Token::new("").is_err());
        assert!(Token::new("a b").is_err());
        assert!(Token::new("a;b").is_err());
        assert!(Token::new(&"x".repeat(513)).is_err());
        assert!(Token::new("A-z.0_9~").is_ok());
        assert_eq!(format!("{a:?}"), "Token(..)");
    }

    #[test]
    fn ct_eq_is_equality() {
        assert!(ct_eq(b"", b""));
        assert!(ct_eq(b"abc", b"abc"));
        assert!(!ct_eq(b"abc", b"abd"));
        assert!(!ct_eq(b"abc", b"abcd"));
        assert!(!ct_eq(b"abcd", b"abc"));
        assert!(!ct_eq(b"", b"a"));
    }

    #[test]
    fn hosts() {
        let a = access("127.0.0.1:8765");
        assert!(a.host_allowed("127.0.0.1:8765"));
        assert!(a.host_allowed("localhost:8765"));
        assert!(a.host_allowed("LocalHost:8765"));
        for bad in [
            "",
            "127.0.0.1",
            "127.0.0.1:8766",
            "127.0.0.2:8765",
            "[::1]:8765",
            "evil.example:8765",
            "localhost.evil.example:8765",
            "127.0.0.1:8765:1",
            "127.0.0.1:+8765",
            "127.0.0.1:",
            ":8765",
            "0x7f000001:8765",
        ] {
            assert!(!a.host_allowed(bad), "{bad}");
        }
        let v6 = access("[::1]:9000");
        assert!(v6.host_allowed("[::1]:9000"));
        assert!(v6.host_allowed("localhost:9000"));
        assert!(!v6.host_allowed("127.0.0.1:9000"));
        assert!(!v6.host_allowed("[::1"));
        assert!(!v6.host_allowed("[::1]9000"));
        let any = access("0.0.0.0:9000");
        assert!(any.host_allowed("192.168.1.7:9000"));
        assert!(any.host_allowed("localhost:9000"));
        assert!(!any.host_allowed("evil.example:9000"));
        assert_eq!(any.url(), "http://127.0.0.1:9000/?token=secret-token");
        let lan = access("192.168.1.7:9000");
        assert!(lan.host_allowed("192.168.1.7:9000"));
        assert!(!lan.host_allowed("localhost:9000"));
        let port80 = access("127.0.0.1:80");
        assert!(port80.host_allowed("localhost"));
        assert!(port80.host_allowed("127.0.0.1:80"));
    }

    #[test]
    fn rules() {
        let a = access("127.0.0.1:8765");
        let host = |r: Request| r.header("Host", "127.0.0.1:8765");
        let t = Some("secret-token");
        assert_eq!(a.check(&host(Request::get("/")), t), Ok(Proof::Query));
        assert!(a.check(&host(Request::get("/")), None).is_err());
        assert!(a
            .check(&host(Request::get("/")), Some("secret-tokeN"))
            .is_err());
        assert!(a.check(&Request::get("/"), t).is_err());
        let two_hosts = host(Request::get("/")).header("host", "127.0.0.1:8765");
        assert!(a.check(&two_hosts, t).is_err());
        let hdr = host(Request::get("/api/stats")).header("authorization", "token secret-token");
        assert_eq!(a.check(&hdr, None), Ok(Proof::Header));
        let bearer =
            host(Request::get("/api/stats")).header("Authorization", "Bearer secret-token");
        assert_eq!(a.check(&bearer, None), Ok(Proof::Header));
        let basic = host(Request::get("/api/stats")).header("Authorization", "Basic secret-token");
        assert!(a.check(&basic, None).is_err());
        let cookie = host(Request::get("/api/stats"))
            .header("Cookie", "a=b; openptv-gui-token-8765=secret-token; c=d");
        assert_eq!(a.check(&cookie, None), Ok(Proof::Cookie));
        let other_port = host(Request::get("/api/stats"))
            .header("Cookie", "openptv-gui-token-9999=secret-token");
        assert!(a.check(&other_port, None).is_err());

        // State-changing requests: Origin, or the token in the Authorization header.
        let post = |origin: Option<&str>| {
            let r = host(Request::post("/api/run"))
                .header("Cookie", "openptv-gui-token-8765=secret-token");
            match origin {
                Some(o) => r.header("Origin", o),
                None => r,
            }
        };
        assert!(a.check(&post(Some("http://127.0.0.1:8765")), None).is_ok());
        assert!(a.check(&post(Some("http://localhost:8765")), None).is_ok());
        for bad in [
            "http://evil.example",
            "http://127.0.0.1:8766",
            "https://127.0.0.1:8765",
            "http://127.0.0.1:8765/x",
            "null",
        ] {
            assert!(a.check(&post(Some(bad)), None).is_err(), "{bad}");
        }
        assert!(a.check(&post(None), None).is_err());
        assert!(a.check(&post(None), t).is_err());
        let script = host(Request::post("/api/run")).header("Authorization", "token secret-token");
        assert_eq!(a.check(&script, None), Ok(Proof::Header));
        let script_foreign = script.clone().header("Origin", "http://evil.example");
        assert!(a.check(&script_foreign, None).is_err());
    }
}
