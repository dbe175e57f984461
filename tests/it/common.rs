//! Helpers shared by the tests.

use facepem::sample::{SampleSpec, sample_take};
use facepem::take::{Emotion, Take};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A short sample take with gaps, metadata and no head motion.
pub fn small_take(seconds: f64, dropouts: usize) -> Take {
    let spec = SampleSpec {
        seconds,
        dropouts,
        noise_mm: 0.3,
        seed: 7,
        ..SampleSpec::default()
    };
    let mut take = sample_take(&spec).take;
    take.meta.sentence = Some("s01".into());
    take.meta.text = Some("We will meet again at noon.".into());
    take.meta.emotion = Some(Emotion::Happy);
    take
}

/// A cache folder for this test run, so tests never touch the user's cache.
pub fn test_cache() -> &'static Path {
    static DIR: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    DIR.get_or_init(static_tempdir).path()
}

/// A temporary folder for a `static` (which Rust never drops): made inside
/// one folder per test process that is removed when the process exits, so
/// runs (and cargo-mutants' hundreds of them) leave nothing in /tmp.
pub fn static_tempdir() -> tempfile::TempDir {
    static ROOT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    extern "C" fn remove_root() {
        if let Some(r) = ROOT.get() {
            let _ = std::fs::remove_dir_all(r);
        }
    }
    let root = ROOT.get_or_init(|| {
        let dir = tempfile::Builder::new()
            .prefix("facepem-it-")
            .tempdir()
            .expect("temp dir")
            .keep();
        unsafe { libc::atexit(remove_root) };
        dir
    });
    tempfile::tempdir_in(root).expect("temp dir")
}

pub fn facepem(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facepem"))
        .args(args)
        .env("FACEPEM_CACHE", test_cache())
        .output()
        .expect("run facepem")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

pub fn write(dir: &Path, name: &str, content: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, content).expect("write test file");
    p
}

/// Largest coordinate difference between two takes with the same markers and gaps.
pub fn max_abs_diff(a: &Take, b: &Take) -> f64 {
    assert_eq!(a.labels(), b.labels());
    assert_eq!(a.validity(), b.validity(), "validity masks differ");
    a.positions()
        .iter()
        .zip(b.positions())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Writes 16-bit PCM samples (interleaved) as a WAV file.
pub fn write_wav(path: &Path, channels: u16, rate: u32, samples: impl IntoIterator<Item = i16>) {
    let spec = hound::WavSpec {
        channels,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).expect("create wav");
    samples
        .into_iter()
        .for_each(|s| w.write_sample(s).expect("write sample"));
    w.finalize().expect("finish wav");
}

/// The default corpus (seed 1, as `facepem::corpus::default_corpus` makes it),
/// generated once for this test binary in a temporary folder.
pub fn shared_corpus() -> &'static facepem::corpus::Corpus {
    static C: std::sync::OnceLock<(tempfile::TempDir, facepem::corpus::Corpus)> =
        std::sync::OnceLock::new();
    &C.get_or_init(|| {
        let dir = crate::common::static_tempdir();
        let config = facepem::corpus::CorpusConfig::default();
        let c = facepem::corpus::generate(&config, &dir.path().join("c"), &|_, _| {})
            .expect("generate corpus");
        (dir, c)
    })
    .1
}

/// An OpenFace 2.x CSV of `frames` frames at 30 fps (68 3D landmarks moving
/// slowly), `success` saying which frames OpenFace tracked.
pub fn openface_csv(frames: usize, success: impl Fn(usize) -> bool) -> String {
    let mut text = String::from("frame, face_id, timestamp, confidence, success");
    for axis in ["X", "Y", "Z"] {
        (0..68).for_each(|i| text += &format!(", {axis}_{i}"));
    }
    for f in 0..frames {
        let ok = success(f);
        let t = f as f64 / 30.0;
        text += &format!("\n{}, 0, {t:.3}, 0.98, {}", f + 1, u8::from(ok));
        for axis in 0..3 {
            (0..68)
                .for_each(|i| text += &format!(", {}", (axis * 100 + i) as f64 + f as f64 * 0.5));
        }
    }
    text + "\n"
}

/// A test's prerequisite (a browser, python, `../shared`) is missing: under
/// CI (`CI` set) that is a failure, locally a skip printed with its reason.
/// Tests that can skip say so in their names (`…_unless_…_is_missing`).
pub fn skip(reason: &str) {
    if std::env::var_os("CI").is_some() {
        panic!("CI is set, so this prerequisite must be present: {reason}");
    }
    eprintln!("SKIPPED: {reason}");
}

/// `../shared/data/NAME` beside the repository (or under `$FACEPEM_SHARED_DATA`).
pub fn shared_data(name: &str) -> std::path::PathBuf {
    std::env::var_os("FACEPEM_SHARED_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"))
        .join(name)
}

/// Generates a small corpus with the binary (`corpus generate`) into `dir/c`.
pub fn generate_corpus(dir: &Path, actors: usize, sentences: usize) -> PathBuf {
    let out = dir.join("c");
    let (a, s) = (actors.to_string(), sentences.to_string());
    let o = facepem(&[
        "corpus",
        "generate",
        "--out",
        path_str(&out),
        "--actors",
        &a,
        "--sentences",
        &s,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}
