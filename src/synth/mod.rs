//! Perceptually guided speech animation synthesis (Section 5.1), after the
//! eFASE-style search of \[DN06, DN08\]: new expressive speech motion is
//! assembled from recorded phoneme-level subsequences.
//!
//! 1. [`db`]: the motion-node database — one node per phoneme occurrence of
//!    the corpus, with its LRC trajectory and its cached FacePEM POV — and its
//!    motion graph; [`cache`] keeps it on disk, keyed by model and corpus.
//! 2. [`target`]: the phonemes to say (from a transcript, or from text with
//!    the [`duration`] model fitted on the corpus), the emotion over time, key shapes.
//! 3. [`eq6`]: `Cost = PhoMtchCost + ConstrCost + SmoCost` (Eq. 6), its
//!    emotion cost EC pluggable ([`cost`]: Eq. 7's label rule or Eq. 8's FacePEM rule).
//! 4. [`exact`]: the exact optimum of Eq. 6 over every candidate, by Viterbi
//!    with bounds that cannot lose it ([`search`]: plain Viterbi, for a beam).
//! 5. [`blend`]: the chosen nodes' own face markers, time-warped and joined
//!    with position and velocity continuous, every lip gesture of
//!    [`contact`] kept as recorded, on one actor's face.
//!
//! [`synthesize`] runs 3–5 and scores the result with FacePEM.
//!
//! ```no_run
//! use facepem::metric::FacePem;
//! use facepem::phoneme::lexicon::Lexicon;
//! use facepem::synth::{SynthConfig, cache, cost::FacePemCost, db::DbConfig, synthesize};
//! use facepem::synth::target::EmotionTrack;
//! use facepem::take::Emotion;
//! # fn main() -> facepem::Result<()> {
//! let corpus = facepem::corpus::default_corpus()?;
//! let model = FacePem::shipped()?;
//! let (db, _) = cache::open_or_build(&cache::default_path(), &corpus, &model, DbConfig::default(), false, &|_, _| {})?;
//! let target = db.header.durations.target_from_text(
//!     "We will meet again at noon.",
//!     Lexicon::cmudict(),
//!     EmotionTrack::constant(Emotion::Happy),
//! )?;
//! let config = SynthConfig::default().check()?;
//! let clip = synthesize(&db, &model, &target, &FacePemCost { c: config.weights.emotion }, &config)?;
//! // The shipped model has viewer ratings, so the clip is scored.
//! let happy = clip.report.target_score.expect("a rated model scores its clips");
//! println!("{} frames, FacePEM happy {happy:.1}", clip.take.n_frames());
//! # Ok(()) }
//! ```

pub mod batch;
pub mod blend;
pub mod cache;
pub mod contact;
pub mod cost;
pub mod db;
pub mod duration;
pub mod eq6;
pub mod exact;
pub mod job;
pub mod search;
pub mod slab;
pub mod target;

use crate::emotion::EmotionScores;
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::take::{Take, TakeMeta};
use cost::EmotionCost;
use db::{MotionDb, NodeId};
use eq6::{Eq6, Weights};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;
use target::{KeyShape, Target};

/// Synthesis options; [`SynthConfig::check`] makes the [`CheckedSynthConfig`]
/// that [`synthesize`] takes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthConfig {
    pub weights: Weights,
    /// How far each side of a join its velocity mismatch is absorbed, seconds.
    pub blend_s: f64,
    /// How far each side of a join its position offset is spread, seconds.
    pub spread_s: f64,
    /// How far a join may move off its segment boundary to where the two
    /// nodes match best, seconds.
    pub shift_s: f64,
    /// The actor whose face the clip is shown on; `None`: the actor whose
    /// nodes fill most of it.
    pub face: Option<String>,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            weights: Weights::default(),
            blend_s: 0.05,
            spread_s: 0.25,
            shift_s: 0.03,
            face: None,
        }
    }
}

/// Synthesis options that have been checked: the only way to make one is
/// [`SynthConfig::check`], so what takes one never checks again.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct CheckedSynthConfig(SynthConfig);

impl std::ops::Deref for CheckedSynthConfig {
    type Target = SynthConfig;
    fn deref(&self) -> &SynthConfig {
        &self.0
    }
}

impl Default for CheckedSynthConfig {
    fn default() -> Self {
        SynthConfig::default()
            .check()
            .expect("the default synthesis options are valid")
    }
}

impl SynthConfig {
    pub fn check(self) -> Result<CheckedSynthConfig> {
        self.weights.check()?;
        if !(self.blend_s >= 0.001 && self.blend_s <= 0.5) {
            return Err(Error::setting(
                "blend_s",
                format!("must be 0.001 to 0.5 s, got {}", self.blend_s),
            ));
        }
        if !(self.shift_s >= 0.0 && self.shift_s <= 0.1) {
            return Err(Error::setting(
                "shift_s",
                format!("must be 0 to 0.1 s, got {}", self.shift_s),
            ));
        }
        if !(self.spread_s >= 0.001 && self.spread_s <= 2.0) {
            return Err(Error::setting(
                "spread_s",
                format!("must be 0.001 to 2 s, got {}", self.spread_s),
            ));
        }
        Ok(CheckedSynthConfig(self))
    }
}

/// The node chosen for a segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChosenNode {
    pub index: NodeId,
    pub take: String,
    pub actor: String,
    #[serde(with = "crate::emotion::label_serde")]
    pub label: crate::emotion::Label,
    pub phoneme: crate::phoneme::Phoneme,
    /// Frames `[start, end)` of its take.
    pub frames: [u32; 2],
    pub pov: EmotionScores,
}

/// One target segment of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentReport {
    pub phoneme: crate::phoneme::Phoneme,
    pub start: f64,
    pub end: f64,
    pub emotion: crate::take::Emotion,
    pub node: ChosenNode,
    pub phoneme_match: f64,
    pub constraint: f64,
    /// EC, the emotion part of the constraint cost.
    pub emotion_cost: f64,
    /// SmoCost of the join with the previous segment's node.
    pub smoothness: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SecondPov {
    pub start: f64,
    pub end: f64,
    pub pov: EmotionScores,
}

/// Wall-clock times; the one part of a report that differs between runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    /// From the start of the synthesis to the end of the search (the
    /// target's checks and Eq. 6's set-up included).
    pub search_ms: f64,
    /// The part of `search_ms` spent building the trellis: each segment's
    /// pool and each candidate's own cost (PhoMtchCost + ConstrCost), and
    /// for a beam the choice of its candidates.
    pub pricing_ms: f64,
    pub total_ms: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Always true: the motion is assembled, not recorded.
    pub synthetic: bool,
    /// Whether the corpus it was assembled from is synthetic too.
    pub corpus_synthetic: bool,
    pub emotion_cost: &'static str,
    pub config: SynthConfig,
    /// The actor whose face the clip is shown on.
    pub face: String,
    pub text: Option<String>,
    pub duration_s: f64,
    pub fps: f64,
    pub frames: usize,
    pub total_cost: f64,
    /// FacePEM's POV of the whole result, and its component for the target
    /// emotion (the one holding longest); absent where the model had no
    /// viewer ratings.
    pub pov: Option<EmotionScores>,
    pub target_emotion: crate::take::Emotion,
    pub target_score: Option<f64>,
    pub pov_per_second: Vec<SecondPov>,
    pub segments: Vec<SegmentReport>,
    pub search: SearchReport,
    pub timing: Timing,
}

/// A synthesised clip.
pub struct Synthesis {
    /// Markers in the model's normalised face frame.
    pub take: Take,
    /// The chosen node of each target segment.
    pub path: Vec<NodeId>,
    pub report: Report,
    /// The neutral face of the actor the clip is shown on (every layout
    /// marker, the take's frame), which expressions are read against.
    pub neutral: Vec<[f64; 3]>,
}

/// The beam trellis: each segment's `k` cheapest candidates, plus the take
/// successors of the previous segment's candidates that say the same phoneme
/// (the motion graph's zero-cost continuations, which pruning must not lose).
fn beam(eq6: &Eq6, k: usize) -> Vec<Vec<usize>> {
    let (n, db) = (eq6.target.segments.len(), eq6.db);
    let mut out: Vec<Vec<usize>> = Vec::with_capacity(n);
    for i in 0..n {
        let mut c: Vec<NodeId> = eq6.candidates(i, k);
        if let Some(prev) = out.last() {
            let p = eq6.target.segments[i].phoneme;
            let extra: Vec<NodeId> = prev
                .iter()
                .filter_map(|&a| db.successor(NodeId(a as u32)))
                .filter(|&s| db.node(s).phoneme == p)
                .collect();
            c.extend(extra);
            c.sort_unstable();
            c.dedup();
        }
        out.push(c.into_iter().map(NodeId::index).collect());
    }
    out
}

/// Markers covered by the regions (the RMS of SmoCost and key shapes is over them).
pub fn face_markers(model: &FacePem) -> usize {
    model.regions.iter().map(|r| r.markers.len()).sum()
}

/// How the path was found, and whether it is proved optimal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchReport {
    /// `exact` (every candidate the phoneme rule admits) or `beam` (`--max-candidates`).
    pub method: &'static str,
    /// Whether the path is the optimum of Eq. 6 over every admitted
    /// candidate: always for `exact`; for a beam, when no segment's beam left
    /// a candidate out.
    pub certified: bool,
    /// Candidates over all segments, and (previous, current) pairs of all joins.
    pub candidates: u64,
    pub pairs: u64,
    /// Pairs whose SmoCost was computed in full; the rest were decided by a bound.
    pub pairs_evaluated: u64,
    /// Candidates the upper bound proved off every optimal path, never scanned
    /// as predecessors (zero for a beam).
    pub candidates_discarded: u64,
}

/// The search's path (one node per segment), its total Eq. 6 cost, and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Searched {
    pub path: Vec<NodeId>,
    pub cost: f64,
    pub report: SearchReport,
    /// Milliseconds spent pricing the candidates ([`Timing::pricing_ms`]).
    pub pricing_ms: f64,
}

/// Milliseconds since `t0`, as [`Timing`] counts them.
fn ms_since(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

/// The search alone: by default the exact optimum of Eq. 6 over every
/// candidate ([`exact`]); with `max_candidates` the Viterbi path through the
/// beam trellis ([`search`]).
pub fn search_path(eq6: &Eq6) -> Result<Searched> {
    let none = || Error::invalid("the motion database has no nodes");
    let Some(k) = eq6.weights.max_candidates else {
        let joins = eq6.db.join_space(eq6.weights.velocity_s);
        let t0 = Instant::now();
        let (layers, pools) = eq6.exact_layers(&joins);
        let pricing_ms = ms_since(t0);
        let trellis = exact::Trellis {
            layers,
            space: &joins.space,
            scale: eq6.smooth_scale(),
        };
        let best = exact::optimum(&trellis).ok_or_else(none)?;
        let path: Vec<NodeId> = best
            .path
            .iter()
            .enumerate()
            .map(|(i, &c)| pools[i][c])
            .collect();
        return Ok(Searched {
            cost: path_cost(eq6, &path),
            path,
            pricing_ms,
            report: SearchReport {
                method: "exact",
                certified: true,
                candidates: best.stats.candidates,
                pairs: best.stats.pairs,
                pairs_evaluated: best.stats.evaluated,
                candidates_discarded: best.stats.discarded,
            },
        });
    };
    let t0 = Instant::now();
    let candidates = beam(eq6, k);
    let pricing_ms = ms_since(t0);
    let (path, cost) = search::viterbi(&candidates, eq6).ok_or_else(none)?;
    let sizes: Vec<u64> = candidates.iter().map(|c| c.len() as u64).collect();
    let pairs: u64 = sizes.windows(2).map(|w| w[0] * w[1]).sum();
    Ok(Searched {
        path: path.into_iter().map(|x| NodeId(x as u32)).collect(),
        cost,
        pricing_ms,
        report: SearchReport {
            method: "beam",
            certified: (0..candidates.len()).all(|i| eq6.pool(i).len() <= k),
            candidates: sizes.iter().sum(),
            pairs,
            pairs_evaluated: pairs,
            candidates_discarded: 0,
        },
    })
}

/// Eq. 6 summed along a path.
pub fn path_cost(eq6: &Eq6, path: &[NodeId]) -> f64 {
    use search::Costs;
    (0..path.len())
        .map(|i| {
            let join = if i > 0 {
                eq6.pair(i, path[i - 1].index(), path[i].index())
            } else {
                0.0
            };
            eq6.unary(i, path[i].index()) + join
        })
        .sum()
}

/// Synthesises `target` from `db` with the emotion cost `ec`.
pub fn synthesize(
    db: &MotionDb,
    model: &FacePem,
    target: &Target,
    ec: &dyn EmotionCost,
    config: &CheckedSynthConfig,
) -> Result<Synthesis> {
    let t0 = Instant::now();
    target.check()?;
    if db.header.fps != model.fps
        || db.dims() != model.regions.iter().map(|r| r.dims()).sum::<usize>()
    {
        return Err(Error::invalid(
            "the motion database was built with another model",
        ));
    }
    if ec.needs_pov() && !(db.header.rated && model.is_rated()) {
        return Err(Error::invalid(format!(
            "the {} emotion cost reads FacePEM's POVs, but {}",
            ec.name(),
            crate::metric::regress::UNRATED
        )));
    }
    let eq6 = Eq6::new(db, target, ec, config.weights, face_markers(model));
    let Searched {
        path,
        cost: total_cost,
        report: search,
        pricing_ms,
    } = search_path(&eq6)?;
    let search_ms = ms_since(t0);
    let fps = db.header.fps;
    let keys: Vec<f64> = target.keys.iter().map(|k| k.time).collect();
    let (mut take, face) = assemble(db, model, &target.segments, &path, &keys, config)?;
    take.meta = TakeMeta {
        text: target.text.clone(),
        emotion: target.emotion.single(),
        synthetic: true,
        ..TakeMeta::default()
    };
    take.alignment = Some(target.alignment()?);
    let segments = segment_reports(&eq6, &path);
    let (pov, pov_per_second) = if model.is_rated() {
        let (p, s) = score(model, &take, &db.header.actors[face].neutral)?;
        (Some(p), s)
    } else {
        (None, Vec::new())
    };
    let target_emotion = target.emotion.dominant(target.duration());
    let frames = take.n_frames();
    let report = Report {
        synthetic: true,
        corpus_synthetic: db.header.synthetic,
        emotion_cost: ec.name(),
        config: (**config).clone(),
        face: db.header.actors[face].id.clone(),
        text: target.text.clone(),
        duration_s: target.duration(),
        fps,
        frames,
        total_cost,
        pov,
        target_emotion,
        target_score: pov.map(|p| p[target_emotion]),
        pov_per_second,
        segments,
        search,
        timing: Timing {
            search_ms,
            pricing_ms,
            total_ms: ms_since(t0),
        },
    };
    let neutral = db.header.actors[face].neutral.clone();
    Ok(Synthesis {
        take,
        path,
        report,
        neutral,
    })
}

/// The clip of a path (one node per segment, as [`search_path`] finds it):
/// the nodes' face markers blended ([`blend`]) and shown on one actor's
/// neutral face — `config.face`, else the actor whose nodes cover most of the
/// time — with head and neck markers at rest on it; the frames at `keys`
/// (seconds) are shown as their nodes recorded them. Returns the take (every
/// layout marker, the model's normalised frame) and the face's actor index.
pub fn assemble(
    db: &MotionDb,
    model: &FacePem,
    segments: &[crate::phoneme::Segment],
    path: &[NodeId],
    keys: &[f64],
    config: &SynthConfig,
) -> Result<(Take, usize)> {
    let fps = db.header.fps;
    let frames = ((segments.last().map_or(0.0, |s| s.end) * fps).round() as usize).max(1);
    let widths = blend::BlendWidths {
        velocity: config.blend_s,
        spread: config.spread_s,
        shift: config.shift_s,
    };
    let face = match &config.face {
        Some(id) => db.actor_index(id).ok_or_else(|| {
            Error::invalid(format!(
                "no actor '{id}' in the motion database to show the clip on ({})",
                db.header
                    .actors
                    .iter()
                    .map(|a| a.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?,
        None => main_actor(db, segments, path),
    };
    let displacement = blend::render(db, segments, path, frames, fps, widths, keys);
    let take = Take::new(
        fps,
        model.markers.clone(),
        on_face(db, face, &displacement),
        vec![true; frames * model.markers.len()],
    )
    .map_err(Error::Internal)?;
    Ok((take, face))
}

/// The actor whose nodes cover most of the target's time (the first such in
/// the database's order on a tie).
fn main_actor(db: &MotionDb, segments: &[crate::phoneme::Segment], path: &[NodeId]) -> usize {
    let mut time = vec![0.0; db.header.actors.len()];
    for (s, &n) in segments.iter().zip(path) {
        time[db.actor_of(db.node(n).take)] += s.duration();
    }
    (0..time.len()).fold(0, |b, i| if time[i] > time[b] { i } else { b })
}

/// A clip's positions are kept to 1/this mm (0.001 mm): the database stores
/// face markers to 0.01 mm, so finer digits carry nothing and only lengthen
/// the text formats (a CSV 2.3×). Divided, not multiplied, so that each is
/// the double nearest its decimal and is written with three decimals at most.
pub const CLIP_STEPS_PER_MM: f64 = 1000.0;

/// Every layout marker of every frame: actor `face`'s rest face, with the
/// face markers moved by `displacement` (`frames × 3F`), to [`CLIP_STEPS_PER_MM`].
fn on_face(db: &MotionDb, face: usize, displacement: &[f64]) -> Vec<f64> {
    let mean: Vec<f64> = db.header.actors[face]
        .rest
        .iter()
        .flatten()
        .copied()
        .collect();
    let w = 3 * db.face_len();
    let frames = displacement.len() / w.max(1);
    let mut out = Vec::with_capacity(frames * mean.len());
    for d in displacement.chunks_exact(w) {
        let o = out.len();
        out.extend_from_slice(&mean);
        for (&j, d) in db.header.face.iter().zip(d.chunks_exact(3)) {
            (0..3).for_each(|c| out[o + 3 * j + c] += d[c]);
        }
    }
    for x in &mut out {
        *x = (*x * CLIP_STEPS_PER_MM).round() / CLIP_STEPS_PER_MM;
    }
    out
}

fn segment_reports(eq6: &Eq6, path: &[NodeId]) -> Vec<SegmentReport> {
    let db = eq6.db;
    path.iter()
        .enumerate()
        .map(|(i, &node)| {
            let seg = &eq6.target.segments[i];
            let n = db.node(node);
            let t = &db.takes()[n.take as usize];
            let terms = eq6.terms(i, node);
            SegmentReport {
                phoneme: seg.phoneme,
                start: seg.start,
                end: seg.end,
                emotion: eq6.target.emotion.at(0.5 * (seg.start + seg.end)),
                node: ChosenNode {
                    index: node,
                    take: t.id.clone(),
                    actor: t.actor.clone(),
                    label: t.emotion,
                    phoneme: n.phoneme,
                    frames: [n.start, n.end],
                    pov: n.pov,
                },
                phoneme_match: terms.phoneme_match,
                constraint: terms.constraint,
                emotion_cost: terms.emotion,
                smoothness: if i == 0 {
                    0.0
                } else {
                    eq6.smoothness(path[i - 1], node)
                },
            }
        })
        .collect()
}

/// FacePEM's POV of the whole take and of each second (the last second when
/// at least half a second long), read against the face's `neutral`.
fn score(
    model: &FacePem,
    take: &Take,
    neutral: &[[f64; 3]],
) -> Result<(EmotionScores, Vec<SecondPov>)> {
    let fps = take.fps();
    let n = take.n_frames();
    let sec = fps.round() as usize;
    let mut spans = vec![(0, n)];
    spans.extend(
        (0..n)
            .step_by(sec.max(1))
            .map(|a| (a, (a + sec).min(n)))
            .filter(|&(a, b)| b - a >= sec / 2),
    );
    let omvs: Vec<_> = spans
        .par_iter()
        .map(|&(a, b)| model.features_of(take.frames(a..b), Some(neutral)))
        .collect::<Option<_>>()
        .ok_or_else(|| Error::invalid("the utterance is too short to score"))?;
    let povs = model.predict(&omvs)?;
    let seconds = spans[1..]
        .iter()
        .zip(&povs[1..])
        .map(|(&(a, b), &p)| SecondPov {
            start: a as f64 / fps,
            end: b as f64 / fps,
            pov: p,
        })
        .collect();
    Ok((povs[0], seconds))
}

/// Key shapes and the nodes they are compared with are the mean of the
/// frames this far either side (at 120 Hz, ±17 ms).
pub const KEY_HALF_WIDTH: usize = 2;

impl KeyShape {
    /// The key shape of frame `frame` of a raw take (with its neighbours
    /// [`KEY_HALF_WIDTH`] either side), wanted at `time`: its displacement
    /// from the take's own neutral face (estimated as the
    /// database's are: at its bilabial closures where it has an alignment,
    /// else over all its frames), so that it can be asked of any actor's face.
    pub fn from_take(
        model: &FacePem,
        take: &Take,
        frame: usize,
        time: f64,
        source: &str,
    ) -> Result<KeyShape> {
        if frame >= take.n_frames() {
            return Err(Error::invalid(format!(
                "{source}: frame {frame} is past its last frame ({})",
                take.n_frames() - 1
            )));
        }
        if !(time.is_finite() && time >= 0.0) {
            return Err(Error::invalid(format!(
                "key shape time must be a non-negative number of seconds, got {time}"
            )));
        }
        let t = model.normalise(take, source)?;
        let layout = model.layout().ok();
        let lips = layout.as_ref().and_then(|l| l.lips.as_ref());
        let closures = match (lips, &take.alignment) {
            (Some(lips), Some(a)) => {
                contact::closure_frames(lips, a.segments(), t.fps(), t.n_frames(), |f| t.frame(f))
            }
            _ => Vec::new(),
        };
        let mut neutral = db::NeutralSum::default();
        neutral.add_take(&t, closures.into_iter());
        let rest = db::lrc_of(model, &neutral.face());
        // The frame's neighbourhood: a single frame's marker noise is larger than the face's detail.
        let around =
            frame.saturating_sub(KEY_HALF_WIDTH)..(frame + KEY_HALF_WIDTH + 1).min(t.n_frames());
        let (mut lrc, mut x) = (vec![0.0; rest.len()], vec![0.0; rest.len()]);
        for f in around.clone() {
            crate::regions::project_all(&model.regions, t.frame(f), &mut x);
            lrc.iter_mut().zip(&x).for_each(|(s, x)| *s += x);
        }
        let n = around.len() as f64;
        lrc.iter_mut().zip(&rest).for_each(|(x, r)| *x = *x / n - r);
        Ok(KeyShape { time, lrc })
    }
}
