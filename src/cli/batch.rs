//! `facepem synth --batch JOBS.json [--shard K/N]`: the library's batch
//! ([`facepem::synth::batch`]) with a progress bar or NDJSON progress on
//! stderr and its failures named one per line.

use facepem::error::{Error, Result};
use facepem::synth::batch::{BatchJob, JobDone, Shard};
use facepem::synth::job::Synthesizer;

/// How a batch shows its progress on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// A bar on a terminal, nothing otherwise.
    Auto,
    /// The same (kept for scripts that name it).
    Bar,
    /// One JSON object per finished job.
    Json,
    None,
}

impl ProgressMode {
    /// What to call for each finished job.
    fn reporter(self) -> Box<dyn Fn(JobDone) + Sync> {
        match self {
            ProgressMode::Auto | ProgressMode::Bar => {
                let bar = super::progress::bar("synthesising", 0);
                Box::new(move |d: JobDone| {
                    bar.set_length(d.total as u64);
                    bar.set_position(d.done as u64);
                    if d.done == d.total {
                        bar.finish_and_clear();
                    }
                })
            }
            ProgressMode::Json => Box::new(|d: JobDone| {
                eprintln!(
                    "{}",
                    serde_json::json!({"done": d.done, "total": d.total, "job": d.number, "out": d.out, "ok": d.ok})
                )
            }),
            ProgressMode::None => Box::new(|_| {}),
        }
    }
}

/// Runs a batch; names every invalid or failed job on its own line.
pub fn run(
    synth: &Synthesizer,
    jobs: Vec<BatchJob>,
    shard: Option<Shard>,
    progress: ProgressMode,
    json: bool,
) -> Result<()> {
    let show = progress.reporter();
    let report = match synth.run_batch(jobs, shard, &*show) {
        Ok(r) => r,
        Err(bad) => {
            for f in &bad.invalid {
                eprintln!(
                    "facepem: job {} ({}): {}",
                    f.number,
                    f.out.display(),
                    super::printable(&f.error.to_string())
                );
            }
            return Err(Error::invalid(format!(
                "{} of {} jobs are invalid (listed above); none was run",
                bad.invalid.len(),
                bad.total
            )));
        }
    };
    for r in report.results.iter().filter(|r| !r.ok) {
        eprintln!(
            "facepem: job {} ({}): {}",
            r.job,
            r.out.display(),
            super::printable(r.error.as_deref().unwrap_or(""))
        );
    }
    if json {
        super::print_json(&report)?;
    } else {
        println!(
            "{} of {} jobs written{}",
            report.jobs - report.failed,
            report.jobs,
            shard.map_or(String::new(), |s| format!(" (shard {s})"))
        );
    }
    if report.failed == 0 {
        return Ok(());
    }
    let msg = format!(
        "{} of {} jobs failed (listed above)",
        report.failed, report.jobs
    );
    // The first failure decides whose fault the batch's is.
    let bad_input = report
        .results
        .iter()
        .find(|r| !r.ok)
        .is_some_and(|r| r.bad_input);
    Err(if bad_input {
        Error::invalid(msg)
    } else {
        Error::Internal(msg)
    })
}
