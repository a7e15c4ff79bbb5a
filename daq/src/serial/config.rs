//! rig.toml: how the station reaches the cell (one multiplexing controller's port, or one port
//! per device), the safety limits it enforces itself, and what the analysis needs to know of
//! the cell and its grains. Every field is checked when the file is read, so a bad file fails
//! before anything moves, with the file, the field and what was expected.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::payload::device;
use crate::error::{DaqError, Result};
use crate::sim_record::PhiGeometry;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// Which cell this is (recorded in the log's `run` metadata).
    #[serde(default = "default_name")]
    pub name: String,
    /// The serial links.
    pub link: LinkConfig,
    /// The station's own interlocks.
    #[serde(default)]
    pub safety: SafetyConfig,
    /// The cell and its grains, for Φ (optional: without it the analysis has no Φ).
    #[serde(default)]
    pub sample: Option<SampleConfig>,
    /// Where the file came from (not in the file).
    #[serde(skip)]
    pub source: String,
}

fn default_name() -> String {
    "shear cell".to_string()
}

/// The links to the controllers.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// One multiplexing controller carrying every device on this port.
    #[serde(default)]
    pub port: Option<String>,
    /// One port per device: stage, gauge, sensor, clamps, drive.
    #[serde(default)]
    pub ports: BTreeMap<String, String>,
    /// Baud rate. Default 921 600 (docs/rig-protocol.md: twice what 10 kHz needs).
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// How long to wait for each handshake answer, ms. Default 1000.
    #[serde(default = "default_handshake_ms")]
    pub handshake_timeout_ms: u64,
    /// Handshake tries before the connection is refused. Default 3.
    #[serde(default = "default_tries")]
    pub handshake_tries: u32,
    /// How long to wait for a command's response before resending it once, ms. Default 100.
    #[serde(default = "default_command_ms")]
    pub command_timeout_ms: u64,
}

fn default_baud() -> u32 {
    921_600
}
fn default_handshake_ms() -> u64 {
    1000
}
fn default_tries() -> u32 {
    3
}
fn default_command_ms() -> u64 {
    100
}

/// The interlocks the station enforces on what it receives.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// The gauge may exceed the protocol's P_max by this much before the stage is stopped,
    /// N/m. Default 30 (10% of the cell's 300 N/m).
    #[serde(default = "default_margin")]
    pub over_pressure_margin_n_per_m: f64,
    /// The gap's soft travel limits [min, max], m (default: none).
    #[serde(default)]
    pub soft_limits_m: Option<[f64; 2]>,
    /// No displacement frame for this long stops all motion, ms; a lost port is reopened
    /// until then. Default 500.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: u64,
    /// The displacement sensor's range [min, max], m: a sample outside is counted and reported
    /// as out of range (recorded as measured, never clipped). Default: none (a simulated rig's
    /// sensor follows the boundary through the whole training, centimetres).
    #[serde(default)]
    pub displacement_range_m: Option<[f64; 2]>,
    /// The force gauge's range, N/m (a reading above it is out of range). Default 1000.
    #[serde(default = "default_gauge_range")]
    pub gauge_range_n_per_m: f64,
}

fn default_margin() -> f64 {
    30.0
}
fn default_watchdog_ms() -> u64 {
    500
}
fn default_gauge_range() -> f64 {
    1000.0
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            over_pressure_margin_n_per_m: default_margin(),
            soft_limits_m: None,
            watchdog_ms: default_watchdog_ms(),
            displacement_range_m: None,
            gauge_range_n_per_m: default_gauge_range(),
        }
    }
}

/// The cell and the grains in it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleConfig {
    /// Area of the grains, m².
    pub grain_area_m2: f64,
    /// Width of the cell between its side walls, m.
    pub free_width_m: f64,
    /// The gap less the grains' free height (the boundaries' rows), m.
    #[serde(default)]
    pub gap_offset_m: f64,
    /// The grains' friction coefficient μ, as measured (the analysis groups runs by it).
    #[serde(default)]
    pub friction_coefficient: Option<f64>,
}

impl SampleConfig {
    /// As the analysis counts Φ.
    pub fn phi_geometry(&self) -> PhiGeometry {
        PhiGeometry {
            grain_area_m2: self.grain_area_m2,
            free_width_m: self.free_width_m,
            gap_offset_m: self.gap_offset_m,
        }
    }
}

/// One port and the devices it carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortPlan {
    /// The port's path.
    pub path: String,
    /// Its devices.
    pub devices: Vec<u8>,
}

impl RigConfig {
    /// The configuration of a simulated rig on one port, with the defaults (`run --port`).
    pub fn on_port(path: &str) -> RigConfig {
        RigConfig {
            name: default_name(),
            link: LinkConfig {
                port: Some(path.to_string()),
                ports: BTreeMap::new(),
                baud: default_baud(),
                handshake_timeout_ms: default_handshake_ms(),
                handshake_tries: default_tries(),
                command_timeout_ms: default_command_ms(),
            },
            safety: SafetyConfig::default(),
            sample: None,
            source: "--port".to_string(),
        }
    }

    /// Read and check rig.toml.
    pub fn parse(text: &str, file: &str) -> Result<RigConfig> {
        let mut config: RigConfig = shearcell_sim::toml_input::parse_toml(text)
            .map_err(|e| DaqError::invalid(file, e.field, e.message))?;
        config.source = file.to_string();
        config.check()?;
        Ok(config)
    }

    /// Read and check the file at `path`.
    pub fn load(path: &std::path::Path) -> Result<RigConfig> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DaqError::Io {
            path: file.clone(),
            source,
        })?;
        RigConfig::parse(&text, &file)
    }

    fn check(&self) -> Result<()> {
        let bad =
            |field: &str, message: String| Err(DaqError::invalid(&self.source, field, message));
        let link = &self.link;
        match (&link.port, link.ports.is_empty()) {
            (Some(_), false) => {
                return bad(
                    "link",
                    "give either port (one multiplexing controller) or ports (one per device), not both".into(),
                )
            }
            (None, true) => {
                return bad(
                    "link",
                    "no port: give port = \"/dev/…\" or ports = { stage = …, gauge = …, sensor = …, clamps = …, drive = … }".into(),
                )
            }
            _ => {}
        }
        for name in link.ports.keys() {
            if device::from_name(name).is_none() {
                return bad(
                    &format!("link.ports.{name}"),
                    "unknown device: expected stage, gauge, sensor, clamps or drive".into(),
                );
            }
        }
        if !link.ports.is_empty() {
            for d in device::ALL {
                if !link.ports.contains_key(device::name(d)) {
                    return bad(
                        "link.ports",
                        format!(
                            "no port for the {}: every device needs one",
                            device::name(d)
                        ),
                    );
                }
            }
        }
        if link.baud == 0 {
            return bad("link.baud", "must be above 0".into());
        }
        for (field, v) in [
            ("link.handshake_timeout_ms", link.handshake_timeout_ms),
            ("link.command_timeout_ms", link.command_timeout_ms),
            ("safety.watchdog_ms", self.safety.watchdog_ms),
            ("link.handshake_tries", u64::from(link.handshake_tries)),
        ] {
            if v == 0 {
                return bad(field, "must be above 0".into());
            }
        }
        let s = &self.safety;
        if !(s.over_pressure_margin_n_per_m.is_finite() && s.over_pressure_margin_n_per_m >= 0.0) {
            return bad(
                "safety.over_pressure_margin_n_per_m",
                format!(
                    "{} N/m: expected a margin ≥ 0",
                    s.over_pressure_margin_n_per_m
                ),
            );
        }
        for (field, [lo, hi]) in [
            (
                "safety.soft_limits_m",
                s.soft_limits_m.unwrap_or([0.0, 1.0]),
            ),
            (
                "safety.displacement_range_m",
                s.displacement_range_m.unwrap_or([0.0, 1.0]),
            ),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return bad(
                    field,
                    format!("[{lo}, {hi}]: expected [min, max] with min < max"),
                );
            }
        }
        if let Some(sample) = self.sample {
            if !(sample.grain_area_m2 > 0.0 && sample.free_width_m > 0.0) {
                return bad(
                    "sample",
                    "grain_area_m2 and free_width_m must be above 0".into(),
                );
            }
        }
        Ok(())
    }

    /// The ports to open and the devices on each.
    pub fn ports(&self) -> Vec<PortPlan> {
        match &self.link.port {
            Some(path) => vec![PortPlan {
                path: path.clone(),
                devices: device::ALL.to_vec(),
            }],
            None => self
                .link
                .ports
                .iter()
                .filter_map(|(name, path)| {
                    device::from_name(name).map(|d| PortPlan {
                        path: path.clone(),
                        devices: vec![d],
                    })
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        match RigConfig::parse(text, "rig.toml") {
            Ok(_) => String::from("accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_full_file_reads() {
        let c = RigConfig::parse(
            "name = \"cell\"\n[link]\nports = { stage = \"a\", gauge = \"b\", sensor = \"c\", clamps = \"d\", drive = \"e\" }\n[safety]\nsoft_limits_m = [0.01, 0.2]\n[sample]\ngrain_area_m2 = 0.01\nfree_width_m = 0.5\n",
            "rig.toml",
        );
        let c = c.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.ports().len(), 5);
        assert_eq!(c.safety.watchdog_ms, 500);
        assert_eq!(c.link.baud, 921_600);
    }

    #[test]
    fn bad_files_name_the_field() {
        assert!(err("[link]\n").contains("rig.toml: link: no port"));
        assert!(err("[link]\nport = \"a\"\nports = { stage = \"b\" }\n").contains("not both"));
        assert!(err("[link]\nports = { stage = \"b\" }\n").contains("no port for the gauge"));
        assert!(err("[link]\nports = { piston = \"b\" }\n").contains("link.ports.piston"));
        assert!(
            err("[link]\nport = \"a\"\n[safety]\nsoft_limits_m = [2, 1]\n")
                .contains("safety.soft_limits_m")
        );
        assert!(err("[link]\nport = \"a\"\n[safety]\nwatchdog_ms = 0\n").contains("watchdog_ms"));
        assert!(err("[link]\nport = \"a\"\nspeed = 3\n").contains("speed"));
    }
}
