//! Alignment formats: parsing real-world shapes, round trips, label rules.

use facepem::phoneme::formats::{
    AlignmentFormat, AlignmentOptions, read_alignment, write_alignment,
};
use facepem::phoneme::{Alignment, Phoneme, Segment, inventory};

/// A TextGrid as the Montreal Forced Aligner writes it: long form, words and phones tiers.
const MFA_LONG: &str = r#"File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0 
xmax = 1.2 
tiers? <exists> 
size = 2 
item []: 
    item [1]:
        class = "IntervalTier" 
        name = "words" 
        xmin = 0 
        xmax = 1.2 
        intervals: size = 2 
        intervals [1]:
            xmin = 0 
            xmax = 0.3 
            text = "" 
        intervals [2]:
            xmin = 0.3 
            xmax = 1.2 
            text = "we ""quoted"" meet" 
    item [2]:
        class = "IntervalTier" 
        name = "phones" 
        xmin = 0 
        xmax = 1.2 
        intervals: size = 5 
        intervals [1]:
            xmin = 0 
            xmax = 0.3 
            text = "" 
        intervals [2]:
            xmin = 0.3 
            xmax = 0.42 
            text = "W" 
        intervals [3]:
            xmin = 0.42 
            xmax = 0.61 
            text = "IY1" 
        intervals [4]:
            xmin = 0.61 
            xmax = 0.9 
            text = "spn" 
        intervals [5]:
            xmin = 0.9 
            xmax = 1.2 
            text = "m" 
"#;

/// The same grid in Praat's short text form.
const SHORT: &str = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n1.2\n<exists>\n2\n\"IntervalTier\"\n\"words\"\n0\n1.2\n2\n0\n0.3\n\"\"\n0.3\n1.2\n\"we\"\n\"IntervalTier\"\n\"phones\"\n0\n1.2\n5\n0\n0.3\n\"\"\n0.3\n0.42\n\"W\"\n0.42\n0.61\n\"IY1\"\n0.61\n0.9\n\"spn\"\n0.9\n1.2\n\"m\"\n";

fn symbols(a: &Alignment) -> Vec<&'static str> {
    a.segments().iter().map(|s| s.phoneme.symbol()).collect()
}

fn opts() -> AlignmentOptions {
    AlignmentOptions::default()
}

#[test]
fn inventory_has_39_phonemes_plus_silence_each_with_a_viseme() {
    let inv = inventory();
    assert_eq!(inv.len(), 40);
    assert_eq!(inv.phonemes().filter(|p| !p.is_silence()).count(), 39);
    assert_eq!(
        Phoneme::parse("p").unwrap().viseme(),
        Phoneme::parse("M").unwrap().viseme()
    );
    assert_ne!(
        Phoneme::parse("AA").unwrap().viseme(),
        Phoneme::parse("IY").unwrap().viseme()
    );
}

#[test]
fn textgrid_long_form_from_mfa() {
    let a = AlignmentFormat::TextGrid.parse(MFA_LONG, &opts()).unwrap();
    assert_eq!(symbols(&a), ["SIL", "W", "IY", "SIL", "M"]);
    assert_eq!(a.segments()[2].start, 0.42);
    assert_eq!(a.end(), 1.2);
}

#[test]
fn textgrid_short_form_equals_long_form() {
    let long = AlignmentFormat::TextGrid.parse(MFA_LONG, &opts()).unwrap();
    let short = AlignmentFormat::TextGrid.parse(SHORT, &opts()).unwrap();
    assert_eq!(long, short);
}

#[test]
fn textgrid_utf16_is_decoded() {
    let mut bytes = vec![0xFF, 0xFE];
    bytes.extend(MFA_LONG.encode_utf16().flat_map(|u| u.to_le_bytes()));
    let dir = tempfile::tempdir().unwrap();
    let p = crate::common::write(dir.path(), "u.TextGrid", bytes);
    assert_eq!(read_alignment(&p, &opts()).unwrap().len(), 5);
}

#[test]
fn missing_tier_lists_the_tiers() {
    let o = AlignmentOptions {
        tier: Some("phonemes".into()),
        ..opts()
    };
    let e = AlignmentFormat::TextGrid.parse(MFA_LONG, &o).unwrap_err();
    assert!(e.msg.contains("\"words\", \"phones\""), "{}", e.msg);
}

fn sample_alignment() -> Alignment {
    let p = |s| Phoneme::parse(s).unwrap();
    Alignment::new(vec![
        Segment {
            phoneme: p("SIL"),
            start: 0.0,
            end: 0.125,
        },
        Segment {
            phoneme: p("HH"),
            start: 0.125,
            end: 0.2,
        },
        Segment {
            phoneme: p("AH"),
            start: 0.2,
            end: 0.3125,
        },
        Segment {
            phoneme: p("L"),
            start: 0.3125,
            end: 0.375,
        },
        Segment {
            phoneme: p("OW"),
            start: 0.375,
            end: 0.6,
        },
    ])
    .unwrap()
}

#[test]
fn every_format_round_trips() {
    let a = sample_alignment();
    let dir = tempfile::tempdir().unwrap();
    for ext in ["TextGrid", "lab", "PHN", "json"] {
        let p = dir.path().join(format!("a.{ext}"));
        write_alignment(&p, &a, &opts()).unwrap();
        let back = read_alignment(&p, &opts()).unwrap();
        assert_eq!(symbols(&back), symbols(&a), "{ext}");
        for (x, y) in back.segments().iter().zip(a.segments()) {
            // .lab rounds to 100 ns, .PHN to one sample at 16 kHz; the others are exact.
            let tol = match ext {
                "lab" => 1e-7,
                "PHN" => 1.0 / 16000.0,
                _ => 0.0,
            };
            assert!(
                (x.start - y.start).abs() <= tol && (x.end - y.end).abs() <= tol,
                "{ext}: {x:?} vs {y:?}"
            );
        }
    }
}

#[test]
fn htk_festival_and_timit_units() {
    let htk = AlignmentFormat::HtkLab
        .parse(
            "0 3000000 sil\n3000000 4200000 w\n4200000 6100000 iy1 -12.5\n",
            &opts(),
        )
        .unwrap();
    assert_eq!(htk.segments()[1].start, 0.3);
    assert_eq!(symbols(&htk), ["SIL", "W", "IY"]);
    let fest = AlignmentFormat::HtkLab
        .parse(
            "separator ;\nnfields 1\n#\n  0.300 125 pau\n  0.420 125 w\n  0.610 125 iy\n",
            &opts(),
        )
        .unwrap();
    assert_eq!(htk.segments().len(), fest.segments().len());
    assert_eq!(fest.segments()[1].start, 0.3);
    let timit = AlignmentFormat::TimitPhn
        .parse(
            "0 2400 h#\n2400 3200 bcl\n3200 4000 b\n4000 6400 ix\n",
            &opts(),
        )
        .unwrap();
    assert_eq!(symbols(&timit), ["SIL", "B", "B", "IH"]);
    assert_eq!(timit.segments()[1].start, 0.15);
}

#[test]
fn unknown_labels_and_bad_order_name_the_line() {
    let e = AlignmentFormat::HtkLab
        .parse("0 100 sil\n100 200 xx\n", &opts())
        .unwrap_err();
    assert_eq!(e.pos, "line 2");
    assert!(e.msg.contains("'xx'"), "{}", e.msg);
    let e = AlignmentFormat::HtkLab
        .parse("0 300 sil\n200 400 aa\n", &opts())
        .unwrap_err();
    assert!(e.msg.contains("overlaps") && e.pos == "line 2", "{e}");
    let e = AlignmentFormat::HtkLab
        .parse("500 600 sil\n100 200 aa\n", &opts())
        .unwrap_err();
    assert!(e.msg.contains("not sorted"), "{e}");
}

#[test]
fn segment_lookup_by_time() {
    let a = sample_alignment();
    assert_eq!(a.at(0.25).unwrap().phoneme.symbol(), "AH");
    assert_eq!(a.at(0.3125).unwrap().phoneme.symbol(), "L");
    assert!(a.at(0.7).is_none());
}

#[test]
fn praat_variants_and_mfa_speaker_tiers() {
    let short_old = SHORT.replacen("\"ooTextFile\"", "\"ooTextFile short\"", 1);
    assert_eq!(
        AlignmentFormat::TextGrid
            .parse(&short_old, &opts())
            .unwrap()
            .len(),
        5
    );
    let speaker = MFA_LONG.replace("name = \"phones\"", "name = \"spk1 - phones\"");
    assert_eq!(
        symbols(&AlignmentFormat::TextGrid.parse(&speaker, &opts()).unwrap())[1],
        "W"
    );
    let chrono = "File type = \"ooTextFile\"\nObject class = \"TextGrid\" chronological\n0 1\n";
    let e = AlignmentFormat::TextGrid
        .parse(chrono, &opts())
        .unwrap_err();
    assert!(e.msg.contains("chronological"), "{e}");
    let point = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n0\n1\n<exists>\n2\n\"TextTier\"\n\"phones\"\n0\n1\n0\n\"IntervalTier\"\n\"words\"\n0\n1\n1\n0\n1\n\"hello\"\n";
    let e = AlignmentFormat::TextGrid.parse(point, &opts()).unwrap_err();
    assert!(e.msg.contains("point tier"), "{e}");
}

#[test]
fn htk_optional_times_zero_length_and_festival_extras() {
    // `[start [end]] name`: a lone time is the start; `t t sp` has no length and is dropped.
    let lab = "0 sil\n3000000 w\n4200000 4200000 sp\n4200000 6100000 iy\n";
    let a = AlignmentFormat::HtkLab.parse(lab, &opts()).unwrap();
    assert_eq!(symbols(&a), ["SIL", "W", "IY"]);
    assert_eq!((a.segments()[0].end, a.segments()[1].end), (0.3, 0.42));
    let fest = AlignmentFormat::HtkLab
        .parse("#\n0.3 125 pau ; score 1\n0.5 125 aa\n", &opts())
        .unwrap();
    assert_eq!(symbols(&fest), ["SIL", "AA"]);
    assert!(
        AlignmentFormat::HtkLab
            .parse("\n\n", &opts())
            .unwrap_err()
            .msg
            .contains("no segments")
    );
    assert!(
        Phoneme::parse("1").is_none(),
        "digits alone are not a stress-marked phone"
    );
}

#[test]
fn timit_needs_a_positive_rate_names_lines_and_drops_sub_sample_segments() {
    let good = "0 2400 h#\n2400 3200 aa\n";
    for rate in [0.0, -16000.0, f64::NAN, f64::INFINITY] {
        let o = AlignmentOptions {
            sample_rate: rate,
            ..opts()
        };
        let e = AlignmentFormat::TimitPhn.parse(good, &o).unwrap_err();
        assert!(
            e.msg.contains("sample rate must be positive"),
            "{rate}: {e}"
        );
    }
    let e = AlignmentFormat::TimitPhn
        .parse("0 2400 h#\n\n2400 x aa\n", &opts())
        .unwrap_err();
    assert_eq!(e.pos, "line 3", "{e}");
    // A segment shorter than half a sample has no sample of its own: not written.
    let a = Alignment::new(vec![
        Segment {
            phoneme: Phoneme::silence(),
            start: 0.0,
            end: 0.00001,
        },
        Segment {
            phoneme: Phoneme::parse("AA").unwrap(),
            start: 0.00001,
            end: 0.5,
        },
    ])
    .unwrap();
    let mut out = Vec::new();
    AlignmentFormat::TimitPhn
        .write(&a, &opts(), &mut out)
        .unwrap();
    assert_eq!(String::from_utf8(out).unwrap(), "0 8000 aa\n");
}
