//! `vesica info OUT.h5 [--json]`: what a run's file holds, for a person (or, with
//! `--json`, a script): the scene's essentials, the sampler, the status and progress,
//! the last checkpoint, the final (or last sampled) energies per slot, the best energy,
//! the shape class where analysed, the provenance, and what to do next.
//!
//! Opened through the one reader ([`VesicaFile::open`]); nothing is written. A file
//! that another process is writing (its lock is held) cannot be opened while HDF5 locks
//! it: then the summary is what the lock file and the checkpoint tell.

mod text;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use crate::error::{InputError, RunError};
use crate::format::reader::VesicaFile;
use crate::model::TERM_NAMES;
use crate::os::h5::read_attr_str;
use crate::os::provenance::{self, Provenance};

/// Name-value pairs kept in order, written to JSON as an object (`{"stretch": 1e-3}`).
#[derive(Debug, Clone, Default)]
pub struct Named<T>(pub Vec<(String, T)>);

impl<T: Serialize> Serialize for Named<T> {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = ser.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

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
    /// Why a run with status "failed" stopped (its `failure` attribute).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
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
    /// Vertices of each type, by name.
    pub types: Named<i64>,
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
    pub terms_per_vertex: Named<f64>,
    /// Before the final quench, per vertex (complete runs with a quench).
    pub before_quench_per_vertex: Option<f64>,
    pub quench_converged: Option<bool>,
    /// What stopped the quench (`/quench/criterion`: force, subgradient, energy,
    /// precision or cap) and the measure its rule read; absent in files before it.
    pub quench_criterion: Option<String>,
    pub quench_max_subgradient: Option<f64>,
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
    Some(crate::os::lock::utc_string(secs))
}

fn checkpoint_info(path: PathBuf) -> Option<CheckpointInfo> {
    let read = crate::format::checkpoint::read(&path);
    describe_checkpoint(path, &read)
}

fn describe_checkpoint(
    path: PathBuf,
    read: &Result<crate::format::checkpoint::Checkpoint, InputError>,
) -> Option<CheckpointInfo> {
    if !path.exists() {
        return None;
    }
    let (done, error) = match read {
        Ok(cp) => (Some(cp.done), None),
        Err(e) => (None, Some(e.0.clone())),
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
    let criterion: Option<Vec<u8>> = complete
        .then(|| f.read_vec("quench/criterion").ok())
        .flatten();
    let criterion_names: Vec<String> = f
        .file
        .group("quench")
        .ok()
        .and_then(|g| read_attr_str(&g, "criterion_names").ok())
        .map(|t| t.split_whitespace().map(String::from).collect())
        .unwrap_or_default();
    let subgradient: Option<Vec<f64>> = complete
        .then(|| f.read_vec("quench/max_subgradient").ok())
        .flatten();
    (0..r.min(total.len()))
        .map(|k| {
            let analysis = f
                .file
                .group(&format!(
                    "analysis/{}",
                    crate::format::analysis::group_name(k)
                ))
                .ok();
            SlotInfo {
                slot: k,
                from: if complete { "final" } else { "last sample" }.into(),
                temperature: temperature.as_ref().and_then(|t| t.get(k).copied()),
                energy_per_vertex: total[k] / n,
                terms_per_vertex: Named(
                    per_term
                        .iter()
                        .filter_map(|(t, v)| Some((t.clone(), v.get(k)? / n)))
                        .collect(),
                ),
                before_quench_per_vertex: before.as_ref().and_then(|b| Some(b.get(k)? / n)),
                quench_converged: converged.as_ref().and_then(|c| Some(*c.get(k)? != 0)),
                quench_criterion: criterion
                    .as_ref()
                    .and_then(|c| criterion_names.get(*c.get(k)? as usize).cloned()),
                quench_max_subgradient: subgradient.as_ref().and_then(|v| v.get(k).copied()),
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
        .map(|s| crate::format::checkpoint::path_for(&f.path, s.output.checkpoint.as_deref()));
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
        types: Named(
            type_names
                .split(',')
                .map(String::from)
                .zip(counts)
                .collect(),
        ),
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
        ("complete", None) if !crate::driver::leftovers(file, true).is_empty() => format!(
            "complete, but a kill after its finish left {}: `vesica resume {name}` removes it",
            crate::driver::leftovers(file, true)
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" and ")
        ),
        ("complete", None) => {
            let xdmf = crate::format::xdmf::xdmf_path(file);
            let view = if xdmf.exists() {
                format!("view it in ParaView with {}", provenance::shell_quote(&xdmf.display().to_string()))
            } else {
                format!("view it with `vesica export {name} --format xdmf -o OUT.xdmf`")
            };
            format!("nothing to resume; measure it with `vesica analyze {name}`, {view}")
        }
        (_, None) if resumable => format!("continue it with `vesica resume {name}`"),
        (_, None) if cp.is_some() => format!("the checkpoint cannot be resumed from (see above); run the scene again with `vesica run SCENE -o {name} --force`"),
        ("running", None) => format!("no process writes it and there is no checkpoint: it was killed before its first checkpoint; run the scene again with `vesica run SCENE -o {name} --force`"),
        _ => format!("there is no checkpoint to resume from; run the scene again with `vesica run SCENE -o {name} --force`"),
    }
}

/// A file HDF5 keeps locked while another process writes it: what the lock file and
/// the checkpoint (at its default place, `OUT.h5.checkpoint`) say.
fn while_written(path: &Path, writer: Option<Writer>) -> Info {
    let cp_path = crate::format::checkpoint::path_for(path, None);
    let read = crate::format::checkpoint::read(&cp_path);
    let sweeps_total = read.as_ref().ok().and_then(|c| {
        let name = PathBuf::from(format!("{}:scene", cp_path.display()));
        Some(
            crate::scene::parse_stored(&name, &c.scene)
                .ok()?
                .scene
                .sampler
                .sweeps,
        )
    });
    let sweeps_done = read.as_ref().ok().map(|c| c.done);
    let checkpoint = describe_checkpoint(cp_path, &read);
    let next = next_step(path, "running", &writer, checkpoint.as_ref());
    Info {
        file: path.to_path_buf(),
        status: "running".into(),
        writer,
        program_version: None,
        scene: None,
        progress: Progress {
            sweeps_done,
            sweeps_total,
            samples: None,
            frames: None,
            checkpoint,
        },
        slots: Vec::new(),
        best: None,
        exchange_acceptance: None,
        wall_seconds: None,
        provenance: None,
        next,
        failure: None,
    }
}

/// Everything `vesica info` reports about `path`.
pub fn gather(path: &Path) -> Result<Info, InputError> {
    let writer = crate::os::lock::holder(path).map(|h| Writer {
        pid: h.pid,
        host: h.host,
        since: h.since,
    });
    let f = match VesicaFile::open(path) {
        Ok(f) => f,
        Err(e) if writer.is_none() => return Err(e),
        Err(_) => return Ok(while_written(path, writer)),
    };
    let (scene, cp_path) = scene_info(&f)?;
    let complete = f.status == crate::format::Status::Complete;
    let n = scene.n_vertices.max(1) as f64;
    let rows = crate::os::h5::stored_rows(&f.file).ok();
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
    let next = next_step(path, f.status.as_str(), &writer, checkpoint.as_ref());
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
        status: f.status.as_str().to_string(),
        next,
        failure: read_attr_str(&f.file, "failure").ok(),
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
