//! The articulation a join must not undo. Viewers notice lip sync first at
//! the lips: a bilabial (P B M) whose lips never meet, a labiodental (F V)
//! whose lower lip never reaches the teeth, a rounded vowel or glide (W UW OW
//! …) that never protrudes. Each such motion node has a **contact frame** —
//! the frame of its take where that gesture is at its extreme — and the blend
//! keeps the node's face exactly as recorded there ([`super::blend`]).
//!
//! ```
//! use facepem::phoneme::Phoneme;
//! use facepem::synth::contact::{Gesture, gesture};
//! assert_eq!(gesture(Phoneme::parse("M").unwrap()), Some(Gesture::Closure));
//! assert_eq!(gesture(Phoneme::parse("UW").unwrap()), Some(Gesture::Rounding));
//! assert_eq!(gesture(Phoneme::parse("T").unwrap()), None);
//! ```

use crate::layout::Lips;
use crate::phoneme::Phoneme;

/// A lip gesture with an extreme the output must reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gesture {
    /// The lips meet (bilabial): least aperture.
    Closure,
    /// The lower lip rises to the upper teeth (labiodental): least aperture.
    Labiodental,
    /// The lips round and protrude: least mouth width.
    Rounding,
}

/// The gesture of a phoneme's viseme class, if it has one.
pub fn gesture(p: Phoneme) -> Option<Gesture> {
    match p.viseme().name() {
        "bilabial" => Some(Gesture::Closure),
        "labiodental" => Some(Gesture::Labiodental),
        "rounded" => Some(Gesture::Rounding),
        _ => None,
    }
}

/// The frame among `frames` (each all layout markers × 3) where `g` is at its
/// extreme: the first frame of least aperture or of least width.
pub fn extreme<'a>(lips: &Lips, g: Gesture, frames: impl Iterator<Item = &'a [f64]>) -> usize {
    let measure = |f: &[f64]| match g {
        Gesture::Closure | Gesture::Labiodental => lips.aperture(f),
        Gesture::Rounding => lips.width(f),
    };
    frames
        .enumerate()
        .map(|(i, f)| (measure(f), i))
        .fold((f64::INFINITY, 0), |b, x| if x.0 < b.0 { x } else { b })
        .1
}

/// The contact frame of every bilabial closure among `segments` (seconds)
/// of a take at `fps` whose frames are `frame(f)`, `n` of them.
pub fn closure_frames<'a>(
    lips: &Lips,
    segments: &[crate::phoneme::Segment],
    fps: f64,
    n: usize,
    frame: impl Fn(usize) -> &'a [f64],
) -> Vec<usize> {
    segments
        .iter()
        .filter(|s| gesture(s.phoneme) == Some(Gesture::Closure))
        .filter_map(|s| {
            let a = ((s.start * fps).round().max(0.0) as usize).min(n);
            let b = ((s.end * fps).round().max(0.0) as usize).min(n);
            (b > a).then(|| a + extreme(lips, Gesture::Closure, (a..b).map(&frame)))
        })
        .collect()
}
