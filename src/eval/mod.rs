//! `facepem eval`: the synthesis measured against ground truth (Section
//! 5.1's output, judged the way a viewer of lip sync judges it).
//!
//! For every held-out take of the [`truth`] — a sentence the motion
//! database never recorded, said by one of its actors in one emotion — the
//! synthesis is run from the take's own alignment and emotion with each
//! emotion cost (Eq. 7 and Eq. 8), beside two things a user could pick
//! instead ([`baseline`]): viseme keyframes, and the same sentence by another
//! speaker time-warped onto the alignment. Each is compared with the truth
//! ([`measure`]): lip-vertex error, inner-lip aperture (RMSE, correlation,
//! open vowels), bilabial closure, the latent intended intensity of the
//! chosen nodes and FacePEM's reading. Unseen text synthesised from `--text`
//! is checked for closure too, and the joins for roughness against the
//! corpus's own phoneme boundaries.
//!
//! **Common face.** Each clip is measured as displacement from the rest
//! face of the actor it is shown on (the database's [`DbActor`]: the mean of
//! the actor's faces with the lips together), because actors' faces differ
//! in shape by more than a lip-sync error and the truth and the synthesis
//! are, in general, different actors' faces; apertures are measured on the
//! faces themselves, every rest face having its lips together.
//!
//! [`DbActor`]: crate::synth::db::DbActor

pub mod baseline;
pub mod measure;
pub mod plot;
pub mod recorded;
pub mod truth;

use crate::corpus::{Corpus, Latent};
use crate::error::{Error, Result};
use crate::layout::{Lips, Region};
use crate::metric::FacePem;
use crate::phoneme::Segment;
use crate::phoneme::lexicon::{Lexicon, harvard_sentences};
use crate::synth::cost::{EmotionCost, FacePemCost, LabelCost};
use crate::synth::db::{MotionDb, NodeId};
use crate::synth::target::{EmotionTrack, Target};
use crate::synth::{CheckedSynthConfig, Synthesis, synthesize};
use crate::take::Emotion;
use baseline::{VisemeKeys, warp_onto};
use measure::Clip;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use truth::{Truth, TruthTake};

/// Options of an evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalConfig {
    pub synth: CheckedSynthConfig,
    /// How many clips to draw aperture plots for.
    pub plots: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            synth: CheckedSynthConfig::default(),
            plots: 4,
        }
    }
}

/// Bilabial segments and how many of them close.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Closure {
    pub segments: usize,
    /// Segments whose smallest aperture is at most [`measure::CLOSED_MM`].
    pub closed: usize,
    pub rate: f64,
    pub median_gap_mm: f64,
}

impl Closure {
    fn of(gaps: Vec<f64>) -> Closure {
        let closed = gaps.iter().filter(|&&g| g <= measure::CLOSED_MM).count();
        Closure {
            segments: gaps.len(),
            closed,
            rate: closed as f64 / gaps.len().max(1) as f64,
            median_gap_mm: measure::quantile(gaps, 0.5),
        }
    }
}

/// The figures of one method over every clip.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodFigures {
    pub name: &'static str,
    pub description: &'static str,
    pub clips: usize,
    /// Lip-vertex error against the truth, mm (mean over clips).
    pub lve_mm: f64,
    /// Inner-lip aperture against the truth: RMSE (mm) and Pearson
    /// correlation, each the mean over clips.
    pub aperture_rmse_mm: f64,
    pub aperture_correlation: f64,
    pub bilabial: Closure,
    /// Closure by the clip's emotion (happy, angry, sad).
    pub bilabial_by_emotion: [Closure; 3],
    /// Mean aperture over the frames of open vowels (AA AO AW AY), mm.
    pub open_vowel_aperture_mm: f64,
    /// Share of frames where the lips have passed through each other
    /// (aperture below [`measure::CROSSED_MM`]).
    pub crossed_frames: f64,
    /// FacePEM's score of the target emotion, mean over clips (0–10).
    pub target_score: f64,
    /// Mean latent intended intensity of the target emotion over the chosen
    /// nodes (0–1), for the synthesis of a corpus with latent truth.
    pub latent_intensity: Option<f64>,
}

/// Eq. 8 against Eq. 7, clip by clip.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub clips: usize,
    /// Clips where Eq. 8's chosen nodes have the higher latent intensity.
    pub latent_higher: Option<usize>,
    /// Clips where FacePEM scores Eq. 8's clip higher on the target emotion.
    pub score_higher: usize,
}

/// Roughness at the joins of the synthesis against the corpus's own phoneme
/// boundaries: RMS over face markers (mm per marker) of the frame-to-frame
/// step and of the second difference, at lags of 1 and 6 frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Joins {
    pub joins: usize,
    pub lags: [usize; 2],
    /// 99th percentile and worst over every join of the synthesis, per lag.
    pub p99_step_mm: [f64; 2],
    pub p99_bend_mm: [f64; 2],
    pub worst_step_mm: [f64; 2],
    pub worst_bend_mm: [f64; 2],
    /// 99th percentile at the corpus's phoneme boundaries, per lag.
    pub corpus_p99_step_mm: [f64; 2],
    pub corpus_p99_bend_mm: [f64; 2],
}

/// Synthesis of unseen text (`--text`, durations from the model): the truth
/// passages and the sentences of the embedded Harvard script (lists 4–6 for
/// the virtual-actor corpus) that the corpus never said.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextFigures {
    pub clips: usize,
    pub bilabial: Closure,
    pub bilabial_by_emotion: [Closure; 3],
}

/// Where a synthesis's lip-vertex error comes from: frames at joins
/// (within [`JOIN_FRAMES`] of a boundary between nodes that do not follow
/// each other in their take) against frames inside a node, by viseme class
/// of the truth's segment, and how far the chosen nodes are time-warped.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorBreakdown {
    pub method: &'static str,
    /// Mean per-frame lip-vertex error at joins and inside nodes, mm.
    pub lve_join_mm: f64,
    pub lve_within_mm: f64,
    /// Share of frames at joins.
    pub join_frames: f64,
    /// Mean per-frame lip-vertex error by viseme class, mm, with its frames.
    pub by_viseme: std::collections::BTreeMap<&'static str, (f64, usize)>,
    /// Mean |ln(node duration / segment duration)| of the chosen nodes.
    pub time_warp: f64,
    /// Share of segments whose node continues the previous one's take.
    pub continued: f64,
    /// Mean lip-vertex error with each clip's mean mouth pose taken out of
    /// both (articulation about the clip's own pose, not the pose), mm.
    pub lve_centred_mm: f64,
}

/// Frames either side of a join counted as "at the join".
pub const JOIN_FRAMES: usize = 2;

/// Per-frame sums of one clip, merged over clips into an [`ErrorBreakdown`].
#[derive(Debug, Clone, Default)]
struct BreakdownSums {
    join: (f64, usize),
    within: (f64, usize),
    viseme: std::collections::BTreeMap<&'static str, (f64, usize)>,
    warp: (f64, usize),
    continued: usize,
    centred: (f64, usize),
}

impl BreakdownSums {
    fn merge(&mut self, o: &BreakdownSums) {
        self.join = (self.join.0 + o.join.0, self.join.1 + o.join.1);
        self.within = (self.within.0 + o.within.0, self.within.1 + o.within.1);
        for (k, v) in &o.viseme {
            let e = self.viseme.entry(k).or_default();
            *e = (e.0 + v.0, e.1 + v.1);
        }
        self.warp = (self.warp.0 + o.warp.0, self.warp.1 + o.warp.1);
        self.continued += o.continued;
        self.centred = (self.centred.0 + o.centred.0, self.centred.1 + o.centred.1);
    }

    fn finish(&self, method: &'static str) -> ErrorBreakdown {
        let mean = |(s, n): (f64, usize)| s / n.max(1) as f64;
        ErrorBreakdown {
            method,
            lve_join_mm: mean(self.join),
            lve_within_mm: mean(self.within),
            join_frames: self.join.1 as f64 / (self.join.1 + self.within.1).max(1) as f64,
            by_viseme: self
                .viseme
                .iter()
                .map(|(k, &v)| (*k, (mean(v), v.1)))
                .collect(),
            time_warp: mean(self.warp),
            continued: self.continued as f64 / self.warp.1.max(1) as f64,
            lve_centred_mm: mean(self.centred),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    pub synthetic: bool,
    pub truth: String,
    pub clips: usize,
    pub common_face: &'static str,
    pub methods: Vec<MethodFigures>,
    pub eq8_vs_eq7: Comparison,
    pub text: TextFigures,
    pub joins: Joins,
    /// Where Eq. 7's and Eq. 8's lip-vertex errors come from.
    pub breakdown: Vec<ErrorBreakdown>,
    /// Every clip of every method.
    pub per_clip: Vec<ClipFigures>,
}

/// The aperture of one clip over time, by method, for a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct ApertureSeries {
    pub clip: String,
    pub fps: f64,
    /// `(method, aperture per frame)`, the truth first.
    pub lines: Vec<(&'static str, Vec<f64>)>,
    /// Bilabial segments, seconds.
    pub bilabials: Vec<(f64, f64)>,
}

const COMMON_FACE: &str = "each clip as displacement from the rest face of the actor it is shown on (its mean face with the lips together), so that face shape is not counted; apertures on the faces themselves";

fn is_bilabial(s: &Segment) -> bool {
    s.phoneme.viseme().name() == "bilabial"
}

fn is_open_vowel(s: &Segment) -> bool {
    s.phoneme.viseme().name() == "open"
}

/// What every clip is measured with.
struct Measure<'a> {
    db: &'a MotionDb,
    model: &'a FacePem,
    lips: &'a Lips,
    mouth: Vec<usize>,
    face: Vec<usize>,
    fps: f64,
}

/// The figures of one clip of one method against its truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClipFigures {
    /// The truth take.
    pub clip: String,
    pub method: &'static str,
    /// For `other_speaker`, the take that was warped onto the truth.
    pub source: Option<String>,
    pub emotion: Emotion,
    pub frames: usize,
    pub lve_mm: f64,
    pub aperture_rmse_mm: f64,
    pub aperture_correlation: f64,
    /// Per bilabial segment of the truth's alignment, the aperture (mm) of
    /// its frame closest to closed.
    pub bilabial_gaps_mm: Vec<f64>,
    /// Mean aperture over open-vowel frames (mm), and how many there are.
    pub open_vowel_aperture_mm: f64,
    pub open_vowel_frames: usize,
    pub crossed_frames: usize,
    pub target_score: f64,
    pub latent_intensity: Option<f64>,
}

impl Measure<'_> {
    fn actor(&self, actor: &str) -> Result<&crate::synth::db::DbActor> {
        let i = self.db.actor_index(actor).ok_or_else(|| {
            Error::invalid(format!(
                "truth actor '{actor}' is not in the motion database: the evaluation needs held-out takes of the database's actors"
            ))
        })?;
        Ok(&self.db.header.actors[i])
    }

    /// A clip shown on `actor`'s face.
    fn clip(&self, positions: Vec<f64>, actor: &str) -> Result<Clip> {
        let a = self.actor(actor)?;
        Ok(Clip {
            positions,
            rest: a.rest.iter().flatten().copied().collect(),
            neutral: a.neutral.clone(),
        })
    }

    fn figures(
        &self,
        method: &'static str,
        clip: &Clip,
        truth: &Clip,
        t: &TruthTake,
    ) -> Result<ClipFigures> {
        let (a, g) = (clip.aperture(self.lips), truth.aperture(self.lips));
        let n = a.len().min(g.len());
        let segs = t.alignment.segments();
        let open_frames: usize = segs
            .iter()
            .filter(|s| is_open_vowel(s))
            .map(|s| measure::frames_of(s, self.fps, n).len())
            .sum();
        let score = self
            .model
            .score_frames(&clip.positions, Some(&clip.neutral))?
            .pov[t.emotion];
        Ok(ClipFigures {
            clip: t.id.clone(),
            method,
            source: None,
            emotion: t.emotion,
            frames: a.len(),
            lve_mm: measure::lve(clip, truth, &self.mouth),
            aperture_rmse_mm: measure::rmse(&a[..n], &g[..n]),
            aperture_correlation: measure::pearson(&a[..n], &g[..n]),
            bilabial_gaps_mm: measure::closure_gaps(&a, segs, self.fps, is_bilabial),
            open_vowel_aperture_mm: measure::mean_aperture(&a, segs, self.fps, is_open_vowel),
            open_vowel_frames: open_frames,
            crossed_frames: a.iter().filter(|&&x| x < measure::CROSSED_MM).count(),
            target_score: score,
            latent_intensity: None,
        })
    }
}

fn summarise(name: &'static str, description: &'static str, figs: &[ClipFigures]) -> MethodFigures {
    let n = figs.len().max(1) as f64;
    let mean = |f: &dyn Fn(&ClipFigures) -> f64| figs.iter().map(f).sum::<f64>() / n;
    let finite: Vec<f64> = figs
        .iter()
        .map(|f| f.aperture_correlation)
        .filter(|c| c.is_finite())
        .collect();
    let gaps = |keep: &dyn Fn(&ClipFigures) -> bool| {
        Closure::of(
            figs.iter()
                .filter(|f| keep(f))
                .flat_map(|f| f.bilabial_gaps_mm.iter().copied())
                .collect(),
        )
    };
    let open_frames: usize = figs.iter().map(|f| f.open_vowel_frames).sum();
    let latent: Option<Vec<f64>> = figs.iter().map(|f| f.latent_intensity).collect();
    MethodFigures {
        name,
        description,
        clips: figs.len(),
        lve_mm: mean(&|f| f.lve_mm),
        aperture_rmse_mm: mean(&|f| f.aperture_rmse_mm),
        aperture_correlation: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
        bilabial: gaps(&|_| true),
        bilabial_by_emotion: Emotion::ALL.map(|e| gaps(&|f| f.emotion == e)),
        open_vowel_aperture_mm: figs
            .iter()
            .filter(|f| f.open_vowel_frames > 0)
            .map(|f| f.open_vowel_aperture_mm * f.open_vowel_frames as f64)
            .sum::<f64>()
            / open_frames.max(1) as f64,
        crossed_frames: figs.iter().map(|f| f.crossed_frames).sum::<usize>() as f64
            / figs.iter().map(|f| f.frames).sum::<usize>().max(1) as f64,
        target_score: mean(&|f| f.target_score),
        latent_intensity: latent
            .filter(|l| !l.is_empty())
            .map(|l| l.iter().sum::<f64>() / l.len() as f64),
    }
}

/// Every clip of one truth take, by method.
struct TakeResult {
    breakdown: [BreakdownSums; 2],
    truth: ClipFigures,
    label: ClipFigures,
    facepem: ClipFigures,
    viseme: ClipFigures,
    others: Vec<ClipFigures>,
    joins: Vec<(f64, f64, f64, f64)>,
    series: ApertureSeries,
}

/// Latent truth of the database's corpus, by take id, where it has it.
struct Latents(HashMap<String, Latent>);

impl Latents {
    fn of(corpus: &Corpus) -> Option<Latents> {
        corpus
            .manifest
            .takes
            .iter()
            .map(|e| corpus.latent(e).ok().map(|l| (e.id.clone(), l)))
            .collect::<Option<HashMap<_, _>>>()
            .map(Latents)
    }

    /// Mean over the chosen nodes of their latent intensity of `e`.
    fn of_path(&self, db: &MotionDb, path: &[NodeId], e: Emotion) -> Option<f64> {
        let total = path
            .iter()
            .map(|&n| {
                let node = db.node(n);
                let l = self.0.get(&db.takes()[node.take as usize].id)?;
                let end = (node.end as usize).min(l.track(e).len());
                Some(l.mean(e, (node.start as usize).min(end)..end))
            })
            .sum::<Option<f64>>()?;
        Some(total / path.len().max(1) as f64)
    }
}

/// Evaluates the synthesis from `db` (built from `corpus` under `model`) against `truth`.
pub fn evaluate(
    db: &MotionDb,
    model: &FacePem,
    corpus: &Corpus,
    truth: &Truth,
    config: &EvalConfig,
) -> Result<(EvalReport, Vec<ApertureSeries>)> {
    let layout = model.layout()?;
    let lips = layout.lips.as_ref().ok_or_else(|| {
        Error::invalid(format!(
            "layout '{}' names no lip markers, so lip sync cannot be measured",
            layout.name
        ))
    })?;
    let m = Measure {
        db,
        model,
        lips,
        mouth: layout.region_markers(&Region::mouth()),
        face: db.header.face.clone(),
        fps: db.header.fps,
    };
    let latents = Latents::of(corpus);
    let keys = VisemeKeys::from_db(db);
    // A passage's takes at a time (each take's other speakers are among
    // them), the results in the truth's order.
    let mut results: Vec<(usize, TakeResult)> = Vec::with_capacity(truth.takes);
    for passage in &truth.passages {
        let group = truth.passage(&passage.id, model)?;
        let done: Vec<(usize, TakeResult)> = group
            .par_iter()
            .map(|(k, t)| {
                let r = evaluate_take(&m, &group, t, &keys, latents.as_ref(), &config.synth)?;
                Ok((*k, r))
            })
            .collect::<Result<_>>()?;
        results.extend(done);
    }
    results.sort_by_key(|r| r.0);
    let results: Vec<TakeResult> = results.into_iter().map(|r| r.1).collect();
    let text = text_figures(&m, &unseen_texts(corpus, truth), &config.synth)?;
    let collect = |f: &dyn Fn(&TakeResult) -> &ClipFigures| {
        results.iter().map(f).cloned().collect::<Vec<_>>()
    };
    let (label, facepem) = (collect(&|r| &r.label), collect(&|r| &r.facepem));
    let eq8_vs_eq7 = Comparison {
        clips: results.len(),
        latent_higher: label
            .iter()
            .zip(&facepem)
            .map(|(l, f)| Some(usize::from(f.latent_intensity? > l.latent_intensity?)))
            .sum(),
        score_higher: label
            .iter()
            .zip(&facepem)
            .filter(|(l, f)| f.target_score > l.target_score)
            .count(),
    };
    let others: Vec<ClipFigures> = results.iter().flat_map(|r| r.others.clone()).collect();
    let methods = vec![
        summarise(
            "facepem",
            "the synthesis with Eq. 8's FacePEM emotion cost",
            &facepem,
        ),
        summarise(
            "label",
            "the synthesis with Eq. 7's label emotion cost",
            &label,
        ),
        summarise(
            "viseme_keyframes",
            "baseline: one mean pose per viseme class at each segment's centre, Catmull-Rom between",
            &collect(&|r| &r.viseme),
        ),
        summarise(
            "other_speaker",
            "ceiling: the same sentence and emotion by each other actor, time-warped onto the alignment",
            &others,
        ),
        summarise(
            "ground_truth",
            "the held-out take itself",
            &collect(&|r| &r.truth),
        ),
    ];
    let joins = join_figures(&m, results.iter().flat_map(|r| r.joins.iter().copied()));
    let mut sums = [BreakdownSums::default(), BreakdownSums::default()];
    for r in &results {
        sums[0].merge(&r.breakdown[0]);
        sums[1].merge(&r.breakdown[1]);
    }
    let breakdown = vec![sums[0].finish("label"), sums[1].finish("facepem")];
    let per_clip: Vec<ClipFigures> = results
        .iter()
        .flat_map(|r| {
            [&r.facepem, &r.label, &r.viseme]
                .into_iter()
                .chain(&r.others)
                .chain([&r.truth])
                .cloned()
        })
        .collect();
    let step = (results.len() / config.plots.max(1)).max(1);
    let series = results
        .iter()
        .step_by(step)
        .take(config.plots)
        .map(|r| r.series.clone())
        .collect();
    let report = EvalReport {
        synthetic: truth.synthetic || db.header.synthetic,
        truth: truth.source.clone(),
        clips: results.len(),
        common_face: COMMON_FACE,
        methods,
        eq8_vs_eq7,
        text,
        joins,
        breakdown,
        per_clip,
    };
    Ok((report, series))
}

/// `t` against its synthesis and the baselines; `passage`: the truth's
/// takes of its passage.
fn evaluate_take(
    m: &Measure,
    passage: &[(usize, TruthTake)],
    t: &TruthTake,
    keys: &VisemeKeys,
    latents: Option<&Latents>,
    config: &CheckedSynthConfig,
) -> Result<TakeResult> {
    let gt = m.clip(t.positions.clone(), &t.actor)?;
    let target = Target::from_alignment(&t.alignment, EmotionTrack::constant(t.emotion))?;
    let c = config.weights.emotion;
    let synth = |method: &'static str, ec: &dyn EmotionCost| -> Result<(ClipFigures, Synthesis)> {
        let s = synthesize(m.db, m.model, &target, ec, config)?;
        let clip = m.clip(s.take.positions().to_vec(), &s.report.face)?;
        let mut f = m.figures(method, &clip, &gt, t)?;
        f.latent_intensity = latents.and_then(|l| l.of_path(m.db, &s.path, t.emotion));
        Ok((f, s))
    };
    let (label, ls) = synth("label", &LabelCost { c })?;
    let (facepem, fs) = synth("facepem", &FacePemCost { c })?;
    let breakdown = [
        breakdown(m, &ls, &gt, &target.segments)?,
        breakdown(m, &fs, &gt, &target.segments)?,
    ];
    let n = fs.take.n_frames();
    let width = gt.rest.len();
    let viseme = m.clip(
        on_rest(&gt.rest, &m.face, &keys.render(&target.segments, n, m.fps)),
        &t.actor,
    )?;
    let others = passage
        .iter()
        .map(|(_, o)| o)
        .filter(|o| o.sentence == t.sentence && o.emotion == t.emotion && o.actor != t.actor)
        .map(|o| {
            let warped = warp_onto(
                &o.positions,
                width,
                o.alignment.segments(),
                &target.segments,
                n,
                m.fps,
            );
            let clip = m.clip(warped, &o.actor)?;
            let mut f = m.figures("other_speaker", &clip, &gt, t)?;
            f.source = Some(o.id.clone());
            Ok(f)
        })
        .collect::<Result<Vec<_>>>()?;
    let viseme_figures = m.figures("viseme_keyframes", &viseme, &gt, t)?;
    let series = ApertureSeries {
        clip: t.id.clone(),
        fps: m.fps,
        lines: vec![
            ("ground truth", gt.aperture(m.lips)),
            ("facepem (Eq. 8)", take_aperture(m.lips, &fs.take)),
            ("viseme keyframes", viseme.aperture(m.lips)),
        ],
        bilabials: target
            .segments
            .iter()
            .filter(|s| is_bilabial(s))
            .map(|s| (s.start, s.end))
            .collect(),
    };
    Ok(TakeResult {
        breakdown,
        truth: m.figures("ground_truth", &gt, &gt, t)?,
        label,
        facepem,
        viseme: viseme_figures,
        others,
        joins: join_roughness(m, &fs, &target.segments),
        series,
    })
}

/// The per-frame sums of a synthesis's error against the truth.
fn breakdown(m: &Measure, s: &Synthesis, gt: &Clip, segments: &[Segment]) -> Result<BreakdownSums> {
    let clip = m.clip(s.take.positions().to_vec(), &s.report.face)?;
    let errors = measure::lve_frames(&clip, gt, &m.mouth);
    let n = errors.len();
    let centred = measure::lve_frames(&centre(&clip, n), &centre(gt, n), &m.mouth);
    let mut sums = BreakdownSums {
        centred: (centred.iter().sum(), centred.len()),
        ..BreakdownSums::default()
    };
    let mut at_join = vec![false; n];
    for (i, seg) in segments.iter().enumerate() {
        let node = s.path[i];
        let warp = (m.db.duration(node) / seg.duration().max(1e-3)).ln().abs();
        sums.warp = (sums.warp.0 + warp, sums.warp.1 + 1);
        if i == 0 {
            continue;
        }
        if m.db.successor(s.path[i - 1]) == Some(node) {
            sums.continued += 1;
            continue;
        }
        let f = (seg.start * m.fps).round() as usize;
        let (lo, hi) = (f.saturating_sub(JOIN_FRAMES), (f + JOIN_FRAMES + 1).min(n));
        at_join[lo.min(hi)..hi].iter_mut().for_each(|j| *j = true);
    }
    for (f, &e) in errors.iter().enumerate() {
        let x = if at_join[f] {
            &mut sums.join
        } else {
            &mut sums.within
        };
        *x = (x.0 + e, x.1 + 1);
    }
    for seg in segments {
        let v = sums.viseme.entry(seg.phoneme.viseme().name()).or_default();
        for f in measure::frames_of(seg, m.fps, n) {
            *v = (v.0 + errors[f], v.1 + 1);
        }
    }
    Ok(sums)
}

/// A clip's first `n` frames with its mean displacement from rest taken
/// out: motion about its own mean pose, on the rest face.
fn centre(c: &Clip, n: usize) -> Clip {
    let w = c.rest.len();
    let mut mean = vec![0.0; w];
    for f in 0..n {
        for (m, (x, r)) in mean.iter_mut().zip(c.frame(f).iter().zip(&c.rest)) {
            *m += (x - r) / n as f64;
        }
    }
    let mut positions = c.positions[..n * w].to_vec();
    for row in positions.chunks_exact_mut(w) {
        row.iter_mut().zip(&mean).for_each(|(x, m)| *x -= m);
    }
    Clip {
        positions,
        rest: c.rest.clone(),
        neutral: c.neutral.clone(),
    }
}

/// Displacements of the face markers `face` (`frames × 3F`) on a rest
/// face (every layout marker).
pub(crate) fn on_rest(rest: &[f64], face: &[usize], displacement: &[f64]) -> Vec<f64> {
    let w = 3 * face.len();
    let mut out = Vec::with_capacity(displacement.len() / w.max(1) * rest.len());
    for d in displacement.chunks_exact(w) {
        let o = out.len();
        out.extend_from_slice(rest);
        for (&j, d) in face.iter().zip(d.chunks_exact(3)) {
            (0..3).for_each(|c| out[o + 3 * j + c] += d[c]);
        }
    }
    out
}

/// Step and bend (lags 1 and 6) at every join of a synthesis: the frames
/// just around each boundary between nodes that do not follow each other.
fn join_roughness(m: &Measure, s: &Synthesis, segments: &[Segment]) -> Vec<(f64, f64, f64, f64)> {
    let take = &s.take;
    let n = take.n_frames();
    let mut out = Vec::new();
    for (j, seg) in segments.iter().enumerate().skip(1) {
        if m.db.successor(s.path[j - 1]) == Some(s.path[j]) {
            continue;
        }
        let b = (seg.start * m.fps).round() as usize;
        out.push(roughness_around(&|f| take.frame(f), b, n, &m.face));
    }
    out
}

/// The worst step and bend at lags 1 and 6 over the frames around `b`.
fn roughness_around<'a>(
    frame: &dyn Fn(usize) -> &'a [f64],
    b: usize,
    n: usize,
    markers: &[usize],
) -> (f64, f64, f64, f64) {
    let mut worst = [0.0f64; 4];
    for (k, lag) in [1usize, 6].into_iter().enumerate() {
        for f in b.saturating_sub(lag + 2).max(lag)..(b + 2).min(n.saturating_sub(lag)) {
            let (a, x, c) = (frame(f - lag), frame(f), frame(f + lag));
            worst[2 * k] = worst[2 * k].max(measure::step(x, c, markers));
            worst[2 * k + 1] = worst[2 * k + 1].max(measure::bend(a, x, c, markers));
        }
    }
    (worst[0], worst[1], worst[2], worst[3])
}

fn join_figures(m: &Measure, joins: impl Iterator<Item = (f64, f64, f64, f64)>) -> Joins {
    let joins: Vec<_> = joins.collect();
    let values = |k: usize| {
        joins
            .iter()
            .map(|j| [j.0, j.1, j.2, j.3][k])
            .collect::<Vec<_>>()
    };
    let worst = |k: usize| values(k).into_iter().fold(0.0, f64::max);
    let p99 = |k: usize| measure::quantile(values(k), 0.99);
    // The corpus: the same measures at every phoneme boundary of every take.
    let db = m.db;
    let width = db.header.actors.first().map_or(0, |a| a.rest.len() * 3);
    let mut corpus: [Vec<f64>; 4] = Default::default();
    for t in 0..db.takes().len() as u32 {
        let frames = db.takes()[t as usize].frames;
        let mut all = vec![0.0; frames * width];
        let mut x = vec![0.0; 3 * db.face_len()];
        for f in 0..frames {
            db.face_frame(t, f, &mut x);
            for (&j, p) in db.header.face.iter().zip(x.chunks_exact(3)) {
                all[f * width + 3 * j..f * width + 3 * j + 3].copy_from_slice(p);
            }
        }
        let frame = |f: usize| &all[f * width..(f + 1) * width];
        for node in db.nodes().iter().filter(|n| n.take == t && n.start > 0) {
            let r = roughness_around(&frame, node.start as usize, frames, &m.face);
            for (k, v) in [r.0, r.1, r.2, r.3].into_iter().enumerate() {
                corpus[k].push(v);
            }
        }
    }
    let corpus: Vec<f64> = corpus
        .into_iter()
        .map(|v| measure::quantile(v, 0.99))
        .collect();
    Joins {
        joins: joins.len(),
        lags: [1, 6],
        p99_step_mm: [p99(0), p99(2)],
        p99_bend_mm: [p99(1), p99(3)],
        worst_step_mm: [worst(0), worst(2)],
        worst_bend_mm: [worst(1), worst(3)],
        corpus_p99_step_mm: [corpus[0], corpus[2]],
        corpus_p99_bend_mm: [corpus[1], corpus[3]],
    }
}

/// Text the database never recorded: each truth passage, and each sentence
/// of the embedded Harvard script that no take of the corpus says.
fn unseen_texts(corpus: &Corpus, truth: &Truth) -> Vec<String> {
    let said: Vec<&str> = corpus
        .manifest
        .takes
        .iter()
        .map(|t| t.text.as_str())
        .collect();
    let mut texts = truth.texts();
    texts.extend(
        harvard_sentences()
            .iter()
            .filter(|s| !said.iter().any(|t| t.contains(&s.text)))
            .map(|s| s.text.clone()),
    );
    texts.sort_unstable();
    texts.dedup();
    texts
}

/// Closure in the synthesis (Eq. 8) of each text, timed by the duration
/// model, in every emotion.
fn text_figures(m: &Measure, texts: &[String], config: &CheckedSynthConfig) -> Result<TextFigures> {
    let jobs: Vec<(&str, Emotion)> = texts
        .iter()
        .flat_map(|t| Emotion::ALL.map(|e| (t.as_str(), e)))
        .collect();
    let gaps: Vec<(Emotion, Vec<f64>)> = jobs
        .par_iter()
        .map(|&(text, e)| {
            let target = m.db.header.durations.target_from_text(
                text,
                Lexicon::cmudict(),
                EmotionTrack::constant(e),
            )?;
            let s = synthesize(
                m.db,
                m.model,
                &target,
                &FacePemCost {
                    c: config.weights.emotion,
                },
                config,
            )?;
            let a = take_aperture(m.lips, &s.take);
            Ok((
                e,
                measure::closure_gaps(&a, &target.segments, m.fps, is_bilabial),
            ))
        })
        .collect::<Result<_>>()?;
    let by = |keep: &dyn Fn(Emotion) -> bool| {
        Closure::of(
            gaps.iter()
                .filter(|(e, _)| keep(*e))
                .flat_map(|(_, g)| g.iter().copied())
                .collect(),
        )
    };
    Ok(TextFigures {
        clips: jobs.len(),
        bilabial: by(&|_| true),
        bilabial_by_emotion: Emotion::ALL.map(|e| by(&|x| x == e)),
    })
}

fn take_aperture(lips: &Lips, take: &crate::take::Take) -> Vec<f64> {
    (0..take.n_frames())
        .map(|f| lips.aperture(take.frame(f)))
        .collect()
}
