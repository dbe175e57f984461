//! Phonemes, viseme classes and phoneme alignments.
//!
//! The inventory is the 39 ARPAbet phonemes of CMUdict plus silence, with a
//! viseme class per phoneme; all of it lives in data files under `phonemes/`
//! (embedded at build time). Labels from aligners are normalised before lookup:
//! stress digits stripped (`AA1` → `AA`), case folded, and the silence labels
//! of MFA (`sil`, `sp`, `spn`, empty), HTK (`pau`) and TIMIT (`h#`) mapped to `SIL`.
//!
//! ```
//! use facepem::phoneme::Phoneme;
//! let p = Phoneme::parse("ow1").unwrap();
//! assert_eq!(p.symbol(), "OW");
//! assert_eq!(p.viseme().name(), "rounded");
//! assert!(Phoneme::parse("spn").unwrap().is_silence());
//! assert!(Phoneme::parse("XYZ").is_none());
//! ```

mod alignment;
pub mod formats;
mod inventory;
pub mod lexicon;
pub mod words;

pub use alignment::{Alignment, Segment};
pub use inventory::{PhonemeInventory, PhonemeKind, inventory};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// One phoneme of the inventory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Phoneme(pub(crate) u8);

/// A viseme class: phonemes that look alike on the face.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Viseme(pub(crate) u8);

impl Phoneme {
    /// Silence / pause.
    pub fn silence() -> Phoneme {
        inventory().silence()
    }

    /// Looks up an aligner label after normalisation; `None` if unknown.
    pub fn parse(label: &str) -> Option<Phoneme> {
        inventory().lookup(label)
    }

    /// Looks up a TIMIT `.PHN` label (the 61-phone set folded onto the inventory).
    pub fn parse_timit(label: &str) -> Option<Phoneme> {
        inventory().lookup_timit(label)
    }

    pub fn symbol(self) -> &'static str {
        inventory().info(self).symbol.as_str()
    }

    pub fn kind(self) -> PhonemeKind {
        inventory().info(self).kind
    }

    pub fn viseme(self) -> Viseme {
        inventory().info(self).viseme
    }

    pub fn is_silence(self) -> bool {
        self.kind() == PhonemeKind::Silence
    }

    pub fn is_vowel(self) -> bool {
        self.kind() == PhonemeKind::Vowel
    }

    /// Index in the inventory (0-based), for flat lookup tables.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl Viseme {
    pub fn name(self) -> &'static str {
        inventory().viseme_name(self)
    }

    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl std::fmt::Display for Phoneme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.symbol())
    }
}

impl Serialize for Phoneme {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.symbol())
    }
}

impl<'de> Deserialize<'de> for Phoneme {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let label = String::deserialize(d)?;
        Phoneme::parse(&label)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown phoneme label '{label}'")))
    }
}
