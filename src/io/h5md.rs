//! An H5MD 1.1 view of a run file (de Buyl, Colberg & Hoefling 2014), for MDAnalysis,
//! ASE and other H5MD readers. Nothing is copied: the big arrays are HDF5 virtual
//! datasets (HDF5 >= 1.10) mapping one slot of the existing /frames and /samples
//! datasets, the step series are hard links, and the documented layout
//! (docs/format.md) is left as it is. The view:
//!
//! ```text
//! /h5md                          version = [1, 1]
//!   author                       name
//!   creator                      name = "vesica", version
//! /particles/slot<K>             one group per temperature slot
//!   box                          dimension = 3, boundary = ["none", "none", "none"]
//!   position/value  (F, N, 3)    virtual: /frames/positions[:, K]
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
//! The strings of /h5md are fixed-length ASCII, as H5MD asks. Lengths are in units of
//! the rest length l0 and times in sweeps; no `unit` attributes are set (MDAnalysis:
//! `convert_units=False`). The view describes the rows present when it is made:
//! [`add_h5md_view`] replaces an existing view, so call it again after the file grew
//! (the driver calls it when a run finishes).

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
    let (r, n) = (pos[1], pos[2]);
    // Rows complete in all three series (a file being written may differ by one).
    let k = pos[0].min(typ[0]).min(fsteps[0]);
    let tri = shape("mesh/triangles")?;
    let edges = shape("mesh/edges")?;
    let ssteps = shape("samples/step")?;
    let temp = shape("samples/temperature")?;
    let energy = file.group("samples/energy")?;
    let mut terms: Vec<String> = energy.member_names()?;
    // total first, then the terms in the order of the `terms` attribute where known.
    let order: Vec<String> = super::h5::read_attr_str(file, "terms")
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
    let mut s = ssteps[0].min(temp[0]);
    for t in &terms {
        s = s.min(shape(&format!("samples/energy/{t}"))?[0]);
    }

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
        virtual_view::<f64>(
            &position,
            "value",
            "/frames/positions",
            &pos,
            Some((1, slot)),
            &[k, n, 3],
        )?;
        let species = p.create_group("species")?;
        virtual_view::<u8>(
            &species,
            "value",
            "/frames/types",
            &typ,
            Some((1, slot)),
            &[k, n],
        )?;
        for g in [&position, &species] {
            if k == fsteps[0] {
                g.link_hard("/frames/step", "step")?;
                g.link_hard("/frames/step", "time")?;
            } else {
                // Fewer complete frames than steps: a view of the first k steps.
                virtual_view::<i64>(g, "step", "/frames/step", &fsteps, None, &[k])
                    .and_then(|_| g.link_hard("step", "time"))?;
            }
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
            // Every observable reads the same S rows (the shortest series).
            let g = o.create_group(&obs)?;
            virtual_view::<f64>(&g, "value", &path, &sh, Some((1, slot)), &[s])
                .map_err(|e| err(format!("{path}: {e}")))?;
            if s == ssteps[0] {
                g.link_hard("/samples/step", "step")?;
            } else {
                virtual_view::<i64>(&g, "step", "/samples/step", &ssteps, None, &[s])?;
            }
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
