//! The library's rooms and what each may use (docs/architecture.md): every `crate::`
//! path in src/ names a room at or below its own in [`ROOMS`], and no two modules of a
//! room use each other round a circle. Read from the sources, so a change that imports
//! upward fails here, naming the file and the import.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Bottom to top, as docs/architecture.md lists them.
const ROOMS: [&str; 18] = [
    "console", "error", "os", "rng", "mesh", "state", "model", "sampler", "mc", "minimize",
    "analysis", "scene", "format", "export", "spec", "driver", "sweep", "commands",
];

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file below src/ (`format/writer/mod.rs` is
/// ["format", "writer"]).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut m: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    if m.last().is_some_and(|l| l == "mod") {
        m.pop();
    }
    m
}

/// The `crate::a::b` paths a file uses (comments left out), as [a, b].
fn uses(text: &str) -> Vec<Vec<String>> {
    let mut out = vec![];
    for line in text.lines() {
        let code = line.split("//").next().unwrap();
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let path: Vec<String> = rest
                .split("::")
                .take(2)
                .map(|s| {
                    s.chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect()
                })
                .filter(|s: &String| !s.is_empty())
                .collect();
            out.push(path);
        }
    }
    out
}

fn rank(room: &str) -> Option<usize> {
    ROOMS.iter().position(|r| *r == room)
}

#[test]
fn every_import_runs_down_and_no_room_has_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = vec![];
    sources(&src, &mut files);
    files.sort();
    let mut upward = vec![];
    // Within a room: module (its first two path parts) -> modules it uses.
    let mut inner: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut seen_rooms = BTreeSet::new();
    for f in &files {
        let m = module_of(&src, f);
        if m == ["lib"] || m == ["main"] {
            continue;
        }
        let room = m[0].clone();
        seen_rooms.insert(room.clone());
        let own = rank(&room).unwrap_or_else(|| {
            panic!(
                "{}: room `{room}` is not in ROOMS (docs/architecture.md)",
                f.display()
            )
        });
        let text = std::fs::read_to_string(f).unwrap();
        for u in uses(&text) {
            let Some(to) = rank(&u[0]) else { continue };
            if to > own {
                upward.push(format!(
                    "{}: uses crate::{} (above `{room}`)",
                    f.display(),
                    u.join("::")
                ));
            }
            if u[0] != room {
                continue;
            }
            // A module of the room: its first two parts when they name a file or a
            // folder (crate::format::reader), else the room's own mod.rs.
            let here = m.iter().take(2).cloned().collect::<Vec<_>>().join("/");
            let sub = u.join("/");
            let there = if u.len() == 2
                && (src.join(&sub).is_dir() || src.join(format!("{sub}.rs")).is_file())
            {
                sub
            } else {
                room.clone()
            };
            if there != here {
                inner.entry(here).or_default().insert(there);
            }
        }
    }
    assert!(
        upward.is_empty(),
        "imports running up:\n{}",
        upward.join("\n")
    );
    assert_eq!(
        seen_rooms.len(),
        ROOMS.len(),
        "a room of ROOMS has no source: {seen_rooms:?}"
    );
    // No circle among a room's modules: a depth-first search for a back edge.
    fn visit(
        m: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for n in g.get(m).into_iter().flatten() {
            match state.get(n.as_str()) {
                Some(1) => {
                    let i = stack.iter().position(|s| s == n).unwrap();
                    let mut c = stack[i..].to_vec();
                    c.push(n.clone());
                    return Some(c);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(n, g, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(m.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in inner.keys() {
        if !state.contains_key(m.as_str()) {
            let circle = visit(m, &inner, &mut state, &mut vec![]);
            assert!(
                circle.is_none(),
                "a circle of modules: {}",
                circle.unwrap().join(" -> ")
            );
        }
    }
}

#[test]
fn the_check_sees_an_import_running_up() {
    // The parser the test above relies on: an upward path is found, a comment is not.
    let u =
        uses("use crate::driver::run; // crate::commands::x\nlet a = crate::mesh::Mesh::new();");
    assert_eq!(
        u,
        [
            vec!["driver".to_string(), "run".into()],
            vec!["mesh".into(), "Mesh".into()]
        ]
    );
    assert!(rank("driver") > rank("mesh"));
}
