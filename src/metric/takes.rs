//! The takes a training run reads, and how its passes read them. A corpus's
//! takes are read from their files each time a pass needs them rather than
//! held together, since training makes two more copies of each (normalised,
//! then moved onto the reference neutral face) and a grown corpus's
//! positions alone can fill the memory. Takes given in memory (landmarks
//! read some other way) are borrowed as they are.

use crate::corpus::Corpus;
use crate::error::Result;
use crate::take::Take;
use rayon::prelude::*;
use std::borrow::Cow;

/// Where a training run's takes come from.
#[derive(Debug, Clone)]
pub enum Takes {
    /// The corpus's takes (its manifest's order), read when needed.
    Corpus(Box<Corpus>),
    /// Takes already in memory.
    Loaded(Vec<Take>),
}

/// How many takes a streaming pass reads at once: enough to keep both cores
/// busy, few enough that their copies stay small beside the corpus.
const CHUNK: usize = 8;

impl Takes {
    pub fn len(&self) -> usize {
        match self {
            Takes::Corpus(c) => c.manifest.takes.len(),
            Takes::Loaded(t) => t.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Take `i`, read from its file or borrowed.
    pub fn get(&self, i: usize) -> Result<Cow<'_, Take>> {
        match self {
            Takes::Corpus(c) => c.take(&c.manifest.takes[i]).map(Cow::Owned),
            Takes::Loaded(t) => Ok(Cow::Borrowed(&t[i])),
        }
    }

    /// Every take in memory (read now if they were not), for uses that change them.
    pub fn loaded(&mut self) -> Result<&mut Vec<Take>> {
        if let Takes::Corpus(_) = self {
            let all = (0..self.len())
                .into_par_iter()
                .map(|i| self.get(i).map(Cow::into_owned))
                .collect::<Result<_>>()?;
            *self = Takes::Loaded(all);
        }
        match self {
            Takes::Loaded(t) => Ok(t),
            Takes::Corpus(_) => unreachable!("read just above"),
        }
    }
}

/// Computes `f` of each of `items` and hands the results to `add` in the
/// order of `items`, a few at a time: `f` runs in parallel within a chunk,
/// `add` sees the results as a serial loop would, and only a chunk's
/// results are in memory at once.
pub fn fold_chunked<T: Send>(
    items: &[usize],
    f: impl Fn(usize) -> Result<T> + Sync,
    mut add: impl FnMut(Vec<T>) -> Result<()>,
) -> Result<()> {
    for chunk in items.chunks(CHUNK) {
        add(chunk.par_iter().map(|&i| f(i)).collect::<Result<_>>()?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

    fn take(x: f64) -> Take {
        Take::new(120.0, vec!["m".into()], vec![x, 0.0, 0.0], vec![true]).unwrap()
    }

    #[test]
    fn takes_in_memory_are_borrowed_in_their_order() {
        let mut t = Takes::Loaded(vec![take(1.0), take(2.0)]);
        assert_eq!((t.len(), t.is_empty()), (2, false));
        assert!(Takes::Loaded(Vec::new()).is_empty());
        assert!(matches!(t.get(1).unwrap(), Cow::Borrowed(b) if b.positions()[0] == 2.0));
        assert_eq!(t.loaded().unwrap()[0].positions()[0], 1.0);
    }

    #[test]
    fn a_chunked_fold_adds_in_order_and_stops_at_the_first_error() {
        let items: Vec<usize> = (0..20).rev().collect();
        let mut seen = Vec::new();
        fold_chunked(
            &items,
            |i| Ok(i * i),
            |xs| {
                assert!(xs.len() <= CHUNK);
                seen.extend(xs);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(seen, items.iter().map(|i| i * i).collect::<Vec<_>>());
        let mut added = 0;
        let r = fold_chunked(
            &items,
            |i| match i {
                5 => Err(Error::invalid("five")),
                _ => Ok(i),
            },
            |xs| {
                added += xs.len();
                Ok(())
            },
        );
        assert!(r.is_err());
        // Items 19..6 come before 5; the chunk holding 5 is not added.
        assert_eq!(added, (14 / CHUNK) * CHUNK);
    }
}
