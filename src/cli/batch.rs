//! `facepem synth --batch JOBS.json [--shard K/N]`: many syntheses across
//! cores, with a progress bar or NDJSON progress on stderr.
//!
//! ```json
//! {"format": "facepem-synth-jobs", "version": 1, "jobs": [
//!   {"text": "We will meet again at noon.", "emotion": "happy", "out": "a.html", "report": "a.json"},
//!   {"transcript": "b.TextGrid", "emotion": "0:sad,1.5:angry", "emotion_cost": "label", "out": "b.c3d"}
//! ]}
//! ```
//! Paths are relative to the jobs file; `emotion_cost` defaults to the flag's.

use super::synth::{Context, KeySpec, Prepared, check_out, check_writable, file_identity};
use facepem::error::{Error, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

#[derive(Debug, Clone)]
pub enum Say {
    Transcript(PathBuf),
    Text(String),
}

#[derive(Debug, Clone)]
pub struct JobInput {
    pub say: Say,
    pub emotion: String,
    pub audio: Option<PathBuf>,
    pub key_shapes: Vec<String>,
}

/// One synthesis.
#[derive(Debug, Clone)]
pub struct Job {
    pub input: JobInput,
    pub emotion_cost: String,
    pub out: PathBuf,
    pub report: Option<PathBuf>,
}

impl Job {
    /// The output and report paths can be written.
    pub fn check_paths(&self) -> Result<()> {
        check_out(&self.out)?;
        if let Some(r) = &self.report {
            check_writable("--report", r)?;
            if file_identity(r) == file_identity(&self.out) {
                return Err(Error::invalid(format!(
                    "--out and --report are the same file ({})",
                    r.display()
                )));
            }
        }
        Ok(())
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JobSpec {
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
    jobs: Vec<JobSpec>,
}

pub const JOBS_FORMAT: &str = "facepem-synth-jobs";

/// Reads and checks a jobs file; every job is validated before any runs.
pub fn read_jobs(path: &Path, default_cost: &str) -> Result<Vec<Job>> {
    let file: JobsFile = facepem::error::read_versioned_json(path, JOBS_FORMAT, 1)?;
    let base = path.parent().unwrap_or(Path::new(""));
    let rel = |p: &Path| base.join(p);
    file.jobs
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let bad = |m: &str| Error::invalid(format!("{}: job {}: {m}", path.display(), i + 1));
            let say = match (s.text, s.transcript) {
                (Some(t), None) => Say::Text(t),
                (None, Some(p)) => Say::Transcript(rel(&p)),
                _ => return Err(bad("give exactly one of \"text\" and \"transcript\"")),
            };
            let cost = s.emotion_cost.unwrap_or_else(|| default_cost.to_string());
            if !facepem::synth::cost::NAMES.contains(&cost.as_str()) {
                return Err(bad(&format!(
                    "unknown emotion_cost '{cost}' (label, facepem)"
                )));
            }
            let key_shapes = s
                .key_shapes
                .iter()
                .map(|k| {
                    let (time, file, frame) = KeySpec::parse(k)?;
                    Ok(KeySpec::format(time, &rel(&file), frame))
                })
                .collect::<Result<_>>()
                .map_err(|e| bad(&e.to_string()))?;
            let job = Job {
                input: JobInput {
                    say,
                    emotion: s.emotion,
                    audio: s.audio.as_deref().map(rel),
                    key_shapes,
                },
                emotion_cost: cost,
                out: rel(&s.out),
                report: s.report.as_deref().map(rel),
            };
            job.check_paths().map_err(|e| bad(&e.to_string()))?;
            Ok(job)
        })
        .collect::<Result<Vec<Job>>>()
        .and_then(|jobs| distinct_outputs(path, jobs))
}

/// Two jobs writing one file would race; refuse them.
fn distinct_outputs(path: &Path, jobs: Vec<Job>) -> Result<Vec<Job>> {
    let mut seen = std::collections::HashMap::new();
    for (i, j) in jobs.iter().enumerate() {
        for p in std::iter::once(&j.out).chain(&j.report) {
            if let Some(first) = seen.insert(file_identity(p), i) {
                return Err(Error::invalid(format!(
                    "{}: jobs {} and {} both write {}",
                    path.display(),
                    first + 1,
                    i + 1,
                    p.display()
                )));
            }
        }
    }
    Ok(jobs)
}

/// Share `k` (1-based) of `n`.
#[derive(Debug, Clone, Copy)]
pub struct Shard {
    k: usize,
    n: usize,
}

impl Shard {
    pub fn parse(s: &str) -> Result<Shard> {
        let parsed = s
            .split_once('/')
            .and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)));
        match parsed {
            Some((k, n)) if n >= 1 && (1..=n).contains(&k) => Ok(Shard { k, n }),
            _ => Err(Error::invalid(format!(
                "--shard '{s}': expected K/N with 1 ≤ K ≤ N, e.g. 2/8"
            ))),
        }
    }

    fn keeps(&self, job: usize) -> bool {
        job % self.n == self.k - 1
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProgressMode {
    Bar,
    Json,
    None,
}

impl ProgressMode {
    /// `auto` is a bar on a terminal and nothing otherwise.
    pub fn parse(s: &str) -> ProgressMode {
        match s {
            "bar" => ProgressMode::Bar,
            "json" => ProgressMode::Json,
            "none" => ProgressMode::None,
            _ if std::io::stderr().is_terminal() => ProgressMode::Bar,
            _ => ProgressMode::None,
        }
    }

    fn report(&self, done: usize, total: usize, job: usize, out: &Path, ok: bool) {
        match self {
            ProgressMode::Bar => {
                let w = 30;
                let filled = w * done / total.max(1);
                eprint!(
                    "\r[{}{}] {done}/{total}",
                    "#".repeat(filled),
                    " ".repeat(w - filled)
                );
                if done == total {
                    eprintln!();
                }
            }
            ProgressMode::Json => eprintln!(
                "{}",
                serde_json::json!({"done": done, "total": total, "job": job + 1, "out": out, "ok": ok})
            ),
            ProgressMode::None => {}
        }
    }
}

#[derive(Serialize)]
struct JobResult {
    job: usize,
    out: PathBuf,
    ok: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    target_score: Option<f64>,
}

/// Runs the jobs of this shard in parallel. Every job is first read and
/// checked (its transcript or text, emotion, key shapes, audio); if any is
/// bad, each bad one is named on one line and none runs. A job that then
/// fails does not stop the others; failures are listed at the end.
pub fn run(
    ctx: &Context,
    jobs: Vec<Job>,
    shard: Option<Shard>,
    progress: ProgressMode,
    json: bool,
) -> Result<()> {
    let mine: Vec<(usize, Job)> = jobs
        .into_iter()
        .enumerate()
        .filter(|(i, _)| shard.is_none_or(|s| s.keeps(*i)))
        .collect();
    let prepared: Vec<Result<Prepared>> = mine.par_iter().map(|(_, j)| ctx.prepare(j)).collect();
    let bad: Vec<(&(usize, Job), &Error)> = mine
        .iter()
        .zip(&prepared)
        .filter_map(|(m, p)| p.as_ref().err().map(|e| (m, e)))
        .collect();
    if !bad.is_empty() {
        for ((i, job), e) in &bad {
            eprintln!("facepem: job {} ({}): {e}", i + 1, job.out.display());
        }
        return Err(Error::invalid(format!(
            "{} of {} jobs are invalid (listed above); none was run",
            bad.len(),
            mine.len()
        )));
    }
    let prepared: Vec<Prepared> = prepared.into_iter().filter_map(|p| p.ok()).collect();
    // Counted and printed under one lock, so progress lines never go backwards.
    let done = Mutex::new(0usize);
    let results: Vec<(JobResult, Option<Error>)> = mine
        .par_iter()
        .zip(&prepared)
        .map(|((i, job), p)| {
            let r = ctx
                .synthesize(p, &job.emotion_cost)
                .and_then(|s| ctx.write(job, p, &s).map(|()| s));
            {
                let mut n = done.lock().unwrap_or_else(|e| e.into_inner());
                *n += 1;
                progress.report(*n, mine.len(), *i, &job.out, r.is_ok());
            }
            let (error, score) = match &r {
                Ok(s) => (None, Some(s.report.target_score)),
                Err(e) => (Some(e.to_string()), None),
            };
            let res = JobResult {
                job: i + 1,
                out: job.out.clone(),
                ok: r.is_ok(),
                error,
                target_score: score,
            };
            (res, r.err())
        })
        .collect();
    let failed = results.iter().filter(|r| !r.0.ok).count();
    for (r, _) in results.iter().filter(|r| !r.0.ok) {
        eprintln!(
            "facepem: job {} ({}): {}",
            r.job,
            r.out.display(),
            r.error.as_deref().unwrap_or("")
        );
    }
    let summary: Vec<&JobResult> = results.iter().map(|r| &r.0).collect();
    let summary_len = summary.len();
    if json {
        super::print_json(&serde_json::json!({
            "jobs": summary.len(), "failed": failed, "synthetic": true, "results": summary
        }))?;
    } else {
        println!(
            "{} of {} jobs written{}",
            summary.len() - failed,
            summary.len(),
            shard.map_or(String::new(), |s| format!(" (shard {}/{})", s.k, s.n))
        );
    }
    match results.into_iter().find_map(|r| r.1) {
        Some(e) => {
            let msg = format!("{failed} of {} jobs failed (listed above)", summary_len);
            Err(if e.is_bad_input() {
                Error::invalid(msg)
            } else {
                Error::Internal(msg)
            })
        }
        None => Ok(()),
    }
}
