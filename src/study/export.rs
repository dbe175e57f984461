//! `facepem study export`: every clip of a [`Plan`] made and rendered as a
//! blind stimulus, with each participant's counterbalanced order.
//!
//! The study folder holds
//! - `study.json` (`facepem-study` 1): the blind clip ids, the participant
//!   codes and each one's viewing order ([`order`](super::order)), the plan's
//!   checksum and the shard it was made by;
//! - `stimuli/ID.json`: what the rating page plays — the face's markers and
//!   audio, no title, label or phonemes ([`crate::view::stimulus_data`]);
//! - `key.json` (`facepem-study-key` 1): what each blind id stands for,
//!   private: the rating server never serves it;
//! - `clips/ID.EXT`, when asked for ([`ExportOptions::clips`]): each clip in
//!   other formats (glTF, ARKit curves, C3D, …) for a lab's own player, as
//!   blind as the stimuli (no actor, sentence, text or emotion; the audio
//!   beside the formats that cannot hold it).
//!
//! The folder is written beside its destination and renamed into place when
//! complete, so a failed or interrupted export leaves nothing behind. Same
//! plan and seed → the same bytes, on any number of threads.

use super::analysis::{KEY_FORMAT, KEY_VERSION, KeyClip, StudyKey};
use super::order::{blind_ids, orders, participant_codes};
use super::plan::{Condition, Item, Plan, PlannedClip};
use crate::edit::Editor;
use crate::edit::ops::OpList;
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::output::Temporary;
use crate::synth::job::{JobInput, Say, Synthesizer, write_json};
use crate::synth::target::EmotionTrack;
use crate::take::Take;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

pub use crate::synth::batch::Shard;

pub const STUDY_FORMAT: &str = "facepem-study";
pub const STUDY_VERSION: u64 = 1;
pub const KEY_FILE: &str = "key.json";
pub const STUDY_FILE: &str = "study.json";
pub const STIMULI_DIR: &str = "stimuli";
pub const CLIPS_DIR: &str = "clips";

/// How to export.
#[derive(Debug, Clone, Default)]
pub struct ExportOptions {
    /// Render only this share of the clips.
    pub shard: Option<Shard>,
    /// Also write each clip in these formats, into `clips/`.
    pub clips: Vec<crate::clip::ClipFormat>,
}

/// The public part of a study: who sees which blind clips in which order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    pub format: String,
    pub version: u64,
    /// xxh3 of the plan file, so shards of different plans are not merged.
    pub plan: String,
    pub seed: u64,
    /// The shard that wrote this folder (`K/N`), `None` for a whole export.
    pub shard: Option<String>,
    pub clips: Vec<String>,
    pub participants: Vec<Participant>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Participant {
    pub code: String,
    /// Blind clip ids in viewing order.
    pub order: Vec<String>,
}

impl Study {
    pub fn load(dir: &Path) -> Result<Study> {
        crate::error::read_versioned_json(&dir.join(STUDY_FILE), STUDY_FORMAT, STUDY_VERSION)
    }

    pub fn participant(&self, code: &str) -> Option<&Participant> {
        self.participants.iter().find(|p| p.code == code)
    }
}

/// Writes `take` as `dir/ID.EXT` in each of `formats`, blind: without the
/// metadata that would name its condition, its gaps filled.
fn write_clips(
    take: &Take,
    audio: Option<&[u8]>,
    formats: &[crate::clip::ClipFormat],
    dir: &Path,
    id: &str,
) -> Result<()> {
    if formats.is_empty() {
        return Ok(());
    }
    let mut blind = take.clone();
    blind.meta = crate::TakeMeta {
        synthetic: take.meta.synthetic,
        ..Default::default()
    };
    // A recorded take's dropouts, filled as `facepem preprocess` fills them
    // (glTF and the curves cannot hold a gap; the page draws around one).
    if blind.n_missing() > 0 {
        crate::preprocess::fill_gaps(&mut blind, &Default::default(), id)?;
    }
    for &f in formats {
        let name = format!("{id}.{}", f.extension());
        let opts = crate::clip::ClipOptions {
            audio_wav: audio.filter(|_| f.plays_audio()).map(<[u8]>::to_vec),
            ..Default::default()
        };
        let path = dir.join(&name);
        let bytes = f.to_bytes(&blind, &name, &opts)?;
        std::fs::write(&path, bytes).map_err(|e| Error::io(&path, e))?;
        if let (Some(a), true) = (audio, f.audio_beside()) {
            let wav = dir.join(format!("{id}.wav"));
            std::fs::write(&wav, a).map_err(|e| Error::io(&wav, e))?;
        }
    }
    Ok(())
}

/// What makes the clips: the synthesiser (for `label` and `facepem`
/// conditions) and the model the editor's cue reads with.
pub struct Makers<'a> {
    pub synth: Option<&'a Synthesizer<'a>>,
    pub model: Arc<FacePem>,
}

/// What an export wrote.
#[derive(Debug, Clone, Serialize)]
pub struct ExportReport {
    pub dir: PathBuf,
    pub clips: usize,
    /// Clips this export rendered (all, or its shard's share).
    pub rendered: usize,
    pub participants: usize,
    pub shard: Option<String>,
}

/// Exports the study of `plan` into the new folder `out`. `progress(done, total)` after each clip.
pub fn export(
    plan: &Plan,
    makers: &Makers,
    out: &Path,
    opts: &ExportOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ExportReport> {
    let shard = opts.shard;
    if out.exists() {
        return Err(Error::setting(
            "out",
            format!(
                "{} already exists: a study folder is written once (choose a new one)",
                out.display()
            ),
        ));
    }
    let planned = plan.clips();
    if makers.synth.is_none()
        && planned
            .iter()
            .any(|c| matches!(condition(plan, c), Condition::Synth(_)))
    {
        return Err(Error::Internal(
            "the plan synthesises clips but no synthesiser was given".into(),
        ));
    }
    let ids = blind_ids(plan.seed, planned.len());
    let (key, study) = key_and_study(plan, &planned, &ids, shard);
    let mine: Vec<usize> = (0..planned.len())
        .filter(|&i| shard.is_none_or(|s| s.keeps(i)))
        .collect();
    let tmp = Temporary::new(crate::output::temp_path(out)?);
    let stimuli = tmp.path().join(STIMULI_DIR);
    std::fs::create_dir_all(&stimuli).map_err(|e| Error::io(&stimuli, e))?;
    let clips = tmp.path().join(CLIPS_DIR);
    if !opts.clips.is_empty() {
        std::fs::create_dir_all(&clips).map_err(|e| Error::io(&clips, e))?;
    }
    let done = AtomicUsize::new(0);
    mine.par_iter()
        .map(|&i| {
            let (take, audio) = make(plan, &planned[i], makers)?;
            write_clips(&take, audio.as_deref(), &opts.clips, &clips, &ids[i])?;
            let json = crate::view::stimulus_data(&take, audio)?;
            let path = stimuli.join(format!("{}.json", ids[i]));
            std::fs::write(&path, json).map_err(|e| Error::io(&path, e))?;
            progress(done.fetch_add(1, Ordering::SeqCst) + 1, mine.len());
            Ok(())
        })
        .collect::<Result<Vec<_>>>()?;
    write_json(&tmp.path().join(KEY_FILE), &key)?;
    write_json(&tmp.path().join(STUDY_FILE), &study)?;
    tmp.commit(out)?;
    Ok(ExportReport {
        dir: out.to_path_buf(),
        clips: planned.len(),
        rendered: mine.len(),
        participants: plan.participants,
        shard: study.shard,
    })
}

fn condition<'a>(plan: &'a Plan, c: &PlannedClip) -> &'a Condition {
    &plan.items[c.item].conditions[c.condition]
}

/// The private key and the public study.
fn key_and_study(
    plan: &Plan,
    planned: &[PlannedClip],
    ids: &[String],
    shard: Option<Shard>,
) -> (StudyKey, Study) {
    let clips = planned
        .iter()
        .zip(ids)
        .map(|(c, id)| {
            let item = &plan.items[c.item];
            KeyClip {
                clip: id.clone(),
                application: item.application.clone(),
                condition: condition(plan, c).name().to_string(),
                emotion: c.emotion,
                source: source(item, condition(plan, c)),
            }
        })
        .collect();
    // The clips compared with each other: one item, one target emotion.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, c) in planned.iter().enumerate() {
        match groups.last_mut() {
            Some(g) if planned[g[0]].item == c.item && planned[g[0]].emotion == c.emotion => {
                g.push(i)
            }
            _ => groups.push(vec![i]),
        }
    }
    let codes = participant_codes(plan.seed, plan.participants);
    let participants = orders(plan.seed, &groups, plan.participants)
        .into_iter()
        .zip(codes)
        .map(|(order, code)| Participant {
            code,
            order: order.into_iter().map(|i| ids[i].clone()).collect(),
        })
        .collect();
    let key = StudyKey {
        format: KEY_FORMAT.into(),
        version: KEY_VERSION,
        clips,
    };
    let study = Study {
        format: STUDY_FORMAT.into(),
        version: STUDY_VERSION,
        plan: plan.checksum.clone(),
        seed: plan.seed,
        shard: shard.map(|s| s.to_string()),
        clips: ids.to_vec(),
        participants,
    };
    (key, study)
}

/// What a clip was made from, as the key says it.
fn source(item: &Item, c: &Condition) -> String {
    let path = |p: &Option<PathBuf>| p.as_ref().map(|p| p.display().to_string());
    match c {
        Condition::Synth(_) => item
            .text
            .clone()
            .or_else(|| path(&item.transcript))
            .unwrap_or_default(),
        Condition::Recorded => path(&item.take).unwrap_or_default(),
        Condition::Edited { ops, .. } => format!(
            "{} edited by {}",
            path(&item.take).unwrap_or_default(),
            ops.display()
        ),
    }
}

/// Makes one clip: its markers and the audio to play with them.
fn make(plan: &Plan, c: &PlannedClip, makers: &Makers) -> Result<(Take, Option<Vec<u8>>)> {
    let item = &plan.items[c.item];
    let read = |p: &Path| crate::mocap::read_take(p, None, &Default::default());
    match condition(plan, c) {
        Condition::Synth(rule) => {
            let synth = makers
                .synth
                .ok_or_else(|| Error::Internal("no synthesiser".into()))?;
            let say = match (&item.text, &item.transcript) {
                (Some(t), _) => Say::Text(t.clone()),
                (None, Some(p)) => Say::Transcript(p.clone()),
                (None, None) => return Err(Error::Internal("nothing to say".into())),
            };
            let input = JobInput {
                say,
                emotion: EmotionTrack::constant(c.emotion),
                audio: item.audio.clone(),
                key_shapes: Vec::new(),
            };
            let prepared = synth.prepare(&input)?;
            let syn = synth.synthesize(&prepared, *rule)?;
            let audio = item
                .audio
                .as_deref()
                .map(|p| crate::input::read_limited(p, crate::input::MAX_DATA_BYTES))
                .transpose()?;
            Ok((syn.take, audio))
        }
        Condition::Recorded => Ok((read(take_path(item)?)?, None)),
        Condition::Edited { ops, .. } => {
            let path = take_path(item)?;
            let ops = OpList::load(ops)?;
            let neutral = item.neutral.as_deref().map(read).transpose()?;
            let mut editor = Editor::new(
                makers.model.clone(),
                read(path)?,
                neutral.as_ref(),
                &path.display().to_string(),
            )?;
            editor.apply_all(&ops.ops)?;
            Ok((editor.edited_take(), None))
        }
    }
}

fn take_path(item: &Item) -> Result<&Path> {
    item.take
        .as_deref()
        .ok_or_else(|| Error::Internal("no take".into()))
}

/// Joins the folders of an export's shards into `out`: they must be the
/// shards `1/N` … `N/N` of one plan, each once.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<ExportReport> {
    if out.exists() {
        return Err(Error::setting(
            "out",
            format!("{} already exists", out.display()),
        ));
    }
    let studies = shards
        .iter()
        .map(|d| Study::load(d))
        .collect::<Result<Vec<_>>>()?;
    let first = studies
        .first()
        .ok_or_else(|| Error::invalid("study merge: no shard folders given"))?;
    let whole = |s: &Study| Study {
        shard: None,
        ..s.clone()
    };
    let mut seen = Vec::new();
    for (s, d) in studies.iter().zip(shards) {
        if whole(s) != whole(first) {
            return Err(Error::invalid(format!(
                "{}: not a shard of the same plan and seed as {}",
                d.display(),
                shards[0].display()
            )));
        }
        let shard: Shard = s
            .shard
            .as_deref()
            .ok_or_else(|| Error::invalid(format!("{}: a whole export, not a shard", d.display())))?
            .parse()?;
        seen.push(shard);
    }
    let n = seen[0].count();
    let mut ks: Vec<usize> = seen.iter().map(|s| s.index()).collect();
    ks.sort_unstable();
    if seen.iter().any(|s| s.count() != n) || ks != (1..=n).collect::<Vec<_>>() {
        let given: Vec<String> = seen.iter().map(|s| s.to_string()).collect();
        return Err(Error::invalid(format!(
            "study merge needs shards 1/{n} to {n}/{n}, each once; given {}",
            given.join(", ")
        )));
    }
    let key = std::fs::read(shards[0].join(KEY_FILE)).map_err(|e| Error::io(&shards[0], e))?;
    for d in &shards[1..] {
        if std::fs::read(d.join(KEY_FILE)).ok().as_ref() != Some(&key) {
            return Err(Error::invalid(format!(
                "{}: its key differs from {}'s",
                d.display(),
                shards[0].display()
            )));
        }
    }
    let tmp = Temporary::new(crate::output::temp_path(out)?);
    let stimuli = tmp.path().join(STIMULI_DIR);
    std::fs::create_dir_all(&stimuli).map_err(|e| Error::io(&stimuli, e))?;
    for (d, s) in shards.iter().zip(&seen) {
        for (_, id) in first.clips.iter().enumerate().filter(|(i, _)| s.keeps(*i)) {
            let from = d.join(STIMULI_DIR).join(format!("{id}.json"));
            let to = stimuli.join(format!("{id}.json"));
            std::fs::copy(&from, &to).map_err(|e| Error::io(&from, e))?;
        }
        copy_clips(&d.join(CLIPS_DIR), &tmp.path().join(CLIPS_DIR))?;
    }
    let key_path = tmp.path().join(KEY_FILE);
    std::fs::write(&key_path, &key).map_err(|e| Error::io(&key_path, e))?;
    write_json(&tmp.path().join(STUDY_FILE), &whole(first))?;
    tmp.commit(out)?;
    Ok(ExportReport {
        dir: out.to_path_buf(),
        clips: first.clips.len(),
        rendered: first.clips.len(),
        participants: first.participants.len(),
        shard: None,
    })
}

/// Copies a shard's `clips/` (when it has one) into the merged study's.
fn copy_clips(from: &Path, to: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(from) else {
        return Ok(());
    };
    std::fs::create_dir_all(to).map_err(|e| Error::io(to, e))?;
    for e in entries {
        let e = e.map_err(|e| Error::io(from, e))?;
        let dest = to.join(e.file_name());
        std::fs::copy(e.path(), &dest).map_err(|err| Error::io(&e.path(), err))?;
    }
    Ok(())
}
