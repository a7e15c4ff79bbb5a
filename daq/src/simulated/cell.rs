//! A simulated rig's file: a scene, and in its `[rig]` table the fidelity the rig runs it at.
//! The table is the station's, not the engine's: it is read here and blanked (line for line, so
//! the engine's errors keep their line numbers) before the rest goes to the engine as a scene.
//! The kinematic rig simulates no pack, so its file needs nothing but `[rig]`.

use std::path::Path;

use serde::Deserialize;
use shearcell_sim::Scene;

use crate::error::{DaqError, Result};

/// Fidelities of the simulated rig.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fidelity {
    /// No physics: commands echoed, synthetic signals (plumbing tests).
    Kinematic,
    /// A cheap phenomenological pack.
    Analytic,
    /// The full engine.
    #[default]
    Dem,
}

impl Fidelity {
    /// The rig backend as the log's `run` record names it.
    pub fn backend(self) -> &'static str {
        match self {
            Fidelity::Kinematic => "simulated/kinematic",
            Fidelity::Analytic => "simulated/analytic",
            Fidelity::Dem => "simulated/dem",
        }
    }
}

/// The `[rig]` table.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigTable {
    #[serde(default)]
    fidelity: Fidelity,
}

/// What a simulated rig runs.
#[derive(Debug, Clone)]
pub enum SimulatedCell {
    /// The kinematic rig: no pack.
    Kinematic,
    /// A scene, run by the analytic model or the engine.
    Scene {
        /// [`Fidelity::Analytic`] or [`Fidelity::Dem`].
        fidelity: Fidelity,
        /// The scene, validated.
        scene: Box<Scene>,
        /// Its text as the engine read it (the `[rig]` table blanked), for the log.
        text: String,
    },
}

impl SimulatedCell {
    /// The fidelity.
    pub fn fidelity(&self) -> Fidelity {
        match self {
            SimulatedCell::Kinematic => Fidelity::Kinematic,
            SimulatedCell::Scene { fidelity, .. } => *fidelity,
        }
    }

    /// The scene, where there is one.
    pub fn scene(&self) -> Option<&Scene> {
        match self {
            SimulatedCell::Kinematic => None,
            SimulatedCell::Scene { scene, .. } => Some(scene),
        }
    }
}

/// The text of an input file at `path`; one that cannot be read says so as the engine does
/// (`FILE: cannot read`).
pub fn read_input(path: &Path) -> Result<String> {
    shearcell_sim::toml_input::read_text(path).map_err(|source| {
        DaqError::Scene(shearcell_sim::SimError::Io {
            file: path.to_path_buf(),
            source,
        })
    })
}

/// Read the simulated rig's file at `path`.
pub fn load(path: &Path) -> Result<SimulatedCell> {
    parse(&read_input(path)?, &path.display().to_string())
}

/// Read a simulated rig's file from its text; `source` names it in errors.
pub fn parse(text: &str, source: &str) -> Result<SimulatedCell> {
    let (fidelity, scene_text) = split_rig(text, source)?;
    if fidelity == Fidelity::Kinematic {
        let table: toml::Table = scene_text.parse().unwrap_or_default();
        if let Some(key) = table.keys().find(|k| *k != "name") {
            return Err(DaqError::invalid(
                source,
                key.as_str(),
                "the kinematic rig simulates no pack: its file holds `name` and [rig] only",
            ));
        }
        return Ok(SimulatedCell::Kinematic);
    }
    let scene = Scene::from_toml(&scene_text, source).map_err(DaqError::Scene)?;
    Ok(SimulatedCell::Scene {
        fidelity,
        scene: Box::new(scene),
        text: scene_text,
    })
}

/// An input file's top-level table; a file that is not TOML is refused by the engine's parser,
/// which says where, with the line.
pub fn parse_table(text: &str, source: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>()
        .map_err(|_| match Scene::from_toml(text, source) {
            Err(e) => DaqError::Scene(e),
            Ok(_) => DaqError::invalid(source, "", "not valid TOML"),
        })
}

/// The fidelity a file's `[rig]` table names (DEM without one) and the file's text with that
/// table blanked, line for line.
pub fn split_rig(text: &str, source: &str) -> Result<(Fidelity, String)> {
    let table = parse_table(text, source)?;
    let Some(rig) = table.get("rig") else {
        return Ok((Fidelity::Dem, text.to_string()));
    };
    let rig: RigTable = rig
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| DaqError::invalid(source, "rig", e.message()))?;
    let blanked = blank_rig_table(text);
    if blanked
        .parse::<toml::Table>()
        .map_or(true, |t| t.contains_key("rig"))
    {
        return Err(DaqError::invalid(
            source,
            "rig",
            "write the rig's fidelity as a table of its own: [rig] on a line, then fidelity = \"…\"",
        ));
    }
    Ok((rig.fidelity, blanked))
}

/// `text` with the lines of its `[rig]` table (the header up to the next header) emptied.
fn blank_rig_table(text: &str) -> String {
    let mut in_rig = false;
    let mut out = String::with_capacity(text.len());
    for line in text.split_inclusive('\n') {
        let head = line.trim_start();
        if head.starts_with('[') {
            let name = head
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            in_rig = name == "rig" && !head.starts_with("[[");
        }
        if in_rig {
            out.push_str(if line.ends_with('\n') { "\n" } else { "" });
        } else {
            out.push_str(line);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENE: &str = "name = \"s\"\n[rig]\nfidelity = \"analytic\"  # the model\n\n[cell]\nwidth = 20.0\nheight = 20.0\n[grains]\nkind = \"list\"\ndisks = [ { x = 10.0, y = 10.0 } ]\n";

    #[test]
    fn the_rig_table_is_read_and_blanked_line_for_line() {
        let (fidelity, text) = split_rig(SCENE, "s.toml").expect("split");
        assert_eq!(fidelity, Fidelity::Analytic);
        assert_eq!(text.lines().count(), SCENE.lines().count());
        assert!(!text.contains("fidelity") && text.contains("[cell]"));
        // An engine error names the line as in the file.
        let bad = SCENE.replace("height = 20.0", "height = \"tall\"");
        let err = parse(&bad, "s.toml").expect_err("refused").to_string();
        assert!(err.contains("(line 7)"), "{err}");
    }

    #[test]
    fn a_scene_without_a_rig_table_is_the_dem_rig_and_kinematic_needs_no_pack() {
        let plain = SCENE.replace("[rig]\nfidelity = \"analytic\"  # the model\n", "");
        assert_eq!(split_rig(&plain, "s").expect("split").0, Fidelity::Dem);
        let k = parse("name = \"k\"\n[rig]\nfidelity = \"kinematic\"\n", "k.toml").expect("ok");
        assert!(matches!(k, SimulatedCell::Kinematic));
        let err = parse(&SCENE.replace("analytic", "kinematic"), "k.toml")
            .expect_err("a pack on the kinematic rig")
            .to_string();
        assert!(
            err.contains("k.toml: cell: the kinematic rig simulates no pack"),
            "{err}"
        );
        let err = parse("[rig]\nfidelity = \"quantum\"\n", "q.toml").expect_err("bad fidelity");
        assert!(
            err.to_string()
                .starts_with("q.toml: rig: unknown variant `quantum`"),
            "{err}"
        );
        let err = parse("rig = { fidelity = \"dem\" }\n", "i.toml").expect_err("inline");
        assert!(err.to_string().contains("a table of its own"), "{err}");
    }
}
