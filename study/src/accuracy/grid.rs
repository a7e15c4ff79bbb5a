//! The settings the study runs: each knob's values around the base setting (full or quick).

use super::*;

/// The values each knob takes.
pub(super) struct Grid {
    /// 1 / (dt as a fraction of the collision time), coarse to fine.
    dt: &'static [f64],
    /// Kinetic energy per grain, m g d, loose to tight.
    tolerance: &'static [f64],
    /// Margins of dt from the load (the fixed dt is this knob's reference).
    load_margin: &'static [f64],
    /// Verlet skin, d.
    skin: &'static [f64],
    /// Disks per size.
    grains: &'static [usize],
    /// The seeds every setting runs (K realizations, shared: the errors are paired).
    seeds: &'static [u64],
}

/// The full study: 15 values × 12 seeds, about 100 CPU-minutes (an hour with `--jobs 2` on 2
/// cores, from the one-seed study's run times); 12 pairs resolve an error of about 0.8 of the
/// seed-to-seed spread (2 √(2/12)).
pub(super) const FULL: Grid = Grid {
    dt: &[10.0, 20.0, 50.0, 100.0, 200.0],
    tolerance: &[1e-6, 1e-7, 1e-8, 1e-9, 1e-10],
    load_margin: &[1.0, 2.0],
    skin: &[0.1, 0.3, 1.0],
    grains: &[50, 100, 200],
    seeds: &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12],
};

pub(super) const QUICK: Grid = Grid {
    dt: &[20.0, 50.0],
    tolerance: &[1e-7, 1e-9],
    load_margin: &[2.0],
    skin: &[0.1, 0.3],
    grains: &[10, 20],
    seeds: &[1, 2],
};

/// The base setting, at the first seed: the defaults (dt = t_c/50, 1e-9 m g d, skin 0.3, the
/// fixed dt) on the base size.
pub(super) fn base_setting(quick: bool) -> Setting {
    let grid = if quick { &QUICK } else { &FULL };
    Setting {
        knob: Knob::Dt,
        label: String::new(),
        dt_fraction: 1.0 / 50.0,
        tolerance_mgd: 1e-9,
        skin: 0.3,
        load_margin: None,
        grains: if quick { 20 } else { 100 },
        seed: grid.seeds[0],
    }
}

/// The settings of a study: every knob's values, each at every seed.
pub(super) fn settings(quick: bool) -> Vec<Setting> {
    let base = base_setting(quick);
    let grid = if quick { &QUICK } else { &FULL };
    let mut values = Vec::new();
    for &d in grid.dt {
        values.push(Setting {
            knob: Knob::Dt,
            label: format!("1/{d}"),
            dt_fraction: 1.0 / d,
            ..base.clone()
        });
    }
    for &t in grid.tolerance {
        values.push(Setting {
            knob: Knob::Tolerance,
            label: format!("{t:.0e}"),
            tolerance_mgd: t,
            ..base.clone()
        });
    }
    // The reference first: the fixed dt.
    values.push(Setting {
        knob: Knob::LoadDt,
        label: "fixed".into(),
        ..base.clone()
    });
    for &m in grid.load_margin {
        values.push(Setting {
            knob: Knob::LoadDt,
            label: format!("{m}"),
            load_margin: Some(m),
            ..base.clone()
        });
    }
    for &s in grid.skin {
        values.push(Setting {
            knob: Knob::Skin,
            label: format!("{s}"),
            skin: s,
            ..base.clone()
        });
    }
    for &g in grid.grains {
        values.push(Setting {
            knob: Knob::Grains,
            label: format!("{g}"),
            grains: g,
            ..base.clone()
        });
    }
    values
        .into_iter()
        .flat_map(|v| {
            grid.seeds
                .iter()
                .map(move |&seed| Setting { seed, ..v.clone() })
        })
        .collect()
}
