//! Take file formats: C3D, TRC, CSV and facepem JSON (read and write), and
//! OpenFace 2.x CSV (read). The format follows the file extension; OpenFace
//! CSV is chosen explicitly because it shares `.csv` with facepem's CSV.
//!
//! All coordinates are millimetres. Each format keeps what it can hold:
//!
//! | format | precision | metadata | alignment |
//! |---|---|---|---|
//! | C3D float | 32-bit float | actor, sentence, text, emotion (`FACEPEM` group) | no |
//! | C3D integer | scale / 2 | as float | no |
//! | TRC, CSV | exact (shortest round-trip decimals) | no | no |
//! | JSON | exact | all | yes |

pub mod c3d;
mod csv;
mod json;
mod openface;
mod trc;

pub use c3d::PointStorage;

use crate::error::{Error, ParseError, Result};
use crate::take::Take;
use std::io::Write;
use std::path::Path;

/// A take file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TakeFormat {
    C3d,
    Trc,
    Csv,
    Json,
    /// OpenFace 2.x CSV output (read only).
    OpenFace,
}

/// Options for reading takes.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Frame rate to use instead of the one derived from a CSV time column.
    pub fps: Option<f64>,
}

/// Options for writing takes.
#[derive(Debug, Clone, Copy, Default)]
pub struct WriteOptions {
    /// C3D point storage: float (default) or integer with a scale.
    pub c3d_storage: PointStorage,
}

impl TakeFormat {
    /// The format of a path by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<TakeFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Self::from_name(&ext).filter(|f| *f != TakeFormat::OpenFace)
    }

    /// A format by name (`c3d`, `trc`, `csv`, `json`, `openface`).
    pub fn from_name(name: &str) -> Option<TakeFormat> {
        match name.to_ascii_lowercase().as_str() {
            "c3d" => Some(TakeFormat::C3d),
            "trc" => Some(TakeFormat::Trc),
            "csv" => Some(TakeFormat::Csv),
            "json" => Some(TakeFormat::Json),
            "openface" => Some(TakeFormat::OpenFace),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TakeFormat::C3d => "c3d",
            TakeFormat::Trc => "trc",
            TakeFormat::Csv => "csv",
            TakeFormat::Json => "json",
            TakeFormat::OpenFace => "openface",
        }
    }

    /// Parses a take from a file's bytes.
    pub fn parse(self, bytes: &[u8], opts: &ReadOptions) -> Result<Take, ParseError> {
        let text = || crate::phoneme::formats::decode_text(bytes);
        match self {
            TakeFormat::C3d => c3d::parse(bytes),
            TakeFormat::Trc => trc::parse(&text()?),
            TakeFormat::Csv => csv::parse(bytes, opts),
            TakeFormat::Json => json::parse(bytes),
            TakeFormat::OpenFace => openface::parse(bytes, opts),
        }
    }

    /// Serialises a take; `name` is the file name some formats record.
    pub fn write(
        self,
        take: &Take,
        name: &str,
        opts: &WriteOptions,
        w: &mut dyn Write,
    ) -> Result<()> {
        let r = match self {
            TakeFormat::C3d => c3d::write(take, opts.c3d_storage, w),
            TakeFormat::Trc => trc::write(take, name, w),
            TakeFormat::Csv => csv::write(take, w),
            TakeFormat::Json => json::write(take, w).map_err(|e| e.to_string()),
            TakeFormat::OpenFace => {
                Err("OpenFace CSV can be read, not written; write .csv for facepem CSV".into())
            }
        };
        r.map_err(Error::Invalid)
    }

    /// Whether the format stores the phoneme alignment.
    pub fn keeps_alignment(self) -> bool {
        self == TakeFormat::Json
    }

    /// Whether the format stores the take's metadata (actor, sentence, text, emotion).
    pub fn keeps_metadata(self) -> bool {
        matches!(self, TakeFormat::C3d | TakeFormat::Json)
    }
}

/// The format of `path`: `explicit` if given, else by extension.
pub fn format_for(path: &Path, explicit: Option<TakeFormat>) -> Result<TakeFormat> {
    explicit
        .or_else(|| TakeFormat::from_path(path))
        .ok_or_else(|| Error::Unsupported {
            path: path.to_path_buf(),
            msg: "unknown take extension (expected .c3d, .trc, .csv or .json)".into(),
        })
}

/// Reads a take file.
pub fn read_take(path: &Path, format: Option<TakeFormat>, opts: &ReadOptions) -> Result<Take> {
    let format = format_for(path, format)?;
    let bytes = crate::input::read_checked(path, 512, crate::input::MAX_TAKE_BYTES, |head| {
        // A C3D is refused at its header, before the rest is read.
        match format {
            TakeFormat::C3d => c3d::check_header(head).map_err(|e| e.in_file(path)),
            _ => Ok(()),
        }
    })?;
    format.parse(&bytes, opts).map_err(|e| e.in_file(path))
}

/// Writes a take file atomically.
pub fn write_take(
    path: &Path,
    take: &Take,
    format: Option<TakeFormat>,
    opts: &WriteOptions,
) -> Result<()> {
    let format = format_for(path, format)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("take");
    // Serialise first: a take that cannot be written leaves no file at all.
    let mut bytes = Vec::new();
    format
        .write(take, name, opts, &mut bytes)
        .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
    crate::output::write_bytes_atomic(path, &bytes)
}

/// Reads `x, y, z` from `fields[at..at + 3]`: all empty (or absent) is a gap;
/// a partial triple, text or a non-finite number is an error.
pub(crate) fn parse_xyz(
    fields: &[&str],
    at: usize,
    line: usize,
    marker: &str,
) -> Result<Option<[f64; 3]>, ParseError> {
    let f: Vec<&str> = (0..3)
        .map(|k| fields.get(at + k).map_or("", |s| s.trim()))
        .collect();
    if f.iter().all(|s| s.is_empty()) {
        return Ok(None);
    }
    let mut p = [0.0; 3];
    for k in 0..3 {
        let v = f[k].parse::<f64>().ok().filter(|v| v.is_finite());
        p[k] = v.ok_or_else(|| {
            ParseError::at_line(line, format!(
                "marker '{marker}': '{}' is not a finite coordinate (leave all three fields empty for a missing sample)",
                f[k]
            ))
        })?;
    }
    Ok(Some(p))
}

/// Appends `sep x sep y sep z` (shortest exact decimals) or three empty fields.
pub(crate) fn push_xyz(line: &mut String, sep: char, p: Option<[f64; 3]>) {
    let mut buffer = ryu::Buffer::new();
    for k in 0..3 {
        line.push(sep);
        if let Some(p) = p {
            push_shortest(line, &mut buffer, p[k]);
        }
    }
}

/// `x` in the shortest decimals that read back exactly, without exponent, as
/// `{}` writes it, but through ryu (several times faster): its `.0` dropped,
/// and `{}` itself where ryu would use an exponent. Where two shortest forms
/// are equally near, ryu takes the even last digit and `{}` the higher one.
pub(crate) fn push_shortest(line: &mut String, buffer: &mut ryu::Buffer, x: f64) {
    use std::fmt::Write as _;
    if push_thousandths(line, x) {
        return;
    }
    let s = buffer.format(x);
    if s.contains(['e', 'N', 'i']) {
        let _ = write!(line, "{x}");
    } else {
        line.push_str(s.strip_suffix(".0").unwrap_or(s));
    }
}

/// Writes `x` from its integer thousandths when it is the double nearest a
/// decimal of at most three places (as synthesised clips are, see
/// `synth::CLIP_STEPS_PER_MM`): the same digits as the shortest form, several
/// times faster. False, writing nothing, for any other value.
fn push_thousandths(line: &mut String, x: f64) -> bool {
    let k = (x * 1000.0).round();
    if x == 0.0 || !k.is_finite() || k.abs() >= 1e15 || k / 1000.0 != x {
        return false;
    }
    let k = k as i64;
    let (whole, frac) = (k.unsigned_abs() / 1000, k.unsigned_abs() % 1000);
    if k < 0 {
        line.push('-');
    }
    line.push_str(itoa::Buffer::new().format(whole));
    if frac > 0 {
        let digits = [frac / 100, frac / 10 % 10, frac % 10];
        let used = if frac % 100 == 0 {
            1
        } else if frac % 10 == 0 {
            2
        } else {
            3
        };
        line.push('.');
        digits[..used]
            .iter()
            .for_each(|&d| line.push(char::from(b'0' + d as u8)));
    }
    true
}

/// Frame rate from a column of times, checked to be evenly spaced within
/// `tolerance` (relative) or `abs_tolerance` seconds, whichever is larger,
/// rounded to `decimals` decimal places.
pub(crate) fn rate_from_times(
    times: &[(f64, usize)],
    tolerance: f64,
    abs_tolerance: f64,
    decimals: i32,
) -> Result<f64, ParseError> {
    if times.len() < 2 {
        return Err(ParseError::whole(
            "the frame rate cannot be derived from fewer than two frames; give it explicitly (`fps`)",
        ));
    }
    if let Some(w) = times.windows(2).find(|w| w[1].0 <= w[0].0) {
        return Err(ParseError::at_line(
            w[1].1,
            format!("time {} does not increase", w[1].0),
        ));
    }
    // Least-squares slope of time against frame index: robust to rounded times.
    let n = times.len() as f64;
    let mean_i = (n - 1.0) / 2.0;
    let mean_t = times.iter().map(|t| t.0).sum::<f64>() / n;
    let (sxy, sxx) = times.iter().enumerate().fold((0.0, 0.0), |(a, b), (i, t)| {
        let di = i as f64 - mean_i;
        (a + di * (t.0 - mean_t), b + di * di)
    });
    let dt = sxy / sxx;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ParseError::at_line(times[1].1, "times do not increase"));
    }
    let allowed = (tolerance * dt).max(abs_tolerance);
    for w in times.windows(2) {
        if ((w[1].0 - w[0].0) - dt).abs() > allowed {
            return Err(ParseError::at_line(
                w[1].1,
                format!(
                    "time {} breaks the even frame spacing of {dt:.6} s (frames must be evenly spaced, or give `fps`)",
                    w[1].0
                ),
            ));
        }
    }
    let scale = 10f64.powi(decimals);
    Ok((scale / dt).round() / scale)
}

/// The common video frame rate nearest `fps`, if within `rel_tol`; else `fps`.
pub(crate) fn snap_video_rate(fps: f64, rel_tol: f64) -> f64 {
    const RATES: [f64; 12] = [
        23.976, 24.0, 25.0, 29.97, 30.0, 50.0, 59.94, 60.0, 100.0, 119.88, 120.0, 240.0,
    ];
    RATES
        .into_iter()
        .filter(|r| (fps - r).abs() <= rel_tol * r)
        .min_by(|a, b| (fps - a).abs().total_cmp(&(fps - b).abs()))
        .unwrap_or(fps)
}

#[cfg(test)]
mod tests {
    #[test]
    fn shortest_decimals_are_those_of_display() {
        let mut buffer = ryu::Buffer::new();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut xs = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-7,
            123456.0,
            1e15,
            1e16,
            1e21,
            5e-324,
            f64::MAX,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            1.5e-5,
            9.999e-6,
        ];
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            xs.push(f64::from_bits(state));
            xs.push((state >> 11) as f64 / (1u64 << 40) as f64 - 4096.0);
            // Decimals of up to three places (clips), and their neighbours.
            let k = (state >> 20) as i64 % 20_000_000 - 10_000_000;
            let d = k as f64 / 1000.0;
            xs.extend([d, d.next_up(), d.next_down(), (k / 7) as f64 / 100.0]);
        }
        let mut same = 0;
        for &x in &xs {
            let mut line = String::new();
            super::push_shortest(&mut line, &mut buffer, x);
            let display = format!("{x}");
            assert_eq!(line.len(), display.len(), "{x:e}: {line} vs {display}");
            let back: f64 = line.parse().unwrap();
            assert!(
                back.to_bits() == x.to_bits() || (x.is_nan() && back.is_nan()),
                "{line}"
            );
            same += usize::from(line == display);
        }
        // Only ties between two shortest forms differ (measured: 1 in ~1,000).
        assert!(
            same as f64 > 0.99 * xs.len() as f64,
            "{same} of {}",
            xs.len()
        );
    }
}
