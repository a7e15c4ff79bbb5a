//! The quick accuracy study end to end: every file written, the skin changes nothing but the
//! time (bit for bit: the engine's neighbour lists are exact for any skin, so its paired errors
//! read 0), the restitution is physical and its error shrinks with dt, a dt change has a paired
//! error with a standard error, the load-adaptive dt runs, the size table has its statistics
//! and each target uncertainty its cheapest setting; each switchable effect is timed on both
//! scenes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use shearcell_study::accuracy::{run, Knob, StudyOptions};
use shearcell_study::paired::Reading;

#[test]
fn the_quick_study_writes_its_tables_and_plots_and_the_skin_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let study = run(
        dir.path(),
        StudyOptions {
            quick: true,
            jobs: 2,
        },
    )
    .unwrap();
    for name in [
        "accuracy.md",
        "accuracy.csv",
        "accuracy.json",
        "accuracy.png",
        "accuracy_phi.svg",
    ] {
        assert!(dir.path().join(name).exists(), "{name}");
    }
    let skin: Vec<_> = study.rows.iter().filter(|r| r.knob == Knob::Skin).collect();
    assert_eq!(skin.len(), 2);
    for r in &skin {
        // Every seed's run equal to the reference's: the error reads 0, not a bound.
        assert_eq!(r.runs.len(), 2, "{r:?}");
        for o in [&r.phi, &r.dilation, &r.dilatancy] {
            assert_eq!(o.error.map(|e| e.reading()), Some(Reading::Zero), "{r:?}");
        }
    }
    let dt: Vec<_> = study.rows.iter().filter(|r| r.knob == Knob::Dt).collect();
    // Coarse to fine: the finest is the reference.
    assert_eq!(dt.last().unwrap().restitution_error, Some(0.0));
    let e = dt[0].restitution.unwrap();
    assert!(e > 0.0 && e < 1.0, "e = {e}");
    assert!(dt[0].restitution_error.unwrap() > 0.0);
    // A dt change decorrelates the packs: its paired error has a standard error from 2 seeds.
    let coarse = dt[0].dilatancy.error.unwrap();
    assert_eq!(coarse.pairs, 2);
    assert!(coarse.se > 0.0 && coarse.mean.is_finite(), "{coarse:?}");
    // The load-adaptive dt rows: the fixed dt and one margin.
    let load: Vec<_> = study
        .rows
        .iter()
        .filter(|r| r.knob == Knob::LoadDt)
        .collect();
    assert_eq!(load.len(), 2);
    assert!(
        load[1].runs.iter().all(|m| m.refused.is_none()),
        "{:?}",
        load[1]
    );
    let base = study.sizes.iter().find(|s| s.grains == 20).unwrap();
    assert_eq!((base.runs, base.refused), (2, 0));
    assert!(base.dilatancy_se.is_finite() && base.dilatancy_se > 0.0);
    // The effect costs: four switchable effects on each of the two scenes.
    assert_eq!(study.effects.len(), 8, "{:?}", study.effects);
    assert!(study
        .effects
        .iter()
        .all(|e| e.as_is_ns > 0.0 && e.switched_ns > 0.0 && e.cost_fraction.is_finite()));
    // Each target has its cheapest setting, and the table says it.
    assert_eq!(study.budgets.len(), 6, "{:?}", study.budgets);
    for b in &study.budgets {
        // Statistics alone always find a setting; a certified one never charges less bias than
        // the least the study can certify.
        assert!(b.statistics_only.is_some(), "{b:?}");
        if let Some(c) = &b.certified {
            assert!(c.bias >= b.least_bias && c.bias < b.target, "{b:?}");
        }
    }
    let md = std::fs::read_to_string(dir.path().join("accuracy.md")).unwrap();
    assert!(md.contains("What a target uncertainty costs"), "{md}");
    let csv = std::fs::read_to_string(dir.path().join("accuracy.csv")).unwrap();
    assert_eq!(csv.lines().count(), study.rows.len() + 1);
    let runs = std::fs::read_to_string(dir.path().join("accuracy_runs.csv")).unwrap();
    let total: usize = study.rows.iter().map(|r| r.runs.len()).sum();
    assert_eq!(runs.lines().count(), total + 1);
    // Run again: every run is found done, nothing is recomputed, the same table comes out.
    let again = run(
        dir.path(),
        StudyOptions {
            quick: true,
            jobs: 1,
        },
    )
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.path().join("accuracy.csv")).unwrap(),
        csv
    );
    assert_eq!(again.rows.len(), study.rows.len());
}
