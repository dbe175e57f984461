//! One virtual take: the actor speaks a passage with an emotion, captured at
//! 120 Hz with head motion, marker noise and dropouts.

use super::actor::{AUS, Actor, N_AUS};
use super::articulation::{
    APERTURE, JAW, N_PARAMS, REST, ROUND, SPREAD, coarticulate, muscle_filter,
};
use super::expression::{aperture_offset, intensity_track, recipe};
use super::face::{Controls, FaceRig};
use super::gesture::gestures;
use super::script::{Passage, TimedPhone, time_passage, to_alignment};
use crate::emotion::{Emotion, EmotionScores};
use crate::error::Result;
use crate::layout::{MarkerLayout, Role};
use crate::preprocess::Similarity;
use crate::take::{Take, TakeMeta};
use nalgebra::{Rotation3, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};
use serde::{Deserialize, Serialize};

/// The motion-capture rate of the paper's VICON system.
pub const FPS: f64 = 120.0;

/// What a take is meant to show.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intent {
    /// `None`: neutral speech, no expression (an actor's neutral take).
    pub emotion: Option<Emotion>,
    /// Intended level of the emotion, 0–1.
    pub level: f64,
    /// A second emotion mixed in, with its level.
    pub secondary: Option<(Emotion, f64)>,
}

/// Which capture artefacts to add.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capture {
    pub noise: bool,
    pub dropouts: bool,
}

/// The per-frame intended intensity of each emotion: the latent truth that
/// only tests and evaluations may read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latent {
    pub format: String,
    pub version: u64,
    pub take: String,
    pub fps: f64,
    pub intent: Intent,
    pub happy: Vec<f64>,
    pub angry: Vec<f64>,
    pub sad: Vec<f64>,
}

impl Latent {
    pub fn track(&self, e: Emotion) -> &[f64] {
        match e {
            Emotion::Happy => &self.happy,
            Emotion::Angry => &self.angry,
            Emotion::Sad => &self.sad,
        }
    }

    /// Mean intensity of `e` over frames `range`.
    pub fn mean(&self, e: Emotion, range: std::ops::Range<usize>) -> f64 {
        let t = &self.track(e)[range];
        t.iter().sum::<f64>() / t.len().max(1) as f64
    }
}

pub const LATENT_FORMAT: &str = "facepem-latent";

/// A generated take, its motion without head motion or artefacts, and its truth.
pub struct GeneratedTake {
    pub take: Take,
    pub head_fixed: Take,
    pub latent: Latent,
    /// How visible each emotion is in the motion: what the simulated
    /// viewers respond to (`Visibility`).
    pub visible: EmotionScores,
}

/// A viewer's resolution of facial displacement at a glance, mm: the floor
/// below which speech and noise hide an expression.
pub(crate) const GLANCE_MM: f64 = 0.6;

/// Each emotion's prototype: its FACS recipe on the layout's rest face, unit
/// length over every marker (zero off the face).
pub(crate) fn prototypes(layout: &MarkerLayout) -> [Vec<[f64; 3]>; 3] {
    Emotion::ALL.map(|e| {
        let mut p = vec![[0.0; 3]; layout.len()];
        for &(au, w) in recipe(e) {
            for (q, d) in p.iter_mut().zip(super::expression::au_field(layout, au)) {
                (0..3).for_each(|k| q[k] += w * d[k]);
            }
        }
        let norm = p.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
        p.iter_mut().flatten().for_each(|x| *x /= norm);
        p
    })
}

/// What the motion shows of each emotion: per frame, the displacement the
/// expression's action units (its recipes and its brow accents) actually
/// produced on this actor's face (the posed face minus the same face posed
/// without them) is projected on each
/// emotion's prototype (its FACS recipe on the layout's rest face, unit
/// length); the evidence is the mean projection against what moves along
/// the same prototype anyway — the speech and gestures of the face without
/// the expression, and marker noise — and a viewer's glance:
/// `mean(expression·p) / √(sd(plain·p)² + noise² + GLANCE²)`.
/// A smile the mouth's speech motion half hides counts for less; a recipe
/// that overlaps another (anger's and sadness's AU4) lends it evidence.
struct Visibility {
    /// Prototype per emotion over every layout marker (zero off the face).
    prototypes: [Vec<[f64; 3]>; 3],
    frames: usize,
    signal: [f64; 3],
    plain: [(f64, f64); 3],
}

impl Visibility {
    fn new(layout: &MarkerLayout) -> Visibility {
        Visibility {
            prototypes: prototypes(layout),
            frames: 0,
            signal: [0.0; 3],
            plain: [(0.0, 0.0); 3],
        }
    }

    fn add(&mut self, posed: &[[f64; 3]], plain: &[[f64; 3]]) {
        for (k, p) in self.prototypes.iter().enumerate() {
            let (mut s, mut a) = (0.0, 0.0);
            for ((x, y), d) in posed.iter().zip(plain).zip(p) {
                for c in 0..3 {
                    s += (x[c] - y[c]) * d[c];
                    a += y[c] * d[c];
                }
            }
            self.signal[k] += s;
            self.plain[k].0 += a;
            self.plain[k].1 += a * a;
        }
        self.frames += 1;
    }

    fn evidence(&self, noise_mm: f64) -> EmotionScores {
        let n = self.frames.max(1) as f64;
        EmotionScores::from_array(std::array::from_fn(|k| {
            let (s1, s2) = self.plain[k];
            let var = (s2 / n - (s1 / n).powi(2)).max(0.0);
            (self.signal[k] / n) / (var + noise_mm * noise_mm + GLANCE_MM * GLANCE_MM).sqrt()
        }))
    }
}

/// How an emotion changes articulation: amplitude gain, lip and jaw natural
/// frequency (Hz); `None`: neutral speech.
fn articulation_style(e: Option<Emotion>) -> (f64, f64, f64) {
    match e {
        None => (1.0, 10.0, 8.0),
        Some(Emotion::Happy) => (1.05, 12.0, 8.0),
        Some(Emotion::Angry) => (1.22, 14.0, 9.5),
        Some(Emotion::Sad) => (0.78, 9.0, 6.0),
    }
}

/// Everything the generator needs for one take.
pub struct TakeRequest<'a> {
    pub id: String,
    pub actor: &'a Actor,
    pub passage: &'a Passage,
    pub intent: Intent,
    pub capture: Capture,
}

pub fn generate_take(req: &TakeRequest, rng: &mut ChaCha8Rng) -> Result<GeneratedTake> {
    let layout = MarkerLayout::default_103();
    let actor = req.actor;
    let phones = time_passage(&req.passage.text, req.intent.emotion, actor, rng)?;
    let n = (phones.last().map_or(1.0, |p| p.end) * FPS).ceil() as usize;
    let intensity = emotion_tracks(&req.intent, actor, n, rng);
    let articulation = articulate(&phones, &req.intent, &intensity, actor, n);
    let level = req.intent.level * actor.expressivity;
    let gest = gestures(&phones, req.intent.emotion, level, actor, n, FPS, rng);
    let rig = FaceRig::new(layout, actor);
    let m = layout.len();
    let (mut local, mut fixed, mut raw) = (
        Vec::with_capacity(m),
        Vec::with_capacity(n * m * 3),
        Vec::with_capacity(n * m * 3),
    );
    let capture_pose = capture_pose(rng);
    let sway: Vec<(f64, f64)> = (0..3)
        .map(|_| {
            (
                rng.random_range(0.05..0.2),
                rng.random_range(0.0..std::f64::consts::TAU),
            )
        })
        .collect();
    let mut plain = Vec::with_capacity(m);
    let mut seen = Visibility::new(layout);
    for (f, &angles) in gest.head.iter().enumerate() {
        let pose = |expression: bool, out: &mut Vec<[f64; 3]>| {
            let au = activations(
                &intensity,
                &gest,
                f,
                actor,
                articulation[ROUND][f],
                expression,
            );
            let controls = Controls {
                articulation: std::array::from_fn(|p| articulation[p][f]),
                au: &au,
                blink: gest.blink[f],
            };
            rig.pose(&controls, out);
            out.iter_mut().for_each(|p| *p = actor.shape(*p));
        };
        pose(true, &mut local);
        pose(false, &mut plain);
        seen.add(&local, &plain);
        let head = head_pose(angles, &sway, f as f64 / FPS);
        let neck = head_pose(angles.map(|a| 0.4 * a), &sway, f as f64 / FPS);
        for (j, &q) in local.iter().enumerate() {
            fixed.extend(q);
            let moved = if rig.role(j) == Role::Neck {
                neck.apply(q)
            } else {
                head.apply(q)
            };
            raw.extend(capture_pose.apply(moved));
        }
    }
    let mut valid = vec![true; n * m];
    if req.capture.noise {
        let noise = Normal::new(0.0, actor.noise_mm).expect("finite");
        raw.iter_mut().for_each(|x| *x += noise.sample(rng));
    }
    if req.capture.dropouts {
        add_dropouts(&mut valid, n, layout, rng);
    }
    let meta = TakeMeta {
        actor: Some(actor.id.clone()),
        sentence: Some(req.passage.id.clone()),
        text: Some(req.passage.text.clone()),
        emotion: req.intent.emotion,
        synthetic: true,
    };
    let alignment = to_alignment(&phones);
    let build = |pos: Vec<f64>, valid: Vec<bool>| {
        let mut t =
            Take::new(FPS, layout.names(), pos, valid).expect("generated take is well-formed");
        t.meta = meta.clone();
        t.alignment = Some(alignment.clone());
        t
    };
    let [happy, angry, sad] = intensity;
    let latent = Latent {
        format: LATENT_FORMAT.into(),
        version: 1,
        take: req.id.clone(),
        fps: FPS,
        intent: req.intent,
        happy,
        angry,
        sad,
    };
    Ok(GeneratedTake {
        take: build(raw, valid),
        head_fixed: build(fixed, vec![true; n * m]),
        latent,
        visible: seen.evidence(actor.noise_mm),
    })
}

/// Intended intensity per frame of happy, angry and sad.
fn emotion_tracks(intent: &Intent, actor: &Actor, n: usize, rng: &mut ChaCha8Rng) -> [Vec<f64>; 3] {
    let mut tracks: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n]);
    let mut parts: Vec<(Emotion, f64)> = intent
        .emotion
        .map(|e| (e, intent.level))
        .into_iter()
        .collect();
    parts.extend(intent.secondary);
    for (e, level) in parts {
        let k = Emotion::ALL.iter().position(|x| *x == e).expect("emotion");
        tracks[k] = intensity_track(level, actor.onset_s, n, FPS, rng);
    }
    tracks
}

/// Coarticulated, emotion-styled and muscle-filtered articulation tracks.
fn articulate(
    phones: &[TimedPhone],
    intent: &Intent,
    intensity: &[Vec<f64>; 3],
    actor: &Actor,
    n: usize,
) -> [Vec<f64>; N_PARAMS] {
    let (gain_e, lip_hz, jaw_hz) = articulation_style(intent.emotion);
    // The emotion's articulation style grows with how strongly it is shown.
    let s = (intent.level / 0.8).clamp(0.2, 1.2);
    let gain = (1.0 + (gain_e - 1.0) * s) * actor.articulation_gain;
    let hz = |base: f64| (10.0 + (base - 10.0) * s) * actor.stiffness;
    let at = |i: usize, k: usize| {
        let f = ((phones[i].centre() * FPS) as usize).min(n.saturating_sub(1));
        intensity[k][f]
    };
    let targets = coarticulate(phones, n, FPS, |i| {
        let t = super::articulation::table()[phones[i].phoneme.index()];
        let mut v: [f64; N_PARAMS] =
            std::array::from_fn(|p| REST[p] + gain * (t.value[p] - REST[p]));
        // Conversational jaw opening stays within ~15 mm (face-figures.md).
        v[JAW] = v[JAW].min(15.0);
        let bilabial = t.value[APERTURE] < 0.0;
        if !bilabial {
            v[APERTURE] += Emotion::ALL
                .iter()
                .enumerate()
                .map(|(k, e)| at(i, k) * aperture_offset(*e))
                .sum::<f64>();
        }
        v[SPREAD] += 0.35 * at(i, 0);
        v[ROUND] *= 1.0 - 0.3 * at(i, 0);
        v
    });
    std::array::from_fn(|p| {
        let f = hz(if p == 0 { jaw_hz } else { lip_hz });
        // A critically damped articulator trails a slow target by 2/ω; speakers plan
        // their movements that much ahead of the sound, so the motion is advanced.
        let lead = (2.0 / (std::f64::consts::TAU * f) * FPS).round() as usize;
        advance(&muscle_filter(&targets[p], FPS, f), lead)
    })
}

/// `track` shifted `frames` earlier, holding its last value at the end.
fn advance(track: &[f64], frames: usize) -> Vec<f64> {
    let last = track.last().copied().unwrap_or(0.0);
    (0..track.len())
        .map(|f| track.get(f + frames).copied().unwrap_or(last))
        .collect()
}

/// Action-unit activations of frame `f`: emotion recipes plus accent
/// gestures (the brows' part of the emotion), or neither when `expression`
/// is false.
fn activations(
    intensity: &[Vec<f64>; 3],
    gest: &super::gesture::Gestures,
    f: usize,
    actor: &Actor,
    rounding: f64,
    expression: bool,
) -> [f64; N_AUS] {
    let mut au = [0.0; N_AUS];
    let idx = |a: u8| AUS.iter().position(|&x| x == a).expect("AU");
    // The expression swells on accented syllables.
    let swell = 1.0 + 0.3 * gest.emphasis[f].min(1.0);
    for (k, e) in Emotion::ALL.iter().enumerate().filter(|_| expression) {
        for &(a, w) in recipe(*e) {
            au[idx(a)] += intensity[k][f] * swell * w * actor.expressivity;
        }
    }
    // Rounded lips cannot smile wide: the lip-corner pull gives way to rounding.
    au[idx(12)] *= 1.0 - 0.5 * rounding.clamp(0.0, 1.0);
    if expression {
        au[idx(1)] += gest.brow_raise[f];
        au[idx(2)] += gest.brow_raise[f];
        au[idx(4)] += gest.brow_lower[f];
    }
    for (i, a) in au.iter_mut().enumerate() {
        *a = (*a * actor.au_gain[i]).clamp(0.0, super::expression::AU_MAX);
    }
    au
}

/// The head's pivot (near the atlanto-occipital joint), face-local mm.
const HEAD_PIVOT: [f64; 3] = [0.0, -60.0, -20.0];

fn head_pose(angles: [f64; 3], sway: &[(f64, f64)], t: f64) -> Similarity {
    let r = *Rotation3::from_euler_angles(angles[0], angles[1], angles[2]).matrix();
    let pivot = Vector3::from(HEAD_PIVOT);
    // Body sway: a few millimetres, slowly.
    let s = |k: usize| 3.0 * (std::f64::consts::TAU * sway[k].0 * t + sway[k].1).sin();
    Similarity {
        scale: 1.0,
        rotation: r,
        translation: pivot - r * pivot + Vector3::new(s(0), 0.4 * s(1), s(2)),
    }
}

/// Where the actor stands in the capture volume (y up, mm).
fn capture_pose(rng: &mut ChaCha8Rng) -> Similarity {
    let yaw = rng.random_range(-20.0f64..20.0).to_radians();
    let pitch = rng.random_range(-4.0f64..4.0).to_radians();
    Similarity {
        scale: 1.0,
        rotation: *Rotation3::from_euler_angles(pitch, yaw, 0.0).matrix(),
        translation: Vector3::new(
            rng.random_range(-150.0..150.0),
            rng.random_range(1450.0..1650.0),
            rng.random_range(-150.0..150.0),
        ),
    }
}

/// Occlusions: about three short dropouts per 10 s on face markers (lips and
/// eyes thrice as often), 2–20 frames each; now and then a head marker.
fn add_dropouts(valid: &mut [bool], n: usize, layout: &MarkerLayout, rng: &mut ChaCha8Rng) {
    let m = layout.len();
    let weights: Vec<(usize, f64)> = layout
        .markers
        .iter()
        .enumerate()
        .filter(|(_, mk)| mk.role == Role::Face)
        .map(|(i, mk)| {
            let busy = mk.name.contains("LIP")
                || mk.name.starts_with("LID")
                || mk.name.starts_with("MOUTH");
            (i, if busy { 3.0 } else { 1.0 })
        })
        .collect();
    let total: f64 = weights.iter().map(|w| w.1).sum();
    let count = Poisson::new(3.0 * n as f64 / FPS / 10.0)
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0);
    let pick = |rng: &mut ChaCha8Rng| {
        let mut x = rng.random_range(0.0..total);
        weights
            .iter()
            .find(|w| {
                x -= w.1;
                x < 0.0
            })
            .map_or(weights[0].0, |w| w.0)
    };
    let mut drop = |j: usize, len: usize, rng: &mut ChaCha8Rng| {
        if n > len + 4 {
            let start = rng.random_range(2..n - len - 2);
            (start..start + len).for_each(|f| valid[f * m + j] = false);
        }
    };
    for _ in 0..count {
        let j = pick(rng);
        let len = rng.random_range(2..=20);
        drop(j, len, rng);
    }
    if rng.random::<f64>() < 0.05 {
        let j = layout.head_reference[rng.random_range(0..layout.head_reference.len())];
        let len = rng.random_range(3..=10);
        drop(j, len, rng);
    }
}
