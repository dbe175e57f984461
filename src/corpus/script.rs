//! What the virtual actors say and when: passages of Harvard sentences,
//! pronounced with CMUdict and timed by a per-phoneme duration model with an
//! emotion-dependent speaking rate, pauses at punctuation, phrase-final
//! lengthening and random variation.

use super::actor::Actor;
use crate::error::{Error, Result};
use crate::phoneme::lexicon::{Lexicon, Token, harvard_sentences};
use crate::phoneme::words::{inherent_ms, stress_factor};
use crate::phoneme::{Alignment, Phoneme, Segment};
use crate::take::Emotion;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal};

/// Harvard lists 1–3 make up the script (lists 4–6 stay out of the corpus).
const SCRIPT_SENTENCES: usize = 30;
const SENTENCES_PER_PASSAGE: usize = 3;
/// Passages in the script (`--sentences` at most).
pub const PASSAGES: usize = SCRIPT_SENTENCES / SENTENCES_PER_PASSAGE;

/// One item of the recording script: a few sentences read as one take.
#[derive(Debug, Clone, PartialEq)]
pub struct Passage {
    pub id: String,
    pub text: String,
}

/// The first `n` passages (at most 10).
pub fn passages(n: usize) -> Result<Vec<Passage>> {
    let max = PASSAGES;
    if n == 0 || n > max {
        return Err(Error::setting(
            "sentences",
            format!("must be between 1 and {max}, got {n}"),
        ));
    }
    let all = harvard_sentences();
    Ok((0..n)
        .map(|i| {
            let s = &all[i * SENTENCES_PER_PASSAGE..(i + 1) * SENTENCES_PER_PASSAGE];
            Passage {
                id: format!("s{:02}", i + 1),
                text: s
                    .iter()
                    .map(|x| x.text.as_str())
                    .collect::<Vec<_>>()
                    .join(" "),
            }
        })
        .collect())
}

/// A timed phone with what the face animation needs to know about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedPhone {
    pub phoneme: Phoneme,
    pub start: f64,
    pub end: f64,
    /// Primary-stressed vowel of a content word: a place for a brow flash or nod.
    pub accent: bool,
}

impl TimedPhone {
    pub fn centre(&self) -> f64 {
        0.5 * (self.start + self.end)
    }
}

/// Duration multiplier for an emotion (`None`: neutral speech): anger and
/// happiness a little faster than neutral, sadness 10–20% slower
/// (face-figures.md).
pub fn rate_factor(e: Option<Emotion>) -> f64 {
    match e {
        None => 1.0,
        Some(Emotion::Happy) => 0.96,
        Some(Emotion::Angry) => 0.92,
        Some(Emotion::Sad) => 1.17,
    }
}

const FUNCTION_WORDS: [&str; 14] = [
    "the", "and", "was", "were", "with", "from", "that", "this", "there", "when", "into", "your",
    "their", "what",
];

/// Times a passage for `actor` speaking with `emotion` (`None`: neutrally).
pub fn time_passage(
    text: &str,
    emotion: Option<Emotion>,
    actor: &Actor,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<TimedPhone>> {
    let tokens = Lexicon::cmudict().tokenize(text)?;
    let jitter = LogNormal::new(0.0, 0.12).expect("finite");
    let rate = rate_factor(emotion) * actor.duration_scale;
    let pause_scale = if emotion == Some(Emotion::Sad) {
        1.45
    } else {
        1.0
    };
    let sil = Phoneme::silence();
    let mut t = 0.0;
    let mut phones = vec![];
    let push = |phones: &mut Vec<TimedPhone>, t: &mut f64, phoneme, dur: f64, accent| {
        phones.push(TimedPhone {
            phoneme,
            start: *t,
            end: *t + dur,
            accent,
        });
        *t += dur;
    };
    push(&mut phones, &mut t, sil, rng.random_range(0.4..0.6), false);
    for (i, token) in tokens.iter().enumerate() {
        match token {
            Token::Pause { sentence_end } => {
                let base = if *sentence_end { 0.42 } else { 0.18 };
                let last = i + 1 == tokens.len();
                let dur = if last {
                    rng.random_range(0.45..0.65)
                } else {
                    base * pause_scale * rng.random_range(0.75..1.3)
                };
                push(&mut phones, &mut t, sil, dur, false);
            }
            Token::Word { text, phones: pron } => {
                let content = text.len() >= 4 && !FUNCTION_WORDS.contains(&text.as_str());
                let before_pause = matches!(tokens.get(i + 1), Some(Token::Pause { .. }) | None);
                for (k, ph) in pron.iter().enumerate() {
                    let stress = stress_factor(ph);
                    // Phrase-final lengthening of the word before a pause.
                    let last_syllable = before_pause
                        && pron[k..].iter().filter(|p| p.stress.is_some()).count() <= 1;
                    let final_len = if last_syllable { 1.35 } else { 1.0 };
                    let dur =
                        (inherent_ms(ph.phoneme) * stress * final_len * rate * jitter.sample(rng)
                            / 1000.0)
                            .max(0.03);
                    push(
                        &mut phones,
                        &mut t,
                        ph.phoneme,
                        dur,
                        content && ph.stress == Some(1),
                    );
                }
            }
        }
    }
    if phones.last().is_some_and(|p| p.phoneme != sil) {
        push(
            &mut phones,
            &mut t,
            sil,
            rng.random_range(0.45..0.65),
            false,
        );
    }
    Ok(phones)
}

/// The phones as an alignment (the take's `.TextGrid`).
pub fn to_alignment(phones: &[TimedPhone]) -> Alignment {
    let segs = phones
        .iter()
        .map(|p| Segment {
            phoneme: p.phoneme,
            start: p.start,
            end: p.end,
        })
        .collect();
    Alignment::new(segs).expect("generated phones are ordered")
}
