//! Binary little-endian PLY with float x y z and uchar red green blue.

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// Writes points and their colours; every failure names the file.
pub fn write_ply(path: &Path, points: &[([f32; 3], [u8; 3])]) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    let mut body = || -> std::io::Result<()> {
        write!(
            out,
            "ply\nformat binary_little_endian 1.0\ncomment sightline cloud, base frame, metres\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n\
             property uchar blue\nend_header\n",
            points.len()
        )?;
        for (p, c) in points {
            for v in p {
                out.write_all(&v.to_le_bytes())?;
            }
            out.write_all(c)?;
        }
        out.flush()
    };
    body().with_context(|| format!("writing {}", path.display()))
}
