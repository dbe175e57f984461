//! ARKit blendshape curves: the shipped basis is the rig's, made-up weights
//! come back through the markers, corpus takes (raw: head motion, noise,
//! filled gaps) are reproduced to their markers' noise with the lips meeting
//! on the rig at every P/B/M, a synthesised clip's closures survive, the Live
//! Link Face CSV layout, and the bad input refused.

use crate::common::{facepem, path_str, shared_corpus, stderr, stdout};
use facepem::arkit::{self, ArkitOptions, Basis, NAMES, Neutral};
use facepem::layout::{MarkerLayout, Role};
use facepem::take::Take;
use std::path::Path;

fn at(name: &str) -> usize {
    NAMES.iter().position(|n| *n == name).unwrap()
}

/// The rig's inner-lip gap (smallest upper − lower along y) at `weights`.
fn rig_gap(basis: &Basis, weights: &[f64; 52]) -> f64 {
    let face = basis.pose(weights);
    let m = |n: String| basis.markers.iter().position(|x| *x == n).unwrap();
    (1..=3)
        .map(|k| face[m(format!("ULIP_IN{k}"))][1] - face[m(format!("LLIP_IN{k}"))][1])
        .fold(f64::INFINITY, f64::min)
}

/// The Live Link Face CSV's weights per frame (a reader of its own: the
/// header names the columns).
fn read_csv(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn weights_of(header: &[String], row: &[String]) -> [f64; 52] {
    std::array::from_fn(|i| {
        let mut name = NAMES[i].to_string();
        name[..1].make_ascii_uppercase();
        let c = header.iter().position(|h| *h == name).unwrap();
        row[c].parse().unwrap()
    })
}

#[test]
fn the_shipped_basis_is_what_the_rig_builds_and_shapes_mean_what_arkit_says() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("basis.json");
    let o = facepem(&["arkit", "basis", "--out", path_str(&out), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/arkit-facepem-103.json");
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&shipped).unwrap(),
        "models/arkit-facepem-103.json is stale: regenerate it with `cargo run -- arkit basis --out models/arkit-facepem-103.json`"
    );
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["markers"], 95);
    assert_eq!(s["unseen"].as_array().unwrap().len(), 9, "{}", s["unseen"]);
    let b = Basis::shipped();
    let m = |n: &str| b.markers.iter().position(|x| x == n).unwrap();
    let field = |s: &str, marker: &str| b.shapes[at(s)].field[m(marker)];
    // jawOpen drops the chin (20 mm of incisor opening); mouthClose brings the lips back.
    assert!(
        field("jawOpen", "MENTON")[1] < -15.0,
        "{:?}",
        field("jawOpen", "MENTON")
    );
    let mut w = [0.0; 52];
    w[at("jawOpen")] = 1.0;
    assert!(
        rig_gap(b, &w) > 15.0,
        "jawOpen parts the lips: {}",
        rig_gap(b, &w)
    );
    w[at("mouthClose")] = 1.0;
    assert!(
        rig_gap(b, &w).abs() < 1e-6,
        "jawOpen + mouthClose: {}",
        rig_gap(b, &w)
    );
    // The face's own left is +x: a left smile raises the left corner only.
    let (l, r) = (
        field("mouthSmileLeft", "MOUTH_CORNER_L"),
        field("mouthSmileLeft", "MOUTH_CORNER_R"),
    );
    assert!(l[0] > 8.0 && l[1] > 6.0 && r == [0.0; 3], "{l:?} {r:?}");
    // Halves add up to the action unit at the rig's strongest activation (1.4).
    let au12 = facepem::corpus::expression::au_field(MarkerLayout::default_103(), 12);
    let layout = MarkerLayout::default_103();
    for (i, name) in b.markers.iter().enumerate() {
        let whole = au12[layout.index_of(name).unwrap()];
        let sum: Vec<f64> = (0..3)
            .map(|k| {
                b.shapes[at("mouthSmileLeft")].field[i][k]
                    + b.shapes[at("mouthSmileRight")].field[i][k]
            })
            .collect();
        for k in 0..3 {
            assert!(
                (sum[k] - 1.4 * whole[k]).abs() < 2e-6,
                "{name}: {sum:?} vs {whole:?}"
            );
        }
    }
    assert!(
        b.shapes[at("eyeLookUpLeft")]
            .field
            .iter()
            .all(|d| *d == [0.0; 3])
    );
}

/// A take of the layout's face and head markers: the basis posed at
/// `weights`, the head turned by `ypr` (about the face's up, left, forward).
fn posed(weights: &[[f64; 52]], ypr: &[[f64; 3]]) -> Take {
    let b = Basis::shipped();
    let layout = MarkerLayout::default_103();
    let head: Vec<(String, [f64; 3])> = layout
        .markers
        .iter()
        .filter(|m| m.role == Role::Head)
        .map(|m| (m.name.clone(), m.rest.unwrap()))
        .collect();
    let mut labels = b.markers.clone();
    labels.extend(head.iter().map(|h| h.0.clone()));
    let positions: Vec<f64> = weights
        .iter()
        .zip(ypr)
        .flat_map(|(w, &[y, p, r])| {
            let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), y)
                * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), p)
                * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), r);
            let mut pts = b.pose(w);
            pts.extend(head.iter().map(|h| h.1));
            pts.into_iter()
                .flat_map(move |q| {
                    (rot * nalgebra::Vector3::from(q) + nalgebra::Vector3::new(3.0, 1700.0, -2.0))
                        .into_iter()
                        .copied()
                        .collect::<Vec<_>>()
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let valid = vec![true; positions.len() / 3];
    Take::new(120.0, labels, positions, valid).unwrap()
}

#[test]
fn made_up_weights_and_head_turns_are_solved_back_through_the_markers() {
    let n = 360;
    let seen: Vec<usize> = (0..52)
        .filter(|&j| {
            Basis::shipped().shapes[j]
                .field
                .iter()
                .any(|d| *d != [0.0; 3])
        })
        .collect();
    // Every shape the markers see moves at once, each its own slow curve
    // clipped at 0 and 1 part of the time — but of shapes that cancel
    // (jawLeft/jawRight, mouthLeft/mouthRight) one at a time, and
    // mouthFunnel (rounding with the lips parted: nearly 0.6 mouthPucker
    // with the lips parted by mouthUpperUp and mouthLowerDown) only while
    // those rest.
    let weights: Vec<[f64; 52]> = (0..n)
        .map(|f| {
            let t = f as f64 / 120.0;
            let mut w = [0.0; 52];
            for (k, &j) in seen.iter().enumerate() {
                let x = 0.45 + 0.7 * (0.7 * t * (1.0 + k as f64 * 0.13) + k as f64).sin();
                w[j] = x.clamp(0.0, 1.0) * 0.8;
            }
            // Half a second's cross-fade from the first set to the second.
            let x = ((t - 1.25) / 0.5).clamp(0.0, 1.0);
            let second = x * x * (3.0 - 2.0 * x);
            let parted = [
                "mouthPucker",
                "mouthUpperUpLeft",
                "mouthUpperUpRight",
                "mouthLowerDownLeft",
                "mouthLowerDownRight",
            ];
            for n in ["jawLeft", "mouthLeft"].into_iter().chain(parted) {
                w[at(n)] *= 1.0 - second;
            }
            for n in ["jawRight", "mouthRight", "mouthFunnel"] {
                w[at(n)] *= second;
            }
            // Opposites never at once: one fades out before the other fades in.
            for (a, b) in [("jawLeft", "jawRight"), ("mouthLeft", "mouthRight")] {
                if w[at(a)] > 0.0 && w[at(b)] > 0.0 {
                    let d = w[at(a)] - w[at(b)];
                    w[at(a)] = d.max(0.0);
                    w[at(b)] = (-d).max(0.0);
                }
            }
            w
        })
        .collect();
    let ypr: Vec<[f64; 3]> = (0..n)
        .map(|f| {
            let t = f as f64 / 120.0;
            [
                0.3 * (t).sin(),
                -0.15 * (1.3 * t).sin(),
                0.1 * (0.7 * t).cos() - 0.1,
            ]
        })
        .collect();
    let take = posed(&weights, &ypr);
    let rest = posed(&[[0.0; 52]], &[[0.0; 3]]);
    let neutral: Vec<[f64; 3]> = (0..rest.n_markers()).map(|c| rest.point(0, c)).collect();
    let opts = ArkitOptions {
        basis: Basis::shipped(),
        smoothness: arkit::SMOOTHNESS,
        neutral: Neutral::Exact(&neutral),
    };
    let c = arkit::curves(&take, &opts).unwrap();
    assert!(c.converged);
    let mut worst = (0.0f64, "", 0);
    for (f, (w, truth)) in c.weights.iter().zip(&weights).enumerate() {
        for j in 0..52 {
            let e = (w[j] - truth[j]).abs();
            if e > worst.0 {
                worst = (e, NAMES[j], f);
            }
        }
    }
    eprintln!("made-up weights: worst error {worst:?}");
    assert!(worst.0 <= 0.02, "worst weight error {worst:?}");
    let head = c
        .head
        .iter()
        .zip(&ypr)
        .map(|(h, t)| (0..3).map(|k| (h[k] - t[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(head < 1e-6, "head yaw/pitch/roll off by {head} rad");
    let residual = c.residual_mm.iter().copied().fold(0.0, f64::max);
    assert!(residual < 0.02, "residual {residual} mm");
}

/// Per P/B/M of `take`, the frame where its lips are closest together.
fn contact_frames(take: &Take) -> Vec<usize> {
    let layout = MarkerLayout::default_103();
    let cols = layout.bind(take.labels()).unwrap();
    let frames: Vec<Vec<f64>> = (0..take.n_frames())
        .map(|f| cols.iter().flat_map(|&c| take.point(f, c)).collect())
        .collect();
    facepem::synth::contact::closure_frames(
        layout.lips.as_ref().unwrap(),
        take.alignment.as_ref().unwrap().segments(),
        take.fps(),
        take.n_frames(),
        |f| &frames[f],
    )
}

/// A take of the default corpus (`ACTOR-neutral` for an actor's neutral
/// take) as recorded, and with its gaps filled.
fn corpus_take(id: &str) -> (Take, Take) {
    let c = shared_corpus();
    let raw = match id.strip_suffix("-neutral") {
        Some(actor) => c.neutral(actor).unwrap().unwrap(),
        None => c
            .take(c.manifest.takes.iter().find(|t| t.id == id).unwrap())
            .unwrap(),
    };
    let mut filled = raw.clone();
    facepem::preprocess::fill_gaps(&mut filled, &Default::default(), id).unwrap();
    (raw, filled)
}

#[test]
fn corpus_takes_are_reproduced_to_their_noise_and_their_lips_meet_on_the_rig() {
    let basis = Basis::shipped();
    let take = |id: &str| corpus_take(id).1;
    let neutral_take = take("actor1-neutral");
    let mut smile = Vec::new();
    let mut frown = Vec::new();
    let mut brow = Vec::new();
    for id in ["actor1-s02-happy", "actor1-s03-angry", "actor1-s01-sad"] {
        let t = take(id);
        let neutral = arkit::neutral_for(&t, &neutral_take, basis).unwrap();
        let opts = ArkitOptions {
            basis,
            smoothness: arkit::SMOOTHNESS,
            neutral: Neutral::AtRest(&neutral),
        };
        let cv = arkit::curves(&t, &opts).unwrap();
        assert!(cv.converged, "{id}");
        // The markers' own noise (0.15–0.35 mm a coordinate) is most of what is left.
        let mean = cv.residual_mm.iter().sum::<f64>() / cv.residual_mm.len() as f64;
        eprintln!("{id}: mean residual {mean:.3} mm, {} steps", cv.steps);
        assert!(mean < 0.6, "{id}: mean residual {mean} mm");
        let mean_of = |names: &[&str]| {
            cv.weights
                .iter()
                .map(|w| names.iter().map(|n| w[at(n)]).sum::<f64>())
                .sum::<f64>()
                / cv.weights.len() as f64
        };
        smile.push(mean_of(&["mouthSmileLeft", "mouthSmileRight"]));
        frown.push(mean_of(&["mouthFrownLeft", "mouthFrownRight"]));
        brow.push(mean_of(&["browDownLeft", "browDownRight"]));
        // At every bilabial the rig's lips meet (or press), as the actor's do.
        let contacts = contact_frames(&t);
        assert!(contacts.len() >= 3, "{id}: {} closures", contacts.len());
        let gaps: Vec<f64> = contacts
            .iter()
            .map(|&f| rig_gap(basis, &cv.weights[f]))
            .collect();
        eprintln!(
            "{id}: {} closures, the rig's lip gap there {:.2} to {:.2} mm",
            gaps.len(),
            gaps.iter().copied().fold(f64::INFINITY, f64::min),
            gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        );
        for &f in &contacts {
            let gap = rig_gap(basis, &cv.weights[f]);
            assert!(
                gap < 0.5 && gap > -1.5,
                "{id}: frame {f}: the rig's lips {gap:.2} mm apart at a closure"
            );
            let (j, m) = (
                cv.weights[f][at("jawOpen")],
                cv.weights[f][at("mouthClose")],
            );
            assert!(
                m >= 0.8 * j,
                "{id}: frame {f}: mouthClose {m:.3} against jawOpen {j:.3}"
            );
        }
        // And they part on the open vowels.
        let al = t.alignment.as_ref().unwrap();
        let open: Vec<f64> = al
            .segments()
            .iter()
            .filter(|s| ["AA", "AE", "AY", "AW"].contains(&s.phoneme.to_string().as_str()))
            .map(|s| {
                rig_gap(
                    basis,
                    &cv.weights[((s.start + s.end) / 2.0 * t.fps()) as usize],
                )
            })
            .collect();
        let mean_open = open.iter().sum::<f64>() / open.len().max(1) as f64;
        eprintln!("{id}: open vowels {mean_open:.2} mm");
        assert!(
            !open.is_empty() && mean_open > 3.0,
            "{id}: open vowels {mean_open:.2} mm"
        );
    }
    eprintln!("smile {smile:?} brow down {brow:?} frown {frown:?}");
    // The emotion shows in the shapes that carry it.
    assert!(
        smile[0] > 0.5 && smile[0] > 3.0 * smile[1].max(smile[2]),
        "smile {smile:?}"
    );
    assert!(brow[1] > 2.0 * brow[0], "brow down {brow:?}");
    assert!(frown[2] > 2.0 * frown[0], "frown {frown:?}");
}

#[test]
fn a_synthesised_clip_becomes_a_live_link_face_csv_whose_lips_meet_at_p_b_m() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, json) = (
        dir.path().join("hello.arkit.csv"),
        dir.path().join("hello.json"),
    );
    for out in [&csv, &json] {
        let o = facepem(&[
            "synth",
            "--text",
            "Bob will meet Pam by the map at noon.",
            "--emotion",
            "happy",
            "--out",
            path_str(out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let take = facepem::mocap::read_take(&json, None, &Default::default()).unwrap();
    let (header, rows) = read_csv(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(header.len(), 2 + 52 + 9);
    assert_eq!(
        &header[..3],
        ["Timecode", "BlendShapeCount", "EyeBlinkLeft"]
    );
    assert_eq!(header[2 + 17], "JawOpen");
    assert_eq!(&header[54..57], ["HeadYaw", "HeadPitch", "HeadRoll"]);
    assert_eq!(header.last().unwrap(), "RightEyeRoll");
    assert_eq!(rows.len(), take.n_frames());
    assert_eq!(
        rows[1][0], "00:00:00:00.500",
        "120 Hz frames on a 60 Hz timecode"
    );
    assert_eq!(rows[121][0], "00:00:01:00.500");
    assert!(rows.iter().all(|r| r.len() == header.len() && r[1] == "61"));
    let basis = Basis::shipped();
    let weights: Vec<[f64; 52]> = rows.iter().map(|r| weights_of(&header, r)).collect();
    assert!(weights.iter().flatten().all(|w| (0.0..=1.0).contains(w)));
    let contacts = contact_frames(&take);
    assert!(contacts.len() >= 6, "{} closures", contacts.len());
    for &f in &contacts {
        let gap = rig_gap(basis, &weights[f]);
        eprintln!("synthesised: closure at frame {f}: the rig's lips {gap:.2} mm");
        assert!(
            gap < 0.5,
            "frame {f}: the rig's lips {gap:.2} mm apart at a closure"
        );
    }
    let smile = weights.iter().map(|w| w[at("mouthSmileLeft")]).sum::<f64>() / weights.len() as f64;
    eprintln!("synthesised: mean smile {smile:.3}");
    assert!(smile > 0.3, "a happy line smiles: {smile}");
}

#[test]
fn convert_solves_a_take_against_its_neutral_and_reports_the_fit() {
    let dir = tempfile::tempdir().unwrap();
    let write = |id: &str| {
        let t = corpus_take(id).1;
        let p = dir.path().join(format!("{id}.json"));
        facepem::mocap::write_take(&p, &t, None, &Default::default()).unwrap();
        p
    };
    let (take, neutral) = (write("actor2-s01-happy"), write("actor2-neutral"));
    let out = dir.path().join("a.arkit.csv");
    let o = facepem(&[
        "convert",
        path_str(&take),
        path_str(&out),
        "--neutral",
        path_str(&neutral),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["arkit"]["neutral"], "given");
    assert_eq!(s["arkit"]["converged"], true);
    let r = s["arkit"]["residual_rms_mm"].as_f64().unwrap();
    assert!(r > 0.1 && r < 0.6, "{r}");
    // Without a neutral take the clip's own silences stand in.
    let own = dir.path().join("b.arkit.csv");
    let o = facepem(&["convert", path_str(&take), path_str(&own), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["arkit"]["neutral"], "estimated");
    // Same input → the same bytes.
    let again = dir.path().join("c.arkit.csv");
    assert!(
        facepem(&["convert", path_str(&take), path_str(&again)])
            .status
            .success()
    );
    assert!(std::fs::read(&own).unwrap() == std::fs::read(&again).unwrap());
}

#[test]
fn a_basis_for_another_layout_a_damaged_one_an_unknown_extension_and_gaps_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, filled) = corpus_take("actor1-s01-sad");
    let gappy = dir.path().join("gappy.json");
    facepem::mocap::write_take(&gappy, &raw, None, &Default::default()).unwrap();
    let take = dir.path().join("take.json");
    facepem::mocap::write_take(&take, &filled, None, &Default::default()).unwrap();
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/arkit-facepem-103.json"),
    )
    .unwrap();
    // Another layout's basis: its markers are not the take's.
    let b = Basis::from_json(shipped.as_bytes()).unwrap();
    let ibug = Basis {
        layout: "ibug-68".into(),
        markers: (0..b.markers.len()).map(|i| format!("LM{i}")).collect(),
        ..b.clone()
    };
    let ibug_path = dir.path().join("ibug.json");
    std::fs::write(&ibug_path, ibug.to_json().unwrap()).unwrap();
    let damaged = dir.path().join("damaged.json");
    std::fs::write(&damaged, shipped.replacen("\"jawOpen\"", "\"jawOpem\"", 1)).unwrap();
    let out = dir.path().join("x.arkit.csv");
    let (unknown, c3d) = (dir.path().join("x.arkit.xyz"), dir.path().join("y.c3d"));
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "convert",
                path_str(&take),
                path_str(&out),
                "--arkit-basis",
                path_str(&ibug_path),
            ],
            "the ARKit basis is for layout 'ibug-68'",
        ),
        (
            vec![
                "convert",
                path_str(&take),
                path_str(&out),
                "--arkit-basis",
                path_str(&damaged),
            ],
            "damaged",
        ),
        (vec!["convert", path_str(&gappy), path_str(&out)], "gap"),
        (
            vec!["convert", path_str(&take), path_str(&unknown)],
            ".arkit.csv",
        ),
        (
            vec![
                "convert",
                path_str(&take),
                path_str(&c3d),
                "--neutral",
                path_str(&take),
            ],
            "--neutral is for ARKit curves",
        ),
        (
            vec![
                "convert",
                path_str(&take),
                path_str(&out),
                "--smoothness=-1",
            ],
            "--smoothness",
        ),
    ];
    for (args, want) in cases {
        let o = facepem(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left an output");
    }
}
