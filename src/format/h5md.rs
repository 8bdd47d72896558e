//! An H5MD 1.1 view of a run file (de Buyl, Colberg & Hoefling 2014), for MDAnalysis
//! and other H5MD readers, and the files beside the output that let MDAnalysis open
//! every slot with its ordinary call. Nothing is copied: the big arrays are HDF5
//! virtual datasets (HDF5 >= 1.10) mapping one slot of the existing /frames and
//! /samples datasets with unlimited selections, so they grow with the run; the step
//! series are hard links; the documented layout (docs/format.md) is left as it is. The
//! view is made with the file's series (before the first frame, [`add_h5md_view`] from
//! the writer) and made again at the finish:
//!
//! ```text
//! /h5md                          version = [1, 1]
//!   author                       name
//!   creator                      name = "vesica", version
//! /particles/slot<K>             one group per temperature slot
//!   box                          dimension = 3, boundary = ["none", "none", "none"]
//!   position/value  (F, N, 3)    virtual: /frames/positions[:, K] (grows with it)
//!   position/step, position/time hard links to /frames/step (time = sweep)
//!   species/value   (F, N)       virtual: /frames/types[:, K] (types can swap)
//!   species/step, species/time   hard links to /frames/step
//! /observables/slot<K>/<name>    total, each energy term, temperature
//!   value (S,)                   virtual: /samples/energy/<term>[:, K], /samples/temperature[:, K]
//!   step, time                   hard links to /samples/step
//! /connectivity/slot<K>
//!   triangles (F_t, 3), edges (E, 2)   virtual: /mesh/triangles, /mesh/edges;
//!                                attribute particles_group = reference to /particles/slot<K>
//! ```
//!
//! Beside `OUT.h5` ([`write_companions`], at the file's creation):
//!
//! - `OUT.psf`: a topology MDAnalysis reads natively (PSF, NAMD flavour: space-separated
//!   fields): one atom per vertex, name `D` for the twelve five-fold vertices and `V`
//!   for the others, type `V`, residue `VES` 1, charge 0, mass 1; the bonds are the
//!   mesh's edges. Types swap during a run, so they are per frame in `species`, not here.
//! - `OUT.slot<K>.h5md`, one per slot: a small HDF5 file whose `/particles/trajectory`
//!   and `/connectivity` are external links to the slot's groups of the view in `OUT.h5`
//!   (by its file name, found beside the .h5md), and its own `/h5md`. MDAnalysis reads
//!   the first group of `/particles` only, so each slot needs its file:
//!   `mda.Universe("OUT.psf", "OUT.slot1.h5md", convert_units=False)`. No
//!   `/observables` there: MDAnalysis reads observable row i as frame i's, and vesica
//!   samples energies more often than frames (they are in `OUT.h5`'s view).
//!
//! The strings of /h5md are fixed-length ASCII, as H5MD asks. Lengths are in units of
//! the rest length l0 and times in sweeps; no `unit` attributes are set (MDAnalysis:
//! `convert_units=False`). A file written before the view grew (vesica <= 0.2.0) has a
//! view with fixed extents, made at the end of the run; it reads the same way.

use std::io::Write;
use std::path::{Path, PathBuf};

use hdf5::types::FixedAscii;
use hdf5::{Group, Hyperslab, Location, ObjectReference1, Selection, SliceOrIndex};

/// The H5MD version written.
pub const H5MD_VERSION: [i32; 2] = [1, 1];

/// The groups the view consists of (replaced whole by [`add_h5md_view`]).
pub const H5MD_GROUPS: [&str; 4] = ["h5md", "particles", "observables", "connectivity"];

fn err(msg: impl Into<String>) -> hdf5::Error {
    hdf5::Error::from(msg.into())
}

/// A scalar fixed-length ASCII attribute (non-ASCII characters become '?', at most
/// 255 bytes).
fn attr_fixed(loc: &Location, name: &str, value: &str) -> hdf5::Result<()> {
    let ascii: String = value
        .chars()
        .map(|c| {
            if c.is_ascii() && !c.is_ascii_control() {
                c
            } else {
                '?'
            }
        })
        .take(255)
        .collect();
    let v = FixedAscii::<255>::from_ascii(ascii.as_bytes())
        .map_err(|e| err(format!("attribute {name}: {e}")))?;
    loc.new_attr::<FixedAscii<255>>()
        .create(name)?
        .write_scalar(&v)
}

/// A virtual dataset `name` in `g` of shape `shape` mapping the dataset `src` (shape
/// `src_shape`): with `pick = Some((axis, index))` the part where axis `axis` equals
/// `index` (that axis dropped from `shape`), else the whole; along the other axes the
/// first `shape` entries (so a view may be shorter than its source along axis 0).
fn virtual_view<T: hdf5::H5Type>(
    g: &Group,
    name: &str,
    src: &str,
    src_shape: &[usize],
    pick: Option<(usize, usize)>,
    shape: &[usize],
) -> hdf5::Result<hdf5::Dataset> {
    let dropped = usize::from(pick.is_some());
    if shape.len() + dropped != src_shape.len() {
        return Err(err(format!(
            "{src}: a view {shape:?} of {src_shape:?} (pick {pick:?})"
        )));
    }
    let mut j = 0;
    let mut sel: Vec<SliceOrIndex> = Vec::with_capacity(src_shape.len());
    for (i, &len) in src_shape.iter().enumerate() {
        match pick {
            Some((axis, index)) if axis == i => sel.push(SliceOrIndex::from(index..index + 1)),
            _ => {
                if shape[j] > len {
                    return Err(err(format!("{src}: a view {shape:?} of {src_shape:?}")));
                }
                sel.push(SliceOrIndex::from(0..shape[j]));
                j += 1;
            }
        }
    }
    let src_sel = Selection::from(Hyperslab::from(sel));
    let vds_sel = Selection::from(Hyperslab::from(
        shape
            .iter()
            .map(|&d| SliceOrIndex::from(0..d))
            .collect::<Vec<_>>(),
    ));
    g.new_dataset::<T>()
        .shape(shape.to_vec())
        .virtual_map(
            ".",
            src,
            src_shape.to_vec(),
            src_sel,
            shape.to_vec(),
            vds_sel,
        )
        .create(name)
}

/// A virtual dataset `name` in `g` of type `T` mapping `src` (shape `src_shape`, axis 0
/// growing) without limit along axis 0: with `slot` the part where axis 1 equals `slot`
/// (that axis dropped), else the whole. The view has as many rows as its source, now
/// and as the source grows.
///
/// Made with the C API: the crate's selections replace an unlimited count by the
/// current extent. The selections are made over at least one row (HDF5 1.10 stores an
/// unlimited selection over an empty extent as none), the view's own extent is the
/// source's now.
fn growing_view<T: hdf5::H5Type>(
    g: &Group,
    name: &str,
    src: &str,
    src_shape: &[usize],
    slot: Option<usize>,
) -> hdf5::Result<()> {
    use hdf5_sys::h5d::H5Dclose;
    use hdf5_sys::h5p::H5Pset_virtual;
    use hdf5_sys::h5s::H5S_UNLIMITED;
    use hdf5_sys::h5s::{H5S_seloper_t, H5Sclose, H5Screate_simple, H5Sselect_hyperslab};
    type H = hdf5_sys::h5::hsize_t;
    let dropped = usize::from(slot.is_some());
    if src_shape.len() < 1 + dropped {
        return Err(err(format!("{src}: shape {src_shape:?}")));
    }
    if let Some(k) = slot {
        if k >= src_shape[1] {
            return Err(err(format!("{src}: slot {k} of {src_shape:?}")));
        }
    }
    // The view's dims: the source's without the picked axis.
    let view: Vec<usize> = src_shape
        .iter()
        .enumerate()
        .filter(|&(i, _)| !(slot.is_some() && i == 1))
        .map(|(_, &d)| d)
        .collect();
    let dims = |d: &[usize], min0: usize| -> Vec<H> {
        d.iter()
            .enumerate()
            .map(|(i, &x)| if i == 0 { x.max(min0) as H } else { x as H })
            .collect()
    };
    let maxd = |d: &[usize]| -> Vec<H> {
        d.iter()
            .enumerate()
            .map(|(i, &x)| if i == 0 { H5S_UNLIMITED } else { x as H })
            .collect()
    };
    let (src_dims, src_max) = (dims(src_shape, 1), maxd(src_shape));
    let src_start: Vec<H> = (0..src_shape.len())
        .map(|i| if i == 1 { slot.unwrap_or(0) as H } else { 0 })
        .collect();
    let src_count: Vec<H> = (0..src_shape.len())
        .map(|i| if i == 0 { H5S_UNLIMITED } else { 1 })
        .collect();
    let src_block: Vec<H> = src_shape
        .iter()
        .enumerate()
        .map(|(i, &d)| match (i, slot) {
            (0, _) => 1,
            (1, Some(_)) => 1,
            _ => d as H,
        })
        .collect();
    let (v_dims, v_sel_dims, v_max) = (dims(&view, 0), dims(&view, 1), maxd(&view));
    let v_start: Vec<H> = vec![0; view.len()];
    let v_count: Vec<H> = (0..view.len())
        .map(|i| if i == 0 { H5S_UNLIMITED } else { 1 })
        .collect();
    let v_block: Vec<H> = view
        .iter()
        .enumerate()
        .map(|(i, &d)| if i == 0 { 1 } else { d as H })
        .collect();
    let dtype = hdf5::Datatype::from_type::<T>()?;
    let dcpl = hdf5::plist::DatasetCreate::try_new()?;
    let cname = std::ffi::CString::new(name).map_err(|e| err(e.to_string()))?;
    let csrc = std::ffi::CString::new(src).map_err(|e| err(e.to_string()))?;
    let dot = c".";
    hdf5::sync::sync(|| {
        // SAFETY: plain HDF5 C calls on ids made here (closed below) and on the live ids
        // of `g`, `dtype` and `dcpl`, under the crate's global lock; every array passed
        // has the rank given with it.
        unsafe {
            let src_space =
                H5Screate_simple(src_dims.len() as i32, src_dims.as_ptr(), src_max.as_ptr());
            let sel_space =
                H5Screate_simple(v_sel_dims.len() as i32, v_sel_dims.as_ptr(), v_max.as_ptr());
            let v_space = H5Screate_simple(v_dims.len() as i32, v_dims.as_ptr(), v_max.as_ptr());
            let mut ok = src_space >= 0 && sel_space >= 0 && v_space >= 0;
            ok = ok
                && H5Sselect_hyperslab(
                    src_space,
                    H5S_seloper_t::H5S_SELECT_SET,
                    src_start.as_ptr(),
                    std::ptr::null(),
                    src_count.as_ptr(),
                    src_block.as_ptr(),
                ) >= 0
                && H5Sselect_hyperslab(
                    sel_space,
                    H5S_seloper_t::H5S_SELECT_SET,
                    v_start.as_ptr(),
                    std::ptr::null(),
                    v_count.as_ptr(),
                    v_block.as_ptr(),
                ) >= 0
                && H5Pset_virtual(dcpl.id(), sel_space, dot.as_ptr(), csrc.as_ptr(), src_space)
                    >= 0;
            let mut made = -1;
            if ok {
                made = hdf5_sys::h5d::H5Dcreate2(
                    g.id(),
                    cname.as_ptr(),
                    dtype.id(),
                    v_space,
                    hdf5_sys::h5p::H5P_DEFAULT,
                    dcpl.id(),
                    hdf5_sys::h5p::H5P_DEFAULT,
                );
            }
            if made >= 0 {
                H5Dclose(made);
            }
            for sp in [src_space, sel_space, v_space] {
                if sp >= 0 {
                    H5Sclose(sp);
                }
            }
            if made < 0 {
                Err(err(format!(
                    "{src}: cannot make the growing view {name} (HDF5 >= 1.10 is needed)"
                )))
            } else {
                Ok(())
            }
        }
    })
}

/// Adds (or replaces) the H5MD view of the vesica file `file`, open for writing (see
/// the module doc). `author` is the H5MD author name (None: `$USER`, else "unknown").
/// Fails, leaving no partial view, if the file lacks /frames, /samples or /mesh.
pub fn add_h5md_view(file: &hdf5::File, author: Option<&str>) -> hdf5::Result<()> {
    remove_h5md_view(file)?;
    let r = build(file, author);
    if r.is_err() {
        let _ = remove_h5md_view(file);
    }
    r
}

/// Removes the H5MD view (the four groups of [`H5MD_GROUPS`]); the data they pointed to
/// stay where they are.
pub fn remove_h5md_view(file: &hdf5::File) -> hdf5::Result<()> {
    for g in H5MD_GROUPS {
        if file.link_exists(g) {
            file.unlink(g)?;
        }
    }
    Ok(())
}

fn build(file: &hdf5::File, author: Option<&str>) -> hdf5::Result<()> {
    let shape = |name: &str| -> hdf5::Result<Vec<usize>> {
        file.dataset(name)
            .map(|d| d.shape())
            .map_err(|e| err(format!("{name}: {e}")))
    };
    let pos = shape("frames/positions")?;
    let typ = shape("frames/types")?;
    let fsteps = shape("frames/step")?;
    if pos.len() != 4 || pos[3] != 3 || typ.len() != 3 || typ[1..] != pos[1..3] {
        return Err(err(format!(
            "frames/positions {pos:?} and frames/types {typ:?} are not (K, R, N, 3) and (K, R, N)"
        )));
    }
    let r = pos[1];
    let tri = shape("mesh/triangles")?;
    let edges = shape("mesh/edges")?;
    let ssteps = shape("samples/step")?;
    let temp = shape("samples/temperature")?;
    let energy = file.group("samples/energy")?;
    let mut terms: Vec<String> = energy.member_names()?;
    // total first, then the terms in the order of the `terms` attribute where known.
    let order: Vec<String> = crate::os::h5::read_attr_str(file, "terms")
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    terms.sort_by_key(|t| {
        if t == "total" {
            0
        } else {
            1 + order.iter().position(|o| o == t).unwrap_or(order.len())
        }
    });
    let _ = (&fsteps, &ssteps);

    write_h5md_group(file, author)?;

    let particles = file.create_group("particles")?;
    let observables = file.create_group("observables")?;
    let connectivity = file.create_group("connectivity")?;
    for slot in 0..r {
        let name = format!("slot{slot}");
        let p = particles.create_group(&name)?;
        let b = p.create_group("box")?;
        b.new_attr::<i32>().create("dimension")?.write_scalar(&3)?;
        let none = FixedAscii::<4>::from_ascii(b"none").map_err(|e| err(e.to_string()))?;
        b.new_attr::<FixedAscii<4>>()
            .shape(3)
            .create("boundary")?
            .write(&[none, none, none])?;
        let position = p.create_group("position")?;
        growing_view::<f64>(&position, "value", "/frames/positions", &pos, Some(slot))?;
        let species = p.create_group("species")?;
        growing_view::<u8>(&species, "value", "/frames/types", &typ, Some(slot))?;
        for g in [&position, &species] {
            g.link_hard("/frames/step", "step")?;
            g.link_hard("/frames/step", "time")?;
        }

        let o = observables.create_group(&name)?;
        let mut series: Vec<(String, String, Vec<usize>)> = terms
            .iter()
            .map(|t| {
                let path = format!("/samples/energy/{t}");
                let sh = shape(&path).unwrap_or_default();
                (t.clone(), path, sh)
            })
            .collect();
        series.push((
            "temperature".to_string(),
            "/samples/temperature".to_string(),
            temp.clone(),
        ));
        for (obs, path, sh) in series {
            if sh.len() != 2 || sh[1] != r {
                return Err(err(format!("{path} has shape {sh:?}, expected (S, {r})")));
            }
            // Each observable has as many rows as its series (they may differ by one
            // row while a sample is appended).
            let g = o.create_group(&obs)?;
            growing_view::<f64>(&g, "value", &path, &sh, Some(slot))
                .map_err(|e| err(format!("{path}: {e}")))?;
            g.link_hard("/samples/step", "step")?;
            g.link_hard("step", "time")?;
        }

        let c = connectivity.create_group(&name)?;
        let reference: ObjectReference1 = file.reference(&format!("/particles/{name}"))?;
        for (what, src, sh) in [
            ("triangles", "/mesh/triangles", &tri),
            ("edges", "/mesh/edges", &edges),
        ] {
            let d = virtual_view::<i32>(&c, what, src, sh, None, sh)?;
            d.new_attr::<ObjectReference1>()
                .create("particles_group")?
                .write_scalar(&reference)?;
        }
    }
    Ok(())
}

/// The /h5md group: version, author (None: `$USER`, else "unknown"), creator.
fn write_h5md_group(file: &hdf5::File, author: Option<&str>) -> hdf5::Result<()> {
    let h5md = file.create_group("h5md")?;
    h5md.new_attr::<i32>()
        .shape(2)
        .create("version")?
        .write(&H5MD_VERSION)?;
    let who = author
        .map(str::to_string)
        .or_else(|| std::env::var("USER").ok())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_string());
    let author_group = h5md.create_group("author")?;
    attr_fixed(&author_group, "name", &who)?;
    let creator = h5md.create_group("creator")?;
    attr_fixed(&creator, "name", "vesica")?;
    attr_fixed(&creator, "version", env!("CARGO_PKG_VERSION"))?;

    Ok(())
}

/// `OUT.psf` beside `OUT.h5`.
pub fn psf_path(output: &Path) -> PathBuf {
    output.with_extension("psf")
}

/// `OUT.slot<K>.h5md` beside `OUT.h5`.
pub fn slot_view_path(output: &Path, slot: usize) -> PathBuf {
    output.with_extension(format!("slot{slot}.h5md"))
}

/// The PSF topology of the mesh (module doc): NAMD flavour (fields separated by single
/// spaces, about 68 bytes a vertex), 1-based indices.
pub fn write_psf(w: &mut dyn Write, mesh: &crate::mesh::Mesh, origin: &str) -> std::io::Result<()> {
    let n = mesh.n_vertices();
    let mut defect = vec![false; n];
    for &v in &mesh.defects {
        defect[v as usize] = true;
    }
    writeln!(w, "PSF EXT NAMD")?;
    writeln!(w)?;
    writeln!(w, "{:>10} !NTITLE", 2)?;
    writeln!(w, "* vesica mesh topology of {origin}")?;
    writeln!(
        w,
        "* atoms: the vertices (name D: five-fold defect, V: other), bonds: the mesh edges"
    )?;
    writeln!(w)?;
    writeln!(w, "{n:>10} !NATOM")?;
    for (i, &d) in defect.iter().enumerate() {
        let name = if d { "D" } else { "V" };
        writeln!(w, "{} VES 1 VES {name} V 0 1 0", i + 1)?;
    }
    writeln!(w)?;
    writeln!(w, "{:>10} !NBOND: bonds", mesh.edges.len())?;
    for row in mesh.edges.chunks(4) {
        for e in row {
            write!(w, " {} {}", e[0] + 1, e[1] + 1)?;
        }
        writeln!(w)?;
    }
    for section in ["NTHETA: angles", "NPHI: dihedrals", "NIMPHI: impropers"] {
        writeln!(w)?;
        writeln!(w, "{:>10} !{section}", 0)?;
    }
    writeln!(w)?;
    Ok(())
}

/// Writes `OUT.psf` and `OUT.slot<K>.h5md` for every slot beside `output` (module
/// doc), each atomically (its fixed temporary `NAME.tmp`, renamed into place); returns
/// them. Called with the output's lock held (the writer, at creation and on resume).
pub fn write_companions(
    output: &Path,
    mesh: &crate::mesh::Mesh,
    slots: usize,
) -> Result<Vec<PathBuf>, String> {
    let name = output
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| format!("{}: not a file name", output.display()))?;
    let mut written = Vec::new();
    let psf = psf_path(output);
    // Fixed temporary names: a killed writer's leftover is truncated and renamed by the
    // next one (a resume writes these files again), never left beside the output.
    crate::os::atomic::write_atomically_fixed(&psf, |f| {
        let mut w = std::io::BufWriter::new(f);
        write_psf(&mut w, mesh, &name)?;
        w.flush()
    })
    .map_err(|e| format!("{}: cannot write: {e}", psf.display()))?;
    written.push(psf);
    for slot in 0..slots {
        let path = slot_view_path(output, slot);
        let tmp = crate::os::atomic::TempFile::fixed_beside(&path);
        let made = (|| -> hdf5::Result<()> {
            let f = hdf5::File::create(tmp.path())?;
            write_h5md_group(&f, None)?;
            f.create_group("particles")?.link_external(
                &name,
                &format!("/particles/slot{slot}"),
                "trajectory",
            )?;
            f.link_external(&name, &format!("/connectivity/slot{slot}"), "connectivity")?;
            crate::os::h5::attr_str(&f, "vesica_file", &name)?;
            crate::os::h5::attr(&f, "slot", slot as i64)?;
            f.close()
        })();
        made.map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        tmp.persist(&path)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
