//! Scene loading errors, each with the file and (where known) line and column.

use std::fmt;
use std::path::{Path, PathBuf};

/// A position in a source file (1-based line and column).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SourceLoc {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub column: Option<usize>,
}

impl SourceLoc {
    /// The whole file, no position (I/O errors, problems with no better place).
    pub fn file(file: &Path) -> Self {
        SourceLoc {
            file: file.into(),
            line: None,
            column: None,
        }
    }

    /// A 1-based line of `file`, no column (OBJ/MTL errors are per line).
    pub fn line(file: &Path, line: usize) -> Self {
        SourceLoc {
            file: file.into(),
            line: Some(line),
            column: None,
        }
    }

    /// The line and column of byte `offset` in `text` (the contents of
    /// `file`). Columns count characters, not bytes, so they match what an
    /// editor shows; an offset past the end points just after the last
    /// character.
    pub fn from_offset(file: &Path, text: &str, offset: usize) -> Self {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        SourceLoc {
            file: file.into(),
            line: Some(line),
            column: Some(column),
        }
    }
}

impl fmt::Display for SourceLoc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        Ok(())
    }
}

/// Why a scene or model could not be loaded. Displays as
/// `file:line:column: message`, the form editors and terminals link to.
#[derive(Debug, thiserror::Error)]
#[error("{loc}: {message}")]
pub struct SceneError {
    pub loc: SourceLoc,
    pub message: String,
}

impl SceneError {
    /// An error at `loc`.
    pub fn new(loc: SourceLoc, message: impl Into<String>) -> Self {
        SceneError {
            loc,
            message: message.into(),
        }
    }

    /// An error about `file` as a whole.
    pub fn in_file(file: &Path, message: impl Into<String>) -> Self {
        Self::new(SourceLoc::file(file), message)
    }

    /// An error on a 1-based line of `file`.
    pub fn at_line(file: &Path, line: usize, message: impl Into<String>) -> Self {
        Self::new(SourceLoc::line(file, line), message)
    }
}

/// Largest scene (TOML) or material library (MTL) file read: both are
/// short; anything this big is a wrong path (a mesh, an image, a device).
pub const MAX_SCENE_FILE_BYTES: u64 = 16 << 20;

/// Reads a whole input file after checking that it is a regular file (a
/// directory, FIFO or device such as `/dev/zero` is refused up front rather
/// than blocking or reading forever) of at most `max_bytes`. `what` names
/// the kind of file in messages ("scene file", "OBJ file").
pub(crate) fn read_input(path: &Path, what: &str, max_bytes: u64) -> Result<Vec<u8>, SceneError> {
    let meta = std::fs::metadata(path).map_err(|e| SceneError::in_file(path, format!("cannot read {what}: {e}")))?;
    if meta.is_dir() {
        return Err(SceneError::in_file(
            path,
            format!("cannot read {what}: it is a directory"),
        ));
    }
    if !meta.is_file() {
        return Err(SceneError::in_file(
            path,
            format!("cannot read {what}: it is not a regular file (a device, FIFO or socket)"),
        ));
    }
    if meta.len() > max_bytes {
        return Err(SceneError::in_file(
            path,
            format!(
                "{what} is {:.1} MiB, more than the {:.0} MiB accepted",
                meta.len() as f64 / 1048576.0,
                max_bytes as f64 / 1048576.0
            ),
        ));
    }
    std::fs::read(path).map_err(|e| SceneError::in_file(path, format!("cannot read {what}: {e}")))
}

/// The position of the first NUL byte in `bytes`, as an error saying the
/// file is binary, not text.
pub(crate) fn reject_binary(path: &Path, bytes: &[u8], what: &str) -> Result<(), SceneError> {
    match bytes.iter().position(|&b| b == 0) {
        None => Ok(()),
        Some(i) => {
            let line = bytes[..i].iter().filter(|&&b| b == b'\n').count() + 1;
            Err(SceneError::at_line(
                path,
                line,
                format!("binary data (a NUL byte): this is not a text {what}"),
            ))
        }
    }
}

/// Why a number of an input file was refused ([`parse_number`],
/// [`check_magnitude`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum NumberError {
    /// Not a number at all (`x`, `1.2.3`).
    NotANumber,
    /// `nan`, `inf` or `infinity` as written.
    NotFinite,
    /// A finite number of magnitude above [`super::MAX_MAGNITUDE`]; `1e39`
    /// is one (it is finite, only too large for `f32`).
    TooLarge,
}

impl NumberError {
    /// The message after "`VALUE` " (the caller names the value): "is not a
    /// number", "is not a finite number", "is too large: it exceeds the
    /// limit of 1e15 in magnitude".
    pub(crate) fn describe(self) -> String {
        match self {
            NumberError::NotANumber => "is not a number".into(),
            NumberError::NotFinite => "is not a finite number".into(),
            NumberError::TooLarge => format!(
                "is too large: it exceeds the limit of {:e} in magnitude",
                super::MAX_MAGNITUDE
            ),
        }
    }
}

/// Parses a number word of an OBJ or MTL file, at most
/// [`super::MAX_MAGNITUDE`] in magnitude. It is read as `f64` first: read
/// as `f32`, a finite `1e39` would overflow to infinity and be reported as
/// "not a finite number".
pub(crate) fn parse_number(word: &str) -> Result<f32, NumberError> {
    let x: f64 = word.parse().map_err(|_| NumberError::NotANumber)?;
    // `nan`, `inf`, `infinity` (any case and sign) as written; an overflow
    // of f64 itself (`1e400`) parses to infinity from digits and is only
    // too large.
    let literal = word
        .trim_start_matches(['+', '-'])
        .starts_with(|c: char| c.is_ascii_alphabetic());
    if x.is_nan() || (x.is_infinite() && literal) {
        return Err(NumberError::NotFinite);
    }
    check_magnitude(x)
}

/// `x` as `f32` when it is finite and at most [`super::MAX_MAGNITUDE`] in
/// magnitude once rounded to `f32` (the value the renderer uses).
pub(crate) fn check_magnitude(x: f64) -> Result<f32, NumberError> {
    if x.is_nan() {
        return Err(NumberError::NotFinite);
    }
    let y = x as f32;
    if y.abs() > super::MAX_MAGNITUDE {
        // Includes a finite x beyond f32's range, which rounds to infinity.
        return Err(NumberError::TooLarge);
    }
    Ok(y)
}
