//! The motion-database file and its cache.
//!
//! A file is one line `facepem-motion-db 7 xxh3-HASH`; one line of JSON (the
//! [`DbHeader`]: identities, actors, takes, the duration model, and what the
//! binary sections hold), padded with spaces; then binary sections, each
//! starting at a multiple of 8 bytes: the nodes as fixed records (phonemes,
//! take, frames, contact, POV); the exact search's join space for the
//! default velocity weight ([`JoinSpace`]: rows, projections, successors,
//! each node's row); each node's exit and entry states; the takes' LRC; and
//! their face markers as `i16` (0.01 mm) — all little-endian. They are
//! binary because a synthesis reads them all: parsed as JSON, the nodes
//! alone took 10 ms, and the join space took 8 ms to compute. Aligned, the
//! arrays are read in place from the mapped file ([`super::slab`]). HASH is
//! the XXH3-64 of the XXH3-64s of the 4 MiB chunks of everything after the
//! first line, computed on every core and checked on every load: a damaged
//! file is never used.
//!
//! [`open_or_build`] uses a file only when its identities — the hash of the
//! model, of the corpus (its manifest and the size and time of each file)
//! and the build options — match and its checksum holds; otherwise it
//! rebuilds and rewrites it. It never overwrites a file that is not a
//! motion database unless told to.

use super::db::{
    self, DB_FORMAT, DB_VERSION, DbConfig, DbHeader, FileArrays, Identity, JoinRows, MotionDb,
    Node, Progress,
};
use super::exact::{self, JoinSpace};
use super::slab::{Bytes, Le, Slab};
use crate::corpus::Corpus;
use crate::emotion::EmotionScores;
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::phoneme::{Phoneme, inventory};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use xxhash_rust::xxh3::xxh3_64;

/// FNV-1a, 64 bit: a stable content hash for cache keys (not for security).
pub fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

pub fn model_identity(model: &FacePem) -> Result<String> {
    Ok(format!("{:016x}", fnv1a(&model.to_json()?, FNV_OFFSET)))
}

/// The manifest's bytes, then each take and alignment file's length and modification time.
pub fn corpus_identity(corpus: &Corpus) -> Result<String> {
    let manifest = corpus.dir.join("corpus.json");
    let bytes = std::fs::read(&manifest).map_err(|e| Error::io(&manifest, e))?;
    let mut h = fnv1a(&bytes, FNV_OFFSET);
    for e in &corpus.manifest.takes {
        for rel in [&e.file, &e.alignment] {
            let p = corpus.dir.join(rel);
            let m = std::fs::metadata(&p).map_err(|err| Error::io(&p, err))?;
            let time = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos());
            h = fnv1a(&m.len().to_le_bytes(), h);
            h = fnv1a(&time.to_le_bytes(), h);
        }
    }
    Ok(format!("{h:016x}"))
}

pub fn identity(corpus: &Corpus, model: &FacePem, config: DbConfig) -> Result<Identity> {
    Ok(Identity {
        model: model_identity(model)?,
        corpus: corpus_identity(corpus)?,
        config,
    })
}

/// `cache_root()/motion-db.fpdb`: the default database's file.
pub fn default_path() -> PathBuf {
    crate::corpus::cache_root().join("motion-db.fpdb")
}

/// The default database file of `corpus`: [`default_path`] for a synthetic
/// corpus (the generator's), `cache_root()/motion-db-HASH.fpdb` by folder
/// for a recorded one, so that working on a lab's corpus and the default
/// one in turn does not rebuild either.
pub fn default_path_for(corpus: &Corpus) -> PathBuf {
    if corpus.manifest.synthetic {
        return default_path();
    }
    let dir = std::fs::canonicalize(&corpus.dir).unwrap_or_else(|_| corpus.dir.clone());
    let key = fnv1a(dir.to_string_lossy().as_bytes(), FNV_OFFSET);
    crate::corpus::cache_root().join(format!("motion-db-{key:016x}.fpdb"))
}

/// The file's bytes (what [`save`] writes).
pub fn to_bytes(db: &MotionDb) -> Result<Vec<u8>> {
    with_image(db, |image| {
        let mut out = vec![0; image.len()];
        image.fill(&mut out);
        out
    })
}

/// `use_image` of the file's [`Image`], which holds the join space of the
/// default velocity weight.
fn with_image<R>(db: &MotionDb, use_image: impl FnOnce(&Image) -> R) -> Result<R> {
    let velocity_s = super::Weights::default().velocity_s;
    let joins = db.join_space(velocity_s);
    Ok(use_image(&Image::of(db, &joins, velocity_s)?))
}

/// The JSON line of the file: the header, and what the binary sections
/// after it hold beyond what the header says.
#[derive(Serialize, Deserialize)]
struct FileHeader<H> {
    #[serde(flatten)]
    header: H,
    node_table: NodeTable,
    join_space: JoinTable,
}

/// The nodes, binary: `count` records of [`NODE_RECORD`] bytes, whose
/// phonemes are indices into `phonemes` (symbols, so that the table does not
/// depend on the order of this build's inventory).
#[derive(Serialize, Deserialize)]
struct NodeTable {
    count: usize,
    phonemes: Vec<String>,
}

/// The exact search's join space ([`JoinSpace`]) for one velocity weight:
/// the default, which most syntheses use; another is computed when asked.
#[derive(Serialize, Deserialize)]
struct JoinTable {
    velocity_s: f64,
    width: usize,
}

/// A node's record: phoneme, previous and next (`u8` each), whether it has a
/// contact frame (`u8`), take, start, end and contact frame (`u32` each), its
/// POV (happy, angry, sad: `f64` each); little-endian.
const NODE_RECORD: usize = 44;

/// Sections start at multiples of this (from the file's start), so that a
/// mapped file's arrays are read in place.
const ALIGN: usize = 8;

/// The body is checksummed in chunks of this size, in parallel; the file's
/// checksum is the XXH3-64 of the chunks' (little-endian).
const HASH_CHUNK: usize = 4 << 20;

/// The binary sections, in file order.
const SECTIONS: usize = 11;

/// Each binary section's length, from the header: the nodes; the join
/// space's exit and entry rows, their projections, successors and each
/// node's row; the nodes' exit and entry states; the LRC; the face markers.
fn section_lengths(h: &DbHeader, nodes: usize, width: usize) -> Option<[usize; SECTIONS]> {
    let k: usize = h.dims.iter().try_fold(0usize, |a, &d| a.checked_add(d))?;
    let frames = h
        .takes
        .iter()
        .try_fold(0usize, |a, t| a.checked_add(t.frames))?;
    let m = |a: usize, b: usize, c: usize| a.checked_mul(b)?.checked_mul(c);
    Some([
        m(nodes, NODE_RECORD, 1)?,
        m(nodes, width, 8)?,
        m(nodes, width, 8)?,
        m(nodes, exact::HEAD, 8)?,
        m(nodes, exact::HEAD, 8)?,
        m(nodes, 4, 1)?,
        m(nodes, 4, 1)?,
        m(nodes, 2 * k, 4)?,
        m(nodes, 2 * k, 4)?,
        m(frames, k, 4)?,
        m(frames, h.face.len(), 6)?,
    ])
}

/// Where each section lies when the first starts at `start`: each aligned
/// to [`ALIGN`] (zeros between), the last ending the file.
fn layout(start: usize, lengths: &[usize; SECTIONS]) -> Option<[Range<usize>; SECTIONS]> {
    let mut at = start;
    let mut out: [Range<usize>; SECTIONS] = Default::default();
    for (r, &len) in out.iter_mut().zip(lengths) {
        let from = at.checked_next_multiple_of(ALIGN)?;
        at = from.checked_add(len)?;
        *r = from..at;
    }
    Some(out)
}

/// The first line: format, version, checksum of the rest.
fn first_line(hash: u64) -> String {
    format!("{DB_FORMAT} {DB_VERSION} xxh3-{hash:016x}\n")
}

fn node_record(n: &Node, out: &mut Vec<u8>) {
    let p = |p: Phoneme| p.index() as u8;
    out.extend([
        p(n.phoneme),
        p(n.prev),
        p(n.next),
        u8::from(n.contact.is_some()),
    ]);
    for v in [n.take, n.start, n.end, n.contact.unwrap_or(0)] {
        out.extend(v.to_le_bytes());
    }
    for v in [n.pov.happy, n.pov.angry, n.pov.sad] {
        out.extend(v.to_le_bytes());
    }
}

fn read_node(r: &[u8], phonemes: &[Phoneme]) -> std::result::Result<Node, String> {
    let phoneme = |i: usize| {
        phonemes
            .get(usize::from(r[i]))
            .copied()
            .ok_or_else(|| format!("a node's phoneme {} is not in its table", r[i]))
    };
    let u32_at = |i: usize| u32::from_le_bytes([r[i], r[i + 1], r[i + 2], r[i + 3]]);
    let f64_at = |i: usize| f64::from_le_bytes(std::array::from_fn(|k| r[i + k]));
    Ok(Node {
        phoneme: phoneme(0)?,
        prev: phoneme(1)?,
        next: phoneme(2)?,
        take: u32_at(4),
        start: u32_at(8),
        end: u32_at(12),
        contact: match r[3] {
            0 => None,
            1 => Some(u32_at(16)),
            b => return Err(format!("a node's contact flag is {b}")),
        },
        pov: EmotionScores::new(f64_at(20), f64_at(28), f64_at(36)),
    })
}

/// The checksum of a file's body (everything after its first line), as its
/// first line records it: see `HASH_CHUNK`.
pub fn body_checksum(body: &[u8]) -> u64 {
    let digests: Vec<u8> = body
        .par_chunks(HASH_CHUNK)
        .flat_map_iter(|c| xxh3_64(c).to_le_bytes())
        .collect();
    xxh3_64(&digests)
}

/// The file's bytes as pieces at their places: the header line and each
/// binary section (zeros between, as [`layout`] aligns them), so that
/// threads can copy them into a file's map together.
struct Image<'a> {
    header: Vec<u8>,
    sections: [Section<'a>; SECTIONS],
    at: [Range<usize>; SECTIONS],
}

impl<'a> Image<'a> {
    fn of(db: &'a MotionDb, joins: &'a super::db::JoinRows, velocity_s: f64) -> Result<Image<'a>> {
        let file_header = FileHeader {
            header: &db.header,
            node_table: NodeTable {
                count: db.nodes().len(),
                phonemes: inventory()
                    .phonemes()
                    .map(|p| p.symbol().to_string())
                    .collect(),
            },
            join_space: JoinTable {
                velocity_s,
                width: joins.space.width,
            },
        };
        let mut header =
            serde_json::to_vec(&file_header).map_err(|e| Error::Internal(e.to_string()))?;
        // Spaces end the line where the first section may start without padding.
        let first_len = first_line(0).len();
        while (first_len + header.len() + 1) % ALIGN != 0 {
            header.push(b' ');
        }
        header.push(b'\n');
        let mut nodes = Vec::with_capacity(db.nodes().len() * NODE_RECORD);
        db.nodes().iter().for_each(|n| node_record(n, &mut nodes));
        let (exit, entry) = db.all_join_states();
        let space = &joins.space;
        use Section::{Bytes, F32, F64, U32};
        let sections = [
            Bytes(nodes.into()),
            F64(&space.exit),
            F64(&space.entry),
            F64(&space.head_exit),
            F64(&space.head_entry),
            U32(&space.successor),
            U32(joins.rows()),
            F32(exit),
            F32(entry),
            F32(db.raw_lrc()),
            Bytes(db.raw_markers().into()),
        ];
        let at = layout(
            first_len + header.len(),
            &sections.each_ref().map(Section::len),
        )
        .ok_or_else(|| Error::Internal("the motion database's sections overflow".into()))?;
        Ok(Image {
            header,
            sections,
            at,
        })
    }

    /// The file's length.
    fn len(&self) -> usize {
        self.at[SECTIONS - 1].end
    }

    /// Writes the file into `file` ([`Image::len`] zeros: the gaps between
    /// sections stay zero), in parallel: the body, then the first line with
    /// the body's checksum.
    fn fill(&self, file: &mut [u8]) {
        let first_len = first_line(0).len();
        let (first, body) = file.split_at_mut(first_len);
        let (header, mut rest) = body.split_at_mut(self.header.len());
        header.copy_from_slice(&self.header);
        let mut end = first_len + self.header.len();
        let mut pieces = Vec::with_capacity(SECTIONS);
        for (s, r) in self.sections.iter().zip(&self.at) {
            let (to, tail) = rest[r.start - end..].split_at_mut(r.len());
            pieces.push((to, s));
            (rest, end) = (tail, r.end);
        }
        pieces.into_par_iter().for_each(|(to, s)| s.copy_into(to));
        first.copy_from_slice(first_line(body_checksum(body)).as_bytes());
    }
}

/// A binary section as written: bytes (the node records are the file's
/// own), or values written little-endian.
enum Section<'a> {
    Bytes(std::borrow::Cow<'a, [u8]>),
    F32(&'a [f32]),
    F64(&'a [f64]),
    U32(&'a [u32]),
}

impl Section<'_> {
    fn len(&self) -> usize {
        match self {
            Section::Bytes(b) => b.len(),
            Section::F32(v) => std::mem::size_of_val(*v),
            Section::F64(v) => std::mem::size_of_val(*v),
            Section::U32(v) => std::mem::size_of_val(*v),
        }
    }

    /// Copies the section into `to` (of its length), blocks in parallel.
    fn copy_into(&self, to: &mut [u8]) {
        match self {
            Section::Bytes(b) => copy_le(b, to),
            Section::F32(v) => copy_le(v, to),
            Section::F64(v) => copy_le(v, to),
            Section::U32(v) => copy_le(v, to),
        }
    }
}

/// Values copied over in blocks of [`COPY_BLOCK`] in parallel: a large
/// corpus's database is hundreds of MB, and one thread copying it into a
/// fresh file's pages was a fifth of the build.
const COPY_BLOCK: usize = 1 << 20;

/// `values` little-endian into `to`: as they are in memory on a
/// little-endian machine, else converted value by value.
fn copy_le<T: Le + Sync>(values: &[T], to: &mut [u8]) {
    let size = std::mem::size_of::<T>();
    let per_block = (COPY_BLOCK / size).max(1);
    to.par_chunks_mut(per_block * size)
        .zip(values.par_chunks(per_block))
        .for_each(|(to, from)| {
            if cfg!(target_endian = "little") {
                to.copy_from_slice(bytemuck::cast_slice(from));
            } else {
                for (b, &v) in to.chunks_exact_mut(size).zip(from) {
                    v.put_le(b);
                }
            }
        });
}

/// Whether the file at `path` begins as a motion database (of any version,
/// damaged or not): such a file may be rebuilt over.
pub fn is_motion_db(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; DB_FORMAT.len() + 1];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|_| head.starts_with(DB_FORMAT.as_bytes()) && head[DB_FORMAT.len()] == b' ')
}

/// Writes the file at `path` atomically, filled in place by every thread.
pub fn save(db: &MotionDb, path: &Path) -> Result<()> {
    with_image(db, |image| {
        crate::output::write_atomic_mapped(path, image.len(), |file| image.fill(file))
    })?
}

/// Reads a database file; a file of another format or version, or a
/// damaged one, is a clear error. The file is mapped, not read: facepem
/// replaces database files by renaming a new file over them, never by
/// writing into one, so a mapped file does not change under the reader.
pub fn load(path: &Path) -> Result<MotionDb> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    // SAFETY: the map is read-only and the file is never modified in place
    // (see above); a file truncated by someone else is refused by its size
    // checks before any byte past its end is read.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
    from_bytes(Bytes::Mapped(map)).map_err(|msg| Error::Parse {
        path: path.to_path_buf(),
        pos: "file".into(),
        msg,
    })
}

/// A database from a file's bytes (what [`load`] maps), checked as on load.
pub fn parse(bytes: Vec<u8>) -> std::result::Result<MotionDb, String> {
    from_bytes(Bytes::Owned(bytes))
}

fn from_bytes(bytes: Bytes) -> std::result::Result<MotionDb, String> {
    let first = line_end(&bytes, 0)
        .filter(|&n| n <= 200)
        .ok_or("not a facepem motion database")?;
    let magic = String::from_utf8_lossy(&bytes[..first]);
    let mut words = magic
        .strip_prefix(DB_FORMAT)
        .filter(|rest| rest.starts_with(' '))
        .ok_or("not a facepem motion database")?
        .split_whitespace();
    let version = words
        .next()
        .and_then(|v| v.parse::<u64>().ok())
        .ok_or("not a facepem motion database (no version on its first line)")?;
    if version != DB_VERSION {
        return Err(format!(
            "motion database version {version}; this build reads version {DB_VERSION}"
        ));
    }
    let want = words
        .next()
        .and_then(|w| w.strip_prefix("xxh3-"))
        .and_then(|h| u64::from_str_radix(h, 16).ok())
        .ok_or("the motion database's first line has no checksum")?;
    let bytes = Arc::new(bytes);
    // The checksum runs on both cores beside the parse; nothing parsed is
    // used unless it holds, and a damaged file reports its damage first.
    let (have, arrays) = rayon::join(
        || body_checksum(&bytes[first + 1..]),
        || sections(&bytes, first),
    );
    if have != want {
        return Err(format!(
            "damaged: its content does not match its checksum (xxh3 {have:016x}, recorded {want:016x})"
        ));
    }
    let (header, arrays) = arrays?;
    MotionDb::from_file(header, arrays).map_err(|e| e.to_string())
}

/// Where the line from `from` ends (its newline).
fn line_end(bytes: &[u8], from: usize) -> Option<usize> {
    bytes[from..]
        .iter()
        .position(|&b| b == b'\n')
        .map(|p| from + p)
}

/// The header with its nodes and the arrays of the binary sections, from
/// the bytes after the first line (which ends at `first`).
fn sections(
    bytes: &Arc<Bytes>,
    first: usize,
) -> std::result::Result<(DbHeader, FileArrays), String> {
    let second = line_end(bytes, first + 1).ok_or("the motion database header is cut short")?;
    if (second + 1) % ALIGN != 0 {
        return Err("the motion database header is not padded to its first section".into());
    }
    let file: FileHeader<DbHeader> = serde_json::from_slice(&bytes[first + 1..second])
        .map_err(|e| format!("motion database header: {e}"))?;
    let mut header = file.header;
    crate::error::check_format(&header.format, header.version, DB_FORMAT, DB_VERSION)?;
    let phonemes = file
        .node_table
        .phonemes
        .iter()
        .map(|s| {
            Phoneme::parse(s).ok_or_else(|| format!("unknown phoneme {s:?} in its node table"))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let joins = &file.join_space;
    let dim = 2 * header.dims.iter().sum::<usize>();
    if joins.width != JoinSpace::width_for(dim) {
        return Err(format!(
            "a join space {} wide for {dim} coordinates",
            joins.width
        ));
    }
    let at = section_lengths(&header, file.node_table.count, joins.width)
        .and_then(|lengths| layout(second + 1, &lengths))
        .ok_or("the motion database's sections overflow")?;
    match at[SECTIONS - 1].end.cmp(&bytes.len()) {
        std::cmp::Ordering::Greater => return Err("the motion database is cut short".into()),
        std::cmp::Ordering::Less => {
            return Err("the motion database has bytes after its face markers".into());
        }
        std::cmp::Ordering::Equal => {}
    }
    header.nodes = bytes[at[0].clone()]
        .chunks_exact(NODE_RECORD)
        .map(|r| read_node(r, &phonemes))
        .collect::<std::result::Result<_, _>>()?;
    let [_, x, y, hx, hy, succ, row, exit, entry, lrc, markers] = at;
    let space = JoinSpace {
        width: joins.width,
        exit: Slab::read(bytes, x),
        entry: Slab::read(bytes, y),
        head_exit: Slab::read(bytes, hx),
        head_entry: Slab::read(bytes, hy),
        successor: Slab::read(bytes, succ),
    };
    let arrays = FileArrays {
        lrc: Slab::read(bytes, lrc),
        markers: Slab::read(bytes, markers),
        exit: Slab::read(bytes, exit),
        entry: Slab::read(bytes, entry),
        joins: (
            joins.velocity_s.to_bits(),
            JoinRows {
                space,
                row: Slab::read(bytes, row),
            },
        ),
    };
    Ok((header, arrays))
}

/// How [`open_or_build`] got its database.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Opened {
    Cached,
    /// Built, and why: the file was absent, unreadable or built from something else.
    Built(String),
}

/// The database at `path` if it matches `corpus`, `model` and `config`;
/// otherwise built afresh and written to `path` (atomically). A file there
/// that is not a motion database is refused unless `force` is set.
pub fn open_or_build(
    path: &Path,
    corpus: &Corpus,
    model: &FacePem,
    config: DbConfig,
    force: bool,
    progress: Progress,
) -> Result<(MotionDb, Opened)> {
    check_target(path, force)?;
    let want = identity(corpus, model, config)?;
    let why = if path.is_file() {
        match load(path) {
            Ok(db) if db.header.identity == want => return Ok((db, Opened::Cached)),
            Ok(db) => mismatch(&db.header.identity, &want),
            Err(e) => format!("the one there could not be read ({e})"),
        }
    } else {
        "there was none yet".to_string()
    };
    let db = db::build(corpus, model, want, progress)?;
    save(&db, path)?;
    Ok((db, Opened::Built(why)))
}

/// Checks, before any work, that a database may be written at `path`: its
/// folder exists, and a file there is a motion database (or `force`).
pub fn check_target(path: &Path, force: bool) -> Result<()> {
    crate::output::check_writable("db", path)?;
    if path.is_file() && !force && !is_motion_db(path) {
        return Err(Error::setting(
            "db",
            format!(
                "{}: is not a motion database; not overwriting it (give `force` to replace it)",
                path.display()
            ),
        ));
    }
    Ok(())
}

fn mismatch(have: &Identity, want: &Identity) -> String {
    if have.model != want.model {
        "the one there was built with another model".into()
    } else if have.corpus != want.corpus {
        "the one there was built from another corpus (or the corpus changed)".into()
    } else {
        "the one there was built with other options".into()
    }
}

/// The model that reads `corpus` when none is given
/// ([`crate::metric::train::model_for`]), with a fitted motion basis kept
/// in the cache (`cache_root()/basis-HASH.json`, keyed by the corpus's
/// identity and this version): fitting it on a real corpus takes seconds,
/// reading it milliseconds. A damaged or stale file is refitted.
pub fn model_for(corpus: &Corpus) -> Result<(FacePem, crate::metric::train::ModelChoice)> {
    use crate::metric::train::{ModelChoice, TrainConfig, fit_basis};
    if corpus.manifest.ratings.is_some() {
        return crate::metric::train::model_for(corpus);
    }
    let key = fnv1a(
        env!("CARGO_PKG_VERSION").as_bytes(),
        fnv1a(corpus_identity(corpus)?.as_bytes(), FNV_OFFSET),
    );
    let path = crate::corpus::cache_root().join(format!("basis-{key:016x}.json"));
    if let Ok(model) = FacePem::load(&path) {
        return Ok((model, ModelChoice::Basis));
    }
    let model = fit_basis(corpus, &TrainConfig::default())?;
    // A cache that cannot be written only costs the next run the fit.
    if std::fs::create_dir_all(crate::corpus::cache_root()).is_ok() {
        let _ = model
            .to_json()
            .and_then(|j| crate::output::write_bytes_atomic(&path, &j));
    }
    Ok((model, ModelChoice::Basis))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_checksum_is_the_hash_of_the_chunks_hashes() {
        let body: Vec<u8> = (0..HASH_CHUNK * 5 / 2)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let whole = body_checksum(&body);
        let chunks: Vec<u8> = body
            .chunks(HASH_CHUNK)
            .flat_map(|c| xxh3_64(c).to_le_bytes())
            .collect();
        assert_eq!(whole, xxh3_64(&chunks));
        assert_ne!(whole, xxh3_64(&body));
    }

    #[test]
    fn sections_are_aligned_and_in_order() {
        let at = layout(13, &[5, 0, 16, 3, 8, 1, 1, 1, 1, 1, 9]).unwrap();
        let starts: Vec<usize> = at.iter().map(|r| r.start).collect();
        assert_eq!(starts, [16, 24, 24, 40, 48, 56, 64, 72, 80, 88, 96]);
        assert!(
            at.iter()
                .zip(&[5, 0, 16, 3, 8, 1, 1, 1, 1, 1, 9])
                .all(|(r, &n)| r.len() == n)
        );
        assert!(layout(usize::MAX - 20, &[1; SECTIONS]).is_none());
    }

    #[test]
    fn a_node_record_reads_back() {
        let p = |s: &str| Phoneme::parse(s).unwrap();
        let table: Vec<Phoneme> = inventory().phonemes().collect();
        let node = |contact| Node {
            phoneme: p("M"),
            prev: p("AA"),
            next: p("SIL"),
            take: 123_456,
            start: 69_999,
            end: 70_001,
            pov: EmotionScores::new(7.25, -0.5, 1e-300),
            contact,
        };
        for contact in [None, Some(70_000)] {
            let mut r = Vec::new();
            node_record(&node(contact), &mut r);
            assert_eq!(r.len(), NODE_RECORD);
            assert_eq!(read_node(&r, &table), Ok(node(contact)));
            r[3] = 2;
            assert!(read_node(&r, &table).unwrap_err().contains("contact flag"));
        }
        let last = table[table.len() - 1];
        let mut r = Vec::new();
        node_record(
            &Node {
                prev: last,
                ..node(None)
            },
            &mut r,
        );
        let short = &table[..table.len() - 1];
        assert!(
            read_node(&r, short)
                .unwrap_err()
                .contains("not in its table")
        );
        assert!(read_node(&r, &table).is_ok());
    }
}
