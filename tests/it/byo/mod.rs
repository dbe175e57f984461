//! Bring your own corpus (issue 10): a corpus written by independent tools
//! (takes by the PyPI `c3d` package, MFA-style TextGrids by `praatio`) in a
//! marker layout of its own, imported and run through every command.
//! Skipped (named in the test names) only where python3 or its packages are
//! missing; under CI that is a failure.

mod problems;

use crate::common::{facepem, path_str, stderr, stdout};
use facepem::layout::MarkerLayout;
use facepem::mocap::{ReadOptions, read_take};
use std::path::{Path, PathBuf};
use std::process::Command;

const SENTENCE: &str = "The old clock stopped at noon.";

/// Runs python3 with `args`; `None` (after the skip notice) when python3 or
/// the test requirements are missing.
fn python(args: &[&str]) -> Option<String> {
    let probe = Command::new("python3")
        .args(["-c", "import c3d, praatio, numpy"])
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        crate::common::skip(
            "bring-your-own corpus: python3 with c3d, praatio and numpy is missing (pip install -r tests/requirements.txt)",
        );
        return None;
    }
    let out = Command::new("python3")
        .args(args)
        .output()
        .expect("python3");
    assert!(
        out.status.success(),
        "python failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8(out.stdout).unwrap())
}

/// The lab's files, written once per test binary: `(dir, summary)`.
fn lab() -> Option<&'static (tempfile::TempDir, serde_json::Value)> {
    static LAB: std::sync::OnceLock<Option<(tempfile::TempDir, serde_json::Value)>> =
        std::sync::OnceLock::new();
    LAB.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let src = crate::common::generate_corpus(dir.path(), 3, 2);
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        let script = here.join("tests/it/byo/make_corpus.py");
        let layout = here.join("models/layouts/facepem-103.json");
        let lab = dir.path().join("lab");
        let out = python(&[
            path_str(&script),
            path_str(&src),
            path_str(&lab),
            path_str(&layout),
        ])?;
        Some((dir, serde_json::from_str(&out).unwrap()))
    })
    .as_ref()
}

fn lab_dir() -> Option<PathBuf> {
    lab().map(|(d, _)| d.path().join("lab"))
}

/// `corpus import` of the lab's files into `out` (with ratings when asked).
fn import(lab: &Path, out: &Path, ratings: bool) -> std::process::Output {
    let takes = format!("{}/mocap/*.c3d", lab.display());
    let grids = format!("{}/aligned/*.TextGrid", lab.display());
    let (labels, layout) = (lab.join("labels.csv"), lab.join("lab-layout.json"));
    let rated = lab.join("ratings.csv");
    let mut args = vec![
        "corpus",
        "import",
        "--takes",
        &takes,
        "--alignments",
        &grids,
        "--labels",
        path_str(&labels),
        "--layout",
        path_str(&layout),
        "--out",
        path_str(out),
        "--json",
    ];
    if ratings {
        args.extend(["--ratings", path_str(&rated)]);
    }
    facepem(&args)
}

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_str(&stdout(o)).unwrap()
}

#[test]
fn a_corpus_written_by_c3d_and_praatio_in_its_own_layout_runs_every_command_unless_python_is_missing()
 {
    let Some(lab) = lab_dir() else { return };
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("imported");
    let r = json(&import(&lab, &corpus, true));
    assert_eq!(r["takes"], 18, "{r}");
    assert_eq!(r["neutral"], 3);
    assert_eq!(r["actors"], serde_json::json!(["spk1", "spk2", "spk3"]));
    assert_eq!(
        (r["layout"].as_str(), r["markers"].as_u64()),
        (Some("lab-53"), Some(53))
    );
    assert_eq!(r["ratings"], 18 * 30);

    // The import kept every sample and phone, with markers in layout order
    // (the lab stored them reversed).
    let c = facepem::corpus::Corpus::load(&corpus).unwrap();
    let layout = c.layout().unwrap();
    assert!(MarkerLayout::builtin(&layout.name).is_err());
    let entry = &c.manifest.takes[4];
    let imported = c.take(entry).unwrap();
    assert_eq!(imported.labels(), layout.names().as_slice());
    let original = read_take(
        &lab.join(format!("mocap/{}.c3d", entry.id)),
        None,
        &ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(original.labels()[0], *layout.names().last().unwrap());
    let mut worst: f64 = 0.0;
    for (j, name) in layout.names().iter().enumerate() {
        let k = original.marker_index(name).unwrap();
        for f in 0..original.n_frames() {
            assert_eq!(original.is_valid(f, k), imported.is_valid(f, j));
            if original.is_valid(f, k) {
                let (a, b) = (original.point(f, k), imported.point(f, j));
                worst = worst.max((0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max));
            }
        }
    }
    assert!(worst < 1e-3, "{worst} mm");
    let grid = facepem::phoneme::formats::read_alignment(
        &lab.join(format!("aligned/{}.TextGrid", entry.id)),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(
        imported.alignment.as_ref().unwrap().segments(),
        grid.segments()
    );

    // FacePEM on the lab's four regions.
    let model = dir.path().join("m.json");
    let t = json(&facepem(&[
        "train",
        "--corpus",
        path_str(&corpus),
        "--out",
        path_str(&model),
        "--json",
    ]));
    let regions: Vec<&str> = t["regions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(regions, ["nose", "upper_face", "cheeks", "lips"]);
    // Measured 0.8 (4 of 5 held-out takes); chance is 1/3. Margin: one take.
    let acc = t["heldout_accuracy"].as_f64().unwrap();
    assert!(acc >= 0.6, "held-out accuracy {acc}");

    // Score reads the lab's own files (stored order, its names) with the model.
    let sad = lab.join("mocap/spk2_s02_sad.c3d");
    let s = json(&facepem(&[
        "score",
        "--model",
        path_str(&model),
        path_str(&sad),
        "--json",
    ]));
    assert_eq!(s[0]["regions"].as_object().unwrap().len(), 4, "{s}");

    let seg = json(&facepem(&[
        "segment",
        "--corpus",
        path_str(&corpus),
        "--json",
    ]));
    let covered: usize = seg["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["markers"].as_array().unwrap().len())
        .sum();
    assert_eq!(covered, 50);
    // Neighbours on the mean face are joined (no layout rest positions here):
    // measured 22 segments, Rand index 0.718 against the lab's regions.
    let n = seg["segments"].as_array().unwrap().len();
    assert!(n < 35, "{n} segments: neighbours were not joined");
    assert!(seg["rand_index"].as_f64().unwrap() > 0.65, "{seg}");

    let db = dir.path().join("db.bin");
    let sources = [
        "--corpus",
        path_str(&corpus),
        "--model",
        path_str(&model),
        "--db",
        path_str(&db),
    ];
    let o = facepem(&[
        "db",
        "build",
        "--corpus",
        path_str(&corpus),
        "--model",
        path_str(&model),
        "--out",
        path_str(&db),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let clip = dir.path().join("said.c3d");
    let synth = json(&facepem(
        &[
            &[
                "synth",
                "--text",
                SENTENCE,
                "--emotion",
                "sad",
                "--out",
                path_str(&clip),
                "--json",
            ][..],
            &sources[..],
        ]
        .concat(),
    ));
    assert!(synth["pov"]["sad"].as_f64().is_some(), "{synth}");
    // The clip, read by the c3d package: the lab's markers in layout order.
    let read = python(&[
        "-c",
        &format!(
            "import c3d, json, warnings; warnings.simplefilter('ignore'); r = c3d.Reader(open({:?}, 'rb')); \
             print(json.dumps({{'labels': [l.strip() for l in r.point_labels], 'rate': float(r.point_rate), \
             'frames': sum(1 for _ in r.read_frames())}}))",
            path_str(&clip)
        ),
    ])
    .unwrap();
    let read: serde_json::Value = serde_json::from_str(&read).unwrap();
    assert_eq!(read["labels"], serde_json::json!(layout.names()));
    assert_eq!(read["rate"], 120.0);
    assert_eq!(read["frames"], synth["frames"]);

    let cmp = dir.path().join("ab");
    let o = facepem(
        &[
            &[
                "compare",
                "--text",
                SENTENCE,
                "--emotion",
                "happy",
                "--out",
                path_str(&cmp),
            ][..],
            &sources[..],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cmp.join("summary.json")).unwrap()).unwrap();
    // Measured 10.0 against 3.2: Eq. 8 finds the happier motion here too.
    let (eq7, eq8) = (
        summary["label"]["target_score"].as_f64().unwrap(),
        summary["facepem"]["target_score"].as_f64().unwrap(),
    );
    assert!(eq8 > eq7 + 1.0, "Eq. 8 {eq8} vs Eq. 7 {eq7}");
}

#[test]
fn without_ratings_train_says_what_is_missing_and_the_label_cost_still_synthesises_unless_python_is_missing()
 {
    let Some(lab) = lab_dir() else { return };
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("unrated");
    let r = json(&import(&lab, &corpus, false));
    assert!(r["ratings"].is_null());
    let note = r["notes"].to_string();
    assert!(note.contains("no viewer ratings"), "{note}");

    let o = facepem(&[
        "train",
        "--corpus",
        path_str(&corpus),
        "--out",
        path_str(&dir.path().join("m.json")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("no viewer ratings") && e.contains("--ratings") && e.lines().count() == 1,
        "{e}"
    );
    assert!(!dir.path().join("m.json").exists());

    let db = dir.path().join("db.bin");
    let clip = dir.path().join("label.c3d");
    let base = [
        "synth",
        "--corpus",
        path_str(&corpus),
        "--db",
        path_str(&db),
        "--text",
        SENTENCE,
        "--emotion",
        "angry",
    ];
    let synth = json(&facepem(
        &[
            &base[..],
            &[
                "--emotion-cost",
                "label",
                "--out",
                path_str(&clip),
                "--json",
            ][..],
        ]
        .concat(),
    ));
    assert!(
        synth["pov"].is_null(),
        "an unrated basis scored the clip: {synth}"
    );
    let take = read_take(&clip, None, &ReadOptions::default()).unwrap();
    assert_eq!(take.n_markers(), 53);
    assert_eq!(synth["frames"], take.n_frames());
    // Eq. 8 needs POVs: refused in one line, nothing written.
    let eq8 = dir.path().join("eq8.c3d");
    let o = facepem(&[&base[..], &["--out", path_str(&eq8)][..]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("without viewer ratings"),
        "{}",
        stderr(&o)
    );
    assert!(!eq8.exists());
}

#[test]
fn every_problem_of_a_bad_import_is_listed_with_its_file_and_nothing_is_written_unless_python_is_missing()
 {
    let Some(lab) = lab_dir() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("lab");
    copy_dir(&lab, &bad);
    // Five problems, each written by the independent tools.
    let spoil = format!(
        r#"
import warnings; warnings.simplefilter("ignore")
import c3d, numpy as np
from praatio import textgrid
d = {dir:?}
def rewrite(name, rate=None, rename=None):
    r = c3d.Reader(open(d + "/mocap/" + name, "rb"))
    labels = [l.strip() for l in r.point_labels]
    if rename: labels = [rename.get(l, l) for l in labels]
    w = c3d.Writer(point_rate=rate or float(r.point_rate), point_scale=-1.0)
    w.set_point_labels(labels)
    w.add_frames([(p.copy(), np.zeros((0, 0))) for _, p, _ in r.read_frames()])
    with open(d + "/mocap/" + name, "wb") as h: w.write(h)
rewrite("spk1_s01_happy.c3d", rename={{"P01": "Q01"}})
rewrite("spk2_s01_happy.c3d", rate=100.0)
tg = textgrid.openTextgrid(d + "/aligned/spk1_s01_angry.TextGrid", includeEmptyIntervals=True)
phones = tg.getTier("phones")
end = phones.maxTimestamp
longer = textgrid.Textgrid()
longer.addTier(textgrid.IntervalTier("phones", list(phones.entries) + [(end, end + 1.5, "AH0")], 0, end + 1.5))
longer.save(d + "/aligned/spk1_s01_angry.TextGrid", format="long_textgrid", includeBlankSpaces=True)
tg = textgrid.openTextgrid(d + "/aligned/spk1_s01_sad.TextGrid", includeEmptyIntervals=True)
words = textgrid.Textgrid()
w = tg.getTier("words")
# Words only are placed by CMUdict; a word it lacks is the problem.
first = next(i for i, e in enumerate(w.entries) if e.label.strip())
entries = list(w.entries)
entries[first] = (entries[first].start, entries[first].end, "qxzzy")
words.addTier(textgrid.IntervalTier("words", entries, w.minTimestamp, w.maxTimestamp))
words.save(d + "/aligned/spk1_s01_sad.TextGrid", format="long_textgrid", includeBlankSpaces=True)
with open(d + "/labels.csv", "a") as h: h.write("ghost.c3d,spk9,happy,,\n")
"#,
        dir = path_str(&bad)
    );
    python(&["-c", &spoil]).unwrap();
    let out = dir.path().join("imported");
    let o = import(&bad, &out, true);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    let lines: Vec<&str> = e.lines().collect();
    let expect: [&[&str]; 5] = [
        &["spk1_s01_happy.c3d", "missing", "P01"],
        &["spk2_s01_happy.c3d", "100 fps"],
        &["spk1_s01_angry.TextGrid", "after the take"],
        &["spk1_s01_sad.TextGrid", "qxzzy", "CMUdict"],
        &["labels.csv", "line 23", "ghost"],
    ];
    for want in expect {
        assert!(
            lines.iter().any(|l| want.iter().all(|w| l.contains(w))),
            "no line with {want:?} in:\n{e}"
        );
    }
    assert_eq!(lines.len(), 6, "{e}");
    assert!(lines[5].contains("5 problems"), "{e}");
    assert!(!out.exists());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["lab"], "a temporary was left behind");
}

#[test]
fn layout_infer_proposes_regions_from_the_motion_of_an_unknown_marker_set_unless_python_is_missing()
{
    let Some(lab) = lab_dir() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("inferred.json");
    let take = lab.join("mocap/spk1_s01_happy.c3d");
    let infer = |extra: &[&str]| {
        let base = [
            "layout",
            "infer",
            path_str(&take),
            "--head",
            "HB_FRONT,HB_LEFT,HB_RIGHT",
            "--out",
            path_str(&out),
        ];
        facepem(&[&base[..], extra].concat())
    };
    for bad in ["0", "2", "5"] {
        let o = infer(&["--threshold", bad]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "--threshold {bad}: {}",
            stderr(&o)
        );
        assert!(stderr(&o).contains("--threshold"), "{}", stderr(&o));
        assert!(!out.exists());
    }
    // A neck marker is neither face nor head.
    let neck = lab_name("MOUTH_CORNER_R");
    let s = json(&infer(&["--neck", neck, "--json"]));
    assert_eq!(s["face"], 49);
    let with_neck = MarkerLayout::load(&out).unwrap();
    let m = &with_neck.markers[with_neck.index_of(neck).unwrap()];
    assert_eq!(
        (m.role, m.region.clone()),
        (facepem::layout::Role::Neck, None)
    );
    let s = json(&infer(&["--json"]));
    assert_eq!(
        (s["markers"].as_u64(), s["face"].as_u64()),
        (Some(53), Some(50))
    );
    let layout = MarkerLayout::load(&out).unwrap();
    let regions = layout.regions();
    // `layout show` reads the file back: the same regions and sizes.
    let shown = json(&facepem(&["layout", "show", path_str(&out), "--json"]));
    let listed: Vec<(String, usize)> = regions
        .iter()
        .map(|r| (r.name().to_string(), layout.region_markers(r).len()))
        .collect();
    assert_eq!(shown["regions"], serde_json::json!(listed));
    assert_eq!(
        shown["head"],
        serde_json::json!(["HB_FRONT", "HB_LEFT", "HB_RIGHT"])
    );
    assert_eq!(shown["lips"], false);
    assert!((2..=12).contains(&regions.len()), "{regions:?}");
    for r in &regions {
        assert!(
            layout.region_markers(r).len() >= 3,
            "{r}: fewer than 3 markers"
        );
    }
    // Numbered from the top of the face down (by the mean height at rest).
    let mean_y = |k: usize| {
        let r = facepem::layout::Region::new(format!("region{k}"));
        let ms = layout.region_markers(&r);
        assert!(!ms.is_empty(), "no region{k}");
        ms.iter()
            .map(|&j| layout.markers[j].rest.unwrap()[1])
            .sum::<f64>()
            / ms.len() as f64
    };
    for k in 1..regions.len() {
        assert!(
            mean_y(k) > mean_y(k + 1),
            "region{k} is below region{}",
            k + 1
        );
    }
    // Rest positions are the take's first half second, names are the take's.
    let t = read_take(&take, None, &ReadOptions::default()).unwrap();
    let j = t.marker_index("P10").unwrap();
    let mean: Vec<f64> = (0..3)
        .map(|k| (0..60).map(|f| t.point(f, j)[k]).sum::<f64>() / 60.0)
        .collect();
    let rest = layout.markers[layout.index_of("P10").unwrap()]
        .rest
        .unwrap();
    assert!(
        (0..3).all(|k| (rest[k] - mean[k]).abs() < 1e-6),
        "{rest:?} vs {mean:?}"
    );
    // The lips of the lab's layout (upper/lower inner lip) share a region in
    // few segmentations, but the mouth moves apart from the forehead.
    let region_of = |name: &str| {
        layout.markers[layout.index_of(name).unwrap()]
            .region
            .clone()
    };
    let (mouth, brow) = (
        region_of(lab_name("LLIP_IN2")),
        region_of(lab_name("FH_HI3")),
    );
    assert_ne!(mouth, brow);
}

/// The lab's name for a facepem-103 marker.
fn lab_name(name: &str) -> &'static str {
    let (_, summary) = lab().unwrap();
    let n = summary["rename"][name]
        .as_str()
        .unwrap_or_else(|| panic!("{name} not picked"));
    Box::leak(n.to_string().into_boxed_str())
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn a_two_dimensional_marker_set_without_head_markers_imports_and_synthesises_unless_python_is_missing()
 {
    let Some((fixture, _)) = lab() else { return };
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = fixture.path().join("c");
    let dir = tempfile::tempdir().unwrap();
    let flat = dir.path().join("flat");
    python(&[
        path_str(&here.join("tests/it/byo/make_corpus.py")),
        path_str(&src),
        path_str(&flat),
        path_str(&here.join("models/layouts/facepem-103.json")),
        "--2d",
    ])
    .unwrap();
    let corpus = dir.path().join("imported");
    let r = json(&import(&flat, &corpus, false));
    assert_eq!(r["markers"], 50);
    let notes = r["notes"].to_string();
    assert!(notes.contains("head motion is not removed"), "{notes}");
    let clip = dir.path().join("flat.c3d");
    let synth = json(&facepem(&[
        "synth",
        "--corpus",
        path_str(&corpus),
        "--db",
        path_str(&dir.path().join("db.bin")),
        "--text",
        SENTENCE,
        "--emotion",
        "happy",
        "--emotion-cost",
        "label",
        "--out",
        path_str(&clip),
        "--json",
    ]));
    let take = read_take(&clip, None, &ReadOptions::default()).unwrap();
    assert_eq!(synth["frames"], take.n_frames());
    // Still flat, and moving: the mouth opens and closes in the plane.
    let (mut z, mut lo, mut hi) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    let lower = take.marker_index(lab_name("LLIP_IN2")).unwrap();
    for f in 0..take.n_frames() {
        for j in 0..take.n_markers() {
            z = z.max(take.point(f, j)[2].abs());
        }
        let y = take.point(f, lower)[1];
        (lo, hi) = (lo.min(y), hi.max(y));
    }
    assert!(z < 1e-3, "a 2D clip left the plane by {z} mm");
    assert!(hi - lo > 2.0, "the lower lip moved {} mm", hi - lo);
}
