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
    // A grid of words only (GRID's, a word-level aligner's): phones placed
    // inside each word, silence kept; asked for a phone tier, it is refused.
    let words = point
        .replace("2\n\"TextTier\"\n\"phones\"\n0\n1\n0\n", "1\n")
        .replace(
            "1\n0\n1\n\"hello\"\n",
            "2\n0\n0.2\n\"sil\"\n0.2\n1\n\"hello\"\n",
        );
    let a = AlignmentFormat::TextGrid.parse(&words, &opts()).unwrap();
    assert_eq!(symbols(&a), ["SIL", "HH", "AH", "L", "OW"]);
    assert_eq!((a.segments()[1].start, a.end()), (0.2, 1.0));
    let strict = facepem::phoneme::formats::AlignmentOptions {
        tier: Some("phones".into()),
        ..opts()
    };
    let e = AlignmentFormat::TextGrid
        .parse(&words, &strict)
        .unwrap_err();
    assert!(e.msg.contains("no interval tier named \"phones\""), "{e}");
    let unknown = words.replace("hello", "qxzzy");
    let e = AlignmentFormat::TextGrid
        .parse(&unknown, &opts())
        .unwrap_err();
    assert!(e.msg.contains("qxzzy") && e.msg.contains("CMUdict"), "{e}");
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

#[test]
fn textgrid_errors_name_their_line_and_its_counts_and_tiers_are_checked() {
    let parse = |text: &str| AlignmentFormat::TextGrid.parse(text, &opts());
    let line_of = |text: &str, needle: &str| {
        format!(
            "line {}",
            text[..text.find(needle).unwrap()].matches('\n').count() + 1
        )
    };
    // An unknown label is named at its own line, also after a label that
    // spans two lines.
    let bad = MFA_LONG.replace("\"IY1\"", "\"QQ\"");
    assert_eq!(parse(&bad).unwrap_err().pos, line_of(&bad, "\"QQ\""));
    let spanning = bad.replace("meet\"", "\nmeet\"");
    assert_eq!(
        parse(&spanning).unwrap_err().pos,
        line_of(&spanning, "\"QQ\"")
    );
    // Counts are whole, not negative, at most ten million.
    for size in ["2.5", "-1", "10000001"] {
        let e = parse(&MFA_LONG.replacen("size = 2", &format!("size = {size}"), 1)).unwrap_err();
        assert!(
            e.msg.contains("must be a whole number"),
            "{size}: {}",
            e.msg
        );
    }
    let e = parse(&MFA_LONG.replacen("size = 2", "size = 10000000", 1)).unwrap_err();
    assert!(
        !e.msg.contains("whole number"),
        "ten million tiers are allowed, then missed: {}",
        e.msg
    );
    let e = parse(&MFA_LONG.replace("<exists>", "<absent>")).unwrap_err();
    assert!(e.msg.contains("has no tiers"), "{}", e.msg);
    let e = parse(&MFA_LONG.replace("<exists>", "<maybe>")).unwrap_err();
    assert!(e.msg.contains("expected <exists> or <absent>"), "{}", e.msg);
    // Praat's `!` comments run to the line's end, numbers and all.
    let commented = SHORT.replacen("\n0\n1.2\n", "\n0 ! from 0 s\n1.2 ! to 1.2 s, 2 tiers\n", 1);
    assert_ne!(commented, SHORT);
    assert_eq!(parse(&commented).unwrap(), parse(SHORT).unwrap());
}

#[test]
fn a_long_textgrid_with_gaps_round_trips() {
    // Twelve phones, every third followed by a gap: intervals numbered past
    // 9 ("intervals [12]") and empty intervals written for the gaps.
    let symbols_in = [
        "HH", "AH", "L", "OW", "W", "ER", "L", "D", "IY", "M", "B", "P",
    ];
    let mut segments = Vec::new();
    let mut t = 0.0;
    for (i, s) in symbols_in.iter().enumerate() {
        segments.push(Segment {
            phoneme: Phoneme::parse(s).unwrap(),
            start: t,
            end: t + 0.0625,
        });
        t += if i % 3 == 2 { 0.125 } else { 0.0625 };
    }
    let a = Alignment::new(segments).unwrap();
    let mut text = Vec::new();
    AlignmentFormat::TextGrid
        .write(&a, &opts(), &mut text)
        .unwrap();
    let text = String::from_utf8(text).unwrap();
    assert!(text.contains("intervals [15]:"), "{text}");
    let back = AlignmentFormat::TextGrid.parse(&text, &opts()).unwrap();
    let spoken: Vec<&Segment> = back
        .segments()
        .iter()
        .filter(|s| !s.phoneme.is_silence())
        .collect();
    assert_eq!(spoken.len(), 12);
    for (x, y) in spoken.iter().zip(a.segments()) {
        assert_eq!((x.phoneme, x.start, x.end), (y.phoneme, y.start, y.end));
    }
    let gaps: Vec<(f64, f64)> = back
        .segments()
        .iter()
        .filter(|s| s.phoneme.is_silence())
        .map(|s| (s.start, s.end))
        .collect();
    assert_eq!(gaps, [(0.1875, 0.25), (0.4375, 0.5), (0.6875, 0.75)]);
}
