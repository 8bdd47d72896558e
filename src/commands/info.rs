//! `vesica info OUT.h5 [--json]`: what a run's file holds, for a person (or, with
//! `--json`, a script): the scene's essentials, the sampler, the status and progress,
//! the last checkpoint, the final (or last sampled) energies per slot, the best energy,
//! the shape class where analysed, the provenance, and what to do next.
//!
//! Opened through the one reader ([`VesicaFile::open`]); nothing is written. A file
//! that another process is writing (its lock is held) cannot be opened while HDF5 locks
//! it: then the summary is what the lock file and the checkpoint tell.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use crate::error::{InputError, RunError};
use crate::io::h5::read_attr_str;
use crate::io::provenance::{self, Provenance};
use crate::io::reader::VesicaFile;
use crate::model::TERM_NAMES;

#[derive(Debug, Serialize)]
pub struct Info {
    pub file: PathBuf,
    /// The file's `status` attribute: "complete", "interrupted" or "running".
    pub status: String,
    /// The process writing the file now (its lock is held), if any.
    pub writer: Option<Writer>,
    pub program_version: Option<String>,
    pub scene: Option<SceneInfo>,
    pub progress: Progress,
    pub slots: Vec<SlotInfo>,
    pub best: Option<BestInfo>,
    /// Exchange acceptance per neighbouring pair (tempering, complete runs).
    pub exchange_acceptance: Option<Vec<f64>>,
    pub wall_seconds: Option<f64>,
    pub provenance: Option<Provenance>,
    /// What to do with the file next, one sentence.
    pub next: String,
}

#[derive(Debug, Serialize)]
pub struct Writer {
    pub pid: Option<u32>,
    pub host: Option<String>,
    pub since: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct SceneInfo {
    pub mesh: [i64; 2],
    pub n_vertices: i64,
    pub seed: Option<u64>,
    pub gamma: f64,
    pub bend: String,
    pub theta_c_deg: Option<f64>,
    pub line_tension: f64,
    pub pressure: f64,
    pub terms: Vec<String>,
    /// (name, count) per vertex type.
    pub types: Vec<(String, i64)>,
    /// "anneal", "tempering" or "population".
    pub sampler: String,
    pub slots: i64,
    pub sweeps: Option<u64>,
    pub quench: Option<bool>,
    pub hmc: Option<bool>,
    /// The key of a parameter ladder (`material.line_tension`, `energy.theta_c_deg`).
    pub parameter_ladder: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct Progress {
    /// Sweeps done: /final's step when complete, else the last sample's step.
    pub sweeps_done: Option<u64>,
    pub sweeps_total: Option<u64>,
    pub samples: Option<u64>,
    pub frames: Option<u64>,
    pub checkpoint: Option<CheckpointInfo>,
}

#[derive(Debug, Serialize)]
pub struct CheckpointInfo {
    pub path: PathBuf,
    /// Sweeps it holds, when it reads and checks out.
    pub sweeps_done: Option<u64>,
    /// Its modification time, UTC.
    pub written: Option<String>,
    /// Why it cannot be resumed from, if it cannot.
    pub error: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct SlotInfo {
    pub slot: usize,
    /// "final", or "last sample" for a run that is not complete.
    pub from: String,
    pub temperature: Option<f64>,
    pub energy_per_vertex: f64,
    /// Each term present, per vertex.
    pub terms_per_vertex: Vec<(String, f64)>,
    /// Before the final quench, per vertex (complete runs with a quench).
    pub before_quench_per_vertex: Option<f64>,
    pub quench_converged: Option<bool>,
    /// `/analysis/slot<K>` when the slot was analysed.
    pub shape_class: Option<String>,
    pub asphericity: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct BestInfo {
    /// `/best` attribute `lowest_total` / N: the run's ground-state estimate.
    pub lowest_per_vertex: f64,
    pub seen_at_sweep: Option<i64>,
    pub slot: Option<i64>,
}

fn attr<T: hdf5::H5Type>(loc: &hdf5::Location, name: &str) -> Option<T> {
    loc.attr(name).and_then(|a| a.read_scalar()).ok()
}

fn utc_mtime(path: &Path) -> Option<String> {
    let t = std::fs::metadata(path).ok()?.modified().ok()?;
    let secs = t.duration_since(std::time::UNIX_EPOCH).ok()?.as_secs() as i64;
    Some(crate::io::lock::utc_string(secs))
}

fn checkpoint_info(path: PathBuf) -> Option<CheckpointInfo> {
    if !path.exists() {
        return None;
    }
    let (done, error) = match crate::io::checkpoint::read(&path) {
        Ok(cp) => (Some(cp.done), None),
        Err(e) => (None, Some(e.0)),
    };
    Some(CheckpointInfo {
        written: utc_mtime(&path),
        path,
        sweeps_done: done,
        error,
    })
}

/// The last row of an (S, R) dataset.
fn last_row(f: &VesicaFile, name: &str) -> Option<Vec<f64>> {
    let ds = f.file.dataset(name).ok()?;
    let shape = ds.shape();
    let (rows, r) = (*shape.first()?, *shape.get(1)?);
    if rows == 0 {
        return None;
    }
    let all: Vec<f64> = ds.read_raw().ok()?;
    all.get((rows - 1) * r..rows * r).map(<[f64]>::to_vec)
}

fn slots(f: &VesicaFile, complete: bool, n: f64, r: usize) -> Vec<SlotInfo> {
    let terms: Vec<&str> = TERM_NAMES
        .iter()
        .copied()
        .filter(|t| {
            let g = if complete { "final" } else { "samples" };
            f.file.dataset(&format!("{g}/energy/{t}")).is_ok()
        })
        .collect();
    let read = |name: &str| -> Option<Vec<f64>> {
        if complete {
            f.read_vec(&format!("final/{name}")).ok()
        } else {
            last_row(f, &format!("samples/{name}"))
        }
    };
    let Some(total) = read("energy/total") else {
        return Vec::new();
    };
    let temperature = read("temperature");
    let per_term: Vec<(String, Vec<f64>)> = terms
        .iter()
        .filter_map(|t| Some((t.to_string(), read(&format!("energy/{t}"))?)))
        .collect();
    let before: Option<Vec<f64>> = complete
        .then(|| f.read_vec("quench/energy_before/total").ok())
        .flatten();
    let converged: Option<Vec<u8>> = complete
        .then(|| f.read_vec("quench/converged").ok())
        .flatten();
    (0..r.min(total.len()))
        .map(|k| {
            let analysis = f
                .file
                .group(&format!("analysis/{}", crate::io::analysis::group_name(k)))
                .ok();
            SlotInfo {
                slot: k,
                from: if complete { "final" } else { "last sample" }.into(),
                temperature: temperature.as_ref().and_then(|t| t.get(k).copied()),
                energy_per_vertex: total[k] / n,
                terms_per_vertex: per_term
                    .iter()
                    .filter_map(|(t, v)| Some((t.clone(), v.get(k)? / n)))
                    .collect(),
                before_quench_per_vertex: before.as_ref().and_then(|b| Some(b.get(k)? / n)),
                quench_converged: converged.as_ref().and_then(|c| Some(*c.get(k)? != 0)),
                shape_class: analysis
                    .as_ref()
                    .and_then(|g| read_attr_str(g, "shape_class").ok()),
                asphericity: analysis.as_ref().and_then(|g| attr(g, "asphericity")),
            }
        })
        .collect()
}

fn scene_info(f: &VesicaFile) -> Result<(SceneInfo, Option<PathBuf>), InputError> {
    let root = &f.file;
    let need_i = |name: &str| {
        attr::<i64>(root, name)
            .ok_or_else(|| InputError(format!("{}: no `{name}` attribute", f.path.display())))
    };
    // The stored scene adds what the attributes do not say; a scene this vesica no
    // longer accepts leaves those fields empty rather than hiding the rest.
    let scene = f.loaded_scene().ok().map(|l| l.scene);
    let type_names = read_attr_str(root, "type_names").unwrap_or_default();
    let counts: Vec<i64> = root
        .attr("type_count")
        .and_then(|a| a.read_raw())
        .unwrap_or_default();
    let bend = read_attr_str(root, "bend").unwrap_or_default();
    let checkpoint = scene
        .as_ref()
        .map(|s| crate::io::checkpoint::path_for(&f.path, s.output.checkpoint.as_deref()));
    let info = SceneInfo {
        mesh: [need_i("mesh_p")?, need_i("mesh_q")?],
        n_vertices: need_i("n_vertices")?,
        seed: attr(root, "seed"),
        gamma: attr(root, "gamma").unwrap_or(f64::NAN),
        theta_c_deg: (bend == "critical")
            .then(|| attr(root, "theta_c_deg"))
            .flatten(),
        bend,
        line_tension: attr(root, "line_tension").unwrap_or(0.0),
        pressure: attr(root, "pressure").unwrap_or(0.0),
        terms: read_attr_str(root, "terms")
            .unwrap_or_default()
            .split(',')
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect(),
        types: type_names
            .split(',')
            .map(String::from)
            .zip(counts)
            .collect(),
        sampler: read_attr_str(root, "sampler").unwrap_or_default(),
        slots: need_i("slots")?,
        sweeps: scene.as_ref().map(|s| s.sampler.sweeps),
        quench: scene.as_ref().map(|s| s.sampler.quench),
        hmc: scene.as_ref().map(|s| s.sampler.hmc.is_some()),
        parameter_ladder: scene
            .as_ref()
            .and_then(|s| s.sampler.parameter_ladder.as_ref())
            .map(|l| l.key.name().to_string()),
    };
    Ok((info, checkpoint))
}

fn next_step(
    file: &Path,
    status: &str,
    writer: &Option<Writer>,
    cp: Option<&CheckpointInfo>,
) -> String {
    let resumable = cp.is_some_and(|c| c.error.is_none());
    let name = provenance::shell_quote(&file.display().to_string());
    match (status, writer) {
        (_, Some(w)) => match w.pid {
            Some(p) => format!("wait for it, or stop it with `kill -INT {p}` (it then writes a checkpoint and exits 130)"),
            None => "wait for it to finish".into(),
        },
        ("complete", None) => format!("nothing to resume; measure it with `vesica analyze {name}`, view it with `vesica export {name} --format xdmf -o OUT.xdmf`"),
        (_, None) if resumable => format!("continue it with `vesica resume {name}`"),
        (_, None) if cp.is_some() => "the checkpoint cannot be resumed from (see above); run the scene again".into(),
        ("running", None) => "no process writes it and there is no checkpoint: it was killed before its first checkpoint; run the scene again".into(),
        _ => "there is no checkpoint to resume from; run the scene again".into(),
    }
}

/// Everything `vesica info` reports about `path`.
pub fn gather(path: &Path) -> Result<Info, InputError> {
    let writer = crate::io::lock::holder(path).map(|h| Writer {
        pid: h.pid,
        host: h.host,
        since: h.since,
    });
    let f = match VesicaFile::open(path) {
        Ok(f) => f,
        Err(e) if writer.is_none() => return Err(e),
        Err(_) => {
            // Locked by HDF5 while it is written: what the checkpoint says.
            let cp = checkpoint_info(crate::io::checkpoint::path_for(path, None));
            let next = next_step(path, "running", &writer, cp.as_ref());
            return Ok(Info {
                file: path.to_path_buf(),
                status: "running".into(),
                writer,
                program_version: None,
                scene: None,
                progress: Progress {
                    sweeps_done: None,
                    sweeps_total: None,
                    samples: None,
                    frames: None,
                    checkpoint: cp,
                },
                slots: Vec::new(),
                best: None,
                exchange_acceptance: None,
                wall_seconds: None,
                provenance: None,
                next,
            });
        }
    };
    let (scene, cp_path) = scene_info(&f)?;
    let complete = f.status == "complete";
    let n = scene.n_vertices.max(1) as f64;
    let rows = crate::io::h5::stored_rows(&f.file).ok();
    let sweeps_done = if complete {
        f.file
            .group("final")
            .ok()
            .and_then(|g| attr::<i64>(&g, "step"))
            .map(|s| s as u64)
    } else {
        f.read_vec::<i64>("samples/step")
            .ok()
            .and_then(|v| v.last().map(|&s| s as u64))
    };
    let checkpoint = if complete {
        None
    } else {
        cp_path.and_then(checkpoint_info)
    };
    let best = f.file.group("best").ok().and_then(|g| {
        Some(BestInfo {
            lowest_per_vertex: attr::<f64>(&g, "lowest_total")? / n,
            seen_at_sweep: attr(&g, "step"),
            slot: attr(&g, "slot"),
        })
    });
    let has_provenance = f.file.attr("sessions").is_ok() || f.file.attr("command_line").is_ok();
    let next = next_step(path, &f.status, &writer, checkpoint.as_ref());
    Ok(Info {
        file: path.to_path_buf(),
        writer,
        program_version: read_attr_str(&f.file, "program_version").ok(),
        progress: Progress {
            sweeps_done,
            sweeps_total: scene.sweeps,
            samples: rows.map(|r| r.0),
            frames: rows.map(|r| r.1),
            checkpoint,
        },
        slots: slots(&f, complete, n, scene.slots.max(0) as usize),
        best,
        exchange_acceptance: complete
            .then(|| f.read_vec("exchange/acceptance").ok())
            .flatten(),
        wall_seconds: complete.then(|| attr(&f.file, "wall_seconds")).flatten(),
        provenance: has_provenance.then(|| provenance::read(&f.file)),
        scene: Some(scene),
        status: f.status.clone(),
        next,
    })
}

/// `vesica info`: prints the summary (text, or JSON with `json`).
pub fn info(path: &Path, json: bool) -> Result<ExitCode, RunError> {
    let info = gather(path)?;
    if json {
        let text = serde_json::to_string_pretty(&info)
            .map_err(|e| RunError::Failed(format!("{}: JSON: {e}", path.display())))?;
        println!("{text}");
    } else {
        print!("{info}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Per-vertex energies as `run` prints them (8 decimals).
fn e(x: f64) -> String {
    format!("{x:.8}")
}

impl std::fmt::Display for Info {
    fn fmt(&self, out: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut s = String::new();
        let status = match (&self.writer, self.status.as_str()) {
            (Some(_), _) => "running".to_string(),
            (None, "running") => {
                "running, but no process writes it (killed or crashed)".to_string()
            }
            (None, other) => other.to_string(),
        };
        writeln!(s, "{}: {status}", self.file.display())?;
        if let Some(w) = &self.writer {
            let h = crate::io::lock::Holder {
                pid: w.pid,
                host: w.host.clone(),
                since: w.since.clone(),
            };
            writeln!(s, "  writer     {h}")?;
        }
        if let Some(sc) = &self.scene {
            let mut line = format!(
                "({},{}) icosadeltahedron, N = {}; gamma = {:.6}; bend {}",
                sc.mesh[0], sc.mesh[1], sc.n_vertices, sc.gamma, sc.bend
            );
            if let Some(t) = sc.theta_c_deg {
                write!(line, " (theta_c = {t} deg)")?;
            }
            if sc.terms.iter().any(|t| t == "line_tension") {
                write!(line, "; line tension {}", sc.line_tension)?;
            }
            if sc.terms.iter().any(|t| t == "pressure") {
                write!(line, "; pressure {}", sc.pressure)?;
            }
            if let Some(seed) = sc.seed {
                write!(line, "; seed {seed}")?;
            }
            writeln!(s, "  scene      {line}")?;
            let types: Vec<String> = sc.types.iter().map(|(n, c)| format!("{n} x {c}")).collect();
            writeln!(
                s,
                "  terms      {}; types {}",
                sc.terms.join(", "),
                types.join(", ")
            )?;
            let mut line = format!(
                "{}, {} slot{}",
                sc.sampler,
                sc.slots,
                if sc.slots == 1 { "" } else { "s" }
            );
            if let Some(w) = sc.sweeps {
                write!(line, ", {w} sweeps")?;
            }
            if let Some(k) = &sc.parameter_ladder {
                write!(line, ", parameter ladder over {k}")?;
            }
            if sc.hmc == Some(true) {
                line.push_str(", HMC");
            }
            if sc.quench == Some(true) {
                line.push_str(", final quench");
            }
            writeln!(s, "  sampler    {line}")?;
        }
        let p = &self.progress;
        let mut line = match (p.sweeps_done, p.sweeps_total) {
            (Some(d), Some(t)) if t > 0 => {
                format!("{d}/{t} sweeps ({:.0}%)", 100.0 * d as f64 / t as f64)
            }
            (Some(d), _) => format!("{d} sweeps"),
            (None, _) => "sweeps done unknown".to_string(),
        };
        if let (Some(a), Some(b)) = (p.samples, p.frames) {
            write!(line, "; {a} samples, {b} frames stored")?;
        }
        if let Some(w) = self.wall_seconds {
            write!(line, "; {w:.1} s of wall time")?;
        }
        writeln!(s, "  progress   {line}")?;
        if let Some(c) = &p.checkpoint {
            let mut line = c.path.display().to_string();
            if let Some(d) = c.sweeps_done {
                write!(line, " at sweep {d}")?;
            }
            if let Some(t) = &c.written {
                write!(line, ", written {t}")?;
            }
            if let Some(e) = &c.error {
                write!(line, " (cannot be resumed from: {e})")?;
            }
            writeln!(s, "  checkpoint {line}")?;
        }
        for k in &self.slots {
            let mut line = match k.temperature {
                Some(t) => format!("T = {t:.3e}  E/N = {}", e(k.energy_per_vertex)),
                None => format!("E/N = {}", e(k.energy_per_vertex)),
            };
            let parts: Vec<String> = k
                .terms_per_vertex
                .iter()
                .map(|(t, v)| format!("{t} {v:.6}"))
                .collect();
            write!(line, " ({})", parts.join(", "))?;
            if k.from != "final" {
                write!(line, ", {}", k.from)?;
            }
            if let Some(b) = k.before_quench_per_vertex {
                write!(line, "; quenched from {}", e(b))?;
                if k.quench_converged == Some(false) {
                    line.push_str(" (not converged)");
                }
            }
            if let Some(c) = &k.shape_class {
                write!(line, "; {c}")?;
                if let Some(a) = k.asphericity {
                    write!(line, " (asphericity {a:.2e})")?;
                }
            }
            writeln!(s, "  slot {:<5} {line}", k.slot)?;
        }
        if let Some(b) = &self.best {
            let mut line = format!("lowest E/N = {}", e(b.lowest_per_vertex));
            if let (Some(step), Some(slot)) = (b.seen_at_sweep, b.slot) {
                write!(
                    line,
                    " (best configuration seen at sweep {step} in slot {slot})"
                )?;
            }
            writeln!(s, "  best       {line}")?;
        }
        if let Some(acc) = &self.exchange_acceptance {
            let list: Vec<String> = acc
                .iter()
                .map(|a| {
                    if a.is_nan() {
                        "-".into()
                    } else {
                        format!("{a:.2}")
                    }
                })
                .collect();
            writeln!(s, "  exchange   acceptance per pair {}", list.join(" "))?;
        }
        if let Some(pv) = &self.provenance {
            let mut line = pv
                .command_line
                .clone()
                .unwrap_or_else(|| "(command not recorded)".into());
            if let Some(h) = &pv.host {
                write!(line, "  on {h}")?;
            }
            writeln!(s, "  made by    {line}")?;
            let mut line = pv.start_time.clone().unwrap_or_else(|| "?".into());
            match &pv.end_time {
                Some(t) => write!(line, " -> {t}")?,
                None => line.push_str(" -> (not ended)"),
            }
            if let Some(first) = pv.sessions.first() {
                write!(line, "; {} threads", first.threads)?;
            }
            if let Some(r) = &pv.source_revision {
                write!(line, "; source {r}")?;
            }
            if let Some(v) = &self.program_version {
                write!(line, " (vesica {v})")?;
            }
            writeln!(s, "  when       {line}")?;
            for (i, ses) in pv.sessions.iter().enumerate().skip(1) {
                writeln!(
                    s,
                    "  resume {i:<3} {} -> {} on {}, {} threads: {}",
                    ses.start_time,
                    ses.end_time.as_deref().unwrap_or("(not ended)"),
                    ses.host,
                    ses.threads,
                    ses.outcome.as_deref().unwrap_or("killed or still running")
                )?;
            }
        }
        writeln!(s, "  next       {}", self.next)?;
        out.write_str(&s)
    }
}
