//! The Appendix's orientation regression on synthetic features.

mod common;

use common::{normal, rng};
use learn::orientation::{angle_to_y, y_to_angle};
use learn::{fit_orientation, orientation_accuracy, Features, LearnError, Standardizer};

/// Features `x = m + s * z` and the true angle θ = atan2(A₂ z, A₁ z) / 2 (plus
/// optional noise), i.e. `[cos 2θ, sin 2θ] ∝ A z`: a known linear relation.
fn data(n: usize, noise_deg: f64, seed: u64) -> (Vec<f64>, Vec<f64>, usize) {
    let d = 6;
    let a = [
        [1.0, -0.5, 0.0, 0.8, 0.0, 0.2],
        [0.3, 1.2, -0.7, 0.0, 0.0, -0.4],
    ];
    let mut r = rng(seed);
    let mut x = Vec::new();
    let mut theta = Vec::new();
    for _ in 0..n {
        let z: Vec<f64> = (0..d).map(|_| normal(&mut r)).collect();
        let q0: f64 = a[0].iter().zip(&z).map(|(w, v)| w * v).sum();
        let q1: f64 = a[1].iter().zip(&z).map(|(w, v)| w * v).sum();
        theta.push(0.5 * q1.atan2(q0) + noise_deg.to_radians() * normal(&mut r));
        x.extend(
            z.iter()
                .enumerate()
                .map(|(j, v)| 3.0 * j as f64 + (0.5 + j as f64) * v),
        );
    }
    (x, theta, d)
}

#[test]
fn recovers_a_known_linear_relation() {
    let (x, theta, d) = data(5000, 5.0, 1);
    let f = Features::new(&x, theta.len(), d).unwrap();
    let s = Standardizer::fit(f, None).unwrap();
    let rows: Vec<usize> = (0..theta.len()).collect();
    let m = fit_orientation(f, &theta, &rows, &s, 1.0, 2).unwrap();
    assert!(
        m.train_within_30deg >= 0.95,
        "train {}",
        m.train_within_30deg
    );

    // K is the inverse of the residual covariance of y = [cos 2θ, sin 2θ].
    let (mut s00, mut s01, mut s11) = (0.0, 0.0, 0.0);
    for (row, &t) in x.chunks(d).zip(&theta) {
        let q = m.q(&s, row);
        let y = angle_to_y(t);
        let (e0, e1) = (y[0] - q[0], y[1] - q[1]);
        s00 += e0 * e0;
        s01 += e0 * e1;
        s11 += e1 * e1;
    }
    let n = theta.len() as f64;
    let cov = [[s00 / n, s01 / n], [s01 / n, s11 / n]];
    let k = m.precision;
    let kc = [
        [
            k[0][0] * cov[0][0] + k[0][1] * cov[1][0],
            k[0][0] * cov[0][1] + k[0][1] * cov[1][1],
        ],
        [
            k[1][0] * cov[0][0] + k[1][1] * cov[1][0],
            k[1][0] * cov[0][1] + k[1][1] * cov[1][1],
        ],
    ];
    assert!(
        (kc[0][0] - 1.0).abs() < 1e-6
            && (kc[1][1] - 1.0).abs() < 1e-6
            && kc[0][1].abs() < 1e-6
            && kc[1][0].abs() < 1e-6,
        "K Σ = {kc:?}"
    );

    let (xt, tt, _) = data(2000, 5.0, 2);
    let ft = Features::new(&xt, tt.len(), d).unwrap();
    let pred = m.predict(&s, ft).unwrap();
    assert!(pred
        .iter()
        .all(|p| (-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2).contains(p)));
    let acc = orientation_accuracy(&pred, &tt, 30.0).unwrap();
    assert!(acc >= 0.95, "held-out within 30°: {acc}");
    // Noise-free truth: nearly everything within 30°.
    let (xc, tc, _) = data(2000, 0.0, 3);
    let pc = m
        .predict(&s, Features::new(&xc, tc.len(), d).unwrap())
        .unwrap();
    assert!(orientation_accuracy(&pc, &tc, 30.0).unwrap() >= 0.98);

    // Feature 4 plays no part in the relation: its weights are ~0 relative
    // to the others.
    let big = m.weights_cos[0].abs().max(m.weights_sin[1].abs());
    assert!(m.weights_cos[4].abs() < 0.05 * big && m.weights_sin[4].abs() < 0.05 * big);
}

#[test]
fn within_30_degrees_metric_on_hand_made_cases() {
    let deg = |v: &[f64]| v.iter().map(|d| d.to_radians()).collect::<Vec<_>>();
    // 89 vs -89: 2° apart modulo 180°. 0 vs 31: no. 10 vs 100: 90°, no.
    // 45 vs 20: yes. 179 vs 0: 1°, yes. -60 vs 60: 60°, no.
    let pred = deg(&[89.0, 0.0, 10.0, 45.0, 179.0, -60.0]);
    let truth = deg(&[-89.0, 31.0, 100.0, 20.0, 0.0, 60.0]);
    let acc = orientation_accuracy(&pred, &truth, 30.0).unwrap();
    assert!((acc - 0.5).abs() < 1e-15, "{acc}");
    assert_eq!(
        orientation_accuracy(&pred[..1], &truth[..1], 1.0).unwrap(),
        0.0
    );
    assert_eq!(
        orientation_accuracy(&pred[..1], &truth[..1], 2.5).unwrap(),
        1.0
    );
    assert!(orientation_accuracy(&pred, &truth[..2], 30.0).is_err());
    assert!(orientation_accuracy(&[f64::NAN], &[0.0], 30.0).is_err());
}

#[test]
fn predicted_angle_is_in_half_open_range_and_respects_symmetry() {
    for k in -8..=8 {
        let t = k as f64 * std::f64::consts::FRAC_PI_4 / 2.0;
        let back = y_to_angle(angle_to_y(t));
        assert!((-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2).contains(&back));
        assert!(learn::angle_difference_mod_pi(back, t) < 1e-12);
        assert!(learn::angle_difference_mod_pi(t + std::f64::consts::PI, t) < 1e-12);
    }
}

#[test]
fn bad_orientation_inputs_are_errors() {
    let (x, mut theta, d) = data(50, 0.0, 4);
    let f = Features::new(&x, theta.len(), d).unwrap();
    let s = Standardizer::fit(f, None).unwrap();
    let rows: Vec<usize> = (0..theta.len()).collect();
    assert!(matches!(
        fit_orientation(f, &theta, &[], &s, 1.0, 1),
        Err(LearnError::Empty { .. })
    ));
    assert!(matches!(
        fit_orientation(f, &theta[..10], &rows, &s, 1.0, 1),
        Err(LearnError::Length { .. })
    ));
    theta[3] = f64::INFINITY;
    assert!(matches!(
        fit_orientation(f, &theta, &rows, &s, 1.0, 1),
        Err(LearnError::NonFiniteValue { index: 3, .. })
    ));
}
