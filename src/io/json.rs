//! JSON output: writes any serde value, pretty-printed, atomically. Knows no pipeline type.

use crate::error::{Error, Result};
use std::path::Path;

/// Writes `value` as pretty JSON to `path` (temporary file, then rename).
pub fn write<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    super::atomic_write(path, |file| {
        let mut w = std::io::BufWriter::new(file);
        serde_json::to_writer_pretty(&mut w, value)
            .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
        std::io::Write::write_all(&mut w, b"\n").map_err(|e| Error::io(path, e))?;
        std::io::Write::flush(&mut w).map_err(|e| Error::io(path, e))
    })
}
