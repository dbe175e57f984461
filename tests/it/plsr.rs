//! The one real check available here: FacePEM's pipeline on real facial
//! landmark motion with real human ratings (`../shared/data/plsr`: 40 clips,
//! 68 2D landmarks × 10 frames; R package `plsr`, GPL-3, read in place and
//! never copied). Eight-fold cross-validation (clip i in fold i mod 8; 35
//! clips to train on, leave-one-out cost the suite minutes), against the plsr
//! package's own method — PLS regression on the raw landmark coordinates,
//! its number of components chosen by an inner 5-fold cross-validation in
//! each training fold, on the same folds — written here from scratch (NIPALS). Skipped, with a
//! message, where the folder is absent.

use facepem::emotion::EmotionScores;
use facepem::layout::MarkerLayout;
use facepem::metric::takes::Takes;
use facepem::metric::train::{TrainConfig, TrainingData, train_on};
use facepem::take::{Emotion, Take};
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let dir = crate::common::shared_data("plsr");
    dir.join("tracking_data.csv").is_file().then_some(dir)
}

fn rows(path: PathBuf) -> Vec<Vec<f64>> {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    rdr.records()
        .map(|r| {
            r.unwrap()
                .iter()
                .skip(1)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn facepem_on_real_landmark_motion_with_human_ratings_unless_shared_data_is_missing() {
    let Some(dir) = data_dir() else {
        crate::common::skip("real-data check: ../shared/data/plsr is absent");
        return;
    };
    let layout = MarkerLayout::ibug_68();
    let tracks = rows(dir.join("tracking_data.csv"));
    let ratings = rows(dir.join("rating_data.csv"));
    assert_eq!((tracks.len(), ratings.len()), (40, 40));
    // 10 frames × 68 landmarks × (x, y), image y down; to mm-like units, y up, z = 0.
    let takes: Vec<Take> = tracks
        .iter()
        .map(|t| {
            let pos: Vec<f64> = t
                .chunks(2)
                .flat_map(|xy| [400.0 * xy[0], -400.0 * xy[1], 0.0])
                .collect();
            Take::new(30.0, layout.names(), pos, vec![true; 680]).unwrap()
        })
        .collect();
    // Rating columns: happy, sad, surprised, disgusted, angry, fearful, interested (0–100).
    let pov: Vec<[f64; 3]> = ratings
        .iter()
        .map(|r| [r[0] / 10.0, r[4] / 10.0, r[1] / 10.0])
        .collect();
    let emotions: Vec<Emotion> = pov
        .iter()
        .map(|p| Emotion::ALL[(0..3).fold(0, |b, i| if p[i] > p[b] { i } else { b })])
        .collect();
    let data = TrainingData {
        ids: (1..=40).map(|i| format!("clip{i}")).collect(),
        actors: vec!["real".into(); 40],
        emotions: emotions.into_iter().map(Some).collect(),
        takes: Takes::Loaded(takes),
        pov: pov.iter().map(|&p| EmotionScores::from_array(p)).collect(),
        reference_actor: "real".into(),
        neutral: Default::default(),
    };
    // The landmarks come normalised already (and 2D): no head-motion removal or alignment.
    let config = TrainConfig {
        step: 1,
        cv_folds: 4,
        normalise: false,
        ..TrainConfig::default()
    };
    let source = ("plsr (real)".to_string(), false);
    let (mut sq, mut base) = ([0.0; 3], [0.0; 3]);
    for fold in 0..FOLDS {
        let (train, test): (Vec<usize>, Vec<usize>) = (0..40).partition(|&k| k % FOLDS != fold);
        let (_, r) = train_on(layout, &source, &data, &train, &test, &config).unwrap();
        let mean: [f64; 3] = std::array::from_fn(|k| {
            train.iter().map(|&j| pov[j][k]).sum::<f64>() / train.len() as f64
        });
        for (h, &i) in r.heldout.iter().zip(&test) {
            for k in 0..3 {
                sq[k] += (h.predicted[Emotion::ALL[k]] - pov[i][k]).powi(2);
                base[k] += (mean[k] - pov[i][k]).powi(2);
            }
        }
    }
    let rmse = sq.map(|s| (s / 40.0).sqrt());
    let baseline = base.map(|s| (s / 40.0).sqrt());
    let pls = pls_baseline(&tracks, &pov);
    eprintln!(
        "plsr 8-fold RMSE (0–10 scale), happy/angry/sad: FacePEM {rmse:.3?}, PLS on the coordinates {pls:.3?}, training mean {baseline:.3?}"
    );
    // Measured (8 folds): on a par with PLS — better on happy and angry (2.071
    // against 2.175, 1.821 against 1.971), 5% worse on sad (1.747 against
    // 1.660); leave-one-out gave 1.907/1.904, 1.803/1.916, 1.583/1.504.
    for k in 0..3 {
        assert!(
            rmse[k] <= 1.06 * pls[k] && rmse[k] < baseline[k],
            "{}: FacePEM {:.3} against PLS {:.3} and the training mean {:.3}",
            ["happy", "angry", "sad"][k],
            rmse[k],
            pls[k],
            baseline[k]
        );
    }
}

/// PLS2 by NIPALS on centred `x` (n × p) and `y` (n × 3) with up to `a`
/// components; returns a predictor giving, for a sample, the prediction with
/// each number of components 1..=a (PLS components are nested).
fn nipals(x: &[Vec<f64>], y: &[[f64; 3]], a: usize) -> impl Fn(&[f64]) -> Vec<[f64; 3]> {
    let (n, p) = (x.len(), x[0].len());
    let xm: Vec<f64> = (0..p)
        .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n as f64)
        .collect();
    let ym: [f64; 3] = std::array::from_fn(|k| y.iter().map(|r| r[k]).sum::<f64>() / n as f64);
    let mut e: Vec<Vec<f64>> = x
        .iter()
        .map(|r| r.iter().zip(&xm).map(|(v, m)| v - m).collect())
        .collect();
    let mut f: Vec<[f64; 3]> = y
        .iter()
        .map(|r| std::array::from_fn(|k| r[k] - ym[k]))
        .collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let (mut ws, mut ps, mut cs) = (vec![], vec![], vec![]);
    for _ in 0..a {
        let var = |k: usize| f.iter().map(|r| r[k] * r[k]).sum::<f64>();
        let col = (0..3).max_by(|&i, &j| var(i).total_cmp(&var(j))).unwrap();
        let mut u: Vec<f64> = f.iter().map(|r| r[col]).collect();
        let (mut w, mut t, mut c) = (vec![0.0; p], vec![0.0; n], [0.0; 3]);
        for _ in 0..500 {
            w = (0..p)
                .map(|j| (0..n).map(|i| e[i][j] * u[i]).sum())
                .collect();
            let norm = dot(&w, &w).sqrt();
            w.iter_mut().for_each(|v| *v /= norm);
            let t_new: Vec<f64> = e.iter().map(|r| dot(r, &w)).collect();
            let tt = dot(&t_new, &t_new);
            c = std::array::from_fn(|k| (0..n).map(|i| f[i][k] * t_new[i]).sum::<f64>() / tt);
            let cc = dot(&c, &c);
            u = f.iter().map(|r| dot(r, &c) / cc).collect();
            let change = t_new
                .iter()
                .zip(&t)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            t = t_new;
            if change <= 1e-10 * dot(&t, &t).sqrt() {
                break;
            }
        }
        let tt = dot(&t, &t);
        let load: Vec<f64> = (0..p)
            .map(|j| (0..n).map(|i| e[i][j] * t[i]).sum::<f64>() / tt)
            .collect();
        for i in 0..n {
            for j in 0..p {
                e[i][j] -= t[i] * load[j];
            }
            for k in 0..3 {
                f[i][k] -= t[i] * c[k];
            }
        }
        ws.push(w);
        ps.push(load);
        cs.push(c);
    }
    move |x: &[f64]| {
        // Scores by deflating the new sample with the same weights and loadings.
        let mut r: Vec<f64> = x.iter().zip(&xm).map(|(v, m)| v - m).collect();
        let mut out = ym;
        let mut by_components = Vec::with_capacity(ws.len());
        for ((w, p), c) in ws.iter().zip(&ps).zip(&cs) {
            let t = dot(&r, w);
            r.iter_mut().zip(p).for_each(|(v, l)| *v -= t * l);
            (0..3).for_each(|k| out[k] += t * c[k]);
            by_components.push(out);
        }
        by_components
    }
}

/// Leave-one-out RMSE per emotion of PLS on the raw coordinates (all ten
/// frames), its components (1–10) chosen by 5-fold CV inside each training
/// fold — averaged over four assignments of the inner folds, because on 39
/// clips which clips share a fold moves the figure by as much as 0.2.
const FOLDS: usize = 8;

fn pls_baseline(tracks: &[Vec<f64>], pov: &[[f64; 3]]) -> [f64; 3] {
    const MOST: usize = 10;
    let n = tracks.len();
    let clamp = |p: [f64; 3]| p.map(|v| v.clamp(0.0, 10.0));
    let mut total = [0.0; 3];
    for seed in 1..=4 {
        let mut sq = [0.0; 3];
        for i in 0..n {
            let train: Vec<usize> = (0..n).filter(|&k| k % FOLDS != i % FOLDS).collect();
            let fold = facepem::metric::regress::folds(train.len(), 5, seed);
            let sub = |keep: &dyn Fn(usize) -> bool| -> (Vec<Vec<f64>>, Vec<[f64; 3]>) {
                train
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| keep(*k))
                    .map(|(_, &j)| (tracks[j].clone(), pov[j]))
                    .unzip()
            };
            let mut cv = [0.0; MOST];
            for f in 0..5 {
                let (tx, ty) = sub(&|k| fold[k] != f);
                let (vx, vy) = sub(&|k| fold[k] == f);
                let model = nipals(&tx, &ty, MOST);
                for (x, y) in vx.iter().zip(&vy) {
                    for (a, p) in model(x).into_iter().enumerate() {
                        cv[a] += (0..3).map(|k| (clamp(p)[k] - y[k]).powi(2)).sum::<f64>();
                    }
                }
            }
            let a = (0..MOST).min_by(|&a, &b| cv[a].total_cmp(&cv[b])).unwrap();
            let (tx, ty) = sub(&|_| true);
            let p = clamp(nipals(&tx, &ty, a + 1)(&tracks[i])[a]);
            for k in 0..3 {
                sq[k] += (p[k] - pov[i][k]).powi(2);
            }
        }
        for k in 0..3 {
            total[k] += (sq[k] / n as f64).sqrt() / 4.0;
        }
    }
    total
}
