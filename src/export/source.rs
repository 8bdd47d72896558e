//! Reading what an export writes: the file's topology, the final state or a stored
//! frame of one slot, checked (shapes, indices, finite coordinates) before anything is
//! written.

use std::fs;
use std::path::{Path, PathBuf};

use hdf5::{Hyperslab, Selection, SliceOrIndex};

use super::bad;
use crate::error::InputError;

/// The open file and its topology (/mesh), checked against N once N is known.
pub(super) struct Source {
    pub(super) path: PathBuf,
    pub(super) file: hdf5::File,
    /// (F, 3) flattened, as stored.
    pub(super) triangles: Vec<i32>,
    pub(super) defects: Vec<i32>,
    /// 1 for the five-fold vertices; filled by `topology`.
    pub(super) defect: Vec<u8>,
}

/// One configuration of one slot: 3N coordinates, N types, the sweep count. Flat as
/// stored, not a [`crate::format::reader::Configuration`]: it is read by hyperslab from
/// /frames or /final, checked finite, and written out as these same numbers.
pub(super) struct Config {
    pub(super) positions: Vec<f64>,
    pub(super) types: Vec<u8>,
    pub(super) step: Option<i64>,
}

/// /frames as seen for one slot.
pub(super) struct Frames {
    pub(super) path: PathBuf,
    pub(super) slot: usize,
    pub(super) count: usize,
    pub(super) steps: Vec<i64>,
}

impl Source {
    pub(super) fn open(path: &Path) -> Result<Source, InputError> {
        fs::metadata(path).map_err(|e| bad(path, format!("cannot read: {e}")))?;
        // Format and version are checked by the one reader of a vesica file.
        let file = crate::format::reader::VesicaFile::open(path)?.file;
        let tri = file
            .dataset("mesh/triangles")
            .map_err(|e| bad(path, format!("not a vesica file (mesh/triangles: {e})")))?;
        let shape = tri.shape();
        if shape.len() != 2 || shape[1] != 3 || shape[0] == 0 {
            return Err(bad(
                path,
                format!("mesh/triangles has shape {shape:?}, expected (F, 3)"),
            ));
        }
        let triangles: Vec<i32> = tri
            .read_raw()
            .map_err(|e| bad(path, format!("mesh/triangles: {e}")))?;
        let defects: Vec<i32> = file
            .dataset("mesh/defects")
            .and_then(|d| d.read_raw())
            .map_err(|e| bad(path, format!("not a vesica file (mesh/defects: {e})")))?;
        Ok(Source {
            path: path.to_path_buf(),
            file,
            triangles,
            defects,
            defect: Vec::new(),
        })
    }

    pub(super) fn n_triangles(&self) -> usize {
        self.triangles.len() / 3
    }

    /// Checks the mesh indices against N (from `dataset`) and builds the defect flags.
    pub(super) fn topology(&mut self, n: usize, dataset: &str) -> Result<(), InputError> {
        if let Some(v) = self.triangles.iter().find(|&&v| v < 0 || v as usize >= n) {
            return Err(bad(
                &self.path,
                format!("mesh/triangles refers to vertex {v}, but {dataset} has {n} vertices"),
            ));
        }
        let mut defect = vec![0u8; n];
        for &v in &self.defects {
            if v < 0 || v as usize >= n {
                return Err(bad(
                    &self.path,
                    format!("mesh/defects refers to vertex {v}, but {dataset} has {n} vertices"),
                ));
            }
            defect[v as usize] = 1;
        }
        self.defect = defect;
        Ok(())
    }

    pub(super) fn dataset(&self, name: &str) -> Result<hdf5::Dataset, InputError> {
        self.file
            .dataset(name)
            .map_err(|e| bad(&self.path, format!("{name}: {e}")))
    }

    /// The sub-array at the leading indices `index` of dataset `name`, flattened.
    pub(super) fn slab<T: hdf5::H5Type + Clone>(
        &self,
        name: &str,
        index: &[usize],
    ) -> Result<Vec<T>, InputError> {
        let ds = self.dataset(name)?;
        let mut sel: Vec<SliceOrIndex> = index.iter().map(|&i| SliceOrIndex::from(i)).collect();
        while sel.len() < ds.ndim() {
            sel.push(SliceOrIndex::from(..));
        }
        let a: ndarray::ArrayD<T> = ds
            .read_slice(Selection::from(Hyperslab::from(sel)))
            .map_err(|e| bad(&self.path, format!("{name}: {e}")))?;
        Ok(a.iter().cloned().collect())
    }

    pub(super) fn final_state(&mut self, slot: usize) -> Result<Config, InputError> {
        let status =
            crate::format::Status::read(&self.file).map_or_else(|e| e, |s| s.as_str().to_string());
        if status != "complete" || self.file.dataset("final/positions").is_err() {
            return Err(bad(
                &self.path,
                format!(
                    "the run is not complete (status {status:?}): it has no final state; \
                     export a stored frame instead (--frame or --all-frames)"
                ),
            ));
        }
        let shape = self.dataset("final/positions")?.shape();
        let tshape = self.dataset("final/types")?.shape();
        if shape.len() != 3 || shape[2] != 3 || tshape != shape[..2] {
            return Err(bad(
                &self.path,
                format!(
                    "final/positions {shape:?} and final/types {tshape:?} do not have \
                     the shapes (R, N, 3) and (R, N)"
                ),
            ));
        }
        let (r, n) = (shape[0], shape[1]);
        check_slot(&self.path, slot, r)?;
        self.topology(n, "final/positions")?;
        let step: Option<i64> = self
            .file
            .group("final")
            .ok()
            .and_then(|g| g.attr("step").ok())
            .and_then(|a| a.read_scalar().ok());
        let config = Config {
            positions: self.slab("final/positions", &[slot])?,
            types: self.slab("final/types", &[slot])?,
            step,
        };
        check_finite(&self.path, &config, slot, "the final state")?;
        Ok(config)
    }

    pub(super) fn frames(&mut self, slot: usize) -> Result<Frames, InputError> {
        let shape = self.dataset("frames/positions")?.shape();
        let tshape = self.dataset("frames/types")?.shape();
        let steps: Vec<i64> = self
            .dataset("frames/step")?
            .read_raw()
            .map_err(|e| bad(&self.path, format!("frames/step: {e}")))?;
        if shape.len() != 4 || shape[3] != 3 || tshape.len() != 3 || tshape[1..] != shape[1..3] {
            return Err(bad(
                &self.path,
                format!(
                    "frames/positions {shape:?} and frames/types {tshape:?} do not have \
                     the shapes (K, R, N, 3) and (K, R, N)"
                ),
            ));
        }
        // A file being written may show the three series one row apart: cut to the shortest.
        let count = shape[0].min(tshape[0]).min(steps.len());
        if count == 0 {
            return Err(bad(&self.path, "no frames stored (/frames is empty)"));
        }
        let (r, n) = (shape[1], shape[2]);
        check_slot(&self.path, slot, r)?;
        self.topology(n, "frames/positions")?;
        Ok(Frames {
            path: self.path.clone(),
            slot,
            count,
            steps: steps[..count].to_vec(),
        })
    }
}

impl Frames {
    /// Frame `f` (negative from the end) as an index into /frames.
    pub(super) fn index(&self, f: i64) -> Result<usize, InputError> {
        let k = self.count as i64;
        if f >= k || f < -k {
            return Err(bad(
                &self.path,
                format!(
                    "no frame {f}: the file stores {k} frame(s), 0..={} (or -{k}..=-1 from the end)",
                    k - 1
                ),
            ));
        }
        Ok(if f < 0 { (k + f) as usize } else { f as usize })
    }

    pub(super) fn read(&self, src: &Source, k: usize) -> Result<Config, InputError> {
        let config = Config {
            positions: src.slab("frames/positions", &[k, self.slot])?,
            types: src.slab("frames/types", &[k, self.slot])?,
            step: Some(self.steps[k]),
        };
        check_finite(
            &self.path,
            &config,
            self.slot,
            &format!("frame {k} (step {})", self.steps[k]),
        )?;
        Ok(config)
    }
}

pub(super) fn check_slot(path: &Path, slot: usize, r: usize) -> Result<(), InputError> {
    if slot >= r {
        return Err(bad(
            path,
            format!(
                "no slot {slot}: the file has {r} slot(s), 0..={}",
                r.saturating_sub(1)
            ),
        ));
    }
    Ok(())
}

pub(super) fn check_finite(
    path: &Path,
    c: &Config,
    slot: usize,
    what: &str,
) -> Result<(), InputError> {
    if let Some(i) = c.positions.iter().position(|x| !x.is_finite()) {
        return Err(bad(
            path,
            format!(
                "{what} of slot {slot}: vertex {} has a non-finite coordinate ({}); nothing written",
                i / 3,
                c.positions[i]
            ),
        ));
    }
    Ok(())
}
