//! Initial geometry: rows of glued wall particles and random sequential addition of grains.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::spec::RowSpec;

/// A placed disk: centre and radius, in d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius.
    pub radius: f64,
}

/// A horizontal row of glued particles on y = `y`, spanning `length`. With `closed` the row is a
/// ring of period `length` (periodic x): spacings are scaled so that it closes exactly.
pub(crate) fn horizontal_row(
    rng: &mut ChaCha8Rng,
    row: &RowSpec,
    y: f64,
    length: f64,
    closed: bool,
) -> Vec<Placed> {
    let diameters = draw_diameters(rng, row, length, closed);
    lay_out(&diameters, row.spacing, length, closed)
        .into_iter()
        .zip(&diameters)
        .map(|(s, d)| Placed {
            x: s,
            y,
            radius: d / 2.0,
        })
        .collect()
}

/// A vertical column of glued particles on x = `x`, from y = `y0` to `y0 + length`.
pub(crate) fn vertical_column(
    rng: &mut ChaCha8Rng,
    row: &RowSpec,
    x: f64,
    y0: f64,
    length: f64,
) -> Vec<Placed> {
    let diameters = draw_diameters(rng, row, length, false);
    lay_out(&diameters, row.spacing, length, false)
        .into_iter()
        .zip(&diameters)
        .map(|(s, d)| Placed {
            x,
            y: y0 + s,
            radius: d / 2.0,
        })
        .collect()
}

/// Diameters drawn until the row (touching distance × spacing) covers `length`.
fn draw_diameters(rng: &mut ChaCha8Rng, row: &RowSpec, length: f64, closed: bool) -> Vec<f64> {
    let mut diameters = Vec::new();
    let mut covered = 0.0;
    loop {
        let d = if row.diameter_max > row.diameter_min {
            rng.gen_range(row.diameter_min..row.diameter_max)
        } else {
            row.diameter_min
        };
        if let Some(last) = diameters.last() {
            covered += row.spacing * (last + d) / 2.0;
        }
        diameters.push(d);
        let closing = if closed {
            row.spacing * (d + diameters[0]) / 2.0
        } else {
            0.0
        };
        if diameters.len() > 1 && covered + closing >= length {
            return diameters;
        }
    }
}

/// Centre coordinates along the row, scaled so the row spans exactly `length` (ring: closes).
fn lay_out(diameters: &[f64], spacing: f64, length: f64, closed: bool) -> Vec<f64> {
    let n = diameters.len();
    let gaps: Vec<f64> = (0..if closed { n } else { n - 1 })
        .map(|k| spacing * (diameters[k] + diameters[(k + 1) % n]) / 2.0)
        .collect();
    let total: f64 = gaps.iter().sum();
    let scale = if total > 0.0 { length / total } else { 1.0 };
    let mut s = 0.0;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        out.push(s);
        if let Some(g) = gaps.get(k) {
            s += g * scale;
        }
    }
    out
}

/// Random sequential addition of disks of the given radii (in order) into the rectangle
/// [x_lo, x_hi] × [y_lo, y_hi] (centres kept a radius inside), avoiding `obstacles` and each other.
/// Returns `Err(placed_count)` when `max_tries` attempts in a row fail.
#[allow(clippy::too_many_arguments)]
pub(crate) fn random_sequential_addition(
    rng: &mut ChaCha8Rng,
    radii: &[f64],
    x_range: (f64, f64),
    y_range: (f64, f64),
    period_x: Option<f64>,
    obstacles: &[Placed],
    max_tries: usize,
) -> Result<Vec<Placed>, usize> {
    let r_max = radii
        .iter()
        .copied()
        .chain(obstacles.iter().map(|o| o.radius))
        .fold(0.0_f64, f64::max);
    let grid = Grid::new(x_range, y_range, 2.0 * r_max, period_x);
    let mut grid = grid;
    for o in obstacles {
        grid.insert(*o);
    }
    let mut placed = Vec::with_capacity(radii.len());
    for &r in radii {
        let (x0, x1) = match period_x {
            Some(_) => (x_range.0, x_range.1),
            None => (x_range.0 + r, x_range.1 - r),
        };
        let (y0, y1) = (y_range.0 + r, y_range.1 - r);
        if x1 <= x0 || y1 <= y0 {
            return Err(placed.len());
        }
        let mut ok = false;
        for _ in 0..max_tries {
            let candidate = Placed {
                x: rng.gen_range(x0..x1),
                y: rng.gen_range(y0..y1),
                radius: r,
            };
            if grid.is_free(&candidate) {
                grid.insert(candidate);
                placed.push(candidate);
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(placed.len());
        }
    }
    Ok(placed)
}

/// A uniform bucket grid for overlap queries during placement.
struct Grid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    period_x: Option<f64>,
    buckets: Vec<Vec<Placed>>,
}

impl Grid {
    fn new(x_range: (f64, f64), y_range: (f64, f64), cell: f64, period_x: Option<f64>) -> Grid {
        let margin = cell;
        let x0 = x_range.0 - margin;
        let y0 = y_range.0 - margin;
        let nx = (((x_range.1 - x_range.0) + 2.0 * margin) / cell)
            .ceil()
            .max(1.0) as usize;
        let ny = (((y_range.1 - y_range.0) + 2.0 * margin) / cell)
            .ceil()
            .max(1.0) as usize;
        Grid {
            x0,
            y0,
            cell,
            nx,
            ny,
            period_x,
            buckets: vec![Vec::new(); nx * ny],
        }
    }

    fn index(&self, x: f64, y: f64) -> (usize, usize) {
        let ix = ((x - self.x0) / self.cell)
            .floor()
            .clamp(0.0, (self.nx - 1) as f64) as usize;
        let iy = ((y - self.y0) / self.cell)
            .floor()
            .clamp(0.0, (self.ny - 1) as f64) as usize;
        (ix, iy)
    }

    fn insert(&mut self, p: Placed) {
        let (ix, iy) = self.index(p.x, p.y);
        self.buckets[iy * self.nx + ix].push(p);
    }

    fn is_free(&self, p: &Placed) -> bool {
        // Periodic images are handled by testing the shifted candidate too.
        let period = self.period_x.unwrap_or(0.0);
        let shifts: &[f64] = if self.period_x.is_some() {
            &[0.0, -1.0, 1.0]
        } else {
            &[0.0]
        };
        for &sx in shifts {
            let x = p.x + sx * period;
            let (ix, iy) = self.index(x, p.y);
            for jy in iy.saturating_sub(1)..=(iy + 1).min(self.ny - 1) {
                for jx in ix.saturating_sub(1)..=(ix + 1).min(self.nx - 1) {
                    for o in &self.buckets[jy * self.nx + jx] {
                        let (dx, dy) = (x - o.x, p.y - o.y);
                        let rs = p.radius + o.radius;
                        if dx * dx + dy * dy < rs * rs {
                            return false;
                        }
                    }
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn closed_row_closes_exactly_and_touches() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let row = RowSpec::default();
        let p = horizontal_row(&mut rng, &row, 0.0, 60.0, true);
        // The last-to-first gap wraps around the period and is a scaled touching distance.
        let n = p.len();
        let wrap = 60.0 - p[n - 1].x + p[0].x;
        let touching = p[n - 1].radius + p[0].radius;
        assert!((wrap / touching - (p[1].x - p[0].x) / (p[0].radius + p[1].radius)).abs() < 1e-9);
        // Scale within a few per cent of touching (the paper's rows: 0.98–0.99 in gen_pack.py).
        assert!(
            (wrap / touching - 1.0).abs() < 0.06,
            "scale {}",
            wrap / touching
        );
    }

    #[test]
    fn rsa_places_without_overlap_across_the_period() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let radii = vec![0.5; 100];
        let p = random_sequential_addition(
            &mut rng,
            &radii,
            (0.0, 10.0),
            (0.0, 30.0),
            Some(10.0),
            &[],
            10_000,
        )
        .unwrap();
        for (a, pa) in p.iter().enumerate() {
            for pb in &p[a + 1..] {
                let mut dx = pa.x - pb.x;
                dx -= 10.0 * (dx / 10.0).round();
                let dy = pa.y - pb.y;
                assert!((dx * dx + dy * dy).sqrt() >= 1.0 - 1e-12);
            }
        }
    }
}
