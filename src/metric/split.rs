//! Train/test splits of the takes: a seeded hold-out of a quarter, stratified
//! by emotion and actor, or each actor held out in turn.

use rand::RngExt;
use std::collections::BTreeMap;

/// Indices of test takes, holding out `fraction` of each (emotion, actor)
/// cell; the fractional part is carried from cell to cell so the total is exact.
pub fn stratified_holdout<K: Ord>(keys: &[K], fraction: f64, seed: u64) -> Vec<usize> {
    let mut cells: BTreeMap<&K, Vec<usize>> = BTreeMap::new();
    for (i, k) in keys.iter().enumerate() {
        cells.entry(k).or_default().push(i);
    }
    let mut rng = crate::corpus::rng_stream(seed, 0x5911);
    let (mut carry, mut test) = (0.0, Vec::new());
    for (_, mut idx) in cells {
        for i in (1..idx.len()).rev() {
            idx.swap(i, rng.random_range(0..=i));
        }
        let want = fraction * idx.len() as f64 + carry;
        let take = want.round() as usize;
        carry = want - take as f64;
        test.extend(idx.into_iter().take(take));
    }
    test.sort_unstable();
    test
}
