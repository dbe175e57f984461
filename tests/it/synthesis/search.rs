//! The search of Eq. 6 against brute force, and the emotion costs of Eqs. 7–8.

use facepem::emotion::EmotionScores;
use facepem::synth::cost::{EmotionCost, FacePemCost, LabelCost, NodeEmotion};
use facepem::synth::search::{Costs, viterbi};
use facepem::take::Emotion;
use rand::{RngExt, SeedableRng};

struct Random {
    unary: Vec<Vec<f64>>,
    pair: Vec<Vec<Vec<f64>>>,
}

impl Costs for Random {
    fn unary(&self, i: usize, node: usize) -> f64 {
        self.unary[i][node]
    }
    fn pair(&self, i: usize, prev: usize, node: usize) -> f64 {
        self.pair[i][prev][node]
    }
}

/// Every path's cost, by enumeration.
fn brute_force(cands: &[Vec<usize>], c: &Random) -> f64 {
    fn go(i: usize, prev: Option<usize>, acc: f64, cands: &[Vec<usize>], c: &Random) -> f64 {
        if i == cands.len() {
            return acc;
        }
        cands[i]
            .iter()
            .map(|&n| {
                go(
                    i + 1,
                    Some(n),
                    acc + c.unary(i, n) + prev.map_or(0.0, |p| c.pair(i, p, n)),
                    cands,
                    c,
                )
            })
            .fold(f64::INFINITY, f64::min)
    }
    go(0, None, 0.0, cands, c)
}

#[test]
fn viterbi_equals_brute_force_on_small_trellises() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let (n, nodes) = (rng.random_range(1..6), 6);
        let cands: Vec<Vec<usize>> = (0..n)
            .map(|_| {
                let mut v: Vec<usize> = (0..nodes).filter(|_| rng.random::<f64>() < 0.6).collect();
                if v.is_empty() {
                    v.push(rng.random_range(0..nodes));
                }
                v
            })
            .collect();
        let c = Random {
            unary: (0..n)
                .map(|_| (0..nodes).map(|_| rng.random_range(0.0..5.0)).collect())
                .collect(),
            pair: (0..n)
                .map(|_| {
                    (0..nodes)
                        .map(|_| (0..nodes).map(|_| rng.random_range(0.0..5.0)).collect())
                        .collect()
                })
                .collect(),
        };
        let (path, cost) = viterbi(&cands, &c).unwrap();
        let recomputed: f64 = path
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                c.unary(i, p)
                    + if i > 0 {
                        c.pair(i, path[i - 1], p)
                    } else {
                        0.0
                    }
            })
            .sum();
        assert!(
            (cost - brute_force(&cands, &c)).abs() < 1e-9,
            "viterbi {cost} vs brute force"
        );
        assert!(
            (cost - recomputed).abs() < 1e-9,
            "the path has the reported cost"
        );
        assert!(path.iter().zip(&cands).all(|(p, c)| c.contains(p)));
    }
    assert!(
        viterbi(
            &[vec![1], vec![]],
            &Random {
                unary: vec![],
                pair: vec![]
            }
        )
        .is_none()
    );
}

#[test]
fn the_facepem_cost_prefers_the_more_expressive_of_two_same_label_nodes() {
    let weak = NodeEmotion {
        label: Some(Emotion::Angry),
        pov: EmotionScores::from_array([0.5, 2.0, 1.0]),
    };
    let strong = NodeEmotion {
        label: Some(Emotion::Angry),
        pov: EmotionScores::from_array([0.1, 8.0, 0.3]),
    };
    let (label, pem) = (LabelCost { c: 1.0 }, FacePemCost { c: 1.0 });
    assert_eq!(
        label.cost(&weak, Emotion::Angry),
        label.cost(&strong, Emotion::Angry),
        "Eq. 7 cannot tell them apart"
    );
    assert!(
        pem.cost(&strong, Emotion::Angry) < pem.cost(&weak, Emotion::Angry),
        "Eq. 8 can"
    );
    assert_eq!(label.cost(&weak, Emotion::Sad), 1.0);
    // The values of Eqs. 7 and 8 themselves, at the default C = 2.
    let (label, pem) = (LabelCost { c: 2.0 }, FacePemCost { c: 2.0 });
    assert_eq!(label.cost(&weak, Emotion::Sad), 2.0);
    assert_eq!(label.cost(&weak, Emotion::Angry), 0.0);
    assert!((pem.cost(&strong, Emotion::Angry) - 2.0 * (1.0 - 0.8)).abs() < 1e-12);
    assert!((pem.cost(&weak, Emotion::Happy) - 2.0 * (1.0 - 0.05)).abs() < 1e-12);
    // POVs beyond the 0–10 scale are clamped to it.
    let over = NodeEmotion {
        label: Some(Emotion::Sad),
        pov: EmotionScores::from_array([0.0, -1.0, 12.0]),
    };
    assert_eq!(pem.cost(&over, Emotion::Sad), 0.0);
    assert_eq!(pem.cost(&over, Emotion::Angry), 2.0);
}

/// Equal paths are decided the same way every time (the earliest candidate,
/// at every segment), so a refactor of the search cannot change a clip.
#[test]
fn ties_go_to_the_earliest_candidate() {
    let flat = Random {
        unary: vec![vec![0.0; 3]; 3],
        pair: vec![vec![vec![0.0; 3]; 3]; 3],
    };
    let cands = vec![vec![0, 1, 2]; 3];
    assert_eq!(viterbi(&cands, &flat).unwrap(), (vec![0, 0, 0], 0.0));
    // A later candidate wins only when strictly cheaper.
    let mut c = flat;
    c.unary[2][2] = -1.0;
    c.pair[1][1][0] = -0.5;
    assert_eq!(viterbi(&cands, &c).unwrap().0, vec![1, 0, 2]);
}
