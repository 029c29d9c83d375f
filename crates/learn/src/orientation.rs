//! Wrist orientation at the grasping point (Appendix).
//!
//! A parallel-plate gripper is symmetric under a rotation by π, so angles are
//! represented by `y(θ) = [cos 2θ, sin 2θ]` (then `y(θ + Nπ) = y(θ)`). The
//! model is `P(y | x; w, K) = N(y; wᵀx, K⁻¹)`: a linear regression of `y` on
//! the (standardised) features, with `K` the precision matrix of the
//! residuals. Maximising the conditional log-likelihood gives `w` by least
//! squares (here with a small L2 term, solved by Cholesky with faer) and
//! `K⁻¹` as the residual covariance. For a new patch, `q = wᵀx` and the MAP
//! estimate on the unit circle is `y* = Kq / ||Kq||₂` (the Appendix's closed
//! form, derived there under `K ≈ σ²I`, i.e. angles roughly uniform in
//! training); the angle is `θ = atan2(y₂, y₁) / 2` in `[-π/2, π/2)`.

use std::f64::consts::{FRAC_PI_2, PI};

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::features::{check_row_finite, check_rows, Features, Standardizer};
use crate::linalg::{design_matrix, mat_t_vec, weighted_gram, Cholesky};

/// `[cos 2θ, sin 2θ]`.
pub fn angle_to_y(theta: f64) -> [f64; 2] {
    [(2.0 * theta).cos(), (2.0 * theta).sin()]
}

/// `atan2(y₂, y₁) / 2`, wrapped into `[-π/2, π/2)`.
pub fn y_to_angle(y: [f64; 2]) -> f64 {
    let t = 0.5 * y[1].atan2(y[0]);
    // atan2 returns (-π, π], so t is in (-π/2, π/2]; fold the one end.
    if t >= FRAC_PI_2 {
        t - PI
    } else {
        t
    }
}

/// Distance between two gripper angles modulo π, in `[0, π/2]` radians.
pub fn angle_difference_mod_pi(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// The fitted orientation regressor (on standardised features).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationModel {
    /// Weights of `cos 2θ`, one per feature dimension.
    pub weights_cos: Vec<f64>,
    /// Weights of `sin 2θ`, one per feature dimension.
    pub weights_sin: Vec<f64>,
    /// Intercepts of `[cos 2θ, sin 2θ]`.
    pub bias: [f64; 2],
    /// `K`, the 2x2 precision (inverse residual covariance), row-major.
    pub precision: [[f64; 2]; 2],
    /// L2 penalty used in the fit.
    pub l2: f64,
    /// Training rows (samples with an angle label).
    pub rows: usize,
    /// Fraction of the training rows predicted within 30° (mod π).
    pub train_within_30deg: f64,
}

impl OrientationModel {
    /// `q = wᵀ z(x)` for one raw feature row.
    pub fn q(&self, std: &Standardizer, x: &[f64]) -> [f64; 2] {
        let mut q = self.bias;
        for (j, &xj) in x.iter().enumerate() {
            let z = std.z(j, xj);
            if z != 0.0 {
                q[0] += self.weights_cos[j] * z;
                q[1] += self.weights_sin[j] * z;
            }
        }
        q
    }

    /// MAP `y* = Kq / ||Kq||`. When `Kq = 0` (no information) the result is
    /// `[1, 0]`, i.e. angle 0.
    pub fn map_y(&self, q: [f64; 2]) -> [f64; 2] {
        let k = self.precision;
        let kq = [
            k[0][0] * q[0] + k[0][1] * q[1],
            k[1][0] * q[0] + k[1][1] * q[1],
        ];
        let norm = kq[0].hypot(kq[1]);
        if norm > 0.0 {
            [kq[0] / norm, kq[1] / norm]
        } else {
            [1.0, 0.0]
        }
    }

    /// Predicted wrist angle in `[-π/2, π/2)` for one raw feature row.
    pub fn angle(&self, std: &Standardizer, x: &[f64]) -> f64 {
        y_to_angle(self.map_y(self.q(std, x)))
    }

    /// Predicted angles for every row of `x`.
    pub fn predict(&self, std: &Standardizer, x: Features<'_>) -> Result<Vec<f64>> {
        if x.cols() != self.weights_cos.len() {
            return Err(LearnError::Dims {
                expected: self.weights_cos.len(),
                got: x.cols(),
            });
        }
        (0..x.rows())
            .map(|r| {
                let row = x.row(r);
                check_row_finite(row, r)?;
                Ok(self.angle(std, row))
            })
            .collect()
    }
}

/// Fits the orientation regressor on `rows` of `x`, whose angles (radians,
/// any range; only θ mod π matters) are `angles[row]`. Ridge least squares
/// `(ZᵀZ + λI')W = ZᵀY` by Cholesky, bias unpenalised; `K` from the
/// residual covariance.
pub fn fit_orientation(
    x: Features<'_>,
    angles: &[f64],
    rows: &[usize],
    std: &Standardizer,
    l2: f64,
    threads: usize,
) -> Result<OrientationModel> {
    if !(l2.is_finite() && l2 >= 0.0) {
        return Err(LearnError::Parameter {
            name: "orientation_l2",
            reason: format!("{l2} is not a finite value >= 0"),
        });
    }
    if angles.len() != x.rows() {
        return Err(LearnError::Length {
            what: "angles",
            expected: x.rows(),
            got: angles.len(),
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
            context: " (orientation: no sample has an angle)".into(),
        });
    }
    check_rows(rows, x.rows())?;
    if let Some(&r) = rows.iter().find(|&&r| !angles[r].is_finite()) {
        return Err(LearnError::NonFiniteValue {
            what: "angles",
            index: r,
            value: angles[r],
        });
    }
    let active = std.active();
    let z = design_matrix(x, rows, std, &active)?;
    let p = z.ncols();
    let ys: Vec<[f64; 2]> = rows.iter().map(|&r| angle_to_y(angles[r])).collect();
    let y0: Vec<f64> = ys.iter().map(|y| y[0]).collect();
    let y1: Vec<f64> = ys.iter().map(|y| y[1]).collect();

    let mut g = weighted_gram(z.as_ref(), None, threads);
    for k in 0..p - 1 {
        g[(k, k)] += l2;
    }
    let b0 = mat_t_vec(z.as_ref(), &y0);
    let b1 = mat_t_vec(z.as_ref(), &y1);
    let mut rhs = Mat::<f64>::from_fn(p, 2, |i, c| if c == 0 { b0[i] } else { b1[i] });
    Cholesky::new(g.as_ref(), "orientation normal equations")?.solve_in_place(&mut rhs);

    let mut weights_cos = vec![0.0; x.cols()];
    let mut weights_sin = vec![0.0; x.cols()];
    for (k, &j) in active.iter().enumerate() {
        weights_cos[j] = rhs[(k, 0)];
        weights_sin[j] = rhs[(k, 1)];
    }
    let bias = [rhs[(p - 1, 0)], rhs[(p - 1, 1)]];

    // Residual covariance (maximum likelihood), then K = Σ⁻¹. A tiny ridge
    // keeps K finite when the fit is exact; only K's shape matters for the
    // MAP direction, not its scale.
    let w0: Vec<f64> = (0..p).map(|k| rhs[(k, 0)]).collect();
    let w1: Vec<f64> = (0..p).map(|k| rhs[(k, 1)]).collect();
    let q0 = crate::linalg::mat_vec(z.as_ref(), &w0);
    let q1 = crate::linalg::mat_vec(z.as_ref(), &w1);
    let n = rows.len() as f64;
    let (mut s00, mut s01, mut s11) = (0.0, 0.0, 0.0);
    for i in 0..rows.len() {
        let (e0, e1) = (y0[i] - q0[i], y1[i] - q1[i]);
        s00 += e0 * e0;
        s01 += e0 * e1;
        s11 += e1 * e1;
    }
    let (mut s00, s01, mut s11) = (s00 / n, s01 / n, s11 / n);
    let ridge = 1e-9 * (s00 + s11) + 1e-300;
    s00 += ridge;
    s11 += ridge;
    let det = s00 * s11 - s01 * s01;
    let precision = if det.is_finite() && det > 0.0 {
        [[s11 / det, -s01 / det], [-s01 / det, s00 / det]]
    } else {
        [[1.0, 0.0], [0.0, 1.0]]
    };

    let mut model = OrientationModel {
        weights_cos,
        weights_sin,
        bias,
        precision,
        l2,
        rows: rows.len(),
        train_within_30deg: 0.0,
    };
    let tol = 30f64.to_radians();
    let within = (0..rows.len())
        .filter(|&i| {
            let pred = y_to_angle(model.map_y([q0[i], q1[i]]));
            angle_difference_mod_pi(pred, angles[rows[i]]) <= tol
        })
        .count();
    model.train_within_30deg = within as f64 / n;
    tracing::info!(
        rows = rows.len(),
        within_30deg = model.train_within_30deg,
        "orientation regression fitted"
    );
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_representation_round_trips_modulo_pi() {
        for deg in [-90.0, -89.0, -45.0, 0.0, 30.0, 89.9, 90.0, 135.0, 270.0] {
            let t: f64 = f64::to_radians(deg);
            let back = y_to_angle(angle_to_y(t));
            assert!((-FRAC_PI_2..FRAC_PI_2).contains(&back), "{deg}: {back}");
            assert!(angle_difference_mod_pi(back, t) < 1e-9, "{deg}");
        }
        // The half-open range: +90° maps to -90°.
        assert!((y_to_angle([-1.0, 0.0]) + FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn angle_difference_is_modulo_pi() {
        let d =
            |a: f64, b: f64| angle_difference_mod_pi(a.to_radians(), b.to_radians()).to_degrees();
        assert!((d(89.0, -89.0) - 2.0).abs() < 1e-9);
        assert!((d(0.0, 180.0)).abs() < 1e-9);
        assert!((d(10.0, 100.0) - 90.0).abs() < 1e-9);
        assert!((d(-60.0, 60.0) - 60.0).abs() < 1e-9);
        assert!((d(170.0, 10.0) - 20.0).abs() < 1e-9);
    }

    #[test]
    fn map_estimate_uses_k() {
        let m = OrientationModel {
            weights_cos: vec![],
            weights_sin: vec![],
            bias: [0.0, 0.0],
            precision: [[4.0, 0.0], [0.0, 1.0]],
            l2: 0.0,
            rows: 0,
            train_within_30deg: 0.0,
        };
        let y = m.map_y([1.0, 1.0]);
        let n = 17f64.sqrt();
        assert!((y[0] - 4.0 / n).abs() < 1e-15 && (y[1] - 1.0 / n).abs() < 1e-15);
        assert_eq!(m.map_y([0.0, 0.0]), [1.0, 0.0]);
    }
}
