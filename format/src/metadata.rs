//! The metadata records of a run, typed: each struct is written to and read from its MCAP
//! string map here and nowhere else (the keys of docs/log-format.md). An entry that is absent
//! reads as empty, 0 or None (older logs, other writers); one that is present must read as its
//! type, or the error names the record, the key, the text and what was expected.

use std::collections::BTreeMap;
use std::str::FromStr;

use crate::error::MetadataError;
use crate::phi::PhiGeometry;

/// An MCAP metadata record's entries.
pub type Entries = BTreeMap<String, String>;

/// A typed metadata record.
pub trait MetadataRecord: Sized {
    /// The record's name in the log.
    const NAME: &'static str;
    /// Its entries, as written.
    fn to_entries(&self) -> Entries;
    /// Read from its entries.
    fn from_entries(entries: &Entries) -> Result<Self, MetadataError>;
}

/// Reading one record's entries.
struct Reader<'a> {
    record: &'static str,
    entries: &'a Entries,
}

impl Reader<'_> {
    fn text(&self, key: &str) -> String {
        self.entries.get(key).cloned().unwrap_or_default()
    }
    fn parse<T: FromStr>(&self, key: &str, expected: &str) -> Result<Option<T>, MetadataError> {
        let Some(text) = self.entries.get(key) else {
            return Ok(None);
        };
        text.trim().parse().map(Some).map_err(|_| MetadataError {
            record: self.record.to_string(),
            key: key.to_string(),
            value: text.clone(),
            expected: expected.to_string(),
        })
    }
    fn number(&self, key: &str) -> Result<Option<f64>, MetadataError> {
        self.parse(key, "a number")
    }
    fn count<T: FromStr>(&self, key: &str) -> Result<Option<T>, MetadataError> {
        self.parse(key, "an unsigned integer")
    }
}

/// Writing one record's entries.
#[derive(Default)]
struct Writer(Entries);

impl Writer {
    fn put(&mut self, key: &str, value: impl ToString) -> &mut Self {
        self.0.insert(key.to_string(), value.to_string());
        self
    }
    fn put_some(&mut self, key: &str, value: Option<impl ToString>) -> &mut Self {
        if let Some(v) = value {
            self.put(key, v);
        }
        self
    }
}

/// `run`: what ran, when, on what.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunMeta {
    /// The run's id (the log file's stem).
    pub id: String,
    /// Wall-clock time of t_s = 0, ns since the Unix epoch.
    pub start_unix_nanos: u64,
    /// The recording software's version.
    pub software_version: String,
    /// `serial`, `simulated/kinematic`, `simulated/analytic` or `simulated/dem`.
    pub rig_backend: String,
    /// Who ran it.
    pub operator: String,
    /// The scene's or the cell's name.
    pub notes: String,
}

impl MetadataRecord for RunMeta {
    const NAME: &'static str = "run";
    fn to_entries(&self) -> Entries {
        let mut w = Writer::default();
        w.put("id", &self.id)
            .put("start_unix_nanos", self.start_unix_nanos)
            .put("software_version", &self.software_version)
            .put("rig_backend", &self.rig_backend)
            .put("operator", &self.operator)
            .put("notes", &self.notes);
        w.0
    }
    fn from_entries(entries: &Entries) -> Result<Self, MetadataError> {
        let r = Reader {
            record: Self::NAME,
            entries,
        };
        Ok(RunMeta {
            id: r.text("id"),
            start_unix_nanos: r.count("start_unix_nanos")?.unwrap_or(0),
            software_version: r.text("software_version"),
            rig_backend: r.text("rig_backend"),
            operator: r.text("operator"),
            notes: r.text("notes"),
        })
    }
}

/// `sample`: the grains and the cell. The simulated rig gives every field; the cell what
/// rig.toml's `[sample]` gives (Φ's geometry and μ, or nothing).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SampleMeta {
    /// Number of grains.
    pub grains: Option<u64>,
    /// The grains' distinct diameters, m, ascending.
    pub diameters_m: Option<Vec<f64>>,
    /// The grains' friction coefficient μ.
    pub friction_coefficient: Option<f64>,
    /// Area of the grains, m² (Φ's numerator).
    pub grain_area_m2: Option<f64>,
    /// Width between the side walls, m.
    pub free_width_m: Option<f64>,
    /// The gap less the grains' free height, m.
    pub gap_offset_m: Option<f64>,
    /// The cell's width, m.
    pub cell_width_m: Option<f64>,
    /// The cell's height, m.
    pub cell_height_m: Option<f64>,
    /// The simulation's unit of length, m.
    pub unit_length_m: Option<f64>,
    /// The simulation's unit of mass, kg.
    pub unit_mass_kg: Option<f64>,
    /// The simulation's unit of time, s.
    pub unit_time_s: Option<f64>,
}

impl SampleMeta {
    /// What Φ needs, when the record gives all of it.
    pub fn phi_geometry(&self) -> Option<PhiGeometry> {
        Some(PhiGeometry {
            grain_area_m2: self.grain_area_m2?,
            free_width_m: self.free_width_m?,
            gap_offset_m: self.gap_offset_m?,
        })
    }

    /// The record of Φ's geometry and μ alone (the cell's, from rig.toml).
    pub fn of_geometry(phi: PhiGeometry, friction_coefficient: Option<f64>) -> SampleMeta {
        SampleMeta {
            grain_area_m2: Some(phi.grain_area_m2),
            free_width_m: Some(phi.free_width_m),
            gap_offset_m: Some(phi.gap_offset_m),
            friction_coefficient,
            ..SampleMeta::default()
        }
    }
}

impl MetadataRecord for SampleMeta {
    const NAME: &'static str = "sample";
    fn to_entries(&self) -> Entries {
        let mut w = Writer::default();
        let diameters = self.diameters_m.as_ref().map(|d| {
            d.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        });
        w.put_some("grains", self.grains)
            .put_some("diameters_m", diameters)
            .put_some("friction_coefficient", self.friction_coefficient)
            .put_some("grain_area_m2", self.grain_area_m2)
            .put_some("free_width_m", self.free_width_m)
            .put_some("gap_offset_m", self.gap_offset_m)
            .put_some("cell_width_m", self.cell_width_m)
            .put_some("cell_height_m", self.cell_height_m)
            .put_some("unit_length_m", self.unit_length_m)
            .put_some("unit_mass_kg", self.unit_mass_kg)
            .put_some("unit_time_s", self.unit_time_s);
        w.0
    }
    fn from_entries(entries: &Entries) -> Result<Self, MetadataError> {
        let r = Reader {
            record: Self::NAME,
            entries,
        };
        let diameters_m = match entries.get("diameters_m") {
            None => None,
            Some(text) => Some(
                text.split_whitespace()
                    .map(str::parse)
                    .collect::<Result<Vec<f64>, _>>()
                    .map_err(|_| MetadataError {
                        record: Self::NAME.to_string(),
                        key: "diameters_m".to_string(),
                        value: text.clone(),
                        expected: "numbers separated by spaces".to_string(),
                    })?,
            ),
        };
        Ok(SampleMeta {
            grains: r.count("grains")?,
            diameters_m,
            friction_coefficient: r.number("friction_coefficient")?,
            grain_area_m2: r.number("grain_area_m2")?,
            free_width_m: r.number("free_width_m")?,
            gap_offset_m: r.number("gap_offset_m")?,
            cell_width_m: r.number("cell_width_m")?,
            cell_height_m: r.number("cell_height_m")?,
            unit_length_m: r.number("unit_length_m")?,
            unit_mass_kg: r.number("unit_mass_kg")?,
            unit_time_s: r.number("unit_time_s")?,
        })
    }
}

/// A record that is a file as read: `scene`, `protocol` or `rig`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SourceText {
    /// The file it was read from.
    pub source: String,
    /// Its text (in a campaign, as the run executed it).
    pub text: String,
}

impl SourceText {
    /// Its entries.
    pub fn to_entries(&self) -> Entries {
        let mut w = Writer::default();
        w.put("source", &self.source).put("text", &self.text);
        w.0
    }
    /// Read from its entries.
    pub fn from_entries(entries: &Entries) -> SourceText {
        SourceText {
            source: entries.get("source").cloned().unwrap_or_default(),
            text: entries.get("text").cloned().unwrap_or_default(),
        }
    }
}

/// The `scene` record's name (a [`SourceText`]).
pub const SCENE: &str = "scene";
/// The `protocol` record's name (a [`SourceText`] whose text is a [`crate::protocol::ProtocolSpec`]
/// as TOML: read it back with [`crate::protocol::parse_spec`]).
pub const PROTOCOL: &str = "protocol";
/// The `rig` record's name (a [`SourceText`]: rig.toml as read).
pub const RIG: &str = "rig";

/// What a campaign task does.
#[derive(Debug, Clone, PartialEq)]
pub enum CampaignTask {
    /// A training trajectory of `cycles` cycles.
    Training {
        /// Its cycles.
        cycles: u32,
    },
    /// A shear measurement branched from a training trajectory after n − 1 cycles.
    Measurement {
        /// The measurement's id.
        id: String,
        /// The paper's n.
        n: u32,
        /// γ̇, 1/s.
        shear_rate_per_s: f64,
        /// P_w, N/m.
        working_pressure_n_per_m: f64,
    },
}

/// `campaign`: where a campaign run belongs (docs/campaigns.md).
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignMeta {
    /// The campaign's name.
    pub name: String,
    /// Its file.
    pub file: String,
    /// The training trajectory (a measurement's: the one it branches from).
    pub trajectory: String,
    /// The realization.
    pub realization: u32,
    /// The seed.
    pub seed: u64,
    /// μ, where the campaign sets it.
    pub friction_coefficient: Option<f64>,
    /// Training or measurement.
    pub task: CampaignTask,
}

impl CampaignMeta {
    /// `training` or `measurement`.
    pub fn role(&self) -> &'static str {
        match self.task {
            CampaignTask::Training { .. } => "training",
            CampaignTask::Measurement { .. } => "measurement",
        }
    }
}

impl MetadataRecord for CampaignMeta {
    const NAME: &'static str = "campaign";
    fn to_entries(&self) -> Entries {
        let mut w = Writer::default();
        w.put("name", &self.name)
            .put("file", &self.file)
            .put("role", self.role())
            .put("trajectory", &self.trajectory)
            .put("realization", self.realization)
            .put("seed", self.seed)
            .put_some("friction_coefficient", self.friction_coefficient);
        match &self.task {
            CampaignTask::Training { cycles } => {
                w.put("cycles", cycles);
            }
            CampaignTask::Measurement {
                id,
                n,
                shear_rate_per_s,
                working_pressure_n_per_m,
            } => {
                w.put("measurement", id)
                    .put("n", n)
                    .put("branch_after_cycles", n.saturating_sub(1))
                    .put("shear_rate_per_s", shear_rate_per_s)
                    .put("working_pressure_n_per_m", working_pressure_n_per_m);
            }
        }
        w.0
    }
    fn from_entries(entries: &Entries) -> Result<Self, MetadataError> {
        let r = Reader {
            record: Self::NAME,
            entries,
        };
        let task = match entries.get("measurement") {
            Some(id) => CampaignTask::Measurement {
                id: id.clone(),
                n: r.count("n")?.unwrap_or(0),
                shear_rate_per_s: r.number("shear_rate_per_s")?.unwrap_or(0.0),
                working_pressure_n_per_m: r.number("working_pressure_n_per_m")?.unwrap_or(0.0),
            },
            None => CampaignTask::Training {
                cycles: r.count("cycles")?.unwrap_or(0),
            },
        };
        Ok(CampaignMeta {
            name: r.text("name"),
            file: r.text("file"),
            trajectory: r.text("trajectory"),
            realization: r.count("realization")?.unwrap_or(0),
            seed: r.count("seed")?.unwrap_or(0),
            friction_coefficient: r.number("friction_coefficient")?,
            task,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_through_their_entries() {
        let sample = SampleMeta {
            grains: Some(60),
            diameters_m: Some(vec![0.01, 0.014]),
            friction_coefficient: Some(0.5),
            ..SampleMeta::of_geometry(
                PhiGeometry {
                    grain_area_m2: 0.1,
                    free_width_m: 0.2,
                    gap_offset_m: 0.01,
                },
                None,
            )
        };
        let e = sample.to_entries();
        assert_eq!(e["diameters_m"], "0.01 0.014");
        assert_eq!(SampleMeta::from_entries(&e).unwrap(), sample);
        let campaign = CampaignMeta {
            name: "c".into(),
            file: "c.toml".into(),
            trajectory: "t0".into(),
            realization: 3,
            seed: 7,
            friction_coefficient: Some(0.5),
            task: CampaignTask::Measurement {
                id: "m1".into(),
                n: 2,
                shear_rate_per_s: 0.1,
                working_pressure_n_per_m: 5.0,
            },
        };
        let e = campaign.to_entries();
        assert_eq!(e["role"], "measurement");
        assert_eq!(e["branch_after_cycles"], "1");
        assert_eq!(CampaignMeta::from_entries(&e).unwrap(), campaign);
    }

    #[test]
    fn a_bad_mu_says_where_and_what() {
        let e = Entries::from([("friction_coefficient".to_string(), "half".to_string())]);
        let err = SampleMeta::from_entries(&e).unwrap_err();
        assert_eq!(
            err.to_string(),
            "sample.friction_coefficient = \"half\" is not a number"
        );
    }
}
