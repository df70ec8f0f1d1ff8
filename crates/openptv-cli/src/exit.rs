//! Exit codes of `openptv` (docs/cli.md):
//!
//! | code | meaning |
//! |---|---|
//! | 0 | success |
//! | 1 | runtime or processing error (e.g. an output that cannot be written) |
//! | 2 | usage error (unknown flag, missing argument; clap's code) |
//! | 3 | bad input files (missing, malformed, inconsistent; `check` found problems) |

use std::fmt;
use std::process::ExitCode;

/// Success.
pub const OK: u8 = 0;
/// Runtime or processing error.
pub const RUNTIME: u8 = 1;
/// Usage error.
pub const USAGE: u8 = 2;
/// Bad input files.
pub const BAD_INPUT: u8 = 3;

/// Marks an error as caused by the input files (exit code 3).
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Marks an error as a failure to write an output (exit code 1).
#[derive(Debug)]
pub struct OutputFailed(pub String);

impl fmt::Display for OutputFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for OutputFailed {}

/// Marks an error as a usage error found after parsing (exit code 2).
#[derive(Debug)]
pub struct Usage(pub String);

impl fmt::Display for Usage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// The exit code of an error: markers first (outermost wins), then the core library's
/// error kinds (parse, image, invalid value, missing file: 3), else 1.
pub fn code_for(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if cause.is::<OutputFailed>() {
            return RUNTIME;
        }
        if cause.is::<Usage>() {
            return USAGE;
        }
        if cause.is::<BadInput>() {
            return BAD_INPUT;
        }
    }
    for cause in e.chain() {
        if let Some(err) = cause.downcast_ref::<openptv::Error>() {
            return match err {
                openptv::Error::Parse { .. }
                | openptv::Error::Image { .. }
                | openptv::Error::Invalid { .. } => BAD_INPUT,
                openptv::Error::Io { source, .. }
                    if source.kind() == std::io::ErrorKind::NotFound =>
                {
                    BAD_INPUT
                }
                openptv::Error::Io { .. } => RUNTIME,
            };
        }
    }
    RUNTIME
}

/// Prints the error of a failed command (`error: ...` with its causes) and gives its code.
pub fn report(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::from(OK),
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::from(code_for(&e))
        }
    }
}

/// The error and its causes on one line, `a: b: c` as anyhow's `{:#}`, but a cause that
/// its parent's text already ends with is not repeated (the core's I/O errors print their
/// OS reason and also hold it as their source).
pub fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.is_empty() {
            out = text;
        } else if !out.ends_with(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn causes_are_not_repeated() {
        let missing = openptv::Error::io(
            "res/ptv_is.7",
            std::io::Error::from(std::io::ErrorKind::NotFound),
        );
        let e = anyhow::Error::new(missing).context("reading the links");
        let m = message(&e);
        assert_eq!(m.matches("entity not found").count(), 1, "{m}");
        assert!(m.starts_with("reading the links: res/ptv_is.7: "), "{m}");
        // Distinct causes are all kept.
        let e = anyhow::anyhow!("inner").context("middle").context("outer");
        assert_eq!(message(&e), "outer: middle: inner");
    }

    #[test]
    fn codes() {
        let parse = openptv::Error::Parse {
            path: "a".into(),
            line: 1,
            expected: "x".into(),
            found: "y".into(),
        };
        assert_eq!(code_for(&anyhow::Error::new(parse)), BAD_INPUT);
        let denied = openptv::Error::io(
            "out",
            std::io::Error::from(std::io::ErrorKind::PermissionDenied),
        );
        assert_eq!(code_for(&anyhow::Error::new(denied)), RUNTIME);
        let marked = anyhow::Error::new(BadInput("3 problems".into())).context("check");
        assert_eq!(code_for(&marked), BAD_INPUT);
        assert_eq!(code_for(&anyhow::anyhow!("boom")), RUNTIME);
    }
}
