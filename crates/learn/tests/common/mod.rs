//! Synthetic data shared by the integration tests.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = 1.0 - rng.gen::<f64>();
    let v: f64 = rng.gen();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

pub fn sigmoid(e: f64) -> f64 {
    1.0 / (1.0 + (-e).exp())
}

/// `n` rows of raw features `mean_j + scale_j * N(0, 1)` and labels drawn
/// from `P(z = 1 | x) = sigmoid(bias + thetaᵀ x)` on the raw features.
pub fn logistic_data(
    n: usize,
    theta: &[f64],
    bias: f64,
    means: &[f64],
    scales: &[f64],
    seed: u64,
) -> (Vec<f64>, Vec<bool>) {
    let d = theta.len();
    let mut r = rng(seed);
    let mut x = Vec::with_capacity(n * d);
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        let mut eta = bias;
        for j in 0..d {
            let v = means[j] + scales[j] * normal(&mut r);
            eta += theta[j] * v;
            x.push(v);
        }
        y.push(r.gen::<f64>() < sigmoid(eta));
    }
    (x, y)
}

/// A small multi-class set: per class a different logistic model on the
/// same `d` features, gripper angles on the positives from a fixed linear
/// map, NaN elsewhere.
pub struct ClassSet {
    pub x: Vec<f64>,
    pub labels: Vec<bool>,
    pub angles: Vec<f64>,
    pub classes: Vec<&'static str>,
    pub d: usize,
}

pub const CLASSES: [&str; 3] = ["book", "mug", "pencil"];

pub fn class_set(per_class: usize, d: usize, seed: u64) -> ClassSet {
    let mut r = rng(seed);
    let mut x = Vec::new();
    let mut labels = Vec::new();
    let mut angles = Vec::new();
    let mut classes = Vec::new();
    for (c, name) in CLASSES.iter().enumerate() {
        for _ in 0..per_class {
            let z: Vec<f64> = (0..d).map(|_| normal(&mut r)).collect();
            // Class c looks at a different feature, and positives are rare.
            let eta = -1.5 + 2.5 * z[c % d] - 1.0 * z[(c + 1) % d];
            let pos = r.gen::<f64>() < sigmoid(eta);
            let (cq, sq) = (z[0] + 0.5 * z[1], z[1] - 0.3 * z[2 % d]);
            x.extend(
                z.iter()
                    .enumerate()
                    .map(|(j, v)| 10.0 * j as f64 + (1.0 + j as f64) * v),
            );
            labels.push(pos);
            angles.push(if pos { 0.5 * sq.atan2(cq) } else { f64::NAN });
            classes.push(*name);
        }
    }
    ClassSet {
        x,
        labels,
        angles,
        classes,
        d,
    }
}
