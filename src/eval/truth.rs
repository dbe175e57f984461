//! Ground truth for [`super::evaluate`]: recorded (or generator-rendered)
//! takes of sentences the motion database never saw, normalised as FacePEM
//! normalises, with their alignments.
//!
//! For the virtual-actor corpus the truth is what the generator renders for
//! the passages of the script that the corpus left out, for the same actors
//! and seed — exactly the takes `facepem corpus generate` with every passage
//! would make. For a recorded corpus it is a folder of held-out takes of the
//! same actors in the same form ([`Truth::from_corpus`]).

use crate::corpus::script::{self, Passage};
use crate::corpus::{self, Corpus, CorpusConfig, TakeEntry};
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::phoneme::Alignment;
use crate::take::{Emotion, Take};
use rayon::prelude::*;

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

impl TruthTake {
    /// `raw`, the take of manifest entry `e`, normalised by `model`.
    fn of(raw: &Take, e: TakeEntry, model: &FacePem) -> Result<TruthTake> {
        let alignment = raw.alignment.clone().ok_or_else(|| {
            Error::invalid(format!("{}: the take has no phoneme alignment", e.id))
        })?;
        let emotion = e.emotion.ok_or_else(|| {
            Error::invalid(format!(
                "{}: a take of neutral speech has no intended emotion to evaluate against",
                e.id
            ))
        })?;
        let t = model.normalise(raw, &e.id)?;
        Ok(TruthTake {
            id: e.id,
            actor: e.actor,
            sentence: e.sentence,
            text: e.text,
            emotion,
            positions: t.positions().to_vec(),
            alignment,
        })
    }
}

/// The ground truth of an evaluation, read (or rendered) one passage at a
/// time: a passage's takes are compared with each other (the other
/// speakers), never with another passage's, and every take at once would
/// not fit in memory at scale.
pub struct Truth {
    /// Where it came from, for the report.
    pub source: String,
    pub synthetic: bool,
    /// How many takes.
    pub takes: usize,
    /// Each passage, in the order the takes first name it.
    pub passages: Vec<Passage>,
    origin: Origin,
}

enum Origin {
    /// The generator with every passage, of which these are kept.
    Generator(CorpusConfig),
    /// A corpus folder's takes.
    Folder(Box<Corpus>),
}

impl Truth {
    /// The generator's takes of every passage of the script that `corpus`
    /// (a virtual-actor corpus) did not record.
    pub fn held_out(corpus: &Corpus) -> Result<Truth> {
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
            // The takes do not depend on the panel of raters.
            ..CorpusConfig::default()
        };
        config.check()?;
        let passages: Vec<Passage> = script::passages(config.sentences)?
            .into_iter()
            .filter(|p| !recorded.contains(&p.id.as_str()))
            .collect();
        if passages.is_empty() {
            return Err(Error::invalid(
                "the corpus holds every passage of the script: none is left to test on",
            ));
        }
        let ids: Vec<&str> = passages.iter().map(|p| p.id.as_str()).collect();
        Ok(Truth {
            source: format!(
                "the virtual-actor generator (seed {}), passages {} for its {} actors in every emotion",
                seed,
                ids.join(", "),
                m.actors.len()
            ),
            synthetic: true,
            // The generator has every actor read every passage in every emotion.
            takes: config.actors * passages.len() * Emotion::ALL.len(),
            passages,
            origin: Origin::Generator(config),
        })
    }

    /// Held-out takes from a corpus folder of the same form.
    pub fn from_corpus(truth: &Corpus) -> Result<Truth> {
        let takes = &truth.manifest.takes;
        if takes.is_empty() {
            return Err(Error::invalid(format!(
                "{}: the truth corpus has no takes",
                truth.dir.display()
            )));
        }
        let mut passages: Vec<Passage> = Vec::new();
        for e in takes {
            if !passages.iter().any(|p| p.id == e.sentence) {
                passages.push(Passage {
                    id: e.sentence.clone(),
                    text: e.text.clone(),
                });
            }
        }
        Ok(Truth {
            source: format!("the takes of {}", truth.dir.display()),
            synthetic: truth.manifest.synthetic,
            takes: takes.len(),
            passages,
            origin: Origin::Folder(Box::new(truth.clone())),
        })
    }

    /// The takes of passage `id`, normalised by `model`, each with the key
    /// that orders all the truth's takes (its place in the generator's or the
    /// folder's manifest). A take that fails is the first in that order.
    pub fn passage(&self, id: &str, model: &FacePem) -> Result<Vec<(usize, TruthTake)>> {
        if !self.passages.iter().any(|p| p.id == id) {
            return Ok(Vec::new());
        }
        match &self.origin {
            Origin::Generator(config) => corpus::render_each(
                config,
                &|p| p.id == id,
                &|r| Ok((r.index, TruthTake::of(&r.generated.take, r.entry, model)?)),
                &|_, _| {},
            ),
            Origin::Folder(corpus) => {
                let of: Vec<(usize, &TakeEntry)> = corpus
                    .manifest
                    .takes
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| e.sentence == id)
                    .collect();
                of.into_par_iter()
                    .map(|(k, e)| Ok((k, TruthTake::of(&corpus.take(e)?, e.clone(), model)?)))
                    // Every result in order, so that the error is the first take's.
                    .collect::<Vec<_>>()
                    .into_iter()
                    .collect()
            }
        }
    }

    /// The text of every take, each once.
    pub fn texts(&self) -> Vec<String> {
        let mut texts: Vec<String> = match &self.origin {
            Origin::Generator(_) => self.passages.iter().map(|p| p.text.clone()).collect(),
            Origin::Folder(c) => c.manifest.takes.iter().map(|t| t.text.clone()).collect(),
        };
        texts.sort_unstable();
        texts.dedup();
        texts
    }
}
