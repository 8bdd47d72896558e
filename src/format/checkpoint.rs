//! Checkpoints: everything needed to continue a run exactly (positions, types, every
//! RNG state, the ladder and its permutation, counters), sealed with a checksum and
//! written atomically (a temporary file, flushed and synced, then renamed), so a kill
//! mid-write leaves the previous checkpoint intact and a damaged or edited one is
//! refused.
//!
//! File layout (format_version 3, written by this vesica): one line of JSON, the
//! header, then a binary body of exactly `bytes` bytes.
//!
//! ```text
//! {"format":"vesica-checkpoint","format_version":3,"bytes":N,"crc32":"<8 hex>"}
//! <body, N bytes>
//! ```
//!
//! The body, little-endian throughout:
//!
//! ```text
//! u64 M, then M bytes: the Checkpoint as JSON (serde_json, exact float round trips)
//!        with every chain's x, types and swapper tables empty, and best's x and types
//! u64 chains, u64 n (vertices per chain)
//! per chain: n x 3 f64 positions, n u8 types, u64 L (member lists), L x u64 lengths,
//!            n u32 members (the swapper's lists, concatenated)
//! u64 b (0: no best), b x 3 f64 positions, b u8 types of the best configuration
//! ```
//!
//! The swapper's `index_in_type` and `pairs` tables follow from its member lists and are rebuilt
//! on reading. `crc32` (CRC-32/ISO-HDLC, crc32fast) covers the body exactly. Per vertex
//! and chain this is 29 bytes against the 25 of its positions and types (JSON took ~85).
//!
//! Checkpoints of format_version 2 (two JSON lines: the header with `sha256`, then the
//! body) and 1 (one line, the body alone, no checksum) are still read;
//! `Checkpoint::verify` checks them like any other.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::best::Best;
use crate::error::InputError;
use crate::mc::{ChainState, MoveStats};
use crate::os::atomic;
use crate::sampler::EngineState;

pub const FORMAT: &str = "vesica-checkpoint";
/// Written by this vesica (binary); 2 (JSON, SHA-256) and 1 (JSON, unchecksummed) are
/// read too.
pub const FORMAT_VERSION: u32 = 3;
/// The JSON checkpoint of vesica 0.2.0 and before: read, and written only by
/// [`encode_json`].
pub const JSON_VERSION: u32 = 2;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub format_version: u32,
    /// The resolved scene: a resume refuses a checkpoint whose scene differs from the file's.
    pub scene: String,
    /// Sweeps completed.
    pub done: u64,
    pub chains: Vec<ChainState>,
    pub engine: EngineState,
    /// Move counters at the last sample, per replica (acceptance is per sample interval).
    pub last_stats: Vec<MoveStats>,
    pub max_drift: f64,
    /// Rows of /samples and /frames that belong to the run up to `done`.
    pub samples_written: u64,
    pub frames_written: u64,
    /// Rows of /samples taken at the end of sampling at a sweep that is not a multiple of
    /// `output.sample_every` (one for each run or `--extend` that ended off that grid);
    /// included in `samples_written`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub extra_samples: u64,
    /// Wall-clock seconds before this checkpoint (informational only).
    pub wall_seconds: f64,
    /// Population annealing's own state (weights, families, clones, its stream).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<crate::sampler::PopulationState>,
    /// The best configuration the target slots have seen so far.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<super::best::Best>,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    format_version: u32,
    bytes: u64,
    /// format_version 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    sha256: Option<String>,
    /// format_version 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    crc32: Option<String>,
}

/// `OUT.h5` -> `OUT.h5.checkpoint`, unless the scene names another path
/// (`output.checkpoint`): an absolute one as it is, a relative one against the output's
/// directory (so `run` and `resume` find it from any working directory).
pub fn path_for(output: &Path, scene_choice: Option<&str>) -> PathBuf {
    match scene_choice {
        Some(p) if Path::new(p).is_absolute() => PathBuf::from(p),
        Some(p) => output.parent().unwrap_or(Path::new("")).join(p),
        None => {
            let mut s = output.as_os_str().to_owned();
            s.push(".checkpoint");
            PathBuf::from(s)
        }
    }
}

/// The temporary file a checkpoint is written to before its rename: the fixed name of
/// [`atomic::fixed_temp_beside`], since only the holder of the output's lock writes it.
pub fn tmp_path(path: &Path) -> PathBuf {
    atomic::fixed_temp_beside(path)
}

/// Removes a temporary checkpoint left by a killed writer (call with the output's lock
/// held; a missing file is fine).
pub fn remove_stale_tmp(path: &Path) {
    let _ = std::fs::remove_file(tmp_path(path));
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The checkpoint as the bytes of its file: the header line and the binary body
/// (format_version 3, module doc).
pub fn encode(cp: &Checkpoint) -> serde_json::Result<Vec<u8>> {
    let body = encode_body(cp)?;
    let header = Header {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        bytes: body.len() as u64,
        sha256: None,
        crc32: Some(format!("{:08x}", crc32fast::hash(&body))),
    };
    let mut out = serde_json::to_vec(&header)?;
    out.reserve(body.len() + 1);
    out.push(b'\n');
    out.extend_from_slice(&body);
    Ok(out)
}

/// The checkpoint as vesica 0.2.0 wrote it (format_version 2: two JSON lines, SHA-256):
/// what older versions read, and what the tests of reading them write.
pub fn encode_json(cp: &Checkpoint) -> serde_json::Result<Vec<u8>> {
    let mut cp = cp.clone();
    cp.format_version = JSON_VERSION;
    let body = serde_json::to_vec(&cp)?;
    let header = Header {
        format: FORMAT.into(),
        format_version: JSON_VERSION,
        bytes: body.len() as u64,
        sha256: Some(hex(&Sha256::digest(&body))),
        crc32: None,
    };
    let mut out = serde_json::to_vec(&header)?;
    out.reserve(body.len() + 2);
    out.push(b'\n');
    out.extend_from_slice(&body);
    out.push(b'\n');
    Ok(out)
}

/// The type swapper's tables, read and made through its serde form (postcard encodes a
/// struct as its fields in order: these are `mc::TypeSwapper`'s, tested).
#[derive(Serialize, Deserialize)]
struct Tables {
    members: Vec<Vec<u32>>,
    index_in_type: Vec<u32>,
    pairs: Vec<(u8, u8, u64)>,
}

fn tables(s: &crate::mc::TypeSwapper) -> Result<Tables, String> {
    let bytes = postcard::to_allocvec(s).map_err(|e| e.to_string())?;
    postcard::from_bytes(&bytes).map_err(|e| e.to_string())
}

/// The swapper of `n` vertices whose member lists are `members`: `index_in_type` and the
/// cumulative pair weights rebuilt. Err if a member is not a vertex or is listed twice.
fn swapper_from(members: Vec<Vec<u32>>, n: usize) -> Result<crate::mc::TypeSwapper, String> {
    let mut index_in_type = vec![u32::MAX; n];
    for list in &members {
        for (k, &v) in list.iter().enumerate() {
            match index_in_type.get_mut(v as usize) {
                Some(s) if *s == u32::MAX => *s = k as u32,
                Some(_) => return Err(format!("vertex {v} is listed twice by the swapper")),
                None => return Err(format!("the swapper lists vertex {v} of {n}")),
            }
        }
    }
    if index_in_type.contains(&u32::MAX) {
        return Err("the swapper's member lists miss a vertex".into());
    }
    let mut pairs = Vec::new();
    let mut cum = 0u64;
    for a in 0..members.len() {
        for b in a + 1..members.len() {
            let w = members[a].len() as u64 * members[b].len() as u64;
            if w > 0 {
                cum += w;
                pairs.push((a as u8, b as u8, cum));
            }
        }
    }
    let t = Tables {
        members,
        index_in_type,
        pairs,
    };
    let bytes = postcard::to_allocvec(&t).map_err(|e| e.to_string())?;
    postcard::from_bytes(&bytes).map_err(|e| e.to_string())
}

fn put_u64(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_positions(out: &mut Vec<u8>, x: &[[f64; 3]]) {
    out.reserve(24 * x.len());
    for p in x {
        for a in p {
            out.extend_from_slice(&a.to_le_bytes());
        }
    }
}

fn encode_body(cp: &Checkpoint) -> serde_json::Result<Vec<u8>> {
    // The JSON part: the checkpoint without its per-vertex arrays (small fields cloned).
    let meta = Checkpoint {
        format: cp.format.clone(),
        format_version: FORMAT_VERSION,
        scene: cp.scene.clone(),
        done: cp.done,
        chains: cp
            .chains
            .iter()
            .map(|c| ChainState {
                x: Vec::new(),
                types: Vec::new(),
                energy: c.energy,
                rng: c.rng.clone(),
                step: c.step,
                stats: c.stats,
                swapper: crate::mc::TypeSwapper::new(&[], 0),
                sweeps: c.sweeps,
                hmc: c.hmc.clone(),
                order: c.order,
                stage_mark: c.stage_mark,
            })
            .collect(),
        engine: cp.engine.clone(),
        last_stats: cp.last_stats.clone(),
        max_drift: cp.max_drift,
        samples_written: cp.samples_written,
        frames_written: cp.frames_written,
        extra_samples: cp.extra_samples,
        wall_seconds: cp.wall_seconds,
        population: cp.population.clone(),
        best: cp.best.as_ref().map(|b| Best {
            step: b.step,
            slot: b.slot,
            replica: b.replica,
            energy: b.energy,
            x: Vec::new(),
            types: Vec::new(),
        }),
    };
    let json = serde_json::to_vec(&meta)?;
    let n = cp.chains.first().map_or(0, |c| c.x.len());
    let mut out = Vec::with_capacity(json.len() + 64 + cp.chains.len() * (29 * n + 64));
    put_u64(&mut out, json.len() as u64);
    out.extend_from_slice(&json);
    put_u64(&mut out, cp.chains.len() as u64);
    put_u64(&mut out, n as u64);
    for c in &cp.chains {
        if c.x.len() != n || c.types.len() != n {
            return Err(serde::ser::Error::custom(
                "the chains of a checkpoint have different sizes",
            ));
        }
        put_positions(&mut out, &c.x);
        out.extend_from_slice(&c.types);
        let t = tables(&c.swapper).map_err(serde::ser::Error::custom)?;
        put_u64(&mut out, t.members.len() as u64);
        for list in &t.members {
            put_u64(&mut out, list.len() as u64);
        }
        for v in t.members.iter().flatten() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    match &cp.best {
        Some(b) => {
            put_u64(&mut out, b.x.len() as u64);
            put_positions(&mut out, &b.x);
            out.extend_from_slice(&b.types);
        }
        None => put_u64(&mut out, 0),
    }
    Ok(out)
}

/// A reader of the binary body: every read bounded, Err("truncated ...") past the end.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, len: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(len).filter(|&e| e <= self.bytes.len());
        match end {
            Some(e) => {
                let s = &self.bytes[self.at..e];
                self.at = e;
                Ok(s)
            }
            None => Err(format!(
                "corrupted checkpoint ({what} runs past the end of the body)"
            )),
        }
    }

    fn u64(&mut self, what: &str) -> Result<u64, String> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }

    /// A count of items of `size` bytes each that must fit in what is left.
    fn count(&mut self, size: usize, what: &str) -> Result<usize, String> {
        let v = self.u64(what)?;
        let left = (self.bytes.len() - self.at) as u64;
        if v.checked_mul(size.max(1) as u64).is_none_or(|b| b > left) {
            return Err(format!(
                "corrupted checkpoint ({what} = {v} is beyond the body)"
            ));
        }
        Ok(v as usize)
    }

    fn positions(&mut self, n: usize, what: &str) -> Result<Vec<[f64; 3]>, String> {
        let b = self.take(24 * n, what)?;
        Ok(b.chunks_exact(24)
            .map(|p| {
                let f = |k: usize| f64::from_le_bytes(p[8 * k..8 * k + 8].try_into().unwrap());
                [f(0), f(1), f(2)]
            })
            .collect())
    }
}

fn decode_body(body: &[u8]) -> Result<Checkpoint, String> {
    let corrupt = |e: &dyn std::fmt::Display| {
        format!(
            "truncated or corrupted checkpoint ({})",
            clip(&e.to_string())
        )
    };
    let mut c = Cursor { bytes: body, at: 0 };
    let m = c.count(1, "the JSON part's length")?;
    let json = c.take(m, "the JSON part")?;
    check_word_positions(json)?;
    let mut cp: Checkpoint = serde_json::from_slice(json).map_err(|e| corrupt(&e))?;
    let chains = c.count(1, "the chain count")?;
    if chains != cp.chains.len() {
        return Err(format!(
            "corrupted checkpoint ({chains} chains of arrays for {} chains)",
            cp.chains.len()
        ));
    }
    let n = c.count(29, "the vertex count")?;
    for (i, chain) in cp.chains.iter_mut().enumerate() {
        let at = |m: String| format!("chains[{i}]: {m}");
        chain.x = c.positions(n, "positions")?;
        chain.types = c.take(n, "types")?.to_vec();
        let lists = c.count(8, "the member list count")?;
        let mut lens = Vec::with_capacity(lists);
        for _ in 0..lists {
            lens.push(c.count(4, "a member list's length")?);
        }
        let mut members = Vec::with_capacity(lists);
        for len in lens {
            let b = c.take(4 * len, "members")?;
            members.push(
                b.chunks_exact(4)
                    .map(|v| u32::from_le_bytes(v.try_into().unwrap()))
                    .collect::<Vec<u32>>(),
            );
        }
        chain.swapper = swapper_from(members, n).map_err(at)?;
    }
    let b = c.count(25, "the best configuration's size")?;
    match &mut cp.best {
        Some(best) => {
            best.x = c.positions(b, "best positions")?;
            best.types = c.take(b, "best types")?.to_vec();
        }
        None if b == 0 => {}
        None => return Err("corrupted checkpoint (best arrays without a best)".into()),
    }
    if c.at != body.len() {
        return Err(format!(
            "corrupted checkpoint ({} bytes after its end)",
            body.len() - c.at
        ));
    }
    Ok(cp)
}

/// Writes `cp` to `path` atomically, through [`tmp_path`] (see
/// [`atomic::write_atomically_fixed`]). On failure the temporary file is removed and
/// `path` is as it was.
pub fn write_atomic(path: &Path, cp: &Checkpoint) -> std::io::Result<()> {
    let bytes = encode(cp).map_err(std::io::Error::other)?;
    atomic::write_atomically_fixed(path, |f| {
        f.write_all(&bytes)?;
        // Written, not yet renamed: a kill here keeps the previous checkpoint.
        crate::os::fault::kill_point("checkpoint:writing");
        Ok(())
    })?;
    crate::os::fault::kill_point("checkpoint:written");
    Ok(())
}

/// Reads and checks a checkpoint file: its checksum, format and version. Every failure
/// is one line naming the file (exit 2).
pub fn read(path: &Path) -> Result<Checkpoint, InputError> {
    let bad = |m: String| InputError(format!("{}: {m}", path.display()));
    let text = std::fs::read(path).map_err(|e| {
        bad(format!(
            "cannot read checkpoint: {}",
            crate::os::fault::describe_io(&e)
        ))
    })?;
    decode(&text).map_err(bad)
}

/// At most ~160 characters of a parser's complaint (serde echoes values whole).
fn clip(s: &str) -> String {
    let s = crate::os::fault::one_line(s);
    if s.chars().count() <= 160 {
        return s;
    }
    let mut c: String = s.chars().take(160).collect();
    c.push_str("...");
    c
}

/// Checks and parses a checkpoint's bytes; Err is the reason, one line.
pub fn decode(text: &[u8]) -> Result<Checkpoint, String> {
    let corrupt = |e: &dyn std::fmt::Display| {
        format!(
            "truncated or corrupted checkpoint ({})",
            clip(&e.to_string())
        )
    };
    let Some(nl) = text.iter().position(|&b| b == b'\n') else {
        // format_version 1: the body alone, on one line, no checksum.
        let cp: Checkpoint = serde_json::from_slice(text).map_err(|e| corrupt(&e))?;
        check_format(&cp.format, cp.format_version)?;
        if cp.format_version != 1 {
            return Err(format!(
                "checkpoint format_version {} without a checksum header: damaged or edited",
                cp.format_version
            ));
        }
        return Ok(cp);
    };
    let header: Header = serde_json::from_slice(&text[..nl]).map_err(|e| {
        // Not a header: maybe another file altogether.
        match serde_json::from_slice::<serde_json::Value>(&text[..nl]) {
            Ok(v) if v.get("format").and_then(|f| f.as_str()) != Some(FORMAT) => {
                "not a vesica checkpoint".to_string()
            }
            _ => corrupt(&e),
        }
    })?;
    check_format(&header.format, header.format_version)?;
    if header.format_version >= 3 {
        return decode_binary(&header, &text[nl + 1..]);
    }
    if header.format_version < 2 {
        return Err(format!(
            "checkpoint format_version {} has no checksum header: damaged or edited",
            header.format_version
        ));
    }
    let rest = &text[nl + 1..];
    let body = rest.strip_suffix(b"\n").unwrap_or(rest);
    if (body.len() as u64) < header.bytes {
        return Err(format!(
            "truncated or corrupted checkpoint ({} of {} bytes)",
            body.len(),
            header.bytes
        ));
    }
    if body.len() as u64 != header.bytes {
        return Err(format!(
            "corrupted checkpoint ({} bytes where the header says {})",
            body.len(),
            header.bytes
        ));
    }
    let sha = header.sha256.as_deref().unwrap_or_default();
    if hex(&Sha256::digest(body)) != sha.to_ascii_lowercase() {
        return Err(
            "checkpoint checksum mismatch: the file was damaged or edited (refusing to resume from it)"
                .into(),
        );
    }
    check_word_positions(body)?;
    let cp: Checkpoint = serde_json::from_slice(body).map_err(|e| corrupt(&e))?;
    if cp.format != FORMAT || cp.format_version != header.format_version {
        return Err(format!(
            "corrupted checkpoint (header says {} {}, body {:?} {})",
            header.format,
            header.format_version,
            clip(&cp.format),
            cp.format_version
        ));
    }
    Ok(cp)
}

/// A format_version 3 checkpoint's body (`body`: everything after the header line).
fn decode_binary(header: &Header, body: &[u8]) -> Result<Checkpoint, String> {
    if (body.len() as u64) < header.bytes {
        return Err(format!(
            "truncated or corrupted checkpoint ({} of {} bytes)",
            body.len(),
            header.bytes
        ));
    }
    if body.len() as u64 != header.bytes {
        return Err(format!(
            "corrupted checkpoint ({} bytes where the header says {})",
            body.len(),
            header.bytes
        ));
    }
    let Some(want) = &header.crc32 else {
        return Err("checkpoint header without its crc32: damaged or edited".into());
    };
    if format!("{:08x}", crc32fast::hash(body)) != want.to_ascii_lowercase() {
        return Err(
            "checkpoint checksum mismatch: the file was damaged or edited (refusing to resume from it)"
                .into(),
        );
    }
    let cp = decode_body(body)?;
    if cp.format != FORMAT || cp.format_version != header.format_version {
        return Err(format!(
            "corrupted checkpoint (header says {} {}, body {:?} {})",
            header.format,
            header.format_version,
            clip(&cp.format),
            cp.format_version
        ));
    }
    Ok(cp)
}

fn check_format(format: &str, version: u32) -> Result<(), String> {
    if format != FORMAT {
        return Err(format!(
            "not a vesica checkpoint (format {:?})",
            clip(format)
        ));
    }
    if version == 0 || version > FORMAT_VERSION {
        return Err(format!(
            "checkpoint format_version {version}; this vesica reads 1 to {FORMAT_VERSION}"
        ));
    }
    Ok(())
}

/// The largest coordinate a checkpoint may hold (the rest length is 1).
pub const MAX_COORD: f64 = 1e9;

/// What a checkpoint must agree with: the run it continues and the output file.
#[derive(Debug, Clone)]
pub struct Expected<'a> {
    /// The checkpoint file (named in messages).
    pub checkpoint: &'a Path,
    /// The resolved scene stored in the output (`scene` attribute).
    pub scene: &'a str,
    /// Temperature slots (= chains) and vertices per chain.
    pub slots: usize,
    pub n_vertices: usize,
    /// Vertices of each type; its length is the type count.
    pub type_counts: &'a [usize],
    /// `sampler.sweeps` of the run.
    pub sweeps: u64,
    /// Rows stored in the output: the shortest /samples and /frames dataset
    /// ([`crate::os::h5::stored_rows`]).
    pub stored_samples: u64,
    pub stored_frames: u64,
    /// (`output.sample_every`, `output.frame_every`): when given, `samples_written` and
    /// `frames_written` must be exactly what a run writes up to `done` (one row at sweep
    /// 0 and one at every multiple).
    pub every: Option<(u64, u64)>,
    /// The base ladder the scene fixes (None for an adaptive ladder).
    pub ladder: Option<&'a [f64]>,
    /// The scene's HMC parameters (None: no HMC): every chain's must be these.
    pub hmc: Option<crate::mc::HmcParams>,
}

/// ChaCha's word position is a 64-bit block counter times 16 words: a larger one (which
/// the crate would silently wrap) cannot come from a run.
const MAX_WORD_POS: u128 = 1 << 68;

/// Every `"word_pos":N` of the body below 2^68: read from the text, because the RNG's
/// deserialiser wraps a larger value silently (to a stream no run ever drew).
fn check_word_positions(body: &[u8]) -> Result<(), String> {
    const KEY: &[u8] = b"\"word_pos\":";
    let mut i = 0;
    while let Some(k) = body[i..].windows(KEY.len()).position(|w| w == KEY) {
        let start = i + k + KEY.len();
        let digits: Vec<u8> = body[start..]
            .iter()
            .take_while(|b| b.is_ascii_digit())
            .copied()
            .collect();
        let text = String::from_utf8_lossy(&digits);
        match text.parse::<u128>() {
            Ok(v) if v < MAX_WORD_POS => {}
            _ => {
                return Err(format!(
                    "a random stream's word position {} is out of range (below 2^68)",
                    clip(&text)
                ))
            }
        }
        i = start;
    }
    Ok(())
}

fn check_rng(what: &str, rng: &rand_chacha::ChaCha8Rng) -> Result<(), String> {
    if rng.get_word_pos() >= MAX_WORD_POS {
        return Err(format!(
            "{what}: word position {} is out of range (below 2^68)",
            rng.get_word_pos()
        ));
    }
    Ok(())
}

/// A chain's HMC state against the scene's parameters: the same parameters (a
/// checkpoint never overrides the scene's), a finite step > 0, finite adaptation sums.
fn check_hmc(c: &ChainState, want: Option<&crate::mc::HmcParams>) -> Result<(), String> {
    match (&c.hmc, want) {
        (None, None) => Ok(()),
        (Some(_), None) => Err("hmc: HMC state, but the scene has no [sampler.hmc]".into()),
        (None, Some(_)) => Err("hmc: missing, but the scene has [sampler.hmc]".into()),
        (Some(h), Some(p)) => {
            if h.params != *p {
                return Err("hmc.params differ from the scene's [sampler.hmc]".into());
            }
            if !(h.dt.is_finite() && h.dt > 0.0) {
                return Err(format!("hmc.dt = {}, expected a finite number > 0", h.dt));
            }
            let a = &h.adaptation;
            if ![a.h_bar, a.mu, a.log_dt_bar].iter().all(|v| v.is_finite()) {
                return Err("hmc.adaptation holds a non-finite number".into());
            }
            Ok(())
        }
    }
}

impl Checkpoint {
    /// Checks every invariant a resume relies on against the run and its file; Err is
    /// one line naming the checkpoint and the first violation (exit 2). After Ok, every
    /// index a resume takes from the checkpoint is in range.
    pub fn verify(&self, x: &Expected) -> Result<(), InputError> {
        self.check(x).map_err(|m| {
            InputError(format!(
                "{}: the checkpoint does not fit the run: {}",
                x.checkpoint.display(),
                clip(&m)
            ))
        })
    }

    fn check(&self, x: &Expected) -> Result<(), String> {
        if self.scene != x.scene {
            return Err("it belongs to another scene than its output".into());
        }
        let (r, n) = (x.slots, x.n_vertices);
        let n_types = x.type_counts.len();
        let len = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(format!("{what} has {got} entries, expected {want}"))
            }
        };
        if self.done > x.sweeps {
            return Err(format!(
                "done = {} is beyond the run's {} sweeps",
                self.done, x.sweeps
            ));
        }
        for (what, got, stored, dataset) in [
            (
                "samples_written",
                self.samples_written,
                x.stored_samples,
                "/samples",
            ),
            (
                "frames_written",
                self.frames_written,
                x.stored_frames,
                "/frames",
            ),
        ] {
            if got == 0 {
                return Err(format!("{what} = 0; a run writes its first row at sweep 0"));
            }
            if got > stored {
                return Err(format!(
                    "{what} = {got} but the output holds {stored} rows of {dataset}"
                ));
            }
        }
        if let Some((se, fe)) = x.every {
            if self.extra_samples > self.samples_written {
                return Err(format!(
                    "extra_samples = {} exceeds samples_written = {}",
                    self.extra_samples, self.samples_written
                ));
            }
            for (what, got, every, extra) in [
                (
                    "samples_written",
                    self.samples_written,
                    se,
                    self.extra_samples,
                ),
                ("frames_written", self.frames_written, fe, 0),
            ] {
                let want = (1 + self.done / every.max(1)).saturating_add(extra);
                if got != want {
                    return Err(format!(
                        "{what} = {got}, but a run writes {want} rows up to sweep {}",
                        self.done
                    ));
                }
            }
        }
        finite_nonneg("max_drift", self.max_drift)?;
        finite_nonneg("wall_seconds", self.wall_seconds)?;

        len("chains", self.chains.len(), r)?;
        len("last_stats", self.last_stats.len(), r)?;
        for (i, c) in self.chains.iter().enumerate() {
            let at = |m: String| format!("chains[{i}]: {m}");
            len("x", c.x.len(), n).map_err(at)?;
            len("types", c.types.len(), n).map_err(at)?;
            if let Some(v) = c.x.iter().position(|p| p.iter().any(|a| !a.is_finite())) {
                return Err(at(format!("position of vertex {v} is not finite")));
            }
            // Unit edges: no shell that vesica makes reaches this far from its centre.
            if let Some(v) =
                c.x.iter()
                    .position(|p| p.iter().any(|a| a.abs() > MAX_COORD))
            {
                return Err(at(format!(
                    "position of vertex {v} is beyond {MAX_COORD:e}"
                )));
            }
            let mut count = vec![0usize; n_types];
            for (v, &t) in c.types.iter().enumerate() {
                match count.get_mut(t as usize) {
                    Some(k) => *k += 1,
                    None => {
                        return Err(at(format!(
                            "vertex {v} has type {t}; the run has {n_types} types"
                        )))
                    }
                }
            }
            if count != x.type_counts {
                return Err(at(format!(
                    "type counts {count:?}, the run's are {:?}",
                    x.type_counts
                )));
            }
            if let Some(k) = c.energy.values().iter().position(|e| !e.is_finite()) {
                return Err(at(format!(
                    "energy.{} is not finite",
                    crate::model::TERM_NAMES[k]
                )));
            }
            if !(c.step.is_finite() && c.step > 0.0) {
                return Err(at(format!("step = {} is not a positive number", c.step)));
            }
            counters(&c.stats).map_err(at)?;
            let last = &self.last_stats[i];
            counters(last).map_err(|m| format!("last_stats[{i}]: {m}"))?;
            if last.displacement.tried > c.stats.displacement.tried
                || last.swap.tried > c.stats.swap.tried
                || last.displacement.accepted > c.stats.displacement.accepted
                || last.swap.accepted > c.stats.swap.accepted
            {
                return Err(format!(
                    "last_stats[{i}] counts more moves than chains[{i}].stats"
                ));
            }
            check_swapper(c, n_types).map_err(|m| at(format!("swapper: {m}")))?;
            check_rng("rng", &c.rng).map_err(&at)?;
            check_hmc(c, x.hmc.as_ref()).map_err(&at)?;
        }

        let e = &self.engine;
        check_rng("engine.rng", &e.rng)?;
        if let Some(p) = &self.population {
            check_rng("population.rng", &p.rng)?;
        }
        len("engine.ladder", e.ladder.len(), r)?;
        if let Some(t) = e.ladder.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
            return Err(format!("engine.ladder holds {t}"));
        }
        if e.ladder.windows(2).any(|w| w[1] < w[0]) {
            return Err("engine.ladder is not ascending".into());
        }
        if let Some(want) = x.ladder {
            if e.ladder.as_slice() != want {
                return Err("engine.ladder differs from the scene's ladder".into());
            }
        }
        len("engine.replica_in_slot", e.replica_in_slot.len(), r)?;
        len("engine.slot_of_replica", e.slot_of_replica.len(), r)?;
        for (slot, &rep) in e.replica_in_slot.iter().enumerate() {
            if e.slot_of_replica.get(rep) != Some(&slot) {
                return Err(format!(
                    "engine.replica_in_slot[{slot}] = {rep} disagrees with engine.slot_of_replica \
                     (not a permutation of 0..{r})"
                ));
            }
        }
        if e.parity > 1 {
            return Err(format!("engine.parity = {}, expected 0 or 1", e.parity));
        }
        let s = &e.stats;
        let pairs = r.saturating_sub(1);
        len("engine.stats.attempts", s.attempts.len(), pairs)?;
        len("engine.stats.accepts", s.accepts.len(), pairs)?;
        len(
            "engine.stats.window_attempts",
            s.window_attempts.len(),
            pairs,
        )?;
        len("engine.stats.window_accepts", s.window_accepts.len(), pairs)?;
        len("engine.stats.round_trips", s.round_trips.len(), r)?;
        len("engine.stats.up_visits", s.up_visits.len(), r)?;
        len("engine.stats.labelled_visits", s.labelled_visits.len(), r)?;
        len("engine.stats.heading", s.heading.len(), r)?;
        len("engine.stats.trip_start", s.trip_start.len(), r)?;
        for p in 0..pairs {
            if s.accepts[p] > s.attempts[p] || s.window_accepts[p] > s.window_attempts[p] {
                return Err(format!(
                    "engine.stats: pair {p} accepts more than it attempts"
                ));
            }
        }
        if let Some(k) = (0..r).find(|&k| s.up_visits[k] > s.labelled_visits[k]) {
            return Err(format!(
                "engine.stats.up_visits[{k}] exceeds labelled_visits[{k}]"
            ));
        }
        if let Some(k) = (0..r).find(|&k| s.trip_start[k].is_some_and(|t| t > s.rounds)) {
            return Err(format!(
                "engine.stats.trip_start[{k}] is after round {}",
                s.rounds
            ));
        }
        Ok(())
    }
}

fn finite_nonneg(what: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("{what} = {v}, expected a finite number >= 0"))
    }
}

fn counters(s: &MoveStats) -> Result<(), String> {
    if s.displacement.accepted > s.displacement.tried || s.swap.accepted > s.swap.tried {
        Err("more moves accepted than tried".into())
    } else {
        Ok(())
    }
}

/// The type swapper's tables (private to `mc`, read through their serialised form):
/// `members[t]` lists the vertices of type t, `slot[v]` is v's place in its list, and
/// `pairs` the cumulative weights n_a n_b of the unlike type pairs.
fn check_swapper(c: &ChainState, n_types: usize) -> Result<(), String> {
    let t = tables(&c.swapper)?;
    let n = c.types.len();
    if t.members.len() != n_types {
        return Err(format!(
            "{} member lists for {n_types} types",
            t.members.len()
        ));
    }
    if t.index_in_type.len() != n {
        return Err(format!(
            "{} member indices for {n} vertices",
            t.index_in_type.len()
        ));
    }
    let mut total = 0usize;
    for (ty, list) in t.members.iter().enumerate() {
        total += list.len();
        for (k, &v) in list.iter().enumerate() {
            let v = v as usize;
            if v >= n || c.types[v] as usize != ty || t.index_in_type[v] as usize != k {
                return Err(format!(
                    "member list of type {ty} disagrees with the vertex types"
                ));
            }
        }
    }
    if total != n {
        return Err(format!("the member lists hold {total} of {n} vertices"));
    }
    let mut want = Vec::new();
    let mut cum = 0u64;
    for a in 0..n_types {
        for b in a + 1..n_types {
            let w = t.members[a].len() as u64 * t.members[b].len() as u64;
            if w > 0 {
                cum += w;
                want.push((a as u8, b as u8, cum));
            }
        }
    }
    if t.pairs != want {
        return Err("pair weights disagree with the member lists".into());
    }
    Ok(())
}
