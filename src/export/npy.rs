//! NumPy `.npy` files (format version 1.0), little-endian, C order: `float32` heightmaps and
//! clearance maps, `uint8` voxel grids. `numpy.load` reads them directly.

use std::io::Write;

/// An element type `.npy` files can hold.
pub trait NpyElement: Copy {
    /// NumPy's `descr` string (`<f4`, `|u1`).
    const DESCR: &'static str;
    /// Appends the little-endian bytes of `self`.
    fn push_le(self, out: &mut Vec<u8>);
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn push_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl NpyElement for u8 {
    const DESCR: &'static str = "|u1";
    fn push_le(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}

/// Writes `data` (C order, `shape.iter().product()` elements) as a `.npy` array.
pub fn write_npy<T: NpyElement>(
    w: &mut dyn Write,
    shape: &[usize],
    data: &[T],
) -> std::io::Result<()> {
    if shape.iter().product::<usize>() != data.len() {
        return Err(std::io::Error::other(format!(
            "npy shape {shape:?} does not match {} elements",
            data.len()
        )));
    }
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let dims = match dims.len() {
        1 => format!("{},", dims[0]),
        _ => dims.join(", "),
    };
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': ({dims}), }}",
        T::DESCR
    );
    // magic (6) + version (2) + length (2) + header + '\n', padded to a multiple of 64
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    let len = u16::try_from(header.len()).map_err(std::io::Error::other)?;
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    if T::DESCR == "|u1" {
        out.reserve(data.len());
    }
    for &v in data {
        v.push_le(&mut out);
    }
    w.write_all(&out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_data_follows() {
        let mut out = Vec::new();
        write_npy(
            &mut out,
            &[2, 3],
            &[1.0f32, 2.0, 3.0, 4.0, 5.0, f32::INFINITY],
        )
        .unwrap();
        assert_eq!(&out[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([out[8], out[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&out[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(header.ends_with('\n'));
        let data = &out[10 + hlen..];
        assert_eq!(data.len(), 24);
        assert_eq!(
            f32::from_le_bytes(data[20..24].try_into().unwrap()),
            f32::INFINITY
        );
        let mut one = Vec::new();
        write_npy(&mut one, &[3], &[1u8, 0, 1]).unwrap();
        assert!(
            String::from_utf8_lossy(&one).contains("'|u1', 'fortran_order': False, 'shape': (3,)")
        );
        assert!(write_npy(&mut one, &[2, 2], &[1u8]).is_err());
    }
}
