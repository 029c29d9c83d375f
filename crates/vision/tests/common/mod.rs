//! Test helpers: seeded random inputs and the naive 2-D correlation that the
//! fast paths are checked against. Written independently of the crate's
//! internals (own reflection, own loops, f64).

#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn random_rgb(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut r = rng(seed);
    (0..w * h * 3).map(|_| r.gen()).collect()
}

pub fn random_gray(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut r = rng(seed);
    (0..w * h).map(|_| r.gen()).collect()
}

pub fn random_plane(w: usize, h: usize, seed: u64) -> Vec<f32> {
    let mut r = rng(seed);
    (0..w * h).map(|_| r.gen_range(-50.0f32..250.0)).collect()
}

/// Depth in 0.5..2.5 m with scattered invalid samples of every kind and a
/// few rectangular holes (some patches end up with little or no depth).
pub fn random_depth(w: usize, h: usize, seed: u64) -> Vec<f32> {
    let mut r = rng(seed);
    let mut d: Vec<f32> = (0..w * h)
        .map(|_| match r.gen_range(0..100) {
            0..=4 => f32::NAN,
            5 => f32::INFINITY,
            6 => 0.0,
            7 => -1.0,
            _ => r.gen_range(0.5f32..2.5),
        })
        .collect();
    for _ in 0..3 {
        let (x0, y0) = (r.gen_range(0..w), r.gen_range(0..h));
        let (bw, bh) = (r.gen_range(3..w / 2), r.gen_range(3..h / 2));
        for y in y0..(y0 + bh).min(h) {
            for x in x0..(x0 + bw).min(w) {
                d[y * w + x] = f32::NAN;
            }
        }
    }
    d
}

/// Half-sample symmetric extension, written as repeated mirroring.
pub fn mirror(mut i: i64, n: usize) -> usize {
    let n = n as i64;
    loop {
        if i < 0 {
            i = -i - 1;
        } else if i >= n {
            i = 2 * n - 1 - i;
        } else {
            return i as usize;
        }
    }
}

/// `out(y, x) = sum_ij m[i][j] * p(y + i - 2, x + j - 2)`, symmetric borders.
pub fn naive_correlate(p: &[f64], w: usize, h: usize, m: &[[f32; 5]; 5]) -> Vec<f64> {
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, row) in m.iter().enumerate() {
                for (j, &k) in row.iter().enumerate() {
                    let yy = mirror(y as i64 + i as i64 - 2, h);
                    let xx = mirror(x as i64 + j as i64 - 2, w);
                    acc += k as f64 * p[yy * w + xx];
                }
            }
            out[y * w + x] = acc;
        }
    }
    out
}

/// Relative closeness with an absolute floor.
pub fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + abs
}
