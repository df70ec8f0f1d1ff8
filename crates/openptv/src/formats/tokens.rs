//! A whitespace-token reader for liboptv's free-format text files (`.par`, `.ori`, `.addpar`,
//! `_targets`, `rt_is`, ...), with line numbers for error messages.
//!
//! liboptv reads these files with `fscanf`, so any whitespace (spaces, tabs, newlines, CR)
//! separates values. Unlike liboptv, a missing, non-numeric or non-finite value is an error
//! that names the file, the line and the value that was expected.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// One whitespace-separated token and the 1-based line it sits on.
#[derive(Debug, Clone, PartialEq)]
pub struct Token<'a> {
    /// The token text.
    pub text: &'a str,
    /// 1-based line number.
    pub line: usize,
}

/// Sequential reader over the tokens of a text file.
#[derive(Debug)]
pub struct Tokens<'a> {
    path: PathBuf,
    tokens: Vec<Token<'a>>,
    pos: usize,
    last_line: usize,
}

/// Reads a whole text file, mapping I/O errors to [`Error::Io`] with the path.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|_| Error::Parse {
        path: path.to_path_buf(),
        line: 1,
        expected: "a UTF-8 text file".into(),
        found: "binary or non-UTF-8 data".into(),
    })
}

impl<'a> Tokens<'a> {
    /// Splits `text` (the content of `path`) into tokens.
    pub fn new(path: &Path, text: &'a str) -> Self {
        let mut tokens = Vec::new();
        let mut last_line = 1;
        for (i, line) in text.split('\n').enumerate() {
            for t in line.split_ascii_whitespace() {
                tokens.push(Token {
                    text: t,
                    line: i + 1,
                });
            }
            if !line.trim().is_empty() {
                last_line = i + 1;
            }
        }
        Tokens {
            path: path.to_path_buf(),
            tokens,
            pos: 0,
            last_line,
        }
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True when all tokens were consumed.
    pub fn is_empty(&self) -> bool {
        self.pos >= self.tokens.len()
    }

    /// Line of the next token (or the line after the last non-empty one at the end).
    pub fn line(&self) -> usize {
        self.tokens
            .get(self.pos)
            .map_or(self.last_line + 1, |t| t.line)
    }

    /// A parse error at the current position.
    pub fn error(&self, expected: &str, found: &str) -> Error {
        Error::Parse {
            path: self.path.clone(),
            line: self.line(),
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }

    fn take(&mut self, expected: &str) -> Result<Token<'a>> {
        match self.tokens.get(self.pos) {
            Some(t) => {
                self.pos += 1;
                Ok(t.clone())
            }
            None => Err(self.error(expected, "end of file")),
        }
    }

    fn error_at(&self, tok: &Token<'_>, expected: &str) -> Error {
        Error::Parse {
            path: self.path.clone(),
            line: tok.line,
            expected: expected.to_string(),
            found: format!("{:?}", tok.text),
        }
    }

    /// Next token as a string.
    pub fn next_str(&mut self, expected: &str) -> Result<&'a str> {
        Ok(self.take(expected)?.text)
    }

    /// Next token as a finite `f64`. `expected` describes the value, e.g. "x0 (mm)".
    pub fn next_f64(&mut self, expected: &str) -> Result<f64> {
        let tok = self.take(expected)?;
        match tok.text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error_at(&tok, &format!("{expected} (a finite number)"))),
        }
    }

    /// Next token as an `i64`.
    pub fn next_i64(&mut self, expected: &str) -> Result<i64> {
        let tok = self.take(expected)?;
        tok.text
            .parse::<i64>()
            .map_err(|_| self.error_at(&tok, &format!("{expected} (an integer)")))
    }

    /// Next token as an `i32`.
    pub fn next_i32(&mut self, expected: &str) -> Result<i32> {
        let tok = self.take(expected)?;
        tok.text
            .parse::<i32>()
            .map_err(|_| self.error_at(&tok, &format!("{expected} (an integer)")))
    }

    /// Next token as a non-negative integer (`usize`).
    pub fn next_usize(&mut self, expected: &str) -> Result<usize> {
        let tok = self.take(expected)?;
        tok.text
            .parse::<usize>()
            .map_err(|_| self.error_at(&tok, &format!("{expected} (a non-negative integer)")))
    }

    /// Next token as a 0/1 flag (any integer, non-zero is true, as liboptv reads it).
    pub fn next_flag(&mut self, expected: &str) -> Result<bool> {
        Ok(self.next_i64(expected)? != 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_line_of_bad_token_and_truncation() {
        let p = Path::new("x.par");
        let mut t = Tokens::new(p, "1\r\n 2.5\nabc\n");
        assert_eq!(t.next_i32("a").unwrap(), 1);
        assert_eq!(t.next_f64("b").unwrap(), 2.5);
        let e = t.next_f64("c").unwrap_err().to_string();
        assert_eq!(e, "x.par:3: expected c (a finite number), found \"abc\"");
        let e = t.next_f64("d").unwrap_err().to_string();
        assert_eq!(e, "x.par:4: expected d, found end of file");
    }

    #[test]
    fn rejects_nan() {
        let mut t = Tokens::new(Path::new("a.ori"), "nan");
        assert!(t.next_f64("x0").is_err());
    }
}
