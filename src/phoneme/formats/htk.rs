//! HTK label files (`start end label`, times in 100 ns units) and Festival
//! label files (a header ending in `#`, then `end_time colour label` in seconds).

use super::label_to_phoneme;
use crate::error::ParseError;
use crate::phoneme::{Alignment, Phoneme, Segment};
use std::io::Write;

/// HTK time unit: 100 ns.
const HTK_UNIT: f64 = 1e-7;

pub fn parse(text: &str) -> Result<Alignment, ParseError> {
    let festival_body = text
        .lines()
        .position(|l| l.trim() == "#")
        .filter(|_| !text.lines().next().is_some_and(starts_with_number));
    match festival_body {
        Some(hash_line) => parse_festival(text, hash_line + 1),
        None => parse_htk(text),
    }
}

fn starts_with_number(line: &str) -> bool {
    line.split_whitespace()
        .next()
        .is_some_and(|t| t.parse::<f64>().is_ok())
}

fn number(tok: &str, line: usize) -> Result<f64, ParseError> {
    tok.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| ParseError::at_line(line, format!("'{tok}' is not a time")))
}

/// HTK Book label syntax: `[start [end]] name [score] …`. A missing end is
/// the next label's start; `///` starts an alternative transcription.
fn parse_htk(text: &str) -> Result<Alignment, ParseError> {
    let mut rows: Vec<(Option<f64>, Option<f64>, &str, usize)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let f: Vec<&str> = raw.split_whitespace().collect();
        let is_num = |k: usize| f.get(k).is_some_and(|t| t.parse::<f64>().is_ok());
        match f.as_slice() {
            [] => continue,
            ["///", ..] => break, // an alternative transcription follows: keep the first
            [s, e, label, ..] if is_num(0) && is_num(1) => {
                rows.push((
                    Some(number(s, line)? * HTK_UNIT),
                    Some(number(e, line)? * HTK_UNIT),
                    label,
                    line,
                ));
            }
            [s, label, ..] if is_num(0) => {
                rows.push((Some(number(s, line)? * HTK_UNIT), None, label, line))
            }
            [label] => rows.push((None, None, label, line)),
            _ => {
                return Err(ParseError::at_line(
                    line,
                    "expected '[start [end]] label' (times in 100 ns units)",
                ));
            }
        }
    }
    let (mut segments, mut lines) = (Vec::new(), Vec::new());
    for k in 0..rows.len() {
        let (start, end, label, line) = rows[k];
        let prev_end = segments.last().map_or(0.0, |s: &Segment| s.end);
        let start = start.unwrap_or(prev_end);
        let end = match end.or_else(|| rows.get(k + 1).and_then(|r| r.0)) {
            Some(e) => e,
            None => {
                return Err(ParseError::at_line(
                    line,
                    "the label has no end time and no later label starts",
                ));
            }
        };
        segments.push(Segment {
            phoneme: label_to_phoneme(label, line, Phoneme::parse)?,
            start,
            end,
        });
        lines.push(line);
    }
    Alignment::from_located(segments, &lines)
}

fn parse_festival(text: &str, body_start: usize) -> Result<Alignment, ParseError> {
    let (mut segments, mut lines) = (Vec::new(), Vec::new());
    let mut prev_end = 0.0;
    for (i, raw) in text.lines().enumerate().skip(body_start) {
        let line = i + 1;
        let f: Vec<&str> = raw.split_whitespace().collect();
        let (end, label) = match f.as_slice() {
            [] => continue,
            [e, label] | [e, _, label, ..] => (number(e, line)?, *label),
            _ => {
                return Err(ParseError::at_line(
                    line,
                    "expected 'end_time colour label' (seconds)",
                ));
            }
        };
        segments.push(Segment {
            phoneme: label_to_phoneme(label, line, Phoneme::parse)?,
            start: prev_end,
            end,
        });
        lines.push(line);
        prev_end = end;
    }
    Alignment::from_located(segments, &lines)
}

/// Writes HTK `start end label` lines; times are rounded to 100 ns.
pub fn write(a: &Alignment, w: &mut dyn Write) -> std::io::Result<()> {
    let to_units = |t: f64| (t / HTK_UNIT).round() as i64;
    for s in a.segments() {
        let (start, end) = (to_units(s.start), to_units(s.end));
        // A segment shorter than the unit would round to nothing: leave it out.
        if end > start {
            writeln!(
                w,
                "{start} {end} {}",
                s.phoneme.symbol().to_ascii_lowercase()
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spans(a: &Alignment) -> Vec<(String, f64, f64)> {
        a.segments()
            .iter()
            .map(|s| (s.phoneme.to_string(), s.start, s.end))
            .collect()
    }

    fn close(a: &Alignment, want: &[(&str, f64, f64)]) {
        let got = spans(a);
        assert_eq!(got.len(), want.len(), "{got:?}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                g.0 == w.0 && (g.1 - w.1).abs() < 1e-12 && (g.2 - w.2).abs() < 1e-12,
                "{got:?}"
            );
        }
    }

    #[test]
    fn htk_lines_of_every_shape_and_only_the_first_transcription() {
        // start end label score; start label score (ends where the next
        // starts); a label alone (from the last end to the next start).
        let a = parse(
            "0 1000000 sil -3.5\n\n1000000 p -2.0\n2500000 3000000 aa\nm\n4000000 5000000 sil\n///\n0 9000000 sil\n",
        )
        .unwrap();
        let want = [
            ("SIL", 0.0, 0.1),
            ("P", 0.1, 0.25),
            ("AA", 0.25, 0.3),
            ("M", 0.3, 0.4),
            ("SIL", 0.4, 0.5),
        ];
        close(&a, &want);
        // Two words where the first is not a time: not a label line.
        let e = parse("0 1000000 sil\nsil 3.5\n").unwrap_err().to_string();
        assert!(
            e.starts_with("line 2: expected '[start [end]] label'"),
            "{e}"
        );
    }

    #[test]
    fn festival_lines_count_from_the_header_and_skip_blanks() {
        let a = parse("separator ;\nnfields 1\n#\n0.10 125 sil\n\n0.25 125 p\n").unwrap();
        close(&a, &[("SIL", 0.0, 0.1), ("P", 0.1, 0.25)]);
        let e = parse("separator ;\n#\n0.10 125 sil\nx\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 4: "), "{e}");
        // An HTK file is HTK even with a `#` line: its first line starts with a time.
        let e = parse("0 1000000 sil\n#\n").unwrap_err().to_string();
        assert!(e.starts_with("line 2: "), "{e}");
    }

    #[test]
    fn segments_shorter_than_the_unit_are_left_out() {
        let a = Alignment::new(vec![
            Segment {
                phoneme: Phoneme::parse("sil").unwrap(),
                start: 0.0,
                end: 0.1,
            },
            Segment {
                phoneme: Phoneme::parse("p").unwrap(),
                start: 0.1,
                end: 0.1 + 3e-8,
            },
            Segment {
                phoneme: Phoneme::parse("aa").unwrap(),
                start: 0.1 + 3e-8,
                end: 0.2,
            },
        ])
        .unwrap();
        let mut out = Vec::new();
        write(&a, &mut out).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "0 1000000 sil\n1000000 2000000 aa\n"
        );
    }
}
