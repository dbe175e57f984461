//! Structure-aware fuzzing of every reader: valid files of each format are
//! mutated the way files break (cut short, bytes flipped, header fields set
//! to extremes, numbers replaced by 0, -1, 1e308 or text, lines dropped or
//! repeated, JSON values swapped for other types), and every mutant must come
//! back as `Ok` or `Err`, never a panic. Files that carry a checksum (the
//! model, the motion database) are re-checksummed after the mutation, so the
//! checks behind the checksum are reached too; a model that loads must also
//! score motion without panicking.
//!
//! CI runs a few hundred mutants per reader; `FACEPEM_FUZZ=1000000 cargo test
//! --release fuzz -- --nocapture` runs a million and prints executions and
//! crashes per reader (crashing inputs are kept in `target/fuzz-crashes/`).

use crate::common::{small_take, write_wav};
use facepem::audio::Audio;
use facepem::metric::FacePem;
use facepem::mocap::{PointStorage, ReadOptions, TakeFormat, WriteOptions};
use facepem::phoneme::formats::{AlignmentFormat, AlignmentOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::panic::AssertUnwindSafe;

/// Mutants per reader; `FACEPEM_FUZZ=N` runs more.
fn budget(default: usize) -> usize {
    std::env::var("FACEPEM_FUZZ")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Mutants for the readers of large files (a model is 250 kB, each mutant
/// re-checksummed and scored): a fiftieth of `FACEPEM_FUZZ`.
fn heavy_budget(default: usize) -> usize {
    std::env::var("FACEPEM_FUZZ")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .map_or(default, |n| (n / 50).max(default))
}

const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "65535",
    "65536",
    "4294967296",
    "99999999999999999999",
    "0.5",
    "",
    "x",
    "1e5",
    "-32768",
];

/// Byte-level damage: cuts, flips, little-endian fields at extremes, chunks
/// dropped or repeated.
fn mutate_bytes(good: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut m = good.to_vec();
    for _ in 0..rng.random_range(1..4) {
        if m.is_empty() {
            break;
        }
        let i = rng.random_range(0..m.len());
        match rng.random_range(0..6) {
            0 => m.truncate(i),
            1 => m[i] = rng.random(),
            2 => {
                let v: [u8; 2] = match rng.random_range(0..5) {
                    0 => [0, 0],
                    1 => [0xff, 0xff],
                    2 => [0xff, 0x7f],
                    3 => [0x00, 0x80],
                    _ => [1, 0],
                };
                let end = (i + 2).min(m.len());
                m[i..end].copy_from_slice(&v[..end - i]);
            }
            3 => {
                let v: f32 =
                    [f32::NAN, f32::INFINITY, -1.0, 0.0, 3e38, 1e-40][rng.random_range(0..6)];
                let end = (i + 4).min(m.len());
                m[i..end].copy_from_slice(&v.to_le_bytes()[..end - i]);
            }
            4 => {
                let end = (i + rng.random_range(1..64)).min(m.len());
                m.drain(i..end);
            }
            _ => {
                let end = (i + rng.random_range(1..64)).min(m.len());
                let chunk = m[i..end].to_vec();
                m.splice(i..i, chunk);
            }
        }
    }
    m
}

/// Text-level damage: numbers replaced, lines dropped, repeated or swapped,
/// quotes and separators inserted; else byte damage.
fn mutate_text(good: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let Ok(text) = std::str::from_utf8(good) else {
        return mutate_bytes(good, rng);
    };
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for _ in 0..rng.random_range(1..4) {
        if lines.is_empty() {
            break;
        }
        let l = rng.random_range(0..lines.len());
        match rng.random_range(0..7) {
            0 | 1 => lines[l] = replace_a_number(&lines[l], rng),
            2 => {
                lines.remove(l);
            }
            3 => {
                let dup = lines[l].clone();
                lines.insert(l, dup);
            }
            4 => {
                let k = rng.random_range(0..lines.len());
                lines.swap(l, k);
            }
            5 => {
                let junk = ["\"", ",", "\t", "\u{feff}", "é", "\0", ";", "]", "{", "-"];
                let at = floor_char(&lines[l], rng.random_range(0..=lines[l].len()));
                lines[l].insert_str(at, junk[rng.random_range(0..junk.len())]);
            }
            _ => {
                let at = floor_char(&lines[l], rng.random_range(0..=lines[l].len()));
                lines[l].truncate(at);
            }
        }
    }
    let mut out = lines.join("\n").into_bytes();
    if rng.random_bool(0.1) {
        out = mutate_bytes(&out, rng);
    }
    out
}

fn floor_char(s: &str, mut i: usize) -> usize {
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// One number of `line` replaced by an extreme or by text.
fn replace_a_number(line: &str, rng: &mut ChaCha8Rng) -> String {
    let spans: Vec<(usize, usize)> = number_spans(line);
    if spans.is_empty() {
        return line.to_string();
    }
    let (a, b) = spans[rng.random_range(0..spans.len())];
    format!(
        "{}{}{}",
        &line[..a],
        NUMBERS[rng.random_range(0..NUMBERS.len())],
        &line[b..]
    )
}

fn number_spans(line: &str) -> Vec<(usize, usize)> {
    let bytes = line.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit()
            || (bytes[i] == b'-' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            let start = i;
            i += 1;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || b".eE+-".contains(&bytes[i])) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// JSON-level damage: a random value swapped for another type or an
/// extreme, an array element dropped or repeated, a key removed.
fn mutate_json_value(v: &mut serde_json::Value, rng: &mut ChaCha8Rng) {
    use serde_json::{Value, json};
    let extremes = || -> Vec<Value> {
        vec![
            json!(null),
            json!(0),
            json!(-1),
            json!(1e308),
            json!(-1e308),
            json!(""),
            json!([]),
            json!({}),
            json!("x"),
            json!(1e-300),
            json!(u64::MAX),
        ]
    };
    // Walk down a random path, stopping at random; then change what is there.
    let mut pointer = String::new();
    let mut at = &*v;
    while rng.random_bool(0.8) {
        match at {
            Value::Array(a) if !a.is_empty() => {
                let i = rng.random_range(0..a.len());
                pointer += &format!("/{i}");
                at = &a[i];
            }
            Value::Object(o) if !o.is_empty() => {
                let (k, x) = o.iter().nth(rng.random_range(0..o.len())).unwrap();
                pointer += &format!("/{}", k.replace('~', "~0").replace('/', "~1"));
                at = x;
            }
            _ => break,
        }
    }
    let node = v.pointer_mut(&pointer).unwrap();
    match node {
        Value::Array(a) if !a.is_empty() && rng.random_bool(0.5) => {
            let i = rng.random_range(0..a.len());
            if rng.random_bool(0.5) {
                a.remove(i);
            } else {
                let dup = a[i].clone();
                a.insert(i, dup);
            }
        }
        Value::Object(o) if !o.is_empty() && rng.random_bool(0.3) => {
            let i = rng.random_range(0..o.len());
            let k = o.keys().nth(i).cloned().unwrap();
            o.remove(&k);
        }
        Value::Number(n) if rng.random_bool(0.5) => {
            let x = n.as_f64().unwrap_or(0.0);
            let scaled = [x * 1e6, -x, x + 1.0, x * 0.0, x.round() + 0.5][rng.random_range(0..5)];
            *node = serde_json::Number::from_f64(scaled).map_or(Value::Null, Value::Number);
        }
        other => {
            let e = extremes();
            *other = e[rng.random_range(0..e.len())].clone();
        }
    }
}

fn mutate_json(good: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    if rng.random_bool(0.3) {
        return mutate_text(good, rng);
    }
    let mut v: serde_json::Value = serde_json::from_slice(good).unwrap();
    for _ in 0..rng.random_range(1..4) {
        mutate_json_value(&mut v, rng);
    }
    serde_json::to_vec(&v).unwrap()
}

/// What a fuzz run found for one reader.
struct Found {
    executions: usize,
    crashes: usize,
    /// Mutants the reader accepted (a fuzzer whose every mutant is refused
    /// at the first check reaches little).
    accepted: usize,
}

/// Runs `read` on `n` mutants of the seeds (in parallel, each mutant from its
/// own seeded stream), counting panics and keeping the first crashing input.
fn fuzz(
    name: &str,
    seeds: &[Vec<u8>],
    n: usize,
    mutate: impl Fn(&[u8], &mut ChaCha8Rng) -> Vec<u8> + Sync,
    read: impl Fn(&[u8]) -> bool + Sync,
) -> Found {
    let start = std::time::Instant::now();
    let accepted = std::sync::atomic::AtomicUsize::new(0);
    let crashes: Vec<(usize, Vec<u8>)> = (0..n)
        .into_par_iter()
        .filter_map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(i as u64 ^ 0x5eed_f00d);
            let seed = &seeds[i % seeds.len()];
            let mutant = mutate(seed, &mut rng);
            match std::panic::catch_unwind(AssertUnwindSafe(|| read(&mutant))) {
                Ok(ok) => {
                    accepted.fetch_add(usize::from(ok), std::sync::atomic::Ordering::Relaxed);
                    None
                }
                Err(_) => Some((i, mutant)),
            }
        })
        .collect();
    let accepted = accepted.into_inner();
    if let Some((i, bytes)) = crashes.first() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
        let _ = std::fs::create_dir_all(&dir);
        let _ = std::fs::write(dir.join(format!("{name}-{i}.bin")), bytes);
    }
    println!(
        "fuzz {name}: {n} executions, {} crashes, {accepted} accepted, {:.1} s",
        crashes.len(),
        start.elapsed().as_secs_f64()
    );
    Found {
        executions: n,
        crashes: crashes.len(),
        accepted,
    }
}

fn take_bytes(format: TakeFormat, storage: PointStorage) -> Vec<u8> {
    let mut out = Vec::new();
    format
        .write(
            &small_take(0.05, 2),
            "t.c3d",
            &WriteOptions {
                c3d_storage: storage,
            },
            &mut out,
        )
        .unwrap();
    out
}

const TEXTGRID: &str = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\nxmin = 0\nxmax = 1\ntiers? <exists>\nsize = 1\nitem []:\n    item [1]:\n        class = \"IntervalTier\"\n        name = \"phones\"\n        xmin = 0\n        xmax = 1\n        intervals: size = 2\n        intervals [1]:\n            xmin = 0\n            xmax = 0.5\n            text = \"AA1\"\n        intervals [2]:\n            xmin = 0.5\n            xmax = 1\n            text = \"\"\n";
const SHORT_TEXTGRID: &str = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n1\n<exists>\n1\n\"IntervalTier\"\n\"phones\"\n0\n1\n2\n0\n0.5\n\"AA1\"\n0.5\n1\n\"\"\n";

#[test]
fn take_readers_never_panic() {
    let n = budget(300);
    let opts = ReadOptions::default();
    let mut found = Vec::new();
    let c3d = [
        take_bytes(TakeFormat::C3d, PointStorage::Float),
        take_bytes(TakeFormat::C3d, PointStorage::Integer(0.1)),
    ];
    found.push(fuzz("c3d", &c3d, n, mutate_bytes, |b| {
        TakeFormat::C3d.parse(b, &opts).is_ok()
    }));
    for (name, format) in [("trc", TakeFormat::Trc), ("csv", TakeFormat::Csv)] {
        let seeds = [take_bytes(format, PointStorage::Float)];
        found.push(fuzz(name, &seeds, n, mutate_text, |b| {
            format.parse(b, &opts).is_ok()
        }));
    }
    let json = [take_bytes(TakeFormat::Json, PointStorage::Float)];
    found.push(fuzz("json-take", &json, n, mutate_json, |b| {
        TakeFormat::Json.parse(b, &opts).is_ok()
    }));
    let of = [crate::common::openface_csv(6, |f| f != 2).into_bytes()];
    found.push(fuzz("openface", &of, n, mutate_text, |b| {
        TakeFormat::OpenFace.parse(b, &opts).is_ok()
    }));
    assert!(
        found
            .iter()
            .all(|f| f.crashes == 0 && f.executions == n && f.accepted > 0)
    );
}

#[test]
fn alignment_and_ratings_readers_never_panic() {
    let n = budget(300);
    let opts = AlignmentOptions::default();
    let mut found = Vec::new();
    let grids = [
        TEXTGRID.as_bytes().to_vec(),
        SHORT_TEXTGRID.as_bytes().to_vec(),
    ];
    found.push(fuzz("textgrid", &grids, n, mutate_text, |b| {
        AlignmentFormat::TextGrid.parse(b, &opts).is_ok()
    }));
    let lab = [b"0 3000000 sil\n3000000 4200000 w\n4200000 6100000 iy1 -12.5\n".to_vec()];
    found.push(fuzz("htk", &lab, n, mutate_text, |b| {
        AlignmentFormat::HtkLab.parse(b, &opts).is_ok()
    }));
    let phn = [b"0 2400 h#\n2400 3200 bcl\n3200 4000 b\n4000 6400 ix\n".to_vec()];
    found.push(fuzz("timit", &phn, n, mutate_text, |b| {
        AlignmentFormat::TimitPhn.parse(b, &opts).is_ok()
    }));
    let ratings = [
        b"participant,clip,emotion,expressiveness\np1,a,happy,7\np2,a,sad,3\np1,b,na,1\n".to_vec(),
    ];
    found.push(fuzz("ratings", &ratings, n, mutate_text, |b| {
        facepem::study::parse_ratings(b).is_ok()
    }));
    assert!(
        found
            .iter()
            .all(|f| f.crashes == 0 && f.executions == n && f.accepted > 0)
    );
}

#[test]
fn wav_and_jobs_readers_never_panic() {
    let n = budget(300);
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("a.wav");
    write_wav(&wav, 2, 8000, (0..400).map(|i| (i * 37 % 2000) as i16));
    let seeds = [std::fs::read(&wav).unwrap()];
    let wav_found = fuzz("wav", &seeds, n, mutate_bytes, |b| Audio::parse(b).is_ok());
    // The jobs file is read from disk (its paths are relative to it).
    let jobs = serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": [
        {"text": "Hi.", "emotion": "0:sad,0.5:happy", "out": "a.c3d", "report": "a.json", "key_shapes": ["0.1:k.c3d:2"]},
        {"transcript": "t.TextGrid", "emotion": "angry", "emotion_cost": "label", "out": "b.html", "audio": "b.wav"}]});
    let seeds = [serde_json::to_vec(&jobs).unwrap()];
    let counter = std::sync::atomic::AtomicUsize::new(0);
    let jobs_found = fuzz("jobs", &seeds, n, mutate_json, |b| {
        let k = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let p = dir.path().join(format!("jobs-{k}.json"));
        std::fs::write(&p, b).unwrap();
        let ok =
            facepem::synth::batch::read_jobs(&p, facepem::synth::cost::CostRule::Facepem).is_ok();
        std::fs::remove_file(&p).unwrap();
        ok
    });
    assert!(wav_found.crashes == 0 && jobs_found.crashes == 0);
}

/// A model's JSON, mutated structurally and given a valid checksum again.
fn mutate_model(good: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mutant = mutate_json(good, rng);
    // Re-checksum whatever still deserialises, so the checks behind the checksum run.
    let Ok(mut v) = serde_json::from_slice::<serde_json::Value>(&mutant) else {
        return mutant;
    };
    if let Some(o) = v.as_object_mut() {
        o.insert("checksum".into(), "".into());
    }
    match serde_json::from_value::<FacePem>(v) {
        Ok(m) if rng.random_bool(0.9) => m.to_json().unwrap(),
        _ => mutant,
    }
}

#[test]
fn model_reader_never_panics_and_a_model_that_loads_scores() {
    let n = heavy_budget(60);
    let seeds = [FacePem::shipped().unwrap().to_json().unwrap()];
    let take = facepem::sample::sample_take(&facepem::sample::SampleSpec {
        seconds: 0.3,
        ..Default::default()
    })
    .take;
    let frames = take.positions().to_vec();
    let found = fuzz("model", &seeds, n, mutate_model, |b| {
        FacePem::from_json(b).is_ok_and(|m| {
            let _ = m.score_frames(&frames, None);
            true
        })
    });
    assert_eq!(found.crashes, 0);
}

/// A database file with its checksum line recomputed over the mutated body.
fn mutate_db(good: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let first = good.iter().position(|&b| b == b'\n').unwrap();
    let second = first + 1 + good[first + 1..].iter().position(|&b| b == b'\n').unwrap();
    let mut body = if rng.random_bool(0.5) {
        // The JSON header, structurally.
        let mut h = mutate_json(&good[first + 1..second], rng);
        h.retain(|&b| b != b'\n');
        h.push(b'\n');
        h.extend_from_slice(&good[second + 1..]);
        h
    } else {
        mutate_bytes(&good[first + 1..], rng)
    };
    if rng.random_bool(0.1) {
        return mutate_bytes(good, rng);
    }
    let mut out = format!(
        "facepem-motion-db {} xxh3-{:016x}\n",
        facepem::synth::db::DB_VERSION,
        facepem::synth::cache::body_checksum(&body)
    )
    .into_bytes();
    out.append(&mut body);
    out
}

#[test]
fn motion_database_reader_never_panics() {
    let n = heavy_budget(60);
    let dir = tempfile::tempdir().unwrap();
    let config = facepem::corpus::CorpusConfig {
        actors: 1,
        sentences: 1,
        ..Default::default()
    };
    let corpus = facepem::corpus::generate(&config, &dir.path().join("c"), &|_, _| {}).unwrap();
    let model = FacePem::shipped().unwrap();
    let id = facepem::synth::cache::identity(&corpus, &model, Default::default()).unwrap();
    let db = facepem::synth::db::build(&corpus, &model, id, &|_, _| {}).unwrap();
    let seeds = [facepem::synth::cache::to_bytes(&db).unwrap()];
    assert!(facepem::synth::cache::parse(seeds[0].clone()).is_ok());
    let found = fuzz("motion-db", &seeds, n, mutate_db, |b| {
        facepem::synth::cache::parse(b.to_vec()).is_ok()
    });
    assert_eq!(found.crashes, 0);
}

#[test]
fn the_mutators_change_what_they_are_given() {
    // A fuzzer that hands the reader the valid file back tests nothing.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    type Mutator = fn(&[u8], &mut ChaCha8Rng) -> Vec<u8>;
    let seeds: [(&[u8], Mutator); 3] = [
        (TEXTGRID.as_bytes(), mutate_text),
        (br#"{"a": [1, 2, {"b": "c"}], "d": 4.5}"#, mutate_json),
        (&[7u8; 600], mutate_bytes),
    ];
    for (good, m) in seeds {
        let changed = (0..200).filter(|_| m(good, &mut rng) != good).count();
        assert!(changed > 180, "{changed} of 200");
    }
}
