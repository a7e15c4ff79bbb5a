//! The quick accuracy study end to end: every file written, the skin changes nothing but the
//! time (bit for bit: the engine's neighbour lists are exact for any skin), each knob's
//! reference has error 0 against itself, the restitution is physical and its error shrinks
//! with dt, and the size table has its statistics.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use shearcell_study::accuracy::{run, Knob, StudyOptions};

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
        assert_eq!(r.phi_error, Some(0.0), "{r:?}");
        assert_eq!(r.dilatancy_error, Some(0.0), "{r:?}");
        assert_eq!(r.dilation_error, Some(0.0), "{r:?}");
    }
    let dt: Vec<_> = study.rows.iter().filter(|r| r.knob == Knob::Dt).collect();
    // Coarse to fine: the finest is the reference.
    assert_eq!(dt.last().unwrap().restitution_error, Some(0.0));
    let e = dt[0].restitution.unwrap();
    assert!(e > 0.0 && e < 1.0, "e = {e}");
    assert!(dt[0].restitution_error.unwrap() > 0.0);
    let base = study.sizes.iter().find(|s| s.grains == 20).unwrap();
    assert_eq!((base.runs, base.refused), (2, 0));
    assert!(base.dilatancy_se.is_finite() && base.dilatancy_se > 0.0);
    let csv = std::fs::read_to_string(dir.path().join("accuracy.csv")).unwrap();
    assert_eq!(csv.lines().count(), study.rows.len() + 1);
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
