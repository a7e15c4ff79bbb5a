//! The analysis on synthetic data with known answers: noisy power laws (the true exponent inside
//! the stated interval as often as it should be), a sinusoid in noise (its frequency to a fraction
//! of a bin), and runs constructed so that X_n = 1/(C n) and A[D_{n+1} − D_n] = 1/n exactly.
//! Degenerate input gives a clear error or a note, never a panic or a NaN.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearcell_analysis::fit::{fixed_exponent, power_law, Point};
use shearcell_analysis::spectrum::{amplitude_spectrum, dominant_frequency, Welch, MAX_SEGMENT};
use shearcell_analysis::{analyze, AnalysisError, RecordedRun, RunBuilder};

/// A standard normal deviate (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.gen(), rng.gen());
    (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// y = law(n) for n = 1..15 with 5% Gaussian noise, σ the noise's.
fn noisy(law: impl Fn(f64) -> f64, rng: &mut ChaCha8Rng) -> Vec<Point> {
    (1..=15)
        .map(|n| {
            let truth = law(f64::from(n));
            let sigma = 0.05 * truth;
            Point {
                n: f64::from(n),
                y: truth + sigma * normal(rng),
                sigma,
            }
        })
        .collect()
}

#[test]
fn noisy_power_laws_cover_the_true_exponent_as_often_as_their_error_bars_say() {
    // y_n = 1.18 n^−1.03 with 5% Gaussian noise, n = 1..15, 400 seeds. A correct 95% interval
    // (±1.96 s.e.) holds the truth in 95% of seeds; the binomial spread over 400 seeds is 1.1%,
    // so fewer than 91% would mean the errors are underestimated (and more than 99% that they
    // are grossly overestimated).
    let (a, b) = (1.18, 1.03);
    let mut covered_b = 0;
    let mut covered_c = 0;
    let seeds = 400;
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let points = noisy(|n| a * n.powf(-b), &mut rng);
        let f = power_law(&points, "test").unwrap();
        covered_b += usize::from((f.b - b).abs() <= 1.96 * f.b_se);
        // X_n = 1/(C n) with C = 40: the fixed-exponent fit recovers C = 1/a.
        let points = noisy(|n| 1.0 / (40.0 * n), &mut rng);
        let f = fixed_exponent(&points, 1.0, "test").unwrap();
        covered_c += usize::from((f.a - 1.0 / 40.0).abs() <= 1.96 * f.a_se);
    }
    let share = |k: usize| k as f64 / seeds as f64;
    assert!(
        (0.91..=0.99).contains(&share(covered_b)),
        "b covered in {}",
        share(covered_b)
    );
    assert!(
        (0.91..=0.99).contains(&share(covered_c)),
        "C covered in {}",
        share(covered_c)
    );
}

#[test]
fn a_sinusoid_in_noise_has_its_frequency_found_to_a_tenth_of_a_bin() {
    // 8 s at 1 kHz: bins of 0.125 Hz; f0 = 3.37 Hz lies 0.96 of the way between two bins'
    // centres (26.96 bins). Hann-window log-parabolic interpolation is biased by at most ~0.03
    // bins for a clean tone; with noise σ = 0.5 against amplitude 1 over 8000 samples the
    // scatter is below 0.01 bins. A tenth of a bin is the stated accuracy (no interpolation
    // would be off by up to half a bin).
    let rate = 1000.0;
    let f0 = 3.37;
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let phase: f64 = rng.gen::<f64>() * std::f64::consts::TAU;
        let x: Vec<f64> = (0..8000)
            .map(|k| {
                let t = f64::from(k) / rate;
                2.5 + (std::f64::consts::TAU * f0 * t + phase).sin() + 0.5 * normal(&mut rng)
            })
            .collect();
        let s = amplitude_spectrum(&x, rate).unwrap();
        let peak = dominant_frequency(&s).unwrap();
        let off_bins = (peak.frequency_hz - f0).abs() / s.resolution_hz;
        assert!(
            off_bins < 0.1,
            "seed {seed}: {} Hz, {off_bins} bins off",
            peak.frequency_hz
        );
        // The peak's height is the amplitude, less the Hann window's scalloping (≤ 15%).
        assert!((0.8..1.05).contains(&peak.amplitude), "{}", peak.amplitude);
    }
    // Streaming (Welch): a long record in bounded memory finds the same tone, and a window of
    // one segment is exactly the whole-window spectrum.
    let rate = 10_000.0;
    let mut w = Welch::new(MAX_SEGMENT, rate);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for k in 0..3 * MAX_SEGMENT {
        let t = k as f64 / rate;
        w.push((std::f64::consts::TAU * f0 * t).sin() + 0.5 * normal(&mut rng))
            .unwrap();
    }
    let s = w.finish().unwrap();
    let peak = dominant_frequency(&s).unwrap();
    assert!(
        (peak.frequency_hz - f0).abs() < 0.1 * s.resolution_hz,
        "{peak:?}"
    );
    let x: Vec<f64> = (0..1000).map(|k| (f64::from(k) * 0.37).sin()).collect();
    let mut one = Welch::new(1000, 100.0);
    for v in &x {
        one.push(*v).unwrap();
    }
    assert_eq!(
        one.finish().unwrap(),
        amplitude_spectrum(&x, 100.0).unwrap()
    );
    // A constant has no fluctuation: an error, not a NaN.
    let flat = amplitude_spectrum(&[1.0; 64], rate).unwrap();
    assert!(matches!(
        dominant_frequency(&flat),
        Err(AnalysisError::Degenerate { .. })
    ));
}

const PROTOCOL: &str = r#"
[preparation]
initial_pressure_n_per_m = 0.1
[training]
cycles = CYCLES
max_pressure_n_per_m = 100.0
control = { kind = "pressure_steps", step_n_per_m = 50.0 }
[equilibrium]
criterion = { kind = "kinetic_energy", per_grain_j = 1e-14 }
check_interval_s = 0.1
timeout_s = 1.0
[shear]
working_pressure_n_per_m = 5.0
rate_per_s = 0.1
duration_s = 10.0
averaging_window_s = [2.0, 10.0]
"#;

/// A run's records in time order, as a recorder would write them.
struct Recorder {
    b: RunBuilder,
    t: f64,
}

impl Recorder {
    fn new(name: &str, cycles: u32, trajectory: &str) -> Recorder {
        let mut b = RunBuilder::new(name, None);
        let m = |pairs: &[(&str, &str)]| -> BTreeMap<String, String> {
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        // Φ = area / (width (L_y − offset)) = 1 / (L_y − 0.1).
        b.metadata(
            "sample",
            &m(&[
                ("grain_area_m2", "2.0"),
                ("free_width_m", "2.0"),
                ("gap_offset_m", "0.1"),
                ("friction_coefficient", "0.5"),
            ]),
        )
        .unwrap();
        b.metadata(
            "protocol",
            &m(&[("text", &PROTOCOL.replace("CYCLES", &cycles.to_string()))]),
        )
        .unwrap();
        b.metadata("campaign", &m(&[("trajectory", trajectory)]))
            .unwrap();
        b.metadata("run", &m(&[("id", name)])).unwrap();
        Recorder { b, t: 0.0 }
    }

    fn gap(&mut self, phi: f64) -> f64 {
        let gap = 1.0 / phi + 0.1;
        self.t += 0.01;
        let msg = format!(r#"{{"t_s":{},"position_m":{gap}}}"#, self.t);
        self.b.message("/stage/position", msg.as_bytes()).unwrap();
        gap
    }

    fn event(&mut self, phase: &str, event: &str, cycle: u32, target: f64) {
        let msg = format!(
            r#"{{"t_s":{},"cycle":{cycle},"phase":"{phase}","event":"{event}","target_pressure_n_per_m":{target},"settled":true}}"#,
            self.t
        );
        self.b.message("/protocol/phase", msg.as_bytes()).unwrap();
    }

    fn step(&mut self, phase: &str, cycle: u32, target: f64, phi: f64) {
        self.gap(phi);
        self.event(phase, "step", cycle, target);
    }

    /// Shear for 10 s with the gap moving to that of Φ* by 1 s, the sensor reading the travel.
    fn shear(&mut self, phi_before: f64, phi_star: f64) {
        let gap0 = self.gap(phi_before);
        self.event("shear", "start", 0, 0.0);
        let start = self.t;
        let gap_star = 1.0 / phi_star + 0.1;
        let gap_at = |t: f64| gap0 + (gap_star - gap0) * (t - start).min(1.0);
        let rate = 1000.0;
        for batch in 0..100 {
            let t0 = start + f64::from(batch) * 0.1;
            let values: Vec<String> = (0..100)
                .map(|k| {
                    let t = t0 + f64::from(k) / rate;
                    // δ plus a 5 Hz fluctuation of 1 µm.
                    format!(
                        "{}",
                        7.0 + gap_at(t) - gap0 + 1e-6 * (std::f64::consts::TAU * 5.0 * t).sin()
                    )
                })
                .collect();
            let msg = format!(
                r#"{{"t_s":{t0},"sample_rate_hz":{rate},"displacement_m":[{}]}}"#,
                values.join(",")
            );
            self.b
                .message("/sensor/displacement", msg.as_bytes())
                .unwrap();
            for k in 0..10 {
                self.t = t0 + f64::from(k) * 0.01;
                let msg = format!(r#"{{"t_s":{},"position_m":{}}}"#, self.t, gap_at(self.t));
                self.b.message("/stage/position", msg.as_bytes()).unwrap();
            }
        }
        self.event("shear", "end", 0, 0.0);
    }

    fn finish(self) -> RecordedRun {
        self.b.finish().unwrap()
    }
}

/// Φ_n = Φ_1 + Σ_{k<n} 1/(C k): X_n = 1/(C n) exactly.
fn phi_n(phi1: f64, c: f64, n: u32) -> f64 {
    phi1 + (1..n).map(|k| 1.0 / (c * f64::from(k))).sum::<f64>()
}

#[test]
fn constructed_runs_give_c_d_n_and_the_unit_scaling_law_exactly() {
    let c = 50.0;
    let phi_star = 0.79;
    let mut runs = Vec::new();
    for r in 0..3 {
        let trajectory = format!("r{r}");
        // Training: 8 cycles; realizations differ by a constant offset (X_n the same).
        let mut t = Recorder::new(&format!("train-{r}"), 8, &trajectory);
        let offset = 0.001 * f64::from(r);
        t.step("prepare", 0, 0.1, 0.75);
        for n in 1..=8 {
            t.step("compress", n, 50.0, phi_n(0.81, c, n) + offset - 0.005);
            t.step("compress", n, 100.0, phi_n(0.82, c, n) + offset);
            t.step("decompress", n, 0.0, phi_n(0.80, c, n) + offset - 0.002);
        }
        runs.push(t.finish());
        // Measurements n = 1..6: Φ_n(P_w) grows as Φ_n(P_max) does; Φ* is the same for all.
        for n in 1..=6 {
            let mut m = Recorder::new(&format!("m-{r}-{n}"), n - 1, &trajectory);
            // Shear starts at uneven times: the spectra must share a grid all the same.
            m.t = 0.1234567 * f64::from(r) + 0.0101 * f64::from(n);
            let before = phi_n(0.80, c, n) + offset;
            m.step("compress_to_working", 0, 5.0, before);
            m.shear(before, phi_star);
            runs.push(m.finish());
        }
    }
    let a = analyze(&runs);
    assert!(a.notes.is_empty(), "{:?}", a.notes);
    let t = &a.training[0];
    assert_eq!(t.x.len(), 7);
    for p in &t.x {
        let expect = 1.0 / (c * f64::from(p.n));
        assert!((p.value.mean - expect).abs() < 1e-12, "X_{}", p.n);
        assert!(p.value.se < 1e-12);
    }
    let est = t.c.unwrap();
    assert!((est.mean - c).abs() < 1e-6 * c, "C = {}", est.mean);
    let free = t.x_fit.unwrap();
    assert!((free.b - 1.0).abs() < 1e-6, "b = {}", free.b);
    // D_n = Φ_n(P_w)/Φ* − 1 in every group; ⟨δ⟩ = L_y* − L_y(0) over [2, 10] s (the 1 µm tone
    // averages out to < 1e-7 m over whole periods).
    assert_eq!(a.shear.len(), 6);
    for g in &a.shear {
        let before = phi_n(0.80, c, g.n) + 0.001; // the mean over offsets 0, 1, 2 × 0.001
        assert!(
            (g.dilatancy.mean - (before / phi_star - 1.0)).abs() < 1e-9,
            "n = {}",
            g.n
        );
        let delta = (1.0 / phi_star + 0.1) - (1.0 / before + 0.1);
        assert!(
            (g.mean_dilation_m.mean - delta).abs() < 1e-3 * delta.abs(),
            "n = {}",
            g.n
        );
        assert!(
            (g.peak.unwrap().frequency_hz - 5.0).abs() < 0.1 * 0.125,
            "{:?}",
            g.peak
        );
    }
    // A[D_{n+1} − D_n] = C X_n Φ_∞/(Φ*(1 + D_∞)) = C X_n = 1/n: the law with a = 1, b = 1.
    let s = &a.scaling[0];
    for p in &s.points {
        assert!((p.y - 1.0 / p.n).abs() < 1e-6, "n = {}: {}", p.n, p.y);
    }
    let f = s.fit.unwrap();
    assert!(
        (f.a - 1.0).abs() < 1e-6 && (f.b - 1.0).abs() < 1e-6,
        "{f:?}"
    );
}

#[test]
fn degenerate_input_is_a_clear_error_or_a_note() {
    // No protocol metadata: not a protocol run.
    let b = RunBuilder::new("free.mcap", None);
    match b.finish() {
        Err(AnalysisError::Run { run, what }) => {
            assert_eq!(run, "free.mcap");
            assert!(what.contains("protocol"), "{what}");
        }
        other => panic!("{other:?}"),
    }
    // A step before any gap sample: the topic is missing.
    let mut r = Recorder::new("nogap.mcap", 1, "r0");
    let msg = r#"{"t_s":0.1,"cycle":1,"phase":"compress","event":"step","target_pressure_n_per_m":1.0,"settled":true}"#;
    match r.b.message("/protocol/phase", msg.as_bytes()) {
        Err(AnalysisError::Run { what, .. }) => assert!(what.contains("/stage/position"), "{what}"),
        other => panic!("{other:?}"),
    }
    // A NaN written as null: a decode error naming the topic.
    match r
        .b
        .message("/stage/position", br#"{"t_s":0.2,"position_m":null}"#)
    {
        Err(AnalysisError::Run { what, .. }) => assert!(what.contains("/stage/position"), "{what}"),
        other => panic!("{other:?}"),
    }
    // One cycle: no X_n, no fits, no A — each said in the notes, and no NaN anywhere.
    let mut t = Recorder::new("short.mcap", 1, "r0");
    t.step("compress", 1, 100.0, 0.8);
    t.step("decompress", 1, 0.0, 0.79);
    let a = analyze(&[t.finish()]);
    assert!(a.training[0].x.is_empty());
    assert!(
        a.notes.iter().any(|n| n.contains("needs at least")),
        "{:?}",
        a.notes
    );
    let phi = &a.training[0].phi_at_max;
    assert_eq!(phi.len(), 1);
    assert!(phi[0].value.mean.is_finite() && phi[0].value.se.is_finite());
    assert!(serde_json::to_string(&a).is_ok());
}

/// runs.csv carries everything the laws need (issue 32, item 1): noisy constructed runs, written
/// and read back, give the same C, X_n, A, every point, the collapse and every bootstrap interval
/// to the last bit; a malformed file names its line and field.
/// Five trajectories trained 6 cycles to X_n = 1/(C n) (C = 50) and measured at n = 1 … 5, Φ*
/// drawn with an SD of `phi_star_sd` per measurement.
fn noisy_campaign(seed: u64, phi_star_sd: f64) -> Vec<RecordedRun> {
    campaign_compacting_to(seed, phi_star_sd, 6)
}

/// [`noisy_campaign`] whose Φ_n(P_max) stops compacting after cycle `last_compacting` (X_n = 0
/// beyond, so C is not resolved), while Φ_n(P_w) and so D_n go on as before.
fn campaign_compacting_to(seed: u64, phi_star_sd: f64, last_compacting: u32) -> Vec<RecordedRun> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let c = 50.0;
    let phi_star = 0.79;
    let mut runs = Vec::new();
    for r in 0..5 {
        let trajectory = format!("r{r}");
        let mut t = Recorder::new(&format!("train-{r}"), 6, &trajectory);
        let offset = 1e-3 * normal(&mut rng);
        t.step("prepare", 0, 0.1, 0.75);
        for n in 1..=6 {
            let noise = 3e-4 * normal(&mut rng);
            let compacted = n.min(last_compacting);
            t.step(
                "compress",
                n,
                100.0,
                phi_n(0.82, c, compacted) + offset + noise,
            );
            t.step("decompress", n, 0.0, phi_n(0.80, c, compacted) + offset);
        }
        runs.push(t.finish());
        for n in 1..=5 {
            let mut m = Recorder::new(&format!("m-{r}-{n}"), n - 1, &trajectory);
            let before = phi_n(0.80, c, n) + offset;
            m.step("compress_to_working", 0, 5.0, before);
            m.shear(before, phi_star + phi_star_sd * normal(&mut rng));
            runs.push(m.finish());
        }
    }
    runs
}

#[test]
fn runs_csv_redoes_the_reports_laws_and_intervals_to_the_last_bit() {
    use shearcell_analysis::runs_table;
    let runs = noisy_campaign(11, 2e-3);
    let a = analyze(&runs);
    let text = runs_table::write(&runs);
    assert_eq!(text.lines().count(), 1 + 5 * 6 + 5 * 5, "{text}");
    let back = runs_table::read(&text, "runs.csv").unwrap();
    assert_eq!(back.len(), runs.len());
    let b = analyze(&back);
    assert_eq!(a.training.len(), 1);
    for (x, y) in a.training.iter().zip(&b.training) {
        assert_eq!(x.x, y.x);
        assert_eq!(x.c, y.c);
        assert!(x.c_interval.is_some());
        assert_eq!(x.c_interval, y.c_interval);
        assert_eq!(x.c_inverse_interval, y.c_inverse_interval);
        assert_eq!(x.c_resolution, y.c_resolution);
    }
    assert_eq!(a.scaling, b.scaling);
    assert!(a.collapse.as_ref().is_some_and(|c| c.b_interval.is_some()));
    assert_eq!(a.collapse, b.collapse);
    for (g, h) in a.shear.iter().zip(&b.shear) {
        assert_eq!(
            (g.dilatancy, g.mean_dilation_m, g.phi_before, g.gap0_m),
            (h.dilatancy, h.mean_dilation_m, h.phi_before, h.gap0_m)
        );
    }

    let bad = text.replacen(",r0,", ",r0,,", 1);
    let e = runs_table::read(&bad, "runs.csv").unwrap_err().to_string();
    assert!(e.contains("runs.csv:2"), "{e}");
    let e = runs_table::read("row,trajectory\n", "runs.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected the header"), "{e}");
    let garbled = text.replacen("0.8", "O.8", 1);
    let e = runs_table::read(&garbled, "runs.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not a number"), "{e}");
}

/// The figures quote a law only where it is resolved (issue 32, item 5): the scaling figure's
/// legend gives the collapse's a n^−b for a quiet campaign, and says "not resolved" instead for
/// one whose Φ* scatter hides the steps of D_n.
#[test]
fn the_scaling_figure_quotes_the_collapse_only_where_it_is_resolved() {
    let dir = std::env::temp_dir().join(format!("shearcell-figure-{}", std::process::id()));
    for (phi_star_sd, resolved) in [(2e-5, true), (2e-2, false)] {
        let runs = noisy_campaign(11, phi_star_sd);
        let a = analyze(&runs);
        let c = a.collapse.as_ref().expect("a collapse");
        assert_eq!(c.resolution.is_resolved(), resolved, "{:?}", c.resolution);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        shearcell_analysis::plot::write_plots(&a, &runs, &dir).unwrap();
        let svg = std::fs::read_to_string(dir.join("scaling.svg")).unwrap();
        let quoted = format!("all: {:.2} n^−{:.2}", c.fit.a, c.fit.b);
        assert_eq!(svg.contains(&quoted), resolved, "{quoted}");
        assert_eq!(svg.contains("all: not resolved"), !resolved);
        // X_n's figure quotes each C only where that C is resolved.
        let svg = std::fs::read_to_string(dir.join("x_n.svg")).unwrap();
        let t = &a.training[0];
        let inverse = t.c_inverse_resolution.is_resolved();
        assert_eq!(
            svg.contains("1/(C n), C ="),
            inverse,
            "{:?}",
            t.c_inverse_resolution
        );
        assert_eq!(svg.contains("1/(C n): C not resolved"), !inverse);
        let recursion = t.c_resolution.is_resolved();
        assert_eq!(svg.contains("1/(C (n + n₀)), C ="), recursion);
        let free = t.x_exponent_resolution.is_resolved();
        assert_eq!(svg.contains("a n^−b: b not resolved"), !free);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// An unresolved law is reported by why, never by its value (issue 32, items 3 and 5), in the
/// table as in the demo's summary: a campaign whose Φ* scatter hides the steps of D_n has no
/// collapse printed; one whose pack stops compacting has no C, hence no A and no amplitude, but
/// with a single group its collapse keeps its exponent, which no scale changes.
#[test]
fn the_report_gives_why_instead_of_an_unresolved_value() {
    use shearcell_analysis::report::{laws_summary, table};
    use shearcell_analysis::resolution::Resolution;
    let noisy = analyze(&noisy_campaign(11, 2e-2));
    let text = table(&noisy);
    assert!(
        text.contains("all groups together: not resolved: "),
        "{text}"
    );
    assert!(!text.contains("all groups together: ("), "{text}");
    // Its X_n are clean (the training is not what is noisy): the free exponent is quoted.
    assert!(
        noisy.training[0].x_exponent_resolution.is_resolved(),
        "{:?}",
        noisy.training[0].x_exponent_resolution
    );
    assert!(text.contains("exponent's 90% interval"), "{text}");
    assert!(laws_summary(&noisy).contains("X_n = a n^−b, μ = 0.5: b = "));

    let runs = campaign_compacting_to(11, 2e-5, 3);
    let a = analyze(&runs);
    let t = &a.training[0];
    assert!(
        matches!(&t.c_resolution, Resolution::NotResolved { why } if why.contains("stopped compacting")),
        "{:?}",
        t.c_resolution
    );
    let c = a.collapse.as_ref().expect("a collapse");
    assert!(
        matches!(&c.resolution, Resolution::ExponentOnly { why } if why.contains("C of μ = 0.5")),
        "{:?}",
        c.resolution
    );
    assert!(!c.finite_n_resolution.is_resolved());
    let text = table(&a);
    for line in [
        "C from X_n = 1/(C (n + n₀)) (used for A): not resolved: ",
        "A = Φ_∞ C/(1 + D_∞) not resolved",
        "all groups together: ∝ n^−",
        "a/(n + n₀), n₀ from X_n: not resolved: ",
        "X_n fit, b free: not resolved: ",
    ] {
        assert!(text.contains(line), "{line} in {text}");
    }
    assert!(!text.contains("all groups together: ("), "{text}");
    // The figures say the same: neither X_n's exponent nor the collapse's amplitude quoted.
    let dir = std::env::temp_dir().join(format!("shearcell-unresolved-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    shearcell_analysis::plot::write_plots(&a, &runs, &dir).unwrap();
    let x_n = std::fs::read_to_string(dir.join("x_n.svg")).unwrap();
    assert!(x_n.contains("a n^−b: b not resolved"));
    let scaling = std::fs::read_to_string(dir.join("scaling.svg")).unwrap();
    assert!(scaling.contains("amplitude not resolved"));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = laws_summary(&a);
    assert!(summary.contains("amplitude not resolved"), "{summary}");
    assert!(summary.contains(&format!("n^−{:.2}", c.fit.b)), "{summary}");
}
