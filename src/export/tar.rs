//! A minimal, deterministic POSIX ustar writer (regular files only, mode 0644, uid/gid 0,
//! mtime 0), enough for WebDataset shards, and the NumPy `.npy` (version 1.0) encoding of
//! little-endian arrays.

use std::io::{self, Write};

/// Appends one file entry.
pub fn append<W: Write>(w: &mut W, name: &str, data: &[u8]) -> io::Result<u64> {
    if name.len() > 100 || !name.is_ascii() {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("tar entry name too long or not ASCII: {name}")));
    }
    let mut h = [0u8; 512];
    h[..name.len()].copy_from_slice(name.as_bytes());
    let octal = |h: &mut [u8; 512], at: usize, len: usize, v: u64| {
        let s = format!("{v:0width$o}", width = len - 1);
        h[at..at + len - 1].copy_from_slice(s.as_bytes());
    };
    octal(&mut h, 100, 8, 0o644);
    octal(&mut h, 108, 8, 0);
    octal(&mut h, 116, 8, 0);
    octal(&mut h, 124, 12, data.len() as u64);
    octal(&mut h, 136, 12, 0);
    h[156] = b'0';
    h[257..263].copy_from_slice(b"ustar\0");
    h[263..265].copy_from_slice(b"00");
    // Checksum: the header's byte sum with the checksum field taken as spaces.
    h[148..156].copy_from_slice(b"        ");
    let sum: u32 = h.iter().map(|&b| u32::from(b)).sum();
    let s = format!("{sum:06o}\0 ");
    h[148..156].copy_from_slice(s.as_bytes());
    w.write_all(&h)?;
    w.write_all(data)?;
    let pad = (512 - data.len() % 512) % 512;
    w.write_all(&vec![0u8; pad])?;
    Ok(512 + data.len() as u64 + pad as u64)
}

/// The two zero blocks that end an archive.
pub fn finish<W: Write>(w: &mut W) -> io::Result<u64> {
    w.write_all(&[0u8; 1024])?;
    Ok(1024)
}

/// Size of an entry in the archive.
pub fn entry_size(data_len: usize) -> u64 {
    512 + data_len.div_ceil(512) as u64 * 512
}

/// `.npy` bytes of a C-order array; `descr` is `<f4`, `|u1`, ...
pub fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

pub fn npy_f32(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    npy("<f4", shape, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tar_headers_are_ustar_with_valid_checksums() {
        let mut buf = Vec::new();
        let n = append(&mut buf, "a.json", b"{}").unwrap();
        assert_eq!(n, 1024);
        assert_eq!(buf.len(), 1024);
        assert_eq!(&buf[257..262], b"ustar");
        let stored = u32::from_str_radix(std::str::from_utf8(&buf[148..154]).unwrap(), 8).unwrap();
        let mut h = buf[..512].to_vec();
        h[148..156].copy_from_slice(b"        ");
        assert_eq!(stored, h.iter().map(|&b| u32::from(b)).sum::<u32>());
        assert_eq!(entry_size(2), 1024);
        assert_eq!(entry_size(512), 1024);
        assert!(append(&mut buf, &"x".repeat(101), b"").is_err());
    }

    #[test]
    fn npy_header_is_aligned() {
        let b = npy_f32(&[2, 3], &[0.0; 6]);
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0);
        assert!(std::str::from_utf8(&b[10..10 + hl]).unwrap().contains("'shape': (2, 3)"));
        assert_eq!(b.len(), 10 + hl + 24);
    }
}
