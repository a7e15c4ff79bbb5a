//! `shearcell demo`'s campaign, embedded in the binary so that it runs on a machine with nothing
//! but the binary: written to `DIR/inputs/` and run from there (rerunning resumes it).

use std::path::{Path, PathBuf};

use shearcell_daq::error::{DaqError, Result};

/// The demo's files, as committed under campaigns/demo/.
const FILES: [(&str, &str); 3] = [
    (
        "campaign.toml",
        include_str!("../../campaigns/demo/campaign.toml"),
    ),
    (
        "scene.toml",
        include_str!("../../campaigns/demo/scene.toml"),
    ),
    (
        "protocol.toml",
        include_str!("../../campaigns/demo/protocol.toml"),
    ),
];

/// Write the demo's inputs under `out/inputs/`; returns its campaign file.
pub fn write_inputs(out: &Path) -> Result<PathBuf> {
    let inputs = out.join("inputs");
    std::fs::create_dir_all(&inputs).map_err(|source| DaqError::Io {
        path: inputs.display().to_string(),
        source,
    })?;
    for (name, text) in FILES {
        let path = inputs.join(name);
        std::fs::write(&path, text).map_err(|source| DaqError::Io {
            path: path.display().to_string(),
            source,
        })?;
    }
    Ok(inputs.join("campaign.toml"))
}
