//! `shearcell analyze` end to end: a campaign's folder and a whole protocol run on the analytic
//! rig are analysed into tables, results.json and CSV files; logs that are not protocol runs are
//! refused with the file named and exit status 2.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{run_protocol, scratch, shearcell, text, workspace};

#[test]
fn a_campaign_folder_is_analysed_into_json_and_csv() {
    let dir = scratch("analyze-campaign");
    let out = dir.join("campaign");
    let run = shearcell(&[
        "campaign",
        workspace("tests/data/campaign-small/campaign.toml")
            .to_str()
            .unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let report = dir.join("report");
    let v = common::analyze_json(&out, &report);
    // 2 trainings + 4 measurements; 2 μ; 2 n × 2 μ shear groups, each from one run.
    assert_eq!(v["runs"].as_array().unwrap().len(), 6);
    assert_eq!(v["training"].as_array().unwrap().len(), 2);
    let shear = v["shear"].as_array().unwrap();
    assert_eq!(shear.len(), 4);
    for g in shear {
        assert_eq!(g["runs"].as_array().unwrap().len(), 1);
        assert!(g["dilatancy"]["mean"].as_f64().unwrap().is_finite());
        assert!(g["peak"]["frequency_hz"].as_f64().unwrap() > 0.0);
    }
    // One training cycle: no X_n, so no C and no A; said, not hidden.
    let notes: Vec<&str> = v["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert!(
        notes.iter().any(|n| n.contains("no C for this μ")),
        "{notes:?}"
    );
    for f in ["results.json", "training.csv", "shear.csv", "scaling.csv"] {
        assert!(report.join(f).is_file(), "{f}");
    }
    // The figures this data allows (one training cycle: no X_n, no scaling), each as SVG and PNG.
    for figure in ["loops", "delta", "spectrum", "dilation_vs_rate", "packing"] {
        for ext in ["svg", "png"] {
            let f = report.join(format!("{figure}.{ext}"));
            let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            assert!(bytes.len() > 1000, "{}", f.display());
        }
        let svg = std::fs::read_to_string(report.join(format!("{figure}.svg"))).unwrap();
        assert!(svg.contains("<text"), "{figure}.svg has no text");
    }
    assert!(!report.join("x_n.svg").exists());
    let csv = std::fs::read_to_string(report.join("shear.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_protocol_run_on_the_analytic_rig_is_analysed_to_its_model_s_law() {
    let dir = scratch("analyze-analytic");
    let log = dir.join("analytic.mcap");
    let run = run_protocol(
        &workspace("scenes/analytic-rig.toml"),
        &workspace("protocols/paper-sim.toml"),
        &log,
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let v = common::analyze_json(&log, &dir.join("report"));
    let t = &v["training"][0];
    assert_eq!(t["x"].as_array().unwrap().len(), 8);
    // The model's X_n = (1 + P/K) ln((n+2)/(n+1)) / C_model (daq/src/simulated/analytic.rs; its own test
    // checks the rig against it to 2%): the same fits on the exact law must agree with what the
    // analysis read from the log to a few per cent. (Over n = 1..8 this law's log-log slope is
    // about 0.65, not 1: X_n ≈ 1/(C (n + 3/2)).)
    use shearcell_analysis::fit::{fixed_exponent, power_law, recursion_law, Point};
    use shearcell_daq::simulated::analytic::{BULK_MODULUS, C_TRAINING};
    let exact: Vec<Point> = (1..=8)
        .map(|n| Point {
            n: f64::from(n),
            y: (1.0 + 100.0 / BULK_MODULUS) * ((f64::from(n) + 2.0) / (f64::from(n) + 1.0)).ln()
                / C_TRAINING,
            sigma: 0.0,
        })
        .collect();
    let free = power_law(&exact, "exact").unwrap();
    let b = t["x_fit"]["b"].as_f64().unwrap();
    assert!(
        (b / free.b - 1.0).abs() < 0.03,
        "b = {b}, the exact law's {}",
        free.b
    );
    // Each estimator of C against the same estimator on the exact law: the recursion form
    // (which A uses) and the 1/(C n) law.
    let c_exact = recursion_law(&exact, "exact").unwrap().c;
    let c = t["c"]["mean"].as_f64().unwrap();
    assert!(
        (c / c_exact - 1.0).abs() < 0.03,
        "C = {c}, the exact law's {c_exact}"
    );
    let c_inverse_exact = 1.0 / fixed_exponent(&exact, 1.0, "exact").unwrap().a;
    let c_inverse = t["c_inverse"]["mean"].as_f64().unwrap();
    assert!(
        (c_inverse / c_inverse_exact - 1.0).abs() < 0.03,
        "C of 1/(C n) = {c_inverse}, the exact law's {c_inverse_exact}"
    );
    // The run's own shear: D_n > 0 (the trained pack dilates).
    let d = v["shear"][0]["dilatancy"]["mean"].as_f64().unwrap();
    assert!(d > 0.0, "D = {d}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn logs_that_are_not_protocol_runs_are_refused_naming_the_file() {
    let dir = scratch("analyze-bad");
    let free = dir.join("free.mcap");
    let sim = shearcell(&[
        "sim",
        workspace("scenes/two-disk-collision.toml")
            .to_str()
            .unwrap(),
        "--out",
        free.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(sim.status.success(), "{}", text(&sim.stderr));
    for target in [free.clone(), dir.join("missing.mcap"), dir.join("empty")] {
        if target.ends_with("empty") {
            std::fs::create_dir_all(&target).unwrap();
        }
        let a = shearcell(&[
            "analyze",
            target.to_str().unwrap(),
            "--out",
            dir.join("report").to_str().unwrap(),
        ]);
        assert_eq!(a.status.code(), Some(2), "{}", text(&a.stderr));
        let err = text(&a.stderr);
        assert!(
            err.contains(target.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}
