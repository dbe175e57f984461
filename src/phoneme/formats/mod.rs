//! Alignment file formats: Praat TextGrid (long and short text forms, as the
//! Montreal Forced Aligner writes them), HTK / Festival `.lab`, TIMIT `.PHN`
//! and facepem's JSON. Chosen by file extension.

mod htk;
mod json;
mod textgrid;
mod timit;

use super::Alignment;
use crate::error::{Error, ParseError, Result};
use std::io::Write;
use std::path::Path;

/// A supported alignment format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlignmentFormat {
    TextGrid,
    HtkLab,
    TimitPhn,
    Json,
}

/// Options for reading alignments.
#[derive(Debug, Clone)]
pub struct AlignmentOptions {
    /// TextGrid tier holding phones, by name; `None`: `phones` (MFA's name),
    /// or a grid's only interval tier when it has no tier of that name.
    pub tier: Option<String>,
    /// Audio sample rate for TIMIT `.PHN` sample offsets (TIMIT is 16 kHz).
    pub sample_rate: f64,
}

impl Default for AlignmentOptions {
    fn default() -> Self {
        AlignmentOptions {
            tier: None,
            sample_rate: 16_000.0,
        }
    }
}

impl AlignmentFormat {
    /// The format of a path by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<AlignmentFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "textgrid" => Some(AlignmentFormat::TextGrid),
            "lab" => Some(AlignmentFormat::HtkLab),
            "phn" => Some(AlignmentFormat::TimitPhn),
            "json" => Some(AlignmentFormat::Json),
            _ => None,
        }
    }

    /// Parses an alignment from a file's bytes (UTF-8, or UTF-16 with a BOM).
    pub fn parse(
        self,
        bytes: impl AsRef<[u8]>,
        opts: &AlignmentOptions,
    ) -> Result<Alignment, ParseError> {
        let text = decode_text(bytes.as_ref())?;
        let text = text.as_str();
        match self {
            AlignmentFormat::TextGrid => textgrid::parse(text, opts.tier.as_deref()),
            AlignmentFormat::HtkLab => htk::parse(text),
            AlignmentFormat::TimitPhn => timit::parse(text, opts.sample_rate),
            AlignmentFormat::Json => json::parse(text),
        }
    }

    /// Writes an alignment in this format.
    pub fn write(self, a: &Alignment, opts: &AlignmentOptions, w: &mut dyn Write) -> Result<()> {
        match self {
            AlignmentFormat::TextGrid => {
                textgrid::write(a, opts.tier.as_deref().unwrap_or(DEFAULT_TIER), w)
            }
            AlignmentFormat::HtkLab => htk::write(a, w),
            AlignmentFormat::TimitPhn => timit::write(a, opts.sample_rate, w),
            AlignmentFormat::Json => json::write(a, w),
        }
        .map_err(|e| Error::invalid(e.to_string()))
    }
}

fn format_of(path: &Path) -> Result<AlignmentFormat> {
    AlignmentFormat::from_path(path).ok_or_else(|| Error::Unsupported {
        path: path.to_path_buf(),
        msg: "unknown alignment extension (expected .TextGrid, .lab, .PHN or .json)".into(),
    })
}

/// Reads an alignment file, choosing the format by extension.
pub fn read_alignment(path: &Path, opts: &AlignmentOptions) -> Result<Alignment> {
    let format = format_of(path)?;
    let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
    format.parse(&bytes, opts).map_err(|e| e.in_file(path))
}

/// Whether an alignment file is a TextGrid of words only, whose phones
/// [`read_alignment`] places by CMUdict.
pub fn holds_words_only(path: &Path) -> bool {
    format_of(path).is_ok_and(|f| f == AlignmentFormat::TextGrid)
        && crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)
            .ok()
            .and_then(|b| decode_text(&b).ok())
            .is_some_and(|t| textgrid::holds_words_only(&t))
}

/// Reads an alignment file and attaches it to `take`, refusing one that
/// runs past the take's end.
pub fn attach_alignment(
    take: &mut crate::take::Take,
    path: &Path,
    opts: &AlignmentOptions,
) -> Result<()> {
    let a = read_alignment(path, opts)?;
    take.attach_alignment(a)
        .map_err(|m| Error::invalid(format!("{}: {m}", path.display())))
}

/// Writes an alignment file atomically, choosing the format by extension.
pub fn write_alignment(path: &Path, a: &Alignment, opts: &AlignmentOptions) -> Result<()> {
    let format = format_of(path)?;
    crate::output::write_atomic(path, |w| {
        format
            .write(a, opts, w)
            .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))
    })
}

/// The intervals of a TextGrid's tier `tier` (default `default`): start,
/// end, text, line.
pub(crate) fn textgrid_intervals(
    text: &str,
    tier: Option<&str>,
    default: &str,
) -> Result<Vec<(f64, f64, String, usize)>, ParseError> {
    textgrid::intervals(text, tier, default)
}

/// UTF-8, or UTF-16 with a byte-order mark (Praat writes non-ASCII TextGrids so).
pub(crate) fn decode_text(bytes: &[u8]) -> Result<String, ParseError> {
    let utf16 = |be: bool| {
        let units: Vec<u16> = bytes[2..]
            .chunks_exact(2)
            .map(|c| {
                if be {
                    u16::from_be_bytes([c[0], c[1]])
                } else {
                    u16::from_le_bytes([c[0], c[1]])
                }
            })
            .collect();
        String::from_utf16(&units).map_err(|_| ParseError::whole("invalid UTF-16 text"))
    };
    match bytes {
        [0xFE, 0xFF, ..] => utf16(true),
        [0xFF, 0xFE, ..] => utf16(false),
        [0xEF, 0xBB, 0xBF, rest @ ..] => utf8(rest, 3),
        _ => utf8(bytes, 0),
    }
}

fn utf8(bytes: &[u8], offset: usize) -> Result<String, ParseError> {
    String::from_utf8(bytes.to_vec())
        .map_err(|e| ParseError::at_byte(offset + e.utf8_error().valid_up_to(), "not UTF-8 text"))
}

/// Maps an aligner label to a phoneme or names it in an error.
pub(crate) fn label_to_phoneme(
    label: &str,
    line: usize,
    lookup: fn(&str) -> Option<super::Phoneme>,
) -> Result<super::Phoneme, ParseError> {
    lookup(label).ok_or_else(|| {
        ParseError::at_line(
            line,
            format!("unknown phoneme label '{label}' (expected an ARPAbet phoneme, e.g. AA1, or a silence label)"),
        )
    })
}

/// The alignment file beside a take: `STEM.TextGrid`, `.lab`, `.PHN` or
/// `.align.json` in `dir` (any case of the extension), the first found.
pub fn find_beside(dir: &Path, stem: &str) -> Option<std::path::PathBuf> {
    [
        "TextGrid",
        "textgrid",
        "lab",
        "LAB",
        "PHN",
        "phn",
        "align.json",
    ]
    .iter()
    .map(|ext| dir.join(format!("{stem}.{ext}")))
    .find(|p| p.is_file() && AlignmentFormat::from_path(p).is_some())
}

/// The tier read by default: MFA's phone tier.
pub const DEFAULT_TIER: &str = "phones";

/// Whether `path` holds an alignment rather than a take: a `.TextGrid`,
/// `.lab` or `.PHN` file, or JSON whose `format` is `facepem-alignment`.
pub fn is_alignment_file(path: &Path) -> bool {
    match AlignmentFormat::from_path(path) {
        Some(AlignmentFormat::Json) => std::fs::read(path).ok().is_some_and(|b| {
            #[derive(serde::Deserialize)]
            struct Head {
                format: String,
            }
            serde_json::from_slice::<Head>(&b).is_ok_and(|h| h.format == json::FORMAT)
        }),
        Some(_) => true,
        None => false,
    }
}
