//! The motion-database file and its cache.
//!
//! A file is one line `facepem-motion-db 4 xxh3-HASH`, one line of JSON (the
//! [`DbHeader`]: identities, actors, takes, nodes with their POVs and
//! contact frames, the duration model), then the takes' LRC as little-endian
//! `f32`, then their face markers as little-endian `i16` (0.01 mm). The
//! trajectories are binary because they are large (tens of MB as text) and
//! read on every synthesis. HASH is the XXH3-64 of everything after the
//! first line, checked on every load: a damaged file is never used.
//!
//! [`open_or_build`] uses a file only when its identities — the hash of the
//! model, of the corpus (its manifest and the size and time of each file)
//! and the build options — match and its checksum holds; otherwise it
//! rebuilds and rewrites it. It never overwrites a file that is not a
//! motion database unless told to.

use super::db::{
    self, Bytes, DB_FORMAT, DB_VERSION, DbConfig, DbHeader, Identity, MarkerBytes, MotionDb,
    Progress,
};
use crate::corpus::Corpus;
use crate::error::{Error, Result};
use crate::metric::FacePem;
use std::path::{Path, PathBuf};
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

/// The file's bytes (what [`save`] writes).
pub fn to_bytes(db: &MotionDb) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    write_to(db, &mut out, Path::new("motion database"))?;
    Ok(out)
}

/// Writes the file in two passes over the database — one to hash, one to
/// write — so that no copy of its hundreds of MB is held in memory.
fn write_to(db: &MotionDb, w: &mut dyn std::io::Write, path: &Path) -> Result<()> {
    let header = serde_json::to_vec(&db.header).map_err(|e| Error::Internal(e.to_string()))?;
    let mut hash = xxhash_rust::xxh3::Xxh3::new();
    body_sections(db, &header, |b| {
        hash.update(b);
        Ok(())
    })?;
    let first = format!("{DB_FORMAT} {DB_VERSION} xxh3-{:016x}\n", hash.digest());
    let write =
        |w: &mut dyn std::io::Write, b: &[u8]| w.write_all(b).map_err(|e| Error::io(path, e));
    write(w, first.as_bytes())?;
    body_sections(db, &header, |b| write(w, b))
}

/// Everything after the first line, in pieces: the header line, the LRC as
/// little-endian `f32` (converted a block at a time), the face markers.
fn body_sections(
    db: &MotionDb,
    header: &[u8],
    mut emit: impl FnMut(&[u8]) -> Result<()>,
) -> Result<()> {
    emit(header)?;
    emit(b"\n")?;
    let mut block = Vec::with_capacity(4 * 4096);
    for chunk in db.raw_lrc().chunks(4096) {
        block.clear();
        chunk
            .iter()
            .for_each(|x| block.extend_from_slice(&x.to_le_bytes()));
        emit(&block)?;
    }
    emit(db.raw_markers())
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

pub fn save(db: &MotionDb, path: &Path) -> Result<()> {
    crate::output::write_atomic(path, |w| write_to(db, w, path))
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
    // The checksum runs on another core beside the parse; nothing parsed is
    // used unless it holds, and a damaged file reports its damage first.
    let (have, sections) = std::thread::scope(|s| {
        let hash = s.spawn(|| xxh3_64(&bytes[first + 1..]));
        let sections = sections(&bytes, first);
        (hash.join(), sections)
    });
    let have = have.map_err(|_| "the motion database's checksum could not be computed")?;
    if have != want {
        return Err(format!(
            "damaged: its content does not match its checksum (xxh3 {have:016x}, recorded {want:016x})"
        ));
    }
    let (header, lrc, start) = sections?;
    MotionDb::from_sections(header, lrc, MarkerBytes { bytes, start }).map_err(|e| e.to_string())
}

/// Where the line from `from` ends (its newline).
fn line_end(bytes: &[u8], from: usize) -> Option<usize> {
    bytes[from..]
        .iter()
        .position(|&b| b == b'\n')
        .map(|p| from + p)
}

/// The header, the LRC and where the face markers start, from the bytes
/// after the first line (which ends at `first`).
fn sections(
    bytes: &[u8],
    first: usize,
) -> std::result::Result<(DbHeader, Vec<f32>, usize), String> {
    let second = line_end(bytes, first + 1).ok_or("the motion database header is cut short")?;
    let header: DbHeader = serde_json::from_slice(&bytes[first + 1..second])
        .map_err(|e| format!("motion database header: {e}"))?;
    crate::error::check_format(&header.format, header.version, DB_FORMAT, DB_VERSION)?;
    let frames: usize = header.takes.iter().map(|t| t.frames).sum();
    let lrc_bytes = frames
        .checked_mul(header.dims.iter().sum::<usize>() * 4)
        .filter(|&n| n < bytes.len() - second)
        .ok_or("the motion database's trajectories are cut short")?;
    let start = second + 1 + lrc_bytes;
    let face_bytes = frames * header.face.len() * 6;
    if bytes.len() - start != face_bytes {
        return Err(if bytes.len() - start < face_bytes {
            "the motion database's face markers are cut short".into()
        } else {
            "the motion database has bytes after its face markers".into()
        });
    }
    let lrc: Vec<f32> = bytes[second + 1..start]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((header, lrc, start))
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
