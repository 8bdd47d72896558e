//! Output names: the extension decides the kind, a trajectory's frames are numbered
//! beside the named stem, and existing targets are refused unless --force.

use std::fs;
use std::path::{Path, PathBuf};

use super::{bad, Format, Kind};
use crate::error::InputError;

pub(super) fn ext_of(p: &Path) -> Option<String> {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

pub(super) fn check_name(out: &Path) -> Result<(), InputError> {
    if out.file_name().is_none() || out.as_os_str().to_string_lossy().ends_with('/') {
        return Err(bad(out, "not a file name"));
    }
    // A device or FIFO (`-o /dev/null`) is no name to add an extension to: refused,
    // rather than a regular file /dev/null.ply created beside it.
    if fs::metadata(out).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
        return Err(bad(
            out,
            "is a device or FIFO; export writes regular files (name one)",
        ));
    }
    Ok(())
}

pub(super) fn with_ext(out: &Path, ext: &str) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

pub(super) fn single_target(out: &Path, format: Format) -> Result<(PathBuf, Kind), InputError> {
    check_name(out)?;
    let e = ext_of(out);
    match (format, e.as_deref()) {
        (Format::Vtk, None) => Ok((with_ext(out, "vtp"), Kind::Vtp)),
        (Format::Vtk, Some("vtp")) => Ok((out.to_path_buf(), Kind::Vtp)),
        (Format::Vtk, Some("vtu")) => Ok((out.to_path_buf(), Kind::Vtu)),
        (Format::Vtk, Some("vtk")) => Ok((out.to_path_buf(), Kind::LegacyVtk)),
        (Format::Ply, None) => Ok((with_ext(out, "ply"), Kind::Ply)),
        (Format::Ply, Some("ply")) => Ok((out.to_path_buf(), Kind::Ply)),
        (Format::Xyz, None) => Ok((with_ext(out, "xyz"), Kind::Xyz)),
        (Format::Xyz, Some("xyz" | "extxyz")) => Ok((out.to_path_buf(), Kind::Xyz)),
        (Format::Xyz, Some(_)) => Err(bad(out, "XYZ export: name the output NAME.xyz")),
        (Format::Vtk, Some(_)) => Err(bad(
            out,
            "VTK export: name the output NAME.vtp (XML PolyData), NAME.vtu (XML \
             UnstructuredGrid) or NAME.vtk (legacy)",
        )),
        (Format::Ply, Some(_)) => Err(bad(out, "PLY export: name the output NAME.ply")),
        (Format::Xdmf, _) => unreachable!("XDMF is written by export_xdmf"),
    }
}

/// The stem of a series' frame files, their kind and, for the XML kinds, the collection.
pub(super) fn series_stem(
    out: &Path,
    format: Format,
) -> Result<(PathBuf, Kind, Option<PathBuf>), InputError> {
    check_name(out)?;
    let e = ext_of(out);
    let (stem, kind) = match (format, e.as_deref()) {
        (Format::Vtk, None) => (out.to_path_buf(), Kind::Vtp),
        (Format::Vtk, Some("vtp" | "pvd")) => (out.with_extension(""), Kind::Vtp),
        (Format::Vtk, Some("vtu")) => (out.with_extension(""), Kind::Vtu),
        (Format::Vtk, Some("vtk")) => (out.with_extension(""), Kind::LegacyVtk),
        (Format::Ply, None) => (out.to_path_buf(), Kind::Ply),
        (Format::Ply, Some("ply")) => (out.with_extension(""), Kind::Ply),
        (Format::Xyz, _) => unreachable!("all frames of XYZ go into one file"),
        (Format::Vtk, Some(_)) => {
            return Err(bad(
                out,
                "VTK export of all frames writes NAME.pvd and NAME_0000.vtp, ... (name the \
                 output NAME.pvd), NAME.pvd and NAME_0000.vtu, ... (NAME.vtu) or \
                 NAME_0000.vtk, ... (NAME.vtk)",
            ))
        }
        (Format::Ply, Some(_)) => {
            return Err(bad(
                out,
                "PLY export of all frames writes NAME_0000.ply, ...: name the output NAME.ply",
            ))
        }
        (Format::Xdmf, _) => unreachable!("XDMF is written by export_xdmf"),
    };
    let collection = kind.has_collection().then(|| with_ext(&stem, "pvd"));
    Ok((stem, kind, collection))
}

/// Refuses directories, and existing files unless `force`, before anything is written.
pub(super) fn check_targets(targets: &[PathBuf], force: bool) -> Result<(), InputError> {
    for t in targets {
        if let Ok(m) = fs::symlink_metadata(t) {
            if m.is_dir() {
                return Err(bad(t, "is a directory"));
            }
            if !force {
                return Err(bad(
                    t,
                    "already exists (use --force to overwrite); nothing written",
                ));
            }
        }
    }
    Ok(())
}
