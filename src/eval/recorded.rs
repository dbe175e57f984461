//! `facepem eval` on a recorded corpus (a real speaker, such as GRID): a
//! fixed share of its clips is held out, the motion database is built from
//! the rest, and each held-out sentence is synthesised from its own timing
//! and compared with its recording.
//!
//! * **Split.** Clips in manifest order (sorted ids for an import); clip `i`
//!   is held out when `i % every == every − 1` — 100 of GRID's 600 at the
//!   default `every = 6`. The motion basis and the database see only the
//!   others.
//! * **Common face.** One speaker: every clip — recording, synthesis,
//!   baselines — is in the model's normalised frame (Horn's similarity on
//!   the stable markers onto the reference face), so apertures and marker
//!   positions are in the same millimetres.
//! * **Aperture.** The layout's first (central) inner-lip pair — MP013–MP014
//!   on `mediapipe-169` — its 3-D distance, per frame.
//! * **Lip-vertex error.** Per frame the largest distance over the mouth
//!   region's markers, mean over frames.
//! * **Bilabial condition.** At each /p b m/ of the recording's alignment,
//!   the clip's aperture comes within 3× the speaker's resting aperture on
//!   some frame of the segment or the 3 frames either side. The resting
//!   aperture is the median aperture over the training clips' tracked
//!   frames of silence before and after the words (lips at rest). The recording's own rate is reported beside it: real lips do
//!   not reach it on every /p b m/, and they reach it elsewhere too.
//! * Frames the tracker lost (bridged long gaps) are left out of every figure.
//!
//! Baselines: **viseme keyframes** (one pose per viseme class, the mean over
//! the training nodes, [`super::baseline::VisemeKeys`]) and **the nearest
//! real clip** (the training clip sharing most words, in order, warped word
//! by word onto the target's timing).

use super::baseline::VisemeKeys;
use super::{ApertureSeries, measure, on_rest};
use crate::corpus::{Corpus, Progress};
use crate::error::{Error, Result};
use crate::layout::Region;
use crate::metric::FacePem;
use crate::phoneme::lexicon::Lexicon;
use crate::phoneme::{Alignment, Segment};
use crate::synth::cost::LabelCost;
use crate::synth::db::DbConfig;
use crate::synth::target::{EmotionTrack, Target};
use crate::synth::{CheckedSynthConfig, synthesize};
use crate::take::Emotion;
use rayon::prelude::*;
use serde::Serialize;

/// Options of a held-out evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedConfig {
    pub synth: CheckedSynthConfig,
    /// Every `every`-th clip is held out (2 or more).
    pub every: usize,
    /// How many clips to draw aperture plots for.
    pub plots: usize,
}

impl Default for RecordedConfig {
    fn default() -> Self {
        RecordedConfig {
            synth: CheckedSynthConfig::default(),
            every: 6,
            plots: 4,
        }
    }
}

/// Frames around a /p b m/ segment searched for the lips meeting.
pub const BILABIAL_SLACK_FRAMES: usize = 3;
/// The lips "meet" within this multiple of the speaker's resting aperture.
pub const REST_MULTIPLE: f64 = 3.0;

/// One method's figures over the held-out clips.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedMethod {
    pub name: &'static str,
    pub description: &'static str,
    pub clips: usize,
    /// Mean over clips of the Pearson correlation of the aperture with the
    /// recording's.
    pub aperture_correlation: f64,
    /// Mean over clips of the aperture RMSE, mm.
    pub aperture_rmse_mm: f64,
    /// Mean over clips of the lip-vertex error, mm.
    pub lve_mm: f64,
    /// /p b m/ segments and how many meet the bilabial condition.
    pub bilabials: usize,
    pub bilabials_met: usize,
    pub bilabial_rate: f64,
}

/// One clip of one method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedClip {
    pub clip: String,
    pub method: &'static str,
    /// For `nearest_clip`, the training clip warped onto the target.
    pub source: Option<String>,
    /// Frames measured (tracked in the recording).
    pub frames: usize,
    pub aperture_correlation: f64,
    pub aperture_rmse_mm: f64,
    pub lve_mm: f64,
    pub bilabials: usize,
    pub bilabials_met: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedReport {
    pub corpus: String,
    pub split: String,
    pub train_clips: usize,
    pub test_clips: usize,
    /// The speaker's resting aperture (mm) and the bilabial threshold.
    pub rest_aperture_mm: f64,
    pub bilabial_threshold_mm: f64,
    pub aperture: &'static str,
    pub common_face: &'static str,
    /// The recording itself first (its own bilabial rate), then synthesis
    /// and the baselines.
    pub methods: Vec<RecordedMethod>,
    pub per_clip: Vec<RecordedClip>,
}

const APERTURE: &str =
    "3-D distance of the layout's central inner-lip pair (MP013-MP014 on mediapipe-169), per frame";
const COMMON_FACE: &str = "one speaker: every clip in the model's normalised frame (Horn similarity on the stable markers onto the reference face)";

/// Which clips are held out: `i % every == every - 1`.
pub fn held_out(n: usize, every: usize) -> (Vec<usize>, Vec<usize>) {
    (0..n).partition(|i| i % every != every - 1)
}

/// The corpus with only the takes `keep` (manifest indices).
fn subset(corpus: &Corpus, keep: &[usize]) -> Corpus {
    let mut c = corpus.clone();
    c.manifest.takes = keep
        .iter()
        .map(|&i| corpus.manifest.takes[i].clone())
        .collect();
    c
}

/// A clip in the normalised frame: positions (frames × markers × 3) and
/// which frames hold tracked motion.
struct Recording {
    id: String,
    text: String,
    positions: Vec<f64>,
    tracked: Vec<bool>,
    alignment: Alignment,
}

fn record(corpus: &Corpus, model: &FacePem, i: usize) -> Result<Recording> {
    let e = &corpus.manifest.takes[i];
    let raw = corpus.take(e)?;
    let (t, untracked) = model.normalise_bridged(&raw, &e.id)?;
    let alignment = raw
        .alignment
        .clone()
        .ok_or_else(|| Error::invalid(format!("{}: the take has no alignment", e.id)))?;
    Ok(Recording {
        id: e.id.clone(),
        text: e.text.clone(),
        positions: t.positions().to_vec(),
        tracked: untracked.iter().map(|u| !u).collect(),
        alignment,
    })
}

/// What every clip is measured with.
struct Measure {
    pair: [usize; 2],
    mouth: Vec<usize>,
    width: usize,
    fps: f64,
    threshold: f64,
}

impl Measure {
    fn aperture(&self, positions: &[f64]) -> Vec<f64> {
        let [a, b] = self.pair;
        positions
            .chunks_exact(self.width)
            .map(|f| {
                (0..3)
                    .map(|k| (f[3 * a + k] - f[3 * b + k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect()
    }

    /// Per /p b m/ of `segments`, whether the aperture meets the condition.
    fn bilabials(&self, aperture: &[f64], tracked: &[bool], segments: &[Segment]) -> Vec<bool> {
        let n = aperture.len().min(tracked.len());
        segments
            .iter()
            .filter(|s| s.phoneme.viseme().name() == "bilabial")
            .filter_map(|s| {
                let r = measure::frames_of(s, self.fps, n);
                let lo = r.start.saturating_sub(BILABIAL_SLACK_FRAMES);
                let hi = (r.end + BILABIAL_SLACK_FRAMES).min(n);
                let frames: Vec<usize> = (lo..hi).filter(|&f| tracked[f]).collect();
                (!frames.is_empty()).then(|| frames.iter().any(|&f| aperture[f] <= self.threshold))
            })
            .collect()
    }

    fn figures(
        &self,
        method: &'static str,
        positions: &[f64],
        truth: &Recording,
        truth_aperture: &[f64],
    ) -> RecordedClip {
        let a = self.aperture(positions);
        let n = a.len().min(truth_aperture.len());
        let frames: Vec<usize> = (0..n).filter(|&f| truth.tracked[f]).collect();
        let x: Vec<f64> = frames.iter().map(|&f| a[f]).collect();
        let y: Vec<f64> = frames.iter().map(|&f| truth_aperture[f]).collect();
        let lve = frames
            .iter()
            .map(|&f| {
                let (p, q) = (
                    &positions[f * self.width..(f + 1) * self.width],
                    &truth.positions[f * self.width..(f + 1) * self.width],
                );
                self.mouth
                    .iter()
                    .map(|&j| {
                        (0..3)
                            .map(|k| (p[3 * j + k] - q[3 * j + k]).powi(2))
                            .sum::<f64>()
                            .sqrt()
                    })
                    .fold(0.0, f64::max)
            })
            .sum::<f64>()
            / frames.len().max(1) as f64;
        let met = self.bilabials(&a, &truth.tracked, truth.alignment.segments());
        RecordedClip {
            clip: truth.id.clone(),
            method,
            source: None,
            frames: frames.len(),
            aperture_correlation: measure::pearson(&x, &y),
            aperture_rmse_mm: measure::rmse(&x, &y),
            lve_mm: lve,
            bilabials: met.len(),
            bilabials_met: met.iter().filter(|&&m| m).count(),
        }
    }
}

/// The words of a clip with their spans, found by walking its phone
/// alignment with CMUdict's pronunciations; `None` when they do not match.
fn word_spans(text: &str, a: &Alignment) -> Option<Vec<(String, f64, f64)>> {
    let lex = Lexicon::cmudict();
    let phones: Vec<&Segment> = a
        .segments()
        .iter()
        .filter(|s| !s.phoneme.is_silence())
        .collect();
    let mut k = 0;
    let mut out = Vec::new();
    for w in text.split_whitespace() {
        let n = lex.pronounce(w)?.len();
        let ps = phones.get(k..k + n)?;
        out.push((w.to_lowercase(), ps[0].start, ps[n - 1].end));
        k += n;
    }
    (k == phones.len()).then_some(out)
}

/// Longest common subsequence of two word lists: matched index pairs.
fn lcs(a: &[String], b: &[String]) -> Vec<(usize, usize)> {
    let (n, m) = (a.len(), b.len());
    let mut t = vec![vec![0usize; m + 1]; n + 1];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            t[i][j] = if a[i] == b[j] {
                t[i + 1][j + 1] + 1
            } else {
                t[i + 1][j].max(t[i][j + 1])
            };
        }
    }
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < n && j < m {
        if a[i] == b[j] {
            out.push((i, j));
            i += 1;
            j += 1;
        } else if t[i + 1][j] >= t[i][j + 1] {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

/// `source` warped onto `target`'s timing word by word: shared words (in
/// order) are anchors of a piecewise-linear time map; between them, and
/// without shared words, time is scaled linearly.
fn warp_words(
    source: &Recording,
    target: &Recording,
    n_frames: usize,
    width: usize,
    fps: f64,
) -> Vec<f64> {
    let (src_end, dst_end) = (
        source.positions.len() as f64 / width as f64 / fps,
        n_frames as f64 / fps,
    );
    let mut anchors = vec![(0.0, 0.0)];
    if let (Some(sw), Some(tw)) = (
        word_spans(&source.text, &source.alignment),
        word_spans(&target.text, &target.alignment),
    ) {
        let sa: Vec<String> = sw.iter().map(|w| w.0.clone()).collect();
        let ta: Vec<String> = tw.iter().map(|w| w.0.clone()).collect();
        for (i, j) in lcs(&sa, &ta) {
            anchors.push((tw[j].1, sw[i].1));
            anchors.push((tw[j].2, sw[i].2));
        }
    }
    anchors.push((dst_end, src_end));
    anchors.dedup_by(|b, a| b.0 <= a.0 + 1e-9 || b.1 < a.1);
    let frames = source.positions.len() / width;
    let mut out = vec![0.0; n_frames * width];
    let mut k = 0;
    for f in 0..n_frames {
        let t = f as f64 / fps;
        while k + 2 < anchors.len() && anchors[k + 1].0 <= t {
            k += 1;
        }
        let (a, b) = (anchors[k], anchors[(k + 1).min(anchors.len() - 1)]);
        let u = ((t - a.0) / (b.0 - a.0).max(1e-9)).clamp(0.0, 1.0);
        let s = ((a.1 + u * (b.1 - a.1)) * fps).clamp(0.0, (frames - 1) as f64);
        let (f0, w) = (s.floor() as usize, s - s.floor());
        let f1 = (f0 + 1).min(frames - 1);
        for c in 0..width {
            out[f * width + c] =
                source.positions[f0 * width + c] * (1.0 - w) + source.positions[f1 * width + c] * w;
        }
    }
    out
}

fn shared_words(a: &str, b: &str) -> usize {
    let w = |s: &str| {
        s.split_whitespace()
            .map(str::to_lowercase)
            .collect::<Vec<_>>()
    };
    lcs(&w(a), &w(b)).len()
}

fn summarise(
    name: &'static str,
    description: &'static str,
    clips: &[RecordedClip],
) -> RecordedMethod {
    let n = clips.len().max(1) as f64;
    let finite: Vec<f64> = clips
        .iter()
        .map(|c| c.aperture_correlation)
        .filter(|c| c.is_finite())
        .collect();
    let (b, met) = clips
        .iter()
        .fold((0, 0), |(b, m), c| (b + c.bilabials, m + c.bilabials_met));
    RecordedMethod {
        name,
        description,
        clips: clips.len(),
        aperture_correlation: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
        aperture_rmse_mm: clips.iter().map(|c| c.aperture_rmse_mm).sum::<f64>() / n,
        lve_mm: clips.iter().map(|c| c.lve_mm).sum::<f64>() / n,
        bilabials: b,
        bilabials_met: met,
        bilabial_rate: met as f64 / b.max(1) as f64,
    }
}

const METHODS: [(&str, &str); 4] = [
    (
        "recording",
        "the real recording itself (its own bilabial rate)",
    ),
    (
        "synthesis",
        "Eq. 6 over the training clips' motion, from the clip's own timing (one emotion: no emotion cost)",
    ),
    (
        "viseme_keyframes",
        "one pose per viseme class (mean of the training nodes), Catmull-Rom between segment centres",
    ),
    (
        "nearest_clip",
        "the training clip sharing most words, warped word by word onto the timing",
    ),
];

/// Evaluates synthesis from the training share of `corpus` against its
/// held-out recordings. `model` reads the corpus; `None` fits the motion
/// basis on the training share (an unrated corpus).
pub fn evaluate_recorded(
    corpus: &Corpus,
    model: Option<&FacePem>,
    config: &RecordedConfig,
    progress: Progress,
) -> Result<(RecordedReport, Vec<ApertureSeries>)> {
    if config.every < 2 {
        return Err(Error::setting(
            "every",
            format!("must be 2 or more, got {}", config.every),
        ));
    }
    let n = corpus.manifest.takes.len();
    let (train, test) = held_out(n, config.every);
    if test.is_empty() || train.is_empty() {
        return Err(Error::invalid(format!(
            "{}: {n} takes are too few to hold every {}th out",
            corpus.dir.display(),
            config.every
        )));
    }
    let train_corpus = subset(corpus, &train);
    let fitted;
    let model = match model {
        Some(m) => m,
        None => {
            fitted = crate::metric::train::fit_basis(
                &train_corpus,
                &crate::metric::train::TrainConfig::default(),
            )?;
            &fitted
        }
    };
    let layout = model.layout()?;
    let lips = layout.lips.as_ref().ok_or_else(|| {
        Error::invalid(format!(
            "layout '{}' names no lip markers, so lip sync cannot be measured",
            layout.name
        ))
    })?;
    let identity = crate::synth::cache::identity(&train_corpus, model, DbConfig::default())?;
    let db = crate::synth::db::build(&train_corpus, model, identity, progress)?;
    let mut m = Measure {
        pair: lips.pairs[0],
        mouth: layout.region_markers(&Region::mouth()),
        width: 3 * layout.len(),
        fps: db.header.fps,
        threshold: 0.0,
    };
    // The resting aperture: the lips in the silence before and after the
    // words, median over the training clips' tracked silent frames.
    let silent: Vec<Vec<f64>> = train
        .par_iter()
        .map(|&i| {
            let r = record(corpus, model, i)?;
            let a = m.aperture(&r.positions);
            let segs = r.alignment.segments();
            let edges = [segs.first(), segs.last()];
            Ok(edges
                .iter()
                .flatten()
                .filter(|s| s.phoneme.is_silence())
                .flat_map(|s| measure::frames_of(s, m.fps, a.len()))
                .filter(|&f| r.tracked[f])
                .map(|f| a[f])
                .collect())
        })
        .collect::<Result<_>>()?;
    let silent: Vec<f64> = silent.into_iter().flatten().collect();
    if silent.is_empty() {
        return Err(Error::invalid(
            "no training clip has tracked silence before or after its words to measure the resting aperture on",
        ));
    }
    let rest = measure::quantile(silent, 0.5);
    m.threshold = REST_MULTIPLE * rest;
    let keys = VisemeKeys::from_db(&db);
    let rest_face: Vec<f64> = db.header.actors[0].rest.iter().flatten().copied().collect();
    let face = db.header.face.clone();
    let texts: Vec<(usize, &str)> = train
        .iter()
        .map(|&i| (i, corpus.manifest.takes[i].text.as_str()))
        .collect();
    let results: Vec<(Vec<RecordedClip>, ApertureSeries)> = test
        .par_iter()
        .map(|&i| {
            let truth = record(corpus, model, i)?;
            let ta = m.aperture(&truth.positions);
            let emotion = corpus.manifest.takes[i].emotion;
            // One emotion (or neutral speech): no emotion cost.
            let ec = LabelCost {
                c: if emotion.is_some() {
                    config.synth.weights.emotion
                } else {
                    0.0
                },
            };
            let target = Target::from_alignment(
                &truth.alignment,
                EmotionTrack::constant(emotion.unwrap_or(Emotion::Happy)),
            )?;
            let s = synthesize(&db, model, &target, &ec, &config.synth)?;
            let frames = truth.positions.len() / m.width;
            let mut synth = s.take.positions().to_vec();
            synth.resize(frames * m.width, 0.0);
            let viseme = on_rest(
                &rest_face,
                &face,
                &keys.render(&target.segments, frames, m.fps),
            );
            let nearest = texts
                .iter()
                .max_by_key(|(j, t)| (shared_words(t, &truth.text), std::cmp::Reverse(*j)))
                .map(|(j, _)| *j)
                .expect("a training clip");
            let source = record(corpus, model, nearest)?;
            let warped = warp_words(&source, &truth, frames, m.width, m.fps);
            let mut clips = vec![
                m.figures("recording", &truth.positions, &truth, &ta),
                m.figures("synthesis", &synth, &truth, &ta),
                m.figures("viseme_keyframes", &viseme, &truth, &ta),
                m.figures("nearest_clip", &warped, &truth, &ta),
            ];
            clips[3].source = Some(source.id.clone());
            let series = ApertureSeries {
                clip: truth.id.clone(),
                fps: m.fps,
                lines: vec![
                    ("recording", ta.clone()),
                    ("synthesis", m.aperture(&synth)),
                    ("viseme keyframes", m.aperture(&viseme)),
                    ("nearest clip", m.aperture(&warped)),
                ],
                bilabials: truth
                    .alignment
                    .segments()
                    .iter()
                    .filter(|s| s.phoneme.viseme().name() == "bilabial")
                    .map(|s| (s.start, s.end))
                    .collect(),
            };
            Ok((clips, series))
        })
        .collect::<Result<_>>()?;
    let per_clip: Vec<RecordedClip> = results.iter().flat_map(|r| r.0.clone()).collect();
    let methods = METHODS
        .iter()
        .map(|&(name, description)| {
            let of: Vec<RecordedClip> = per_clip
                .iter()
                .filter(|c| c.method == name)
                .cloned()
                .collect();
            summarise(name, description, &of)
        })
        .collect();
    let series = results
        .into_iter()
        .take(config.plots)
        .map(|r| r.1)
        .collect();
    Ok((
        RecordedReport {
            corpus: corpus.dir.display().to_string(),
            split: format!(
                "clip i of {n} (manifest order) held out when i % {} == {}",
                config.every,
                config.every - 1
            ),
            train_clips: train.len(),
            test_clips: test.len(),
            rest_aperture_mm: rest,
            bilabial_threshold_mm: m.threshold,
            aperture: APERTURE,
            common_face: COMMON_FACE,
            methods,
            per_clip,
        },
        series,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_clip_in_every_six_is_held_out() {
        let (train, test) = held_out(600, 6);
        assert_eq!((train.len(), test.len()), (500, 100));
        assert_eq!(&test[..2], &[5, 11]);
    }

    #[test]
    fn shared_words_follow_order() {
        assert_eq!(
            shared_words("bin blue at f two now", "bin red at f two soon"),
            4
        );
        assert_eq!(shared_words("a b c", "c b a"), 1);
    }
}
