//! `Run`: one `vesica run`, its arguments named, instead of a pasted argument vector.
//!
//! ```ignore
//! Run::new(&scene).output(&out).threads(2).set("sampler.quench", true).ok();
//! let e = Run::new(&scene).output(&out).set("sampler.step", 2).refused(&["sampler.step"]);
//! let o = Run::new(&scene).output(&out).env(vesica::os::fault::KILL_AT, "flush#2").outcome();
//! ```
//!
//! `Run::new(scene)` is `vesica run SCENE -q`; `output(OUT)` puts `-o OUT` before the `-q`
//! (`vesica run SCENE -o OUT -q`, as a user types it), each other method adds what it
//! names after them, in the order called. It ends in `ok()` (exit 0 asserted), `outcome()` (any exit),
//! `refused(phrases)` (exit 2 and one line, asserted), `spawn()` or `command()`. The
//! child is made by [`super::vesica`], so it inherits no HDF5 file another test has open.

use std::ffi::{OsStr, OsString};
use std::fmt::Display;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

/// One `vesica run` being put together (see the module's comment).
#[derive(Clone, Debug)]
pub struct Run {
    scene: OsString,
    out: Option<OsString>,
    quiet: bool,
    rest: Vec<OsString>,
    envs: Vec<(OsString, OsString)>,
}

impl Run {
    /// `vesica run SCENE -q`.
    pub fn new(scene: &Path) -> Run {
        Run {
            scene: scene.into(),
            out: None,
            quiet: true,
            rest: Vec::new(),
            envs: Vec::new(),
        }
    }

    /// `-o OUT`.
    pub fn output(mut self, out: &Path) -> Run {
        self.out = Some(out.into());
        self
    }

    /// `--threads N`.
    pub fn threads(self, n: impl Display) -> Run {
        self.arg("--threads").arg(n.to_string())
    }

    /// `--seed N`.
    pub fn seed(self, seed: impl Display) -> Run {
        self.arg("--seed").arg(seed.to_string())
    }

    /// `--set KEY=VALUE`, the value as written on a command line (a string in quotes:
    /// `set("energy.bend", "\"critical\"")`).
    pub fn set(self, key: &str, value: impl Display) -> Run {
        self.arg("--set").arg(format!("{key}={value}"))
    }

    /// `--force`.
    pub fn force(self) -> Run {
        self.arg("--force")
    }

    /// Without `-q`: the progress lines and the summary are printed.
    pub fn loud(mut self) -> Run {
        self.quiet = false;
        self
    }

    /// One more argument, as is.
    pub fn arg(mut self, a: impl AsRef<OsStr>) -> Run {
        self.rest.push(a.as_ref().into());
        self
    }

    /// More arguments, as they are.
    pub fn args<A: AsRef<OsStr>>(self, args: impl IntoIterator<Item = A>) -> Run {
        args.into_iter().fold(self, Run::arg)
    }

    /// An environment variable of the child (e.g. `vesica::os::fault::KILL_AT`).
    pub fn env(mut self, key: impl AsRef<OsStr>, value: impl AsRef<OsStr>) -> Run {
        self.envs.push((key.as_ref().into(), value.as_ref().into()));
        self
    }

    /// The arguments: `run SCENE [-o OUT] [-q] REST...`.
    pub fn argv(&self) -> Vec<OsString> {
        let mut v = vec!["run".into(), self.scene.clone()];
        if let Some(out) = &self.out {
            v.extend(["-o".into(), out.clone()]);
        }
        if self.quiet {
            v.push("-q".into());
        }
        v.extend(self.rest.iter().cloned());
        v
    }

    /// The command, not started.
    pub fn command(&self) -> Command {
        let mut c = super::vesica();
        c.args(self.argv());
        for (k, v) in &self.envs {
            c.env(k, v);
        }
        c
    }

    /// Runs it to its end, whatever its exit.
    pub fn outcome(&self) -> Output {
        self.command().output().expect("run vesica")
    }

    /// Runs it to its end: the exit code and stderr.
    pub fn code(&self) -> (Option<i32>, String) {
        let o = self.outcome();
        (o.status.code(), super::stderr(&o))
    }

    /// Runs it and asserts exit 0.
    pub fn ok(&self) -> Output {
        let o = self.outcome();
        assert!(
            o.status.success(),
            "vesica {:?} failed: {}\n{}",
            self.argv(),
            super::stdout(&o),
            super::stderr(&o)
        );
        o
    }

    /// Runs it and asserts a refusal (see [`super::refused`]): its stderr.
    pub fn refused(&self, phrases: &[&str]) -> String {
        super::refused(&self.outcome(), phrases)
    }

    /// Starts it in the background, stdout to /dev/null, stderr piped.
    pub fn spawn(&self) -> Child {
        self.command()
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn vesica")
    }
}
