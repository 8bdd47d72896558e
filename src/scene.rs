//! The scene file: a TOML schema (unknown keys are errors), `--set` overrides, and
//! validation that names the file, the key, the value and the allowed range.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::sampler::schedule::ScheduleKind;

pub use crate::error::InputError;

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default = "one")]
    pub seed: u64,
    pub mesh: MeshSpec,
    pub material: MaterialSpec,
    #[serde(default)]
    pub energy: EnergySpec,
    #[serde(default)]
    pub sampler: SamplerSpec,
    #[serde(default)]
    pub output: OutputSpec,
    /// Start from the final state of an earlier run instead of the sphere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialSpec>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// A complete vesica output file (path relative to the working directory).
    pub from: String,
    /// Which temperature slot of its /final state (0: the coldest).
    #[serde(default)]
    pub slot: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    pub p: u32,
    pub q: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fvk: Option<f64>,
    #[serde(default)]
    pub line_tension: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub types: Option<Vec<TypeSpec>>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TypeSpec {
    pub name: String,
    pub eps: f64,
    pub kappa: f64,
    pub fraction: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum BendKind {
    #[serde(rename = "seung-nelson")]
    SeungNelson,
    #[serde(rename = "critical")]
    Critical,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnergySpec {
    #[serde(default = "seung_nelson")]
    pub bend: BendKind,
    #[serde(default = "fourteen")]
    pub theta_c_deg: f64,
    #[serde(default)]
    pub pressure: f64,
}

impl Default for EnergySpec {
    fn default() -> Self {
        EnergySpec {
            bend: BendKind::SeungNelson,
            theta_c_deg: 14.0,
            pressure: 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    Anneal,
    Tempering,
}

/// `ladder = "geometric"` or `"adaptive"`, or an explicit list of temperatures.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum LadderSpec {
    Named(String),
    List(Vec<f64>),
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSpec {
    pub kind: ScheduleKind,
    #[serde(default = "t_start")]
    pub t_start: f64,
    #[serde(default)]
    pub t_end: f64,
    #[serde(default = "two")]
    pub exponent: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SamplerSpec {
    #[serde(default = "anneal")]
    pub kind: SamplerKind,
    #[serde(default = "sweeps")]
    pub sweeps: u64,
    #[serde(default = "step")]
    pub step: f64,
    #[serde(default)]
    pub quench: bool,
    /// Quench: stop once the largest per-vertex force |dE/dx_i| is at most this.
    #[serde(default = "quench_tolerance")]
    pub quench_tolerance: f64,
    /// Quench: FIRE steps allowed per configuration.
    #[serde(default = "quench_max_iterations")]
    pub quench_max_iterations: u64,
    #[serde(default = "eight")]
    pub replicas: usize,
    #[serde(default = "t_min")]
    pub t_min: f64,
    #[serde(default = "t_max")]
    pub t_max: f64,
    #[serde(default = "ten")]
    pub exchange_every: u64,
    #[serde(default = "geometric")]
    pub ladder: LadderSpec,
    /// Tempering: sweeps of burn-in, during which an adaptive ladder moves (then freezes).
    #[serde(default)]
    pub burnin: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schedule: Option<ScheduleSpec>,
}

impl Default for SamplerSpec {
    fn default() -> Self {
        toml::from_str("").expect("sampler defaults")
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    #[serde(default = "hundred")]
    pub sample_every: u64,
    #[serde(default = "thousand")]
    pub frame_every: u64,
    #[serde(default = "thousand")]
    pub checkpoint_every: u64,
    /// Also checkpoint whenever this many wall-clock seconds have passed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_seconds: Option<f64>,
    /// Write the file in HDF5 single-writer/multiple-reader mode (for watching a run).
    #[serde(default)]
    pub swmr: bool,
    /// Checkpoint path (default: the output path with `.checkpoint` appended).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<String>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        toml::from_str("").expect("output defaults")
    }
}

fn quench_tolerance() -> f64 {
    1e-6
}
fn quench_max_iterations() -> u64 {
    100_000
}
fn one() -> u64 {
    1
}
fn two() -> f64 {
    2.0
}
fn eight() -> usize {
    8
}
fn ten() -> u64 {
    10
}
fn hundred() -> u64 {
    100
}
fn thousand() -> u64 {
    1000
}
fn fourteen() -> f64 {
    14.0
}
fn seung_nelson() -> BendKind {
    BendKind::SeungNelson
}
fn anneal() -> SamplerKind {
    SamplerKind::Anneal
}
fn sweeps() -> u64 {
    20000
}
fn step() -> f64 {
    0.05
}
fn t_min() -> f64 {
    1e-5
}
fn t_max() -> f64 {
    1e-2
}
fn t_start() -> f64 {
    1e-3
}
fn geometric() -> LadderSpec {
    LadderSpec::Named("geometric".into())
}

/// A scene with the file it came from (for error messages).
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub path: PathBuf,
    pub scene: Scene,
}

/// Reads a scene, applies `key.path=value` overrides, checks every value.
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError(format!("{}: cannot read scene: {e}", path.display())))?;
    parse(path, &text, overrides)
}

pub fn parse(path: &Path, text: &str, overrides: &[String]) -> Result<LoadedScene, InputError> {
    let mut table: toml::Table = toml::from_str(text).map_err(|e: toml::de::Error| {
        // One line: the position and the parser's message, without its source excerpt.
        let at = e.span().map(|sp| {
            let before = &text[..sp.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!(" at line {line}, column {col}")
        });
        InputError(format!(
            "{}: not valid TOML{}: {}",
            path.display(),
            at.unwrap_or_default(),
            e.message().trim().replace('\n', " ")
        ))
    })?;
    for o in overrides {
        apply_override(&mut table, o)
            .map_err(|m| InputError(format!("{}: --set {o}: {m}", path.display())))?;
    }
    let scene: Scene =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let msg = e.into_inner().to_string();
            // toml appends its own "in `key`" line: the key is already named.
            let mut msg = msg.lines().next().unwrap_or("").trim().to_string();
            if msg.contains("untagged enum LadderSpec") {
                msg = "expected \"geometric\", \"adaptive\" or a list of temperatures".into();
            }
            InputError::at(path, &key, msg)
        })?;
    scene.validate(path)?;
    Ok(LoadedScene {
        path: path.to_path_buf(),
        scene,
    })
}

/// `a.b.c=value`: value is read as a TOML value (number, bool, array, quoted string),
/// else taken as a bare string. A numeric segment indexes an array (`material.types.1.eps`).
pub fn apply_override(table: &mut toml::Table, o: &str) -> Result<(), String> {
    let (key, raw) = o
        .split_once('=')
        .ok_or_else(|| "expected key.path=value".to_string())?;
    let key = key.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap(),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad key path `{key}`"));
    }
    let mut node: &mut toml::Value = table
        .entry(parts[0].to_string())
        .or_insert_with(|| toml::Value::Table(Default::default()));
    for (depth, part) in parts.iter().enumerate().skip(1) {
        let here = parts[..depth].join(".");
        node = match node {
            toml::Value::Table(t) => t
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(Default::default())),
            toml::Value::Array(a) => {
                let i: usize = part
                    .parse()
                    .map_err(|_| format!("`{here}` is a list: index it with a number"))?;
                let len = a.len();
                a.get_mut(i)
                    .ok_or_else(|| format!("`{here}` has {len} entries, no index {i}"))?
            }
            _ => return Err(format!("`{here}` is a value, not a table")),
        };
    }
    *node = value;
    Ok(())
}

impl Scene {
    /// The fully resolved scene as TOML (all defaults filled in).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    pub fn n_types(&self) -> usize {
        self.material.types.as_ref().map_or(1, |t| t.len())
    }

    pub fn validate(&self, file: &Path) -> Result<(), InputError> {
        let err = |key: &str, value: &dyn std::fmt::Display, allowed: &str| {
            Err(InputError::at(
                file,
                key,
                format!("{value} is out of range: {allowed}"),
            ))
        };
        let positive = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                err(key, &v, "must be a finite number > 0")
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(())
            } else {
                err(key, &v, "must be a finite number >= 0")
            }
        };
        let (p, q) = (self.mesh.p, self.mesh.q);
        if p == 0 && q == 0 {
            return err("mesh.p", &p, "p and q must not both be 0");
        }
        if p as u64 + q as u64 > 200 {
            return err(
                "mesh.p",
                &(p as u64 + q as u64),
                "p + q must be at most 200",
            );
        }
        let m = &self.material;
        non_negative("material.line_tension", m.line_tension)?;
        match &m.types {
            None => {
                let eps = m.eps.ok_or_else(|| {
                    InputError::at(file, "material.eps", "missing (or give [[material.types]])")
                })?;
                positive("material.eps", eps)?;
                match (m.kappa, m.fvk) {
                    (Some(_), Some(_)) => {
                        return Err(InputError::at(
                            file,
                            "material.fvk",
                            "give either kappa or fvk, not both",
                        ))
                    }
                    (None, None) => {
                        return Err(InputError::at(
                            file,
                            "material.kappa",
                            "missing (or give fvk)",
                        ))
                    }
                    (Some(k), None) => non_negative("material.kappa", k)?,
                    (None, Some(g)) => positive("material.fvk", g)?,
                }
                if m.line_tension != 0.0 {
                    return Err(InputError::at(
                        file,
                        "material.line_tension",
                        "needs two or more [[material.types]] (a one-type shell has no unlike edges)",
                    ));
                }
            }
            Some(types) => {
                for (key, v) in [
                    ("material.eps", m.eps),
                    ("material.kappa", m.kappa),
                    ("material.fvk", m.fvk),
                ] {
                    if v.is_some() {
                        return Err(InputError::at(
                            file,
                            key,
                            "not allowed with [[material.types]]: give eps and kappa per type",
                        ));
                    }
                }
                if types.is_empty() || types.len() > crate::model::material::MAX_TYPES {
                    return err(
                        "material.types",
                        &types.len(),
                        &format!("between 1 and {} types", crate::model::material::MAX_TYPES),
                    );
                }
                let mut sum = 0.0;
                for (i, t) in types.iter().enumerate() {
                    positive(&format!("material.types[{i}].eps"), t.eps)?;
                    non_negative(&format!("material.types[{i}].kappa"), t.kappa)?;
                    if !(0.0..=1.0).contains(&t.fraction) {
                        return err(
                            &format!("material.types[{i}].fraction"),
                            &t.fraction,
                            "must be in [0, 1]",
                        );
                    }
                    if types[..i].iter().any(|o| o.name == t.name) {
                        return Err(InputError::at(
                            file,
                            &format!("material.types[{i}].name"),
                            format!("`{}` is used twice", t.name),
                        ));
                    }
                    sum += t.fraction;
                }
                if (sum - 1.0).abs() > 1e-6 {
                    return err("material.types", &sum, "fractions must sum to 1");
                }
            }
        }
        let e = &self.energy;
        if e.bend == BendKind::Critical && !(e.theta_c_deg > 0.0 && e.theta_c_deg <= 180.0) {
            return err(
                "energy.theta_c_deg",
                &e.theta_c_deg,
                "must be in (0, 180] degrees",
            );
        }
        if !e.pressure.is_finite() {
            return err("energy.pressure", &e.pressure, "must be finite");
        }
        let s = &self.sampler;
        if s.sweeps == 0 {
            return err("sampler.sweeps", &s.sweeps, "must be >= 1");
        }
        positive("sampler.step", s.step)?;
        if s.step > 1.0 {
            return err("sampler.step", &s.step, "must be <= 1 (the rest length)");
        }
        if let Some(sc) = &s.schedule {
            non_negative("sampler.schedule.t_start", sc.t_start)?;
            non_negative("sampler.schedule.t_end", sc.t_end)?;
            if sc.kind == ScheduleKind::Exponential {
                for (key, v) in [
                    ("sampler.schedule.t_start", sc.t_start),
                    ("sampler.schedule.t_end", sc.t_end),
                ] {
                    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN fails too
                    if !(v > 0.0) {
                        return err(
                            key,
                            &v,
                            "an exponential schedule needs t_start > 0 and t_end > 0",
                        );
                    }
                }
            }
            positive("sampler.schedule.exponent", sc.exponent)?;
        }
        match s.kind {
            SamplerKind::Anneal => {}
            SamplerKind::Tempering => {
                if s.replicas < 1 {
                    return err("sampler.replicas", &s.replicas, "must be >= 1");
                }
                if s.exchange_every == 0 {
                    return err("sampler.exchange_every", &s.exchange_every, "must be >= 1");
                }
                match &s.ladder {
                    LadderSpec::Named(n) if n == "geometric" || n == "adaptive" => {
                        positive("sampler.t_min", s.t_min)?;
                        positive("sampler.t_max", s.t_max)?;
                        if s.t_min > s.t_max {
                            return err(
                                "sampler.t_min",
                                &s.t_min,
                                &format!("must be <= t_max = {}", s.t_max),
                            );
                        }
                        if n == "adaptive" && s.burnin < 100 * s.exchange_every {
                            return err(
                                "sampler.burnin",
                                &s.burnin,
                                &format!(
                                    "an adaptive ladder needs a burn-in of at least 100 exchange rounds ({} sweeps)",
                                    100 * s.exchange_every
                                ),
                            );
                        }
                    }
                    LadderSpec::Named(n) => {
                        return err(
                            "sampler.ladder",
                            &format!("\"{n}\""),
                            "\"geometric\", \"adaptive\" or a list of temperatures",
                        );
                    }
                    LadderSpec::List(l) => {
                        if l.len() != s.replicas {
                            return err(
                                "sampler.ladder",
                                &l.len(),
                                &format!(
                                    "the list needs one temperature per replica ({})",
                                    s.replicas
                                ),
                            );
                        }
                        for (i, &t) in l.iter().enumerate() {
                            positive(&format!("sampler.ladder[{i}]"), t)?;
                            if i > 0 && t <= l[i - 1] {
                                return err(
                                    &format!("sampler.ladder[{i}]"),
                                    &t,
                                    "the list must increase strictly",
                                );
                            }
                        }
                    }
                }
            }
        }
        if s.burnin > s.sweeps {
            return err(
                "sampler.burnin",
                &s.burnin,
                &format!("must be <= sweeps = {}", s.sweeps),
            );
        }
        positive("sampler.quench_tolerance", s.quench_tolerance)?;
        if s.quench_max_iterations == 0 {
            return err("sampler.quench_max_iterations", &0, "must be >= 1");
        }
        let o = &self.output;
        for (key, v) in [
            ("output.sample_every", o.sample_every),
            ("output.frame_every", o.frame_every),
            ("output.checkpoint_every", o.checkpoint_every),
        ] {
            if v == 0 {
                return err(key, &v, "must be >= 1");
            }
        }
        if let Some(t) = o.checkpoint_seconds {
            positive("output.checkpoint_seconds", t)?;
        }
        if let Some(c) = &o.checkpoint {
            let dir = Path::new(c).parent().filter(|d| !d.as_os_str().is_empty());
            if let Some(d) = dir.filter(|d| !d.is_dir()) {
                return Err(InputError::at(
                    file,
                    "output.checkpoint",
                    format!("directory {} does not exist", d.display()),
                ));
            }
        }
        Ok(())
    }
}
