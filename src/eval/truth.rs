//! Ground truth for [`super::evaluate`]: recorded (or generator-rendered)
//! takes of sentences the motion database never saw, normalised as FacePEM
//! normalises, with their alignments.
//!
//! For the virtual-actor corpus the truth is what the generator renders for
//! the passages of the script that the corpus left out, for the same actors
//! and seed — exactly the takes `facepem corpus generate` with every passage
//! would make. For a recorded corpus it is a folder of held-out takes of the
//! same actors in the same form ([`Truth::from_corpus`]).

use crate::corpus::{self, Corpus, CorpusConfig, script};
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::phoneme::Alignment;
use crate::take::Emotion;

/// One take of ground truth.
pub struct TruthTake {
    pub id: String,
    pub actor: String,
    pub sentence: String,
    pub text: String,
    pub emotion: Emotion,
    /// Every layout marker of every frame, normalised (frame-major).
    pub positions: Vec<f64>,
    pub alignment: Alignment,
}

/// The ground truth of an evaluation.
pub struct Truth {
    /// Where it came from, for the report.
    pub source: String,
    pub synthetic: bool,
    pub takes: Vec<TruthTake>,
}

impl Truth {
    /// The generator's takes of every passage of the script that `corpus`
    /// (a virtual-actor corpus) did not record.
    pub fn held_out(corpus: &Corpus, model: &FacePem) -> Result<Truth> {
        let m = &corpus.manifest;
        let (Some(seed), false) = (m.seed.filter(|_| m.synthetic), m.actors.is_empty()) else {
            return Err(Error::invalid(format!(
                "{}: not a virtual-actor corpus, so the generator cannot render its ground truth; give held-out takes as `truth`",
                corpus.dir.display()
            )));
        };
        let recorded: Vec<&str> = m.takes.iter().map(|t| t.sentence.as_str()).collect();
        let config = CorpusConfig {
            seed,
            actors: m.actors.len(),
            sentences: script::PASSAGES,
            raters: m.raters.clamp(1, 200),
            ..CorpusConfig::default()
        };
        let all = script::passages(config.sentences)?;
        let held: Vec<&str> = all
            .iter()
            .map(|p| p.id.as_str())
            .filter(|id| !recorded.contains(id))
            .collect();
        if held.is_empty() {
            return Err(Error::invalid(
                "the corpus holds every passage of the script: none is left to test on",
            ));
        }
        let keep = |p: &script::Passage| held.contains(&p.id.as_str());
        let takes = corpus::render_each(
            &config,
            &keep,
            &|r| {
                let alignment =
                    r.generated.take.alignment.clone().ok_or_else(|| {
                        Error::Internal("a generated take has no alignment".into())
                    })?;
                let t = model.normalise(&r.generated.take, &r.entry.id)?;
                Ok(TruthTake {
                    id: r.entry.id,
                    actor: r.entry.actor,
                    sentence: r.entry.sentence,
                    text: r.entry.text,
                    emotion: r.entry.emotion,
                    positions: t.positions().to_vec(),
                    alignment,
                })
            },
            &|_, _| {},
        )?;
        Ok(Truth {
            source: format!(
                "the virtual-actor generator (seed {}), passages {} for its {} actors in every emotion",
                seed,
                held.join(", "),
                m.actors.len()
            ),
            synthetic: true,
            takes,
        })
    }

    /// Held-out takes from a corpus folder of the same form.
    pub fn from_corpus(truth: &Corpus, model: &FacePem) -> Result<Truth> {
        let takes = truth
            .manifest
            .takes
            .iter()
            .map(|e| {
                let raw = truth.take(e)?;
                let alignment = raw.alignment.clone().ok_or_else(|| {
                    Error::invalid(format!("{}: the take has no phoneme alignment", e.id))
                })?;
                let t = model.normalise(&raw, &e.id)?;
                Ok(TruthTake {
                    id: e.id.clone(),
                    actor: e.actor.clone(),
                    sentence: e.sentence.clone(),
                    text: e.text.clone(),
                    emotion: e.emotion,
                    positions: t.positions().to_vec(),
                    alignment,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        if takes.is_empty() {
            return Err(Error::invalid(format!(
                "{}: the truth corpus has no takes",
                truth.dir.display()
            )));
        }
        Ok(Truth {
            source: format!("the takes of {}", truth.dir.display()),
            synthetic: truth.manifest.synthetic,
            takes,
        })
    }
}
