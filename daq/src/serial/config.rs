//! rig.toml: how the station reaches the cell (one multiplexing controller's port, or one port
//! per device), the safety limits it enforces itself, and what the analysis needs to know of
//! the cell and its grains. Every field is checked when the file is read, so a bad file fails
//! before anything moves, with the file, the field and what was expected.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::payload::{device, sample};
use crate::error::{DaqError, Result};
use crate::simulated::record::PhiGeometry;

/// The limits within which rig.toml's values keep the cell safe (docs/rig-protocol.md,
/// "rig.toml's limits"): a value beyond them would disable the interlock it configures.
pub mod limits {
    /// The handshake's wait per try, ms: 1 … 10 000.
    pub const HANDSHAKE_TIMEOUT_MS: [u64; 2] = [1, 10_000];
    /// Handshake tries: 1 … 10.
    pub const HANDSHAKE_TRIES: [u64; 2] = [1, 10];
    /// A command's wait for its response, ms: 1 … 1000 (the controllers answer within 100).
    pub const COMMAND_TIMEOUT_MS: [u64; 2] = [1, 1000];
    /// The watchdog, ms: 20 (two displacement frames) … 10 000.
    pub const WATCHDOG_MS: [u64; 2] = [20, 10_000];
    /// The gauge's range, N/m: above 0, at most what the wire's i32 µN/m carries.
    pub const GAUGE_RANGE_MAX_N_PER_M: f64 = i32::MAX as f64 * 1e-6;
    /// The displacement sensor's range, m: within what the wire's i32 nm carries.
    pub const DISPLACEMENT_MAX_M: f64 = i32::MAX as f64 * 1e-9;
    /// The gap's soft travel limits, m: 0 (the boundaries touching) … 10.
    pub const SOFT_LIMITS_M: [f64; 2] = [0.0, 10.0];
    /// The baud rate: 300 … 12 000 000.
    pub const BAUD: [u32; 2] = [300, 12_000_000];
}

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

pub use crate::run::interlock::SafetyConfig;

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

/// How closely an announced sample must agree with rig.toml's: 0.1 %, or 10⁻⁶ (SI) near 0.
const SAMPLE_TOLERANCE: (f64, f64) = (1e-3, 1e-6);

impl SampleConfig {
    /// The sample of a simulated rig's scene, as its engine counts Φ and with its μ: what
    /// `shearcell simrig` announces.
    pub fn of_scene(scene: &shearcell_sim::Scene) -> SampleConfig {
        let phi = crate::simulated::record::phi_geometry(scene);
        SampleConfig {
            grain_area_m2: phi.grain_area_m2,
            free_width_m: phi.free_width_m,
            gap_offset_m: phi.gap_offset_m,
            friction_coefficient: Some(scene.config.law.mu),
        }
    }

    /// The fields as the wire codes them ([`sample::FIELDS`]), μ where given.
    pub fn fields(&self) -> Vec<(u8, f64)> {
        [
            Some(self.grain_area_m2),
            Some(self.free_width_m),
            Some(self.gap_offset_m),
            self.friction_coefficient,
        ]
        .into_iter()
        .zip(1u8..)
        .filter_map(|(v, code)| v.map(|v| (code, v)))
        .collect()
    }

    /// Where the fields a controller `announced` disagree with these, one phrase per field
    /// naming both values (empty: they agree; a field not announced is not compared).
    pub fn disagreements(&self, announced: &[(u8, f64)]) -> Vec<String> {
        let mine = self.fields();
        let (relative, absolute) = SAMPLE_TOLERANCE;
        announced
            .iter()
            .filter_map(|&(code, theirs)| {
                let name = sample::name(code);
                match mine.iter().find(|(c, _)| *c == code) {
                    Some(&(_, ours)) => {
                        let agree = (ours - theirs).abs()
                            <= relative * ours.abs().max(theirs.abs()) + absolute;
                        (!agree)
                            .then(|| format!("{name}: rig.toml {ours}, the controller {theirs}"))
                    }
                    None => Some(format!("{name}: rig.toml none, the controller {theirs}")),
                }
            })
            .collect()
    }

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
        let text = shearcell_sim::toml_input::read_text(path).map_err(|source| DaqError::Io {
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
        let [lo, hi] = limits::BAUD;
        if !(lo..=hi).contains(&link.baud) {
            return bad("link.baud", format!("{}: expected {lo} … {hi}", link.baud));
        }
        for (field, v, [lo, hi]) in [
            (
                "link.handshake_timeout_ms",
                link.handshake_timeout_ms,
                limits::HANDSHAKE_TIMEOUT_MS,
            ),
            (
                "link.handshake_tries",
                u64::from(link.handshake_tries),
                limits::HANDSHAKE_TRIES,
            ),
            (
                "link.command_timeout_ms",
                link.command_timeout_ms,
                limits::COMMAND_TIMEOUT_MS,
            ),
            (
                "safety.watchdog_ms",
                self.safety.watchdog_ms,
                limits::WATCHDOG_MS,
            ),
        ] {
            if !(lo..=hi).contains(&v) {
                return bad(field, format!("{v}: expected {lo} … {hi}"));
            }
        }
        let s = &self.safety;
        let range = s.gauge_range_n_per_m;
        if !(range.is_finite() && range > 0.0 && range <= limits::GAUGE_RANGE_MAX_N_PER_M) {
            return bad(
                "safety.gauge_range_n_per_m",
                format!(
                    "{range} N/m: expected above 0 and at most {:.3} N/m (what the wire carries)",
                    limits::GAUGE_RANGE_MAX_N_PER_M
                ),
            );
        }
        let margin = s.over_pressure_margin_n_per_m;
        if !(margin.is_finite() && margin > 0.0 && margin <= range) {
            return bad(
                "safety.over_pressure_margin_n_per_m",
                format!(
                    "{margin} N/m: expected a margin above 0 and at most the gauge's range ({range} N/m)"
                ),
            );
        }
        let pairs = [
            (
                "safety.soft_limits_m",
                s.soft_limits_m,
                limits::SOFT_LIMITS_M,
            ),
            (
                "safety.displacement_range_m",
                s.displacement_range_m,
                [-limits::DISPLACEMENT_MAX_M, limits::DISPLACEMENT_MAX_M],
            ),
        ];
        for (field, pair, [min, max]) in pairs {
            let Some([lo, hi]) = pair else { continue };
            if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= min && hi <= max) {
                return bad(
                    field,
                    format!(
                        "[{lo}, {hi}] m: expected [min, max] with {min:.3} ≤ min < max ≤ {max:.3}"
                    ),
                );
            }
        }
        if let Some(sample) = self.sample {
            let positive = |v: f64| v.is_finite() && v > 0.0;
            let at_least_0 = |v: f64| v.is_finite() && v >= 0.0;
            for (field, v, ok, expected) in [
                (
                    "sample.grain_area_m2",
                    sample.grain_area_m2,
                    positive(sample.grain_area_m2),
                    "above 0",
                ),
                (
                    "sample.free_width_m",
                    sample.free_width_m,
                    positive(sample.free_width_m),
                    "above 0",
                ),
                (
                    "sample.gap_offset_m",
                    sample.gap_offset_m,
                    at_least_0(sample.gap_offset_m),
                    "0 or more",
                ),
                (
                    "sample.friction_coefficient",
                    sample.friction_coefficient.unwrap_or(0.0),
                    sample.friction_coefficient.is_none_or(at_least_0),
                    "0 or more",
                ),
            ] {
                if !ok {
                    return bad(field, format!("{v}: expected a finite number {expected}"));
                }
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

    /// What rig.toml's field `field = value` (in `[section]`) says when it is refused.
    fn refused(section: &str, field: &str, value: &str) -> String {
        let text = if section == "link" {
            format!("[link]\nport = \"a\"\n{field} = {value}\n")
        } else {
            format!("[link]\nport = \"a\"\n[{section}]\n{field} = {value}\n")
        };
        err(&text)
    }

    /// The reviewer's file: every value that would disable an interlock is refused, naming the
    /// file, the field and what was expected.
    #[test]
    fn values_that_disable_safety_are_refused() {
        for (section, field, value, expected) in [
            ("safety", "gauge_range_n_per_m", "nan", "expected above 0"),
            ("safety", "gauge_range_n_per_m", "inf", "expected above 0"),
            ("safety", "gauge_range_n_per_m", "0.0", "expected above 0"),
            (
                "safety",
                "gauge_range_n_per_m",
                "5000.0",
                "at most 2147.484 N/m",
            ),
            (
                "safety",
                "over_pressure_margin_n_per_m",
                "1e308",
                "at most the gauge's range (1000 N/m)",
            ),
            ("safety", "over_pressure_margin_n_per_m", "nan", "above 0"),
            ("safety", "over_pressure_margin_n_per_m", "0.0", "above 0"),
            ("safety", "over_pressure_margin_n_per_m", "-1.0", "above 0"),
            (
                "safety",
                "watchdog_ms",
                "99999999999",
                "99999999999: expected 20 … 10000",
            ),
            ("safety", "watchdog_ms", "5", "expected 20 … 10000"),
            ("safety", "soft_limits_m", "[0.4, nan]", "min < max"),
            ("safety", "soft_limits_m", "[-inf, 0.5]", "min < max"),
            ("safety", "soft_limits_m", "[0.5, 0.4]", "min < max"),
            ("safety", "soft_limits_m", "[-0.1, 0.4]", "0 ≤ min"),
            ("safety", "soft_limits_m", "[0.1, 40.0]", "max ≤ 10"),
            (
                "safety",
                "displacement_range_m",
                "[-0.01, inf]",
                "min < max",
            ),
            (
                "safety",
                "displacement_range_m",
                "[-5.0, 0.01]",
                "-2.147 ≤ min",
            ),
            (
                "safety",
                "displacement_range_m",
                "[0.01, 0.01]",
                "min < max",
            ),
            (
                "sample",
                "gap_offset_m",
                "nan",
                "expected a finite number 0 or more",
            ),
            (
                "sample",
                "free_width_m",
                "inf",
                "expected a finite number above 0",
            ),
            (
                "sample",
                "grain_area_m2",
                "-1.0",
                "expected a finite number above 0",
            ),
            ("sample", "friction_coefficient", "nan", "0 or more"),
            ("link", "command_timeout_ms", "60000", "expected 1 … 1000"),
            ("link", "command_timeout_ms", "0", "expected 1 … 1000"),
            (
                "link",
                "handshake_timeout_ms",
                "99999999",
                "expected 1 … 10000",
            ),
            ("link", "handshake_tries", "1000", "expected 1 … 10"),
            ("link", "baud", "0", "expected 300 … 12000000"),
        ] {
            let mut text = refused(section, field, value);
            if section == "sample" {
                // The sample's required fields, with the one under test replaced.
                let mut fields = vec![("grain_area_m2", "0.4"), ("free_width_m", "1.0")];
                fields.retain(|(f, _)| *f != field);
                fields.push((field, value));
                let body: Vec<String> = fields.iter().map(|(f, v)| format!("{f} = {v}")).collect();
                text = err(&format!(
                    "[link]\nport = \"a\"\n[sample]\n{}\n",
                    body.join("\n")
                ));
            }
            let at = format!("rig.toml: {section}.{field}: ");
            assert!(
                text.starts_with(&at) && text.contains(expected),
                "{section}.{field} = {value}: {text}"
            );
        }
    }

    #[test]
    fn the_shipped_limits_are_accepted_at_their_edges() {
        for (section, field, value) in [
            ("safety", "watchdog_ms", "10000"),
            ("safety", "watchdog_ms", "20"),
            ("safety", "over_pressure_margin_n_per_m", "1000.0"),
            ("safety", "soft_limits_m", "[0.0, 10.0]"),
            ("link", "command_timeout_ms", "1000"),
            ("link", "handshake_timeout_ms", "10000"),
        ] {
            assert_eq!(
                refused(section, field, value),
                "accepted",
                "{field} = {value}"
            );
        }
    }

    #[test]
    fn an_announced_sample_is_compared_field_by_field() {
        let ours = SampleConfig {
            grain_area_m2: 0.4650,
            free_width_m: 0.6,
            gap_offset_m: 0.0,
            friction_coefficient: None,
        };
        // Within 0.1 %: agreed; μ announced but not in rig.toml: named.
        let d = ours.disagreements(&[(1, 0.46496), (2, 0.6), (3, 0.0), (4, 0.5)]);
        assert_eq!(
            d,
            vec!["friction_coefficient: rig.toml none, the controller 0.5"]
        );
        let d = ours.disagreements(&[(1, 0.3982), (3, 0.005)]);
        assert_eq!(
            d,
            vec![
                "grain_area_m2: rig.toml 0.465, the controller 0.3982",
                "gap_offset_m: rig.toml 0, the controller 0.005"
            ]
        );
        assert!(
            ours.disagreements(&[]).is_empty(),
            "a controller that announces none"
        );
    }
}
