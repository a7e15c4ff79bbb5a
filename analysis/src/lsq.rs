//! Weighted least squares on nalgebra, each with the parameter covariance (JᵀWJ)⁻¹: linear
//! (solved through the SVD of the weighted design, so a near-degenerate design is a clear
//! refusal, not a wild answer) and nonlinear (the `levenberg-marquardt` crate, with weights that
//! may follow the parameters, for fits that weigh relative errors). The fits of [`crate::fit`] are
//! built on these two.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, VecStorage, U1};

/// A least-squares solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The parameters.
    pub params: DVector<f64>,
    /// Their covariance (JᵀWJ)⁻¹, unscaled: multiply by χ²/dof where the weights are relative.
    pub covariance: DMatrix<f64>,
    /// Σ w (y − model)².
    pub chi2: f64,
}

/// Relative singular value below which a design is taken as degenerate.
const RANK_TOLERANCE: f64 = 1e-12;

/// (JᵀWJ)⁻¹ from the SVD of √W J; None if J does not determine every parameter.
fn covariance(weighted_design: DMatrix<f64>) -> Option<DMatrix<f64>> {
    // nalgebra's SVD panics on a non-finite entry (an infinite weight, a NaN gradient).
    if weighted_design.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let svd = weighted_design.svd(false, true);
    let v_t = svd.v_t?;
    let s = &svd.singular_values;
    let largest = s.iter().copied().fold(0.0, f64::max);
    if !(largest.is_finite() && largest > 0.0) || s.iter().any(|&x| x <= RANK_TOLERANCE * largest) {
        return None;
    }
    let inv_s2 = DMatrix::from_diagonal(&s.map(|x| 1.0 / (x * x)));
    Some(v_t.transpose() * inv_s2 * v_t)
}

/// √w times each row of `m`.
fn weigh_rows(mut m: DMatrix<f64>, w: &DVector<f64>) -> DMatrix<f64> {
    for (mut row, w) in m.row_iter_mut().zip(w.iter()) {
        row *= w.sqrt();
    }
    m
}

/// Minimise Σ w_i (y_i − (X p)_i)² exactly. None if `design` (one row per point) does not
/// determine every parameter.
pub(crate) fn linear(
    design: &DMatrix<f64>,
    y: &DVector<f64>,
    w: &DVector<f64>,
) -> Option<Solution> {
    let a = weigh_rows(design.clone(), w);
    let b = y.zip_map(w, |y, w| y * w.sqrt());
    let covariance = covariance(a.clone())?;
    let params = &covariance * (a.transpose() * b);
    let residual = y - design * &params;
    let chi2 = residual.zip_map(w, |r, w| w * r * r).sum();
    params.iter().all(|p| p.is_finite()).then_some(Solution {
        params,
        covariance,
        chi2,
    })
}

/// A model of one abscissa: its value and its gradient in the parameters at `x`.
pub type Model<'a> = &'a dyn Fn(f64, &DVector<f64>) -> (f64, DVector<f64>);

/// How many times the weights of [`nonlinear`] are renewed before it gives up.
const MAX_REWEIGHTS: usize = 100;
/// The relative change of every parameter under which renewed weights have settled.
const SETTLED: f64 = 1e-12;

/// Minimise Σ w_i(p) (y_i − f(x_i; p))² from `start`, `weights` giving the weights at the
/// current parameters (constant for known σ): the weights are held, the `levenberg-marquardt`
/// crate (MINPACK's trust-region LM) minimises, the weights are renewed at its minimum, until the
/// parameters settle (for weights that follow the fit, the fixed point where the weights are the
/// minimum's own, as relative errors need). A model non-finite at a trial step makes that step
/// fail (the trust region shrinks). None if it does not converge or the minimum does not
/// determine every parameter.
pub(crate) fn nonlinear(
    x: &[f64],
    y: &[f64],
    model: Model<'_>,
    weights: &dyn Fn(&DVector<f64>) -> DVector<f64>,
    start: DVector<f64>,
) -> Option<Solution> {
    // The problem with the weights held at those of `p`; None where a weight is not a finite,
    // non-negative number.
    let weighted_at = |p: &DVector<f64>| {
        let w = weights(p);
        w.iter()
            .all(|w| w.is_finite() && *w >= 0.0)
            .then(|| Weighted {
                x,
                y,
                model,
                sqrt_w: w.map(f64::sqrt),
                params: p.clone(),
            })
    };
    let mut p = start;
    for _ in 0..MAX_REWEIGHTS {
        let (solved, report) = LevenbergMarquardt::new().minimize(weighted_at(&p)?);
        if !report.termination.was_successful() {
            return None;
        }
        let next = solved.params;
        let settled = next
            .iter()
            .zip(p.iter())
            .all(|(a, b)| (a - b).abs() <= SETTLED * b.abs().max(SETTLED));
        p = next;
        if settled {
            let at_minimum = weighted_at(&p)?;
            let r = at_minimum.residuals()?;
            let covariance = covariance(at_minimum.jacobian()?)?;
            return Some(Solution {
                params: p,
                covariance,
                chi2: r.norm_squared(),
            });
        }
    }
    None
}

/// The weighted residuals √w (f(x; p) − y) of [`nonlinear`] with the weights held, as the
/// `levenberg-marquardt` crate takes a problem.
struct Weighted<'a> {
    x: &'a [f64],
    y: &'a [f64],
    model: Model<'a>,
    sqrt_w: DVector<f64>,
    params: DVector<f64>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Weighted<'_> {
    type ResidualStorage = VecStorage<f64, Dyn, U1>;
    type JacobianStorage = VecStorage<f64, Dyn, Dyn>;
    type ParameterStorage = VecStorage<f64, Dyn, U1>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.params.copy_from(p);
    }

    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }

    /// Infinite where the model is not finite: the solver then refuses the step.
    fn residuals(&self) -> Option<DVector<f64>> {
        let mut r = DVector::zeros(self.x.len());
        for (i, (&xi, &yi)) in self.x.iter().zip(self.y).enumerate() {
            let (f, _) = (self.model)(xi, &self.params);
            r[i] = if f.is_finite() {
                self.sqrt_w[i] * (f - yi)
            } else {
                f64::INFINITY
            };
        }
        Some(r)
    }

    /// None where the gradient is not finite (asked only at accepted parameters).
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(self.x.len(), self.params.len());
        for (i, &xi) in self.x.iter().enumerate() {
            let (_, g) = (self.model)(xi, &self.params);
            if g.iter().any(|v| !v.is_finite()) {
                return None;
            }
            j.set_row(i, &(g.transpose() * self.sqrt_w[i]));
        }
        Some(j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_line_through_exact_points_and_its_covariance() {
        // y = 2 + 3x at x = 0, 1, 2, 3, unit weights: exact, and (XᵀX)⁻¹ known in closed form.
        let x = [0.0, 1.0, 2.0, 3.0];
        let design = DMatrix::from_fn(4, 2, |i, c| if c == 0 { 1.0 } else { x[i] });
        let y = DVector::from_iterator(4, x.iter().map(|x| 2.0 + 3.0 * x));
        let s = linear(&design, &y, &DVector::from_element(4, 1.0)).unwrap();
        assert!((s.params[0] - 2.0).abs() < 1e-12 && (s.params[1] - 3.0).abs() < 1e-12);
        // XᵀX = [[4, 6], [6, 14]], det 20: inverse [[0.7, −0.3], [−0.3, 0.2]].
        assert!((s.covariance[(0, 0)] - 0.7).abs() < 1e-12);
        assert!((s.covariance[(0, 1)] + 0.3).abs() < 1e-12);
        assert!((s.covariance[(1, 1)] - 0.2).abs() < 1e-12);
        assert!(s.chi2 < 1e-20);
    }

    #[test]
    fn a_degenerate_design_is_refused() {
        let design = DMatrix::from_fn(3, 2, |_, _| 1.0);
        let y = DVector::from_element(3, 1.0);
        assert!(linear(&design, &y, &DVector::from_element(3, 1.0)).is_none());
        // An infinite weight (a zero error bar) is refused, not a panic inside the SVD.
        let design = DMatrix::from_fn(3, 2, |i, c| if c == 0 { 1.0 } else { i as f64 });
        let w = DVector::from_vec(vec![1.0, f64::INFINITY, 1.0]);
        assert!(linear(&design, &y, &w).is_none());
    }

    #[test]
    fn an_exponential_decay_is_found_from_afar() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|x| 5.0 * (-0.3 * x).exp()).collect();
        let model = |x: f64, p: &DVector<f64>| {
            let e = (-p[1] * x).exp();
            (p[0] * e, DVector::from_vec(vec![e, -p[0] * x * e]))
        };
        let ones = |_: &DVector<f64>| DVector::from_element(10, 1.0);
        let s = nonlinear(&x, &y, &model, &ones, DVector::from_vec(vec![1.0, 1.0])).unwrap();
        assert!(
            (s.params[0] - 5.0).abs() < 1e-9 && (s.params[1] - 0.3).abs() < 1e-9,
            "{s:?}"
        );
    }
}
