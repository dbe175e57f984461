//! Blind clip ids, participant codes and counterbalanced viewing orders.
//!
//! Clips compared with each other (one item and target emotion, shown in
//! `k` conditions) form a group. Participant `p` sees group `g` in `k`
//! rounds; in round `r` they see condition `σ_g[(p + g + r) mod k]`, a
//! cyclic Latin square whose columns `σ_g` are a seeded permutation: over
//! any `k` consecutive participants every condition of a group is shown
//! first, second, … exactly once. Within a round the groups come in an
//! order shuffled per participant. Everything follows from the plan's seed.
//!
//! ```
//! use facepem::study::order::orders;
//! // Two groups of two conditions each (clips 0, 1 and 2, 3), four participants.
//! let o = orders(7, &[vec![0, 1], vec![2, 3]], 4);
//! assert!(o.iter().all(|p| { let mut s = p.clone(); s.sort(); s == [0, 1, 2, 3] }));
//! // Every clip of group 0 is seen in round 1 by half of the participants.
//! let first: Vec<usize> = o.iter().map(|p| *p.iter().find(|&&c| c < 2).unwrap()).collect();
//! assert_eq!(first.iter().filter(|&&c| c == 0).count(), 2);
//! ```

use crate::corpus::rng_stream;
use rand::RngExt;
use rand::seq::SliceRandom;
use std::collections::BTreeSet;

const BLIND_STREAM: u64 = 0x0062_6c69_6e64;
const CODE_STREAM: u64 = 0x636f_6465;
const ORDER_STREAM: u64 = 0x006f_7264_6572;
/// Letters and digits no one misreads (no 0/O, 1/I/L).
const CODE_ALPHABET: &[u8] = b"ABCDEFGHJKMNPQRSTUVWXYZ23456789";

/// `n` distinct blind clip ids (`c` and 8 hex digits), in clip order.
pub fn blind_ids(seed: u64, n: usize) -> Vec<String> {
    let mut rng = rng_stream(seed, BLIND_STREAM);
    distinct(n, || format!("c{:08x}", rng.random::<u32>()))
}

/// `n` distinct participant codes of eight characters.
pub fn participant_codes(seed: u64, n: usize) -> Vec<String> {
    let mut rng = rng_stream(seed, CODE_STREAM);
    distinct(n, || {
        (0..8)
            .map(|_| CODE_ALPHABET[rng.random_range(0..CODE_ALPHABET.len())] as char)
            .collect()
    })
}

fn distinct(n: usize, mut next: impl FnMut() -> String) -> Vec<String> {
    let mut seen = BTreeSet::new();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let id = next();
        if seen.insert(id.clone()) {
            out.push(id);
        }
    }
    out
}

/// Each participant's viewing order of clip indices, for `groups` of clips
/// compared with each other (see the module documentation).
pub fn orders(seed: u64, groups: &[Vec<usize>], participants: usize) -> Vec<Vec<usize>> {
    let mut rng = rng_stream(seed, ORDER_STREAM);
    let columns: Vec<Vec<usize>> = groups
        .iter()
        .map(|g| {
            let mut s: Vec<usize> = (0..g.len()).collect();
            s.shuffle(&mut rng);
            s
        })
        .collect();
    let rounds = groups.iter().map(Vec::len).max().unwrap_or(0);
    (0..participants)
        .map(|p| {
            let mut order = Vec::new();
            for r in 0..rounds {
                let mut shown: Vec<usize> =
                    (0..groups.len()).filter(|&g| groups[g].len() > r).collect();
                shown.shuffle(&mut rng);
                for g in shown {
                    let k = groups[g].len();
                    order.push(groups[g][columns[g][(p + g + r) % k]]);
                }
            }
            order
        })
        .collect()
}
