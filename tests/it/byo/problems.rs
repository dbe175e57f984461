//! The import's checks one by one, on small takes of the built-in layout
//! written by facepem itself (no python needed): each problem is reported
//! with its file and line, and nothing is written.

use crate::common::{small_take, write};
use facepem::Error;
use facepem::corpus::import::{ImportSpec, expand_glob, import};
use facepem::mocap::{WriteOptions, write_take};
use std::path::{Path, PathBuf};

/// HTK label file: silence then AA, within a 0.5 s take.
const LAB: &str = "0 2500000 sil\n2500000 4500000 AA1\n";

struct Files {
    dir: tempfile::TempDir,
}

impl Files {
    /// Takes `names` (0.5 s, the facepem-103 layout) with an alignment each.
    fn new(names: &[&str]) -> Files {
        let dir = tempfile::tempdir().unwrap();
        for sub in ["takes", "align"] {
            std::fs::create_dir(dir.path().join(sub)).unwrap();
        }
        let f = Files { dir };
        for n in names {
            f.take(&format!("{n}.c3d"));
            f.align(&format!("{n}.lab"));
        }
        f
    }

    fn take(&self, file: &str) {
        let p = self.dir.path().join("takes").join(file);
        write_take(&p, &small_take(0.5, 0), None, &WriteOptions::default()).unwrap();
    }

    fn align(&self, file: &str) {
        write(&self.dir.path().join("align"), file, LAB);
    }

    fn labels(&self, text: &str) -> PathBuf {
        write(self.dir.path(), "labels.csv", text)
    }

    fn spec(&self, labels: PathBuf) -> ImportSpec {
        let glob = |sub: &str| {
            let mut v = expand_glob(&format!("{}/{sub}/*", self.dir.path().display())).unwrap();
            v.sort();
            v
        };
        ImportSpec {
            takes: glob("takes"),
            alignments: glob("align"),
            labels: facepem::corpus::import::Labels::File(labels),
            ratings: None,
            layout: None,
            alignment: Default::default(),
        }
    }

    fn out(&self) -> PathBuf {
        self.dir.path().join("corpus")
    }
}

/// The problems of a failed import, one message each; and nothing written.
fn problems(spec: &ImportSpec, out: &Path) -> Vec<String> {
    let e = import(spec, out)
        .map(|_| ())
        .expect_err("the import should fail");
    assert!(!out.exists(), "a failed import wrote {}", out.display());
    match e {
        Error::Problems(all) => all.iter().map(|p| p.to_string()).collect(),
        other => vec![other.to_string()],
    }
}

fn has(all: &[String], words: &[&str]) -> bool {
    all.iter().any(|m| words.iter().all(|w| m.contains(w)))
}

const GOOD: &str = "take,actor,emotion,sentence,text\na,alice,happy,s1,Hi.\nb,alice,sad,s1,Hi.\nn,alice,neutral,,\n";

#[test]
fn a_good_folder_of_built_in_layout_takes_imports_with_the_layout_named_and_the_neutral_take_apart()
{
    let f = Files::new(&["a", "b", "n"]);
    let spec = f.spec(f.labels(GOOD));
    let (corpus, report) = import(&spec, &f.out()).unwrap();
    assert_eq!(corpus.manifest.layout, "facepem-103");
    assert!(!f.out().join("layout.json").exists());
    assert_eq!((report.takes, report.neutral), (2, 1));
    assert_eq!(report.actors, ["alice"]);
    assert_eq!(report.per_emotion.get("sad"), Some(&1));
    assert_eq!(corpus.manifest.neutral[0].id, "n");
    assert!(report.notes.iter().any(|n| n.contains("no viewer ratings")));
    assert!(!corpus.manifest.synthetic && corpus.manifest.generator.is_none());
    let t = &corpus.manifest.takes[0];
    assert_eq!(
        (t.id.as_str(), t.sentence.as_str(), t.text.as_str()),
        ("a", "s1", "Hi.")
    );
    // The folder is checksummed like a generated one: damage is refused.
    let take = corpus.take(t).unwrap();
    assert_eq!(take.n_frames(), small_take(0.5, 0).n_frames());
    let file = f.out().join(&t.file);
    let mut bytes = std::fs::read(&file).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&file, bytes).unwrap();
    let e = corpus.take(t).unwrap_err().to_string();
    assert!(e.contains("damaged"), "{e}");
    let again = import(&spec, &f.out()).err().unwrap().to_string();
    assert!(again.contains("already holds a corpus"), "{again}");
}

#[test]
fn pairing_and_label_problems_are_each_reported_with_file_and_line() {
    let f = Files::new(&["a", "b", "c", "d"]);
    f.take("a.json"); // a second take named a
    f.align("z.lab"); // no take z
    std::fs::remove_file(f.dir.path().join("align/c.lab")).unwrap(); // c: no alignment
    let labels = f.labels(
        "take,actor,emotion\r\na.c3d,alice,happy\r\nb,alice,joyful\r\nc,,sad\r\na,bob,sad\r\nghost,bob,sad\r\n",
    );
    let all = problems(&f.spec(labels), &f.out());
    let want: [&[&str]; 8] = [
        &["two takes named a"],
        &["z.lab", "no take named z"],
        &["c.c3d", "no alignment named c"],
        &["d.c3d", "has no line in", "labels.csv"],
        &["labels.csv", "line 3", "emotion 'joyful'"],
        &["labels.csv", "line 4", "must not be empty"],
        &["labels.csv", "line 5", "labelled again (first on line 2)"],
        &[
            "labels.csv",
            "line 6",
            "take 'ghost' is not among the takes",
        ],
    ];
    for w in want {
        assert!(has(&all, w), "no problem with {w:?} in {all:#?}");
    }
}

#[test]
fn two_alignments_of_one_take_a_missing_column_and_ratings_of_no_take_are_refused() {
    let f = Files::new(&["a"]);
    f.align("a.json");
    std::fs::write(
        f.dir.path().join("align/a.json"),
        r#"{"format": "facepem-alignment", "version": 1, "segments": []}"#,
    )
    .unwrap();
    let all = problems(&f.spec(f.labels("take,emotion\na,happy\n")), &f.out());
    assert!(has(&all, &["two alignments of one take"]), "{all:#?}");
    assert!(
        has(&all, &["labels.csv", "line 1", "take,actor,emotion"]),
        "{all:#?}"
    );

    let f = Files::new(&["a", "b"]);
    let mut spec = f.spec(f.labels(&GOOD.replace("n,alice,neutral,,\n", "")));
    let ratings = write(
        f.dir.path(),
        "ratings.csv",
        "participant,clip,emotion,expressiveness\r\np1,a,happy,5\r\np1,ghost,sad,3\r\n",
    );
    spec.ratings = Some(ratings);
    let all = problems(&spec, &f.out());
    assert_eq!(all.len(), 1, "{all:#?}");
    assert!(
        has(&all, &["ratings.csv", "line 3", "clip 'ghost'"]),
        "{all:#?}"
    );
    // The same ratings without the stray line import, and are kept.
    write(
        f.dir.path(),
        "ratings.csv",
        "participant,clip,emotion,expressiveness\np1,a,happy,5\np2,b,sad,3\n",
    );
    let (corpus, report) = import(&spec, &f.out()).unwrap();
    assert_eq!(report.ratings, Some(2));
    assert_eq!(corpus.ratings().unwrap().len(), 2);
}

#[test]
fn an_unknown_marker_set_needs_a_layout_and_neutral_only_or_twice_neutral_labels_are_refused() {
    let f = Files::new(&["a"]);
    let mut take = small_take(0.5, 0);
    let mut labels = take.labels().to_vec();
    labels[0] = "SOMETHING_ELSE".into();
    take = facepem::take::Take::new(
        take.fps(),
        labels,
        take.positions().to_vec(),
        take.validity().to_vec(),
    )
    .unwrap();
    write_take(
        &f.dir.path().join("takes/a.c3d"),
        &take,
        None,
        &WriteOptions::default(),
    )
    .unwrap();
    let all = problems(
        &f.spec(f.labels("take,actor,emotion\na,al,happy\n")),
        &f.out(),
    );
    assert!(
        has(&all, &["not those of a built-in layout", "layout infer"]),
        "{all:#?}"
    );

    // Every layout marker and one more: the extra one is named.
    let f = Files::new(&["a", "b"]);
    let t = small_take(0.5, 0);
    let n = t.n_frames();
    let mut labels = t.labels().to_vec();
    labels.push("EXTRA_1".into());
    let mut positions = Vec::new();
    let mut valid = Vec::new();
    for fr in 0..n {
        positions.extend_from_slice(t.frame(fr));
        positions.extend_from_slice(&[0.0, 0.0, 50.0]);
        valid.extend((0..t.n_markers()).map(|j| t.is_valid(fr, j)));
        valid.push(true);
    }
    let extra = facepem::take::Take::new(t.fps(), labels, positions, valid).unwrap();
    write_take(
        &f.dir.path().join("takes/b.c3d"),
        &extra,
        None,
        &WriteOptions::default(),
    )
    .unwrap();
    let mut spec = f.spec(f.labels("take,actor,emotion\na,al,happy\nb,al,sad\n"));
    spec.layout = Some(facepem::layout::MarkerLayout::default_103().clone());
    let all = problems(&spec, &f.out());
    assert_eq!(all.len(), 1, "{all:#?}");
    assert!(
        has(&all, &["b.c3d", "104 markers", "extra: EXTRA_1"]),
        "{all:#?}"
    );

    // A frame rate within a millionth of the others' is the same rate.
    let f = Files::new(&["a"]);
    let mut t = small_take(0.5, 0);
    t = facepem::take::Take::new(
        t.fps() + 1e-5,
        t.labels().to_vec(),
        t.positions().to_vec(),
        t.validity().to_vec(),
    )
    .unwrap();
    write_take(
        &f.dir.path().join("takes/b.json"),
        &t,
        None,
        &WriteOptions::default(),
    )
    .unwrap();
    f.align("b.lab");
    let spec = f.spec(f.labels("take,actor,emotion\na,al,happy\nb,al,sad\n"));
    let (_, report) = import(&spec, &f.out()).unwrap();
    assert_eq!(report.takes, 2);

    // Neutral speech: an actor's one neutral take beside emotional ones is
    // its reference; an all-neutral speaker's takes are all corpus takes.
    let f = Files::new(&["a", "b"]);
    let (c, report) = import(
        &f.spec(f.labels("take,actor,emotion\na,al,neutral\nb,al,neutral\n")),
        &f.out(),
    )
    .unwrap();
    assert_eq!((report.takes, report.neutral), (2, 0));
    assert_eq!(report.per_emotion.get("neutral"), Some(&2));
    assert!(c.manifest.takes.iter().all(|t| t.emotion.is_none()));
    let f = Files::new(&["a", "b"]);
    let (_, report) = import(
        &f.spec(f.labels("take,actor,emotion\na,al,neutral\nb,al,sad\n")),
        &f.out(),
    )
    .unwrap();
    assert_eq!((report.takes, report.neutral), (1, 1));
    let f = Files::new(&["a", "b"]);
    let mut spec = f.spec(f.labels("take,actor,emotion\n"));
    spec.labels = facepem::corpus::import::Labels::All {
        actor: "s1".into(),
        emotion: None,
    };
    let (c, report) = import(&spec, &f.out()).unwrap();
    assert_eq!((report.takes, report.neutral), (2, 0));
    assert!(c.manifest.takes.iter().all(|t| t.actor == "s1"));
}

#[test]
fn patterns_name_files_in_order_and_a_pattern_that_names_none_is_an_error() {
    let f = Files::new(&["b", "a", "c"]);
    let got = expand_glob(&format!("{}/takes/*.c3d", f.dir.path().display())).unwrap();
    let names: Vec<String> = got
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["a.c3d", "b.c3d", "c.c3d"]);
    let e = expand_glob(&format!("{}/takes/*.trc", f.dir.path().display())).unwrap_err();
    assert!(e.to_string().contains("names no file"), "{e}");
    // A folder is not a file.
    let e = expand_glob(&format!("{}/tak*", f.dir.path().display())).unwrap_err();
    assert!(e.to_string().contains("names no file"), "{e}");
    assert!(expand_glob("[").is_err());
}
