//! The bytes of a motion-database file, held or mapped, and typed arrays
//! read from them in place.
//!
//! A synthesis reads a few MB of a database's arrays (its LRC, join states,
//! the join space of the exact search) and a little of its face markers;
//! reading them in place from the mapped file costs no copy and no fresh
//! memory, whose every page would fault in on first touch.
//!
//! ```
//! use facepem::synth::slab::{Bytes, Slab};
//! use std::sync::Arc;
//! let mut raw = vec![0u8; 4];
//! raw.extend(7u32.to_le_bytes());
//! raw.extend(9u32.to_le_bytes());
//! let bytes = Arc::new(Bytes::Owned(raw));
//! let s: Slab<u32> = Slab::read(&bytes, 4..12);
//! assert_eq!(&s[..], &[7, 9]);
//! assert_eq!(Slab::from(vec![7u32, 9]), s);
//! ```

use std::ops::{Deref, Range};
use std::sync::Arc;

/// Bytes held in memory or mapped from a file.
pub enum Bytes {
    Owned(Vec<u8>),
    /// Mapped read-only: facepem replaces database files by renaming a new
    /// file over them, never by writing into one.
    Mapped(memmap2::Mmap),
}

impl Deref for Bytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Bytes::Owned(v) => v,
            Bytes::Mapped(m) => m,
        }
    }
}

/// A value stored little-endian.
pub trait Le: bytemuck::Pod {
    fn from_le(b: &[u8]) -> Self;
    /// Writes the value into `out` (of its size).
    fn put_le(self, out: &mut [u8]);
}

macro_rules! le {
    ($($t:ty),*) => {$(
        impl Le for $t {
            fn from_le(b: &[u8]) -> Self {
                <$t>::from_le_bytes(std::array::from_fn(|i| b[i]))
            }
            fn put_le(self, out: &mut [u8]) {
                out.copy_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
le!(u8, u32, f32, f64);

/// An array of `T`: its own, or little-endian `T` read in place from bytes
/// (where the machine is little-endian and the place aligned; else copied).
#[derive(Clone)]
pub enum Slab<T> {
    Owned(Vec<T>),
    InBytes(Arc<Bytes>, Range<usize>),
}

impl<T: Le> Slab<T> {
    /// `bytes[range]` as `T`s (`range` a whole number of them).
    pub fn read(bytes: &Arc<Bytes>, range: Range<usize>) -> Slab<T> {
        let raw = &bytes[range.clone()];
        if cfg!(target_endian = "little") && bytemuck::try_cast_slice::<u8, T>(raw).is_ok() {
            return Slab::InBytes(Arc::clone(bytes), range);
        }
        let size = std::mem::size_of::<T>();
        Slab::Owned(raw.chunks_exact(size).map(T::from_le).collect())
    }

    /// Whether it is read in place.
    pub fn in_place(&self) -> bool {
        matches!(self, Slab::InBytes(..))
    }
}

impl<T> From<Vec<T>> for Slab<T> {
    fn from(v: Vec<T>) -> Slab<T> {
        Slab::Owned(v)
    }
}

impl<T: Le> Deref for Slab<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match self {
            Slab::Owned(v) => v,
            // Castable when made (see `read`), and the bytes never change.
            Slab::InBytes(b, r) => bytemuck::try_cast_slice(&b[r.clone()]).unwrap_or_default(),
        }
    }
}

impl<T: Le + PartialEq> PartialEq for Slab<T> {
    fn eq(&self, other: &Slab<T>) -> bool {
        **self == **other
    }
}

impl<T: Le + std::fmt::Debug> std::fmt::Debug for Slab<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_arrays_are_read_in_place_and_others_copied() {
        let values = [1.5f32, -2.25, 1e-3];
        for shift in [0, 1] {
            let mut raw = vec![0u8; 24];
            // Moved, not copied, into the bytes: the allocation stays put.
            let at = raw.as_ptr().align_offset(4) + shift;
            raw[at..at + 12]
                .chunks_exact_mut(4)
                .zip(values)
                .for_each(|(b, v)| b.copy_from_slice(&v.to_le_bytes()));
            let s: Slab<f32> = Slab::read(&Arc::new(Bytes::Owned(raw)), at..at + 12);
            assert_eq!(&s[..], values, "shift {shift}");
            assert_eq!(s.in_place(), shift == 0 && cfg!(target_endian = "little"));
        }
    }

    #[test]
    fn every_type_reads_little_endian() {
        let bytes = Arc::new(Bytes::Owned(
            [0x0102_0304u32.to_le_bytes(), 0.5f32.to_le_bytes()].concat(),
        ));
        assert_eq!(&Slab::<u32>::read(&bytes, 0..4)[..], [0x0102_0304]);
        assert_eq!(&Slab::<f32>::read(&bytes, 4..8)[..], [0.5]);
        assert_eq!(&Slab::<u8>::read(&bytes, 1..3)[..], [3, 2]);
        let f = Arc::new(Bytes::Owned((-0.125f64).to_le_bytes().to_vec()));
        assert_eq!(&Slab::<f64>::read(&f, 0..8)[..], [-0.125]);
        assert_eq!(
            format!("{:?}", Slab::<u32>::read(&bytes, 0..4)),
            "[16909060]"
        );
    }
}
