//! PLY export read back exactly (final state, single frames, series), with vertex
//! colours by type and defect, by the ASCII PLY reader below.

use std::path::{Path, PathBuf};

use super::export_ascii as export;
use super::outside_readers::meshio_check;
use super::*;
use vesica::export::Format;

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

pub(super) fn read_ply(file: &Path) -> Parsed {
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

#[test]
fn ply_final_frames_and_series_read_back_exactly() {
    let _serial = SERIAL.hold();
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
