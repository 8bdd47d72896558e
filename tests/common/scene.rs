//! `Scene`: a scene file built in a test, key by key, instead of pasted TOML.
//!
//! Start from a named scene and change what the test is about:
//!
//! ```ignore
//! let scene = Scene::small().sweeps(20).set("energy.bend", "critical").write(dir, "a.toml");
//! let scene = Scene::tempering().mesh(2, 1).replicas(3).checkpoint_every(10);
//! let scene = Scene::tiny().temper(40, 3, 1e-4, 1e-2).exchange_every(5);
//! let scene = Scene::parse(&std::fs::read_to_string("runs/quickstart.toml")?).sweeps(300);
//! ```
//!
//! A `Scene` is a TOML table (keys in the order they were first set, as in a file). The
//! typed methods set the keys tests set most; `set("a.b.c", value)` sets any other (the
//! tables on the way are made), `unset` removes one. `text()` is the file, `write` puts
//! it in a directory. Keys and values are what the method names say, no defaults added:
//! `Scene::new().seed(3).mesh(2, 1)` is the two-table file `seed = 3 [mesh] p = 2 q = 1`.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

/// One scene file, built key by key (see the module's comment).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene(Table);

impl Scene {
    /// An empty scene (no key at all).
    pub fn new() -> Scene {
        Scene::default()
    }

    /// The scene of a TOML text.
    pub fn parse(text: &str) -> Scene {
        Scene(toml::from_str(text).unwrap_or_else(|e| panic!("not TOML: {e}\n{text}")))
    }

    /// A one-type anneal, N = 132, well under a second: seed 7, (3,1), eps 2, fvk 2000,
    /// 300 sweeps of step 0.05, linear 1e-3 -> 0, samples every 50, frames every 100.
    pub fn small() -> Scene {
        Scene::new()
            .seed(7)
            .mesh(3, 1)
            .material(2.0, 2000.0)
            .sweeps(300)
            .step(0.05)
            .schedule("linear", 1e-3, 0.0)
            .sample_every(50)
            .frame_every(100)
    }

    /// The smallest run, N = 72: seed 2, (2,1), eps 2, fvk 500, 20 sweeps at the
    /// defaults, samples every 5, frames every 10.
    pub fn tiny() -> Scene {
        Scene::new()
            .seed(2)
            .mesh(2, 1)
            .material(2.0, 500.0)
            .sweeps(20)
            .sample_every(5)
            .frame_every(10)
    }

    /// Two-type tempering, N = 192: seed 11, (3,2), line tension 0.01, `hard` (eps 2,
    /// kappa 0.2, 0.9) and `soft` (eps 2, kappa 0.02, 0.1), 200 sweeps, 4 replicas from
    /// 1e-4 to 1e-2, exchanges every 5, samples every 20, frames every 100.
    pub fn tempering() -> Scene {
        Scene::new()
            .seed(11)
            .mesh(3, 2)
            .line_tension(0.01)
            .types(&[HARD, SOFT], &[0.9, 0.1])
            .temper(200, 4, 1e-4, 1e-2)
            .exchange_every(5)
            .sample_every(20)
            .frame_every(100)
    }

    /// A one-type anneal long enough to be watched while it runs, N = 632: seed 2, (6,3),
    /// eps 2, fvk 3000, 48 000 sweeps, linear 1e-3 -> 0, samples every 100, frames and
    /// checkpoints every 2000.
    pub fn watched() -> Scene {
        Scene::new()
            .seed(2)
            .mesh(6, 3)
            .material(2.0, 3000.0)
            .sweeps(48_000)
            .schedule("linear", 1e-3, 0.0)
            .sample_every(100)
            .frame_every(2000)
            .checkpoint_every(2000)
    }

    /// Two-type tempering at constant temperatures, N = 282, a run `resume --extend`
    /// continues: seed 5, (4,2), line tension 0.002, `hard` (eps 2, kappa 0.3, 0.95) and
    /// `soft` (eps 1, kappa 0.01, 0.05), 600 sweeps, 3 replicas from 1e-4 to 1.3e-4,
    /// exchanges every 7, samples every 25, frames every 100, checkpoints every 150.
    pub fn constant() -> Scene {
        Scene::new()
            .seed(5)
            .mesh(4, 2)
            .line_tension(0.002)
            .types(
                &[Type::new("hard", 2.0, 0.3), Type::new("soft", 1.0, 0.01)],
                &[0.95, 0.05],
            )
            .temper(600, 3, 1e-4, 1.3e-4)
            .exchange_every(7)
            .sample_every(25)
            .frame_every(100)
            .checkpoint_every(150)
    }

    /// `seed`.
    pub fn seed(self, seed: u64) -> Scene {
        self.set("seed", seed as i64)
    }

    /// `[mesh] p, q`.
    pub fn mesh(self, p: u32, q: u32) -> Scene {
        self.set("mesh.p", p).set("mesh.q", q)
    }

    /// `[material] eps, fvk`: one type.
    pub fn material(self, eps: f64, fvk: f64) -> Scene {
        self.set("material.eps", eps).set("material.fvk", fvk)
    }

    /// `[material] line_tension`.
    pub fn line_tension(self, line_tension: f64) -> Scene {
        self.set("material.line_tension", line_tension)
    }

    /// `[[material.types]]`, one table per type: `name`, `eps`, `kappa` of `types[k]`
    /// (see [`HARD`], [`SOFT`]) and `fraction = fractions[k]`.
    pub fn types(self, types: &[Type], fractions: &[f64]) -> Scene {
        assert_eq!(types.len(), fractions.len(), "one fraction per type");
        let list: Vec<Value> = types
            .iter()
            .zip(fractions)
            .map(|(t, &f)| {
                let mut row = Table::new();
                row.insert("name".into(), t.name.into());
                row.insert("eps".into(), t.eps.into());
                row.insert("kappa".into(), t.kappa.into());
                row.insert("fraction".into(), f.into());
                Value::Table(row)
            })
            .collect();
        self.set("material.types", list)
    }

    /// The `fraction` of each of `[[material.types]]`, in their order.
    pub fn fractions(mut self, fractions: &[f64]) -> Scene {
        let types = self
            .0
            .get_mut("material")
            .and_then(|m| m.get_mut("types"))
            .and_then(Value::as_array_mut)
            .expect("material.types");
        assert_eq!(types.len(), fractions.len(), "one fraction per type");
        for (t, &f) in types.iter_mut().zip(fractions) {
            t.as_table_mut()
                .unwrap()
                .insert("fraction".into(), f.into());
        }
        self
    }

    /// `[sampler] sweeps`.
    pub fn sweeps(self, sweeps: u64) -> Scene {
        self.set("sampler.sweeps", sweeps as i64)
    }

    /// `[sampler] step`.
    pub fn step(self, step: f64) -> Scene {
        self.set("sampler.step", step)
    }

    /// `[sampler] kind = "tempering", sweeps, replicas, t_min, t_max`.
    pub fn temper(self, sweeps: u64, replicas: u32, t_min: f64, t_max: f64) -> Scene {
        self.set("sampler.kind", "tempering")
            .sweeps(sweeps)
            .replicas(replicas)
            .set("sampler.t_min", t_min)
            .set("sampler.t_max", t_max)
    }

    /// `[sampler] replicas`.
    pub fn replicas(self, replicas: u32) -> Scene {
        self.set("sampler.replicas", replicas)
    }

    /// `[sampler] exchange_every`.
    pub fn exchange_every(self, sweeps: u64) -> Scene {
        self.set("sampler.exchange_every", sweeps as i64)
    }

    /// `[sampler] quench = true`.
    pub fn quench(self) -> Scene {
        self.set("sampler.quench", true)
    }

    /// `[sampler.schedule] kind, t_start, t_end`.
    pub fn schedule(self, kind: &str, t_start: f64, t_end: f64) -> Scene {
        self.set("sampler.schedule.kind", kind)
            .set("sampler.schedule.t_start", t_start)
            .set("sampler.schedule.t_end", t_end)
    }

    /// `[output] sample_every`.
    pub fn sample_every(self, sweeps: u64) -> Scene {
        self.set("output.sample_every", sweeps as i64)
    }

    /// `[output] frame_every`.
    pub fn frame_every(self, sweeps: u64) -> Scene {
        self.set("output.frame_every", sweeps as i64)
    }

    /// `[output] checkpoint_every`.
    pub fn checkpoint_every(self, sweeps: u64) -> Scene {
        self.set("output.checkpoint_every", sweeps as i64)
    }

    /// `[output] swmr = true`.
    pub fn swmr(self) -> Scene {
        self.set("output.swmr", true)
    }

    /// Sets the key at a dotted path (`"sampler.hmc.dt"`), making the tables on the way;
    /// a value already there is replaced in place.
    pub fn set(mut self, key: &str, value: impl Into<Value>) -> Scene {
        let (tables, last) = split(key);
        let mut t = &mut self.0;
        for name in tables {
            let v = t
                .entry(name.to_string())
                .or_insert_with(|| Value::Table(Table::new()));
            t = match v {
                Value::Table(t) => t,
                other => panic!("{key}: {name} is {other}, not a table"),
            };
        }
        t.insert(last.to_string(), value.into());
        self
    }

    /// Removes the key at a dotted path (it must be there).
    pub fn unset(mut self, key: &str) -> Scene {
        let (tables, last) = split(key);
        let mut t = &mut self.0;
        for name in tables {
            t = match t.get_mut(name) {
                Some(Value::Table(t)) => t,
                _ => panic!("{key}: no table {name}"),
            };
        }
        assert!(t.remove(last).is_some(), "{key}: not set");
        self
    }

    /// The scene file's text.
    pub fn text(&self) -> String {
        toml::to_string(&self.0).unwrap()
    }

    /// Writes the scene as `dir/name` and returns that path.
    pub fn write(&self, dir: &Path, name: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, self.text()).unwrap();
        p
    }
}

fn split(key: &str) -> (Vec<&str>, &str) {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap();
    (parts, last)
}

/// One kind of particle of `[[material.types]]`: its name and elastic constants.
#[derive(Clone, Copy, Debug)]
pub struct Type {
    pub name: &'static str,
    pub eps: f64,
    pub kappa: f64,
}

impl Type {
    pub const fn new(name: &'static str, eps: f64, kappa: f64) -> Type {
        Type { name, eps, kappa }
    }
}

/// The stiff type of the two-type scenes: eps 2, kappa 0.2.
pub const HARD: Type = Type {
    name: "hard",
    eps: 2.0,
    kappa: 0.2,
};

/// The soft type of the two-type scenes: eps 2, kappa 0.02.
pub const SOFT: Type = Type {
    name: "soft",
    eps: 2.0,
    kappa: 0.02,
};
