//! Emotion on the face: FACS action units as displacement fields over the
//! markers, emotion recipes, and time-varying intensity.
//!
//! Each action unit is a sum of Gaussian bumps anchored at markers of the rest
//! face, mirrored left/right, with displacements sized after
//! `shared/notes/face-figures.md` (AU12 moves the lip corner ~10 mm outward and
//! up, AU1+2 raise the brows 5–10 mm, AU4 lowers them 3–6 mm).
//! Recipes (Ekman & Friesen, FACS): happy AU6 + AU12 with the lips parted,
//! angry AU4 + AU5 + AU7 + AU23/24 (with some AU9), sad AU1 + AU4 + AU15 + AU17.

use crate::layout::{MarkerLayout, Role};
use crate::take::Emotion;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A displacement per layout marker, mm, at unit activation.
pub type Field = Vec<[f64; 3]>;

/// The strongest activation an action unit reaches.
pub const AU_MAX: f64 = 1.4;

/// One bump: at marker `at` (the `_L` one for mirrored anchors), moving by `d`
/// (given for the actor's left side), with radius `r` mm.
pub(crate) struct Anchor {
    at: &'static str,
    d: [f64; 3],
    r: f64,
}

pub(crate) const fn a(at: &'static str, d: [f64; 3], r: f64) -> Anchor {
    Anchor { at, d, r }
}

fn anchors(au: u8) -> Vec<Anchor> {
    match au {
        // The frontalis lifts the forehead skin with the brows, less towards the hairline.
        1 => vec![
            a("BROW1_L", [0.0, 5.5, 0.5], 10.0),
            a("GLABELLA", [0.0, 2.0, 0.0], 6.0),
            a("FH_LO2", [0.0, 2.5, 0.0], 10.0),
            a("FH_LO3", [0.0, 2.0, 0.0], 9.0),
            a("FH_LO4", [0.0, 2.5, 0.0], 10.0),
            a("FH_MID3", [0.0, 1.0, 0.0], 14.0),
        ],
        2 => vec![
            a("BROW3_L", [0.5, 5.5, 0.0], 11.0),
            a("BROW4_L", [0.5, 5.0, 0.0], 8.0),
            a("FH_LO1", [0.0, 2.5, 0.0], 10.0),
            a("FH_LO5", [0.0, 2.5, 0.0], 10.0),
            a("FH_MID1", [0.0, 1.2, 0.0], 12.0),
            a("FH_MID5", [0.0, 1.2, 0.0], 12.0),
        ],
        4 => vec![
            a("BROW1_L", [-2.5, -4.0, 1.0], 9.0),
            a("BROW2_L", [-1.5, -3.5, 0.5], 8.0),
            a("GLABELLA", [0.0, -2.5, 1.0], 6.0),
            a("LID_UP_L", [0.0, -1.0, 0.0], 4.0),
            a("FH_LO3", [0.0, -1.5, 0.5], 11.0),
        ],
        5 => vec![a("LID_UP_L", [0.0, 2.5, 0.5], 4.0)],
        6 => vec![
            a("UNDER_EYE_L", [0.5, 3.0, 1.0], 9.0),
            a("CHEEK01_L", [0.5, 2.5, 1.5], 11.0),
            a("CROW_L", [1.0, 1.5, 0.0], 7.0),
            a("LID_LO_L", [0.0, 1.5, 0.0], 3.5),
        ],
        7 => vec![
            a("LID_LO_L", [0.0, 1.8, 0.3], 3.5),
            a("LID_UP_L", [0.0, -1.0, 0.0], 3.0),
        ],
        // Nose wrinkler: the sides of the nose and the alae draw up.
        9 => vec![
            a("NOSE_SIDE_L", [0.3, 2.0, 0.5], 5.0),
            a("ALA_L", [0.5, 1.5, 0.3], 5.0),
            a("NOSE_BRIDGE", [0.0, 0.8, 0.0], 6.0),
        ],
        12 => vec![
            a("ALA_L", [1.0, 0.8, 0.0], 4.0),
            a("MOUTH_CORNER_L", [8.0, 6.0, -2.5], 9.0),
            a("CHEEK10_L", [3.0, 3.0, 1.0], 11.0),
            a("CHEEK07_L", [1.0, 2.0, 1.5], 12.0),
            a("ULIP_SIDE_L", [3.0, 2.0, -1.0], 5.0),
            a("LLIP_SIDE_L", [3.0, 1.5, -1.0], 5.0),
        ],
        15 => vec![
            a("MOUTH_CORNER_L", [-1.0, -4.5, 0.0], 8.0),
            a("LLIP_SIDE_L", [0.0, -2.0, 0.0], 6.0),
            a("CHEEK12_L", [0.0, -1.0, 0.0], 10.0),
        ],
        17 => vec![
            a("CHIN_TOP", [0.0, 3.0, 1.5], 12.0),
            a("LLIP_OUT2", [0.0, 1.5, 2.0], 7.0),
            a("MENTON", [0.0, 1.5, 1.0], 10.0),
        ],
        23 => vec![
            a("MOUTH_CORNER_L", [-2.5, 0.0, 0.5], 6.0),
            a("ULIP_OUT2", [0.0, -0.8, 0.0], 9.0),
            a("LLIP_OUT2", [0.0, 0.8, 0.0], 9.0),
        ],
        24 => vec![
            a("ULIP_OUT2", [0.0, -0.6, -0.8], 9.0),
            a("LLIP_OUT2", [0.0, 0.6, -0.8], 9.0),
        ],
        _ => vec![],
    }
}

/// The displacement field of one action unit over `layout` (face markers only).
pub fn au_field(layout: &MarkerLayout, au: u8) -> Field {
    bumps(layout, &anchors(au))
}

/// The eyelid closing of a blink (AU45): upper lids travel ~8 mm down.
pub fn blink_field(layout: &MarkerLayout) -> Field {
    bumps(
        layout,
        &[
            a("LID_UP_L", [0.0, -8.0, 1.0], 3.0),
            a("LID_LO_L", [0.0, 1.0, 0.0], 3.0),
        ],
    )
}

/// The sum of Gaussian bumps at `anchors` (each `_L` anchor mirrored to its
/// `_R` marker) over the layout's face markers.
pub(crate) fn bumps(layout: &MarkerLayout, anchors: &[Anchor]) -> Field {
    let rest = |i: usize| {
        layout.markers[i]
            .rest
            .expect("facepem-103 has rest positions")
    };
    let mut field = vec![[0.0; 3]; layout.len()];
    for an in anchors {
        let i = layout
            .index_of(an.at)
            .unwrap_or_else(|| panic!("anchor {} not in layout", an.at));
        let mut centres = vec![(rest(i), an.d)];
        if let Some(j) = an
            .at
            .strip_suffix("_L")
            .and_then(|b| layout.index_of(&format!("{b}_R")))
        {
            centres.push((rest(j), [-an.d[0], an.d[1], an.d[2]]));
        }
        for (c, d) in centres {
            for (m, f) in field.iter_mut().enumerate() {
                if layout.markers[m].role != Role::Face {
                    continue;
                }
                let p = rest(m);
                let r2 = (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>();
                let w = (-r2 / (2.0 * an.r * an.r)).exp();
                (0..3).for_each(|k| f[k] += w * d[k]);
            }
        }
    }
    field
}

/// FACS recipe: action-unit weights at full intensity of an emotion.
pub fn recipe(e: Emotion) -> &'static [(u8, f64)] {
    match e {
        Emotion::Happy => &[(6, 0.8), (12, 1.0)],
        Emotion::Angry => &[(4, 1.0), (5, 0.6), (7, 0.8), (9, 0.4), (23, 0.7), (24, 0.5)],
        Emotion::Sad => &[(1, 0.9), (4, 0.5), (15, 0.9), (17, 0.6)],
    }
}

/// Lip aperture offset, mm, at full intensity: happy parts the lips (AU25),
/// anger presses them (AU24).
pub fn aperture_offset(e: Emotion) -> f64 {
    match e {
        Emotion::Happy => 1.8,
        Emotion::Angry => -0.8,
        Emotion::Sad => -0.3,
    }
}

/// Intensity over a take: onset ramp, a sustained level with slow
/// fluctuations (±15%, ~1 s correlation time), and a partial offset.
pub fn intensity_track(
    level: f64,
    onset_s: f64,
    n: usize,
    fps: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let start = rng.random_range(0.1..0.35);
    let noise = Normal::new(0.0, 1.0).expect("finite");
    let tau = 1.0;
    let dt = 1.0 / fps;
    let mut ou = 0.0f64;
    let duration = n as f64 / fps;
    (0..n)
        .map(|f| {
            let t = f as f64 * dt;
            // Ornstein–Uhlenbeck with unit stationary variance.
            ou += -ou * dt / tau + (2.0 * dt / tau).sqrt() * noise.sample(rng);
            let onset = smoothstep((t - start) / onset_s);
            let offset = 1.0 - 0.3 * smoothstep((t - (duration - 0.5)) / 0.5);
            (level * onset * offset * (1.0 + 0.15 * ou)).clamp(0.0, 1.3)
        })
        .collect()
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}
