//! Pronunciations from the CMU Pronouncing Dictionary (`phonemes/cmudict/`,
//! BSD-style licence kept beside it) and text tokenisation.
//!
//! ```
//! use facepem::phoneme::lexicon::{Lexicon, Token};
//! let lex = Lexicon::cmudict();
//! let tokens = lex.tokenize("We will meet, again.").unwrap();
//! assert!(matches!(tokens[2], Token::Word { .. }));
//! assert_eq!(tokens[3], Token::Pause { sentence_end: false });
//! ```

use super::Phoneme;
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::sync::OnceLock;

const CMUDICT: &str = include_str!("../../phonemes/cmudict/cmudict.dict");

/// One phone of a pronunciation; vowels carry CMUdict's stress (0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Phone {
    pub phoneme: Phoneme,
    pub stress: Option<u8>,
}

/// A word's pronunciation or a pause from punctuation.
#[derive(Debug, Clone, PartialEq)]
pub enum Token {
    Word {
        text: String,
        phones: Vec<Phone>,
    },
    /// A comma-like pause, or the end of a sentence (`.`, `?`, `!`).
    Pause {
        sentence_end: bool,
    },
}

/// Word → pronunciation (first CMUdict variant).
pub struct Lexicon {
    words: Words,
}

enum Words {
    Parsed(HashMap<String, Vec<Phone>>),
    /// The embedded dictionary, read for the words asked only: parsing all
    /// 135,000 lines took longer than the rest of a synthesis.
    Embedded(&'static str),
}

/// One CMUdict line's word (`None` for blank lines and `word(2)` variants)
/// and its phones, unparsed.
fn split_line(line: &str) -> Option<(&str, &str)> {
    let line = line.split('#').next().unwrap_or("").trim_start();
    let (word, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
    (!word.is_empty() && !word.ends_with(')')).then_some((word, rest))
}

fn unknown_phone(line: usize, text: &str) -> Error {
    Error::invalid(format!("lexicon line {line}: unknown phone in '{text}'"))
}

fn parse_phones(rest: &str) -> Option<Vec<Phone>> {
    rest.split_whitespace()
        .map(|p| {
            let stress = p
                .chars()
                .last()
                .and_then(|c| c.to_digit(10))
                .map(|d| d as u8);
            Phoneme::parse(p).map(|phoneme| Phone { phoneme, stress })
        })
        .collect()
}

/// The line of `word` in CMUdict text sorted by word — the dictionary's own
/// order, where a few neighbouring lines are swapped — as its byte offset
/// and unparsed phones: bisection down to a few dozen lines, then a look at
/// each of them and two more on either side (for the swapped pairs).
fn find_sorted<'a>(text: &'a str, word: &str) -> Option<(usize, &'a str)> {
    const SCAN: usize = 1024;
    let bytes = text.as_bytes();
    let line_start = |at: usize| {
        bytes[..at]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |p| p + 1)
    };
    // A line's word with any `(2)` variant mark: the order the file is sorted by.
    let key = |at: usize| {
        let w = text[at..].split(char::is_whitespace).next().unwrap_or("");
        w.find('(').map_or(w, |p| &w[..p])
    };
    let (mut lo, mut hi) = (0, bytes.len());
    while hi - lo > SCAN {
        let mid = line_start(lo + (hi - lo) / 2).max(lo);
        if mid == lo {
            break;
        }
        if key(mid) < word {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let mut at = lo;
    for _ in 0..2 {
        at = line_start(at.saturating_sub(1));
    }
    let mut past = 0;
    while at < bytes.len() && past < 3 {
        let end = text[at..].find('\n').map_or(text.len(), |e| at + e);
        if let Some((w, rest)) = split_line(&text[at..end])
            && w == word
        {
            return Some((at, rest));
        }
        past += usize::from(at >= hi);
        at = end + 1;
    }
    None
}

impl Lexicon {
    /// The embedded CMU Pronouncing Dictionary.
    pub fn cmudict() -> &'static Lexicon {
        static LEX: Lexicon = Lexicon {
            words: Words::Embedded(CMUDICT),
        };
        &LEX
    }

    /// Parses CMUdict text: `word PH1 PH2 … [# comment]`; `word(2)` variants are skipped.
    pub fn parse(text: &str) -> Result<Lexicon> {
        let mut words = HashMap::new();
        for (i, line) in text.lines().enumerate() {
            if let Some((word, rest)) = split_line(line) {
                let phones = parse_phones(rest).ok_or_else(|| unknown_phone(i + 1, line))?;
                words.entry(word.to_string()).or_insert(phones);
            }
        }
        Ok(Lexicon {
            words: Words::Parsed(words),
        })
    }

    /// The pronunciations of `wanted` (lower case) that the lexicon has.
    fn look_up(&self, wanted: &[String]) -> Result<HashMap<String, Vec<Phone>>> {
        let mut found = HashMap::new();
        match &self.words {
            Words::Parsed(words) => {
                for w in wanted {
                    if let Some(p) = words.get(w) {
                        found.insert(w.clone(), p.clone());
                    }
                }
            }
            Words::Embedded(text) => {
                for w in wanted {
                    if let Some((offset, rest)) = find_sorted(text, w) {
                        let phones = parse_phones(rest).ok_or_else(|| {
                            unknown_phone(text[..offset].matches('\n').count() + 1, w)
                        })?;
                        found.insert(w.clone(), phones);
                    }
                }
            }
        }
        Ok(found)
    }

    pub fn pronounce(&self, word: &str) -> Option<Vec<Phone>> {
        let word = word.to_lowercase();
        let found = self.look_up(std::slice::from_ref(&word)).ok()?;
        found.get(&word).cloned()
    }

    /// Splits text into words and pauses; every word must be in the lexicon,
    /// else the error names all the missing ones.
    pub fn tokenize(&self, text: &str) -> Result<Vec<Token>> {
        let words: Vec<(String, &str)> = text
            .split_whitespace()
            .map(|raw| {
                let word: String = raw
                    .chars()
                    .filter(|c| c.is_alphanumeric() || *c == '\'')
                    .collect();
                (word.trim_matches('\'').to_lowercase(), raw)
            })
            .collect();
        let mut wanted: Vec<String> = words
            .iter()
            .filter(|(w, _)| !w.is_empty())
            .map(|(w, _)| w.clone())
            .collect();
        wanted.sort_unstable();
        wanted.dedup();
        let found = self.look_up(&wanted)?;
        let mut tokens = Vec::new();
        let mut missing = Vec::new();
        for (word, raw) in words {
            if !word.is_empty() {
                match found.get(&word) {
                    Some(p) => tokens.push(Token::Word {
                        text: word,
                        phones: p.clone(),
                    }),
                    None => missing.push(word),
                }
            }
            if raw.ends_with(['.', '?', '!']) {
                tokens.push(Token::Pause { sentence_end: true });
            } else if raw.ends_with([',', ';', ':']) {
                tokens.push(Token::Pause {
                    sentence_end: false,
                });
            }
        }
        if !missing.is_empty() {
            missing.dedup();
            return Err(Error::invalid(format!(
                "not in the lexicon (CMUdict): {}",
                missing.join(", ")
            )));
        }
        Ok(tokens)
    }
}

/// A sentence of the script shipped in `phonemes/harvard.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptSentence {
    pub id: String,
    pub text: String,
}

/// The Harvard sentences, lists 1–6.
pub fn harvard_sentences() -> &'static [ScriptSentence] {
    static S: OnceLock<Vec<ScriptSentence>> = OnceLock::new();
    S.get_or_init(|| {
        let text = include_str!("../../phonemes/harvard.txt");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("format facepem-sentences 1"),
            "harvard.txt format line"
        );
        lines
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
            .filter_map(|l| l.split_once(' '))
            .map(|(id, t)| ScriptSentence {
                id: id.into(),
                text: t.trim().into(),
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_every_word_of_the_embedded_dictionary_and_no_other() {
        let Words::Parsed(whole) = Lexicon::parse(CMUDICT).unwrap().words else {
            unreachable!()
        };
        for (word, phones) in &whole {
            let (at, rest) = find_sorted(CMUDICT, word).unwrap_or_else(|| panic!("{word}"));
            assert_eq!(&parse_phones(rest).unwrap(), phones, "{word}");
            assert!(CMUDICT[at..].starts_with(&format!("{word} ")), "{word}");
        }
        // Absent words, including ones that sort beside the swapped pairs.
        for w in [
            "",
            "aaaaaa",
            "sepulvedb",
            "stiltoo",
            "zzzzzz",
            "a(2)",
            "{",
            "\u{e9}t\u{e9}",
        ] {
            assert!(
                !whole.contains_key(w) && find_sorted(CMUDICT, w).is_none(),
                "{w}"
            );
        }
    }

    #[test]
    fn the_embedded_dictionary_reads_as_when_parsed_whole() {
        let whole = Lexicon::parse(CMUDICT).expect("the embedded dictionary parses");
        let text = "A bird's nest, 'tis read: aalborg (Record) sepultura zygote? Aaa!";
        let (lazy, full) = (
            Lexicon::cmudict().tokenize(text).unwrap(),
            whole.tokenize(text).unwrap(),
        );
        assert_eq!(lazy, full);
        assert_eq!(
            lazy.iter()
                .filter(|t| matches!(t, Token::Word { .. }))
                .count(),
            10
        );
        // The first variant, not a later one.
        let a = Lexicon::cmudict().pronounce("A").unwrap();
        assert_eq!(
            a.iter().map(|p| p.phoneme.to_string()).collect::<Vec<_>>(),
            ["AH"]
        );
        let err = Lexicon::cmudict()
            .tokenize("blorptastic and zzzyx")
            .unwrap_err()
            .to_string();
        assert!(err.contains("blorptastic, zzzyx"), "{err}");
        assert_eq!(Lexicon::cmudict().pronounce("blorptastic"), None);
    }
}
