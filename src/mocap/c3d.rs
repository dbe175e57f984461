//! C3D: the motion-capture interchange format (c3d.org). Point data only.
//!
//! Reads and writes Intel (little-endian) files with float or integer-scaled
//! points; DEC and MIPS files are refused with a clear message. Interoperates
//! with the PyPI `c3d` package (tested both ways). Every read is bounds
//! checked: a truncated or corrupt file is a [`ParseError`], never a panic.
//!
//! Layout: a 512-byte header block, parameter blocks (groups and parameters),
//! then per frame `points × (x, y, z, residual/camera word)` and any analog
//! samples. A residual word below zero marks a missing sample.

use crate::error::ParseError;
use crate::take::{Emotion, Take, TakeMeta};
use std::collections::HashMap;
use std::io::Write;

const BLOCK: usize = 512;
const KEY: u8 = 0x50;
const PROCESSOR_INTEL: u8 = 84;
const PROCESSOR_DEC: u8 = 85;
const PROCESSOR_MIPS: u8 = 86;

/// How to store point coordinates when writing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum PointStorage {
    /// 32-bit floats (`POINT:SCALE` negative).
    #[default]
    Float,
    /// 16-bit integers times this scale (mm per unit).
    Integer(f64),
}

/// A parameter's raw value.
#[derive(Debug, Clone)]
struct Param {
    kind: i8,
    dims: Vec<usize>,
    data: Vec<u8>,
}

impl Param {
    fn first_i16(&self) -> Option<i16> {
        (self.kind == 2 && self.data.len() >= 2)
            .then(|| i16::from_le_bytes([self.data[0], self.data[1]]))
    }

    fn first_u16(&self) -> Option<u16> {
        self.first_i16().map(|v| v as u16)
    }

    fn first_f32(&self) -> Option<f32> {
        (self.kind == 4 && self.data.len() >= 4)
            .then(|| f32::from_le_bytes(self.data[..4].try_into().unwrap()))
    }

    fn u16s(&self) -> Vec<u16> {
        if self.kind != 2 {
            return vec![];
        }
        self.data
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect()
    }

    /// A char array as strings: dims `[width, count]` (or `[width]` for one).
    fn strings(&self) -> Vec<String> {
        if self.kind != -1 {
            return vec![];
        }
        let width = self.dims.first().copied().unwrap_or(self.data.len()).max(1);
        self.data
            .chunks(width)
            .map(|c| trim_c3d(&String::from_utf8_lossy(c)))
            .collect()
    }

    fn string(&self) -> Option<String> {
        (self.kind == -1).then(|| trim_c3d(&String::from_utf8_lossy(&self.data)))
    }
}

/// Writers pad C3D strings with spaces or NULs.
fn trim_c3d(s: &str) -> String {
    s.trim_matches(|c: char| c == '\0' || c.is_whitespace())
        .to_string()
}

struct Bytes<'a>(&'a [u8]);

impl<'a> Bytes<'a> {
    fn slice(&self, at: usize, len: usize, what: &str) -> Result<&'a [u8], ParseError> {
        at.checked_add(len)
            .and_then(|end| self.0.get(at..end))
            .ok_or_else(|| {
                ParseError::at_byte(
                    at,
                    format!("file is truncated: {what} needs {len} bytes here"),
                )
            })
    }

    fn u8(&self, at: usize, what: &str) -> Result<u8, ParseError> {
        Ok(self.slice(at, 1, what)?[0])
    }

    fn i16(&self, at: usize, what: &str) -> Result<i16, ParseError> {
        let b = self.slice(at, 2, what)?;
        Ok(i16::from_le_bytes([b[0], b[1]]))
    }
}

type Params = HashMap<(String, String), Param>;

/// Checks the 512-byte header block's size and key (a file's first bytes
/// are enough).
pub fn check_header(data: &[u8]) -> Result<(), ParseError> {
    if data.len() < BLOCK {
        return Err(ParseError::whole(format!(
            "file is {} bytes, shorter than the 512-byte C3D header",
            data.len()
        )));
    }
    if data[1] != KEY {
        return Err(ParseError::at_byte(
            1,
            format!(
                "not a C3D file (header key is {:#04x}, expected 0x50)",
                data[1]
            ),
        ));
    }
    Ok(())
}

/// Parses a C3D file's bytes.
pub fn parse(data: &[u8]) -> Result<Take, ParseError> {
    let b = Bytes(data);
    check_header(data)?;
    let param_block = data[0] as usize;
    if param_block < 2 {
        return Err(ParseError::at_byte(
            0,
            format!("parameter section starts at block {param_block} (must be 2 or later)"),
        ));
    }
    let param_start = (param_block - 1) * BLOCK;
    let processor = b.u8(param_start + 3, "the parameter header")?;
    match processor {
        PROCESSOR_INTEL => {}
        PROCESSOR_DEC | PROCESSOR_MIPS => {
            let name = if processor == PROCESSOR_DEC {
                "DEC"
            } else {
                "MIPS (big-endian)"
            };
            return Err(ParseError::at_byte(
                param_start + 3,
                format!(
                    "processor type {name} is not supported; only Intel (little-endian) C3D files are read — re-export as Intel/PC"
                ),
            ));
        }
        p => {
            return Err(ParseError::at_byte(
                param_start + 3,
                format!("unknown processor type {p} (expected 84 for Intel)"),
            ));
        }
    }
    let params = parse_params(&b, param_start + 4)?;
    parse_points(&b, &params)
}

fn parse_params(b: &Bytes, mut pos: usize) -> Result<Params, ParseError> {
    let mut groups: HashMap<u8, String> = HashMap::new();
    let mut raw: Vec<(u8, String, Param)> = Vec::new();
    while let Ok(head) = b.slice(pos, 2, "a parameter record") {
        let (name_len, id) = (head[0] as i8, head[1] as i8);
        if name_len == 0 || id == 0 {
            break;
        }
        let len = name_len.unsigned_abs() as usize;
        let name = String::from_utf8_lossy(b.slice(pos + 2, len, "a parameter name")?)
            .to_ascii_uppercase();
        let offset_at = pos + 2 + len;
        let offset = b.i16(offset_at, "a parameter offset")?;
        let body = offset_at + 2;
        // Groups have negative ids; their parameters carry the positive id.
        if id < 0 {
            groups.insert(id.unsigned_abs(), name);
        } else {
            raw.push((id as u8, name, parse_param_body(b, body)?));
        }
        if offset <= 0 {
            break;
        }
        pos = offset_at + offset as usize;
    }
    let mut params = Params::new();
    for (id, name, p) in raw {
        if let Some(g) = groups.get(&id) {
            params.insert((g.clone(), name), p);
        }
    }
    Ok(params)
}

fn parse_param_body(b: &Bytes, at: usize) -> Result<Param, ParseError> {
    let kind = b.u8(at, "a parameter type")? as i8;
    if ![-1, 1, 2, 4].contains(&kind) {
        return Err(ParseError::at_byte(
            at,
            format!("parameter data type {kind} is not one of -1, 1, 2, 4"),
        ));
    }
    let ndims = b.u8(at + 1, "parameter dimensions")? as usize;
    let dims: Vec<usize> = b
        .slice(at + 2, ndims, "parameter dimensions")?
        .iter()
        .map(|&d| d as usize)
        .collect();
    let len = dims
        .iter()
        .try_fold(kind.unsigned_abs() as usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| ParseError::at_byte(at + 1, "parameter dimensions are too large"))?;
    let data = b.slice(at + 2 + ndims, len, "parameter data")?.to_vec();
    Ok(Param { kind, dims, data })
}

fn param<'a>(params: &'a Params, group: &str, name: &str) -> Option<&'a Param> {
    params.get(&(group.to_string(), name.to_string()))
}

/// Frame count: `POINT:LONG_FRAMES`, `TRIAL:ACTUAL_*_FIELD`, `POINT:FRAMES`, header.
fn frame_count(b: &Bytes, params: &Params) -> Result<usize, ParseError> {
    if let Some(n) = param(params, "POINT", "LONG_FRAMES").and_then(Param::first_f32) {
        return Ok(n.max(0.0) as usize);
    }
    let field = |name| {
        param(params, "TRIAL", name)
            .map(Param::u16s)
            .filter(|w| w.len() >= 2)
            .map(|w| w[0] as usize | (w[1] as usize) << 16)
    };
    if let (Some(start), Some(end)) = (field("ACTUAL_START_FIELD"), field("ACTUAL_END_FIELD")) {
        if end >= start {
            return Ok(end - start + 1);
        }
    }
    if let Some(n) = param(params, "POINT", "FRAMES").and_then(Param::first_u16) {
        return Ok(n as usize);
    }
    let first = b.i16(6, "the header")? as u16 as usize;
    let last = b.i16(8, "the header")? as u16 as usize;
    Ok((last + 1).saturating_sub(first))
}

/// Millimetres per unit of `POINT:UNITS`.
fn unit_scale(params: &Params) -> Result<f64, ParseError> {
    let units = param(params, "POINT", "UNITS")
        .and_then(Param::string)
        .unwrap_or_else(|| "mm".into());
    match units.to_ascii_lowercase().as_str() {
        "mm" | "" => Ok(1.0),
        "cm" => Ok(10.0),
        "m" => Ok(1000.0),
        other => Err(ParseError::whole(format!(
            "POINT:UNITS '{other}' is not mm, cm or m"
        ))),
    }
}

fn parse_points(b: &Bytes, params: &Params) -> Result<Take, ParseError> {
    let need = |name: &str| {
        param(params, "POINT", name)
            .ok_or_else(|| ParseError::whole(format!("parameter POINT:{name} is missing")))
    };
    let used = need("USED")?
        .first_u16()
        .ok_or_else(|| ParseError::whole("POINT:USED is not an integer"))? as usize;
    let scale = match need("SCALE")?.first_f32() {
        Some(s) if s.is_finite() && s != 0.0 => s as f64,
        _ => return Err(ParseError::whole("POINT:SCALE is not a non-zero number")),
    };
    let header_rate = f32::from_le_bytes(b.slice(20, 4, "the header")?.try_into().unwrap());
    let rate = param(params, "POINT", "RATE")
        .and_then(Param::first_f32)
        .or(Some(header_rate))
        .map(f64::from)
        .filter(|r| r.is_finite() && *r > 0.0);
    let rate = rate.ok_or_else(|| {
        ParseError::whole("POINT:RATE (or the header frame rate) is not a positive number")
    })?;
    let data_block = b.i16(16, "the header")? as u16 as usize;
    let data_block = param(params, "POINT", "DATA_START")
        .and_then(Param::first_u16)
        .map_or(data_block, |v| v as usize);
    if data_block < 2 {
        return Err(ParseError::whole(format!(
            "data section starts at block {data_block} (must be 2 or later)"
        )));
    }
    if used == 0 {
        return Err(ParseError::whole(
            "the file holds no 3D points (POINT:USED is 0)",
        ));
    }
    let header_points = b.i16(2, "the header")? as u16 as usize;
    if header_points != used {
        return Err(ParseError::at_byte(
            2,
            format!("the header says {header_points} 3D points but POINT:USED says {used}"),
        ));
    }
    // Header word 3: analog samples per 3D frame, all channels together.
    let analog_words = b.i16(4, "the header")? as u16 as usize;
    let frames = frame_count(b, params)?;
    if frames == 0 {
        return Err(ParseError::whole("the file holds no frames"));
    }
    let is_float = scale < 0.0;
    let word = if is_float { 4 } else { 2 };
    let frame_bytes = (4 * used + analog_words) * word;
    let start = (data_block - 1) * BLOCK;
    let total = frames
        .checked_mul(frame_bytes)
        .ok_or_else(|| ParseError::whole("frame count is too large"))?;
    let data = b.slice(start, total, &format!("{frames} frames of {used} points"))?;
    let units = unit_scale(params)?;
    let labels = point_labels(params, used);
    let mut positions = Vec::with_capacity(frames * used * 3);
    let mut valid = Vec::with_capacity(frames * used);
    for f in 0..frames {
        let frame = &data[f * frame_bytes..f * frame_bytes + 4 * used * word];
        for p in 0..used {
            let (xyz, ok) = decode_point(&frame[p * 4 * word..(p + 1) * 4 * word], is_float, scale);
            positions.extend(xyz.map(|c| c * units));
            valid.push(ok);
        }
    }
    let mut take = Take::new(rate, labels, positions, valid).map_err(ParseError::whole)?;
    take.meta = read_meta(params);
    Ok(take)
}

fn decode_point(w: &[u8], is_float: bool, scale: f64) -> ([f64; 3], bool) {
    if is_float {
        let v = |i: usize| f32::from_le_bytes(w[4 * i..4 * i + 4].try_into().unwrap());
        // As the `c3d` package: the fourth word, cast to an integer, is negative when missing.
        // A non-finite coordinate also marks the sample missing (as the `c3d` package does).
        let ok = v(3).is_finite() && (v(3) as i32) >= 0 && (0..3).all(|k| v(k).is_finite());
        ([v(0) as f64, v(1) as f64, v(2) as f64], ok)
    } else {
        let v = |i: usize| i16::from_le_bytes([w[2 * i], w[2 * i + 1]]);
        let s = scale.abs();
        (
            [v(0) as f64 * s, v(1) as f64 * s, v(2) as f64 * s],
            v(3) >= 0,
        )
    }
}

fn point_labels(params: &Params, used: usize) -> Vec<String> {
    let mut labels = Vec::new();
    for name in std::iter::once("LABELS".to_string()).chain((2..100).map(|i| format!("LABELS{i}")))
    {
        match param(params, "POINT", &name) {
            Some(p) => labels.extend(p.strings()),
            None => break,
        }
        if labels.len() >= used {
            break;
        }
    }
    labels.truncate(used);
    labels.resize(used, String::new());
    unique_labels(labels)
}

/// Blank labels become `M001`… by position; repeated ones get `#2`, `#3`….
fn unique_labels(labels: Vec<String>) -> Vec<String> {
    let mut seen = std::collections::HashSet::new();
    labels
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            let base = if l.is_empty() {
                format!("M{:03}", i + 1)
            } else {
                l
            };
            let mut name = base.clone();
            let mut k = 2;
            while !seen.insert(name.clone()) {
                name = format!("{base}#{k}");
                k += 1;
            }
            name
        })
        .collect()
}

fn read_meta(params: &Params) -> TakeMeta {
    let s = |name: &str| {
        param(params, "FACEPEM", name)
            .and_then(Param::string)
            .filter(|v| !v.is_empty())
    };
    let actor = s("ACTOR").or_else(|| {
        param(params, "SUBJECTS", "NAMES")
            .and_then(|p| p.strings().into_iter().find(|n| !n.is_empty()))
    });
    TakeMeta {
        actor,
        sentence: s("SENTENCE"),
        text: s("TEXT"),
        emotion: s("EMOTION").and_then(|e| Emotion::parse(&e)),
        synthetic: s("SYNTHETIC").is_some_and(|v| v == "yes"),
    }
}

/// A parameter to write.
struct Out {
    group: i8,
    name: String,
    kind: i8,
    dims: Vec<u8>,
    data: Vec<u8>,
}

fn int16(group: i8, name: &str, values: &[u16]) -> Out {
    let dims = if values.len() == 1 {
        vec![]
    } else {
        vec![values.len() as u8]
    };
    Out {
        group,
        name: name.to_string(),
        kind: 2,
        dims,
        data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn float(group: i8, name: &str, v: f32) -> Out {
    Out {
        group,
        name: name.to_string(),
        kind: 4,
        dims: vec![],
        data: v.to_le_bytes().to_vec(),
    }
}

fn chars(group: i8, name: &str, strings: &[&str]) -> Out {
    let width = strings.iter().map(|s| s.len()).max().unwrap_or(1).max(1);
    let mut data = Vec::with_capacity(width * strings.len());
    for s in strings {
        data.extend(s.bytes());
        data.extend(std::iter::repeat_n(b' ', width - s.len()));
    }
    let dims = if strings.len() == 1 {
        vec![width as u8]
    } else {
        vec![width as u8, strings.len() as u8]
    };
    Out {
        group,
        name: name.to_string(),
        kind: -1,
        dims,
        data,
    }
}

/// Writes a take as C3D.
pub fn write(take: &Take, storage: PointStorage, w: &mut dyn Write) -> Result<(), String> {
    check_writable(take)?;
    let (n, m) = (take.n_frames(), take.n_markers());
    let scale = match storage {
        PointStorage::Float => -1.0f32,
        PointStorage::Integer(s) if s.is_finite() && s > 0.0 => s as f32,
        PointStorage::Integer(s) => {
            return Err(format!("integer C3D scale must be positive, got {s}"));
        }
    };
    let groups: [(i8, &str); 5] = [
        (1, "POINT"),
        (2, "ANALOG"),
        (3, "TRIAL"),
        (4, "FACEPEM"),
        (5, "SUBJECTS"),
    ];
    let mut params = build_params(take, scale);
    // DATA_START is part of the section it points past: measure with a placeholder.
    params.push(int16(1, "DATA_START", &[0]));
    let blocks = param_section(&groups, &params, 0).len().div_ceil(BLOCK);
    if blocks > 255 {
        return Err(format!(
            "the parameter section needs {blocks} blocks, more than C3D's 255"
        ));
    }
    let data_block = 2 + blocks;
    *params.last_mut().expect("DATA_START") = int16(1, "DATA_START", &[data_block as u16]);
    let section = param_section(&groups, &params, blocks as u8);

    let mut out = header(m, n, scale, data_block, take.fps() as f32);
    out.extend(&section);
    out.resize((data_block - 1) * BLOCK, 0);
    encode_frames(take, storage, scale, &mut out)?;
    out.resize(out.len().div_ceil(BLOCK) * BLOCK, 0);
    w.write_all(&out).map_err(|e| e.to_string())
}

fn check_writable(take: &Take) -> Result<(), String> {
    if take.n_markers() > 65535 {
        return Err("C3D holds at most 65535 points".into());
    }
    if let Some(l) = take
        .labels()
        .iter()
        .find(|l| !l.is_ascii() || l.len() > 255)
    {
        return Err(format!(
            "marker label '{l}' is not ASCII of at most 255 characters, as C3D needs"
        ));
    }
    Ok(())
}

fn build_params(take: &Take, scale: f32) -> Vec<Out> {
    let n = take.n_frames();
    let labels: Vec<&str> = take.labels().iter().map(String::as_str).collect();
    let mut p = vec![
        int16(1, "USED", &[take.n_markers() as u16]),
        int16(1, "FRAMES", &[n.min(65535) as u16]),
        float(1, "SCALE", scale),
        float(1, "RATE", take.fps() as f32),
        chars(1, "UNITS", &["mm"]),
        int16(2, "USED", &[0]),
        float(2, "RATE", 0.0),
        float(2, "GEN_SCALE", 1.0),
        int16(3, "ACTUAL_START_FIELD", &[1, 0]),
        int16(
            3,
            "ACTUAL_END_FIELD",
            &[(n & 0xffff) as u16, (n >> 16) as u16],
        ),
    ];
    if n > 65535 {
        p.push(float(1, "LONG_FRAMES", n as f32));
    }
    let blank = vec![" "; labels.len().min(255)];
    p.push(chars(1, "DESCRIPTIONS", &blank));
    // One LABELS parameter holds at most 255 names; LABELS2, LABELS3… continue it.
    for (i, chunk) in label_chunks(&labels).iter().enumerate() {
        let name = if i == 0 {
            "LABELS".to_string()
        } else {
            format!("LABELS{}", i + 1)
        };
        p.push(chars(1, &name, chunk));
    }
    let meta = &take.meta;
    let fields = [
        ("ACTOR", meta.actor.as_deref()),
        ("SENTENCE", meta.sentence.as_deref()),
        ("TEXT", meta.text.as_deref()),
        ("EMOTION", meta.emotion.map(|e| e.name())),
        ("SYNTHETIC", meta.synthetic.then_some("yes")),
    ];
    for (name, value) in fields {
        if let Some(v) = value.filter(|v| v.is_ascii() && !v.is_empty() && v.len() <= 255) {
            p.push(chars(4, name, &[v]));
        }
    }
    if let Some(actor) = meta
        .actor
        .as_deref()
        .filter(|a| a.is_ascii() && a.len() <= 255)
    {
        p.push(chars(5, "NAMES", &[actor]));
    }
    p
}

/// Splits labels into LABELS parameters: at most 255 names and well under
/// the 32 767-byte record limit of the 16-bit parameter offset.
fn label_chunks<'a>(labels: &[&'a str]) -> Vec<Vec<&'a str>> {
    let mut chunks: Vec<Vec<&str>> = vec![];
    let mut width = 0;
    for &l in labels {
        let new_width = width.max(l.len());
        match chunks.last_mut() {
            Some(c) if c.len() < 255 && new_width * (c.len() + 1) <= 30_000 => {
                c.push(l);
                width = new_width;
            }
            _ => {
                chunks.push(vec![l]);
                width = l.len();
            }
        }
    }
    chunks
}

fn param_section(groups: &[(i8, &str)], params: &[Out], blocks: u8) -> Vec<u8> {
    let mut s = vec![1, KEY, blocks, PROCESSOR_INTEL];
    for &(id, name) in groups {
        if !params.iter().any(|p| p.group == id) {
            continue;
        }
        s.push(name.len() as u8);
        s.push((-id) as u8);
        s.extend(name.bytes());
        s.extend(3i16.to_le_bytes()); // offset field (2) + description length (1)
        s.push(0);
        for p in params.iter().filter(|p| p.group == id) {
            s.push(p.name.len() as u8);
            s.push(p.group as u8);
            s.extend(p.name.bytes());
            let offset = 2 + 1 + 1 + p.dims.len() + p.data.len() + 1;
            s.extend((offset as i16).to_le_bytes());
            s.push(p.kind as u8);
            s.push(p.dims.len() as u8);
            s.extend(&p.dims);
            s.extend(&p.data);
            s.push(0);
        }
    }
    s.extend([0, 0]); // end of parameters
    s
}

fn header(points: usize, frames: usize, scale: f32, data_block: usize, rate: f32) -> Vec<u8> {
    let mut h = vec![0u8; BLOCK];
    h[0] = 2;
    h[1] = KEY;
    let put16 = |h: &mut Vec<u8>, word: usize, v: u16| {
        h[2 * word..2 * word + 2].copy_from_slice(&v.to_le_bytes())
    };
    put16(&mut h, 1, points as u16);
    put16(&mut h, 2, 0); // analog words per frame
    put16(&mut h, 3, 1); // first frame
    put16(&mut h, 4, frames.min(65535) as u16);
    put16(&mut h, 5, 0); // max interpolation gap
    h[12..16].copy_from_slice(&scale.to_le_bytes());
    put16(&mut h, 8, data_block as u16);
    put16(&mut h, 9, 0); // analog samples per frame
    h[20..24].copy_from_slice(&rate.to_le_bytes());
    h
}

fn encode_frames(
    take: &Take,
    storage: PointStorage,
    scale: f32,
    out: &mut Vec<u8>,
) -> Result<(), String> {
    for f in 0..take.n_frames() {
        for m in 0..take.n_markers() {
            let ok = take.is_valid(f, m);
            let p = take.point(f, m);
            match storage {
                PointStorage::Float => {
                    for c in p {
                        if ok && c.abs() > f32::MAX as f64 {
                            return Err(format!(
                                "frame {}, marker '{}': coordinate {c} mm is beyond 32-bit float range",
                                f + 1,
                                take.labels()[m]
                            ));
                        }
                        out.extend((c as f32).to_le_bytes());
                    }
                    out.extend((if ok { 0.0f32 } else { -1.0f32 }).to_le_bytes());
                }
                PointStorage::Integer(_) => {
                    for c in p {
                        let v = (c / scale as f64).round();
                        if v.abs() > 32767.0 {
                            return Err(format!(
                                "frame {}, marker '{}': coordinate {c} mm does not fit 16-bit C3D at scale {scale} mm; use float storage or a larger scale (`c3d_storage`)",
                                f + 1,
                                take.labels()[m]
                            ));
                        }
                        out.extend((v as i16).to_le_bytes());
                    }
                    out.extend((if ok { 0i16 } else { -1i16 }).to_le_bytes());
                }
            }
        }
    }
    Ok(())
}
