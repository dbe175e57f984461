//! Phoneme durations for `--text`, fitted on the corpus's alignments:
//! `ln d = μ_phoneme + ρ_emotion` (a speaking rate per emotion), with the
//! mean pause within an utterance per emotion and the mean silence at its
//! edges.
//!
//! ```
//! use facepem::phoneme::{Alignment, Phoneme, Segment};
//! use facepem::synth::duration::DurationModel;
//! use facepem::take::Emotion;
//! let seg = |p: &str, a: f64, b: f64| Segment { phoneme: Phoneme::parse(p).unwrap(), start: a, end: b };
//! let fast = Alignment::new(vec![seg("AA", 0.2, 0.3), seg("B", 0.3, 0.35)]).unwrap();
//! let slow = Alignment::new(vec![seg("AA", 0.2, 0.4), seg("B", 0.4, 0.5)]).unwrap();
//! let m = DurationModel::fit([(&fast, Emotion::Angry), (&slow, Emotion::Sad)].into_iter()).unwrap();
//! assert!(m.duration(Phoneme::parse("AA").unwrap(), Emotion::Sad) > m.duration(Phoneme::parse("AA").unwrap(), Emotion::Angry));
//! ```

use super::target::{EmotionTrack, Target, contiguous};
use crate::emotion::Label;
use crate::error::{Error, Result};
use crate::phoneme::lexicon::{Lexicon, Token};
use crate::phoneme::{Alignment, Phoneme, Segment};
use crate::take::Emotion;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DurationModel {
    /// Mean log duration (s) of each phoneme seen.
    pub log_mean: BTreeMap<Phoneme, f64>,
    /// Mean log duration of all phonemes, for those never seen.
    pub log_mean_all: f64,
    /// Log speaking-rate offset of each emotion (happy, angry, sad).
    pub rate: [f64; 3],
    /// Mean pause within an utterance, seconds, per emotion.
    pub pause: [f64; 3],
    /// Mean silence before the first and after the last phoneme, seconds.
    pub edge: f64,
}

/// The longest text synthesised: 1800 s of speech is about 25 000 words.
pub const MAX_TEXT_BYTES: usize = 200_000;

impl DurationModel {
    /// Fits the model on aligned utterances with their emotions. Neutral
    /// takes (`None`) inform the phoneme means, pauses and edges but no
    /// emotion's rate; an emotion never seen speaks at the mean rate.
    pub fn fit<'a, E: Into<Label>>(
        takes: impl Iterator<Item = (&'a Alignment, E)>,
    ) -> Result<DurationModel> {
        let mut sums: BTreeMap<Phoneme, (f64, usize)> = BTreeMap::new();
        let mut by_take: Vec<(Label, Vec<(Phoneme, f64)>)> = Vec::new();
        let (mut pause, mut edge) = ([(0.0, 0usize); 3], (0.0, 0usize));
        let mut neutral_pause = (0.0, 0usize);
        for (a, e) in takes {
            let e: Label = e.into();
            let segs = contiguous(a.segments(), a.end());
            let mut phones = Vec::new();
            for (i, s) in segs.iter().enumerate() {
                if s.phoneme.is_silence() {
                    if i == 0 || i + 1 == segs.len() {
                        edge = (edge.0 + s.duration(), edge.1 + 1);
                    } else {
                        let p = match e {
                            Some(e) => &mut pause[e as usize],
                            None => &mut neutral_pause,
                        };
                        *p = (p.0 + s.duration(), p.1 + 1);
                    }
                } else {
                    let l = s.duration().max(1e-3).ln();
                    let x = sums.entry(s.phoneme).or_default();
                    *x = (x.0 + l, x.1 + 1);
                    phones.push((s.phoneme, l));
                }
            }
            by_take.push((e, phones));
        }
        let n: usize = sums.values().map(|v| v.1).sum();
        if n == 0 {
            return Err(Error::invalid(
                "the corpus alignments hold no phonemes to fit durations on",
            ));
        }
        let log_mean: BTreeMap<Phoneme, f64> =
            sums.iter().map(|(&p, &(s, c))| (p, s / c as f64)).collect();
        let log_mean_all = sums.values().map(|v| v.0).sum::<f64>() / n as f64;
        let mut rate = [(0.0, 0usize); 3];
        for (e, phones) in &by_take {
            let Some(e) = e else { continue };
            for (p, l) in phones {
                let r = &mut rate[*e as usize];
                *r = (r.0 + l - log_mean[p], r.1 + 1);
            }
        }
        let mean = |(s, c): (f64, usize), d: f64| if c > 0 { s / c as f64 } else { d };
        let all_pauses = pause
            .iter()
            .fold(neutral_pause, |a, p| (a.0 + p.0, a.1 + p.1));
        let pause_all = mean(all_pauses, 0.25);
        Ok(DurationModel {
            log_mean,
            log_mean_all,
            rate: rate.map(|r| mean(r, 0.0)),
            pause: pause.map(|p| mean(p, pause_all)),
            edge: mean(edge, 0.3),
        })
    }

    /// Expected duration of `p` spoken with emotion `e`, seconds.
    pub fn duration(&self, p: Phoneme, e: Emotion) -> f64 {
        let l = self.log_mean.get(&p).copied().unwrap_or(self.log_mean_all);
        (l + self.rate[e as usize]).exp()
    }

    /// A target from text: CMUdict pronunciations timed by the model at the
    /// speaking rate of the utterance's dominant emotion (found on a first
    /// timing at the first emotion's rate); punctuation pauses.
    /// Words missing from the lexicon are an error naming them.
    pub fn target_from_text(
        &self,
        text: &str,
        lexicon: &Lexicon,
        emotion: EmotionTrack,
    ) -> Result<Target> {
        // Far more than MAX_SECONDS of speech: refused before any work.
        if text.len() > MAX_TEXT_BYTES {
            return Err(Error::setting(
                "text",
                format!(
                    "is {} bytes long; at most {MAX_TEXT_BYTES} (about {} minutes of speech) can be synthesised at once",
                    text.len(),
                    super::target::MAX_SECONDS / 60.0
                ),
            ));
        }
        let tokens = lexicon.tokenize(text)?;
        if !tokens.iter().any(|t| matches!(t, Token::Word { .. })) {
            return Err(Error::setting("text", format!("'{text}' has no words")));
        }
        let first = self.timed(&tokens, emotion.at(0.0));
        let e = emotion.dominant(first.last().map_or(0.0, |s| s.end));
        Ok(Target {
            segments: self.timed(&tokens, e),
            emotion,
            keys: Vec::new(),
            text: Some(text.to_string()),
        })
    }

    /// Segments for `tokens` at the rate of `e`, silence at both ends.
    fn timed(&self, tokens: &[Token], e: Emotion) -> Vec<Segment> {
        let sil = Phoneme::silence();
        let mut segs = Vec::new();
        let mut t = 0.0;
        let mut push = |p: Phoneme, d: f64, segs: &mut Vec<Segment>| {
            segs.push(Segment {
                phoneme: p,
                start: t,
                end: t + d,
            });
            t += d;
        };
        push(sil, self.edge, &mut segs);
        for tok in tokens {
            match tok {
                Token::Word { phones, .. } => {
                    for ph in phones {
                        push(ph.phoneme, self.duration(ph.phoneme, e), &mut segs);
                    }
                }
                Token::Pause { .. } => push(sil, self.pause[e as usize], &mut segs),
            }
        }
        // Trailing pauses give way to the utterance's end.
        while segs.last().is_some_and(|s| s.phoneme.is_silence()) {
            segs.pop();
        }
        let end = segs.last().map_or(0.0, |s| s.end) + self.edge;
        contiguous(&segs, end)
    }
}
