//! The XDMF description (`vesica::format::xdmf`): every frame and final state named by
//! datasets that exist, with the dims and types they have; of a file being written, only
//! its complete frames; and ParaView's own reader on it, where pvpython is installed.

use std::path::Path;

use super::outside_readers::python_xml_check;
use super::xml::{parse_xml, Node};
use super::*;
use vesica::export::{export, Format};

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
    let _serial = SERIAL.hold();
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
    vesica::format::xdmf::write_xdmf(&h5, &other).unwrap();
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
    let _serial = SERIAL.hold();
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
    vesica::format::xdmf::write_xdmf(&live, &xdmf).unwrap();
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
    let r = vesica::format::xdmf::write_xdmf(&txt, &dir.path().join("x.xdmf"));
    let msg = r.unwrap_err().to_string();
    assert!(msg.starts_with(&txt.display().to_string()), "{msg}");
    let r = vesica::format::xdmf::write_xdmf(&h5, dir.path());
    assert!(r.unwrap_err().to_string().contains("directory"));
    assert!(!dir.path().join("x.xdmf").exists());
}

/// ParaView's own reader ("XDMF Reader", Xdmf 2) on the description, where pvpython
/// (Debian: paraview + python3-paraview) is installed: every time step's points of
/// every slot, bit for bit, and the type and defect arrays.
#[test]
fn paraview_reads_the_xdmf_description() {
    let _serial = SERIAL.hold();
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
    vesica::format::xdmf::write_xdmf(&h5, &xdmf).unwrap();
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
