//! Provenance: which command made a run's file, on which host, when, with how many
//! threads and from which source revision; and the same for every process that wrote it
//! afterwards (each `vesica resume`).
//!
//! All of it lives in root attributes (docs/format.md, "Provenance"), never in datasets:
//! the datasets of two runs of one scene and seed stay bitwise identical whatever the
//! clock, host or thread count.
//!
//! - `command_line`, `host`, `start_time`, `source_revision`: the process that created
//!   the file (`vesica run`, or a `vesica sweep` point), written once with the header.
//! - `end_time`: when a process last ended the run cleanly (status `complete` or
//!   `interrupted`); removed when a resume starts, so a run killed since has none.
//! - `resumes`: how many times the run was resumed.
//! - `sessions`: a JSON array with one object per process that wrote the file, oldest
//!   first, appended by each resume: `command_line`, `host`, `pid`, `start_time`,
//!   `end_time` and `outcome` (`null` while it writes, or if it was killed),
//!   `threads`, `program_version`, `source_revision`. At most [`MAX_SESSIONS`] are
//!   kept: the first and the latest ones.
//!
//! Times are UTC, ISO 8601 (`2026-12-15T02:55:04Z`).

use serde::{Deserialize, Serialize};

use super::h5::{attr, attr_str, read_attr_str};

/// The source revision this binary was built from: `git describe --always --dirty
/// --tags` at build time (build.rs), or "unknown".
pub const SOURCE_REVISION: &str = env!("VESICA_SOURCE_REVISION");

/// Sessions kept in `sessions`: the first and the latest `MAX_SESSIONS - 1`.
pub const MAX_SESSIONS: usize = 100;

/// One process that wrote the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Session {
    pub command_line: String,
    pub host: String,
    pub pid: u32,
    pub start_time: String,
    /// When it ended the run cleanly; None while it writes, or if it was killed.
    pub end_time: Option<String>,
    /// "complete" or "interrupted"; None as for `end_time`.
    pub outcome: Option<String>,
    pub threads: usize,
    pub program_version: String,
    pub source_revision: String,
}

impl Session {
    /// This process, starting now.
    pub fn current() -> Session {
        Session {
            command_line: command_line(),
            host: super::lock::hostname(),
            pid: std::process::id(),
            start_time: super::lock::utc_now(),
            end_time: None,
            outcome: None,
            threads: rayon::current_num_threads(),
            program_version: env!("CARGO_PKG_VERSION").to_string(),
            source_revision: SOURCE_REVISION.to_string(),
        }
    }
}

/// What a file records of its provenance (fields None where an older vesica wrote none).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    pub command_line: Option<String>,
    pub host: Option<String>,
    pub start_time: Option<String>,
    pub end_time: Option<String>,
    pub source_revision: Option<String>,
    pub resumes: Option<i64>,
    pub sessions: Vec<Session>,
}

/// This process's command line, each argument quoted for a POSIX shell where needed.
pub fn command_line() -> String {
    std::env::args_os()
        .map(|a| shell_quote(&a.to_string_lossy()))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `a b` -> `'a b'`, `it's` -> `'it'\''s'`; plain words stay as they are.
pub fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%^".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn read_sessions(file: &hdf5::File) -> Vec<Session> {
    read_attr_str(file, "sessions")
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

fn write_sessions(file: &hdf5::File, sessions: &[Session]) -> hdf5::Result<()> {
    let text =
        serde_json::to_string(sessions).map_err(|e| hdf5::Error::from(format!("sessions: {e}")))?;
    attr_str(file, "sessions", &text)
}

/// Keeps the first session and the latest ones, at most [`MAX_SESSIONS`] in all.
fn bound(sessions: &mut Vec<Session>) {
    if sessions.len() > MAX_SESSIONS {
        let drop = sessions.len() - MAX_SESSIONS;
        sessions.drain(1..1 + drop);
    }
}

/// A process starts writing `file`: `created` by it (with the header), or reopened to
/// resume. Records this process as the newest session.
pub fn begin(file: &hdf5::File, created: bool) -> hdf5::Result<()> {
    let me = Session::current();
    let mut sessions = if created {
        attr_str(file, "command_line", &me.command_line)?;
        attr_str(file, "host", &me.host)?;
        attr_str(file, "start_time", &me.start_time)?;
        attr_str(file, "source_revision", &me.source_revision)?;
        attr(file, "resumes", 0i64)?;
        Vec::new()
    } else {
        if file.attr("end_time").is_ok() {
            file.delete_attr("end_time")?;
        }
        let resumes = file
            .attr("resumes")
            .and_then(|a| a.read_scalar::<i64>())
            .unwrap_or(0);
        attr(file, "resumes", resumes + 1)?;
        read_sessions(file)
    };
    sessions.push(me);
    bound(&mut sessions);
    write_sessions(file, &sessions)
}

/// The process that wrote `file` ends the run cleanly with `outcome` ("complete" or
/// "interrupted"): its end time, in `end_time` and in its session.
pub fn end(file: &hdf5::File, outcome: &str) -> hdf5::Result<()> {
    let now = super::lock::utc_now();
    attr_str(file, "end_time", &now)?;
    let mut sessions = read_sessions(file);
    let pid = std::process::id();
    match sessions.last_mut() {
        Some(s) if s.pid == pid && s.end_time.is_none() => {
            s.end_time = Some(now);
            s.outcome = Some(outcome.to_string());
        }
        // A file begun by a vesica without provenance: this session is all there is.
        _ => {
            let mut me = Session::current();
            me.end_time = Some(now);
            me.outcome = Some(outcome.to_string());
            sessions.push(me);
            bound(&mut sessions);
        }
    }
    write_sessions(file, &sessions)
}

/// The provenance `file` records.
pub fn read(file: &hdf5::File) -> Provenance {
    let s = |name: &str| read_attr_str(file, name).ok();
    Provenance {
        command_line: s("command_line"),
        host: s("host"),
        start_time: s("start_time"),
        end_time: s("end_time"),
        source_revision: s("source_revision"),
        resumes: file.attr("resumes").and_then(|a| a.read_scalar()).ok(),
        sessions: read_sessions(file),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arguments_are_quoted_only_where_a_shell_needs_it() {
        assert_eq!(shell_quote("material.fvk=3500"), "material.fvk=3500");
        assert_eq!(shell_quote("/tmp/a b.h5"), "'/tmp/a b.h5'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(shell_quote("$HOME"), "'$HOME'");
    }

    #[test]
    fn sessions_keep_the_first_and_the_latest() {
        let mut v: Vec<Session> = (0..MAX_SESSIONS as u32 + 7)
            .map(|pid| Session {
                pid,
                ..Session::current()
            })
            .collect();
        bound(&mut v);
        assert_eq!(v.len(), MAX_SESSIONS);
        assert_eq!(v[0].pid, 0);
        assert_eq!(v[1].pid, 8);
        assert_eq!(v.last().unwrap().pid, MAX_SESSIONS as u32 + 6);
    }

    #[test]
    fn a_run_and_two_resumes_make_three_sessions() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.h5");
        let f = hdf5::File::create(&p).unwrap();
        begin(&f, true).unwrap();
        let first = read(&f);
        assert_eq!(first.resumes, Some(0));
        assert_eq!(first.sessions.len(), 1);
        assert_eq!(first.end_time, None);
        end(&f, "interrupted").unwrap();
        begin(&f, false).unwrap();
        // A resume clears the end time until it ends itself.
        assert_eq!(read(&f).end_time, None);
        end(&f, "complete").unwrap();
        begin(&f, false).unwrap();
        let r = read(&f);
        assert_eq!(r.resumes, Some(2));
        assert_eq!(r.sessions.len(), 3);
        let outcomes: Vec<Option<&str>> = r.sessions.iter().map(|s| s.outcome.as_deref()).collect();
        assert_eq!(outcomes, [Some("interrupted"), Some("complete"), None]);
        assert_eq!(r.command_line, Some(r.sessions[0].command_line.clone()));
        assert_eq!(
            r.start_time.as_deref(),
            Some(r.sessions[0].start_time.as_str())
        );
        assert!(r
            .sessions
            .iter()
            .all(|s| s.start_time.ends_with('Z') && s.start_time.len() == 20));
        assert_eq!(r.source_revision.as_deref(), Some(SOURCE_REVISION));
    }
}
