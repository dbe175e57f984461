//! C3D files built byte by byte from the c3d.org specification (not by our
//! writer): which parameter wins, integer and float points, analog words,
//! record order, labels and metadata, and every refusal with its reason.

use facepem::mocap::c3d::parse;
use facepem::take::Take;

/// One parameter record: group, name, type (−1 char, 1 byte, 2 int16, 4 float), dims, data.
#[derive(Clone)]
struct P(String, String, i8, Vec<u8>, Vec<u8>);

fn int16(g: &str, n: &str, v: &[i16]) -> P {
    let dims = if v.len() == 1 {
        vec![]
    } else {
        vec![v.len() as u8]
    };
    P(
        g.into(),
        n.into(),
        2,
        dims,
        v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    )
}

fn float(g: &str, n: &str, v: f32) -> P {
    P(g.into(), n.into(), 4, vec![], v.to_le_bytes().to_vec())
}

fn chars(g: &str, n: &str, s: &[&str]) -> P {
    let w = s.iter().map(|s| s.len()).max().unwrap_or(1).max(1);
    let data = s
        .iter()
        .flat_map(|s| format!("{s:w$}").into_bytes())
        .collect();
    let dims = if s.len() == 1 {
        vec![w as u8]
    } else {
        vec![w as u8, s.len() as u8]
    };
    P(g.into(), n.into(), -1, dims, data)
}

/// A C3D file: header words, parameters and the raw data section.
#[derive(Clone)]
struct C3d {
    params: Vec<P>,
    points: u16,
    analog_words: u16,
    first: u16,
    last: u16,
    scale: f32,
    rate: f32,
    processor: u8,
    /// Header word 9; `None`: the block right after the parameters.
    data_block: Option<u16>,
    /// Blocks of zeros between the parameters and the data.
    gap_blocks: usize,
    groups_last: bool,
    /// The two bytes that end the parameter records.
    end: [u8; 2],
    data: Vec<u8>,
}

/// `frames × markers` float points `(x, y, z, residual)`.
fn float_file(frames: &[Vec<[f32; 4]>]) -> C3d {
    let m = frames[0].len() as i16;
    C3d {
        params: vec![
            int16("POINT", "USED", &[m]),
            float("POINT", "SCALE", -1.0),
            float("POINT", "RATE", 120.0),
        ],
        points: m as u16,
        analog_words: 0,
        first: 1,
        last: frames.len() as u16,
        scale: -1.0,
        rate: 120.0,
        processor: 84,
        data_block: None,
        gap_blocks: 0,
        groups_last: false,
        end: [0, 0],
        data: frames
            .iter()
            .flatten()
            .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
            .collect(),
    }
}

impl C3d {
    fn with(mut self, p: P) -> C3d {
        self.params.retain(|q| (&q.0, &q.1) != (&p.0, &p.1));
        self.params.push(p);
        self
    }

    fn without(mut self, g: &str, n: &str) -> C3d {
        self.params
            .retain(|q| (q.0.as_str(), q.1.as_str()) != (g, n));
        self
    }

    fn section(&self) -> Vec<u8> {
        let mut groups: Vec<&str> = vec![];
        for p in &self.params {
            if !groups.contains(&p.0.as_str()) {
                groups.push(&p.0);
            }
        }
        let id = |g: &str| groups.iter().position(|x| *x == g).unwrap() as i8 + 1;
        let group_records: Vec<u8> = groups
            .iter()
            .flat_map(|g| {
                let mut r = vec![g.len() as u8, (-id(g)) as u8];
                r.extend(g.bytes());
                r.extend(3i16.to_le_bytes());
                r.push(0);
                r
            })
            .collect();
        let param_records: Vec<u8> = self
            .params
            .iter()
            .flat_map(|P(g, n, kind, dims, data)| {
                let mut r = vec![n.len() as u8, id(g) as u8];
                r.extend(n.bytes());
                r.extend(((4 + dims.len() + data.len() + 1) as i16).to_le_bytes());
                r.push(*kind as u8);
                r.push(dims.len() as u8);
                r.extend(dims);
                r.extend(data);
                r.push(0);
                r
            })
            .collect();
        let mut s = vec![1, 0x50, 0, self.processor];
        if self.groups_last {
            s.extend(param_records);
            s.extend(group_records);
        } else {
            s.extend(group_records);
            s.extend(param_records);
        }
        s.extend(self.end);
        let blocks = s.len().div_ceil(512);
        s[2] = blocks as u8;
        s.resize(blocks * 512, 0);
        s
    }

    fn bytes(&self) -> Vec<u8> {
        let section = self.section();
        let data_block = 2 + section.len() / 512 + self.gap_blocks;
        let mut h = vec![0u8; 512];
        h[0] = 2;
        h[1] = 0x50;
        let words = [
            (1, self.points),
            (2, self.analog_words),
            (3, self.first),
            (4, self.last),
            (8, self.data_block.unwrap_or(data_block as u16)),
        ];
        for (w, v) in words {
            h[2 * w..2 * w + 2].copy_from_slice(&v.to_le_bytes());
        }
        h[12..16].copy_from_slice(&self.scale.to_le_bytes());
        h[20..24].copy_from_slice(&self.rate.to_le_bytes());
        let mut out = h;
        out.extend(section);
        out.resize((data_block - 1) * 512, 0);
        out.extend(&self.data);
        out.resize(out.len().div_ceil(512) * 512, 0);
        out
    }

    fn read(&self) -> Take {
        parse(&self.bytes()).unwrap_or_else(|e| panic!("{e}"))
    }

    fn refused(&self) -> String {
        match parse(&self.bytes()) {
            Ok(t) => panic!("read {} frames of {} markers", t.n_frames(), t.n_markers()),
            Err(e) => e.to_string(),
        }
    }
}

/// `n` frames of `m` markers at distinct, exactly representable positions.
fn points(n: usize, m: usize) -> Vec<Vec<[f32; 4]>> {
    (0..n)
        .map(|f| {
            (0..m)
                .map(|j| [f as f32 + 0.5, j as f32 * 2.0, -(f as f32) * 0.25, 0.0])
                .collect()
        })
        .collect()
}

#[test]
fn the_frame_count_comes_from_long_frames_then_trial_fields_then_point_frames_then_the_header() {
    let base = float_file(&points(9, 2));
    // The header alone: first 3, last 8 → six frames.
    let mut h = base.clone();
    (h.first, h.last) = (3, 8);
    assert_eq!(h.read().n_frames(), 6);
    let frames = h.clone().with(int16("POINT", "FRAMES", &[5]));
    assert_eq!(
        frames.read().n_frames(),
        5,
        "POINT:FRAMES before the header"
    );
    let trial = frames
        .clone()
        .with(int16("TRIAL", "ACTUAL_START_FIELD", &[2, 0]))
        .with(int16("TRIAL", "ACTUAL_END_FIELD", &[5, 0]));
    assert_eq!(
        trial.read().n_frames(),
        4,
        "TRIAL fields before POINT:FRAMES"
    );
    let long = trial.clone().with(float("POINT", "LONG_FRAMES", 7.0));
    assert_eq!(long.read().n_frames(), 7, "LONG_FRAMES first");
    // Fields ending before they start, or not integers, are ignored.
    let backwards = frames
        .clone()
        .with(int16("TRIAL", "ACTUAL_START_FIELD", &[5, 0]))
        .with(int16("TRIAL", "ACTUAL_END_FIELD", &[2, 0]));
    assert_eq!(backwards.read().n_frames(), 5);
    let as_floats = frames
        .clone()
        .with(P(
            "TRIAL".into(),
            "ACTUAL_START_FIELD".into(),
            4,
            vec![2],
            [1.0f32, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect(),
        ))
        .with(P(
            "TRIAL".into(),
            "ACTUAL_END_FIELD".into(),
            4,
            vec![2],
            [3.0f32, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect(),
        ));
    assert_eq!(as_floats.read().n_frames(), 5);
    let one_word = frames
        .clone()
        .with(int16("TRIAL", "ACTUAL_START_FIELD", &[1]))
        .with(int16("TRIAL", "ACTUAL_END_FIELD", &[3]));
    assert_eq!(one_word.read().n_frames(), 5, "a field is two words");
    // The high word counts 65,536 frames: too many for this file's data.
    let high = frames
        .clone()
        .with(int16("TRIAL", "ACTUAL_START_FIELD", &[1, 0]))
        .with(int16("TRIAL", "ACTUAL_END_FIELD", &[1, 1]));
    assert!(
        high.refused().contains("65537 frames"),
        "{}",
        high.refused()
    );
    // A float POINT:FRAMES is not a count.
    let f = h.clone().with(float("POINT", "FRAMES", 2.0));
    assert_eq!(f.read().n_frames(), 6);
    // The points themselves, frame by frame.
    let t = long.read();
    for fr in 0..7 {
        for j in 0..2 {
            assert_eq!(
                t.point(fr, j),
                [fr as f64 + 0.5, j as f64 * 2.0, -(fr as f64) * 0.25]
            );
        }
    }
}

#[test]
fn integer_points_are_scaled_analog_words_skipped_and_negative_residuals_missing() {
    // Two markers, integer storage at 0.5 mm per unit, 3 analog words per frame.
    let (n, m, analog) = (4usize, 2usize, 3usize);
    let mut data = vec![];
    for f in 0..n {
        for j in 0..m {
            let residual: i16 = if (f, j) == (2, 1) { -1 } else { 0 };
            for v in [f as i16 * 10 - 7, j as i16 * 3, -(f as i16), residual] {
                data.extend(v.to_le_bytes());
            }
        }
        for a in 0..analog {
            data.extend((1000 + a as i16).to_le_bytes());
        }
    }
    let mut c = float_file(&points(n, m)).with(float("POINT", "SCALE", 0.5));
    c.scale = 0.5;
    c.analog_words = analog as u16;
    c.data = data;
    let t = c.read();
    assert_eq!((t.n_frames(), t.n_markers()), (4, 2));
    for f in 0..n {
        for j in (0..m).filter(|&j| (f, j) != (2, 1)) {
            assert_eq!(
                t.point(f, j),
                [
                    (f as f64 * 10.0 - 7.0) * 0.5,
                    j as f64 * 1.5,
                    -(f as f64) * 0.5
                ],
                "f{f} m{j}"
            );
        }
        assert_eq!([t.is_valid(f, 0), t.is_valid(f, 1)], [true, f != 2]);
    }
    // A negative scale means floats; the magnitude does not scale them.
    let mut fl = float_file(&points(3, 1)).with(float("POINT", "SCALE", -0.01));
    fl.data = [
        [1.0f32, 2.0, 3.0, 0.0],
        [4.0, 5.0, 6.0, -1.0],
        [7.0, 8.0, 9.0, 0.5],
    ]
    .iter()
    .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
    .collect();
    let t = fl.read();
    assert_eq!(t.point(2, 0), [7.0, 8.0, 9.0]);
    assert!(
        t.is_valid(0, 0) && !t.is_valid(1, 0) && t.is_valid(2, 0),
        "residual −1 is missing, 0.5 is not"
    );
    // An infinite residual marks it missing too.
    fl.data[12..16].copy_from_slice(&f32::INFINITY.to_le_bytes());
    assert!(!fl.read().is_valid(0, 0));
}

#[test]
fn units_rates_and_the_data_start_come_from_the_parameters() {
    let base = float_file(&points(2, 1));
    for (units, mm) in [("mm", 1.0), ("cm", 10.0), ("M", 1000.0), ("", 1.0)] {
        let t = base.clone().with(chars("POINT", "UNITS", &[units])).read();
        assert_eq!(
            t.point(1, 0),
            [1.5 * mm, 0.0, -0.25 * mm],
            "units '{units}'"
        );
    }
    let inch = base
        .clone()
        .with(chars("POINT", "UNITS", &["in"]))
        .refused();
    assert!(inch.contains("'in' is not mm, cm or m"), "{inch}");
    // POINT:RATE wins over the header; without it the header's is used.
    let mut r = base.clone().with(float("POINT", "RATE", 60.0));
    r.rate = 250.0;
    assert_eq!(r.read().fps(), 60.0);
    assert_eq!(r.clone().without("POINT", "RATE").read().fps(), 250.0);
    r.rate = 0.0;
    let no_rate = r.clone().without("POINT", "RATE").refused();
    assert!(no_rate.contains("not a positive number"), "{no_rate}");
    assert!(
        r.clone()
            .with(float("POINT", "RATE", -5.0))
            .refused()
            .contains("RATE")
    );
    // POINT:DATA_START wins over header word 9 (here pointing at zeros).
    let mut moved = base.clone();
    moved.gap_blocks = 2;
    let right = (2 + moved.section().len() / 512 + 2) as i16;
    moved.data_block = Some(right as u16 - 2);
    assert_ne!(
        moved.read().point(1, 0),
        [1.5, 0.0, -0.25],
        "the header's block holds zeros"
    );
    let t = moved
        .clone()
        .with(int16("POINT", "DATA_START", &[right]))
        .read();
    assert_eq!(t.point(1, 0), [1.5, 0.0, -0.25]);
    let early = base
        .clone()
        .with(int16("POINT", "DATA_START", &[1]))
        .refused();
    assert!(early.contains("data section starts at block 1"), "{early}");
}

#[test]
fn parameter_records_are_read_in_any_order_in_any_case_and_locked() {
    let mut c = float_file(&points(3, 2)).with(chars("POINT", "LABELS", &["Nose", "Chin"]));
    c.groups_last = true;
    // A record with a zero name length or a zero id ends the parameters.
    for end in [[0, 1], [4, 0]] {
        let mut e = c.clone();
        e.end = end;
        assert_eq!(e.read().labels(), ["Nose", "Chin"], "ended by {end:?}");
    }
    assert_eq!(
        c.read().labels(),
        ["Nose", "Chin"],
        "groups after their parameters"
    );
    // Lower-case names, and a negative name length (a locked parameter).
    let mut bytes = c.bytes();
    let at = bytes.windows(6).position(|w| w == b"LABELS").unwrap();
    bytes[at..at + 6].copy_from_slice(b"labels");
    assert_eq!(bytes[at - 2], 6);
    bytes[at - 2] = (-6i8) as u8;
    assert_eq!(parse(&bytes).unwrap().labels(), ["Nose", "Chin"]);
    // A parameter of a group that is never defined is ignored.
    let mut orphan = bytes.clone();
    orphan[at - 1] = 9;
    assert_eq!(parse(&orphan).unwrap().labels(), ["M001", "M002"]);
    // LABELS2 continues LABELS; names past POINT:USED are dropped, missing ones numbered.
    let split = float_file(&points(2, 4))
        .with(chars("POINT", "LABELS", &["A", "B"]))
        .with(chars("POINT", "LABELS2", &["C", "D", "E"]));
    assert_eq!(split.read().labels(), ["A", "B", "C", "D"]);
    let short = float_file(&points(2, 4)).with(chars("POINT", "LABELS", &["A", "", "C"]));
    assert_eq!(short.read().labels(), ["A", "M002", "C", "M004"]);
    let gap = split
        .clone()
        .without("POINT", "LABELS")
        .with(chars("POINT", "LABELS3", &["Z"]));
    assert_eq!(
        gap.read().labels(),
        ["M001", "M002", "M003", "M004"],
        "LABELS2 without LABELS is not read"
    );
}

#[test]
fn metadata_comes_from_the_facepem_group_then_subjects() {
    let base = float_file(&points(2, 1));
    let t = base
        .clone()
        .with(chars("SUBJECTS", "NAMES", &["", "Ann", "Bo"]))
        .read();
    assert_eq!(
        t.meta.actor.as_deref(),
        Some("Ann"),
        "the first non-blank subject"
    );
    let t = base
        .clone()
        .with(chars("SUBJECTS", "NAMES", &["Ann"]))
        .with(chars("FACEPEM", "ACTOR", &["Cy"]))
        .with(chars("FACEPEM", "SENTENCE", &["s07"]))
        .with(chars("FACEPEM", "TEXT", &["hello there"]))
        .with(chars("FACEPEM", "EMOTION", &["sad"]))
        .with(chars("FACEPEM", "SYNTHETIC", &["yes"]))
        .read();
    assert_eq!(t.meta.actor.as_deref(), Some("Cy"));
    assert_eq!(t.meta.sentence.as_deref(), Some("s07"));
    assert_eq!(t.meta.text.as_deref(), Some("hello there"));
    assert_eq!(t.meta.emotion.map(|e| e.name()), Some("sad"));
    assert!(t.meta.synthetic);
    let t = base
        .clone()
        .with(chars("FACEPEM", "SYNTHETIC", &["no"]))
        .with(chars("FACEPEM", "ACTOR", &[" "]))
        .read();
    assert!(
        !t.meta.synthetic && t.meta.actor.is_none(),
        "a blank actor is none"
    );
    // Metadata in the wrong type is not read as text.
    let t = base.clone().with(int16("FACEPEM", "ACTOR", &[65])).read();
    assert!(t.meta.actor.is_none());
}

#[test]
fn malformed_c3d_files_are_refused_with_their_reason() {
    let base = float_file(&points(3, 2));
    let cases: Vec<(C3d, &str)> = vec![
        (
            base.clone().with(float("POINT", "USED", 2.0)),
            "POINT:USED is not an integer",
        ),
        (
            base.clone()
                .with(P("POINT".into(), "USED".into(), 2, vec![0], vec![])),
            "POINT:USED is not an integer",
        ),
        (
            base.clone().without("POINT", "USED"),
            "POINT:USED is missing",
        ),
        (
            base.clone().without("POINT", "SCALE"),
            "POINT:SCALE is missing",
        ),
        (
            base.clone().with(float("POINT", "SCALE", 0.0)),
            "not a non-zero number",
        ),
        (
            base.clone().with(float("POINT", "SCALE", f32::NAN)),
            "not a non-zero number",
        ),
        (
            base.clone()
                .with(P("POINT".into(), "X".into(), 3, vec![], vec![0; 3])),
            "type 3 is not one of",
        ),
        (
            base.clone().with(int16("POINT", "USED", &[3])),
            "the header says 2 3D points but POINT:USED says 3",
        ),
        (
            base.clone()
                .with(P("POINT".into(), "BIG".into(), 4, vec![255; 4], vec![])),
            "truncated: parameter data needs 16913002500 bytes",
        ),
        (
            base.clone()
                .with(P("POINT".into(), "BIG".into(), 4, vec![255; 8], vec![])),
            "parameter dimensions are too large",
        ),
    ];
    for (c, needle) in &cases {
        let e = c.refused();
        assert!(e.contains(needle), "{e} (wanted {needle})");
    }
    // Record errors name their byte: the dimension count, the data.
    for (dims, at, needle) in [
        (vec![255u8; 8], 3 + 2 + 1, "too large"),
        (vec![255; 4], 3 + 2 + 2 + 4, "truncated"),
    ] {
        let c = base
            .clone()
            .with(P("POINT".into(), "BIG".into(), 4, dims, vec![]));
        let name = c.bytes().windows(3).position(|w| w == b"BIG").unwrap();
        let e = c.refused();
        assert!(
            e.starts_with(&format!("byte {}: ", name + at)) && e.contains(needle),
            "{e}"
        );
    }
    let mut none = base.clone().with(int16("POINT", "USED", &[0]));
    none.points = 0;
    assert!(none.refused().contains("no 3D points"));
    let mut empty = base.clone();
    (empty.first, empty.last) = (5, 4);
    assert!(empty.refused().contains("no frames"));
    let mut cut = base.clone();
    cut.last = 200;
    assert!(
        cut.refused().contains("200 frames of 2 points"),
        "{}",
        cut.refused()
    );
    for (p, needle) in [
        (85u8, "DEC"),
        (86, "MIPS"),
        (83, "unknown processor type 83"),
    ] {
        let mut c = base.clone();
        c.processor = p;
        let e = c.refused();
        assert!(
            e.contains(needle) && e.starts_with("byte 515:"),
            "{needle} at the processor byte: {e}"
        );
    }
    let mut bytes = base.bytes();
    bytes[0] = 1;
    assert!(
        parse(&bytes)
            .unwrap_err()
            .to_string()
            .contains("block 1 (must be 2 or later)")
    );
    let mut bytes = base.bytes();
    bytes[1] = 0x51;
    assert!(parse(&bytes).unwrap_err().to_string().contains("0x51"));
    assert!(
        parse(&base.bytes()[..511])
            .unwrap_err()
            .to_string()
            .contains("511 bytes")
    );
}

fn take_of(markers: usize, frames: usize, label: impl Fn(usize) -> String) -> Take {
    Take::new(
        100.0,
        (0..markers).map(label).collect(),
        vec![1.0; markers * frames * 3],
        vec![true; markers * frames],
    )
    .unwrap()
}

fn written(take: &Take) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    facepem::mocap::c3d::write(take, facepem::mocap::PointStorage::Float, &mut out).map(|_| out)
}

#[test]
fn the_writer_refuses_what_c3d_cannot_hold_and_drops_what_it_cannot_spell() {
    let e = written(&take_of(65_536, 1, |i| format!("{i}"))).unwrap_err();
    assert_eq!(e, "C3D holds at most 65535 points");
    // 600 labels of 255 characters need more than 255 parameter blocks.
    let e = written(&take_of(600, 1, |i| format!("{i:0>255}"))).unwrap_err();
    assert!(e.contains("more than C3D's 255"), "{e}");
    let fits = written(&take_of(400, 1, |i| format!("{i:0>255}"))).unwrap();
    assert_eq!(
        parse(&fits).unwrap().n_markers(),
        400,
        "400 such labels fit"
    );
    // An actor C3D cannot spell (not ASCII, or past 255 characters) is left out.
    for actor in ["Zoë".to_string(), "A".repeat(300)] {
        let mut t = take_of(2, 3, |i| format!("m{i}"));
        t.meta.actor = Some(actor.clone());
        let back = parse(&written(&t).unwrap()).unwrap();
        assert_eq!(back.meta.actor, None, "{actor}");
        assert_eq!(back.labels(), ["m0", "m1"]);
    }
    let mut t = take_of(1, 2, |_| "a".into());
    t.meta.actor = Some("B".repeat(255));
    assert_eq!(
        parse(&written(&t).unwrap()).unwrap().meta.actor,
        Some("B".repeat(255))
    );
}
