//! The masks against the notes, each of the 17 filters against a naive 2-D
//! correlation, and the Nevatia-Babu orientations against step edges.

mod common;

use common::{close, naive_correlate, random_plane};
use vision::filters::{NB0, NB30};
use vision::{apply_kernel, Kernel, Laws, NbAngle, FILTERS};

type M = [[f32; 5]; 5];

fn t(m: &M) -> M {
    let mut o = [[0.0; 5]; 5];
    for i in 0..5 {
        for j in 0..5 {
            o[j][i] = m[i][j];
        }
    }
    o
}

fn neg(m: &M) -> M {
    m.map(|r| r.map(|v| -v))
}

#[test]
fn nb_masks_are_the_notes_values_and_relations() {
    assert_eq!(NbAngle::D0.mask(), [[-100.0, -100.0, 0.0, 100.0, 100.0]; 5]);
    assert_eq!(NbAngle::D0.mask(), NB0);
    assert_eq!(
        NbAngle::D30.mask(),
        [
            [-100.0, 32.0, 100.0, 100.0, 100.0],
            [-100.0, -78.0, 92.0, 100.0, 100.0],
            [-100.0, -100.0, 0.0, 100.0, 100.0],
            [-100.0, -100.0, -92.0, 78.0, 100.0],
            [-100.0, -100.0, -100.0, -32.0, 100.0],
        ]
    );
    assert_eq!(NbAngle::D30.mask(), NB30);
    let nb60 = NbAngle::D60.mask();
    assert_eq!(nb60, neg(&t(&NB30)));
    assert_eq!(NbAngle::D90.mask(), neg(&t(&NB0)));
    let mut flipped = nb60;
    flipped.reverse();
    assert_eq!(NbAngle::D120.mask(), neg(&flipped));
    assert_eq!(NbAngle::D150.mask(), t(&NbAngle::D120.mask()));
    for a in NbAngle::ALL {
        let m = a.mask();
        let sum: f32 = m.iter().flatten().sum();
        assert_eq!(sum, 0.0, "NB{} sums to zero", a.degrees());
        // Antisymmetric under 180-degree rotation: correlation and
        // convolution differ only in sign.
        for i in 0..5 {
            for j in 0..5 {
                assert_eq!(m[4 - i][4 - j], -m[i][j], "NB{} at {i},{j}", a.degrees());
            }
        }
    }
}

#[test]
fn laws_masks_are_outer_products_in_the_notes_order() {
    let names: Vec<String> = FILTERS[..9].iter().map(|s| s.kernel.name()).collect();
    assert_eq!(
        names,
        ["L3L3", "L3E3", "L3S3", "E3L3", "E3E3", "E3S3", "S3L3", "S3E3", "S3S3"]
    );
    let v = |l: Laws| l.taps();
    assert_eq!(v(Laws::L3), [1.0, 2.0, 1.0]);
    assert_eq!(v(Laws::E3), [-1.0, 0.0, 1.0]);
    assert_eq!(v(Laws::S3), [-1.0, 2.0, -1.0]);
    // L3E3 = L3^T E3: rows weighted by L3, columns by E3.
    let m = Kernel::Laws {
        vertical: Laws::L3,
        horizontal: Laws::E3,
    }
    .mask();
    assert_eq!(m[1][1..4], [-1.0, 0.0, 1.0]);
    assert_eq!(m[2][1..4], [-2.0, 0.0, 2.0]);
    assert_eq!(m[3][1..4], [-1.0, 0.0, 1.0]);
    assert!(m[0].iter().chain(&m[4]).all(|&x| x == 0.0));
    // The colour slots are L3L3, the six last ones NB0..NB150.
    assert_eq!(FILTERS[9].kernel.name(), "L3L3");
    assert_eq!(FILTERS[10].kernel.name(), "L3L3");
    let nb: Vec<String> = FILTERS[11..].iter().map(|s| s.kernel.name()).collect();
    assert_eq!(nb, ["NB0", "NB30", "NB60", "NB90", "NB120", "NB150"]);
}

#[test]
fn each_filter_matches_a_naive_correlation() {
    // Sizes include planes narrower than the 5x5 mask (repeated mirroring).
    let sizes = [(1, 1), (2, 3), (4, 1), (7, 5), (33, 20), (64, 9)];
    for (seed, (w, h)) in (10..).zip(sizes) {
        let plane = random_plane(w, h, seed);
        let p64: Vec<f64> = plane.iter().map(|&v| v as f64).collect();
        for (f, slot) in FILTERS.iter().enumerate() {
            let fast = apply_kernel(&plane, w, h, slot.kernel).unwrap();
            let slow = naive_correlate(&p64, w, h, &slot.kernel.mask());
            // f32 accumulation error scales with the inputs, not the output
            // (a zero-sum mask on a flat plane cancels to ~0).
            let l1: f64 = slot
                .kernel
                .mask()
                .iter()
                .flatten()
                .map(|k| k.abs() as f64)
                .sum();
            let scale = l1 * p64.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (i, (&a, &b)) in fast.iter().zip(&slow).enumerate() {
                assert!(
                    close(a as f64, b, 1e-5, 1e-6 * scale),
                    "filter {f} ({}) on {w}x{h}: pixel {i}: fast {a} vs naive {b}",
                    slot.kernel.name()
                );
            }
        }
    }
}

#[test]
fn apply_kernel_rejects_bad_planes() {
    let k = FILTERS[0].kernel;
    assert!(apply_kernel(&[], 0, 3, k).is_err());
    let e = apply_kernel(&[1.0; 5], 2, 3, k).unwrap_err();
    assert!(
        e.to_string()
            .contains("plane buffer has 5 elements, expected 6"),
        "{e}"
    );
}

/// A `n x n` image of a step through the centre whose bright side lies at
/// `theta` degrees (counter-clockwise from +x, y up), area-sampled so the
/// edge position is exact; `shift` moves the edge along its normal.
fn step(n: usize, theta: f64, shift: f64) -> Vec<f32> {
    let (c, s) = (theta.to_radians().cos(), theta.to_radians().sin());
    let centre = (n as f64 - 1.0) / 2.0;
    let sub = 16;
    let mut img = vec![0.0f32; n * n];
    for y in 0..n {
        for x in 0..n {
            let mut on = 0;
            for sy in 0..sub {
                for sx in 0..sub {
                    let px = x as f64 - 0.5 + (sx as f64 + 0.5) / sub as f64 - centre;
                    let py = y as f64 - 0.5 + (sy as f64 + 0.5) / sub as f64 - centre;
                    // Image y runs down, so the "up" component is -py.
                    if px * c - py * s > shift {
                        on += 1;
                    }
                }
            }
            img[y * n + x] = 200.0 * on as f32 / (sub * sub) as f32;
        }
    }
    img
}

#[test]
fn each_nb_mask_peaks_on_a_step_at_its_own_angle() {
    let n = 21;
    let mid = n / 2 * n + n / 2;
    for (k, angle) in NbAngle::ALL.iter().enumerate() {
        for shift in [0.0, 0.25, -0.4] {
            let img = step(n, angle.degrees() as f64, shift);
            let responses: Vec<f32> = NbAngle::ALL
                .iter()
                .map(|a| apply_kernel(&img, n, n, Kernel::Nb(*a)).unwrap()[mid])
                .collect();
            let best = (0..6)
                .max_by(|&i, &j| responses[i].abs().total_cmp(&responses[j].abs()))
                .unwrap();
            assert_eq!(
                best,
                k,
                "step at {} deg (shift {shift}): |responses| {:?}",
                angle.degrees(),
                responses
            );
            // Bright side at theta: the matching mask answers positively.
            assert!(
                responses[k] > 0.0,
                "NB{} sign: {}",
                angle.degrees(),
                responses[k]
            );
            // And clearly: the runner-up is at least 10% weaker.
            let mut sorted: Vec<f32> = responses.iter().map(|r| r.abs()).collect();
            sorted.sort_by(|a, b| b.total_cmp(a));
            assert!(
                sorted[1] < 0.9 * sorted[0],
                "NB{}: {sorted:?}",
                angle.degrees()
            );
        }
    }
}
