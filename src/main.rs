//! The `facepem` command: parses flags, runs the library, prints one line per
//! error. Exit codes: 0 success, 1 internal failure, 2 bad input or usage.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Like other Unix tools, end quietly when the reader of our output goes away
    // (`facepem pov | head`) instead of failing on the broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    reuse_freed_memory();
    interrupt_cleanly();
    let args = match cli::Cli::try_parse() {
        Ok(a) => a,
        // Help and version go to stdout as clap prints them; a usage error is one line.
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("facepem: error: {}", cli::printable(&usage_error(&e)));
            return ExitCode::from(2);
        }
    };
    // A panic is a bug: report it as an internal failure, never as a crash dump.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!("facepem: internal error: {msg}{at} (please report this)");
        if std::env::var_os("RUST_BACKTRACE").is_some() {
            eprintln!("{}", std::backtrace::Backtrace::force_capture());
        }
    }));
    match std::panic::catch_unwind(|| cli::run(args)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            let (lines, code) = report(e.renamed(cli::FLAGS));
            for l in lines {
                eprintln!("facepem: error: {l}");
            }
            ExitCode::from(code)
        }
        Err(_) => ExitCode::from(1),
    }
}

/// What the binary prints for an error (one line each, printable) and its
/// exit code: 2 for bad input, 1 for an internal failure.
fn report(e: facepem::Error) -> (Vec<String>, u8) {
    let lines = match &e {
        // Every problem on its own line, then how many.
        facepem::Error::Problems(all) => all
            .iter()
            .map(|p| cli::printable(&p.to_string()))
            .chain([format!("{} problems; nothing was written", all.len())])
            .collect(),
        _ => vec![cli::printable(&e.to_string())],
    };
    (lines, if e.is_bad_input() { 2 } else { 1 })
}

/// A usage error as one line: a setting our parser refused, under its flag
/// name; else clap's message (the lines before its first blank line).
fn usage_error(e: &clap::Error) -> String {
    let ours = std::error::Error::source(e).and_then(|s| s.downcast_ref::<facepem::Error>());
    if let Some(facepem::Error::Setting { setting, msg }) = ours {
        return facepem::Error::setting(setting, msg.clone())
            .renamed(cli::FLAGS)
            .to_string();
    }
    let text = e.to_string();
    let msg: Vec<&str> = text
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    format!(
        "{} (see --help)",
        msg.join(" ").trim_start_matches("error: ")
    )
}

/// On SIGINT or SIGTERM: remove what this run was writing, say so in one
/// line, and exit as a shell expects (128 + the signal).
fn interrupt_cleanly() {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
            return;
        };
        std::thread::spawn(move || {
            if let Some(sig) = signals.forever().next() {
                // Held until exit: no writer can start or finish a file meanwhile.
                let removed = facepem::output::remove_temporaries();
                let name = if sig == SIGINT {
                    "interrupted"
                } else {
                    "terminated"
                };
                eprintln!(
                    "facepem: {name}; removed {} unfinished file(s), kept what was complete",
                    removed.count()
                );
                std::process::exit(128 + sig);
            }
        });
    }
}

/// Serves buffers of up to 32 MiB from the heap, and keeps what is freed
/// there for the next, rather than mapping each afresh and unmapping it when
/// freed (glibc's default above 128 KiB): a synthesis makes and drops
/// buffers of megabytes, and every page newly mapped costs a fault.
///
/// The heap is also grown 64 MiB ahead and that stretch asked for
/// transparent huge pages, with every thread allocating from it (one arena):
/// a short command then touches its memory in a few 2 MiB faults instead of
/// thousands of 4 KiB ones (a 10.8 s line to CSV: 3,585 faults → 591,
/// system time 15–17 → 8–13 ms). Where the kernel grants no huge pages
/// this changes nothing but the heap's reserve.
fn reuse_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt, malloc, free and madvise only set allocator parameters
    // and advise the kernel on memory the heap owns; called before any
    // thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_ARENA_MAX, 1);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
        // A block larger than the heap's start makes it grow by the pad now.
        let first = libc::malloc(1 << 20);
        const HUGE: usize = 2 << 20;
        let from = (first as usize).div_ceil(HUGE) * HUGE;
        let end = libc::sbrk(0) as usize;
        if !first.is_null() && end > from {
            libc::madvise(from as *mut libc::c_void, end - from, libc::MADV_HUGEPAGE);
        }
        libc::free(first);
    }
}

#[cfg(test)]
mod tests {
    use super::report;
    use facepem::Error;

    #[test]
    fn internal_failures_exit_1_and_bad_input_2_with_one_line_each() {
        let (lines, code) = report(Error::Internal("the solver diverged".into()));
        assert_eq!(
            (lines, code),
            (vec!["internal error: the solver diverged".to_string()], 1)
        );
        let (lines, code) = report(Error::invalid("frame 9 is outside the take\u{7}"));
        assert_eq!(
            (lines, code),
            (vec!["frame 9 is outside the take\\u{7}".to_string()], 2)
        );
        let (lines, code) = report(Error::Problems(vec![
            Error::invalid("a"),
            Error::invalid("b"),
        ]));
        assert_eq!(lines, ["a", "b", "2 problems; nothing was written"]);
        assert_eq!(code, 2);
    }
}
