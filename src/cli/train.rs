//! `facepem train` and `facepem score`

use super::print_json;
use facepem::emotion::EmotionScores;
use facepem::error::{Error, Result};
use facepem::metric::FacePem;
use facepem::metric::features::Features;
use facepem::metric::omv::Closeness;
use facepem::metric::train::{TrainConfig, TrainReport, train};
use facepem::mocap;
use facepem::study::read_ratings;
use serde::Serialize;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct TrainArgs {
    /// Corpus folder (default: the embedded virtual-actor corpus).
    #[arg(long)]
    corpus: Option<PathBuf>,
    /// Ratings CSV (default: the corpus's).
    #[arg(long)]
    ratings: Option<PathBuf>,
    /// Model file to write.
    #[arg(long)]
    out: PathBuf,
    /// Closeness of Eq. 4: the Gaussian log-likelihood (default) or the isotropic C·Σ‖r‖².
    #[arg(long, value_enum, default_value_t = Closeness::LogLikelihood)]
    closeness: Closeness,
    /// Frame step of the LDS.
    #[arg(long, default_value_t = TrainConfig::default().step)]
    step: usize,
    /// LDS order m.
    #[arg(long, default_value_t = 2)]
    order: usize,
    /// Seed of the held-out split.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// What the regression reads: `plus` (FacePEM+: motion against each
    /// actor's neutral face, dynamic and static closeness) or `paper` (the
    /// paper's OMV exactly). Both are trained and reported; this one is written.
    #[arg(long, value_enum, default_value_t = Features::Plus)]
    features: Features,
    /// Write Fig. 8 (rated vs predicted POV over the held-out takes) as SVG into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// `holdout` (a quarter, stratified by emotion and actor) or `leave-actor-out`
    /// (each actor held out in turn, reported; the model written uses the hold-out split).
    #[arg(long, value_enum, default_value_t = Split::Holdout)]
    split: Split,
    #[arg(long)]
    json: bool,
}

/// How `train` reports its held-out figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Split {
    /// A quarter of the takes, stratified by emotion and actor.
    Holdout,
    /// Each actor held out in turn.
    LeaveActorOut,
}

pub fn run_train(a: TrainArgs) -> Result<()> {
    let config = TrainConfig {
        order: a.order,
        step: a.step,
        closeness: a.closeness,
        seed: a.seed,
        features: a.features,
        ..TrainConfig::default()
    };
    config.check()?;
    let corpus = super::corpus::open_or_default(a.corpus.as_ref())?;
    let ratings = match &a.ratings {
        Some(p) => read_ratings(p)?,
        None => corpus.ratings()?,
    };
    let spin = super::progress::spinner(format!(
        "training FacePEM on {} takes",
        corpus.manifest.takes.len()
    ));
    let (model, report) = train(&corpus, &ratings, &config)?;
    // The other feature set, trained the same way, for the side-by-side figures.
    let other_config = TrainConfig {
        features: match config.features {
            Features::Plus => Features::Paper,
            Features::Paper => Features::Plus,
        },
        ..config.clone()
    };
    let (_, other) = train(&corpus, &ratings, &other_config)?;
    let lao = |c: &TrainConfig| facepem::metric::train::leave_actor_out(&corpus, &ratings, c);
    let folds = if a.split == Split::LeaveActorOut {
        Some((lao(&config)?, lao(&other_config)?))
    } else {
        None
    };
    spin.finish_and_clear();
    facepem::output::write_bytes_atomic(&a.out, &model.to_json()?)?;
    if let Some(dir) = &a.plot {
        for p in facepem::metric::plot::fig8(&report, dir)? {
            eprintln!("facepem: wrote {}", p.display());
        }
    }
    if a.json {
        let mut v = to_value(&report)?;
        v["other_features"] = to_value(&Side::of(&other))?;
        if let Some((mine, theirs)) = &folds {
            v["leave_actor_out"] = to_value(mine)?;
            v["other_features"]["leave_actor_out"] = to_value(theirs)?;
        }
        return print_json(&v);
    }
    if let Some((mine, theirs)) = &folds {
        for (r, f) in [(&report, mine), (&other, theirs)] {
            let acc: Vec<String> = f
                .iter()
                .map(|x| format!("{} {:.0}%", x.actor, 100.0 * x.accuracy))
                .collect();
            println!(
                "leave-actor-out, {} features: {} (mean {:.0}%)",
                r.features.name(),
                acc.join(", "),
                100.0 * f.iter().map(|x| x.accuracy).sum::<f64>() / f.len().max(1) as f64
            );
        }
    }
    let dims: Vec<String> = report
        .regions
        .iter()
        .map(|r| format!("{} {}", r.name, r.dims))
        .collect();
    println!("regions: {}", dims.join(", "));
    println!(
        "split: {} train / {} test; LDS order {} on every {} frame(s)",
        report.split.train, report.split.test, config.order, report.step
    );
    for r in [&report, &other] {
        let e = &r.errors;
        println!(
            "{} features: held-out Eq. 5 errors linear {:.3}, pls {:.3}, rbf {:.3}, svr {:.3}; chosen by cross-validation: {} ({:.3}); held-out accuracy {:.0}%",
            r.features.name(),
            e.linear,
            e.pls,
            e.rbf,
            e.svr,
            r.chosen,
            e.of(r.chosen),
            100.0 * r.heldout_accuracy
        );
    }
    println!(
        "wrote {} ({} features)",
        a.out.display(),
        report.features.name()
    );
    Ok(())
}

/// The other feature set's figures beside the written model's.
#[derive(Serialize)]
struct Side<'a> {
    features: Features,
    errors: &'a facepem::metric::train::Errors,
    cv_errors: &'a facepem::metric::train::Errors,
    chosen: &'static str,
    heldout_accuracy: f64,
}

impl Side<'_> {
    fn of(r: &TrainReport) -> Side<'_> {
        Side {
            features: r.features,
            errors: &r.errors,
            cv_errors: &r.cv_errors,
            chosen: r.chosen,
            heldout_accuracy: r.heldout_accuracy,
        }
    }
}

fn to_value<T: Serialize>(v: &T) -> Result<serde_json::Value> {
    serde_json::to_value(v).map_err(|e| Error::Internal(e.to_string()))
}

#[derive(clap::Args)]
pub struct ScoreArgs {
    /// Takes to score.
    #[arg(required = true)]
    takes: Vec<PathBuf>,
    /// Model file (default: models/facepem.json, else trained on the embedded corpus).
    #[arg(long)]
    model: Option<PathBuf>,
    /// A neutral take of the same actor (speech without emotion), which
    /// FacePEM+ reads the takes against; without one it uses its own neutral face.
    #[arg(long, value_name = "TAKE")]
    neutral: Option<PathBuf>,
    #[command(flatten)]
    input_args: super::TakeInputArgs,
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct ScoreOut {
    take: String,
    /// The neutral take the take was read against.
    neutral: Option<PathBuf>,
    pov: EmotionScores,
    emotion: String,
    scale: f64,
    /// Per region: closeness to the happy, angry and sad LDS.
    regions: std::collections::BTreeMap<String, EmotionScores>,
}

/// The shipped model, embedded in the binary.
pub fn default_model() -> Result<FacePem> {
    FacePem::shipped()
}

pub fn run_score(a: ScoreArgs) -> Result<()> {
    let model = match &a.model {
        Some(p) => FacePem::load(p)?,
        None => default_model()?,
    };
    let (from, opts) = a.input_args.resolve()?;
    // The neutral face once, named by its own file.
    let neutral = a
        .neutral
        .as_ref()
        .map(|p| {
            let take = mocap::read_take(p, from, &opts)?;
            model.neutral_face_of(&take, &p.display().to_string())
        })
        .transpose()?;
    if neutral.is_none() && model.features == Features::Plus {
        eprintln!(
            "facepem: note: no --neutral take: the takes are read against the model's own neutral face, less reliably for a face unlike it"
        );
    }
    let mut out = Vec::new();
    for path in &a.takes {
        let take = mocap::read_take(path, from, &opts)?;
        let name = path.display().to_string();
        let normalised = model.normalise(&take, &name)?;
        let s = model.score_frames(normalised.positions(), neutral.as_deref())?;
        out.push(ScoreOut {
            take: name,
            neutral: a.neutral.clone(),
            pov: s.pov,
            emotion: s.emotion.name().into(),
            scale: s.scale,
            regions: model
                .regions
                .iter()
                .enumerate()
                .map(|(r, pca)| (pca.region.name().to_string(), s.region(r)))
                .collect(),
        });
    }
    if a.json {
        return print_json(&out);
    }
    for s in &out {
        println!(
            "{}: {} {:.2}  (happy {:.2}, angry {:.2}, sad {:.2})",
            s.take, s.emotion, s.scale, s.pov.happy, s.pov.angry, s.pov.sad
        );
    }
    if out.is_empty() {
        return Err(Error::invalid("no takes to score"));
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct SegmentArgs {
    /// Corpus folder (default: the embedded virtual-actor corpus).
    #[arg(long)]
    corpus: Option<PathBuf>,
    /// Largest motion distance (1 − correlation) that joins two neighbouring markers.
    #[arg(long, default_value_t = 0.3)]
    threshold: f64,
    #[arg(long)]
    json: bool,
}

pub fn run_segment(a: SegmentArgs) -> Result<()> {
    if !(a.threshold > 0.0 && a.threshold < 2.0) {
        return Err(Error::invalid(format!(
            "--threshold must be between 0 and 2, got {}",
            a.threshold
        )));
    }
    let corpus = super::corpus::open_or_default(a.corpus.as_ref())?;
    let s = facepem::segment::segment_corpus(&corpus, a.threshold)?;
    if a.json {
        return print_json(&s);
    }
    let big: Vec<String> = s
        .segments
        .iter()
        .filter(|g| g.markers.len() > 1)
        .map(|g| {
            format!(
                "{} ({}, {:.0}%)",
                g.markers.len(),
                g.majority_region,
                100.0 * g.purity
            )
        })
        .collect();
    println!(
        "{} segments at threshold {} ({} of more than one marker: {})",
        s.segments.len(),
        s.threshold,
        big.len(),
        big.join(", ")
    );
    println!(
        "agreement with the layout's regions: Rand index {:.3}, purity {:.3}",
        s.rand_index, s.purity
    );
    Ok(())
}
