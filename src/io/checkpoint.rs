//! Checkpoints: the complete state of a run (spheres, contact histories, walls' clock, step, energy books) and the
//! scene it came from, in `checkpoint.json`, written atomically; `wgdem resume DIR` continues from it.
use super::output::{OutputError, atomic_write_with};
use crate::engine::EngineState;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Checkpoints of another format version are refused. Version 2 (2026-12-17): spheres carry no orientation and the
/// GPU contact histories are three words an entry. Version 3 (2026-12-17): a GPU list entry's partner word flags
/// the entries whose history may be nonzero (`gpu::HELD`). Version 4 (2026-12-23): the engine's state sits under
/// `state.state` beside its `kind`. Version 5 (2026-12-25): every record is an object with named fields
/// (`engine::state`: contacts, wall and mesh contacts, clumps, bonds, servos, the GPU's buffers), and a CPU state
/// holds the positions its neighbour list was built at. A GPU state whose lists are `"offsets"` (n + 1) rather than
/// `"ranges"` is still converted (`GpuEngine::restore_state`).
pub const FORMAT_VERSION: u32 = 5;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format_version: u32,
    /// The scene file as given, and its text (re-parsed on resume; CSV paths stay relative to the file).
    pub scene_file: PathBuf,
    pub scene_text: String,
    /// The engine's label when it was written.
    pub engine: String,
    pub state: EngineState,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot read the checkpoint: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a wgdem checkpoint: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: checkpoint format version {found}, this wgdem reads version {FORMAT_VERSION}")]
    Version { path: PathBuf, found: u32 },
    #[error("{path}: {message}")]
    Mismatch { path: PathBuf, message: String },
    #[error(transparent)]
    Write(#[from] OutputError),
}

pub fn path_in(dir: &Path) -> PathBuf {
    dir.join("checkpoint.json")
}

/// Written streamed: a checkpoint of 1e7 spheres is gigabytes of text, never held in memory whole.
pub fn write(dir: &Path, checkpoint: &Checkpoint) -> Result<(), CheckpointError> {
    atomic_write_with(&path_in(dir), |w| {
        serde_json::to_writer(w, checkpoint).map_err(std::io::Error::other)
    })?;
    Ok(())
}

/// Read streamed, twice: the format version first (the rest skipped), so that an incompatible layout is named as
/// such, then the whole.
pub fn read(dir: &Path) -> Result<Checkpoint, CheckpointError> {
    let path = path_in(dir);
    let open = || {
        std::fs::File::open(&path)
            .map(|f| std::io::BufReader::with_capacity(1 << 20, f))
            .map_err(|source| CheckpointError::Read {
                path: path.clone(),
                source,
            })
    };
    let parse = |e: serde_json::Error| {
        if e.is_io() {
            CheckpointError::Read {
                path: path.clone(),
                source: e.into(),
            }
        } else {
            CheckpointError::Parse {
                path: path.clone(),
                message: e.to_string(),
            }
        }
    };
    #[derive(Deserialize)]
    struct Version {
        format_version: u32,
    }
    let v: Version = serde_json::from_reader(open()?).map_err(parse)?;
    if v.format_version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path,
            found: v.format_version,
        });
    }
    // The whole, with the path of the field a failure is in.
    let mut de = serde_json::Deserializer::from_reader(open()?);
    let whole = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        match parse(e.into_inner()) {
            CheckpointError::Parse { path, message } if field != "." => CheckpointError::Parse {
                path,
                message: format!("{field}: {message}"),
            },
            other => other,
        }
    })?;
    // Nothing may follow the checkpoint's object.
    de.end().map_err(parse)?;
    Ok(whole)
}
