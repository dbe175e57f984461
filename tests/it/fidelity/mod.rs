//! What a viewer of the synthesis sees first (issue 17): the output is the
//! recorded motion itself, the lips meet on /p b m/ whatever the joins, and
//! `facepem eval`'s figures agree with an independent recomputation.

use crate::common::{facepem, path_str, stderr, stdout};
use facepem::corpus::{Corpus, CorpusConfig};
use facepem::eval::truth::{Truth, TruthTake};
use facepem::eval::{EvalConfig, evaluate};
use facepem::layout::MarkerLayout;
use facepem::metric::FacePem;
use facepem::phoneme::{Phoneme, Segment};
use facepem::synth::cache;
use facepem::synth::cost::FacePemCost;
use facepem::synth::db::{DbConfig, MotionDb, Node, NodeId, build};
use facepem::synth::target::{EmotionTrack, Target};
use facepem::synth::{SynthConfig, assemble, synthesize};
use std::sync::OnceLock;

mod blend;

fn model() -> &'static FacePem {
    static M: OnceLock<FacePem> = OnceLock::new();
    M.get_or_init(|| FacePem::shipped().expect("shipped model"))
}

/// A small virtual-actor corpus (two actors, eight passages: s09 and s10
/// held out) and its database.
fn small() -> &'static (tempfile::TempDir, Corpus, MotionDb) {
    static S: OnceLock<(tempfile::TempDir, Corpus, MotionDb)> = OnceLock::new();
    S.get_or_init(|| {
        let dir = crate::common::static_tempdir();
        let config = CorpusConfig {
            actors: 2,
            sentences: 8,
            ..CorpusConfig::default()
        };
        let corpus = facepem::corpus::generate(&config, &dir.path().join("c"), &|_, _| {}).unwrap();
        let id = cache::identity(&corpus, model(), DbConfig::default()).unwrap();
        let db = build(&corpus, model(), id, &|_, _| {}).unwrap();
        (dir, corpus, db)
    })
}

fn lips() -> &'static facepem::layout::Lips {
    MarkerLayout::default_103().lips.as_ref().unwrap()
}

/// A node's frames as a segment of its own take's timing.
fn segment_of(db: &MotionDb, n: &Node, start: f64) -> Segment {
    Segment {
        phoneme: n.phoneme,
        start,
        end: start + f64::from(n.end - n.start) / db.header.fps,
    }
}

#[test]
fn a_take_said_at_its_own_timing_comes_out_as_recorded() {
    let (_, corpus, db) = small();
    let t = 5u32;
    let path: Vec<NodeId> = (0..db.nodes().len() as u32)
        .map(NodeId)
        .filter(|&i| db.node(i).take == t)
        .collect();
    let fps = db.header.fps;
    let segments: Vec<Segment> = path
        .iter()
        .map(|&i| {
            let n = db.node(i);
            segment_of(db, n, f64::from(n.start) / fps)
        })
        .collect();
    let entry = &corpus.manifest.takes[t as usize];
    let config = SynthConfig {
        face: Some(entry.actor.clone()),
        ..SynthConfig::default()
    };
    let (clip, _) = assemble(db, model(), &segments, &path, &[], &config).unwrap();
    let recorded = model()
        .normalise(&corpus.take(entry).unwrap(), &entry.id)
        .unwrap();
    assert_eq!(clip.n_frames(), recorded.n_frames());
    let worst = (0..clip.n_frames())
        .flat_map(|f| db.header.face.iter().map(move |&j| (f, j)))
        .map(|(f, j)| {
            let (a, b) = (clip.point(f, j), recorded.point(f, j));
            (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(worst <= 0.01, "the clip is {worst} mm off the recording");
}

/// Open-vowel nodes whose edges are as far as can be from closed lips: the
/// neighbours that pull a closure open hardest.
fn wide_open_vowels(db: &MotionDb) -> Vec<NodeId> {
    let w = 3 * db.face_len();
    let mut x = vec![0.0; w];
    let neutral: Vec<f64> = db.header.actors[0].rest.iter().flatten().copied().collect();
    let aperture = |take: u32, f: u32, x: &mut Vec<f64>| {
        db.displacement(take, f64::from(f), x);
        let mut frame = neutral.clone();
        for (&j, d) in db.header.face.iter().zip(x.chunks_exact(3)) {
            (0..3).for_each(|c| frame[3 * j + c] += d[c]);
        }
        lips().aperture(&frame)
    };
    let mut open: Vec<(f64, NodeId)> = (0..db.nodes().len() as u32)
        .map(NodeId)
        .filter(|&i| db.node(i).phoneme.viseme().name() == "open")
        .map(|i| {
            let n = db.node(i);
            let edge = aperture(n.take, n.start, &mut x).min(aperture(n.take, n.end - 1, &mut x));
            (edge, i)
        })
        .collect();
    open.sort_by(|a, b| b.0.total_cmp(&a.0));
    open.into_iter().take(8).map(|(_, i)| i).collect()
}

#[test]
fn lips_meet_in_bilabials_joined_to_other_takes_and_to_each_other() {
    let (_, _, db) = small();
    let fps = db.header.fps;
    let of = |p: &str| db.of_phoneme(Phoneme::parse(p).unwrap()).to_vec();
    let (ms, bs, vowels) = (of("M"), of("B"), wide_open_vowels(db));
    let mut checked = 0;
    for k in 0..12 {
        let (m, b) = (ms[(7 * k) % ms.len()], bs[(11 * k + 3) % bs.len()]);
        let (nm, nb) = (db.node(m), db.node(b));
        if nm.take == nb.take {
            continue;
        }
        // AA | M | B | AA, the vowels from yet other takes, wide open at their edges.
        let path = [
            vowels[k % vowels.len()],
            m,
            b,
            vowels[(k + 3) % vowels.len()],
        ];
        let mut t = 0.0;
        let segments: Vec<Segment> = path
            .iter()
            .map(|&i| {
                let s = segment_of(db, db.node(i), t);
                t = s.end;
                s
            })
            .collect();
        let (clip, _) =
            assemble(db, model(), &segments, &path, &[], &SynthConfig::default()).unwrap();
        for s in &segments[1..3] {
            let (a, z) = (
                (s.start * fps).round() as usize,
                (s.end * fps).round() as usize,
            );
            let gap = (a..z)
                .map(|f| lips().aperture(clip.frame(f)).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(
                gap <= 1.0,
                "join {k}: the lips stay {gap:.2} mm apart in {}",
                s.phoneme
            );
        }
        checked += 1;
    }
    assert!(checked >= 8, "only {checked} pairs from different takes");
}

/// The eval's per-clip figures recomputed by numpy and scipy from the raw
/// positions, alignment and layout file alone.
const RECOMPUTE: &str = r#"
import json, sys, numpy as np
from scipy.stats import pearsonr
spec = json.load(open(sys.argv[1]))
layout = json.load(open(spec["layout"]))
names = [m["name"] for m in layout["markers"]]
idx = {n: i for i, n in enumerate(names)}
rest = {m["name"]: np.array(m["rest"], float) for m in layout["markers"]}
mouth = [i for i, m in enumerate(layout["markers"]) if m.get("region") == "mouth"]
pairs = [(idx[u], idx[l], (rest[u] - rest[l]) / np.linalg.norm(rest[u] - rest[l])) for u, l in layout["lips"]["pairs"]]
M = len(names)
def load(path):
    return np.fromfile(path, dtype="<f8").reshape(-1, M, 3)
def aperture(x):
    return np.min(np.stack([(x[:, u] - x[:, l]) @ up for u, l, up in pairs]), axis=0)
out = []
for c in spec["clips"]:
    g, s = load(c["truth"]), load(c["clip"])
    gn, sn = np.array(c["truth_neutral"]).reshape(M, 3), np.array(c["clip_neutral"]).reshape(M, 3)
    n = min(len(g), len(s))
    d = np.linalg.norm((s[:n, mouth] - sn[mouth]) - (g[:n, mouth] - gn[mouth]), axis=2)
    a, b = aperture(s), aperture(g)
    fr = lambda t: int(min(max(round(t * 120.0), 0), len(a)))
    gaps = [float(np.min(np.abs(a[fr(x0):fr(x1)]))) for p, x0, x1 in c["segments"] if p in ("P", "B", "M") and fr(x1) > fr(x0)]
    opened = np.concatenate([a[fr(x0):fr(x1)] for p, x0, x1 in c["segments"] if p in ("AA", "AO", "AW", "AY")])
    out.append({"lve": float(d.max(axis=1).mean()), "rmse": float(np.sqrt(np.mean((a[:n] - b[:n]) ** 2))),
                "corr": float(pearsonr(a[:n], b[:n])[0]), "gaps": gaps, "open": float(opened.mean()),
                "crossed": int(np.sum(a < -1.0))})
print(json.dumps(out))
"#;

#[test]
fn eval_figures_agree_with_numpy_and_scipy() {
    let (dir, corpus, db) = small();
    let truth = Truth::held_out(corpus).unwrap();
    assert_eq!(truth.takes, 2 * 2 * 3, "s09 and s10 of two actors");
    let config = EvalConfig::default();
    let (report, series) = evaluate(db, model(), corpus, &truth, &config).unwrap();
    assert_eq!(report.clips, truth.takes);
    assert_eq!(series.len(), config.plots);
    let rows: Vec<_> = report
        .per_clip
        .iter()
        .filter(|r| r.method == "facepem")
        .collect();
    let mut takes: Vec<(usize, TruthTake)> = truth
        .passages
        .iter()
        .flat_map(|p| truth.passage(&p.id, model()).unwrap())
        .collect();
    takes.sort_by_key(|t| t.0);
    // Read a passage at a time, reported in the generator's order: actor by
    // actor, then passage, then emotion.
    let ids: Vec<&str> = takes.iter().map(|t| t.1.id.as_str()).collect();
    assert_eq!(
        ids[..4],
        [
            "actor1-s09-happy",
            "actor1-s09-angry",
            "actor1-s09-sad",
            "actor1-s10-happy"
        ]
    );
    assert_eq!(
        rows.iter().map(|r| r.clip.as_str()).collect::<Vec<_>>(),
        ids
    );
    // Each clip's other speaker: the other actor's take of its passage and emotion.
    let others: Vec<_> = report
        .per_clip
        .iter()
        .filter(|r| r.method == "other_speaker")
        .collect();
    assert_eq!(others.len(), ids.len());
    for r in others {
        let other = match &r.clip {
            c if c.starts_with("actor1-") => c.replacen("actor1-", "actor2-", 1),
            c => c.replacen("actor2-", "actor1-", 1),
        };
        assert_eq!(r.source.as_deref(), Some(other.as_str()), "{}", r.clip);
    }
    // The summary is the mean of the rows.
    let summary = report.methods.iter().find(|m| m.name == "facepem").unwrap();
    let mean = rows.iter().map(|r| r.lve_mm).sum::<f64>() / rows.len() as f64;
    assert!((summary.lve_mm - mean).abs() < 1e-12);
    let gaps: usize = rows.iter().map(|r| r.bilabial_gaps_mm.len()).sum();
    assert_eq!(summary.bilabial.segments, gaps);

    let work = dir.path().join("recompute");
    std::fs::create_dir_all(&work).unwrap();
    let write = |name: String, xs: &[f64]| {
        let p = work.join(name);
        let bytes: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let neutral = |actor: &str| -> Vec<f64> {
        let i = db.actor_index(actor).unwrap();
        db.header.actors[i].rest.iter().flatten().copied().collect()
    };
    let mut clips = Vec::new();
    for (k, (_, t)) in takes.iter().enumerate().step_by(3) {
        let target =
            Target::from_alignment(&t.alignment, EmotionTrack::constant(t.emotion)).unwrap();
        let s = synthesize(db, model(), &target, &FacePemCost { c: 2.0 }, &config.synth).unwrap();
        let segments: Vec<(String, f64, f64)> = t
            .alignment
            .segments()
            .iter()
            .map(|s| (s.phoneme.symbol().to_string(), s.start, s.end))
            .collect();
        clips.push(serde_json::json!({
            "id": t.id,
            "truth": write(format!("truth{k}.f64"), &t.positions),
            "clip": write(format!("clip{k}.f64"), s.take.positions()),
            "truth_neutral": neutral(&t.actor),
            "clip_neutral": neutral(&s.report.face),
            "segments": segments,
        }));
    }
    let spec = work.join("spec.json");
    let layout =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/layouts/facepem-103.json");
    std::fs::write(
        &spec,
        serde_json::to_vec(&serde_json::json!({"layout": layout, "clips": clips})).unwrap(),
    )
    .unwrap();
    let out = std::process::Command::new("python3")
        .args(["-c", RECOMPUTE, path_str(&spec)])
        .output()
        .expect("python3 runs (the test requirements install numpy and scipy)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    for (c, v) in clips.iter().zip(&theirs) {
        let ours = rows.iter().find(|r| r.clip == c["id"]).unwrap();
        let close = |a: f64, b: &serde_json::Value, what: &str| {
            let b = b.as_f64().unwrap();
            assert!(
                (a - b).abs() < 1e-6,
                "{}: {what} {a} vs numpy {b}",
                ours.clip
            );
        };
        close(ours.lve_mm, &v["lve"], "LVE");
        close(ours.aperture_rmse_mm, &v["rmse"], "aperture RMSE");
        close(
            ours.aperture_correlation,
            &v["corr"],
            "aperture correlation",
        );
        close(
            ours.open_vowel_aperture_mm,
            &v["open"],
            "open-vowel aperture",
        );
        assert_eq!(ours.crossed_frames as u64, v["crossed"].as_u64().unwrap());
        let gaps: Vec<f64> = v["gaps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| g.as_f64().unwrap())
            .collect();
        assert_eq!(ours.bilabial_gaps_mm.len(), gaps.len());
        for (a, b) in ours.bilabial_gaps_mm.iter().zip(&gaps) {
            assert!(
                (a - b).abs() < 1e-9,
                "{}: bilabial gap {a} vs {b}",
                ours.clip
            );
        }
    }
}

/// A folder of held-out takes is read a passage at a time as the generator
/// renders them: the same takes, in the same places, to the C3D file's
/// precision.
#[test]
fn a_truth_folder_holds_what_the_generator_renders_for_its_passages() {
    let dir = tempfile::tempdir().unwrap();
    // Not the default seed: the generator's truth is rendered with the corpus's.
    let config = CorpusConfig {
        seed: 11,
        actors: 1,
        sentences: 10,
        ..CorpusConfig::default()
    };
    let folder = facepem::corpus::generate(&config, &dir.path().join("t"), &|_, _| {}).unwrap();
    let truth = Truth::from_corpus(&folder).unwrap();
    assert_eq!(truth.takes, 30);
    let ids: Vec<&str> = truth.passages.iter().map(|p| p.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "s01", "s02", "s03", "s04", "s05", "s06", "s07", "s08", "s09", "s10"
        ]
    );
    // The same corpus without its last two passages: the generator's truth.
    let mut recorded = folder.clone();
    recorded
        .manifest
        .takes
        .retain(|t| t.sentence.as_str() < "s09");
    let held = Truth::held_out(&recorded).unwrap();
    assert_eq!(held.takes, 6);
    assert_eq!(held.passages, truth.passages[8..]);
    // Every take's text once: the passages' own.
    let texts = |t: &[facepem::corpus::script::Passage]| {
        let mut x: Vec<String> = t.iter().map(|p| p.text.clone()).collect();
        x.sort_unstable();
        x
    };
    assert_eq!(truth.texts(), texts(&truth.passages));
    assert_eq!(held.texts(), texts(&held.passages));
    for p in ["s09", "s10"] {
        let (ours, theirs) = (
            truth.passage(p, model()).unwrap(),
            held.passage(p, model()).unwrap(),
        );
        assert_eq!((ours.len(), theirs.len()), (3, 3), "{p} in three emotions");
        for ((k, a), (j, b)) in ours.iter().zip(&theirs) {
            assert_eq!((k, &a.id, a.emotion), (j, &b.id, b.emotion));
            assert_eq!((&a.sentence, &a.text), (&b.sentence, &b.text));
            assert_eq!(a.alignment.segments(), b.alignment.segments());
            assert_eq!(a.positions.len(), b.positions.len());
            let worst = a
                .positions
                .iter()
                .zip(&b.positions)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-3, "{}: {worst} mm from the generator's", a.id);
        }
    }
    // A passage no take names has none, nor one the corpus recorded.
    assert!(truth.passage("s11", model()).unwrap().is_empty());
    assert!(held.passage("s08", model()).unwrap().is_empty());
}

#[test]
fn eval_reports_its_figures_and_plots() {
    let (dir, corpus, _) = small();
    let plots = dir.path().join("plots");
    let db = dir.path().join("cli.fpdb");
    let o = facepem(&[
        "eval",
        "--corpus",
        path_str(&corpus.dir),
        "--db",
        path_str(&db),
        "--plot",
        path_str(&plots),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["clips"], 12);
    let names: Vec<&str> = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "facepem",
            "label",
            "viseme_keyframes",
            "other_speaker",
            "ground_truth"
        ]
    );
    let svgs = std::fs::read_dir(&plots).unwrap().count();
    assert_eq!(svgs, 4);
    // A truth folder that is not there: one line, exit 2.
    let o = facepem(&[
        "eval",
        "--corpus",
        path_str(&corpus.dir),
        "--db",
        path_str(&db),
        "--truth",
        "/nonexistent/truth",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stderr(&o).trim().lines().count(), 1, "{}", stderr(&o));
}
