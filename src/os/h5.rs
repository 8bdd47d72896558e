//! Small helpers over the hdf5 crate: appendable (chunked, resizable, compressed)
//! datasets, fixed datasets and attributes.

use hdf5::types::VarLenUnicode;
use hdf5::{Dataset, Group, H5Type, Location};
use hdf5::{Hyperslab, Selection, SliceOrIndex};
use ndarray::{ArrayViewD, IxDyn};

pub type H5Result<T> = hdf5::Result<T>;

/// A dataset that grows by one row along its first axis per `push`.
pub struct Series {
    ds: Dataset,
    row: Vec<usize>,
    len: usize,
    chunk_rows: usize,
    /// Bytes of one row, uncompressed.
    row_bytes: u64,
}

impl Series {
    /// Creates `name` in `group` with rows of shape `row`; `chunk_rows` rows per chunk.
    pub fn create<T: H5Type>(
        group: &Group,
        name: &str,
        row: &[usize],
        chunk_rows: usize,
    ) -> H5Result<Series> {
        let mut shape: Vec<hdf5::Extent> = vec![hdf5::Extent::resizable(0)];
        shape.extend(row.iter().map(|&d| hdf5::Extent::fixed(d)));
        let mut chunk = vec![chunk_rows.max(1)];
        chunk.extend_from_slice(row);
        let b = group
            .new_dataset::<T>()
            .shape(hdf5::Extents::from(shape))
            .chunk(chunk);
        let ds = if chunk_rows == 1 {
            b.shuffle().deflate(4).create(name)?
        } else {
            b.create(name)?
        };
        Ok(Series {
            ds,
            row: row.to_vec(),
            len: 0,
            chunk_rows: chunk_rows.max(1),
            row_bytes: (row.iter().product::<usize>() * T::type_descriptor().size()) as u64,
        })
    }

    /// Opens an existing series, cutting it back to `len` rows.
    pub fn open(group: &Group, name: &str, len: usize) -> H5Result<Series> {
        let ds = group.dataset(name)?;
        let shape = ds.shape();
        let row = shape[1..].to_vec();
        let chunk_rows = ds
            .chunk()
            .and_then(|c| c.first().copied())
            .unwrap_or(1)
            .max(1);
        let row_bytes = (row.iter().product::<usize>() * ds.dtype()?.size()) as u64;
        let mut s = Series {
            ds,
            row,
            len,
            chunk_rows,
            row_bytes,
        };
        s.resize(len)?;
        Ok(s)
    }

    fn resize(&mut self, len: usize) -> H5Result<()> {
        let mut shape = vec![len];
        shape.extend_from_slice(&self.row);
        self.ds.resize(shape)
    }

    pub fn push<T: H5Type>(&mut self, data: &[T]) -> H5Result<()> {
        let mut shape = vec![1];
        shape.extend_from_slice(&self.row);
        let view = ArrayViewD::from_shape(IxDyn(&shape), data)
            .map_err(|e| hdf5::Error::from(format!("row of {} values: {e}", data.len())))?;
        self.resize(self.len + 1)?;
        let mut sel: Vec<SliceOrIndex> = vec![(self.len..self.len + 1).into()];
        sel.extend(self.row.iter().map(|_| SliceOrIndex::from(..)));
        self.ds
            .write_slice(view, Selection::from(Hyperslab::from(sel)))?;
        self.len += 1;
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// The most bytes of file the next `push` can make HDF5 allocate: a whole chunk
    /// when it starts one (a compressed one-row chunk may grow a little), else none.
    pub fn next_push_bytes(&self) -> u64 {
        if !self.len.is_multiple_of(self.chunk_rows) {
            return 0;
        }
        let raw = self.chunk_rows as u64 * self.row_bytes;
        if self.chunk_rows == 1 {
            raw + raw / 64 + 1024
        } else {
            raw
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A fixed dataset of the given shape.
pub fn write_array<T: H5Type>(
    group: &Group,
    name: &str,
    shape: &[usize],
    data: &[T],
) -> H5Result<()> {
    let view = ArrayViewD::from_shape(IxDyn(shape), data)
        .map_err(|e| hdf5::Error::from(format!("{name}: {e}")))?;
    group.new_dataset_builder().with_data(view).create(name)?;
    Ok(())
}

pub fn attr_str(loc: &Location, name: &str, value: &str) -> H5Result<()> {
    let v: VarLenUnicode = value
        .parse()
        .map_err(|e| hdf5::Error::from(format!("attribute {name}: {e:?}")))?;
    match loc.attr(name) {
        Ok(a) => a.write_scalar(&v),
        Err(_) => loc
            .new_attr::<VarLenUnicode>()
            .create(name)?
            .write_scalar(&v),
    }
}

pub fn attr<T: H5Type>(loc: &Location, name: &str, value: T) -> H5Result<()> {
    match loc.attr(name) {
        Ok(a) => a.write_scalar(&value),
        Err(_) => loc.new_attr::<T>().create(name)?.write_scalar(&value),
    }
}

pub fn attr_vec<T: H5Type>(loc: &Location, name: &str, values: &[T]) -> H5Result<()> {
    loc.new_attr::<T>()
        .shape(values.len())
        .create(name)?
        .write_raw(values)
}

pub fn read_attr_str(loc: &Location, name: &str) -> H5Result<String> {
    let v: VarLenUnicode = loc.attr(name)?.read_scalar()?;
    Ok(v.as_str().to_string())
}

/// Rows stored in a run's file: (the shortest dataset of /samples, the shortest of
/// /frames), the datasets of each group growing together (a reader, or a kill, may see
/// them differ by a row). What a checkpoint may claim at most.
pub fn stored_rows(file: &hdf5::File) -> H5Result<(u64, u64)> {
    fn shortest(g: &Group, acc: &mut Option<u64>) -> H5Result<()> {
        for name in g.member_names()? {
            if let Ok(ds) = g.dataset(&name) {
                let rows = ds.shape().first().copied().unwrap_or(0) as u64;
                *acc = Some(acc.map_or(rows, |a| a.min(rows)));
            } else if let Ok(sub) = g.group(&name) {
                shortest(&sub, acc)?;
            }
        }
        Ok(())
    }
    let mut rows = [None, None];
    for (k, name) in ["samples", "frames"].into_iter().enumerate() {
        shortest(&file.group(name)?, &mut rows[k])?;
    }
    Ok((rows[0].unwrap_or(0), rows[1].unwrap_or(0)))
}
