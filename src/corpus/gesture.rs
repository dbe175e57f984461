//! Non-verbal motion that differs by emotion: blinks (rate and length),
//! brow activity on accented syllables, and head motion (amplitude, speed,
//! posture and accent nods). Rates and amplitudes after
//! `shared/notes/face-figures.md`: 15–25 blinks a minute of 100–400 ms, head
//! rotation of a few degrees, more with high arousal.

use super::actor::Actor;
use super::script::TimedPhone;
use crate::take::Emotion;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// How an emotion moves the head, blinks and brows.
#[derive(Debug, Clone, Copy)]
pub struct GestureStyle {
    pub blinks_per_min: f64,
    pub blink_s: f64,
    /// Chance that an accented syllable gets a brow gesture.
    pub accent_p: f64,
    /// Brow raise (AU1+2) and brow lowering (AU4) per accent, activation units.
    pub raise: f64,
    pub lower: f64,
    /// Head rotation amplitude (deg), speed factor and accent nod (deg).
    pub head_deg: f64,
    pub head_speed: f64,
    pub nod_deg: f64,
    /// Posture: head pitch, deg (positive: chin down, as a rotation about +x).
    pub pitch_deg: f64,
}

/// The gestures of an emotion; `None`: of neutral speech.
pub fn style(e: Option<Emotion>) -> GestureStyle {
    let Some(e) = e else {
        return GestureStyle {
            blinks_per_min: 18.0,
            blink_s: 0.2,
            accent_p: 0.25,
            raise: 0.3,
            lower: 0.0,
            head_deg: 2.0,
            head_speed: 0.9,
            nod_deg: 0.8,
            pitch_deg: 0.0,
        };
    };
    match e {
        Emotion::Happy => GestureStyle {
            blinks_per_min: 20.0,
            blink_s: 0.20,
            accent_p: 0.45,
            raise: 0.7,
            lower: 0.0,
            head_deg: 2.5,
            head_speed: 1.0,
            nod_deg: 1.0,
            pitch_deg: -1.0,
        },
        Emotion::Angry => GestureStyle {
            blinks_per_min: 14.0,
            blink_s: 0.15,
            accent_p: 0.5,
            raise: 0.0,
            lower: 0.5,
            head_deg: 3.0,
            head_speed: 1.25,
            nod_deg: 2.0,
            pitch_deg: 2.0,
        },
        Emotion::Sad => GestureStyle {
            blinks_per_min: 24.0,
            blink_s: 0.30,
            accent_p: 0.15,
            raise: 0.3,
            lower: 0.0,
            head_deg: 2.0,
            head_speed: 0.6,
            nod_deg: 0.4,
            pitch_deg: 4.0,
        },
    }
}

/// Per-frame gesture tracks of a take.
pub struct Gestures {
    /// Eyelid closure, 0–1.
    pub blink: Vec<f64>,
    /// Extra AU1+AU2 and AU4 activation from accents.
    pub brow_raise: Vec<f64>,
    pub brow_lower: Vec<f64>,
    /// Head rotation (pitch, yaw, roll), radians, relative to the body.
    pub head: Vec<[f64; 3]>,
    /// Accent strength: the expression swells on accented syllables.
    pub emphasis: Vec<f64>,
}

/// A smooth bump: raised cosine over `[t0, t0 + len]`, peak 1.
fn bump(t: f64, t0: f64, len: f64) -> f64 {
    let u = (t - t0) / len;
    if (0.0..=1.0).contains(&u) {
        0.5 - 0.5 * (std::f64::consts::TAU * u).cos()
    } else {
        0.0
    }
}

/// An asymmetric blink: the lid closes fast (35%) and opens slower.
fn blink_shape(t: f64, t0: f64, len: f64) -> f64 {
    let close = 0.35 * len;
    let u = t - t0;
    if u < 0.0 || u > len {
        0.0
    } else if u < close {
        bump(u, 0.0, 2.0 * close)
    } else {
        bump(u - close + (len - close), 0.0, 2.0 * (len - close))
    }
}

pub fn gestures(
    phones: &[TimedPhone],
    emotion: Option<Emotion>,
    level: f64,
    actor: &Actor,
    n: usize,
    fps: f64,
    rng: &mut ChaCha8Rng,
) -> Gestures {
    let st = style(emotion);
    let duration = n as f64 / fps;
    let mut blinks = Vec::new();
    let rate = st.blinks_per_min / 60.0 * actor.blink_rate_scale;
    // Speakers blink at pauses: half the pauses of a quarter second or more get
    // one; the rest of the rate comes as a Poisson process (a 0.15 s refractory gap).
    let pauses: Vec<f64> = phones
        .iter()
        .filter(|p| p.phoneme.is_silence() && p.end - p.start >= 0.25 && p.start > 0.0)
        .map(|p| p.start + 0.05)
        .collect();
    let mut blink_at: Vec<f64> = pauses
        .iter()
        .copied()
        .filter(|_| rng.random::<f64>() < 0.5)
        .collect();
    let background = (rate - blink_at.len() as f64 / duration).max(0.3 * rate);
    let mut t = -(1.0 - rng.random::<f64>()).ln() / background;
    while t < duration {
        if blink_at.iter().all(|b| (b - t).abs() > 0.4) {
            blink_at.push(t);
        }
        t += -(1.0 - rng.random::<f64>()).ln() / background + 0.15;
    }
    blink_at.sort_by(f64::total_cmp);
    for t in blink_at {
        blinks.push((
            t,
            st.blink_s * rng.random_range(0.8..1.25),
            rng.random_range(0.85..1.0),
        ));
    }
    // The emotion's strength scales its gestures.
    let mut accents: Vec<(f64, f64)> = Vec::new();
    for p in phones.iter().filter(|p| p.accent) {
        if rng.random::<f64>() < st.accent_p {
            accents.push((p.start - 0.08, level * rng.random_range(0.6..1.2)));
        }
    }
    let freqs: Vec<(f64, f64)> = (0..9)
        .map(|_| {
            (
                rng.random_range(0.15..0.7) * st.head_speed,
                rng.random_range(0.0..std::f64::consts::TAU),
            )
        })
        .collect();
    let amp = st.head_deg.to_radians() * actor.head_motion_scale * (0.6 + 0.4 * level);
    let frames = (0..n).map(|f| f as f64 / fps);
    let mut g = Gestures {
        blink: vec![],
        brow_raise: vec![],
        brow_lower: vec![],
        emphasis: vec![],
        head: vec![],
    };
    for t in frames {
        g.blink.push(
            blinks
                .iter()
                .map(|&(t0, len, a)| a * blink_shape(t, t0, len))
                .fold(0.0, f64::max),
        );
        let accent = |len: f64| {
            accents
                .iter()
                .map(|&(t0, a)| a * bump(t, t0, len))
                .sum::<f64>()
        };
        g.brow_raise.push(st.raise * accent(0.4));
        g.brow_lower.push(st.lower * accent(0.35));
        g.emphasis.push(accent(0.35));
        let wave = |axis: usize| {
            (0..3)
                .map(|k| {
                    (std::f64::consts::TAU * freqs[3 * axis + k].0 * t + freqs[3 * axis + k].1)
                        .sin()
                })
                .sum::<f64>()
                / 1.7
        };
        let nod = st.nod_deg.to_radians() * accent(0.3);
        let posture = st.pitch_deg.to_radians() * level;
        g.head.push([
            amp * wave(0) + posture + nod,
            1.3 * amp * wave(1),
            0.5 * amp * wave(2),
        ]);
    }
    g
}
