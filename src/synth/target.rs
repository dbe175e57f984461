//! What to synthesise: timed phoneme segments covering the utterance from
//! time 0, the target emotion over time, and optional key shapes.
//!
//! ```
//! use facepem::synth::target::EmotionTrack;
//! use facepem::take::Emotion;
//! let track = EmotionTrack::parse("0:happy, 2.5:sad").unwrap();
//! assert_eq!(track.at(1.0), Emotion::Happy);
//! assert_eq!(track.at(3.0), Emotion::Sad);
//! assert_eq!(EmotionTrack::parse("angry").unwrap().at(9.0), Emotion::Angry);
//! ```

use crate::error::{Error, Result};
use crate::phoneme::{Alignment, Phoneme, Segment};
use crate::take::Emotion;
use serde::Serialize;

/// The target emotion over time: each entry holds from its time on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EmotionTrack {
    points: Vec<(f64, Emotion)>,
}

impl std::str::FromStr for EmotionTrack {
    type Err = Error;

    fn from_str(s: &str) -> Result<EmotionTrack> {
        EmotionTrack::parse(s)
    }
}

impl EmotionTrack {
    pub fn constant(e: Emotion) -> EmotionTrack {
        EmotionTrack {
            points: vec![(0.0, e)],
        }
    }

    /// `happy`, or a timestamped track `0:happy,2.5:sad` (seconds, increasing).
    pub fn parse(s: &str) -> Result<EmotionTrack> {
        let bad = |what: &str| {
            Error::setting(
                "emotion",
                format!(
                    "'{s}': {what} (expected happy, angry, sad, or a track such as 0:happy,2.5:sad)"
                ),
            )
        };
        if let Some(e) = Emotion::parse(s) {
            return Ok(EmotionTrack::constant(e));
        }
        let mut points: Vec<(f64, Emotion)> = Vec::new();
        for part in s.split(',') {
            let (t, e) = part
                .split_once(':')
                .ok_or_else(|| bad("no time:emotion pair"))?;
            let t: f64 = t
                .trim()
                .parse()
                .ok()
                .filter(|t: &f64| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| bad("a time is not a non-negative number"))?;
            let e = Emotion::parse(e).ok_or_else(|| bad("unknown emotion"))?;
            if points.last().is_some_and(|p| p.0 >= t) {
                return Err(bad("times must increase"));
            }
            points.push((t, e));
        }
        if points.is_empty() {
            return Err(bad("empty"));
        }
        points[0].0 = 0.0; // the first emotion also holds before its time
        Ok(EmotionTrack { points })
    }

    /// The emotion at time `t`.
    pub fn at(&self, t: f64) -> Emotion {
        self.points
            .iter()
            .rev()
            .find(|p| p.0 <= t)
            .unwrap_or(&self.points[0])
            .1
    }

    /// The single emotion of a constant track.
    pub fn single(&self) -> Option<Emotion> {
        (self.points.len() == 1).then(|| self.points[0].1)
    }

    /// The emotion that holds longest over `[0, end)`.
    pub fn dominant(&self, end: f64) -> Emotion {
        let mut time = [0.0; 3];
        for (i, &(t, e)) in self.points.iter().enumerate() {
            let until = self.points.get(i + 1).map_or(end, |p| p.0).min(end);
            time[e as usize] += (until - t).max(0.0);
        }
        Emotion::ALL[(0..3).fold(0, |b, i| if time[i] > time[b] { i } else { b })]
    }
}

/// A key shape: the face wanted at `time` (ConstrCost), as the LRC of its
/// displacement from a neutral face, so that it applies to any actor's face.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyShape {
    pub time: f64,
    /// LRC (all regions, the model's PCA) of the face minus that of its neutral face.
    pub lrc: Vec<f64>,
}

/// A synthesis target.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Contiguous from 0, silence in the gaps.
    pub segments: Vec<Segment>,
    pub emotion: EmotionTrack,
    pub keys: Vec<KeyShape>,
    pub text: Option<String>,
}

/// Seconds for a message: three decimals, or powers of ten when huge.
fn seconds(x: f64) -> String {
    if x.abs() < 1e6 {
        format!("{x:.3}")
    } else {
        format!("{x:.3e}")
    }
}

/// The longest utterance synthesised (the viewer's limit is about 45 min).
pub const MAX_SECONDS: f64 = 1800.0;

impl Target {
    /// Refuses empty or over-long targets and key shapes outside the utterance.
    pub fn check(&self) -> Result<()> {
        if self.segments.is_empty() {
            return Err(Error::invalid("nothing to synthesise: no segments"));
        }
        let d = self.duration();
        if !(d.is_finite() && d <= MAX_SECONDS) {
            return Err(Error::invalid(format!(
                "the utterance lasts {} s; at most {MAX_SECONDS} s can be synthesised at once",
                seconds(d)
            )));
        }
        if let Some((t, e)) = self.emotion.points.iter().find(|(t, _)| *t >= d) {
            return Err(Error::setting(
                "emotion",
                format!("switches to {e} at {t} s, after the utterance ends ({d:.3} s)"),
            ));
        }
        if let Some(k) = self.keys.iter().find(|k| !(k.time >= 0.0 && k.time < d)) {
            return Err(Error::invalid(format!(
                "a key shape at {} s lies outside the utterance (0 to {} s)",
                seconds(k.time),
                seconds(d)
            )));
        }
        Ok(())
    }

    /// From an alignment: gaps (and any lead-in) become silence.
    pub fn from_alignment(a: &Alignment, emotion: EmotionTrack) -> Result<Target> {
        if a.is_empty() {
            return Err(Error::invalid("the transcript has no segments"));
        }
        Ok(Target {
            segments: contiguous(a.segments(), a.end()),
            emotion,
            keys: Vec::new(),
            text: None,
        })
    }

    /// Duration, seconds.
    pub fn duration(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.end)
    }

    /// The target as an alignment (for outputs that carry one).
    pub fn alignment(&self) -> Result<Alignment> {
        Alignment::new(self.segments.clone()).map_err(|e| Error::Internal(e.msg))
    }
}

/// `segments` made contiguous over `[0, end)`: gaps and the lead-in are
/// silence, neighbouring silences merged.
pub fn contiguous(segments: &[Segment], end: f64) -> Vec<Segment> {
    let sil = Phoneme::silence();
    let mut out: Vec<Segment> = Vec::with_capacity(segments.len() + 2);
    let push = |s: Segment, out: &mut Vec<Segment>| {
        if s.end <= s.start {
            return;
        }
        match out.last_mut() {
            Some(l) if l.phoneme.is_silence() && s.phoneme.is_silence() => l.end = s.end,
            _ => out.push(s),
        }
    };
    let mut t = 0.0;
    for s in segments {
        if s.start > t + 1e-9 {
            push(
                Segment {
                    phoneme: sil,
                    start: t,
                    end: s.start,
                },
                &mut out,
            );
        }
        let start = s.start.max(t);
        push(
            Segment {
                phoneme: s.phoneme,
                start,
                end: s.end,
            },
            &mut out,
        );
        t = t.max(s.end);
    }
    if end > t + 1e-9 {
        push(
            Segment {
                phoneme: sil,
                start: t,
                end,
            },
            &mut out,
        );
    }
    out
}
