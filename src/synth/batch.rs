//! Many syntheses across cores from a jobs file (`facepem-synth-jobs`),
//! optionally one share of it ([`Shard`]) so several machines split a study.
//!
//! ```json
//! {"format": "facepem-synth-jobs", "version": 1, "jobs": [
//!   {"text": "We will meet again at noon.", "emotion": "happy", "out": "a.html", "report": "a.json"},
//!   {"transcript": "b.TextGrid", "emotion": "0:sad,1.5:angry", "emotion_cost": "label", "out": "b.c3d"}
//! ]}
//! ```
//! Paths are relative to the jobs file; `emotion_cost` defaults to the caller's.
//!
//! ```
//! use facepem::synth::batch::Shard;
//! let s: Shard = "2/3".parse().unwrap();
//! assert_eq!((0..7).filter(|&i| s.keeps(i)).collect::<Vec<_>>(), [1, 4]);
//! assert!("4/3".parse::<Shard>().is_err() && "0/3".parse::<Shard>().is_err());
//! ```

use super::cost::CostRule;
use super::job::{JobInput, KeySpec, PreparedJob, Say, SynthJob, Synthesizer};
use crate::error::{Error, Result, read_versioned_json};
use crate::output::file_identity;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub const JOBS_FORMAT: &str = "facepem-synth-jobs";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    text: Option<String>,
    transcript: Option<PathBuf>,
    emotion: String,
    emotion_cost: Option<String>,
    out: PathBuf,
    report: Option<PathBuf>,
    audio: Option<PathBuf>,
    #[serde(default)]
    key_shapes: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JobsFile {
    #[allow(dead_code)] // checked by read_versioned_json
    format: String,
    #[allow(dead_code)]
    version: u64,
    jobs: Vec<Entry>,
}

/// A job of a jobs file: its number (from 1), its clip, and the job or why it is not one.
#[derive(Debug)]
pub struct BatchJob {
    pub number: usize,
    pub out: PathBuf,
    pub job: Result<SynthJob>,
}

/// Reads a jobs file. The file itself must be sound (format, one of `text`
/// and `transcript` per job, no two jobs writing one file); each job's own
/// problems are kept with it, so all of them can be named at once.
pub fn read_jobs(path: &Path, default_cost: CostRule) -> Result<Vec<BatchJob>> {
    let file: JobsFile = read_versioned_json(path, JOBS_FORMAT, 1)?;
    let base = path.parent().unwrap_or(Path::new(""));
    let jobs = file
        .jobs
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            let say = match (e.text.clone(), e.transcript.clone()) {
                (Some(t), None) => Say::Text(t),
                (None, Some(p)) => Say::Transcript(p),
                _ => {
                    return Err(Error::invalid(format!(
                        "{}: job {}: give exactly one of \"text\" and \"transcript\"",
                        path.display(),
                        i + 1
                    )));
                }
            };
            Ok(BatchJob {
                number: i + 1,
                out: base.join(&e.out),
                job: entry_job(e, say, base, default_cost),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    distinct_outputs(path, &jobs)?;
    Ok(jobs)
}

fn entry_job(e: Entry, say: Say, base: &Path, default_cost: CostRule) -> Result<SynthJob> {
    let cost = match e.emotion_cost.as_deref() {
        None => default_cost,
        Some(name) => CostRule::from_name(name).ok_or_else(|| {
            Error::setting(
                "emotion_cost",
                format!("'{name}': expected label or facepem"),
            )
        })?,
    };
    let input = JobInput {
        say,
        emotion: e.emotion.parse()?,
        audio: e.audio,
        key_shapes: e
            .key_shapes
            .iter()
            .map(|k| k.parse::<KeySpec>())
            .collect::<Result<_>>()?,
    }
    .relative_to(base);
    SynthJob::new(
        input,
        cost,
        base.join(e.out),
        e.report.map(|r| base.join(r)),
    )
}

/// Two jobs writing one file would race; refuse them.
fn distinct_outputs(path: &Path, jobs: &[BatchJob]) -> Result<()> {
    let mut seen = std::collections::HashMap::new();
    for j in jobs {
        let report = j.job.as_ref().ok().and_then(|j| j.report());
        for p in std::iter::once(j.out.as_path()).chain(report) {
            if let Some(first) = seen.insert(file_identity(p), j.number) {
                return Err(Error::invalid(format!(
                    "{}: jobs {first} and {} both write {}",
                    path.display(),
                    j.number,
                    p.display()
                )));
            }
        }
    }
    Ok(())
}

/// Share `k` (from 1) of `n`: jobs `k`, `k + n`, … counting from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    k: usize,
    n: usize,
}

impl std::str::FromStr for Shard {
    type Err = Error;

    /// `K/N` with 1 ≤ K ≤ N.
    fn from_str(s: &str) -> Result<Shard> {
        let parsed = s
            .split_once('/')
            .and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)));
        match parsed {
            Some((k, n)) if (1..=n).contains(&k) => Ok(Shard { k, n }),
            _ => Err(Error::setting(
                "shard",
                format!("'{s}': expected K/N with 1 ≤ K ≤ N, e.g. 2/8"),
            )),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    /// K: which share, from 1.
    pub fn index(&self) -> usize {
        self.k
    }

    /// N: how many shares.
    pub fn count(&self) -> usize {
        self.n
    }

    /// Whether job `index` (from 0) is in this share.
    pub fn keeps(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
}

/// A job that cannot run or did not finish.
#[derive(Debug)]
pub struct JobFailure {
    pub number: usize,
    pub out: PathBuf,
    pub error: Error,
}

/// One job finished, as progress: `done` of `total` are.
#[derive(Debug, Clone, Copy)]
pub struct JobDone<'a> {
    pub done: usize,
    pub total: usize,
    pub number: usize,
    pub out: &'a Path,
    pub ok: bool,
}

/// How one job of a batch went.
#[derive(Debug, Serialize)]
pub struct JobResult {
    pub job: usize,
    pub out: PathBuf,
    pub ok: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_score: Option<f64>,
    /// Whether a failure was the input's fault (else facepem's).
    #[serde(skip)]
    pub bad_input: bool,
}

/// What a batch wrote.
#[derive(Debug, Serialize)]
pub struct BatchReport {
    pub failed: usize,
    pub jobs: usize,
    pub results: Vec<JobResult>,
    pub synthetic: bool,
}

/// Why a batch did not run: the jobs that are not valid, of `total`.
#[derive(Debug)]
pub struct InvalidJobs {
    pub total: usize,
    pub invalid: Vec<JobFailure>,
}

impl Synthesizer<'_> {
    /// Runs the jobs of `shard` (all when `None`) in parallel. Every job is
    /// first read and checked (its paths, transcript or text, emotion, key
    /// shapes, audio); if any is not valid, none runs. A job that then fails
    /// does not stop the others. `progress` hears of each job as it ends,
    /// in order of `done`.
    pub fn run_batch(
        &self,
        jobs: Vec<BatchJob>,
        shard: Option<Shard>,
        progress: &(dyn Fn(JobDone) + Sync),
    ) -> std::result::Result<BatchReport, InvalidJobs> {
        let mine: Vec<BatchJob> = jobs
            .into_iter()
            .filter(|j| shard.is_none_or(|s| s.keeps(j.number - 1)))
            .collect();
        let prepared: Vec<Result<PreparedJob>> = mine
            .par_iter()
            .map(|j| match &j.job {
                Ok(job) => self.prepare(job.input()),
                Err(e) => Err(Error::invalid(e.to_string())),
            })
            .collect();
        let total = mine.len();
        let invalid: Vec<JobFailure> = mine
            .iter()
            .zip(&prepared)
            .filter_map(|(j, p)| {
                let error = match (&j.job, p) {
                    (Err(e), _) => Error::invalid(e.to_string()),
                    (_, Err(e)) => Error::invalid(e.to_string()),
                    _ => return None,
                };
                Some(JobFailure {
                    number: j.number,
                    out: j.out.clone(),
                    error,
                })
            })
            .collect();
        if !invalid.is_empty() {
            return Err(InvalidJobs { total, invalid });
        }
        let runs: Vec<(&SynthJob, PreparedJob)> = mine
            .iter()
            .filter_map(|j| j.job.as_ref().ok())
            .zip(prepared.into_iter().filter_map(|p| p.ok()))
            .collect();
        // Counted and reported under one lock, so `done` never goes backwards.
        let done = Mutex::new(0usize);
        let results: Vec<JobResult> = mine
            .par_iter()
            .zip(&runs)
            .map(|(j, (job, p))| {
                let r = self
                    .synthesize(p, job.cost())
                    .and_then(|s| self.write(job, p, &s).map(|()| s));
                {
                    let mut n = done.lock().unwrap_or_else(|e| e.into_inner());
                    *n += 1;
                    progress(JobDone {
                        done: *n,
                        total,
                        number: j.number,
                        out: &j.out,
                        ok: r.is_ok(),
                    });
                }
                JobResult {
                    job: j.number,
                    out: j.out.clone(),
                    ok: r.is_ok(),
                    target_score: r.as_ref().ok().and_then(|s| s.report.target_score),
                    bad_input: r.as_ref().err().is_some_and(Error::is_bad_input),
                    error: r.err().map(|e| e.to_string()),
                }
            })
            .collect();
        Ok(BatchReport {
            failed: results.iter().filter(|r| !r.ok).count(),
            jobs: results.len(),
            results,
            synthetic: true,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_jobs_without_overlap() {
        let shards: Vec<Shard> = (1..=3).map(|k| format!("{k}/3").parse().unwrap()).collect();
        for i in 0..10 {
            assert_eq!(shards.iter().filter(|s| s.keeps(i)).count(), 1, "job {i}");
        }
        assert!(shards[0].keeps(0) && shards[0].keeps(3) && !shards[0].keeps(1));
        assert_eq!(" 1 / 1 ".parse::<Shard>().unwrap().to_string(), "1/1");
        for bad in ["", "1", "1/0", "0/0", "2/1", "a/2", "1/b", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.to_string().starts_with("shard '"), "{bad}: {e}");
        }
    }

    fn write_jobs(dir: &Path, jobs: serde_json::Value) -> PathBuf {
        let p = dir.join("jobs.json");
        let v = serde_json::json!({"format": JOBS_FORMAT, "version": 1, "jobs": jobs});
        std::fs::write(&p, v.to_string()).unwrap();
        p
    }

    #[test]
    fn jobs_take_paths_from_their_file_and_keep_their_own_faults() {
        let dir = tempfile::tempdir().unwrap();
        let p = write_jobs(
            dir.path(),
            serde_json::json!([
                {"transcript": "t.TextGrid", "emotion": "sad", "out": "a.c3d",
                 "report": "a.json", "audio": "a.wav", "key_shapes": ["0.5:k.c3d:3"]},
                {"text": "Hi.", "emotion": "joy", "out": "b.c3d"},
                {"text": "Hi.", "emotion": "happy", "emotion_cost": "eq9", "out": "c.c3d"},
                {"text": "Hi.", "emotion": "happy", "emotion_cost": "label", "out": "d.xyz"},
            ]),
        );
        let jobs = read_jobs(&p, CostRule::Facepem).unwrap();
        assert_eq!(
            jobs.iter().map(|j| j.number).collect::<Vec<_>>(),
            [1, 2, 3, 4]
        );
        let a = jobs[0].job.as_ref().unwrap();
        let d = dir.path();
        assert_eq!(a.input().say, Say::Transcript(d.join("t.TextGrid")));
        assert_eq!(a.input().audio.as_deref(), Some(d.join("a.wav").as_path()));
        assert_eq!(a.input().key_shapes[0].file, d.join("k.c3d"));
        assert_eq!(a.input().key_shapes[0].frame, 3);
        assert_eq!(
            (a.out(), a.report()),
            (d.join("a.c3d").as_path(), Some(d.join("a.json").as_path()))
        );
        assert_eq!(a.cost(), CostRule::Facepem);
        let err = |i: usize| jobs[i].job.as_ref().unwrap_err().to_string();
        assert!(err(1).contains("'joy'"), "{}", err(1));
        assert!(err(2).contains("emotion_cost 'eq9'"), "{}", err(2));
        assert!(err(3).contains("d.xyz"), "{}", err(3));
        assert_eq!(jobs[3].out, d.join("d.xyz"));
    }

    #[test]
    fn a_jobs_file_that_is_unsound_is_refused_whole() {
        let dir = tempfile::tempdir().unwrap();
        for (jobs, needle) in [
            (
                serde_json::json!([{"emotion": "sad", "out": "a.c3d"}]),
                "job 1: give exactly one",
            ),
            (
                serde_json::json!([{"text": "A.", "transcript": "t.lab", "emotion": "sad", "out": "a.c3d"}]),
                "give exactly one",
            ),
            (
                serde_json::json!([
                    {"text": "A.", "emotion": "sad", "out": "a.c3d", "report": "r.json"},
                    {"text": "B.", "emotion": "sad", "out": "r.json"}]),
                "jobs 1 and 2 both write",
            ),
            (
                serde_json::json!([{"text": "A.", "emotion": "sad", "out": "a.c3d", "speed": 2}]),
                "speed",
            ),
        ] {
            let p = write_jobs(dir.path(), jobs);
            let e = read_jobs(&p, CostRule::Label).unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }
}
