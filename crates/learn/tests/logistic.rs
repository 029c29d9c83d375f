//! The Newton fit of Eq. 2 against independent computations of the optimum.

mod common;

use common::{logistic_data, normal, rng};
use learn::{fit_logistic, Features, LearnError, LogisticConfig, LogisticModel, Standardizer};

/// Standardised design rows (with the bias as the last entry), computed
/// here from the stored standardisation, independently of the crate.
fn design(x: &[f64], d: usize, s: &Standardizer) -> Vec<Vec<f64>> {
    x.chunks(d)
        .map(|row| {
            let mut z: Vec<f64> = row
                .iter()
                .enumerate()
                .map(|(j, &v)| {
                    if s.std[j] > 0.0 {
                        (v - s.mean[j]) / s.std[j]
                    } else {
                        0.0
                    }
                })
                .collect();
            z.push(1.0);
            z
        })
        .collect()
}

fn theta_of(m: &LogisticModel) -> Vec<f64> {
    let mut t = m.weights.clone();
    t.push(m.bias);
    t
}

/// Penalised log-likelihood `Σ y η - log(1 + e^η) - λ/2 ||w||²`, naive.
fn objective(z: &[Vec<f64>], y: &[bool], theta: &[f64], l2: f64) -> f64 {
    let p = theta.len();
    let ll: f64 = z
        .iter()
        .zip(y)
        .map(|(zi, &yi)| {
            let eta: f64 = zi.iter().zip(theta).map(|(a, b)| a * b).sum();
            (if yi { eta } else { 0.0 }) - (1.0 + eta.exp()).ln()
        })
        .sum();
    ll - 0.5 * l2 * theta[..p - 1].iter().map(|t| t * t).sum::<f64>()
}

fn gradient(z: &[Vec<f64>], y: &[bool], theta: &[f64], l2: f64) -> Vec<f64> {
    let p = theta.len();
    let mut g = vec![0.0; p];
    for (zi, &yi) in z.iter().zip(y) {
        let eta: f64 = zi.iter().zip(theta).map(|(a, b)| a * b).sum();
        let r = f64::from(u8::from(yi)) - 1.0 / (1.0 + (-eta).exp());
        for k in 0..p {
            g[k] += r * zi[k];
        }
    }
    for k in 0..p - 1 {
        g[k] -= l2 * theta[k];
    }
    g
}

fn fit(x: &[f64], y: &[bool], d: usize, cfg: &LogisticConfig) -> (Standardizer, LogisticModel) {
    let f = Features::new(x, y.len(), d).unwrap();
    let rows: Vec<usize> = (0..y.len()).collect();
    let s = Standardizer::fit(f, None).unwrap();
    let m = fit_logistic(f, y, &rows, &s, cfg, 2).unwrap();
    (s, m)
}

#[test]
fn newton_optimum_has_zero_gradient_and_cannot_be_improved() {
    let d = 4;
    let (x, y) = logistic_data(
        300,
        &[0.8, -1.2, 0.3, 0.0],
        0.2,
        &[5.0, -2.0, 0.0, 100.0],
        &[1.0, 3.0, 0.5, 20.0],
        11,
    );
    let cfg = LogisticConfig {
        l2: 0.5,
        ..LogisticConfig::default()
    };
    let (s, m) = fit(&x, &y, d, &cfg);
    let z = design(&x, d, &s);
    let theta = theta_of(&m);
    let g = gradient(&z, &y, &theta, cfg.l2);
    let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(gmax < 1e-8, "gradient at the optimum: {g:?}");
    assert!(m.fit.grad_norm <= cfg.tol);

    let best = objective(&z, &y, &theta, cfg.l2);
    assert!((best - m.fit.objective).abs() < 1e-9 * best.abs());
    let mut r = rng(5);
    for scale in [1e-2, 1e-3, 1e-4] {
        for _ in 0..100 {
            let t: Vec<f64> = theta.iter().map(|v| v + scale * normal(&mut r)).collect();
            let o = objective(&z, &y, &t, cfg.l2);
            assert!(
                o < best + 1e-12 * best.abs(),
                "perturbation {scale} improved {best} to {o}"
            );
        }
    }
}

#[test]
fn newton_matches_slow_gradient_ascent_on_a_tiny_problem() {
    let d = 2;
    let (x, y) = logistic_data(40, &[1.0, -0.7], -0.4, &[0.0, 3.0], &[1.0, 2.0], 3);
    let cfg = LogisticConfig {
        l2: 1.0,
        ..LogisticConfig::default()
    };
    let (s, m) = fit(&x, &y, d, &cfg);
    let z = design(&x, d, &s);

    // Plain gradient ascent with step 1/L, L >= the Hessian's largest
    // eigenvalue (0.25 ||Z||_F² + λ): slow, simple, obviously correct.
    let lip = 0.25 * z.iter().flatten().map(|v| v * v).sum::<f64>() + cfg.l2;
    let mut t = vec![0.0; d + 1];
    for _ in 0..2_000_000 {
        let g = gradient(&z, &y, &t, cfg.l2);
        if g.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-12 {
            break;
        }
        for k in 0..=d {
            t[k] += g[k] / lip;
        }
    }
    let newton = theta_of(&m);
    for k in 0..=d {
        assert!(
            (newton[k] - t[k]).abs() < 1e-9,
            "θ[{k}]: Newton {} vs ascent {}",
            newton[k],
            t[k]
        );
    }
}

#[test]
fn recovers_known_theta_from_a_large_logistic_sample() {
    let theta = [1.5, -2.0, 0.5];
    let bias = -0.3;
    let (x, y) = logistic_data(
        100_000,
        &theta,
        bias,
        &[1.0, -1.0, 4.0],
        &[1.0, 0.5, 2.0],
        21,
    );
    let cfg = LogisticConfig {
        l2: 1e-3,
        ..LogisticConfig::default()
    };
    let (s, m) = fit(&x, &y, 3, &cfg);
    let (b, w) = m.raw_coefficients(&s).expect("no compression");
    for j in 0..3 {
        assert!(
            (w[j] - theta[j]).abs() < 0.05,
            "θ[{j}] = {} vs {}",
            w[j],
            theta[j]
        );
    }
    assert!((b - bias).abs() < 0.1, "bias {b} vs {bias}");
    // Predictions agree with the raw-space form.
    let f = Features::new(&x[..30], 10, 3).unwrap();
    let p = m.predict_proba(&s, f).unwrap();
    for (i, row) in x[..30].chunks(3).enumerate() {
        let eta = b + row.iter().zip(&w).map(|(a, c)| a * c).sum::<f64>();
        assert!((p[i] - common::sigmoid(eta)).abs() < 1e-12);
    }
}

#[test]
fn separable_data_with_l2_converges_to_finite_weights() {
    let mut r = rng(8);
    let n = 200;
    // A margin of 0.3 around the boundary at 0.1.
    let x: Vec<f64> = (0..n)
        .map(|_| {
            let v = normal(&mut r);
            if v > 0.1 {
                v + 0.3
            } else {
                v - 0.3
            }
        })
        .collect();
    let y: Vec<bool> = x.iter().map(|&v| v > 0.1).collect();
    let cfg = LogisticConfig {
        l2: 0.1,
        ..LogisticConfig::default()
    };
    let (s, m) = fit(&x, &y, 1, &cfg);
    assert!(m.weights[0].is_finite() && m.bias.is_finite());
    assert!(
        m.weights[0] > 1.0 && m.weights[0] < 1e3,
        "w = {}",
        m.weights[0]
    );
    // It separates the training data.
    let f = Features::new(&x, n, 1).unwrap();
    let p = m.predict_proba(&s, f).unwrap();
    assert!(p.iter().zip(&y).all(|(&p, &l)| (p >= 0.5) == l));
}

#[test]
fn one_class_and_empty_inputs_are_clear_errors() {
    let x = vec![0.0, 1.0, 2.0, 3.0];
    let f = Features::new(&x, 4, 1).unwrap();
    let s = Standardizer::fit(f, None).unwrap();
    let cfg = LogisticConfig::default();
    let err = fit_logistic(f, &[true; 4], &[0, 1, 2, 3], &s, &cfg, 1).unwrap_err();
    assert!(
        matches!(
            err,
            LearnError::OneClass {
                n: 4,
                positive: true,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string().contains("all 4 samples are positive"),
        "{err}"
    );
    let err = fit_logistic(f, &[false; 4], &[0, 1, 2, 3], &s, &cfg, 1).unwrap_err();
    assert!(matches!(
        err,
        LearnError::OneClass {
            positive: false,
            ..
        }
    ));
    assert!(matches!(
        fit_logistic(f, &[false; 4], &[], &s, &cfg, 1),
        Err(LearnError::Empty { .. })
    ));
    assert!(matches!(
        fit_logistic(f, &[false; 3], &[0], &s, &cfg, 1),
        Err(LearnError::Length { .. })
    ));
    assert!(matches!(
        fit_logistic(f, &[false, true, false, true], &[0, 9], &s, &cfg, 1),
        Err(LearnError::RowOutOfRange { row: 9, rows: 4 })
    ));
    assert!(matches!(
        Standardizer::fit(f, Some(&[4])),
        Err(LearnError::RowOutOfRange { row: 4, .. })
    ));
}

#[test]
fn hitting_max_iter_is_an_error_not_a_result() {
    let (x, y) = logistic_data(500, &[1.0, 2.0], 0.0, &[0.0, 0.0], &[1.0, 1.0], 4);
    let f = Features::new(&x, 500, 2).unwrap();
    let s = Standardizer::fit(f, None).unwrap();
    let rows: Vec<usize> = (0..500).collect();
    let cfg = LogisticConfig {
        max_iter: 1,
        ..LogisticConfig::default()
    };
    let err = fit_logistic(f, &y, &rows, &s, &cfg, 1).unwrap_err();
    assert!(
        matches!(err, LearnError::NotConverged { iterations: 1, .. }),
        "{err}"
    );
}

#[test]
fn bad_parameters_are_rejected() {
    let (x, y) = logistic_data(50, &[1.0], 0.0, &[0.0], &[1.0], 4);
    let f = Features::new(&x, 50, 1).unwrap();
    let s = Standardizer::fit(f, None).unwrap();
    let rows: Vec<usize> = (0..50).collect();
    for cfg in [
        LogisticConfig {
            l2: -1.0,
            ..LogisticConfig::default()
        },
        LogisticConfig {
            l2: f64::NAN,
            ..LogisticConfig::default()
        },
        LogisticConfig {
            tol: 0.0,
            ..LogisticConfig::default()
        },
    ] {
        assert!(matches!(
            fit_logistic(f, &y, &rows, &s, &cfg, 1),
            Err(LearnError::Parameter { .. })
        ));
    }
}

#[test]
fn constant_dimensions_get_zero_weight_even_without_l2() {
    // Column 1 is constant: with λ = 0 the Hessian would be singular if it
    // were kept in the fit.
    let (x2, y) = logistic_data(400, &[1.0], 0.0, &[0.0], &[1.0], 9);
    let x: Vec<f64> = x2.iter().flat_map(|&v| [v, 7.0]).collect();
    let cfg = LogisticConfig {
        l2: 0.0,
        ..LogisticConfig::default()
    };
    let (s, m) = fit(&x, &y, 2, &cfg);
    assert_eq!(s.std[1], 0.0);
    assert_eq!(m.weights[1], 0.0);
    assert!(m.weights[0] > 0.3);
}

#[test]
fn nan_features_name_row_and_column() {
    let (mut x, y) = logistic_data(20, &[1.0, 1.0, 1.0], 0.0, &[0.0; 3], &[1.0; 3], 2);
    x[7 * 3 + 2] = f64::NAN;
    let f = Features::new(&x, 20, 3).unwrap();
    let err = Standardizer::fit(f, None).unwrap_err();
    assert!(
        matches!(err, LearnError::NonFiniteFeature { row: 7, col: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("row 7, column 2"), "{err}");
    // Prediction too.
    let clean: Vec<f64> = x
        .iter()
        .map(|v| if v.is_nan() { 0.0 } else { *v })
        .collect();
    let (s, m) = fit(&clean, &y, 3, &LogisticConfig::default());
    let err = m.predict_proba(&s, f).unwrap_err();
    assert!(matches!(
        err,
        LearnError::NonFiniteFeature { row: 7, col: 2, .. }
    ));
    // And a wrong shape.
    assert!(matches!(
        Features::new(&x, 21, 3),
        Err(LearnError::Shape { .. })
    ));
}

#[test]
fn fit_is_bit_identical_across_thread_counts() {
    // Enough rows for several Gram blocks and lanes.
    let d = 12;
    let theta: Vec<f64> = (0..d).map(|j| (j as f64 - 5.0) / 4.0).collect();
    let (x, y) = logistic_data(20_000, &theta, -1.0, &vec![1.0; d], &vec![2.0; d], 17);
    let f = Features::new(&x, y.len(), d).unwrap();
    let s = Standardizer::fit(f, None).unwrap();
    let rows: Vec<usize> = (0..y.len()).collect();
    let cfg = LogisticConfig::default();
    let a = fit_logistic(f, &y, &rows, &s, &cfg, 1).unwrap();
    let b = fit_logistic(f, &y, &rows, &s, &cfg, 2).unwrap();
    let c = fit_logistic(f, &y, &rows, &s, &cfg, 5).unwrap();
    let bits = |m: &LogisticModel| theta_of(m).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
}
