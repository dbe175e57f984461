//! Editing (Section 5.2): each operation does what it says to the markers,
//! checked against the recorded take and against FacePEM reading the
//! written take afresh; the cue; the command line; the editor page.

pub(crate) mod cli;
pub(crate) mod page;

use crate::common::shared_corpus;
use facepem::edit::Editor;
use facepem::edit::ops::{Op, Propagate};
use facepem::emotion::Emotion;
use facepem::metric::FacePem;
use facepem::take::Take;
use std::sync::{Arc, OnceLock};

pub(crate) fn model() -> Arc<FacePem> {
    static M: OnceLock<Arc<FacePem>> = OnceLock::new();
    M.get_or_init(|| Arc::new(FacePem::shipped().unwrap()))
        .clone()
}

/// A corpus take (with its alignment) and its actor's neutral take.
pub(crate) fn take(id: &str) -> (Take, Take) {
    let c = shared_corpus();
    let e = c.manifest.takes.iter().find(|t| t.id == id).unwrap();
    (c.take(e).unwrap(), c.neutral(&e.actor).unwrap().unwrap())
}

fn editor(id: &str) -> Editor {
    let (t, n) = take(id);
    Editor::new(model(), t, Some(&n), id).unwrap()
}

/// Largest displacement of each marker between two takes of one marker set.
fn moved(a: &Take, b: &Take, frames: std::ops::Range<usize>) -> Vec<f64> {
    (0..a.n_markers())
        .map(|j| {
            frames
                .clone()
                .filter(|&f| a.is_valid(f, j))
                .map(|f| dist(a.point(f, j), b.point(f, j)))
                .fold(0.0, f64::max)
        })
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Region `name`'s LRC of every frame of a take, read afresh by the model.
fn lrc_of(take: &Take, neutral: &Take, name: &str) -> Vec<f64> {
    let m = model();
    let r = m
        .regions
        .iter()
        .position(|p| p.region.name() == name)
        .unwrap();
    let t = m.normalise(take, "t").unwrap();
    let face = m.neutral_face_of(neutral, "n").unwrap();
    let moved = facepem::metric::features::relative_frames(t.positions(), &face, &m.neutral_face);
    facepem::metric::omv::lrc(&m.regions[r..=r], &moved, t.n_markers(), 1).remove(0)
}

fn region_markers(name: &str) -> Vec<usize> {
    model()
        .regions
        .iter()
        .find(|p| p.region.name() == name)
        .unwrap()
        .markers
        .clone()
}

#[test]
fn scaling_the_mouth_moves_only_mouth_markers_and_scales_its_lrc_about_the_mean() {
    let id = "actor2-s03-happy";
    let (raw, neutral) = take(id);
    let mut ed = editor(id);
    let mouth = region_markers("mouth");
    ed.apply(&Op::Scale {
        region: "mouth".into(),
        factor: 1.5,
        frames: Some([120, 480]),
        ease: Some(0.1),
    })
    .unwrap();
    let out = ed.edited_take();
    let d = moved(&raw, &out, 0..raw.n_frames());
    for (j, &x) in d.iter().enumerate() {
        if mouth.contains(&j) {
            continue;
        }
        assert_eq!(
            x,
            0.0,
            "{} is not a mouth marker but moved",
            raw.labels()[j]
        );
    }
    let most = mouth.iter().map(|&j| d[j]).fold(0.0, f64::max);
    assert!(most > 1.0, "the mouth barely moved: {most} mm");
    assert_eq!(
        moved(&raw, &out, 0..120).iter().sum::<f64>(),
        0.0,
        "frames before the range moved"
    );
    assert_eq!(
        moved(&raw, &out, 480..raw.n_frames()).iter().sum::<f64>(),
        0.0,
        "frames after it moved"
    );
    // Read afresh: inside the eased range, the LRC is the mean plus 1.5 times
    // its deviation (the written take, not the editor's own numbers).
    let (before, after) = (
        lrc_of(&raw, &neutral, "mouth"),
        lrc_of(&out, &neutral, "mouth"),
    );
    let k = before.len() / raw.n_frames();
    let mean: Vec<f64> = (0..k)
        .map(|c| (120..480).map(|f| before[f * k + c]).sum::<f64>() / 360.0)
        .collect();
    for f in (140..460).step_by(7) {
        for c in 0..k {
            let want = mean[c] + 1.5 * (before[f * k + c] - mean[c]);
            let got = after[f * k + c];
            assert!(
                (got - want).abs() < 1e-6,
                "frame {f} component {c}: {got} vs {want}"
            );
        }
    }
    // The ease: half way up the ramp, half the change.
    let f = 126; // 6.5 of the ease's 12 frames in
    let w = facepem::edit::envelope::ramp(6.5 / 12.0);
    let want = mean[0] + (1.0 + 0.5 * w) * (before[f * k] - mean[0]);
    assert!(
        (after[f * k] - want).abs() < 1e-6,
        "eased frame: {} vs {want}",
        after[f * k]
    );
}

#[test]
fn a_marker_move_is_met_at_the_key_frame_and_fades_over_the_falloff() {
    let id = "actor1-s04-sad";
    let (raw, _) = take(id);
    let mut ed = editor(id);
    let j = raw.marker_index("MOUTH_CORNER_L").unwrap();
    let by = [0.0, 3.0, 0.0];
    ed.apply(&Op::Move {
        marker: "MOUTH_CORNER_L".into(),
        by,
        frame: 240,
        falloff: Some(0.2),
        propagate: Propagate::Falloff,
        frames: None,
        ease: None,
    })
    .unwrap();
    let out = ed.edited_take();
    let at = |f: usize| sub(out.point(f, j), raw.point(f, j));
    let d = at(240);
    assert!(
        dist(d, by) < 1e-6, // met exactly (the issue asks 0.1 mm)
        "at the key frame the marker moved {d:?}, not {by:?}"
    );
    // 0.2 s is 24 frames: half way, half the move; at 24 frames, none.
    for f in [228, 252] {
        let len = dist(at(f), [0.0; 3]);
        assert!(
            (len - 1.5).abs() < 0.1,
            "frame {f}: moved {len} mm, half of 3 is 1.5"
        );
    }
    for f in [215, 216, 264, 265, 600] {
        assert_eq!(
            dist(at(f), [0.0; 3]),
            0.0,
            "frame {f} is beyond the falloff"
        );
    }
    let d = moved(&raw, &out, 0..raw.n_frames());
    let mouth = region_markers("mouth");
    assert!(
        d.iter()
            .enumerate()
            .all(|(i, &x)| x == 0.0 || mouth.contains(&i))
    );
    // The move is carried by the mouth basis, not by that one marker alone.
    let others = mouth.iter().filter(|&&i| i != j && d[i] > 0.3).count();
    assert!(
        others >= 3,
        "only {others} other mouth markers followed the corner"
    );
}

#[test]
fn a_weight_change_is_met_at_its_key_frame_and_propagates_by_similarity() {
    let id = "actor3-s01-angry";
    let (raw, neutral) = take(id);
    let before = lrc_of(&raw, &neutral, "eye");
    let k = before.len() / raw.n_frames();
    let mut ed = editor(id);
    ed.apply(&Op::Weight {
        region: "eye".into(),
        component: 1,
        delta: Some(1.5),
        value: None,
        frame: 200,
        falloff: Some(0.3),
        propagate: Propagate::Falloff,
        frames: None,
        ease: None,
    })
    .unwrap();
    let after = lrc_of(&ed.edited_take(), &neutral, "eye");
    let change = |f: usize, c: usize| after[f * k + c] - before[f * k + c];
    assert!((change(200, 1) - 1.5).abs() < 1e-6, "{}", change(200, 1));
    assert!(
        (change(182, 1) - 0.75).abs() < 1e-6,
        "half way: {}",
        change(182, 1)
    );
    assert!(change(236, 1).abs() < 1e-9 && change(164, 1).abs() < 1e-9);
    assert!(
        (0..k)
            .filter(|&c| c != 1)
            .all(|c| change(200, c).abs() < 1e-6)
    );
    // Setting a value reaches it.
    ed.apply(&Op::Weight {
        region: "eye".into(),
        component: 0,
        delta: None,
        value: Some(-2.0),
        frame: 500,
        falloff: Some(0.1),
        propagate: Propagate::Falloff,
        frames: None,
        ease: None,
    })
    .unwrap();
    let after = lrc_of(&ed.edited_take(), &neutral, "eye");
    assert!((after[500 * k] + 2.0).abs() < 1e-6, "{}", after[500 * k]);
    // By similarity: a frame shaped like the key frame changes nearly as
    // much, a frame unlike it much less, however far away each is.
    let mut ed = editor(id);
    let key = 300;
    let d = |f: usize| {
        (0..k)
            .map(|c| (before[f * k + c] - before[key * k + c]).powi(2))
            .sum::<f64>()
    };
    let far: Vec<usize> = (0..raw.n_frames())
        .filter(|f| f.abs_diff(key) > 200)
        .collect();
    let like = *far.iter().min_by(|a, b| d(**a).total_cmp(&d(**b))).unwrap();
    let unlike = *far.iter().max_by(|a, b| d(**a).total_cmp(&d(**b))).unwrap();
    ed.apply(&Op::Weight {
        region: "eye".into(),
        component: 0,
        delta: Some(2.0),
        value: None,
        frame: key,
        falloff: None,
        propagate: Propagate::Similarity,
        frames: None,
        ease: None,
    })
    .unwrap();
    let after = lrc_of(&ed.edited_take(), &neutral, "eye");
    let ch = |f: usize| after[f * k] - before[f * k];
    assert!((ch(key) - 2.0).abs() < 1e-6);
    assert!(
        ch(like) > 1.0,
        "a frame like the key frame changed {}",
        ch(like)
    );
    assert!(
        ch(unlike) < 0.5 * ch(like),
        "unlike {} vs like {}",
        ch(unlike),
        ch(like)
    );
}

#[test]
fn copying_a_region_brings_the_other_takes_motion_at_matching_phonemes() {
    let id = "actor1-s05-happy";
    let (raw, neutral) = take(id);
    let c = shared_corpus();
    let entry = c.manifest.takes.iter().find(|t| t.id == id).unwrap();
    let file = c.dir.join(&entry.file);
    let align = c.dir.join(&entry.alignment);
    let copy = |from: &std::path::Path, alignment: &std::path::Path| Op::Copy {
        region: "forehead".into(),
        from: from.to_path_buf(),
        alignment: Some(alignment.to_path_buf()),
        neutral: None,
        frames: None,
        ease: None,
    };
    // From itself: nothing changes (the warp is the identity).
    let mut ed = editor(id);
    ed.apply(&copy(&file, &align)).unwrap();
    let same = moved(&raw, &ed.edited_take(), 0..raw.n_frames());
    assert!(
        same.iter().all(|&x| x < 1e-9),
        "{}",
        same.iter().fold(0.0f64, |a, b| a.max(*b))
    );
    // From the same sentence read sadly by the same actor.
    let other_id = "actor1-s05-sad";
    let oe = c.manifest.takes.iter().find(|t| t.id == other_id).unwrap();
    let (other, _) = take(other_id);
    let mut ed = editor(id);
    let mut op = copy(&c.dir.join(&oe.file), &c.dir.join(&oe.alignment));
    if let Op::Copy { neutral: n, .. } = &mut op {
        let ne = c
            .manifest
            .neutral
            .iter()
            .find(|n| n.actor == entry.actor)
            .unwrap();
        *n = Some(c.dir.join(&ne.file));
    }
    ed.apply(&op).unwrap();
    let out = ed.edited_take();
    let mine = lrc_of(&out, &neutral, "forehead");
    let theirs = lrc_of(&other, &neutral, "forehead");
    let k = mine.len() / out.n_frames();
    let (a, b) = (
        raw.alignment.as_ref().unwrap(),
        other.alignment.as_ref().unwrap(),
    );
    assert_eq!(a.len(), b.len(), "one sentence, one phoneme sequence");
    // Within each phoneme, time runs linearly from its start to its end in
    // the other take: frame f here is the other's fractional frame g.
    let mut worst = 0.0f64;
    for (s, t) in a.segments().iter().zip(b.segments()) {
        let first = (s.start * raw.fps()).ceil() as usize;
        let last = ((s.end * raw.fps()).ceil() as usize).min(out.n_frames());
        for f in first..last {
            let u = (f as f64 / raw.fps() - s.start) / s.duration();
            let g = (t.start + u * t.duration()) * other.fps();
            let (lo, frac) = (g.floor() as usize, g.fract());
            let hi = (lo + 1).min(other.n_frames() - 1);
            for c in 0..k {
                let want = theirs[lo * k + c] * (1.0 - frac) + theirs[hi * k + c] * frac;
                worst = worst.max((mine[f * k + c] - want).abs());
            }
        }
    }
    assert!(worst < 1e-6, "worst {worst}");
    let d = moved(&raw, &out, 0..raw.n_frames());
    let forehead = region_markers("forehead");
    assert!(
        d.iter()
            .enumerate()
            .all(|(i, &x)| x == 0.0 || forehead.contains(&i))
    );
}

#[test]
fn amplifying_an_emotion_by_two_raises_its_pov_by_two_for_every_actor_and_emotion() {
    let m = model();
    let mut report = vec![];
    for actor in 1..=4 {
        for emo in ["happy", "angry", "sad"] {
            let id = format!("actor{actor}-s02-{emo}");
            let (_, neutral) = take(&id);
            for (target, amount) in [(Emotion::Happy, 2.0), (Emotion::Sad, 2.0)] {
                let mut ed = editor(&id);
                let before = ed.pov().unwrap()[target];
                let step = ed
                    .apply(&Op::Emotion {
                        emotion: target,
                        amount,
                        frames: None,
                        ease: None,
                    })
                    .unwrap();
                // FacePEM reading the written take afresh, not the editor's cue.
                let fresh = m
                    .score_take(&ed.edited_take(), Some(&neutral), &id)
                    .unwrap()
                    .pov[target];
                assert!(
                    (fresh - step.pov[target]).abs() < 1e-3, // the nose (the face is aligned on it) is left alone; gaps refilled
                    "{id}: the cue says {} but the take scores {fresh}",
                    step.pov[target]
                );

                if before + amount <= 10.0 {
                    assert!(
                        (fresh - before - amount).abs() <= 0.1, // the issue asks ±0.5; the search stops within 0.05
                        "{id} {target}: {before:.2} -> {fresh:.2}, not +{amount}"
                    );
                } else {
                    assert!(
                        fresh >= 9.5,
                        "{id} {target}: {before:.2} -> {fresh:.2}, not to the top"
                    );
                }
                report.push(format!("{id} {target} {before:.2}->{fresh:.2}"));
            }
        }
    }
    // Attenuating: the happy takes lose two.
    for actor in 1..=4 {
        let id = format!("actor{actor}-s04-happy");
        let mut ed = editor(&id);
        let before = ed.pov().unwrap().happy;
        let after = ed
            .apply(&Op::Emotion {
                emotion: Emotion::Happy,
                amount: -2.0,
                frames: None,
                ease: None,
            })
            .unwrap()
            .pov
            .happy;
        assert!(
            (before - 2.0 - after).abs() <= 0.1,
            "{id}: {before:.2} -> {after:.2}"
        );
        report.push(format!("{id} happy {before:.2}->{after:.2}"));
    }
    eprintln!("{}", report.join("\n"));
}

#[test]
fn the_cue_is_what_facepem_reads_from_the_edited_take() {
    let id = "actor4-s06-angry";
    let (_, neutral) = take(id);
    let mut ed = editor(id);
    let m = model();
    let ops = [
        Op::Scale {
            region: "mouth".into(),
            factor: 1.4,
            frames: None,
            ease: None,
        },
        Op::Weight {
            region: "left_cheek".into(),
            component: 0,
            delta: Some(3.0),
            value: None,
            frame: 400,
            falloff: Some(1.0),
            propagate: Propagate::Falloff,
            frames: None,
            ease: None,
        },
        Op::Move {
            marker: "LLIP_IN2".into(),
            by: [1.0, -2.0, 0.5],
            frame: 700,
            falloff: Some(0.5),
            propagate: Propagate::Falloff,
            frames: None,
            ease: None,
        },
        Op::Emotion {
            emotion: Emotion::Sad,
            amount: 1.0,
            frames: Some([300, 900]),
            ease: Some(0.2),
        },
    ];
    for op in &ops {
        let cue = ed.apply(op).unwrap().pov;
        let fresh = m
            .score_take(&ed.edited_take(), Some(&neutral), id)
            .unwrap()
            .pov;
        for e in Emotion::ALL {
            assert!(
                (cue[e] - fresh[e]).abs() < 1e-6,
                "{}: {e} cue {} vs {}",
                op.name(),
                cue[e],
                fresh[e]
            );
        }
    }
}
