//! `vesica::io::export`: a small two-slot run made through the CLI, exported to VTK
//! (.vtp, .pvd) and PLY, then every written file read back with the parsers below
//! (written here, independent of the exporter) and compared with the HDF5 datasets
//! read with the hdf5 crate: coordinates bit for bit, triangles and their orientation,
//! types, defect flags, distances, frame steps. Then the refusals: bad files, bad
//! indices, existing outputs, unwritable places, and a failure midway leaving nothing.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::common::{run_ok, write_scene};
use vesica::io::export::{export, Format};

/// N = 132 (p = 3, q = 1), two types 0.9/0.1, two tempering slots, frames at
/// 0, 75, 150, 225, 300.
const SCENE: &str = r#"
seed = 5
[mesh]
p = 3
q = 1
[material]
[[material.types]]
name = "hard"
eps = 2.0
kappa = 0.2
fraction = 0.9
[[material.types]]
name = "soft"
eps = 2.0
kappa = 0.02
fraction = 0.1
[sampler]
kind = "tempering"
sweeps = 300
replicas = 2
t_min = 1e-4
t_max = 1e-3
exchange_every = 5
[output]
sample_every = 50
frame_every = 75
"#;

/// Runs the scene through the CLI into `dir/run.h5`.
/// HDF5 opens files without close-on-exec, so a run spawned by one test would inherit
/// (and keep locked) the files another test has open here: the tests run one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn make_run(dir: &Path) -> PathBuf {
    let scene = write_scene(dir, "scene.toml", SCENE);
    let out = dir.join("run.h5");
    run_ok(&[
        "run",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    out
}

// ---------------------------------------------------------------------------------
// What the HDF5 file holds (read whole, with the hdf5 crate)

struct Truth {
    n: usize,
    r: usize,
    triangles: Vec<i32>,
    defects: Vec<i32>,
    final_x: Vec<f64>,
    final_t: Vec<u8>,
    final_step: i64,
    frames_x: Vec<f64>,
    frames_t: Vec<u8>,
    steps: Vec<i64>,
}

/// One configuration as stored.
struct Conf {
    x: Vec<f64>,
    types: Vec<u8>,
    step: i64,
}

impl Truth {
    fn read(file: &Path) -> Truth {
        let f = hdf5::File::open(file).unwrap();
        let ds = |n: &str| f.dataset(n).unwrap();
        let shape = ds("final/positions").shape();
        let (r, n) = (shape[0], shape[1]);
        let t = Truth {
            n,
            r,
            triangles: ds("mesh/triangles").read_raw().unwrap(),
            defects: ds("mesh/defects").read_raw().unwrap(),
            final_x: ds("final/positions").read_raw().unwrap(),
            final_t: ds("final/types").read_raw().unwrap(),
            final_step: f
                .group("final")
                .unwrap()
                .attr("step")
                .unwrap()
                .read_scalar()
                .unwrap(),
            frames_x: ds("frames/positions").read_raw().unwrap(),
            frames_t: ds("frames/types").read_raw().unwrap(),
            steps: ds("frames/step").read_raw().unwrap(),
        };
        assert_eq!(t.triangles.len(), 3 * 260);
        assert_eq!(t.defects.len(), 12);
        assert_eq!(t.frames_x.len(), t.steps.len() * r * n * 3);
        t
    }

    fn k(&self) -> usize {
        self.steps.len()
    }

    fn final_conf(&self, slot: usize) -> Conf {
        let n = self.n;
        Conf {
            x: self.final_x[3 * n * slot..3 * n * (slot + 1)].to_vec(),
            types: self.final_t[n * slot..n * (slot + 1)].to_vec(),
            step: self.final_step,
        }
    }

    fn frame(&self, k: usize, slot: usize) -> Conf {
        let (n, r) = (self.n, self.r);
        let row = k * r + slot;
        Conf {
            x: self.frames_x[3 * n * row..3 * n * (row + 1)].to_vec(),
            types: self.frames_t[n * row..n * (row + 1)].to_vec(),
            step: self.steps[k],
        }
    }

    fn defect_flags(&self) -> Vec<i64> {
        let mut d = vec![0; self.n];
        for &v in &self.defects {
            d[v as usize] = 1;
        }
        d
    }
}

// ---------------------------------------------------------------------------------
// What a viewer file holds, as parsed below

struct Parsed {
    x: Vec<f64>,
    triangles: Vec<i64>,
    types: Vec<i64>,
    defect: Vec<i64>,
    distance: Vec<f64>,
    /// VTK: the TimeValue field.
    time: Option<f64>,
}

/// The parsed file against the stored configuration.
fn check(p: &Parsed, t: &Truth, c: &Conf, what: &str) {
    let n = t.n;
    assert_eq!(p.x.len(), 3 * n, "{what}: coordinates");
    for (i, (a, b)) in p.x.iter().zip(&c.x).enumerate() {
        assert_eq!(
            a.to_bits(),
            b.to_bits(),
            "{what}: coordinate {i} of vertex {}: {a:e} read back, {b:e} stored",
            i / 3
        );
    }
    assert_eq!(
        p.triangles.len(),
        t.triangles.len(),
        "{what}: number of triangles"
    );
    for (f, (a, b)) in p.triangles.chunks(3).zip(t.triangles.chunks(3)).enumerate() {
        let b: Vec<i64> = b.iter().map(|&v| v as i64).collect();
        assert_eq!(a, b, "{what}: triangle {f} (vertices and orientation)");
    }
    let types: Vec<i64> = c.types.iter().map(|&v| v as i64).collect();
    assert_eq!(p.types, types, "{what}: types");
    assert!(
        types.contains(&1) && types.contains(&0),
        "{what}: both types present"
    );
    assert_eq!(p.defect, t.defect_flags(), "{what}: defect flags");
    assert_eq!(p.defect.iter().sum::<i64>(), 12);
    // Distances from the centroid, recomputed here.
    let mut centroid = [0.0; 3];
    for v in c.x.chunks(3) {
        for k in 0..3 {
            centroid[k] += v[k] / n as f64;
        }
    }
    assert_eq!(p.distance.len(), n, "{what}: distances");
    for (i, v) in c.x.chunks(3).enumerate() {
        let d = ((v[0] - centroid[0]).powi(2)
            + (v[1] - centroid[1]).powi(2)
            + (v[2] - centroid[2]).powi(2))
        .sqrt();
        assert!(
            (p.distance[i] - d).abs() <= 1e-12 * d,
            "{what}: distance of vertex {i}: {} vs {d}",
            p.distance[i]
        );
    }
    // The orientation, geometrically: outward triangles enclose a positive volume.
    let at = |i: i64| &p.x[3 * i as usize..3 * i as usize + 3];
    let volume: f64 = p
        .triangles
        .chunks(3)
        .map(|f| {
            let (a, b, c) = (at(f[0]), at(f[1]), at(f[2]));
            a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0])
        })
        .sum::<f64>()
        / 6.0;
    assert!(
        volume > 0.0,
        "{what}: enclosed volume {volume} (inward triangles?)"
    );
    if let Some(time) = p.time {
        assert_eq!(time, c.step as f64, "{what}: TimeValue");
    }
}

// ---------------------------------------------------------------------------------
// A small XML reader: elements, attributes, text (enough for .vtp and .pvd)

#[derive(Debug, Default)]
struct Node {
    name: String,
    attrs: Vec<(String, String)>,
    text: String,
    children: Vec<Node>,
}

impl Node {
    fn attr(&self, name: &str) -> &str {
        let found: Vec<&String> = self
            .attrs
            .iter()
            .filter(|(k, _)| k == name)
            .map(|(_, v)| v)
            .collect();
        assert_eq!(found.len(), 1, "<{}>: attribute {name}", self.name);
        found[0]
    }

    fn all(&self, name: &str) -> Vec<&Node> {
        self.children.iter().filter(|c| c.name == name).collect()
    }

    fn one(&self, name: &str) -> &Node {
        let c = self.all(name);
        assert_eq!(c.len(), 1, "<{}>: children <{name}>", self.name);
        c[0]
    }

    /// The child DataArray called `name`.
    fn array(&self, name: &str) -> &Node {
        let c: Vec<&Node> = self
            .all("DataArray")
            .into_iter()
            .filter(|a| a.attr("Name") == name)
            .collect();
        assert_eq!(c.len(), 1, "<{}>: DataArray {name}", self.name);
        assert_eq!(c[0].attr("format"), "ascii");
        c[0]
    }

    fn numbers<T: std::str::FromStr>(&self) -> Vec<T>
    where
        T::Err: std::fmt::Debug,
    {
        self.text
            .split_whitespace()
            .map(|s| s.parse().unwrap_or_else(|e| panic!("{s:?}: {e:?}")))
            .collect()
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

fn parse_tag(inner: &str) -> Node {
    let inner = inner.trim();
    let end = inner.find(char::is_whitespace).unwrap_or(inner.len());
    let mut node = Node {
        name: inner[..end].to_string(),
        ..Default::default()
    };
    let mut rest = inner[end..].trim_start();
    while !rest.is_empty() {
        let eq = rest.find('=').expect("attribute without =");
        let key = rest[..eq].trim().to_string();
        let after = rest[eq + 1..].trim_start();
        let body = after.strip_prefix('"').expect("attribute value not quoted");
        let close = body.find('"').expect("unterminated attribute value");
        assert!(!body[..close].contains('<'), "raw < in an attribute");
        node.attrs.push((key, unescape(&body[..close])));
        rest = body[close + 1..].trim_start();
    }
    node
}

/// The root element of an XML document; panics unless it is well formed.
fn parse_xml(src: &str) -> Node {
    let mut rest = src;
    let mut stack = vec![Node::default()];
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("<?") {
            rest = &r[r.find("?>").expect("unterminated <?") + 2..];
        } else if let Some(r) = rest.strip_prefix("<!--") {
            let e = r.find("-->").expect("unterminated comment");
            assert!(!r[..e].contains("--"), "-- inside a comment");
            rest = &r[e + 3..];
        } else if let Some(r) = rest.strip_prefix("</") {
            let e = r.find('>').unwrap();
            let node = stack.pop().unwrap();
            assert_eq!(node.name, r[..e].trim(), "mismatched closing tag");
            stack
                .last_mut()
                .expect("closing tag at the top")
                .children
                .push(node);
            rest = &r[e + 1..];
        } else if let Some(r) = rest.strip_prefix('<') {
            let e = r.find('>').unwrap();
            let (inner, closed) = match r[..e].strip_suffix('/') {
                Some(i) => (i, true),
                None => (&r[..e], false),
            };
            let node = parse_tag(inner);
            if closed {
                stack.last_mut().unwrap().children.push(node);
            } else {
                stack.push(node);
            }
            rest = &r[e + 1..];
        } else {
            let e = rest.find('<').unwrap_or(rest.len());
            assert!(!rest[..e].contains('&'), "entity in text");
            stack.last_mut().unwrap().text.push_str(&rest[..e]);
            rest = &rest[e..];
        }
    }
    assert_eq!(
        stack.len(),
        1,
        "unclosed element <{}>",
        stack.last().unwrap().name
    );
    let mut doc = stack.pop().unwrap();
    assert!(doc.text.trim().is_empty(), "text outside the root element");
    assert_eq!(doc.children.len(), 1, "one root element");
    doc.children.pop().unwrap()
}

fn read_vtp(file: &Path) -> Parsed {
    read_vtk_xml(file, false)
}

fn read_vtu(file: &Path) -> Parsed {
    read_vtk_xml(file, true)
}

/// XML PolyData or (`unstructured`) UnstructuredGrid with triangle cells.
fn read_vtk_xml(file: &Path, unstructured: bool) -> Parsed {
    let text = std::fs::read_to_string(file).unwrap();
    let root = parse_xml(&text);
    assert_eq!(root.name, "VTKFile");
    let kind = if unstructured {
        "UnstructuredGrid"
    } else {
        "PolyData"
    };
    assert_eq!(root.attr("type"), kind);
    let poly = root.one(kind);
    let piece = poly.one("Piece");
    let n: usize = piece.attr("NumberOfPoints").parse().unwrap();
    let f: usize = if unstructured {
        piece.attr("NumberOfCells").parse().unwrap()
    } else {
        for k in ["NumberOfVerts", "NumberOfLines", "NumberOfStrips"] {
            assert_eq!(piece.attr(k), "0");
        }
        piece.attr("NumberOfPolys").parse().unwrap()
    };
    let points = piece.one("Points").one("DataArray");
    assert_eq!(points.attr("NumberOfComponents"), "3");
    assert_eq!(points.attr("type"), "Float64");
    let x: Vec<f64> = points.numbers();
    assert_eq!(x.len(), 3 * n, "{}: Points", file.display());
    let polys = piece.one(if unstructured { "Cells" } else { "Polys" });
    let connectivity: Vec<i64> = polys.array("connectivity").numbers();
    let offsets: Vec<i64> = polys.array("offsets").numbers();
    if unstructured {
        let types: Vec<i64> = polys.array("types").numbers();
        assert_eq!(types, vec![5; f], "every cell a VTK_TRIANGLE (5)");
    }
    assert_eq!(offsets.len(), f);
    assert_eq!(connectivity.len() as i64, *offsets.last().unwrap());
    for (i, o) in offsets.iter().enumerate() {
        assert_eq!(*o, 3 * (i as i64 + 1), "every cell a triangle");
    }
    let pd = piece.one("PointData");
    let int_array = |name: &str| -> Vec<i64> {
        let a = pd.array(name);
        assert!(a.attr("type").starts_with("Int") || a.attr("type").starts_with("UInt"));
        let v: Vec<i64> = a.numbers();
        assert_eq!(v.len(), n, "PointData {name}");
        v
    };
    let types = int_array("type");
    let defect = int_array("defect");
    let distance: Vec<f64> = pd.array("distance").numbers();
    let time = poly.all("FieldData").first().map(|fd| {
        let a = fd.array("TimeValue");
        let v: Vec<f64> = a.numbers();
        assert_eq!(v.len(), 1);
        v[0]
    });
    Parsed {
        x,
        triangles: connectivity,
        types,
        defect,
        distance,
        time,
    }
}

// ---------------------------------------------------------------------------------
// A small legacy VTK reader (ASCII, UNSTRUCTURED_GRID of triangles, POINT_DATA scalars)

fn read_legacy_vtk(file: &Path) -> Parsed {
    let text = std::fs::read_to_string(file).unwrap();
    let mut lines = text.lines();
    let version = lines.next().unwrap();
    assert!(
        version.starts_with("# vtk DataFile Version "),
        "{version:?}"
    );
    let header = lines.next().unwrap();
    assert!(header.len() <= 256, "header line of {} bytes", header.len());
    assert_eq!(lines.next(), Some("ASCII"));
    assert_eq!(lines.next(), Some("DATASET UNSTRUCTURED_GRID"));
    let mut tok = lines.flat_map(|l| l.split_whitespace());
    let mut next = || tok.next().expect("file ends early").to_string();
    let word = |want: &str, next: &mut dyn FnMut() -> String| {
        let w = next();
        assert_eq!(w, want);
    };
    word("POINTS", &mut next);
    let n: usize = next().parse().unwrap();
    assert_eq!(next(), "double");
    let x: Vec<f64> = (0..3 * n).map(|_| next().parse().unwrap()).collect();
    word("CELLS", &mut next);
    let f: usize = next().parse().unwrap();
    let size: usize = next().parse().unwrap();
    assert_eq!(size, 4 * f);
    let mut triangles = Vec::with_capacity(3 * f);
    for _ in 0..f {
        assert_eq!(next(), "3", "every cell a triangle");
        for _ in 0..3 {
            triangles.push(next().parse::<i64>().unwrap());
        }
    }
    word("CELL_TYPES", &mut next);
    assert_eq!(next().parse::<usize>().unwrap(), f);
    for _ in 0..f {
        assert_eq!(next(), "5", "VTK_TRIANGLE");
    }
    word("POINT_DATA", &mut next);
    assert_eq!(next().parse::<usize>().unwrap(), n);
    let scalars = |name: &str, ty: &str, next: &mut dyn FnMut() -> String| -> Vec<String> {
        assert_eq!(next(), "SCALARS");
        assert_eq!(next(), name);
        assert_eq!(next(), ty);
        assert_eq!(next(), "1");
        assert_eq!(next(), "LOOKUP_TABLE");
        assert_eq!(next(), "default");
        (0..n).map(|_| next()).collect()
    };
    let types = scalars("type", "int", &mut next);
    let defect = scalars("defect", "int", &mut next);
    let distance = scalars("distance", "double", &mut next);
    assert!(tok.next().is_none(), "data after POINT_DATA");
    Parsed {
        x,
        triangles,
        types: types.iter().map(|s| s.parse().unwrap()).collect(),
        defect: defect.iter().map(|s| s.parse().unwrap()).collect(),
        distance: distance.iter().map(|s| s.parse().unwrap()).collect(),
        time: None,
    }
}

// ---------------------------------------------------------------------------------
// A small PLY reader (ASCII 1.0)

#[derive(Debug)]
enum Prop {
    Scalar(String, String),
    List(String, String, String),
}

struct Element {
    name: String,
    props: Vec<Prop>,
    /// One row of tokens per item; a list contributes its count and its entries.
    rows: Vec<Vec<String>>,
}

fn parse_ply(text: &str) -> Vec<Element> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("ply"));
    assert_eq!(lines.next(), Some("format ascii 1.0"));
    let mut elements: Vec<(String, usize, Vec<Prop>)> = Vec::new();
    for line in lines.by_ref() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["end_header"] => break,
            ["comment", ..] | ["obj_info", ..] => {}
            ["element", name, count] => {
                elements.push((name.to_string(), count.parse().unwrap(), Vec::new()))
            }
            ["property", "list", ct, it, name] => elements.last_mut().unwrap().2.push(Prop::List(
                name.to_string(),
                ct.to_string(),
                it.to_string(),
            )),
            ["property", ty, name] => elements
                .last_mut()
                .unwrap()
                .2
                .push(Prop::Scalar(name.to_string(), ty.to_string())),
            _ => panic!("bad header line {line:?}"),
        }
    }
    let mut out = Vec::new();
    for (name, count, props) in elements {
        let mut rows = Vec::with_capacity(count);
        for _ in 0..count {
            let line = lines
                .next()
                .unwrap_or_else(|| panic!("{name}: too few lines"));
            let tok: Vec<String> = line.split_whitespace().map(String::from).collect();
            let mut i = 0;
            for p in &props {
                match p {
                    Prop::Scalar(..) => i += 1,
                    Prop::List(..) => i += 1 + tok[i].parse::<usize>().unwrap(),
                }
            }
            assert_eq!(i, tok.len(), "{name}: tokens on line {line:?}");
            rows.push(tok);
        }
        out.push(Element { name, props, rows });
    }
    assert!(
        lines.all(|l| l.trim().is_empty()),
        "data after the last element"
    );
    out
}

fn read_ply(file: &Path) -> Parsed {
    let text = std::fs::read_to_string(file).unwrap();
    let el = parse_ply(&text);
    assert_eq!(el.len(), 2);
    let (v, f) = (&el[0], &el[1]);
    assert_eq!(v.name, "vertex");
    assert_eq!(f.name, "face");
    let names: Vec<(&str, &str)> = v
        .props
        .iter()
        .map(|p| match p {
            Prop::Scalar(n, t) => (n.as_str(), t.as_str()),
            Prop::List(..) => panic!("list property on vertices"),
        })
        .collect();
    let col = |name: &str, ty: &str| -> usize {
        let i = names.iter().position(|(n, _)| *n == name).unwrap();
        assert_eq!(names[i].1, ty, "property {name}");
        i
    };
    let (cx, cy, cz) = (col("x", "double"), col("y", "double"), col("z", "double"));
    let (ct, cd, cr) = (
        col("type", "uchar"),
        col("defect", "uchar"),
        col("distance", "double"),
    );
    // Vertex colours, right after x y z (where MeshLab and ParaView look for them).
    let rgb = [
        col("red", "uchar"),
        col("green", "uchar"),
        col("blue", "uchar"),
    ];
    assert_eq!(rgb, [3, 4, 5], "red green blue follow x y z");
    let mut x = Vec::new();
    let (mut types, mut defect, mut distance) = (Vec::new(), Vec::new(), Vec::new());
    let mut colours = std::collections::BTreeSet::new();
    for row in &v.rows {
        for c in [cx, cy, cz] {
            x.push(row[c].parse::<f64>().unwrap());
        }
        let (t, d) = (
            row[ct].parse::<u8>().unwrap(),
            row[cd].parse::<u8>().unwrap(),
        );
        types.push(t as i64);
        defect.push(d as i64);
        distance.push(row[cr].parse::<f64>().unwrap());
        let colour: Vec<u8> = rgb.iter().map(|&c| row[c].parse().unwrap()).collect();
        // Defects red, type 0 blue-grey, other types yellow.
        let want = match (d, t) {
            (1, _) => [220, 30, 30],
            (_, 0) => [153, 168, 194],
            _ => [250, 209, 46],
        };
        assert_eq!(colour, want, "colour of a vertex of type {t}, defect {d}");
        colours.insert(colour);
    }
    assert_eq!(colours.len(), 3, "all three colours used: {colours:?}");
    assert_eq!(f.props.len(), 1);
    match &f.props[0] {
        Prop::List(name, ct, it) => {
            assert_eq!(
                (name.as_str(), ct.as_str(), it.as_str()),
                ("vertex_indices", "uchar", "int")
            )
        }
        p => panic!("face property {p:?}"),
    }
    let mut triangles = Vec::new();
    for row in &f.rows {
        assert_eq!(row[0], "3", "every face a triangle");
        triangles.extend(row[1..].iter().map(|s| s.parse::<i32>().unwrap() as i64));
    }
    Parsed {
        x,
        triangles,
        types,
        defect,
        distance,
        time: None,
    }
}

// ---------------------------------------------------------------------------------
// Optional outside readers: python3's XML parser, meshio (checked when present)

fn python_has(module: &str) -> bool {
    crate::common::command("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Every file parses with python's xml.etree (skipped with a notice without python3).
fn python_xml_check(files: &[PathBuf]) {
    if !python_has("xml.etree.ElementTree") {
        println!("notice: python3 not available: skipped the xml.etree check");
        return;
    }
    let out = crate::common::command("python3")
        .args([
            "-c",
            "import sys, xml.etree.ElementTree as ET\nfor p in sys.argv[1:]: ET.parse(p)",
        ])
        .args(files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "xml.etree: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// meshio's reading of an exported file (PLY, .vtu, legacy .vtk) against the stored
/// configuration: points bit for bit, triangles, type and defect point data (skipped
/// with a notice when meshio is not installed).
fn meshio_check(file: &Path, t: &Truth, c: &Conf) {
    if !python_has("meshio") {
        println!(
            "notice: python3 meshio not available: skipped the meshio check of {}",
            file.display()
        );
        return;
    }
    let script = "import sys, json, meshio\n\
        m = meshio.read(sys.argv[1])\n\
        print(json.dumps({'points': m.points.tolist(), \
        'triangles': m.cells_dict['triangle'].tolist(), \
        'data': {k: v.ravel().tolist() for k, v in m.point_data.items()}}))";
    let out = crate::common::command("python3")
        .args(["-c", script])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "meshio: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points: Vec<f64> = v["points"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect();
    assert_eq!(points, c.x, "meshio: points");
    let tri: Vec<i64> = v["triangles"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|x| x.as_i64().unwrap()))
        .collect();
    let stored: Vec<i64> = t.triangles.iter().map(|&v| v as i64).collect();
    assert_eq!(tri, stored, "meshio: triangles");
    let types: Vec<i64> = v["data"]["type"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as i64)
        .collect();
    let want: Vec<i64> = c.types.iter().map(|&v| v as i64).collect();
    assert_eq!(types, want, "meshio: type");
    let defect: Vec<i64> = v["data"]["defect"]
        .as_array()
        .unwrap_or_else(|| panic!("meshio: no defect point data in {}", file.display()))
        .iter()
        .map(|x| x.as_f64().unwrap() as i64)
        .collect();
    assert_eq!(defect, t.defect_flags(), "meshio: defect");
    println!("meshio read {} and agrees", file.display());
}

// ---------------------------------------------------------------------------------
// Helpers

fn files_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// The error, checked to be one line naming `file`.
fn refused(r: Result<Vec<PathBuf>, vesica::scene::InputError>, file: &Path, says: &str) -> String {
    let msg = match r {
        Ok(files) => panic!("expected a refusal ({says}), wrote {files:?}"),
        Err(e) => e.to_string(),
    };
    assert!(!msg.contains('\n'), "one line: {msg:?}");
    assert!(
        msg.starts_with(&format!("{}: ", file.display())),
        "names {}: {msg}",
        file.display()
    );
    assert!(msg.contains(says), "says {says:?}: {msg}");
    println!("refused: {msg}");
    msg
}

fn copy_run(h5: &Path, dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::copy(h5, &p).unwrap();
    p
}

// ---------------------------------------------------------------------------------
// Tests

#[test]
fn vtk_final_state_of_each_slot_reads_back_exactly() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    assert_eq!(t.r, 2);
    for slot in 0..t.r {
        let out = dir.path().join(format!("final{slot}.vtp"));
        let written = export(&h5, Format::Vtk, &out, slot, None, false, false).unwrap();
        assert_eq!(written, vec![out.clone()]);
        let p = read_vtp(&out);
        assert_eq!(p.time, Some(300.0));
        check(&p, &t, &t.final_conf(slot), &format!("final slot {slot}"));
        python_xml_check(&written);
    }
    // The two slots really differ (the check above is not vacuous about the slot).
    assert_ne!(t.final_conf(0).x, t.final_conf(1).x);
    // Without an extension, .vtp is added.
    let bare = dir.path().join("shape");
    let written = export(&h5, Format::Vtk, &bare, 0, None, false, false).unwrap();
    assert_eq!(written, vec![dir.path().join("shape.vtp")]);
    check(&read_vtp(&written[0]), &t, &t.final_conf(0), "shape.vtp");
}

#[test]
fn vtk_single_frames_by_positive_and_negative_index() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let k = t.k() as i64;
    assert_eq!(t.steps, vec![0, 75, 150, 225, 300]);
    for (f, index, slot) in [(1i64, 1usize, 0usize), (-1, 4, 1), (-k, 0, 0), (0, 0, 1)] {
        let out = dir.path().join(format!("frame_{f}_{slot}.vtp"));
        export(&h5, Format::Vtk, &out, slot, Some(f), false, false).unwrap();
        let p = read_vtp(&out);
        assert_eq!(p.time, Some(t.steps[index] as f64));
        check(
            &p,
            &t,
            &t.frame(index, slot),
            &format!("frame {f} slot {slot}"),
        );
    }
    // Frame 0 is the starting sphere, not the final state.
    assert_ne!(t.frame(0, 0).x, t.final_conf(0).x);
}

#[test]
fn vtk_all_frames_is_a_pvd_series_with_the_steps_as_timesteps() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let outdir = dir.path().join("series");
    std::fs::create_dir(&outdir).unwrap();
    for (slot, out) in [(0usize, outdir.join("traj.pvd")), (1, outdir.join("hot"))] {
        let written = export(&h5, Format::Vtk, &out, slot, None, true, false).unwrap();
        let stem = if slot == 0 { "traj" } else { "hot" };
        let mut expect: Vec<PathBuf> = (0..t.k())
            .map(|k| outdir.join(format!("{stem}_{k:04}.vtp")))
            .collect();
        let pvd = outdir.join(format!("{stem}.pvd"));
        expect.push(pvd.clone());
        assert_eq!(written, expect);
        python_xml_check(&written);

        let root = parse_xml(&std::fs::read_to_string(&pvd).unwrap());
        assert_eq!(root.name, "VTKFile");
        assert_eq!(root.attr("type"), "Collection");
        let sets = root.one("Collection").all("DataSet");
        assert_eq!(sets.len(), t.k(), "every frame listed");
        for (k, ds) in sets.iter().enumerate() {
            assert_eq!(
                ds.attr("timestep").parse::<f64>().unwrap(),
                t.steps[k] as f64
            );
            assert_eq!(ds.attr("part"), "0");
            let file = ds.attr("file");
            assert_eq!(file, format!("{stem}_{k:04}.vtp"));
            let p = read_vtp(&outdir.join(file));
            check(&p, &t, &t.frame(k, slot), &format!("{file} slot {slot}"));
        }
    }
    // Nothing else was left there (no temporaries).
    let names = files_in(&outdir);
    assert_eq!(names.len(), 2 * (t.k() + 1), "{names:?}");
}

#[test]
fn ply_final_frames_and_series_read_back_exactly() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let out = dir.path().join("final.ply");
    assert_eq!(
        export(&h5, Format::Ply, &out, 1, None, false, false).unwrap(),
        vec![out.clone()]
    );
    check(&read_ply(&out), &t, &t.final_conf(1), "final.ply slot 1");
    meshio_check(&out, &t, &t.final_conf(1));

    let out = dir.path().join("f2.ply");
    export(&h5, Format::Ply, &out, 0, Some(-3), false, false).unwrap();
    check(&read_ply(&out), &t, &t.frame(2, 0), "f2.ply");

    let outdir = dir.path().join("series");
    std::fs::create_dir(&outdir).unwrap();
    let written = export(
        &h5,
        Format::Ply,
        &outdir.join("traj.ply"),
        0,
        None,
        true,
        false,
    )
    .unwrap();
    let expect: Vec<PathBuf> = (0..t.k())
        .map(|k| outdir.join(format!("traj_{k:04}.ply")))
        .collect();
    assert_eq!(written, expect);
    for (k, file) in written.iter().enumerate() {
        check(
            &read_ply(file),
            &t,
            &t.frame(k, 0),
            &file.display().to_string(),
        );
    }
    assert_eq!(files_in(&outdir).len(), t.k(), "only the frames");
}

#[test]
fn bad_files_and_bad_indices_are_one_line_refusals_that_write_nothing() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let outdir = dir.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    let out = outdir.join("x.vtp");
    let e = |h5: &Path, f: Format, o: &Path, slot, frame, all| {
        export(h5, f, o, slot, frame, all, false)
    };

    let missing = dir.path().join("nope.h5");
    refused(
        e(&missing, Format::Vtk, &out, 0, None, false),
        &missing,
        "cannot read",
    );
    let junk = dir.path().join("junk.h5");
    std::fs::write(&junk, "not hdf5\n").unwrap();
    refused(
        e(&junk, Format::Ply, &out, 0, None, false),
        &junk,
        "cannot open as HDF5",
    );
    let other = dir.path().join("other.h5");
    hdf5::File::create(&other)
        .unwrap()
        .create_group("mesh")
        .unwrap();
    refused(
        e(&other, Format::Vtk, &out, 0, None, false),
        &other,
        "not a vesica file",
    );
    let other2 = dir.path().join("other2.h5");
    {
        let f = hdf5::File::create(&other2).unwrap();
        vesica::io::h5::attr_str(&f, "format", "something-else").unwrap();
    }
    refused(
        e(&other2, Format::Vtk, &out, 0, None, false),
        &other2,
        "not a vesica file",
    );

    refused(
        e(&h5, Format::Vtk, &out, 2, None, false),
        &h5,
        "no slot 2: the file has 2 slot(s)",
    );
    refused(
        e(&h5, Format::Ply, &out, 5, Some(0), false),
        &h5,
        "no slot 5",
    );
    refused(e(&h5, Format::Vtk, &out, 9, None, true), &h5, "no slot 9");
    refused(
        e(&h5, Format::Vtk, &out, 0, Some(5), false),
        &h5,
        "no frame 5: the file stores 5 frame(s)",
    );
    refused(
        e(&h5, Format::Vtk, &out, 0, Some(-6), false),
        &h5,
        "no frame -6",
    );
    refused(
        e(&h5, Format::Vtk, &out, 0, Some(1), true),
        &h5,
        "exclude each other",
    );

    // Output names.
    let vtk = outdir.join("x.obj");
    refused(
        e(&h5, Format::Vtk, &vtk, 0, None, false),
        &vtk,
        "name the output NAME.vtp",
    );
    refused(
        e(&h5, Format::Vtk, &vtk, 0, None, true),
        &vtk,
        "name the output NAME.pvd",
    );
    let x = outdir.join("x.vtp");
    refused(
        e(&h5, Format::Xdmf, &x, 0, None, false),
        &x,
        "name the output NAME.xdmf",
    );
    refused(
        e(&h5, Format::Xdmf, &outdir.join("x.xdmf"), 0, Some(0), false),
        &h5,
        "drop --frame",
    );
    let txt = outdir.join("x.txt");
    refused(e(&h5, Format::Ply, &txt, 0, None, false), &txt, "NAME.ply");
    let nowhere = dir.path().join("no_such_dir").join("x.vtp");
    refused(
        e(&h5, Format::Vtk, &nowhere, 0, None, false),
        &nowhere,
        "cannot write",
    );
    let nowhere_series = dir.path().join("no_such_dir").join("t.pvd");
    let first = dir.path().join("no_such_dir").join("t_0000.vtp");
    refused(
        e(&h5, Format::Vtk, &nowhere_series, 0, None, true),
        &first,
        "cannot write",
    );
    let a_dir = outdir.join("d.ply");
    std::fs::create_dir(&a_dir).unwrap();
    refused(
        export(&h5, Format::Ply, &a_dir, 0, None, false, true),
        &a_dir,
        "is a directory",
    );
    std::fs::remove_dir(&a_dir).unwrap();

    // A run that is not complete has no final state, but its frames export.
    let running = copy_run(&h5, dir.path(), "running.h5");
    {
        let f = hdf5::File::open_rw(&running).unwrap();
        vesica::io::h5::attr_str(&f, "status", "running").unwrap();
    }
    refused(
        e(&running, Format::Vtk, &out, 0, None, false),
        &running,
        "not complete",
    );
    // No frames stored.
    let empty = copy_run(&h5, dir.path(), "empty.h5");
    {
        let f = hdf5::File::open_rw(&empty).unwrap();
        f.dataset("frames/positions")
            .unwrap()
            .resize([0, 2, 132, 3])
            .unwrap();
        f.dataset("frames/types")
            .unwrap()
            .resize([0, 2, 132])
            .unwrap();
        f.dataset("frames/step").unwrap().resize([0]).unwrap();
    }
    refused(
        e(&empty, Format::Vtk, &out, 0, Some(0), false),
        &empty,
        "no frames stored",
    );
    refused(
        e(&empty, Format::Ply, &out, 0, None, true),
        &empty,
        "no frames stored",
    );

    assert!(files_in(&outdir).is_empty(), "{:?}", files_in(&outdir));
    assert!(!dir.path().join("no_such_dir").exists());

    let t = Truth::read(&h5);
    let last = outdir.join("last.ply");
    export(&running, Format::Ply, &last, 1, Some(-1), false, false).unwrap();
    check(
        &read_ply(&last),
        &t,
        &t.frame(4, 1),
        "last frame of an incomplete run",
    );
}

#[test]
fn existing_outputs_are_refused_without_force_and_replaced_with_it() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let out = dir.path().join("a.vtp");
    export(&h5, Format::Vtk, &out, 0, None, false, false).unwrap();
    let before = std::fs::read(&out).unwrap();
    refused(
        export(&h5, Format::Vtk, &out, 1, None, false, false),
        &out,
        "already exists",
    );
    assert_eq!(std::fs::read(&out).unwrap(), before, "untouched");
    export(&h5, Format::Vtk, &out, 1, None, false, true).unwrap();
    check(
        &read_vtp(&out),
        &t,
        &t.final_conf(1),
        "a.vtp replaced by slot 1",
    );

    // A series: one existing frame file blocks the whole export.
    let sd = dir.path().join("series");
    std::fs::create_dir(&sd).unwrap();
    let blocker = sd.join("traj_0002.vtp");
    std::fs::write(&blocker, "keep me").unwrap();
    refused(
        export(&h5, Format::Vtk, &sd.join("traj.pvd"), 0, None, true, false),
        &blocker,
        "already exists",
    );
    assert_eq!(files_in(&sd), BTreeSet::from(["traj_0002.vtp".to_string()]));
    assert_eq!(std::fs::read_to_string(&blocker).unwrap(), "keep me");
    // An existing collection file blocks it too.
    std::fs::remove_file(&blocker).unwrap();
    let pvd = sd.join("traj.pvd");
    std::fs::write(&pvd, "old").unwrap();
    refused(
        export(&h5, Format::Vtk, &sd.join("traj"), 0, None, true, false),
        &pvd,
        "already exists",
    );
    assert_eq!(files_in(&sd).len(), 1);
    std::fs::write(&blocker, "keep me").unwrap();
    let written = export(&h5, Format::Vtk, &pvd, 0, None, true, true).unwrap();
    assert_eq!(written.len(), t.k() + 1);
    check(
        &read_vtp(&blocker),
        &t,
        &t.frame(2, 0),
        "traj_0002.vtp replaced",
    );
    assert_eq!(files_in(&sd).len(), t.k() + 1);
}

#[test]
fn a_failure_midway_through_a_series_leaves_no_file() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    // Frame 3 of slot 0 gets a NaN at vertex 5: frames 0..2 are written first.
    let bad = copy_run(&h5, dir.path(), "nan.h5");
    {
        let f = hdf5::File::open_rw(&bad).unwrap();
        let ds = f.dataset("frames/positions").unwrap();
        let mut x: Vec<f64> = ds.read_raw().unwrap();
        x[((3 * 2) * 132 + 5) * 3 + 1] = f64::NAN;
        ds.write_raw(&x).unwrap();
    }
    for format in [Format::Vtk, Format::Ply] {
        let sd = dir.path().join(format!("{format:?}"));
        std::fs::create_dir(&sd).unwrap();
        let msg = refused(
            export(&bad, format, &sd.join("traj"), 0, None, true, false),
            &bad,
            "frame 3 (step 225) of slot 0: vertex 5 has a non-finite coordinate",
        );
        assert!(files_in(&sd).is_empty(), "{msg}: left {:?}", files_in(&sd));
        // The same frame alone is refused; slot 1 is intact and exports.
        refused(
            export(&bad, format, &sd.join("one"), 0, Some(3), false, false),
            &bad,
            "non-finite",
        );
        assert!(files_in(&sd).is_empty());
        let ok = export(&bad, format, &sd.join("traj"), 1, None, true, false).unwrap();
        assert_eq!(files_in(&sd).len(), ok.len());
    }
}

#[test]
fn vtu_and_legacy_vtk_read_back_exactly_and_meshio_reads_them() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let vtu = dir.path().join("shape.vtu");
    assert_eq!(
        export(&h5, Format::Vtk, &vtu, 1, None, false, false).unwrap(),
        vec![vtu.clone()]
    );
    let p = read_vtu(&vtu);
    assert_eq!(p.time, Some(300.0));
    check(&p, &t, &t.final_conf(1), "shape.vtu");
    python_xml_check(std::slice::from_ref(&vtu));
    meshio_check(&vtu, &t, &t.final_conf(1));

    let vtk = dir.path().join("shape.vtk");
    export(&h5, Format::Vtk, &vtk, 0, Some(2), false, false).unwrap();
    check(&read_legacy_vtk(&vtk), &t, &t.frame(2, 0), "shape.vtk");
    let header = std::fs::read_to_string(&vtk).unwrap();
    assert!(
        header.lines().nth(1).unwrap().contains("step 150"),
        "the step is in the header line"
    );
    meshio_check(&vtk, &t, &t.frame(2, 0));

    // Series: .vtu frames with a .pvd collection; legacy frames without one.
    let outdir = dir.path().join("series");
    std::fs::create_dir(&outdir).unwrap();
    let written = export(
        &h5,
        Format::Vtk,
        &outdir.join("u.vtu"),
        1,
        None,
        true,
        false,
    )
    .unwrap();
    assert_eq!(written.len(), t.k() + 1);
    assert_eq!(written[t.k()], outdir.join("u.pvd"));
    let root = parse_xml(&std::fs::read_to_string(&written[t.k()]).unwrap());
    for (k, ds) in root.one("Collection").all("DataSet").iter().enumerate() {
        assert_eq!(ds.attr("file"), format!("u_{k:04}.vtu"));
        check(
            &read_vtu(&outdir.join(ds.attr("file"))),
            &t,
            &t.frame(k, 1),
            "u series",
        );
    }
    let written = export(
        &h5,
        Format::Vtk,
        &outdir.join("l.vtk"),
        0,
        None,
        true,
        false,
    )
    .unwrap();
    let expect: Vec<PathBuf> = (0..t.k())
        .map(|k| outdir.join(format!("l_{k:04}.vtk")))
        .collect();
    assert_eq!(written, expect, "legacy frames, no collection");
    for (k, f) in written.iter().enumerate() {
        check(&read_legacy_vtk(f), &t, &t.frame(k, 0), "l series");
    }
    meshio_check(&written[t.k() - 1], &t, &t.frame(t.k() - 1, 0));
}

// ---------------------------------------------------------------------------------
// XDMF

/// An HDF reference of the description: file, dataset, dims, Xdmf number type.
#[derive(Debug)]
struct HdfRef {
    file: String,
    path: String,
    dims: Vec<usize>,
    number: String,
    precision: String,
}

fn numbers_usize(s: &str) -> Vec<usize> {
    s.split_whitespace().map(|x| x.parse().unwrap()).collect()
}

fn hdf_ref(item: &Node) -> HdfRef {
    assert_eq!(item.name, "DataItem");
    assert_eq!(item.attr("Format"), "HDF");
    let text = item.text.trim();
    let (file, path) = text.split_once(":/").expect("FILE:/PATH");
    HdfRef {
        file: file.to_string(),
        path: path.to_string(),
        dims: numbers_usize(item.attr("Dimensions")),
        number: item.attr("NumberType").to_string(),
        precision: item.attr("Precision").to_string(),
    }
}

/// The values an XDMF data item (a plain HDF item or a HyperSlab of one) stands for,
/// read with the hdf5 crate after checking that the dataset exists with the named
/// dims and type and that the selection lies inside it.
fn resolve_f64(f: &hdf5::File, item: &Node, h5_name: &str) -> (Vec<usize>, Vec<f64>) {
    let (r, start, count) = slab_of(item);
    check_ref(f, &r, h5_name);
    let ds = f.dataset(&r.path).unwrap();
    let a: ndarray::ArrayD<f64> = ds.read_dyn().unwrap();
    let v = select(&a, &start, &count);
    (count, v)
}

fn resolve_u8(f: &hdf5::File, item: &Node, h5_name: &str) -> (Vec<usize>, Vec<u8>) {
    let (r, start, count) = slab_of(item);
    check_ref(f, &r, h5_name);
    let a: ndarray::ArrayD<u8> = f.dataset(&r.path).unwrap().read_dyn().unwrap();
    (count.clone(), select(&a, &start, &count))
}

/// (the HDF reference, start, count) of an item; a plain item selects everything.
fn slab_of(item: &Node) -> (HdfRef, Vec<usize>, Vec<usize>) {
    if item
        .attrs
        .iter()
        .any(|(k, v)| k == "ItemType" && v == "HyperSlab")
    {
        let kids = item.all("DataItem");
        assert_eq!(kids.len(), 2, "a HyperSlab has a selection and a source");
        assert_eq!(kids[0].attr("Format"), "XML");
        let r = hdf_ref(kids[1]);
        let rank = r.dims.len();
        assert_eq!(numbers_usize(kids[0].attr("Dimensions")), vec![3, rank]);
        let sel = numbers_usize(&kids[0].text);
        assert_eq!(sel.len(), 3 * rank);
        let (start, stride, count) = (&sel[..rank], &sel[rank..2 * rank], &sel[2 * rank..]);
        assert!(stride.iter().all(|&s| s == 1), "stride 1");
        for i in 0..rank {
            assert!(
                start[i] + count[i] <= r.dims[i],
                "selection {sel:?} outside {:?}",
                r.dims
            );
        }
        assert_eq!(numbers_usize(item.attr("Dimensions")), count.to_vec());
        (r, start.to_vec(), count.to_vec())
    } else {
        let r = hdf_ref(item);
        let count = r.dims.clone();
        (r, vec![0; count.len()], count)
    }
}

fn check_ref(f: &hdf5::File, r: &HdfRef, h5_name: &str) {
    assert_eq!(r.file, h5_name, "the HDF5 file, relative to the XDMF file");
    let ds = f
        .dataset(&r.path)
        .unwrap_or_else(|e| panic!("/{} named but absent: {e}", r.path));
    assert_eq!(ds.shape(), r.dims, "/{}: dims", r.path);
    let (class, size) = match ds.dtype().unwrap().to_descriptor().unwrap() {
        hdf5::types::TypeDescriptor::Float(s) => ("Float", s as usize),
        hdf5::types::TypeDescriptor::Integer(s) => ("Int", s as usize),
        hdf5::types::TypeDescriptor::Unsigned(s) => ("UInt", s as usize),
        d => panic!("/{}: type {d:?}", r.path),
    };
    let want = match (class, size) {
        ("UInt", 1) => ("UChar", 1),
        (c, s) => (c, s),
    };
    assert_eq!(
        (r.number.as_str(), r.precision.parse::<usize>().unwrap()),
        want,
        "/{}: number type",
        r.path
    );
}

fn select<T: Copy>(a: &ndarray::ArrayD<T>, start: &[usize], count: &[usize]) -> Vec<T> {
    let mut out = Vec::new();
    for (idx, v) in a.indexed_iter() {
        if (0..start.len()).all(|i| idx[i] >= start[i] && idx[i] < start[i] + count[i]) {
            out.push(*v);
        }
    }
    out
}

/// Every grid of the description against the file: connectivity, points, types and
/// defect flags of each frame of each slot and of each final state.
fn check_xdmf(xdmf: &Path, h5: &Path, h5_name: &str, t: &Truth, frames: usize) {
    let root = parse_xml(&std::fs::read_to_string(xdmf).unwrap());
    assert_eq!(root.name, "Xdmf");
    let domain = root.one("Domain");
    let f = hdf5::File::open(h5).unwrap();
    let grids = domain.all("Grid");
    assert_eq!(grids.len(), t.r + 1, "a collection per slot and the finals");
    let flags: Vec<u8> = t.defect_flags().iter().map(|&d| d as u8).collect();
    let check_grid = |g: &Node, c: &Conf, what: &str| {
        assert_eq!(g.attr("GridType"), "Uniform");
        let topo = g.one("Topology");
        assert_eq!(topo.attr("TopologyType"), "Triangle");
        assert_eq!(topo.attr("NumberOfElements"), "260");
        let r = hdf_ref(topo.one("DataItem"));
        check_ref(&f, &r, h5_name);
        assert_eq!(r.path, "mesh/triangles");
        let geo = g.one("Geometry");
        assert_eq!(geo.attr("GeometryType"), "XYZ");
        let (count, x) = resolve_f64(&f, geo.one("DataItem"), h5_name);
        assert_eq!(count.iter().product::<usize>(), 3 * t.n, "{what}: points");
        assert_eq!(x, c.x, "{what}: positions");
        let attrs = g.all("Attribute");
        assert_eq!(attrs.len(), 2, "{what}: type and defect");
        for a in attrs {
            assert_eq!(a.attr("Center"), "Node");
            let (count, v) = resolve_u8(&f, a.one("DataItem"), h5_name);
            assert_eq!(count.iter().product::<usize>(), t.n);
            match a.attr("Name") {
                "type" => assert_eq!(v, c.types, "{what}: types"),
                "defect" => assert_eq!(v, flags, "{what}: defect flags"),
                n => panic!("attribute {n}"),
            }
        }
    };
    for (s, g) in grids[..t.r].iter().enumerate() {
        assert_eq!(g.attr("Name"), format!("slot{s}"));
        assert_eq!(g.attr("CollectionType"), "Temporal");
        let frames_of = g.all("Grid");
        assert_eq!(frames_of.len(), frames, "slot {s}: frames named");
        for (k, fr) in frames_of.iter().enumerate() {
            let time: i64 = fr.one("Time").attr("Value").parse().unwrap();
            assert_eq!(time, t.steps[k], "time = sweep");
            check_grid(fr, &t.frame(k, s), &format!("slot {s} frame {k}"));
        }
    }
    let fin = grids[t.r];
    assert_eq!(fin.attr("Name"), "final");
    for (s, g) in fin.all("Grid").iter().enumerate() {
        assert_eq!(g.attr("Name"), format!("final_slot{s}"));
        assert!(g.all("Time").is_empty());
        check_grid(g, &t.final_conf(s), &format!("final slot {s}"));
    }
    assert_eq!(fin.all("Grid").len(), t.r);
}

#[test]
fn xdmf_names_every_frame_and_final_state_by_existing_datasets() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    // `vesica run` wrote one beside the file; export (the CLI's route) remakes it, the
    // same bytes ...
    let xdmf = dir.path().join("run.xdmf");
    let by_run = std::fs::read(&xdmf).expect("vesica run writes OUT.xdmf beside OUT.h5");
    assert_eq!(
        export(
            &h5,
            Format::Xdmf,
            &dir.path().join("run"),
            0,
            None,
            false,
            true
        )
        .unwrap(),
        vec![xdmf.clone()]
    );
    assert_eq!(std::fs::read(&xdmf).unwrap(), by_run);
    check_xdmf(&xdmf, &h5, "run.h5", &t, t.k());
    python_xml_check(std::slice::from_ref(&xdmf));
    // ... and directly, into another directory: the path is relative to the XDMF file.
    let sub = dir.path().join("views");
    std::fs::create_dir(&sub).unwrap();
    let other = sub.join("v.xdmf");
    vesica::io::xdmf::write_xdmf(&h5, &other).unwrap();
    check_xdmf(&other, &h5, "../run.h5", &t, t.k());
    // Nothing was copied: the description is small next to the data it names.
    let size = std::fs::metadata(&xdmf).unwrap().len();
    assert!(size < 40_000, "{size} bytes");
    // An existing description is refused by export without --force, replaced with it.
    refused(
        export(&h5, Format::Xdmf, &xdmf, 0, None, false, false),
        &xdmf,
        "already exists",
    );
    export(&h5, Format::Xdmf, &xdmf, 0, None, false, true).unwrap();
    let names = files_in(dir.path());
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn xdmf_of_a_file_being_written_names_only_complete_frames() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    // As a writer mid-append leaves it: /frames/positions one row ahead of the others,
    // no final state, no defect flag (a file older than /mesh/defect_flag).
    let live = copy_run(&h5, dir.path(), "live.h5");
    {
        let f = hdf5::File::open_rw(&live).unwrap();
        let pos = f.dataset("frames/positions").unwrap();
        let mut shape = pos.shape();
        shape[0] += 1;
        pos.resize(shape).unwrap();
        f.unlink("final").unwrap();
        f.unlink("mesh/defect_flag").unwrap();
    }
    let xdmf = dir.path().join("live.xdmf");
    vesica::io::xdmf::write_xdmf(&live, &xdmf).unwrap();
    let root = parse_xml(&std::fs::read_to_string(&xdmf).unwrap());
    let grids = root.one("Domain").all("Grid");
    assert_eq!(grids.len(), t.r, "no final collection without /final");
    let f = hdf5::File::open(&live).unwrap();
    for (s, g) in grids.iter().enumerate() {
        let frames = g.all("Grid");
        assert_eq!(frames.len(), t.k(), "only the complete frames");
        for (k, fr) in frames.iter().enumerate() {
            let (_, x) = resolve_f64(&f, fr.one("Geometry").one("DataItem"), "live.h5");
            assert_eq!(x, t.frame(k, s).x);
            let names: Vec<&str> = fr.all("Attribute").iter().map(|a| a.attr("Name")).collect();
            assert_eq!(names, vec!["type"], "no defect attribute without the flag");
        }
    }
    // Refusals: not a vesica file, a missing file, a directory as the output.
    let txt = dir.path().join("x.h5");
    std::fs::write(&txt, "not hdf5").unwrap();
    let r = vesica::io::xdmf::write_xdmf(&txt, &dir.path().join("x.xdmf"));
    let msg = r.unwrap_err().to_string();
    assert!(msg.starts_with(&txt.display().to_string()), "{msg}");
    let r = vesica::io::xdmf::write_xdmf(&h5, dir.path());
    assert!(r.unwrap_err().to_string().contains("directory"));
    assert!(!dir.path().join("x.xdmf").exists());
}

/// ParaView's own reader ("XDMF Reader", Xdmf 2) on the description, where pvpython
/// (Debian: paraview + python3-paraview) is installed: every time step's points of
/// every slot, bit for bit, and the type and defect arrays.
#[test]
fn paraview_reads_the_xdmf_description() {
    let _serial = serial();
    let have = crate::common::command("pvpython")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        println!("SKIPPED: pvpython not installed (apt-get install paraview python3-paraview)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let xdmf = dir.path().join("run.xdmf");
    vesica::io::xdmf::write_xdmf(&h5, &xdmf).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/tests/pv_dump_xdmf.py");
    let o = crate::common::command("pvpython")
        .args(["--force-offscreen-rendering"])
        .arg(&script)
        .arg(&xdmf)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "pvpython: {stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let json = stdout
        .lines()
        .find_map(|l| l.strip_prefix("JSON"))
        .expect("pvpython printed no JSON");
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    let times: Vec<f64> = v["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let steps: Vec<f64> = t.steps.iter().map(|&s| s as f64).collect();
    assert_eq!(times, steps, "ParaView's time steps are the sweeps");
    let flags = t.defect_flags();
    for (k, at) in v["at"].as_array().unwrap().iter().enumerate() {
        let blocks = &at["blocks"];
        for s in 0..t.r {
            for (name, c) in [
                (format!("slot{s}"), t.frame(k, s)),
                (format!("final_slot{s}"), t.final_conf(s)),
            ] {
                let b = &blocks[&name];
                assert!(b.is_object(), "time {k}: no block {name}");
                let x: Vec<f64> = b["points"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(x, c.x, "ParaView: points of {name} at time {k}");
                let ty: Vec<u8> = b["type"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_u64().unwrap() as u8)
                    .collect();
                assert_eq!(ty, c.types, "ParaView: types of {name} at time {k}");
                let d: Vec<i64> = b["defect"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_i64().unwrap())
                    .collect();
                assert_eq!(d, flags, "ParaView: defects of {name}");
                assert_eq!(b["cells"], 260);
            }
        }
    }
    println!(
        "ParaView read {} time steps of {} slots, bit for bit",
        t.k(),
        t.r
    );
}
