//! Praat TextGrid, long and short text forms.
//!
//! Both forms carry the same sequence of values; the long form only adds
//! names (`xmin = `), and index brackets (`intervals [3]:`). So, like Praat's
//! own text reader, the parser keeps numbers, strings and `<flags>` and skips
//! the rest, then reads the value sequence of the TextGrid object.

use super::label_to_phoneme;
use crate::error::ParseError;
use crate::phoneme::{Alignment, Phoneme, Segment};
use std::io::Write;

#[derive(Debug, Clone, PartialEq)]
enum Value {
    Num(f64),
    Str(String),
    Flag(String),
}

struct GridToken {
    value: Value,
    line: usize,
}

fn tokenize(text: &str) -> Result<Vec<GridToken>, ParseError> {
    let mut tokens = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1;
    while let Some(&c) = chars.peek() {
        match c {
            '\n' => {
                line += 1;
                chars.next();
            }
            '"' => {
                let start = line;
                chars.next();
                let mut s = String::new();
                loop {
                    match chars.next() {
                        Some('"') if chars.peek() == Some(&'"') => {
                            chars.next();
                            s.push('"');
                        }
                        Some('"') => break,
                        Some(ch) => {
                            line += (ch == '\n') as usize;
                            s.push(ch);
                        }
                        None => return Err(ParseError::at_line(start, "unterminated string")),
                    }
                }
                tokens.push(GridToken {
                    value: Value::Str(s),
                    line: start,
                });
            }
            '<' => {
                let word: String = take_word(&mut chars);
                tokens.push(GridToken {
                    value: Value::Flag(word),
                    line,
                });
            }
            '[' => while chars.next().is_some_and(|ch| ch != ']') {},
            '!' => {
                while chars.peek().is_some_and(|&ch| ch != '\n') {
                    chars.next();
                }
            }
            c if c.is_ascii_digit() || c == '-' || c == '+' || c == '.' => {
                let word = take_word(&mut chars);
                let n = word
                    .parse::<f64>()
                    .map_err(|_| ParseError::at_line(line, format!("'{word}' is not a number")))?;
                tokens.push(GridToken {
                    value: Value::Num(n),
                    line,
                });
            }
            c if c.is_whitespace() => {
                chars.next();
            }
            _ => {
                // A name such as `xmin`, `=` or `item`: skipped.
                take_word(&mut chars);
            }
        }
    }
    Ok(tokens)
}

fn take_word(chars: &mut std::iter::Peekable<std::str::Chars>) -> String {
    let mut w = String::new();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() || c == '"' || (c == '[' && !w.is_empty()) {
            break;
        }
        w.push(c);
        chars.next();
    }
    w
}

struct GridReader {
    tokens: std::vec::IntoIter<GridToken>,
    last_line: usize,
}

impl GridReader {
    fn next(&mut self, what: &str) -> Result<GridToken, ParseError> {
        let t = self.tokens.next().ok_or_else(|| {
            ParseError::at_line(
                self.last_line,
                format!("file ends where {what} was expected"),
            )
        })?;
        self.last_line = t.line;
        Ok(t)
    }

    fn num(&mut self, what: &str) -> Result<(f64, usize), ParseError> {
        match self.next(what)? {
            GridToken {
                value: Value::Num(n),
                line,
            } => Ok((n, line)),
            GridToken { value, line } => Err(ParseError::at_line(
                line,
                format!("expected {what} (a number), found {value:?}"),
            )),
        }
    }

    fn string(&mut self, what: &str) -> Result<(String, usize), ParseError> {
        match self.next(what)? {
            GridToken {
                value: Value::Str(s),
                line,
            } => Ok((s, line)),
            GridToken { value, line } => Err(ParseError::at_line(
                line,
                format!("expected {what} (a quoted string), found {value:?}"),
            )),
        }
    }

    fn count(&mut self, what: &str) -> Result<usize, ParseError> {
        let (n, line) = self.num(what)?;
        if n < 0.0 || n.fract() != 0.0 || n > 1e7 {
            return Err(ParseError::at_line(
                line,
                format!("{what} must be a whole number, found {n}"),
            ));
        }
        Ok(n as usize)
    }
}

struct Tier {
    name: String,
    intervals: Option<Vec<Interval>>,
}

/// Parses a TextGrid and takes the phones from tier `tier_name` (or the only
/// interval tier, when there is just one). A grid of words only (a `words`
/// tier and no `phones` tier, as GRID and word-level aligners write) has its
/// phones placed inside each word by CMUdict ([`place_phones`]).
///
/// [`place_phones`]: crate::phoneme::words::place_phones
pub fn parse(text: &str, tier_name: Option<&str>) -> Result<Alignment, ParseError> {
    let tiers = read_tiers(text)?;
    if tier_name.is_none() && words_only(&tiers) {
        let i = choose_tier(&tiers, Some(WORDS), WORDS)?;
        let intervals = tiers[i].intervals.as_deref().unwrap_or_default();
        return place_words(intervals);
    }
    let i = choose_tier(&tiers, tier_name, super::DEFAULT_TIER)?;
    let mut segments = Vec::new();
    let mut lines = Vec::new();
    for (xmin, xmax, label, line) in tiers[i].intervals.iter().flatten() {
        let phoneme = label_to_phoneme(label, *line, Phoneme::parse)?;
        segments.push(Segment {
            phoneme,
            start: *xmin,
            end: *xmax,
        });
        lines.push(*line);
    }
    Alignment::from_located(segments, &lines)
}

const WORDS: &str = crate::phoneme::words::WORDS_TIER;

/// Whether a grid holds words and no phones: a tier named `words` (or
/// `… - words`) and no tier of any kind named `phones` (or `… - phones`).
fn words_only(tiers: &[Tier]) -> bool {
    let phones = super::DEFAULT_TIER;
    let suffix = format!(" - {phones}");
    !tiers
        .iter()
        .any(|t| t.name == phones || t.name.ends_with(&suffix))
        && choose_tier(tiers, Some(WORDS), WORDS).is_ok()
}

/// Whether a TextGrid's text holds words and no phones (see [`parse`]).
pub fn holds_words_only(text: &str) -> bool {
    read_tiers(text).is_ok_and(|t| words_only(&t))
}

fn place_words(intervals: &[Interval]) -> Result<Alignment, ParseError> {
    use crate::phoneme::words::{place_phones, spans_of};
    let words = spans_of(intervals)?;
    place_phones(&words, crate::phoneme::lexicon::Lexicon::cmudict()).map_err(|e| {
        ParseError::whole(format!(
            "{e} (this grid holds words only; its phones are placed by CMUdict)"
        ))
    })
}

/// One interval of a tier: start, end, text and the line of its text.
pub(crate) type Interval = (f64, f64, String, usize);

/// The intervals of tier `tier_name` (by default `default`, as
/// [`choose_tier`] finds it).
pub(crate) fn intervals(
    text: &str,
    tier_name: Option<&str>,
    default: &str,
) -> Result<Vec<Interval>, ParseError> {
    let mut tiers = read_tiers(text)?;
    let i = choose_tier(&tiers, tier_name, default)?;
    Ok(tiers.swap_remove(i).intervals.expect("interval tier"))
}

/// Every tier of a TextGrid.
fn read_tiers(text: &str) -> Result<Vec<Tier>, ParseError> {
    let mut r = GridReader {
        tokens: tokenize(text)?.into_iter(),
        last_line: 1,
    };
    let (file_type, line) = r.string("the file type \"ooTextFile\"")?;
    // Older Praat wrote "ooTextFile short" for the short form.
    if file_type != "ooTextFile" && file_type != "ooTextFile short" {
        return Err(ParseError::at_line(
            line,
            format!("not a Praat text file (file type \"{file_type}\")"),
        ));
    }
    let (class, line) = r.string("the object class \"TextGrid\"")?;
    if class == "TextGrid chronological" || text.contains("\"TextGrid\" chronological") {
        return Err(ParseError::at_line(
            line,
            "Praat's chronological TextGrid is not supported; save it from Praat as a text file",
        ));
    }
    if class != "TextGrid" {
        return Err(ParseError::at_line(
            line,
            format!("object class is \"{class}\", expected \"TextGrid\""),
        ));
    }
    r.num("xmin")?;
    r.num("xmax")?;
    match r.next("tiers? <exists>")? {
        GridToken {
            value: Value::Flag(f),
            ..
        } if f == "<exists>" => {}
        GridToken {
            value: Value::Flag(f),
            line,
        } if f == "<absent>" => {
            return Err(ParseError::at_line(line, "the TextGrid has no tiers"));
        }
        GridToken { value, line } => {
            return Err(ParseError::at_line(
                line,
                format!("expected <exists> or <absent>, found {value:?}"),
            ));
        }
    }
    let n = r.count("the number of tiers")?;
    (0..n).map(|_| read_tier(&mut r)).collect()
}

fn read_tier(r: &mut GridReader) -> Result<Tier, ParseError> {
    let (class, line) = r.string("a tier class")?;
    let (name, _) = r.string("a tier name")?;
    r.num("tier xmin")?;
    r.num("tier xmax")?;
    let n = r.count("the number of intervals or points")?;
    match class.as_str() {
        "IntervalTier" => {
            let mut intervals = Vec::with_capacity(n.min(100_000));
            for _ in 0..n {
                let (xmin, _) = r.num("interval xmin")?;
                let (xmax, _) = r.num("interval xmax")?;
                let (text, line) = r.string("interval text")?;
                intervals.push((xmin, xmax, text, line));
            }
            Ok(Tier {
                name,
                intervals: Some(intervals),
            })
        }
        "TextTier" => {
            for _ in 0..n {
                r.num("point time")?;
                r.string("point mark")?;
            }
            Ok(Tier {
                name,
                intervals: None,
            })
        }
        other => Err(ParseError::at_line(
            line,
            format!("unknown tier class \"{other}\""),
        )),
    }
}

/// The index of the interval tier named `name` (default `default`); else the one whose name
/// ends in ` - name` (MFA's multi-speaker tiers, e.g. `spk1 - phones`); else,
/// when no tier was asked for by name and the grid has no tier of the default
/// name at all, its only interval tier (a tier asked for is never replaced).
fn choose_tier(tiers: &[Tier], asked: Option<&str>, default: &str) -> Result<usize, ParseError> {
    let name = asked.unwrap_or(default);
    let index = |t: &Tier| {
        tiers
            .iter()
            .position(|u| std::ptr::eq(u, t))
            .expect("one of the tiers")
    };
    let interval: Vec<&Tier> = tiers.iter().filter(|t| t.intervals.is_some()).collect();
    if let Some(t) = interval.iter().find(|t| t.name == name) {
        return Ok(index(t));
    }
    let suffix = format!(" - {name}");
    let speakers: Vec<&&Tier> = interval
        .iter()
        .filter(|t| t.name.ends_with(&suffix))
        .collect();
    let listed = |ts: &[&Tier]| {
        ts.iter()
            .map(|t| format!("\"{}\"", t.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match speakers.as_slice() {
        [one] => return Ok(index(one)),
        [] => {}
        many => {
            let ts: Vec<&Tier> = many.iter().map(|t| **t).collect();
            return Err(ParseError::whole(format!(
                "several speakers' tiers end in \"{suffix}\" ({}); choose one with `tier`",
                listed(&ts)
            )));
        }
    }
    if tiers.iter().any(|t| t.name == name) {
        return Err(ParseError::whole(format!(
            "tier \"{name}\" is a point tier, not an interval tier"
        )));
    }
    if let ([only], None) = (interval.as_slice(), asked) {
        return Ok(index(only));
    }
    let names = if interval.is_empty() {
        "none".to_string()
    } else {
        listed(&interval)
    };
    Err(ParseError::whole(format!(
        "no interval tier named \"{name}\" (interval tiers: {names})"
    )))
}

/// Writes the long text form with one interval tier; gaps become empty intervals.
pub fn write(a: &Alignment, tier: &str, w: &mut dyn Write) -> std::io::Result<()> {
    let mut intervals: Vec<(f64, f64, &str)> = Vec::new();
    let mut t = 0.0;
    for s in a.segments() {
        if s.start > t {
            intervals.push((t, s.start, ""));
        }
        let label = if s.phoneme.is_silence() {
            ""
        } else {
            s.phoneme.symbol()
        };
        intervals.push((s.start, s.end, label));
        t = s.end;
    }
    let end = a.end();
    writeln!(
        w,
        "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n"
    )?;
    writeln!(
        w,
        "xmin = 0 \nxmax = {end} \ntiers? <exists> \nsize = 1 \nitem []: "
    )?;
    writeln!(
        w,
        "    item [1]:\n        class = \"IntervalTier\" \n        name = \"{}\" ",
        tier.replace('"', "\"\"")
    )?;
    writeln!(
        w,
        "        xmin = 0 \n        xmax = {end} \n        intervals: size = {} ",
        intervals.len()
    )?;
    for (i, (x0, x1, label)) in intervals.iter().enumerate() {
        writeln!(w, "        intervals [{}]:", i + 1)?;
        writeln!(
            w,
            "            xmin = {x0} \n            xmax = {x1} \n            text = \"{label}\" "
        )?;
    }
    Ok(())
}
