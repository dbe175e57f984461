//! Building FacePEM from a corpus and its ratings (Section 4):
//! preprocess → split → (FacePEM+: each take moved from its actor's neutral
//! face onto the reference actor's) → region PCA on the training takes → one
//! LDS per emotion and region on the training takes of that emotion →
//! features of every take ([`super::features`]) → POV by Eq. 1 → linear, RBF
//! and SVR regressors fitted on the training takes. The regressor kept is the
//! one with the lowest cross-validated Eq. 5 error on the training takes
//! (ties → SVR); the Eq. 5 errors of all three on the held-out takes are
//! reported beside it, as the paper's table does.

use super::features::{self, Features, StaticRegion};
use super::omv::{self, Closeness};
use super::regress::{self, Choice, Regressor, Scaler, eq5_error};
use super::takes::{Takes, fold_chunked};
use super::{FacePem, MODEL_FORMAT, MODEL_VERSION, Provenance};
use crate::corpus::Corpus;
use crate::error::{Error, Result};
use crate::layout::MarkerLayout;
use crate::lds::Lds;

use crate::emotion::{Emotion, EmotionScores, Label};
use crate::preprocess::PositionMean;
use crate::regions::{RegionMoments, RegionPca};
use crate::study::{Rating, povs};
use crate::take::Take;
use rayon::prelude::*;
use serde::Serialize;
use std::borrow::{Borrow, Cow};
use std::collections::BTreeMap;

/// Training options, checked by [`TrainConfig::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// LDS order `m` (the paper: 2).
    pub order: usize,
    /// Frame step of the LDS (1 = every frame of 120 Hz motion).
    pub step: usize,
    pub closeness: Closeness,
    /// Share of the variance each region's PCA keeps (the paper: 95%).
    pub variance: f64,
    pub holdout: f64,
    pub seed: u64,
    pub cv_folds: usize,
    /// Normalise the takes (off only for data that already is, such as 2D landmarks).
    pub normalise: bool,
    pub features: Features,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            order: 2,
            step: 4,
            closeness: Closeness::LogLikelihood,
            variance: 0.95,
            holdout: 0.25,
            seed: 1,
            cv_folds: 5,
            normalise: true,
            features: Features::Plus,
        }
    }
}

impl TrainConfig {
    pub fn check(&self) -> Result<()> {
        if !(2..=20).contains(&self.cv_folds) {
            return Err(Error::invalid(format!(
                "cross-validation needs 2 to 20 folds, got {}",
                self.cv_folds
            )));
        }
        if !(1..=5).contains(&self.order) {
            return Err(Error::setting(
                "order",
                format!("must be 1 to 5, got {}", self.order),
            ));
        }
        if !(1..=30).contains(&self.step) {
            return Err(Error::setting(
                "step",
                format!("must be 1 to 30 frames, got {}", self.step),
            ));
        }
        if !(self.variance > 0.5 && self.variance < 1.0) {
            return Err(Error::setting(
                "variance",
                format!("must be between 0.5 and 1, got {}", self.variance),
            ));
        }
        if !(self.holdout > 0.0 && self.holdout < 0.9) {
            return Err(Error::invalid(format!(
                "the held-out share must be between 0 and 0.9, got {}",
                self.holdout
            )));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct RegionReport {
    pub name: String,
    pub dims: usize,
    pub variance: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SplitReport {
    pub train: usize,
    pub test: usize,
}

/// Eq. 5 errors of the four regressors (on the held-out takes, or cross-validated on the training takes).
#[derive(Debug, Clone, Serialize)]
pub struct Errors {
    pub linear: f64,
    pub pls: f64,
    pub rbf: f64,
    pub svr: f64,
}

impl Errors {
    fn by_index(&self, k: usize) -> f64 {
        [self.linear, self.pls, self.rbf, self.svr][k]
    }

    /// Which regressor (0 linear, 1 PLS, 2 RBF network, 3 SVR) has the
    /// lowest error; ties go to the SVR (the paper's choice), then the RBF
    /// network, PLS, linear.
    pub fn lowest(&self) -> usize {
        (0..4).rev().fold(3, |b, k| {
            if self.by_index(k) < self.by_index(b) {
                k
            } else {
                b
            }
        })
    }

    /// The error of the regressor named `name`.
    pub fn of(&self, name: &str) -> f64 {
        match name {
            "linear" => self.linear,
            "pls" => self.pls,
            "rbf" => self.rbf,
            _ => self.svr,
        }
    }
}

/// Where each actor's neutral face came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NeutralSource {
    /// The actor's neutral take.
    NeutralTake,
    /// No neutral take: the mean of the actor's takes stands in.
    MeanOfTakes(usize),
}

#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub features: Features,
    pub regions: Vec<RegionReport>,
    pub split: SplitReport,
    pub closeness: Closeness,
    pub step: usize,
    /// FacePEM+: how each actor's neutral face was found.
    pub neutral: BTreeMap<String, NeutralSource>,
    /// Held-out Eq. 5 errors of the three regressors.
    pub errors: Errors,
    /// Their cross-validated errors on the training takes, which choose between them.
    pub cv_errors: Errors,
    /// The same for both closeness forms of Eq. 4, side by side.
    pub errors_by_closeness: BTreeMap<&'static str, Errors>,
    pub chosen: &'static str,
    pub heldout_accuracy: f64,
    pub hyperparameters: BTreeMap<&'static str, Choice>,
    /// Per held-out take: rated and predicted POV (happy, angry, sad).
    pub heldout: Vec<HeldOut>,
    /// Every regressor's predictions for the held-out takes, in their order.
    pub heldout_by_regressor: BTreeMap<&'static str, Vec<EmotionScores>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    pub take: String,
    #[serde(serialize_with = "crate::emotion::label_serde::serialize")]
    pub emotion: Label,
    pub rated: EmotionScores,
    pub predicted: EmotionScores,
}

/// Takes with their labels and POVs, before normalisation.
pub struct TrainingData {
    pub ids: Vec<String>,
    pub actors: Vec<String>,
    pub emotions: Vec<Label>,
    pub takes: Takes,
    pub pov: Vec<EmotionScores>,
    /// The actor whose face the others are aligned to.
    pub reference_actor: String,
    /// Each actor's neutral take, where the corpus has one.
    pub neutral: BTreeMap<String, Take>,
}

/// The corpus's takes (read as training needs them) and, where `ratings`
/// are given, each take's POV (Eq. 1, N/A dropped); without them `pov` is
/// empty (motion-only uses: segmentation).
pub fn prepare(corpus: &Corpus, ratings: Option<&[Rating]>) -> Result<TrainingData> {
    let entries = &corpus.manifest.takes;
    let takes = Takes::Corpus(Box::new(corpus.clone()));
    let pov: BTreeMap<String, EmotionScores> = povs(ratings.unwrap_or_default())
        .into_iter()
        .map(|(c, p)| (c, p.emotions))
        .collect();
    let reference_actor = entries
        .first()
        .map(|e| e.actor.clone())
        .ok_or_else(|| Error::invalid("the corpus has no takes"))?;
    let mut neutral = BTreeMap::new();
    for e in entries {
        if !neutral.contains_key(&e.actor) {
            if let Some(t) = corpus.neutral(&e.actor)? {
                neutral.insert(e.actor.clone(), t);
            }
        }
    }
    Ok(TrainingData {
        neutral,
        ids: entries.iter().map(|e| e.id.clone()).collect(),
        actors: entries.iter().map(|e| e.actor.clone()).collect(),
        emotions: entries.iter().map(|e| e.emotion).collect(),
        pov: entries
            .iter()
            .filter(|_| ratings.is_some())
            .map(|e| {
                pov.get(&e.id)
                    .copied()
                    .ok_or_else(|| Error::invalid(format!("take {} has no ratings", e.id)))
            })
            .collect::<Result<_>>()?,
        takes,
        reference_actor,
    })
}

/// Normalises every take with [`super::normalise_take`] onto a reference
/// face built from the reference actor's takes among `train` only (another
/// training actor's when it is held out): the first such take, stabilised,
/// fixes the pose; the mean of all of them, aligned to it, is the face.
/// Returns the takes, the face and its actor; [`Normalised`] reads them one
/// at a time instead.
pub fn normalise_all(
    layout: &MarkerLayout,
    data: &TrainingData,
    train: &[usize],
) -> Result<(Vec<Take>, Vec<[f64; 3]>, String)> {
    let n = Normalised::new(layout, data, train)?;
    let takes = (0..data.takes.len())
        .into_par_iter()
        .map(|i| n.take(i))
        .collect::<Result<_>>()?;
    Ok((takes, n.reference, n.actor))
}

/// The takes of [`normalise_all`], each normalised when it is read.
pub struct Normalised<'a> {
    layout: &'a MarkerLayout,
    data: &'a TrainingData,
    /// The reference face.
    pub reference: Vec<[f64; 3]>,
    /// Its actor.
    pub actor: String,
}

impl<'a> Normalised<'a> {
    /// The reference face of `train`'s takes, as [`normalise_all`] builds it.
    pub fn new(
        layout: &'a MarkerLayout,
        data: &'a TrainingData,
        train: &[usize],
    ) -> Result<Normalised<'a>> {
        let (reference, actor) = reference_face(layout, data, train)?;
        Ok(Normalised {
            layout,
            data,
            reference,
            actor,
        })
    }

    /// Take `i`, normalised onto the reference face.
    pub fn take(&self, i: usize) -> Result<Take> {
        let t = self.data.takes.get(i)?;
        super::normalise_take(&t, self.layout, &self.reference, &self.data.ids[i])
    }
}

/// The reference face of [`normalise_all`] and its actor, a chunk of takes
/// in memory at a time.
fn reference_face(
    layout: &MarkerLayout,
    data: &TrainingData,
    train: &[usize],
) -> Result<(Vec<[f64; 3]>, String)> {
    // The reference actor, or (when it is held out) the first training take's actor.
    let first_train = *train
        .first()
        .ok_or_else(|| Error::invalid("no training takes"))?;
    let reference_actor = if train
        .iter()
        .any(|&i| data.actors[i] == data.reference_actor)
    {
        &data.reference_actor
    } else {
        &data.actors[first_train]
    };
    let own: Vec<usize> = train
        .iter()
        .copied()
        .filter(|&i| &data.actors[i] == reference_actor)
        .collect();
    let first = own[0];
    let never = || Error::invalid("a marker is never present in the reference actor's takes");
    let stable = super::stabilise_take(&*data.takes.get(first)?, layout, &data.ids[first])?;
    let pose = mean_face(layout, &[first], |_| Ok(&stable))?.ok_or_else(never)?;
    let face = mean_face(layout, &own, |i| {
        super::normalise_take(&*data.takes.get(i)?, layout, &pose, &data.ids[i])
    })?;
    Ok((face.ok_or_else(never)?, reference_actor.clone()))
}

/// The per-marker mean face of takes `items` as `read` gives them, a chunk
/// in memory at a time; `None` where a marker is never present.
pub(crate) fn mean_face<T: Borrow<Take> + Send>(
    layout: &MarkerLayout,
    items: &[usize],
    read: impl Fn(usize) -> Result<T> + Sync,
) -> Result<Option<Vec<[f64; 3]>>> {
    let all: Vec<usize> = (0..layout.len()).collect();
    let mut mean = PositionMean::new(&all);
    fold_chunked(items, read, |takes| {
        takes.iter().for_each(|t| mean.add(t.borrow()));
        Ok(())
    })?;
    Ok(mean.finish())
}

/// How training reads each take: normalised onto the reference face (unless
/// the data is normalised already) and, for FacePEM+, moved from its actor's
/// neutral face onto the reference actor's.
struct Reading<'a> {
    layout: &'a MarkerLayout,
    data: &'a TrainingData,
    /// The face takes are normalised onto; `None`: they are read as they are.
    normalise_onto: Option<Vec<[f64; 3]>>,
    /// FacePEM+: each actor's neutral face, and the reference actor's.
    faces: Option<(NeutralFaces, Vec<[f64; 3]>)>,
}

impl<'a> Reading<'a> {
    fn normalised(&self, i: usize) -> Result<Cow<'a, Take>> {
        let t = self.data.takes.get(i)?;
        match &self.normalise_onto {
            Some(face) => {
                super::normalise_take(&t, self.layout, face, &self.data.ids[i]).map(Cow::Owned)
            }
            None => Ok(t),
        }
    }

    fn take(&self, i: usize) -> Result<Cow<'a, Take>> {
        let t = self.normalised(i)?;
        let Some((faces, onto)) = &self.faces else {
            return Ok(t);
        };
        let p = features::relative_frames(t.positions(), &faces[&self.data.actors[i]].0, onto);
        Take::new(t.fps(), t.labels().to_vec(), p, t.validity().to_vec())
            .map(Cow::Owned)
            .map_err(Error::Internal)
    }
}

/// Per actor, its neutral face and where it came from.
type NeutralFaces = BTreeMap<String, (Vec<[f64; 3]>, NeutralSource)>;

/// Each actor's neutral face, normalised onto `reference`: its neutral take
/// (the mean of its frames), else the mean of its training takes (as
/// `reading` normalises them; `train` says which are for training).
fn neutral_faces(
    reading: &Reading,
    train: &[usize],
    reference: &[[f64; 3]],
) -> Result<NeutralFaces> {
    let (layout, data) = (reading.layout, reading.data);
    let all: Vec<usize> = (0..layout.len()).collect();
    let actors: std::collections::BTreeSet<&String> = data.actors.iter().collect();
    actors
        .into_iter()
        .map(|a| {
            let (face, source) = match data.neutral.get(a) {
                Some(n) => {
                    let t = super::normalise_take(
                        n,
                        layout,
                        reference,
                        &format!("{a}'s neutral take"),
                    )?;
                    (
                        crate::preprocess::mean_positions(&[&t], &all),
                        NeutralSource::NeutralTake,
                    )
                }
                None => {
                    // The actor's training takes only; an actor held out
                    // entirely is read against its own takes, as a new actor
                    // without a neutral take is when scored.
                    let of = |only_train: bool| -> Vec<usize> {
                        (0..data.takes.len())
                            .filter(|i| &data.actors[*i] == a && (!only_train || train.contains(i)))
                            .collect()
                    };
                    let own = Some(of(true))
                        .filter(|o| !o.is_empty())
                        .unwrap_or_else(|| of(false));
                    let face = mean_face(layout, &own, |i| reading.normalised(i))?;
                    (face, NeutralSource::MeanOfTakes(own.len()))
                }
            };
            let f = face.ok_or_else(|| {
                Error::invalid(format!(
                    "{a}: a marker is never present in its neutral face"
                ))
            })?;
            Ok((a.clone(), (f, source)))
        })
        .collect()
}

/// Region PCA on the training takes (as `reading` reads them, a chunk at a
/// time): the paper's share of the variance, or (FacePEM+) that share of the
/// variance above the marker-noise floor.
fn fit_regions(
    reading: &Reading,
    train: &[usize],
    variance: f64,
    features: Features,
) -> Result<Vec<RegionPca>> {
    let layout = reading.layout;
    let mut moments: Vec<RegionMoments> = layout
        .regions()
        .iter()
        .map(|r| RegionMoments::new(r, layout.region_markers(r)))
        .collect::<Result<_>>()?;
    fold_chunked(
        train,
        |i| reading.take(i),
        |takes| {
            moments.par_iter_mut().for_each(|m| {
                for t in &takes {
                    (0..t.n_frames()).for_each(|f| m.add(t.frame(f)));
                }
            });
            Ok(())
        },
    )?;
    moments
        .into_par_iter()
        .map(|m| m.fit(variance, features == Features::Plus))
        .collect()
}

/// The training takes of each emotion, by label; with `pool_missing` (a
/// motion basis, which no regressor reads), an emotion without takes gets
/// all of them, so that a corpus of one emotion or of neutral speech still
/// has every region's models.
fn by_emotion(emotions: &[Label], takes: &[usize], pool_missing: bool) -> [Vec<usize>; 3] {
    Emotion::ALL.map(|e| {
        let of: Vec<usize> = takes
            .iter()
            .copied()
            .filter(|&i| emotions[i] == Some(e))
            .collect();
        if of.is_empty() && pool_missing {
            takes.to_vec()
        } else {
            of
        }
    })
}

/// The LDSs (three per region: the paper's 18), emotion-major.
fn fit_lds(
    lrc: &[Vec<Vec<f64>>],
    groups: &[Vec<usize>; 3],
    pcas: &[RegionPca],
    config: &TrainConfig,
) -> Result<Vec<Lds>> {
    let jobs: Vec<(Emotion, usize)> = Emotion::ALL
        .iter()
        .flat_map(|&e| (0..pcas.len()).map(move |r| (e, r)))
        .collect();
    jobs.par_iter()
        .map(|&(e, r)| {
            let seqs: Vec<&[f64]> = groups[e.index()]
                .iter()
                .map(|&i| lrc[i][r].as_slice())
                .collect();
            Lds::fit(&seqs, pcas[r].dims(), config.order, config.step)
        })
        .collect()
}

struct Fitted {
    errors: Errors,
    cv_errors: Errors,
    models: Vec<(Regressor, Vec<EmotionScores>)>,
    choices: BTreeMap<&'static str, Choice>,
    scaler: Scaler,
}

/// Fits the three regressors on the training features, cross-validates them
/// on the training takes and evaluates them on the held-out ones (Eq. 5).
fn fit_regressors(
    feats: &[Vec<f64>],
    pov: &[EmotionScores],
    train: &[usize],
    test: &[usize],
    folds: usize,
    inputs: &features::Blocks,
) -> Result<Fitted> {
    let raw: Vec<Vec<f64>> = train.iter().map(|&i| feats[i].clone()).collect();
    let scaler = Scaler::fit_pooled(&raw, inputs.pooled.clone());
    let x: Vec<Vec<f64>> = raw.iter().map(|r| scaler.apply(r)).collect();
    let y: Vec<[f64; 3]> = train.iter().map(|&i| pov[i].to_array()).collect();
    let tx: Vec<Vec<f64>> = test.iter().map(|&i| scaler.apply(&feats[i])).collect();
    let ty: Vec<[f64; 3]> = test.iter().map(|&i| pov[i].to_array()).collect();
    let (linear, linear_choice) = regress::fit_linear_cv(&x, &y, folds)?;
    let (pls, pls_choice) = regress::fit_pls_cv(&x, &y, folds, inputs.pls.clone())?;
    let (rbf, rbf_choice) = regress::fit_rbf_cv(&x, &y, folds)?;
    let (svr, svr_choice) = regress::fit_svr_cv(&x, &y, folds)?;
    let clamp = |p: Vec<[f64; 3]>| {
        p.into_iter()
            .map(|v| EmotionScores::from_array(v.map(|x| x.clamp(0.0, 10.0))))
            .collect::<Vec<_>>()
    };
    let mut models = Vec::new();
    for m in [linear, pls, rbf, svr] {
        let p = if tx.is_empty() {
            Vec::new()
        } else {
            clamp(m.predict(&tx)?)
        };
        models.push((m, p));
    }
    let err = |k: usize| {
        let p: Vec<[f64; 3]> = models[k].1.iter().map(|p| p.to_array()).collect();
        eq5_error(&ty, &p)
    };
    let errors = Errors {
        linear: err(0),
        pls: err(1),
        rbf: err(2),
        svr: err(3),
    };
    let cv_errors = Errors {
        linear: linear_choice.cv_error,
        pls: pls_choice.cv_error,
        rbf: rbf_choice.cv_error,
        svr: svr_choice.cv_error,
    };
    let choices = BTreeMap::from([
        ("linear", linear_choice),
        ("pls", pls_choice),
        ("rbf", rbf_choice),
        ("svr", svr_choice),
    ]);
    Ok(Fitted {
        errors,
        cv_errors,
        models,
        choices,
        scaler,
    })
}

fn closeness_name(c: Closeness) -> &'static str {
    match c {
        Closeness::LogLikelihood => "log_likelihood",
        Closeness::Isotropic => "isotropic",
    }
}

/// Trains FacePEM on `corpus` and `ratings` with the held-out split.
pub fn train(
    corpus: &Corpus,
    ratings: &[Rating],
    config: &TrainConfig,
) -> Result<(FacePem, TrainReport)> {
    config.check()?;
    let data = prepare(corpus, Some(ratings))?;
    let (train, test) = holdout_split(&data, config);
    let layout = corpus.layout()?;
    train_on(&layout, &source(corpus), &data, &train, &test, config)
}

/// The default split of `data`: (training, held-out) take indices, the
/// held-out quarter stratified by emotion and actor.
pub fn holdout_split(data: &TrainingData, config: &TrainConfig) -> (Vec<usize>, Vec<usize>) {
    let keys: Vec<(Label, String)> = data
        .emotions
        .iter()
        .copied()
        .zip(data.actors.iter().cloned())
        .collect();
    let test = super::split::stratified_holdout(&keys, config.holdout, config.seed);
    let train = (0..data.takes.len())
        .filter(|i| !test.contains(i))
        .collect();
    (train, test)
}

/// What a model records about its training data.
fn source(corpus: &Corpus) -> (String, bool) {
    let m = &corpus.manifest;
    let name = m.generator.clone().or_else(|| m.source.clone());
    (
        name.unwrap_or_else(|| format!("corpus {}", corpus.dir.display())),
        m.synthetic,
    )
}

/// The three-fold assignment of the training takes (by emotion, in order)
/// for cross-fitting: each training take's features come from models fitted
/// without it, so that the regressors learn from features as far from their
/// models as new motion will be.
fn cross_folds(train: &[usize], emotions: &[Label]) -> Vec<usize> {
    let mut seen: BTreeMap<Label, usize> = BTreeMap::new();
    train
        .iter()
        .map(|&i| {
            let c = seen.entry(emotions[i]).or_default();
            *c += 1;
            (*c - 1) % 3
        })
        .collect()
}

/// The fitted models of one set of training takes: the LDSs and, for
/// FacePEM+, the static model of each region.
struct Models {
    lds: Vec<Lds>,
    statics: Vec<StaticRegion>,
}

/// Per take, per region: LRC at every frame (for the LDS fit) and at the LDS
/// step (for the features), and FacePEM+'s region statistics.
struct TakeLrc {
    full: Vec<Vec<Vec<f64>>>,
    stepped: Vec<Vec<Vec<f64>>>,
    stats: Vec<Vec<Vec<f64>>>,
}

fn fit_models(
    lrc: &TakeLrc,
    emotions: &[Label],
    takes: &[usize],
    pcas: &[RegionPca],
    config: &TrainConfig,
    pool_missing: bool,
) -> Result<Models> {
    let groups = by_emotion(emotions, takes, pool_missing);
    let lds = fit_lds(&lrc.full, &groups, pcas, config)?;
    // In take order where every take has its own emotion's models, as trained models always were.
    let pooled = groups.iter().map(Vec::len).sum::<usize>() != takes.len();
    let members: Vec<(usize, usize)> = if pooled {
        (0..3)
            .flat_map(|e| groups[e].iter().map(move |&i| (i, e)))
            .collect()
    } else {
        takes
            .iter()
            .filter_map(|&i| emotions[i].map(|e| (i, e.index())))
            .collect()
    };
    let statics = match config.features {
        Features::Paper => Vec::new(),
        Features::Plus => (0..pcas.len())
            .map(|r| {
                let stats: Vec<&[f64]> = members
                    .iter()
                    .map(|&(i, _)| lrc.stats[i][r].as_slice())
                    .collect();
                let labels: Vec<usize> = members.iter().map(|&(_, e)| e).collect();
                features::fit_static(&stats, &labels)
            })
            .collect::<Result<_>>()?,
    };
    Ok(Models { lds, statics })
}

/// What FacePEM learns from motion and labels alone (no ratings): the
/// normalisation, the region PCA and the LDSs of the training takes.
struct Motion {
    /// Frame rate of the takes.
    fps: f64,
    reference_face: Vec<[f64; 3]>,
    neutral_face: Vec<[f64; 3]>,
    neutral: BTreeMap<String, NeutralSource>,
    pcas: Vec<RegionPca>,
    lrc: TakeLrc,
    models: Models,
}

/// Passes over the takes, none holding them together: the reference and
/// neutral faces, the region PCA of the training takes, every take's LRC.
fn fit_motion(
    layout: &MarkerLayout,
    data: &TrainingData,
    train: &[usize],
    config: &TrainConfig,
    pool_missing: bool,
) -> Result<Motion> {
    let (reference_face, reference_actor) = if config.normalise {
        reference_face(layout, data, train)?
    } else {
        let face = mean_face(layout, train, |i| data.takes.get(i))?
            .ok_or_else(|| Error::invalid("a marker is never present"))?;
        (face, data.reference_actor.clone())
    };
    let normalised = Reading {
        layout,
        data,
        normalise_onto: config.normalise.then(|| reference_face.clone()),
        faces: None,
    };
    // FacePEM+ reads every take moved from its actor's neutral face onto the reference actor's.
    let (reading, neutral_face, neutral) = match config.features {
        Features::Paper => (normalised, Vec::new(), BTreeMap::new()),
        Features::Plus => {
            let faces = neutral_faces(&normalised, train, &reference_face)?;
            let onto = faces[&reference_actor].0.clone();
            let sources = faces
                .iter()
                .map(|(a, (_, s))| (a.clone(), s.clone()))
                .collect();
            let faces = Some((faces, onto.clone()));
            (
                Reading {
                    faces,
                    ..normalised
                },
                onto,
                sources,
            )
        }
    };
    let pcas = fit_regions(&reading, train, config.variance, config.features)?;
    // The LDS is fitted on every phase of its step; features use the frames
    // on the step from the first, exactly as scoring does.
    let read = (0..data.takes.len())
        .into_par_iter()
        .map(|i| {
            let t = reading.take(i)?;
            let lrc = |step| omv::lrc(&pcas, t.positions(), layout.len(), step);
            Ok((t.fps(), lrc(1), lrc(config.step)))
        })
        .collect::<Result<Vec<_>>>()?;
    let fps = read.first().map_or(0.0, |r| r.0);
    let (full, stepped): (Vec<_>, Vec<_>) = read.into_iter().map(|(_, f, s)| (f, s)).unzip();
    let stats = stepped
        .iter()
        .map(|regions| {
            regions
                .iter()
                .zip(&pcas)
                .map(|(x, p)| features::region_stats(x, p.dims()))
                .collect()
        })
        .collect();
    let lrc = TakeLrc {
        full,
        stepped,
        stats,
    };
    let models = fit_models(&lrc, &data.emotions, train, &pcas, config, pool_missing)?;
    Ok(Motion {
        fps,
        reference_face,
        neutral_face,
        neutral,
        pcas,
        lrc,
        models,
    })
}

/// The model's layout field: a built-in layout is named; any other travels with the model.
fn layout_fields(layout: &MarkerLayout) -> (String, Option<crate::layout::LayoutSpec>) {
    let builtin = MarkerLayout::builtin(&layout.name).is_ok_and(|b| b == layout);
    (layout.name.clone(), (!builtin).then(|| layout.to_spec()))
}

/// A motion basis without viewer ratings: FacePEM's normalisation, region
/// PCA and LDSs fitted on every take of `corpus` (labels only), with no
/// regressor ([`Regressor::Unrated`]). Synthesis with the label rule (Eq. 7)
/// runs on it; anything that needs a POV says ratings are missing.
pub fn fit_basis(corpus: &Corpus, config: &TrainConfig) -> Result<FacePem> {
    config.check()?;
    let layout = corpus.layout()?;
    // The basis is fitted on complete motion: a take the tracker lost for
    // longer than the gap limit is left out (synthesis still uses its
    // tracked frames).
    let complete: Vec<bool> = corpus
        .manifest
        .takes
        .par_iter()
        .map(|e| Ok(!super::long_gap_frames(&corpus.take(e)?).contains(&true)))
        .collect::<Result<_>>()?;
    let mut whole = corpus.clone();
    let mut keep = complete.iter();
    whole
        .manifest
        .takes
        .retain(|_| *keep.next().expect("one flag per take"));
    if whole.manifest.takes.is_empty() {
        return Err(Error::invalid(format!(
            "{}: every take has markers missing for longer than 0.25 s; fill or trim them (`facepem preprocess`) before synthesis",
            corpus.dir.display()
        )));
    }
    let data = prepare(&whole, None)?;
    let train: Vec<usize> = (0..data.takes.len()).collect();
    let m = fit_motion(&layout, &data, &train, config, true)?;
    let n = config.features.len(m.pcas.iter().map(|p| p.dims()));
    let (name, layout_spec) = layout_fields(&layout);
    let (corpus_name, synthetic) = source(corpus);
    Ok(FacePem {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        layout: name,
        layout_spec,
        markers: layout.names(),
        fps: m.fps,
        reference_face: m.reference_face,
        regions: m.pcas,
        lds: m.models.lds,
        closeness: config.closeness,
        features: config.features,
        neutral_face: m.neutral_face,
        statics: m.models.statics,
        scaler: Scaler {
            mean: vec![0.0; n],
            std: vec![1.0; n],
        },
        regressor: Regressor::Unrated,
        provenance: Provenance {
            corpus: corpus_name,
            synthetic,
            train_takes: data.ids.clone(),
            test_takes: Vec::new(),
        },
        checksum: String::new(),
    })
}

/// Which model reads a corpus when none is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelChoice {
    /// The shipped model (the corpus has its layout and ratings).
    Shipped,
    /// A motion basis fitted now: the corpus has no viewer ratings.
    Basis,
}

/// The model for `corpus` when the user names none: the shipped one where
/// the corpus is in its layout; a motion basis ([`fit_basis`]) where the
/// corpus has no ratings; otherwise an error asking for a trained model.
pub fn model_for(corpus: &Corpus) -> Result<(FacePem, ModelChoice)> {
    if corpus.manifest.ratings.is_none() {
        return Ok((
            fit_basis(corpus, &TrainConfig::default())?,
            ModelChoice::Basis,
        ));
    }
    let shipped = FacePem::shipped()?;
    let layout = corpus.layout()?;
    if *shipped.layout()? == layout {
        return Ok((shipped, ModelChoice::Shipped));
    }
    Err(Error::invalid(format!(
        "{} is in its own layout '{}', which the shipped model does not read: train a model on it \
         (`facepem train --corpus {} --out MODEL.json`) and give it with `model`",
        corpus.dir.display(),
        layout.name,
        corpus.dir.display()
    )))
}

/// Trains on takes `train` of `data` (normalised, in `layout`) and evaluates
/// on `test`; `source` names the data and whether it is synthetic.
pub fn train_on(
    layout: &MarkerLayout,
    source: &(String, bool),
    data: &TrainingData,
    train: &[usize],
    test: &[usize],
    config: &TrainConfig,
) -> Result<(FacePem, TrainReport)> {
    let Motion {
        fps,
        reference_face,
        neutral_face,
        neutral,
        pcas,
        lrc,
        models,
    } = fit_motion(layout, data, train, config, false)?;
    let cross_fold = cross_folds(train, &data.emotions);
    let fold_models: Vec<Models> = (0..3)
        .map(|k| {
            let rest: Vec<usize> = train
                .iter()
                .zip(&cross_fold)
                .filter(|(_, f)| **f != k)
                .map(|(i, _)| *i)
                .collect();
            fit_models(&lrc, &data.emotions, &rest, &pcas, config, false)
        })
        .collect::<Result<_>>()?;
    let other = match config.closeness {
        Closeness::LogLikelihood => Closeness::Isotropic,
        Closeness::Isotropic => Closeness::LogLikelihood,
    };
    let features_for = |c: Closeness| -> Result<Vec<Vec<f64>>> {
        (0..data.takes.len())
            .map(|i| {
                let m = match train.iter().position(|&t| t == i) {
                    Some(pos) => &fold_models[cross_fold[pos]],
                    None => &models,
                };
                let reader = features::FeatureReader {
                    lds: &m.lds,
                    statics: &m.statics,
                    regions: &pcas,
                    closeness: c,
                    features: config.features,
                };
                reader
                    .read(&lrc.stepped[i])
                    .ok_or_else(|| Error::invalid(format!("take {} is too short", data.ids[i])))
            })
            .collect()
    };
    let feats = features_for(config.closeness)?;
    let blocks = features::Blocks::of(
        config.features,
        feats.first().map_or(0, Vec::len),
        pcas.len(),
    );
    let other_feats = features_for(other)?;
    let (fitted, other_fitted) = rayon::join(
        || fit_regressors(&feats, &data.pov, train, test, config.cv_folds, &blocks),
        || {
            fit_regressors(
                &other_feats,
                &data.pov,
                train,
                test,
                config.cv_folds,
                &blocks,
            )
        },
    );
    let (fitted, other_errors) = (fitted?, other_fitted?.errors);
    // The lowest cross-validated error on the training takes wins.
    let chosen = fitted.cv_errors.lowest();
    let (regressor, predicted) = fitted.models[chosen].clone();
    let hits = test
        .iter()
        .zip(&predicted)
        .filter(|(i, p)| p.strongest().0 == data.pov[**i].strongest().0)
        .count();
    let report = TrainReport {
        features: config.features,
        regions: pcas
            .iter()
            .map(|p| RegionReport {
                name: p.region.name().to_string(),
                dims: p.dims(),
                variance: p.retained(),
            })
            .collect(),
        split: SplitReport {
            train: train.len(),
            test: test.len(),
        },
        closeness: config.closeness,
        step: config.step,
        neutral,
        errors: fitted.errors.clone(),
        cv_errors: fitted.cv_errors.clone(),
        errors_by_closeness: BTreeMap::from([
            (closeness_name(config.closeness), fitted.errors.clone()),
            (closeness_name(other), other_errors),
        ]),
        chosen: regressor.name(),
        heldout_by_regressor: fitted
            .models
            .iter()
            .map(|(m, p)| (m.name(), p.clone()))
            .collect(),
        heldout_accuracy: hits as f64 / test.len().max(1) as f64,
        hyperparameters: fitted.choices,
        heldout: test
            .iter()
            .zip(&predicted)
            .map(|(&i, p)| HeldOut {
                take: data.ids[i].clone(),
                emotion: data.emotions[i],
                rated: data.pov[i],
                predicted: *p,
            })
            .collect(),
    };
    let model = FacePem {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        layout: layout_fields(layout).0,
        layout_spec: layout_fields(layout).1,
        markers: layout.names(),
        fps,
        reference_face,
        regions: pcas,
        lds: models.lds,
        closeness: config.closeness,
        features: config.features,
        neutral_face,
        statics: models.statics,
        scaler: fitted.scaler,
        regressor,
        provenance: Provenance {
            corpus: source.0.clone(),
            synthetic: source.1,
            train_takes: train.iter().map(|&i| data.ids[i].clone()).collect(),
            test_takes: test.iter().map(|&i| data.ids[i].clone()).collect(),
        },
        checksum: String::new(),
    };
    Ok((model, report))
}

/// One fold of leave-actor-out: trained on the other actors, tested on this one.
#[derive(Debug, Clone, Serialize)]
pub struct ActorFold {
    pub actor: String,
    pub test: usize,
    pub errors: Errors,
    pub chosen: &'static str,
    pub accuracy: f64,
}

/// Holds out each actor in turn (`--split leave-actor-out`).
pub fn leave_actor_out(
    corpus: &Corpus,
    ratings: &[Rating],
    config: &TrainConfig,
) -> Result<Vec<ActorFold>> {
    config.check()?;
    let data = prepare(corpus, Some(ratings))?;
    let actors: std::collections::BTreeSet<&String> = data.actors.iter().collect();
    let mut folds = Vec::new();
    for actor in actors {
        let test: Vec<usize> = (0..data.takes.len())
            .filter(|&i| &data.actors[i] == actor)
            .collect();
        let train: Vec<usize> = (0..data.takes.len())
            .filter(|&i| &data.actors[i] != actor)
            .collect();
        let layout = corpus.layout()?;
        let (_, r) = train_on(&layout, &source(corpus), &data, &train, &test, config)?;
        folds.push(ActorFold {
            actor: actor.clone(),
            test: test.len(),
            errors: r.errors,
            chosen: r.chosen,
            accuracy: r.heldout_accuracy,
        });
    }
    Ok(folds)
}
