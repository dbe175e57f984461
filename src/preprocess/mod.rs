//! Preprocessing (Section 3 of the paper): head-motion removal, gap filling
//! and cross-actor alignment to a reference face.
//!
//! 1. Every take is bound to one marker layout (all takes must share it).
//! 2. Head motion: per frame, the rigid fit of the head markers onto the
//!    actor's reference head pose (the first complete frame of the actor's
//!    first take) is applied to all markers, so all takes of an actor share
//!    one head-fixed frame.
//! 3. Gaps up to `max_gap_s` are filled by cubic interpolation in that
//!    head-fixed frame, where the motion is smooth.
//! 4. Cross-actor alignment \[HHN88\]: for each actor, Horn's closed-form
//!    similarity from the actor's mean face (face markers, over all their
//!    takes) to the reference actor's mean face, applied to all their takes.
//!
//! ```
//! use facepem::preprocess::{PreprocessConfig, preprocess};
//! use facepem::sample::{SampleSpec, sample_take};
//! let mut spec = SampleSpec::default();
//! spec.seconds = 0.5;
//! let take = sample_take(&spec).take;
//! let out = preprocess(vec![("demo".into(), take)], &PreprocessConfig::default()).unwrap();
//! assert!(out[0].1.head_motion.rotation_max_deg > 0.1);
//! ```

mod gaps;
mod head;
pub mod rigid;

pub(crate) use gaps::runs_missing;
pub use gaps::{Gap, GapFill, GapPolicy, fill_gaps};
pub use head::{HeadMotionReport, reference_pose, remove_head_motion};
pub use rigid::{Similarity, SimilarityReport, fit_horn, fit_rigid};

use crate::error::{Error, Result};
use crate::layout::{MarkerLayout, abbreviate};
use crate::take::Take;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Options of the preprocessing, validated once by [`PreprocessConfig::check`].
#[derive(Debug, Clone, Default)]
pub struct PreprocessConfig {
    /// Layout to bind takes to; detected from the first take's labels if `None`.
    pub layout: Option<MarkerLayout>,
    pub gaps: GapPolicy,
    /// Actor whose mean face is the reference; the first actor met if `None`.
    pub reference_actor: Option<String>,
    /// Reference face (layout order) from elsewhere, e.g. an already
    /// normalised take; overrides `reference_actor`.
    pub reference_face: Option<Vec<[f64; 3]>>,
    /// Actor name for takes whose metadata has none.
    pub default_actor: Option<String>,
}

impl PreprocessConfig {
    /// Checks option values before any work starts.
    pub fn check(&self) -> Result<()> {
        let g = self.gaps.max_gap_s;
        if !(g.is_finite() && (0.0..=10.0).contains(&g)) {
            return Err(Error::setting(
                "gaps.max_gap_s",
                format!("must be between 0 and 10 seconds, got {g}"),
            ));
        }
        Ok(())
    }
}

/// Horn alignment of one actor onto the reference face.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AlignmentReport {
    pub reference_actor: String,
    pub transform: SimilarityReport,
    /// RMS distance between the aligned mean face and the reference, mm.
    pub rms_residual_mm: f64,
}

/// What preprocessing did to one take.
#[derive(Debug, Clone, Serialize)]
pub struct TakeReport {
    pub take: String,
    pub actor: String,
    pub layout: String,
    pub frames: usize,
    pub fps: f64,
    pub synthetic: bool,
    pub head_motion: HeadMotionReport,
    pub alignment: AlignmentReport,
    pub gaps: Vec<Gap>,
}

/// Preprocesses named takes; returns them normalised, in input order, with reports.
pub fn preprocess(
    takes: Vec<(String, Take)>,
    config: &PreprocessConfig,
) -> Result<Vec<(Take, TakeReport)>> {
    config.check()?;
    let layout = resolve_layout(&takes, config)?;
    let takes = bind_all(takes, &layout)?;
    let actors = takes
        .iter()
        .map(|(name, t)| actor_of(name, t, config))
        .collect::<Result<Vec<_>>>()?;
    let head_refs = head_references(&takes, &actors, &layout)?;
    let stabilised: Vec<Stabilised> = takes
        .into_par_iter()
        .zip(actors.par_iter())
        .map(|((name, mut take), actor)| {
            let head_motion =
                remove_head_motion(&mut take, &layout.head_reference, &head_refs[actor]);
            let gaps = fill_gaps(&mut take, &config.gaps, &name)?;
            Ok(Stabilised {
                name,
                actor: actor.clone(),
                take,
                head_motion,
                gaps,
            })
        })
        .collect::<Result<_>>()?;
    let alignments = align_actors(&stabilised, &layout, config)?;
    Ok(stabilised
        .into_iter()
        .map(|s| {
            let (t, alignment) = &alignments[&s.actor];
            let mut take = s.take;
            take.map_points(|_, p| t.apply(p));
            let report = TakeReport {
                take: s.name,
                actor: s.actor,
                layout: layout.name.clone(),
                frames: take.n_frames(),
                fps: take.fps(),
                synthetic: take.meta.synthetic,
                head_motion: s.head_motion,
                alignment: alignment.clone(),
                gaps: s.gaps,
            };
            (take, report)
        })
        .collect())
}

/// A take after head-motion removal and gap filling, before alignment.
struct Stabilised {
    name: String,
    actor: String,
    take: Take,
    head_motion: HeadMotionReport,
    gaps: Vec<Gap>,
}

fn resolve_layout(takes: &[(String, Take)], config: &PreprocessConfig) -> Result<MarkerLayout> {
    if let Some(l) = &config.layout {
        return Ok(l.clone());
    }
    let (name, first) = takes
        .first()
        .ok_or_else(|| Error::invalid("no takes to preprocess"))?;
    if let Some(l) = MarkerLayout::detect(first.labels()) {
        return Ok(l.clone());
    }
    // Name what is missing from the closest built-in layout (e.g. head markers).
    let closest = MarkerLayout::builtin_names()
        .filter_map(|n| MarkerLayout::builtin(n).ok())
        .max_by_key(|l| {
            first
                .labels()
                .iter()
                .filter(|x| l.index_of(x).is_some())
                .count()
        })
        .filter(|l| {
            first
                .labels()
                .iter()
                .filter(|x| l.index_of(x).is_some())
                .count()
                * 2
                > l.len()
        });
    match closest {
        Some(l) => Ok(l.clone()),
        None => Err(Error::invalid(format!(
            "{name}: its {} markers match no built-in layout ({}); give a `layout`",
            first.n_markers(),
            MarkerLayout::builtin_names().collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// Reorders every take to layout order; marker sets must match the layout exactly.
fn bind_all(takes: Vec<(String, Take)>, layout: &MarkerLayout) -> Result<Vec<(String, Take)>> {
    takes
        .into_iter()
        .map(|(name, take)| {
            let order = layout
                .bind(take.labels())
                .map_err(|e| Error::invalid(format!("{name}: {e}")))?;
            let extra: Vec<&str> = take
                .labels()
                .iter()
                .filter(|l| layout.index_of(l).is_none())
                .map(String::as_str)
                .collect();
            if !extra.is_empty() {
                return Err(Error::invalid(format!(
                    "{name}: marker set differs from layout '{}': {} extra marker(s): {}",
                    layout.name,
                    extra.len(),
                    abbreviate(&extra, 8)
                )));
            }
            Ok((name, take.select_markers(&order)))
        })
        .collect()
}

fn actor_of(name: &str, take: &Take, config: &PreprocessConfig) -> Result<String> {
    take.meta
        .actor
        .clone()
        .or_else(|| config.default_actor.clone())
        .ok_or_else(|| {
            Error::invalid(format!(
                "{name}: the take names no actor (give `default_actor` for takes without one)"
            ))
        })
}

/// Each actor's reference head pose: the first complete frame of their first take.
fn head_references(
    takes: &[(String, Take)],
    actors: &[String],
    layout: &MarkerLayout,
) -> Result<BTreeMap<String, Vec<[f64; 3]>>> {
    let mut refs = BTreeMap::new();
    for ((name, take), actor) in takes.iter().zip(actors) {
        if refs.contains_key(actor) {
            continue;
        }
        let pose = reference_pose(take, &layout.head_reference).ok_or_else(|| {
            let names: Vec<&str> = layout
                .head_reference
                .iter()
                .map(|&h| layout.markers[h].name.as_str())
                .collect();
            Error::invalid(format!(
                "{name}: no frame has all head markers ({}) present",
                names.join(", ")
            ))
        })?;
        refs.insert(actor.clone(), pose);
    }
    Ok(refs)
}

/// Per-marker mean of `markers` over all valid samples of `takes`;
/// `None` if one of them is never present.
pub fn mean_positions(takes: &[&Take], markers: &[usize]) -> Option<Vec<[f64; 3]>> {
    let mut mean = PositionMean::new(markers);
    takes.iter().for_each(|t| mean.add(t));
    mean.finish()
}

/// [`mean_positions`] gathered take by take, so that the takes need not be
/// in memory together; the same sums in the same order, the same mean.
#[derive(Debug, Clone)]
pub struct PositionMean {
    markers: Vec<usize>,
    sum: Vec<[f64; 3]>,
    count: Vec<usize>,
}

impl PositionMean {
    pub fn new(markers: &[usize]) -> PositionMean {
        PositionMean {
            markers: markers.to_vec(),
            sum: vec![[0.0; 3]; markers.len()],
            count: vec![0; markers.len()],
        }
    }

    /// Adds the valid samples of `take`.
    pub fn add(&mut self, take: &Take) {
        for f in 0..take.n_frames() {
            for (k, &j) in self.markers.iter().enumerate() {
                if take.is_valid(f, j) {
                    let p = take.point(f, j);
                    (0..3).for_each(|c| self.sum[k][c] += p[c]);
                    self.count[k] += 1;
                }
            }
        }
    }

    /// The mean, or `None` if a marker was never present.
    pub fn finish(&self) -> Option<Vec<[f64; 3]>> {
        if self.count.contains(&0) {
            return None;
        }
        Some(
            self.sum
                .iter()
                .zip(&self.count)
                .map(|(s, &c)| s.map(|x| x / c as f64))
                .collect(),
        )
    }
}

type Alignments = BTreeMap<String, (Similarity, AlignmentReport)>;

fn align_actors(
    takes: &[Stabilised],
    layout: &MarkerLayout,
    config: &PreprocessConfig,
) -> Result<Alignments> {
    let face = layout.face_markers();
    let mut order: Vec<&String> = Vec::new();
    for s in takes {
        if !order.contains(&&s.actor) {
            order.push(&s.actor);
        }
    }
    let mut means = BTreeMap::new();
    for actor in &order {
        let own: Vec<&Take> = takes
            .iter()
            .filter(|s| &&s.actor == actor)
            .map(|s| &s.take)
            .collect();
        let m = mean_positions(&own, &face).ok_or_else(|| {
            Error::invalid(format!(
                "actor '{actor}': a face marker has no valid sample in any take"
            ))
        })?;
        means.insert((*actor).clone(), m);
    }
    let (ref_name, reference) = match (&config.reference_face, &config.reference_actor) {
        (Some(f), _) => (
            "(reference take)".to_string(),
            reference_face_points(f, &face)?,
        ),
        (None, Some(a)) => {
            let m = means.get(a).ok_or_else(|| {
                Error::invalid(format!(
                    "reference actor '{a}' is not among the inputs' actors ({})",
                    order
                        .iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
            (a.clone(), m.clone())
        }
        (None, None) => (order[0].clone(), means[order[0]].clone()),
    };
    let mut out = Alignments::new();
    for (actor, mean) in &means {
        let t = if *actor == ref_name {
            Similarity::identity()
        } else {
            fit_horn(mean, &reference).ok_or_else(|| {
                Error::invalid(format!(
                    "actor '{actor}': mean face is degenerate (collinear markers)"
                ))
            })?
        };
        let rms = rigid::rms_residual(&t, mean, &reference);
        out.insert(
            actor.clone(),
            (
                t,
                AlignmentReport {
                    reference_actor: ref_name.clone(),
                    transform: t.to_report(),
                    rms_residual_mm: rms,
                },
            ),
        );
    }
    Ok(out)
}

fn reference_face_points(all: &[[f64; 3]], face: &[usize]) -> Result<Vec<[f64; 3]>> {
    face.iter()
        .map(|&j| all.get(j).copied())
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| Error::invalid("the reference face has fewer markers than the layout"))
}

/// The mean positions (all markers, layout order) of a normalised reference
/// take, for [`PreprocessConfig::reference_face`].
pub fn reference_face_of(
    take: &Take,
    layout: &MarkerLayout,
    source: &str,
) -> Result<Vec<[f64; 3]>> {
    let order = layout
        .bind(take.labels())
        .map_err(|e| Error::invalid(format!("{source}: {e}")))?;
    let bound = take.select_markers(&order);
    let all: Vec<usize> = (0..layout.len()).collect();
    mean_positions(&[&bound], &all)
        .ok_or_else(|| Error::invalid(format!("{source}: a marker has no valid sample")))
}
