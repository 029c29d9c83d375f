//! Logistic regression (Eq. 2), `P(z = 1 | x) = 1 / (1 + exp(-(xᵀθ + b)))`,
//! fitted by maximum likelihood (Sec. 3.4: θ* = argmax ∏ P(z_i | x_i; θ))
//! with a small L2 penalty on θ (not on the bias b) so that separable data
//! still have a finite optimum.
//!
//! Newton / IRLS: at each iteration the (d+1)x(d+1) negative Hessian
//! `Zᵀ W Z + λ I'` is built in row blocks with faer and solved by Cholesky;
//! the step is halved until the penalised log-likelihood increases
//! (Armijo condition). The fit stops when the gradient norm per sample falls
//! below `tol`; hitting `max_iter` first is an error, never a silent result.

use faer::MatRef;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::features::{check_row_finite, check_rows, Features, Standardizer};
use crate::linalg::{design_matrix, mat_t_vec, mat_vec, weighted_gram, Cholesky};

/// Hyper-parameters of the Newton fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogisticConfig {
    /// λ in the objective `Σ_i log P(z_i | x_i) - λ/2 ||θ||²` (summed, not
    /// averaged, log-likelihood; θ on standardised features; bias free).
    pub l2: f64,
    /// Stop when `||∇||₂ / n` (gradient of the penalised objective, per
    /// sample) is at most this.
    pub tol: f64,
    /// Newton iterations allowed before reporting non-convergence.
    pub max_iter: usize,
    /// Step halvings allowed per iteration before reporting failure.
    pub max_halvings: usize,
}

impl Default for LogisticConfig {
    fn default() -> Self {
        Self {
            l2: 1.0,
            tol: 1e-8,
            max_iter: 50,
            max_halvings: 30,
        }
    }
}

impl LogisticConfig {
    pub(crate) fn validate(&self) -> Result<()> {
        if !(self.l2.is_finite() && self.l2 >= 0.0) {
            return Err(LearnError::Parameter {
                name: "l2",
                reason: format!("{} is not a finite value >= 0", self.l2),
            });
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(LearnError::Parameter {
                name: "tol",
                reason: format!("{} is not a finite value > 0", self.tol),
            });
        }
        if self.max_iter == 0 {
            return Err(LearnError::Parameter {
                name: "max_iter",
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// What the fit did; stored in the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitReport {
    /// Newton steps taken.
    pub iterations: usize,
    /// `||∇||₂ / n` at the returned parameters (below `tol`).
    pub grad_norm: f64,
    /// Summed log-likelihood at the returned parameters.
    pub log_likelihood: f64,
    /// Penalised objective at the returned parameters.
    pub objective: f64,
    pub rows: usize,
    pub positives: usize,
    pub negatives: usize,
}

/// A fitted logistic model on standardised features: `η = b + Σ_j w_j z_j`
/// with `z` from the accompanying [`Standardizer`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogisticModel {
    pub bias: f64,
    /// One weight per feature dimension (0 for dimensions constant in
    /// training).
    pub weights: Vec<f64>,
    pub fit: FitReport,
}

impl LogisticModel {
    /// Linear score `b + wᵀ z(x)` of one raw feature row.
    pub fn logit(&self, std: &Standardizer, x: &[f64]) -> f64 {
        let mut eta = self.bias;
        for (j, (&w, &xj)) in self.weights.iter().zip(x).enumerate() {
            if w != 0.0 {
                eta += w * std.z(j, xj);
            }
        }
        eta
    }

    /// Coefficients on the raw (unstandardised) features: `η = b' + w'ᵀ x`;
    /// `None` when the standardisation compresses (then η is not linear in x).
    pub fn raw_coefficients(&self, std: &Standardizer) -> Option<(f64, Vec<f64>)> {
        if std.log_scale.is_some() {
            return None;
        }
        let mut bias = self.bias;
        let w = self
            .weights
            .iter()
            .enumerate()
            .map(|(j, &w)| {
                if std.std[j] > 0.0 {
                    let c = w / std.std[j];
                    bias -= c * std.mean[j];
                    c
                } else {
                    0.0
                }
            })
            .collect();
        Some((bias, w))
    }

    /// `P(z = 1 | x)` for every row of `x` (Eq. 2).
    pub fn predict_proba(&self, std: &Standardizer, x: Features<'_>) -> Result<Vec<f64>> {
        if x.cols() != self.weights.len() {
            return Err(LearnError::Dims {
                expected: self.weights.len(),
                got: x.cols(),
            });
        }
        (0..x.rows())
            .map(|r| {
                let row = x.row(r);
                check_row_finite(row, r)?;
                Ok(sigmoid(self.logit(std, row)))
            })
            .collect()
    }
}

/// Numerically stable logistic function (no overflow for any finite η).
#[inline]
pub fn sigmoid(eta: f64) -> f64 {
    if eta >= 0.0 {
        1.0 / (1.0 + (-eta).exp())
    } else {
        let e = eta.exp();
        e / (1.0 + e)
    }
}

/// `log(1 + exp(η))` without overflow or loss of precision.
#[inline]
pub fn softplus(eta: f64) -> f64 {
    eta.max(0.0) + (-eta.abs()).exp().ln_1p()
}

/// Summed Bernoulli log-likelihood `Σ y η - log(1 + e^η)`.
pub fn log_likelihood(eta: &[f64], y: &[f64]) -> f64 {
    eta.iter().zip(y).map(|(&e, &y)| y * e - softplus(e)).sum()
}

/// Fits Eq. 2 on `rows` of `x` with labels `labels` (indexed like `x`'s rows),
/// using the given standardisation. `threads` only changes speed, never the
/// result.
pub fn fit_logistic(
    x: Features<'_>,
    labels: &[bool],
    rows: &[usize],
    std: &Standardizer,
    cfg: &LogisticConfig,
    threads: usize,
) -> Result<LogisticModel> {
    cfg.validate()?;
    if labels.len() != x.rows() {
        return Err(LearnError::Length {
            what: "labels",
            expected: x.rows(),
            got: labels.len(),
        });
    }
    if std.dims() != x.cols() {
        return Err(LearnError::Dims {
            expected: std.dims(),
            got: x.cols(),
        });
    }
    if rows.is_empty() {
        return Err(LearnError::Empty {
            context: String::new(),
        });
    }
    check_rows(rows, x.rows())?;
    let positives = rows.iter().filter(|&&r| labels[r]).count();
    let negatives = rows.len() - positives;
    if positives == 0 || negatives == 0 {
        return Err(LearnError::OneClass {
            context: String::new(),
            n: rows.len(),
            positive: positives > 0,
        });
    }
    let active = std.active();
    let started = std::time::Instant::now();
    let z = design_matrix(x, rows, std, &active)?;
    tracing::debug!(
        rows = rows.len(),
        columns = z.ncols(),
        secs = started.elapsed().as_secs_f64(),
        "design matrix built"
    );
    let y: Vec<f64> = rows
        .iter()
        .map(|&r| if labels[r] { 1.0 } else { 0.0 })
        .collect();
    let fit = newton(z.as_ref(), &y, cfg, threads)?;
    let mut weights = vec![0.0; x.cols()];
    for (k, &j) in active.iter().enumerate() {
        weights[j] = fit.theta[k];
    }
    Ok(LogisticModel {
        bias: fit.theta[active.len()],
        weights,
        fit: FitReport {
            iterations: fit.iterations,
            grad_norm: fit.grad_norm,
            log_likelihood: fit.log_likelihood,
            objective: fit.objective,
            rows: rows.len(),
            positives,
            negatives,
        },
    })
}

pub(crate) struct NewtonFit {
    /// Parameters, one per design column; the last column is the bias.
    pub theta: Vec<f64>,
    pub iterations: usize,
    pub grad_norm: f64,
    pub log_likelihood: f64,
    pub objective: f64,
}

/// Penalty `λ/2 Σ θ_k²` over all but the last (bias) parameter.
fn penalty(theta: &[f64], l2: f64) -> f64 {
    let p = theta.len();
    0.5 * l2 * theta[..p - 1].iter().map(|t| t * t).sum::<f64>()
}

/// Newton / IRLS on a design matrix whose last column is the bias.
pub(crate) fn newton(
    z: MatRef<'_, f64>,
    y: &[f64],
    cfg: &LogisticConfig,
    threads: usize,
) -> Result<NewtonFit> {
    let (n, p) = (z.nrows(), z.ncols());
    let nf = n as f64;

    // Start from the intercept-only optimum: the bias gradient is then zero
    // and Newton needs one or two fewer iterations.
    let mean_y = y.iter().sum::<f64>() / nf;
    let mut theta = vec![0.0; p];
    theta[p - 1] = (mean_y / (1.0 - mean_y)).ln();
    let mut eta = vec![theta[p - 1]; n];
    let mut ll = log_likelihood(&eta, y);
    let mut obj = ll - penalty(&theta, cfg.l2);

    let mut iteration = 0;
    loop {
        let prob: Vec<f64> = eta.iter().map(|&e| sigmoid(e)).collect();
        let resid: Vec<f64> = prob.iter().zip(y).map(|(&p, &y)| y - p).collect();
        let mut grad = mat_t_vec(z, &resid);
        for k in 0..p - 1 {
            grad[k] -= cfg.l2 * theta[k];
        }
        let grad_norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt() / nf;
        tracing::info!(
            iteration,
            grad_norm,
            log_likelihood = ll,
            objective = obj,
            "logistic Newton"
        );
        if grad_norm <= cfg.tol {
            return Ok(NewtonFit {
                theta,
                iterations: iteration,
                grad_norm,
                log_likelihood: ll,
                objective: obj,
            });
        }
        if iteration >= cfg.max_iter {
            return Err(LearnError::NotConverged {
                iterations: iteration,
                grad_norm,
                tol: cfg.tol,
            });
        }

        // Negative Hessian of the penalised objective.
        let started = std::time::Instant::now();
        let w: Vec<f64> = prob.iter().map(|&p| p * (1.0 - p)).collect();
        let mut h = weighted_gram(z, Some(&w), threads);
        for k in 0..p - 1 {
            h[(k, k)] += cfg.l2;
        }
        let hessian_secs = started.elapsed().as_secs_f64();
        let step = Cholesky::new(h.as_ref(), "logistic Hessian")?.solve_vec(&grad);
        tracing::debug!(
            iteration,
            hessian_secs,
            solve_secs = started.elapsed().as_secs_f64() - hessian_secs,
            "logistic Newton system"
        );
        let z_step = mat_vec(z, &step);
        let slope: f64 = grad.iter().zip(&step).map(|(g, s)| g * s).sum();

        // Step halving with an Armijo test; the slack absorbs rounding in the
        // n-term sum, which would otherwise reject steps at the optimum.
        let slack = 64.0 * f64::EPSILON * (obj.abs() + 1.0);
        let mut t = 1.0;
        let mut halvings = 0;
        loop {
            let theta_t: Vec<f64> = theta.iter().zip(&step).map(|(a, s)| a + t * s).collect();
            let eta_t: Vec<f64> = eta.iter().zip(&z_step).map(|(e, d)| e + t * d).collect();
            let ll_t = log_likelihood(&eta_t, y);
            let obj_t = ll_t - penalty(&theta_t, cfg.l2);
            if obj_t.is_finite() && obj_t >= obj + 1e-4 * t * slope - slack {
                theta = theta_t;
                eta = eta_t;
                ll = ll_t;
                obj = obj_t;
                break;
            }
            halvings += 1;
            if halvings > cfg.max_halvings {
                return Err(LearnError::LineSearch {
                    iteration,
                    halvings: cfg.max_halvings,
                    grad_norm,
                });
            }
            t *= 0.5;
        }
        if halvings > 0 {
            tracing::debug!(iteration, step = t, "logistic Newton step halved");
        }
        iteration += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stable_scalar_functions() {
        assert_eq!(sigmoid(0.0), 0.5);
        assert!(sigmoid(800.0) == 1.0 && sigmoid(-800.0) >= 0.0);
        assert!((sigmoid(-30.0) - (-30.0f64).exp() / (1.0 + (-30.0f64).exp())).abs() < 1e-25);
        assert_eq!(softplus(1000.0), 1000.0);
        assert!((softplus(-1000.0)).abs() < 1e-300);
        assert!((softplus(0.3) - (1.0 + 0.3f64.exp()).ln()).abs() < 1e-15);
        // For very negative η, log(1+e^η) ≈ e^η with full relative precision.
        let e = -40.0f64;
        assert!((softplus(e) / e.exp() - 1.0).abs() < 1e-12);
    }
}
