//! Memory-mapping of input files: the only `unsafe` in the library (the binary has more, in
//! `main.rs`: an allocator tunable and a global allocator that advises huge pages).

use crate::error::{Error, Result};
use std::path::Path;

/// A read-only view of a whole file.
pub struct Mapped {
    map: Option<memmap2::Mmap>,
}

impl Mapped {
    /// Maps `path` read-only. Empty files are represented without a mapping.
    pub fn open(path: &Path) -> Result<Mapped> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        if len == 0 {
            return Ok(Mapped { map: None });
        }
        // SAFETY: the mapping is read-only and private to this process. hagg never writes to its
        // inputs (an output path equal to the input is refused), so the only way the bytes can
        // change under us is another process truncating or rewriting the file while we read it,
        // which every mmap-based reader (PDAL, CloudCompare) accepts as the user's responsibility.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
        Ok(Mapped { map: Some(map) })
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        self.map.as_deref().unwrap_or(&[])
    }
}
