//! Φ from the gap: the one formula every reader and writer of the log uses.

/// What Φ = grain_area_m2 / (free_width_m × (L_y − gap_offset_m)) needs, in SI: the `sample`
/// metadata's fields of the same names ([`crate::metadata::SampleMeta::phi_geometry`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhiGeometry {
    /// Area of the grains, m².
    pub grain_area_m2: f64,
    /// Width between the side walls (the cell's when periodic), m.
    pub free_width_m: f64,
    /// The gap less the grains' free height, m.
    pub gap_offset_m: f64,
}

impl PhiGeometry {
    /// Φ at the gap L_y = `gap_m`, where it makes sense: a free height, a width and a grain area
    /// above 0 (None otherwise).
    pub fn phi(&self, gap_m: f64) -> Option<f64> {
        let free = gap_m - self.gap_offset_m;
        (free > 0.0 && self.free_width_m > 0.0 && self.grain_area_m2 > 0.0)
            .then(|| self.grain_area_m2 / (self.free_width_m * free))
    }
}

/// The paper's dilatancy D = Φ_n(P_w) / Φ*_n − 1: the packing fraction before the shear over its
/// mean in the averaging window, less one. The one formula of it (the analysis, the dashboard,
/// the accuracy study).
pub fn dilatancy(phi_before: f64, phi_sheared: f64) -> f64 {
    phi_before / phi_sheared - 1.0
}

#[cfg(test)]
mod tests {
    use super::PhiGeometry;

    #[test]
    fn phi_is_area_over_free_area_and_none_without_one() {
        let g = PhiGeometry {
            grain_area_m2: 2.0,
            free_width_m: 2.0,
            gap_offset_m: 0.1,
        };
        assert_eq!(g.phi(1.1), Some(1.0));
        assert_eq!(g.phi(0.1), None);
        assert_eq!(
            PhiGeometry {
                free_width_m: 0.0,
                ..g
            }
            .phi(1.1),
            None
        );
    }
}
