//! No input makes a reader panic: truncations and byte flips of valid files
//! of every format must come back as `Ok` or `Err`.

use crate::common::small_take;
use facepem::mocap::{ReadOptions, TakeFormat, WriteOptions};
use facepem::phoneme::formats::{AlignmentFormat, AlignmentOptions};
use rand::{RngExt, SeedableRng};

/// Mutants per file; `FACEPEM_FUZZ=N` runs more (e.g. before a release).
fn budget() -> usize {
    std::env::var("FACEPEM_FUZZ")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

fn mutations(good: &[u8], seed: u64) -> Vec<Vec<u8>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out: Vec<Vec<u8>> = (0..40)
        .map(|_| good[..rng.random_range(0..good.len())].to_vec())
        .collect();
    for _ in 0..budget() {
        let mut m = good.to_vec();
        for _ in 0..rng.random_range(1..6) {
            let i = rng.random_range(0..m.len());
            m[i] = rng.random();
        }
        out.push(m);
    }
    out
}

#[test]
fn take_readers_survive_corruption() {
    let take = small_take(0.05, 2);
    for format in [
        TakeFormat::C3d,
        TakeFormat::Trc,
        TakeFormat::Csv,
        TakeFormat::Json,
    ] {
        let mut good = Vec::new();
        format
            .write(&take, "t", &WriteOptions::default(), &mut good)
            .unwrap();
        assert!(format.parse(&good, &ReadOptions::default()).is_ok());
        for bytes in mutations(&good, 11) {
            let _ = format.parse(&bytes, &ReadOptions::default());
        }
    }
}

#[test]
fn c3d_header_fields_at_extremes() {
    let take = small_take(0.05, 0);
    let mut good = Vec::new();
    TakeFormat::C3d
        .write(&take, "t", &WriteOptions::default(), &mut good)
        .unwrap();
    for at in [0usize, 2, 4, 6, 8, 16, 512 + 2, 512 + 4, 512 + 5] {
        for v in [0u8, 1, 0x7f, 0x80, 0xff] {
            let mut m = good.clone();
            m[at] = v;
            let _ = TakeFormat::C3d.parse(&m, &ReadOptions::default());
        }
    }
}

#[test]
fn alignment_readers_survive_corruption() {
    let text = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n1\n<exists>\n1\n\"IntervalTier\"\n\"phones\"\n0\n1\n2\n0\n0.5\n\"AA1\"\n0.5\n1\n\"\"\n";
    let opts = AlignmentOptions::default();
    for (format, good) in [
        (AlignmentFormat::TextGrid, text.to_string()),
        (AlignmentFormat::HtkLab, "0 100 sil\n100 200 aa\n".to_string()),
        (AlignmentFormat::TimitPhn, "0 100 h#\n100 200 aa\n".to_string()),
        (AlignmentFormat::Json, r#"{"format":"facepem-alignment","version":1,"segments":[{"phoneme":"AA","start":0,"end":1}]}"#.to_string()),
    ] {
        assert!(format.parse(&good, &opts).is_ok(), "{format:?}");
        for bytes in mutations(good.as_bytes(), 5) {
            let _ = format.parse(&bytes, &opts);
        }
    }
}
