//! Word alignments made phone alignments: for a lab that has only word
//! timings (a corpus's own word alignment, a `words` tier), each word's
//! CMUdict pronunciation is placed inside the word's interval, its phones
//! sharing the interval in proportion to their inherent durations (Klatt's,
//! with CMUdict's stress), so that a long vowel takes more of the word than
//! the plosive before it.
//!
//! ```
//! use facepem::phoneme::lexicon::Lexicon;
//! use facepem::phoneme::words::{WordSpan, place_phones};
//! let words = [
//!     WordSpan::new("sil", 0.0, 0.95),
//!     WordSpan::new("bin", 0.95, 1.18),
//!     WordSpan::new("sil", 1.18, 2.0),
//! ];
//! let a = place_phones(&words, Lexicon::cmudict()).unwrap();
//! let symbols: Vec<&str> = a.segments().iter().map(|s| s.phoneme.symbol()).collect();
//! assert_eq!(symbols, ["SIL", "B", "IH", "N", "SIL"]);
//! // The stressed vowel gets the largest share of the word.
//! assert!(a.segments()[2].duration() > a.segments()[1].duration());
//! assert_eq!((a.segments()[1].start, a.segments()[3].end), (0.95, 1.18));
//! ```

use super::lexicon::{Lexicon, Phone};
use super::{Alignment, Phoneme, Segment};
use crate::error::{Error, ParseError, Result};
use std::path::Path;

/// One word over `[start, end)` seconds; a silence label (`sil`, `sp`,
/// empty, …) is a pause.
#[derive(Debug, Clone, PartialEq)]
pub struct WordSpan {
    pub word: String,
    pub start: f64,
    pub end: f64,
}

impl WordSpan {
    pub fn new(word: impl Into<String>, start: f64, end: f64) -> WordSpan {
        WordSpan {
            word: word.into(),
            start,
            end,
        }
    }

    /// Whether the label is a pause rather than a word.
    pub fn is_pause(&self) -> bool {
        Phoneme::parse(&self.word).is_some_and(|p| p.is_silence())
    }
}

/// Inherent phone durations in ms (after Klatt 1979), before stress and rate.
pub fn inherent_ms(p: Phoneme) -> f64 {
    match p.symbol() {
        "AA" => 130.0,
        "AE" => 140.0,
        "AH" => 80.0,
        "AO" => 130.0,
        "AW" => 170.0,
        "AY" => 160.0,
        "EH" => 100.0,
        "ER" => 120.0,
        "EY" => 130.0,
        "IH" => 80.0,
        "IY" => 110.0,
        "OW" => 130.0,
        "OY" => 180.0,
        "UH" => 90.0,
        "UW" => 120.0,
        "P" => 85.0,
        "T" => 75.0,
        "K" => 80.0,
        "CH" => 100.0,
        "S" => 100.0,
        "SH" => 105.0,
        "F" => 95.0,
        "TH" => 90.0,
        "Z" => 80.0,
        "ZH" => 80.0,
        "JH" => 85.0,
        "NG" => 75.0,
        "B" | "M" | "G" => 70.0,
        "D" => 65.0,
        "R" => 65.0,
        "N" | "HH" | "L" | "W" => 60.0,
        "V" => 60.0,
        "Y" => 55.0,
        "DH" => 45.0,
        _ => 80.0,
    }
}

/// Klatt's duration factor for CMUdict's stress: primary stress lengthens,
/// an unstressed vowel shortens (a schwa most).
pub fn stress_factor(ph: &Phone) -> f64 {
    match ph.stress {
        Some(1) => 1.25,
        Some(0) if ph.phoneme.symbol() == "AH" => 0.6,
        Some(0) => 0.75,
        _ => 1.0,
    }
}

/// The phone alignment of `words`: each word's first CMUdict pronunciation
/// inside its interval, pauses as silence. A word CMUdict lacks is an
/// error naming it.
pub fn place_phones(words: &[WordSpan], lexicon: &Lexicon) -> Result<Alignment> {
    let mut segments = Vec::new();
    for w in words {
        if w.is_pause() {
            segments.push(Segment {
                phoneme: Phoneme::silence(),
                start: w.start,
                end: w.end,
            });
            continue;
        }
        let phones = lexicon.pronounce(&w.word).ok_or_else(|| {
            Error::invalid(format!(
                "word '{}' at {:.3} s is not in CMUdict (spell it as it sounds, or give a phone alignment)",
                w.word, w.start
            ))
        })?;
        let weights: Vec<f64> = phones
            .iter()
            .map(|p| inherent_ms(p.phoneme) * stress_factor(p))
            .collect();
        let total: f64 = weights.iter().sum();
        let mut t = w.start;
        for (k, (p, wt)) in phones.iter().zip(&weights).enumerate() {
            // The last phone ends exactly at the word's end.
            let end = if k + 1 == phones.len() {
                w.end
            } else {
                t + (w.end - w.start) * wt / total
            };
            segments.push(Segment {
                phoneme: p.phoneme,
                start: t,
                end,
            });
            t = end;
        }
    }
    Alignment::new(segments).map_err(|e| Error::invalid(e.msg))
}

/// The words of the text, pauses left out, joined by spaces.
pub fn text_of(words: &[WordSpan]) -> String {
    words
        .iter()
        .filter(|w| !w.is_pause())
        .map(|w| w.word.as_str())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Reads a word alignment: a TextGrid's `words` tier (or `tier`, or its
/// only interval tier).
pub fn read_words(path: &Path, tier: Option<&str>) -> Result<Vec<WordSpan>> {
    let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
    parse_words(&bytes, path, tier)
}

/// A word alignment from a file's bytes, `path` naming it in errors.
pub fn parse_words(bytes: &[u8], path: &Path, tier: Option<&str>) -> Result<Vec<WordSpan>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if ext.as_deref() != Some("textgrid") {
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            msg: "word alignments are read from TextGrids (a `words` tier); convert this one to a TextGrid".into(),
        });
    }
    let parse = || -> std::result::Result<Vec<WordSpan>, ParseError> {
        let text = super::formats::decode_text(bytes)?;
        spans_of(&super::formats::textgrid_intervals(
            &text, tier, WORDS_TIER,
        )?)
    };
    parse().map_err(|e| e.in_file(path))
}

/// Word spans from a tier's intervals (start, end, text, line), checked:
/// finite, in order, not overlapping.
pub(crate) fn spans_of(
    intervals: &[(f64, f64, String, usize)],
) -> std::result::Result<Vec<WordSpan>, ParseError> {
    let mut out = Vec::with_capacity(intervals.len());
    for &(start, end, ref word, line) in intervals {
        if !(start.is_finite() && end.is_finite() && start >= 0.0 && end >= start) {
            return Err(ParseError::at_line(
                line,
                format!("word '{word}' has times {start} to {end}"),
            ));
        }
        if out.last().is_some_and(|p: &WordSpan| start + 1e-9 < p.end) {
            return Err(ParseError::at_line(
                line,
                format!("word '{word}' starts before the previous word ends"),
            ));
        }
        out.push(WordSpan::new(word.trim(), start, end));
    }
    Ok(out)
}

/// The tier word alignments are read from by default (MFA's and GRID's name).
pub const WORDS_TIER: &str = "words";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_follow_the_inherent_durations() {
        // "at": AE1 (140 × 1.25 = 175) and T (75): 0.7 and 0.3 of the word.
        let a = place_phones(&[WordSpan::new("at", 1.0, 1.5)], Lexicon::cmudict()).unwrap();
        let s = a.segments();
        assert_eq!(s.len(), 2);
        assert!((s[0].end - 1.35).abs() < 1e-12, "{:?}", s);
        assert_eq!(s[1].end, 1.5);
    }

    #[test]
    fn unknown_words_are_named() {
        let e = place_phones(&[WordSpan::new("qzxv", 0.0, 0.4)], Lexicon::cmudict()).unwrap_err();
        assert!(e.to_string().contains("'qzxv'"), "{e}");
    }

    #[test]
    fn pauses_are_silence_and_the_text_leaves_them_out() {
        let w = [
            WordSpan::new("sil", 0.0, 0.5),
            WordSpan::new("set", 0.5, 0.8),
            WordSpan::new("sp", 0.8, 0.9),
            WordSpan::new("red", 0.9, 1.2),
        ];
        assert_eq!(text_of(&w), "set red");
        let a = place_phones(&w, Lexicon::cmudict()).unwrap();
        assert!(a.segments()[0].phoneme.is_silence());
        assert!(a.segments()[4].phoneme.is_silence());
    }
}
