//! `facepem synth --batch JOBS.json [--shard K/N]`: the library's batch
//! ([`facepem::synth::batch`]) with a progress bar or NDJSON progress on
//! stderr and its failures named one per line.

use facepem::error::{Error, Result};
use facepem::synth::batch::{BatchJob, JobDone, Shard};
use facepem::synth::job::Synthesizer;
use std::io::IsTerminal;

/// How a batch shows its progress on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// A bar on a terminal, nothing otherwise.
    Auto,
    Bar,
    /// One JSON object per finished job.
    Json,
    None,
}

impl ProgressMode {
    fn resolved(self) -> ProgressMode {
        match self {
            ProgressMode::Auto if std::io::stderr().is_terminal() => ProgressMode::Bar,
            ProgressMode::Auto => ProgressMode::None,
            m => m,
        }
    }

    fn show(self, d: JobDone) {
        match self {
            ProgressMode::Bar => {
                let w = 30;
                let filled = w * d.done / d.total.max(1);
                eprint!(
                    "\r[{}{}] {}/{}",
                    "#".repeat(filled),
                    " ".repeat(w - filled),
                    d.done,
                    d.total
                );
                if d.done == d.total {
                    eprintln!();
                }
            }
            ProgressMode::Json => eprintln!(
                "{}",
                serde_json::json!({"done": d.done, "total": d.total, "job": d.number, "out": d.out, "ok": d.ok})
            ),
            ProgressMode::Auto | ProgressMode::None => {}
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
    let progress = progress.resolved();
    let report = match synth.run_batch(jobs, shard, &|d| progress.show(d)) {
        Ok(r) => r,
        Err(bad) => {
            for f in &bad.invalid {
                eprintln!(
                    "facepem: job {} ({}): {}",
                    f.number,
                    f.out.display(),
                    f.error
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
            r.error.as_deref().unwrap_or("")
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
