//! Recovering a SWMR file killed hard. HDF5 marks a file open for writing in its
//! superblock (version 3: the "file consistency flags" byte) and refuses a later normal
//! open until the mark is cleared; `h5clear -s` (hdf5-tools) clears it. `vesica resume`
//! does the same by itself, under the output's lock (no writer can be alive): the flags
//! byte set to 0 and the superblock's checksum (Jenkins' lookup3, as HDF5 computes it)
//! written anew. Nothing else in the file changes; the rows after the last flush are cut
//! by the resume as after any kill.

use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

const SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// HDF5's `H5_checksum_lookup3` (Bob Jenkins' hashlittle, byte by byte).
pub fn lookup3(key: &[u8], initval: u32) -> u32 {
    let mut a: u32 = 0xdead_beef_u32
        .wrapping_add(key.len() as u32)
        .wrapping_add(initval);
    let (mut b, mut c) = (a, a);
    let word = |k: &[u8]| -> u32 {
        k.iter()
            .enumerate()
            .fold(0u32, |w, (i, &x)| w.wrapping_add((x as u32) << (8 * i)))
    };
    let mut k = key;
    while k.len() > 12 {
        a = a.wrapping_add(word(&k[0..4]));
        b = b.wrapping_add(word(&k[4..8]));
        c = c.wrapping_add(word(&k[8..12]));
        // mix(a, b, c)
        a = a.wrapping_sub(c);
        a ^= c.rotate_left(4);
        c = c.wrapping_add(b);
        b = b.wrapping_sub(a);
        b ^= a.rotate_left(6);
        a = a.wrapping_add(c);
        c = c.wrapping_sub(b);
        c ^= b.rotate_left(8);
        b = b.wrapping_add(a);
        a = a.wrapping_sub(c);
        a ^= c.rotate_left(16);
        c = c.wrapping_add(b);
        b = b.wrapping_sub(a);
        b ^= a.rotate_left(19);
        a = a.wrapping_add(c);
        c = c.wrapping_sub(b);
        c ^= b.rotate_left(4);
        b = b.wrapping_add(a);
        k = &k[12..];
    }
    if k.is_empty() {
        return c;
    }
    a = a.wrapping_add(word(&k[..k.len().min(4)]));
    if k.len() > 4 {
        b = b.wrapping_add(word(&k[4..k.len().min(8)]));
    }
    if k.len() > 8 {
        c = c.wrapping_add(word(&k[8..]));
    }
    // final(a, b, c)
    c ^= b;
    c = c.wrapping_sub(b.rotate_left(14));
    a ^= c;
    a = a.wrapping_sub(c.rotate_left(11));
    b ^= a;
    b = b.wrapping_sub(a.rotate_left(25));
    c ^= b;
    c = c.wrapping_sub(b.rotate_left(16));
    a ^= c;
    a = a.wrapping_sub(c.rotate_left(4));
    b ^= a;
    b = b.wrapping_sub(a.rotate_left(14));
    c ^= b;
    c = c.wrapping_sub(b.rotate_left(24));
    c
}

/// The superblock (version 2 or 3, at offset 0) and its length without the checksum:
/// None for another layout (an older superblock has no flags to clear).
fn superblock(path: &Path) -> std::io::Result<Option<(Vec<u8>, usize)>> {
    let mut f = std::fs::File::open(path)?;
    let mut head = vec![0u8; 64];
    let got = f.read(&mut head)?;
    head.truncate(got);
    if got < 12 || &head[..8] != SIGNATURE || !(head[8] == 2 || head[8] == 3) {
        return Ok(None);
    }
    let offsets = head[9] as usize;
    let body = 12 + 4 * offsets;
    if head.len() < body + 4 {
        return Ok(None);
    }
    Ok(Some((head, body)))
}

/// Whether `path` carries HDF5's "open for writing" mark (superblock v2/3, a valid
/// checksum, flags set).
pub fn is_marked(path: &Path) -> bool {
    match superblock(path) {
        Ok(Some((sb, body))) => {
            let stored = u32::from_le_bytes(sb[body..body + 4].try_into().unwrap());
            sb[11] != 0 && lookup3(&sb[..body], 0) == stored
        }
        _ => false,
    }
}

/// Clears the mark (see the module doc). Ok(false) if there was none. Call only with
/// the output's lock held.
pub fn clear_mark(path: &Path) -> std::io::Result<bool> {
    if !is_marked(path) {
        return Ok(false);
    }
    let Some((mut sb, body)) = superblock(path)? else {
        return Ok(false);
    };
    sb[11] = 0;
    let sum = lookup3(&sb[..body], 0).to_le_bytes();
    sb[body..body + 4].copy_from_slice(&sum);
    let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
    f.seek(SeekFrom::Start(0))?;
    f.write_all(&sb[..body + 4])?;
    f.sync_all()?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup3_matches_the_published_values() {
        // Bob Jenkins' test values for hashlittle.
        assert_eq!(lookup3(b"", 0), 0xdead_beef);
        assert_eq!(lookup3(b"Four score and seven years ago", 0), 0x1777_0551);
        assert_eq!(lookup3(b"Four score and seven years ago", 1), 0xcd62_8161);
    }
}
