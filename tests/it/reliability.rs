//! Nothing silently wrong, nothing left behind (issue 15): damaged caches
//! and models, signals, failed runs, and the inputs that used to be accepted.
//! Every case runs the binary as a user would.

use crate::common::{facepem, path_str, small_take, stderr, write};
use facepem::metric::FacePem;
use facepem::mocap::{WriteOptions, write_take};
use std::path::Path;
use std::process::{Command, Stdio};

/// The default corpus and database made once, so that the one line a
/// refusal prints is not preceded by the notes of their first-use build.
fn warm_cache() {
    static WARM: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    WARM.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("w.csv");
        let o = facepem(&[
            "synth",
            "--text",
            "Hi.",
            "--emotion",
            "sad",
            "--out",
            path_str(&out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    });
}

/// Exit 2 and exactly one line, `facepem: error: …` containing every needle.
fn one_line_refusal(args: &[&str], needles: &[&str]) -> String {
    warm_cache();
    let o = facepem(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(
        err.lines().count(),
        1,
        "{args:?}: one line expected:\n{err}"
    );
    assert!(err.starts_with("facepem: error: "), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' missing from {err}");
    }
    err
}

/// The names in `dir` that look like temporaries (`.NAME.tmp-PID-N`).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

#[test]
fn a_damaged_database_is_rebuilt_and_gives_the_same_clip() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("m.fpdb");
    let synth = |out: &str| {
        let out = dir.path().join(out);
        let o = facepem(&[
            "synth",
            "--text",
            "Bob met my mom.",
            "--emotion",
            "happy",
            "--db",
            path_str(&db),
            "--out",
            path_str(&out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        (std::fs::read(out).unwrap(), stderr(&o))
    };
    let (clean, _) = synth("a.c3d");
    let o = facepem(&["db", "verify", path_str(&db)]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("intact"));
    // Sign bits flipped in the binary section (a later run used to exit 0
    // with the clip off by millimetres), then NaN written over a stretch.
    let good = std::fs::read(&db).unwrap();
    for damage in [0x80u8, 0xff] {
        let mut bytes = good.clone();
        let at = bytes.len() * 3 / 4;
        bytes[at..at + 64].iter_mut().for_each(|b| *b ^= damage);
        std::fs::write(&db, &bytes).unwrap();
        one_line_refusal(&["db", "verify", path_str(&db)], &["damaged", "checksum"]);
        let (again, note) = synth("b.c3d");
        assert!(note.contains("damaged"), "the rebuild says why: {note}");
        assert_eq!(again, clean, "the rebuilt database gives the same clip");
        assert_eq!(std::fs::read(&db).unwrap(), good, "rebuilt byte for byte");
    }
    // A frame count edited in the JSON header (still valid JSON), and a POV
    // in the binary node table after it, are damage too.
    let text = String::from_utf8_lossy(&good).into_owned();
    let frames = text.find("\"frames\":").unwrap() + 9;
    let pov = text.match_indices('\n').nth(1).unwrap().0 + 1 + 20;
    for at in [frames, pov] {
        let mut bytes = good.clone();
        bytes[at] = if bytes[at] == b'9' { b'8' } else { b'9' };
        std::fs::write(&db, &bytes).unwrap();
        one_line_refusal(&["db", "verify", path_str(&db)], &["damaged"]);
    }
}

#[test]
fn a_file_that_is_not_a_database_is_never_overwritten_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let precious = dir.path().join("precious.c3d");
    write_take(
        &precious,
        &small_take(0.2, 0),
        None,
        &WriteOptions::default(),
    )
    .unwrap();
    let before = std::fs::read(&precious).unwrap();
    let out = dir.path().join("o.csv");
    let args = |force: bool| {
        let mut a = vec![
            "synth",
            "--text",
            "Hi.",
            "--emotion",
            "sad",
            "--db",
            path_str(&precious),
            "--out",
            path_str(&out),
        ];
        a.extend(force.then_some("--force"));
        a
    };
    one_line_refusal(&args(false), &["--db", "not a motion database", "--force"]);
    assert_eq!(std::fs::read(&precious).unwrap(), before);
    assert!(!out.exists());
    let o = facepem(&args(true));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(&precious)
            .unwrap()
            .starts_with(b"facepem-motion-db ")
    );
    // A database in a folder that does not exist: refused like --out, nothing created.
    let missing = dir.path().join("nosuchdir/x.fpdb");
    let mut a = args(false);
    a[6] = path_str(&missing);
    one_line_refusal(&a, &["--db", "does not exist"]);
    assert!(!dir.path().join("nosuchdir").exists());
}

#[test]
fn damaged_or_implausible_models_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let take = dir.path().join("t.c3d");
    write_take(&take, &small_take(1.0, 0), None, &WriteOptions::default()).unwrap();
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/facepem.json"))
            .unwrap();
    let score = |model: &str| {
        let p = write(dir.path(), "m.json", model);
        vec![
            "score".to_string(),
            path_str(&take).into(),
            "--model".into(),
            path_str(&p).into(),
        ]
    };
    let run = |args: Vec<String>, needles: &[&str]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        one_line_refusal(&a, needles);
    };
    // One digit changed (a fractional one, so the JSON stays valid).
    let start = shipped.find("\"std\":[").unwrap() + 7;
    let b = shipped.as_bytes();
    let i = (start..)
        .find(|&k| b[k].is_ascii_digit() && b[k - 1] == b'.')
        .unwrap();
    let mut edited = shipped.clone().into_bytes();
    edited[i] = if edited[i] == b'3' { b'4' } else { b'3' };
    run(
        score(&String::from_utf8(edited).unwrap()),
        &["damaged", "checksum"],
    );
    // No checksum at all.
    let cut = shipped.rfind(",\"checksum\"").unwrap();
    run(score(&format!("{}}}\n", &shipped[..cut])), &["no checksum"]);
    // Values a trained model cannot hold, under a valid checksum.
    let mut zero = FacePem::shipped().unwrap();
    zero.scaler.std.iter_mut().for_each(|s| *s = 0.0);
    let bytes = zero.to_json().unwrap();
    run(
        score(std::str::from_utf8(&bytes).unwrap()),
        &["feature scales must be positive"],
    );
    let mut big = FacePem::shipped().unwrap();
    big.scaler.mean[0] = 1e305;
    let bytes = big.to_json().unwrap();
    run(
        score(std::str::from_utf8(&bytes).unwrap()),
        &["scaler.mean", "exceeds"],
    );
}

#[test]
fn a_damaged_corpus_take_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = crate::common::generate_corpus(dir.path(), 2, 1);
    let c = facepem::corpus::Corpus::load(&corpus).unwrap();
    let entry = &c.manifest.takes[0];
    assert!(c.take(entry).is_ok());
    let file = corpus.join(&entry.file);
    let mut bytes = std::fs::read(&file).unwrap();
    let at = bytes.len() - 100;
    bytes[at] ^= 0x80;
    std::fs::write(&file, &bytes).unwrap();
    let e = c.take(entry).err().unwrap().to_string();
    assert!(e.contains(&entry.file) && e.contains("damaged"), "{e}");
    one_line_refusal(
        &[
            "train",
            "--corpus",
            path_str(&corpus),
            "--out",
            path_str(&dir.path().join("m.json")),
        ],
        &[entry.file.as_str(), "damaged"],
    );
    assert!(!dir.path().join("m.json").exists());
}

/// Starts a long batch, sends `signal` once it has begun writing, and checks
/// the exit status, the one line, and that no temporary is left.
fn interrupted_batch(signal: i32) {
    let dir = tempfile::tempdir().unwrap();
    let jobs: Vec<serde_json::Value> = (0..60)
        .map(|i| {
            let emotion = ["happy", "angry", "sad"][i % 3];
            serde_json::json!({"text": "The birch canoe slid on the smooth planks of the old dock.",
                "emotion": emotion, "out": format!("j{i}.html")})
        })
        .collect();
    let file = write(
        dir.path(),
        "jobs.json",
        serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": jobs}).to_string(),
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_facepem"))
        .args(["synth", "--batch", path_str(&file), "--progress", "json"])
        .env("FACEPEM_CACHE", crate::common::test_cache())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first job is done the rest are being written.
    let pid = child.id() as libc::pid_t;
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    while !first.contains("\"done\"") {
        first.clear();
        let n = std::io::BufRead::read_line(&mut err, &mut first).unwrap();
        assert!(n > 0, "the batch ended before any job finished");
    }
    // SAFETY: sending a signal to our own child process.
    unsafe { libc::kill(pid, signal) };
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(
        status.signal(),
        None,
        "killed by the signal instead of handling it"
    );
    assert_eq!(status.code(), Some(128 + signal), "{rest}");
    let last: Vec<&str> = rest.lines().filter(|l| !l.starts_with('{')).collect();
    assert_eq!(last.len(), 1, "{rest}");
    assert!(
        last[0].starts_with("facepem: interrupted") || last[0].starts_with("facepem: terminated")
    );
    assert_eq!(temporaries(dir.path()), Vec::<String>::new());
}

#[test]
fn sigint_and_sigterm_remove_what_was_being_written() {
    interrupted_batch(libc::SIGINT);
    interrupted_batch(libc::SIGTERM);
}

#[test]
fn an_interrupted_corpus_generation_leaves_no_temporary_folder() {
    // The generator fills a temporary folder for seconds: it surely exists
    // when the signal comes.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let child = Command::new(env!("CARGO_BIN_EXE_facepem"))
        .args([
            "corpus",
            "generate",
            "--out",
            path_str(&out),
            "--actors",
            "4",
            "--sentences",
            "10",
        ])
        .env("FACEPEM_CACHE", crate::common::test_cache())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while temporaries(dir.path()).is_empty() {
        assert!(
            started.elapsed().as_secs() < 60,
            "no temporary folder appeared"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // SAFETY: sending a signal to our own child process.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(o.status.signal(), None);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("removed 1 unfinished file(s)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(temporaries(dir.path()), Vec::<String>::new());
    assert!(!out.exists());
}

#[test]
fn stale_temporaries_of_dead_processes_are_cleaned_from_the_cache() {
    let cache = tempfile::tempdir().unwrap();
    // A process that has ended: its pid names no running process.
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = cache.path().join(format!(".corpus-v4-seed1.tmp-{dead}-0"));
    std::fs::create_dir_all(stale.join("takes")).unwrap();
    std::fs::write(stale.join("takes/x.c3d"), vec![0u8; 4096]).unwrap();
    let alive = cache
        .path()
        .join(format!(".motion-db.fpdb.tmp-{}-0", std::process::id()));
    std::fs::write(&alive, b"still being written").unwrap();
    let ratings = write(
        cache.path(),
        "r.csv",
        "participant,clip,emotion,expressiveness\np1,a,happy,7\n",
    );
    let o = Command::new(env!("CARGO_BIN_EXE_facepem"))
        .args(["pov", path_str(&ratings), "--json"])
        .env("FACEPEM_CACHE", cache.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists(), "the dead process's folder is removed");
    assert!(alive.exists(), "a running process's file is kept");
}

#[test]
fn a_run_that_fails_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.c3d");
    // The report's folder does not exist: the clip is not written either.
    one_line_refusal(
        &[
            "synth",
            "--text",
            "Hi.",
            "--emotion",
            "sad",
            "--out",
            path_str(&out),
            "--report",
            path_str(&dir.path().join("ro/r.json")),
        ],
        &["--report", "does not exist"],
    );
    assert!(!out.exists());
    let ab = dir.path().join("ab");
    one_line_refusal(
        &[
            "compare",
            "--text",
            "Hi.",
            "--emotion",
            "fear",
            "--out",
            path_str(&ab),
        ],
        &["--emotion 'fear'"],
    );
    assert!(!ab.exists(), "no empty folder is left");
    assert_eq!(temporaries(dir.path()), Vec::<String>::new());
}

#[test]
fn usage_errors_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let take = dir.path().join("t.csv");
    write_take(&take, &small_take(0.2, 0), None, &WriteOptions::default()).unwrap();
    let t = path_str(&take);
    let x_path = dir.path().join("x.c3d");
    let x = path_str(&x_path);
    for (args, needle) in [
        (
            vec!["convert", t, x, "--fps", "-120"],
            "--fps must be positive",
        ),
        (vec!["synth", "--text", "Hi.", "--emotion", "sad"], "--out"),
        (
            vec![
                "synth",
                "--text",
                "Hi.",
                "--transcript",
                "a.lab",
                "--emotion",
                "sad",
                "--out",
                x,
            ],
            "cannot be used with",
        ),
        (vec!["score"], "required"),
        (
            vec![
                "synth",
                "--text",
                "Hi.",
                "--emotion",
                "sad",
                "--out",
                x,
                "--max-candidates=-1",
            ],
            "--max-candidates",
        ),
        (
            vec!["synth", "--batch", "j.json", "--text", "Hi."],
            "cannot be used with",
        ),
        (vec!["frobnicate"], "unrecognized subcommand"),
    ] {
        let e = one_line_refusal(&args, &[needle]);
        assert!(e.contains("--help") || e.contains("--fps"), "{e}");
    }
    // preprocess used to print a progress line before its error.
    let bad = write(dir.path(), "bad.trc", "PathFileType\t4\n");
    one_line_refusal(
        &[
            "preprocess",
            path_str(&bad),
            "--out",
            path_str(&dir.path().join("pp")),
        ],
        &["bad.trc"],
    );
}

fn textgrid(tier: &str, xmax: &str) -> String {
    format!(
        "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n{xmax}\n<exists>\n1\n\"IntervalTier\"\n\"{tier}\"\n0\n{xmax}\n2\n0\n0.3\n\"\"\n0.3\n{xmax}\n\"AA1\"\n"
    )
}

#[test]
fn inputs_that_used_to_be_accepted_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = |name: &str| d.join(name);
    let take = out("t.c3d");
    write_take(&take, &small_take(0.5, 0), None, &WriteOptions::default()).unwrap();
    let t = path_str(&take);
    // An emotion track beyond the utterance.
    one_line_refusal(
        &[
            "synth",
            "--text",
            "Hi.",
            "--emotion",
            "0:happy,30:sad",
            "--out",
            path_str(&out("a.c3d")),
        ],
        &["--emotion", "after the utterance ends"],
    );
    // Ratings with a header and no rows.
    let r = write(d, "r.csv", "participant,clip,emotion,expressiveness\n");
    one_line_refusal(&["pov", path_str(&r)], &["r.csv", "no ratings"]);
    // A one-tier TextGrid named phones, read when --tier words was asked.
    let g = write(d, "g.TextGrid", textgrid("phones", "1.2"));
    one_line_refusal(
        &["info", path_str(&g), "--tier", "words"],
        &["no interval tier named \"words\""],
    );
    assert!(
        facepem(&["info", path_str(&g)]).status.success(),
        "the default tier still falls back"
    );
    // A TRC whose time runs backwards.
    let trc = out("t.trc");
    write_take(&trc, &small_take(0.1, 0), None, &WriteOptions::default()).unwrap();
    let text = std::fs::read_to_string(&trc).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut row: Vec<String> = lines[7].split('\t').map(String::from).collect();
    row[1] = "-1.0".into();
    lines[7] = row.join("\t");
    let back = write(d, "back.trc", lines.join("\n") + "\n");
    one_line_refusal(
        &["convert", path_str(&back), path_str(&out("b.csv"))],
        &["back.trc", "line 8", "Time -1"],
    );
    // A C3D whose header says one point count and POINT:USED another.
    let mut c3d = std::fs::read(&take).unwrap();
    let n = u16::from_le_bytes([c3d[2], c3d[3]]);
    c3d[2..4].copy_from_slice(&(n + 53).to_le_bytes());
    let bad = write(d, "points.c3d", &c3d);
    one_line_refusal(
        &["convert", path_str(&bad), path_str(&out("p.csv"))],
        &["points.c3d", "POINT:USED"],
    );
    // Coordinates of 3e38 mm.
    let csv = out("t.csv");
    write_take(&csv, &small_take(0.1, 0), None, &WriteOptions::default()).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let last = lines.len() - 1;
    let mut row: Vec<String> = lines[last].split(',').map(String::from).collect();
    row[2] = "3e38".into();
    lines[last] = row.join(",");
    let huge = write(d, "huge.csv", lines.join("\n") + "\n");
    one_line_refusal(
        &["convert", path_str(&huge), path_str(&out("h.trc"))],
        &["huge.csv", "3.000000e38 mm"],
    );
    // An alignment of 9 s attached to a 0.5 s take.
    let long = write(d, "long.TextGrid", textgrid("phones", "9"));
    one_line_refusal(
        &[
            "convert",
            t,
            path_str(&out("l.json")),
            "--alignment",
            path_str(&long),
        ],
        &["long.TextGrid", "ends at 9.000 s, after the take (0.500 s)"],
    );
    // OpenFace output where no frame succeeded.
    let of = crate::common::openface_csv(10, |_| false);
    let openface = write(d, "of.csv", of + "\n");
    one_line_refusal(
        &[
            "convert",
            path_str(&openface),
            path_str(&out("o.trc")),
            "--from",
            "openface",
        ],
        &["of.csv", "tracked no face"],
    );
    for name in ["a.c3d", "b.csv", "p.csv", "h.trc", "l.json", "o.trc"] {
        assert!(!out(name).exists(), "{name}");
    }
}

#[test]
fn devices_huge_texts_and_binary_junk_are_refused_in_one_short_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // /dev/zero as a C3D: refused at the header, not read until memory runs out.
    one_line_refusal(
        &[
            "convert",
            "/dev/zero",
            path_str(&d.join("z.csv")),
            "--from",
            "c3d",
        ],
        &["/dev/zero", "not a C3D file"],
    );
    // Ten megabytes of text in a batch job.
    let text = "word ".repeat(2_000_000);
    let jobs = write(
        d,
        "jobs.json",
        serde_json::json!({"format": "facepem-synth-jobs", "version": 1,
            "jobs": [{"text": text, "emotion": "sad", "out": "big.c3d"}]})
        .to_string(),
    );
    let o = facepem(&["synth", "--batch", path_str(&jobs)]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("big.c3d): text is 10000000 bytes long"),
        "{err}"
    );
    assert!(
        err.lines()
            .last()
            .unwrap()
            .contains("1 of 1 jobs are invalid"),
        "{err}"
    );
    assert!(err.lines().all(|l| l.len() < 500), "{err}");
    // A transcript lasting 1e300 s: the number is short, not 301 digits.
    let g = write(d, "g.TextGrid", textgrid("phones", "1e300"));
    let e = one_line_refusal(
        &[
            "synth",
            "--transcript",
            path_str(&g),
            "--emotion",
            "sad",
            "--out",
            path_str(&d.join("g.c3d")),
        ],
        &["1.000e300 s"],
    );
    assert!(e.len() < 200, "{e}");
    // Random bytes named as a TextGrid: no raw binary on the terminal.
    let junk: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    let j = write(d, "junk.TextGrid", &junk);
    let e = one_line_refusal(&["info", path_str(&j)], &["junk.TextGrid"]);
    assert!(!e.trim_end().chars().any(char::is_control), "{e:?}");
    // A WAV cut short says where.
    let wav = d.join("a.wav");
    crate::common::write_wav(&wav, 1, 16000, (0..16000).map(|i| (i % 100) as i16));
    let bytes = std::fs::read(&wav).unwrap();
    let cut = write(d, "cut.wav", &bytes[..bytes.len() - 1001]);
    one_line_refusal(
        &[
            "synth",
            "--text",
            "Hi.",
            "--emotion",
            "sad",
            "--audio",
            path_str(&cut),
            "--out",
            path_str(&d.join("w.html")),
        ],
        &["cut.wav", "sample 15500", "ends before"],
    );
}

#[test]
fn progress_never_writes_carriage_returns_to_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = facepem(&[
        "synth",
        "--text",
        "Hi.",
        "--emotion",
        "sad",
        "--db",
        path_str(&dir.path().join("m.fpdb")),
        "--out",
        path_str(&dir.path().join("a.csv")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("built the motion database"));
    assert!(!stderr(&o).contains('\r'), "{:?}", stderr(&o));
}
