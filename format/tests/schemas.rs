//! Every message type, written to a log and read back, validates against the JSON Schema its
//! channel records (generated from the Rust types), and the `foxglove.SceneUpdate` of
//! `/sim/particles/scene` also against Foxglove's published schema. A field renamed, retyped or
//! made optional in a struct changes the schema with it, and a schema that does not match what is
//! written fails here, not in Foxglove or a python reader.
//!
//! Foxglove's schema is not committed: scripts/foxglove-schemas.sh fetches it from the npm
//! registry (@foxglove/schemas) into target/foxglove-schemas/, or where `FOXGLOVE_SCHEMAS` says;
//! .ci/run does, and CI fails without it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Cursor;

use shearcell_format::messages::*;
use shearcell_format::scene::SceneUpdate;
use shearcell_format::{read_log_bytes, LogOptions, LogWriter, PhaseEvent, PhaseKind};

fn particles() -> SimParticles {
    SimParticles {
        t_s: 0.25,
        x_m: vec![0.01, 0.02, 0.0],
        y_m: vec![0.01, 0.015, 0.0],
        radius_m: vec![0.005, 0.007, 0.005],
        kind: vec![0, 0, 1],
    }
}

/// A log holding one message of every type, in memory.
fn every_message() -> Vec<u8> {
    let mut w = LogWriter::new(
        Cursor::new(Vec::new()),
        "memory",
        LogOptions {
            start_unix_nanos: 1_700_000_000_000_000_000,
            ..LogOptions::default()
        },
    )
    .unwrap();
    w.log(&DisplacementBatch {
        t_s: 0.0,
        sample_rate_hz: 10_000.0,
        displacement_m: vec![1e-6, 2e-6],
    })
    .unwrap();
    w.log(&StagePosition {
        t_s: 0.1,
        position_m: 0.2,
    })
    .unwrap();
    w.log(&Pressure {
        t_s: 0.1,
        pressure_n_per_m: 5.0,
    })
    .unwrap();
    w.log(&ShearDrive {
        t_s: 0.1,
        speed_m_per_s: 0.001,
    })
    .unwrap();
    w.log(&RigState {
        t_s: 0.1,
        compression_clamped: true,
        interlock: "over-pressure".to_string(),
        crc_errors: 3,
        note: "port back".to_string(),
        ..RigState::default()
    })
    .unwrap();
    for (phase, event) in [
        (PhaseKind::Prepare, PhaseEvent::Start),
        (PhaseKind::Compress, PhaseEvent::Step),
        (PhaseKind::CompressToWorking, PhaseEvent::End),
        (PhaseKind::Shear, PhaseEvent::Start),
    ] {
        w.log(&ProtocolPhase {
            t_s: 0.2,
            cycle: 1,
            phase,
            event,
            target_pressure_n_per_m: 10.0,
            settled: true,
            reason: String::new(),
        })
        .unwrap();
    }
    w.log(&SimDiagnostics {
        t_s: 0.2,
        kinetic_energy_j: 1e-9,
        contacts: 12,
        coordination: 3.9,
        max_overlap_m: 1e-5,
        packing_fraction: 0.81,
        dt_s: 1e-5,
    })
    .unwrap();
    w.log_particles(&particles()).unwrap();
    w.finish_into_inner().unwrap().1.into_inner()
}

/// Foxglove's published JSON Schema of `foxglove.SceneUpdate`, if fetched (see the header). In
/// CI (`CI` set) a missing schema is a failure; elsewhere the Foxglove checks say they are
/// skipped and how to run them.
fn foxglove_scene_update_schema() -> Option<Vec<u8>> {
    let dir = std::env::var_os("FOXGLOVE_SCHEMAS").map_or_else(
        || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/foxglove-schemas"),
        std::path::PathBuf::from,
    );
    let file = dir.join("SceneUpdate.json");
    match std::fs::read(&file) {
        Ok(bytes) => Some(bytes),
        Err(e) if std::env::var_os("CI").is_some() => {
            panic!("{}: {e}; run scripts/foxglove-schemas.sh", file.display())
        }
        Err(e) => {
            eprintln!(
                "skipped: Foxglove's schema {}: {e}; run scripts/foxglove-schemas.sh",
                file.display()
            );
            None
        }
    }
}

fn validator(schema: &[u8]) -> jsonschema::Validator {
    let schema: serde_json::Value = serde_json::from_slice(schema).unwrap();
    jsonschema::validator_for(&schema).unwrap()
}

#[test]
fn every_message_written_validates_against_its_channels_schema() {
    let bytes = every_message();
    let log = read_log_bytes("memory", &bytes).unwrap();
    assert_eq!(log.truncated, None);
    let topics: Vec<&str> = log.channels.keys().map(String::as_str).collect();
    for topic in [
        DISPLACEMENT,
        STAGE_POSITION,
        PRESSURE,
        SHEAR_DRIVE,
        RIG_STATE,
        PROTOCOL_PHASE,
        SIM_DIAGNOSTICS,
        SIM_PARTICLES,
        SIM_PARTICLES_SCENE,
    ] {
        assert!(topics.contains(&topic), "{topic} not in {topics:?}");
    }
    let mut checked = 0;
    for (topic, channel) in &log.channels {
        assert_eq!(channel.schema_encoding, "jsonschema");
        assert_eq!(channel.message_encoding, "json");
        let v = validator(&channel.schema);
        for m in log.topic(topic) {
            let message: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let errors: Vec<String> = v.iter_errors(&message).map(|e| e.to_string()).collect();
            assert!(errors.is_empty(), "{topic}: {errors:?} in {message}");
            checked += 1;
        }
    }
    assert_eq!(checked, log.messages.len());
    // The scene is on Foxglove's own schema, under its well-known name.
    let scene = &log.channels[SIM_PARTICLES_SCENE];
    assert_eq!(scene.schema_name, "foxglove.SceneUpdate");
    assert_eq!(scene.schema, SceneUpdate::channel_schema());
    // And on Foxglove's published schema, which its 3D panel expects.
    if let Some(published) = foxglove_scene_update_schema() {
        let v = validator(&published);
        let mut scenes = 0;
        for m in log.topic(SIM_PARTICLES_SCENE) {
            let message: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let errors: Vec<String> = v.iter_errors(&message).map(|e| e.to_string()).collect();
            assert!(
                errors.is_empty(),
                "Foxglove's schema: {errors:?} in {message}"
            );
            scenes += 1;
        }
        assert!(scenes > 0);
    }
}

#[test]
fn the_schemas_catch_what_drifts() {
    // A renamed field, a wrong type, a phase name the enum does not have: each refused.
    let v = validator(&StagePosition::channel_schema());
    assert!(v.is_valid(&serde_json::json!({"t_s": 0.0, "position_m": 1.0})));
    assert!(!v.is_valid(&serde_json::json!({"t_s": 0.0, "position": 1.0})));
    let v = validator(&ProtocolPhase::channel_schema());
    let phase =
        |name: &str| serde_json::json!({"t_s": 0.0, "cycle": 1, "phase": name, "event": "start"});
    assert!(v.is_valid(&phase("compress")));
    assert!(!v.is_valid(&phase("squeeze")));
    let v = validator(&RigState::channel_schema());
    assert!(!v.is_valid(&serde_json::json!({"t_s": 0.0, "compression_clamped": "yes"})));
    let scene = serde_json::to_value(SceneUpdate::packing(&particles())).unwrap();
    let mut broken = scene.clone();
    broken["entities"][0]["cylinders"][0]["size"] = serde_json::json!({"x": 1.0});
    let ours = validator(&SceneUpdate::channel_schema());
    assert!(ours.is_valid(&scene) && !ours.is_valid(&broken));
    if let Some(published) = foxglove_scene_update_schema() {
        let v = validator(&published);
        assert!(v.is_valid(&scene) && !v.is_valid(&broken));
    }
}

#[test]
fn the_scene_draws_each_particle_as_a_disk_of_its_diameter() {
    let p = particles();
    let scene = SceneUpdate::packing(&p);
    let entity = &scene.entities[0];
    assert_eq!(entity.cylinders.len(), 3);
    for (c, r) in entity.cylinders.iter().zip(&p.radius_m) {
        assert_eq!(c.size.x, 2.0 * r);
        assert_eq!(c.size.y, 2.0 * r);
        assert!(c.size.z < c.size.x / 10.0);
    }
    assert_ne!(entity.cylinders[0].color, entity.cylinders[2].color);
    assert_eq!(entity.timestamp.as_secs(), 0.25);
}

#[test]
fn the_foxglove_layout_names_only_topics_and_fields_that_are_written() {
    let text = include_str!("../../docs/foxglove-layout.json");
    let layout: serde_json::Value = serde_json::from_str(text).unwrap();
    let topics = [
        DISPLACEMENT,
        PRESSURE,
        PROTOCOL_PHASE,
        SIM_PARTICLES_SCENE,
        STAGE_POSITION,
    ];
    let mut named = 0;
    for panel in layout["configById"].as_object().unwrap().values() {
        for path in panel["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().unwrap();
            let (topic, field) = value.split_once('.').unwrap();
            assert!(topics.contains(&topic), "{value}");
            let field = field.trim_end_matches("[:]");
            let schema: serde_json::Value = serde_json::from_slice(&match topic {
                DISPLACEMENT => DisplacementBatch::channel_schema(),
                PRESSURE => Pressure::channel_schema(),
                _ => ProtocolPhase::channel_schema(),
            })
            .unwrap();
            assert!(schema["properties"][field].is_object(), "{value}");
            named += 1;
        }
        for topic in panel["topics"].as_object().into_iter().flatten() {
            assert!(topics.contains(&topic.0.as_str()), "{}", topic.0);
            named += 1;
        }
    }
    assert_eq!(named, 7);
}
