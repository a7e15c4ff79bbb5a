//! `/sim/particles/scene`: the packing as a Foxglove `foxglove.SceneUpdate`, so that Foxglove's
//! 3D panel draws it and animates it as the log plays.
//!
//! Each particle is a `CylinderPrimitive` one diameter wide and a fiftieth of it high, its axis
//! along z: a flat disk in the cell's plane (z = 0), exactly the particle's circle seen from
//! above whatever the lighting. Foxglove has no circle primitive in a scene; a sphere reads as
//! a shaded ball, not a disk, and a `LinePrimitive` loop needs tens of points per particle in the
//! JSON where a cylinder needs one pose. Foxglove draws the cylinders of an entity as one
//! instanced mesh, so thousands of particles stay cheap. The scene is one entity, `packing`, in
//! frame `cell` (x along the shear, y up, m): each message replaces the previous picture.
//! Grains are blue, the glued wall particles grey.

use serde::{Deserialize, Serialize};

use crate::messages::{SimParticles, Topic, SIM_PARTICLES_SCENE};

/// The frame the packing is drawn in.
pub const FRAME_ID: &str = "cell";
/// The entity every picture replaces.
pub const ENTITY_ID: &str = "packing";
/// A disk's height, as a fraction of its diameter.
pub const DISK_HEIGHT_PER_DIAMETER: f64 = 0.02;

/// `foxglove.SceneUpdate`: entities to add or replace, and deletions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SceneUpdate {
    /// Entities to delete (none: each picture replaces the last by id).
    pub deletions: Vec<serde_json::Value>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.Time` / `foxglove.Duration`: seconds and nanoseconds.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds, 0..1e9.
    pub nsec: u32,
}

impl Time {
    /// `t_s` seconds (≥ 0), to the nanosecond.
    pub fn from_secs(t_s: f64) -> Time {
        let nanos = (t_s.max(0.0) * 1e9).round();
        let nanos = if nanos.is_finite() { nanos as u64 } else { 0 };
        Time {
            sec: u32::try_from(nanos / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (nanos % 1_000_000_000) as u32,
        }
    }
    /// In seconds.
    pub fn as_secs(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nsec) * 1e-9
    }
}

/// `foxglove.SceneEntity`, with only cylinders (the other primitive lists are empty).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SceneEntity {
    /// The device time of the picture (`t_s`, s since run start, as every message's).
    pub timestamp: Time,
    /// Frame of reference.
    pub frame_id: String,
    /// The entity's id (a new one replaces an older one of the same id).
    pub id: String,
    /// 0: shown until replaced.
    pub lifetime: Time,
    /// Whether it follows its frame (no transforms are logged: false).
    pub frame_locked: bool,
    /// Key/value pairs (none).
    pub metadata: Vec<serde_json::Value>,
    /// Arrows (none).
    pub arrows: Vec<serde_json::Value>,
    /// Cubes (none).
    pub cubes: Vec<serde_json::Value>,
    /// Spheres (none).
    pub spheres: Vec<serde_json::Value>,
    /// One disk per particle, grains first.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines (none).
    pub lines: Vec<serde_json::Value>,
    /// Triangles (none).
    pub triangles: Vec<serde_json::Value>,
    /// Texts (none).
    pub texts: Vec<serde_json::Value>,
    /// Models (none).
    pub models: Vec<serde_json::Value>,
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Vector3 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Pose {
    /// The centre, m.
    pub position: Vector3,
    /// The orientation (identity: the axis along z).
    pub orientation: Quaternion,
}

/// `foxglove.Color`, each component in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

/// `foxglove.CylinderPrimitive`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CylinderPrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Bounding box: diameter × diameter × height, m.
    pub size: Vector3,
    /// Bottom face's diameter over the box's (1: a cylinder).
    pub bottom_scale: f64,
    /// Top face's diameter over the box's (1: a cylinder).
    pub top_scale: f64,
    /// Its colour.
    pub color: Color,
}

/// A grain's colour.
pub const GRAIN: Color = Color {
    r: 0.26,
    g: 0.52,
    b: 0.80,
    a: 1.0,
};
/// A glued wall particle's colour.
pub const WALL: Color = Color {
    r: 0.55,
    g: 0.55,
    b: 0.55,
    a: 1.0,
};

impl SceneUpdate {
    /// The picture `p` as disks in the cell's plane.
    pub fn packing(p: &SimParticles) -> SceneUpdate {
        let cylinders = p
            .x_m
            .iter()
            .zip(&p.y_m)
            .zip(&p.radius_m)
            .enumerate()
            .map(|(k, ((&x, &y), &r))| {
                let d = 2.0 * r;
                CylinderPrimitive {
                    pose: Pose {
                        position: Vector3 { x, y, z: 0.0 },
                        orientation: Quaternion {
                            x: 0.0,
                            y: 0.0,
                            z: 0.0,
                            w: 1.0,
                        },
                    },
                    size: Vector3 {
                        x: d,
                        y: d,
                        z: d * DISK_HEIGHT_PER_DIAMETER,
                    },
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: if p.kind.get(k).copied().unwrap_or(0) == 0 {
                        GRAIN
                    } else {
                        WALL
                    },
                }
            })
            .collect();
        SceneUpdate {
            deletions: Vec::new(),
            entities: vec![SceneEntity {
                timestamp: Time::from_secs(p.t_s),
                frame_id: FRAME_ID.to_string(),
                id: ENTITY_ID.to_string(),
                lifetime: Time::default(),
                frame_locked: false,
                metadata: Vec::new(),
                arrows: Vec::new(),
                cubes: Vec::new(),
                spheres: Vec::new(),
                cylinders,
                lines: Vec::new(),
                triangles: Vec::new(),
                texts: Vec::new(),
                models: Vec::new(),
            }],
        }
    }
}

impl Topic for SceneUpdate {
    const TOPIC: &'static str = SIM_PARTICLES_SCENE;
    const SCHEMA_NAME: &'static str = "foxglove.SceneUpdate";
    /// Generated from these types, as every topic's; Foxglove knows the message by its schema
    /// name. A test validates the messages against Foxglove's published schema too.
    fn channel_schema() -> Vec<u8> {
        crate::messages::generated_schema::<SceneUpdate>()
    }
    fn t_s(&self) -> f64 {
        self.entities.first().map_or(0.0, |e| e.timestamp.as_secs())
    }
    fn is_finite(&self) -> bool {
        self.entities.iter().flat_map(|e| &e.cylinders).all(|c| {
            [c.pose.position.x, c.pose.position.y, c.size.x, c.size.z]
                .iter()
                .all(|v| v.is_finite())
        })
    }
}
