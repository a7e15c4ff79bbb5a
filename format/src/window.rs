//! The shear's averaging window: the one estimator of ⟨δ⟩ and of the mean gap whose Φ is Φ*_n.
//!
//! δ(t) = L_y(t) − L_y(0) is read from the displacement sensor (`/sensor/displacement`), zeroed
//! at its first sample at or after the shear's start; ⟨δ⟩ is its mean over the window. The mean
//! gap over the same window comes from `/stage/position`, and Φ*_n is Φ of that gap
//! ([`crate::PhiGeometry::phi`]). Both are plain means of the samples whose time lies in
//! `[start + w₀, start + w₁]`, ends included.

/// A running mean: the sum and the count of what was added, in the order added.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Mean {
    sum: f64,
    count: usize,
}

impl Mean {
    /// Add one value.
    pub fn add(&mut self, v: f64) {
        self.sum += v;
        self.count += 1;
    }

    /// The values added.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Their mean, if any was added.
    pub fn mean(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum / self.count as f64)
    }
}

/// A displacement sample seen by the window: δ, and whether it counts towards ⟨δ⟩.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dilation {
    /// δ = the sample less the first sample since the shear's start, m.
    pub delta_m: f64,
    /// Whether its time lies in the averaging window.
    pub in_window: bool,
}

/// The averaging window of one shear, fed the log's samples in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct ShearWindow {
    start_s: f64,
    from_s: f64,
    to_s: f64,
    zero_m: Option<f64>,
    gap: Mean,
    dilation: Mean,
}

impl ShearWindow {
    /// The window `[start_s + window_s[0], start_s + window_s[1]]` of a shear that started at
    /// `start_s` (the log's clock, s).
    pub fn new(start_s: f64, window_s: [f64; 2]) -> ShearWindow {
        ShearWindow {
            start_s,
            from_s: start_s + window_s[0],
            to_s: start_s + window_s[1],
            zero_m: None,
            gap: Mean::default(),
            dilation: Mean::default(),
        }
    }

    /// When the shear started (the log's clock, s).
    pub fn start_s(&self) -> f64 {
        self.start_s
    }

    /// Whether `t_s` lies in the window.
    pub fn contains(&self, t_s: f64) -> bool {
        (self.from_s..=self.to_s).contains(&t_s)
    }

    /// A gap sample (`/stage/position`): counted if it lies in the window.
    pub fn gap(&mut self, t_s: f64, gap_m: f64) {
        if self.contains(t_s) {
            self.gap.add(gap_m);
        }
    }

    /// A displacement sample: None before the shear's start, else its δ (the first such sample
    /// sets the zero), counted towards ⟨δ⟩ if it lies in the window.
    pub fn displacement(&mut self, t_s: f64, value_m: f64) -> Option<Dilation> {
        if t_s < self.start_s {
            return None;
        }
        let delta_m = value_m - *self.zero_m.get_or_insert(value_m);
        let in_window = self.contains(t_s);
        if in_window {
            self.dilation.add(delta_m);
        }
        Some(Dilation { delta_m, in_window })
    }

    /// The gap samples in the window so far.
    pub fn gap_samples(&self) -> usize {
        self.gap.count()
    }

    /// The displacement samples in the window so far.
    pub fn displacement_samples(&self) -> usize {
        self.dilation.count()
    }

    /// The mean gap over the window, m (None without a sample there).
    pub fn mean_gap_m(&self) -> Option<f64> {
        self.gap.mean()
    }

    /// ⟨δ⟩ over the window, m (None without a sample there).
    pub fn mean_dilation_m(&self) -> Option<f64> {
        self.dilation.mean()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_counts_its_own_samples_ends_included() {
        let mut w = ShearWindow::new(10.0, [1.0, 3.0]);
        // Before the shear: no δ, and a gap outside the window is not counted.
        assert_eq!(w.displacement(9.5, 5.0), None);
        w.gap(10.5, 100.0);
        // The first sample since the start is δ's zero.
        let first = w.displacement(10.0, 2.0).unwrap();
        assert_eq!((first.delta_m, first.in_window), (0.0, false));
        for (t, v) in [(11.0, 2.5), (12.0, 3.0), (13.0, 3.5), (13.5, 9.0)] {
            w.displacement(t, v);
            w.gap(t, v + 100.0);
        }
        // t = 11, 12, 13 are in [11, 13]: δ = 0.5, 1.0, 1.5.
        assert_eq!(w.displacement_samples(), 3);
        assert_eq!(w.mean_dilation_m(), Some(1.0));
        assert_eq!(w.gap_samples(), 3);
        assert_eq!(w.mean_gap_m(), Some(103.0));
    }

    #[test]
    fn an_empty_window_has_no_mean() {
        let mut w = ShearWindow::new(0.0, [5.0, 6.0]);
        w.displacement(1.0, 1.0);
        w.gap(1.0, 1.0);
        assert_eq!(w.mean_dilation_m(), None);
        assert_eq!(w.mean_gap_m(), None);
    }
}
