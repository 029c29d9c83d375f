//! Dense kernels on faer: the standardised design matrix, the weighted Gram
//! matrix `Zᵀ diag(w) Z` built in row blocks with faer's (triangular) matrix
//! multiplication, and Cholesky (LLᵀ) solves.
//!
//! Determinism: every faer call runs with `Par::Seq`; parallelism is ours and
//! is arranged so the floating-point summation order does not depend on the
//! number of threads (fixed row blocks, a fixed number of accumulator lanes,
//! lanes summed in a fixed order). The same data therefore give the same bits
//! with 1 or 2 threads.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::triangular::BlockStructure;
use faer::{Accum, Mat, MatRef, Par};

use crate::error::{LearnError, Result};
use crate::features::{Features, Standardizer};

/// Rows per block of the Gram accumulation: large enough for faer's matmul to
/// run at full speed, small enough that a scaled copy stays in L2/L3 cache.
const BLOCK_ROWS: usize = 1024;

/// Accumulator lanes. Fixed (not the thread count) so that the result is the
/// same whatever the number of threads; at most this many threads are used.
const LANES: usize = 8;

/// Resolves a requested thread count: 0 means "what the machine has".
pub(crate) fn resolve_threads(threads: usize) -> usize {
    let t = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    t.clamp(1, LANES)
}

/// Builds the design matrix for `rows` of `x`: the standardised active
/// dimensions followed by a constant-1 bias column. Column-major (faer's
/// native layout) so that each column is a contiguous slice.
pub(crate) fn design_matrix(
    x: Features<'_>,
    rows: &[usize],
    std: &Standardizer,
    active: &[usize],
) -> Result<Mat<f64>> {
    let n = rows.len();
    let p = active.len() + 1;
    let mut z = Mat::<f64>::zeros(n, p);
    // Row blocks keep the row-major reads and the column-major writes both
    // within cache.
    const TILE: usize = 256;
    let mut start = 0;
    while start < n {
        let end = (start + TILE).min(n);
        for &r in &rows[start..end] {
            crate::features::check_row_finite(x.row(r), r)?;
        }
        for (k, &j) in active.iter().enumerate() {
            let col = z.col_as_slice_mut(k);
            for (i, &r) in rows[start..end].iter().enumerate() {
                col[start + i] = std.z(j, x.row(r)[j]);
            }
        }
        start = end;
    }
    z.col_as_slice_mut(p - 1).fill(1.0);
    Ok(z)
}

/// `Zᵀ diag(w) Z` (or `Zᵀ Z` when `w` is `None`), symmetric, full matrix.
/// Built from row blocks: each block is scaled by `sqrt(w)` and its
/// contribution `Sᵀ S` is added with faer's triangular matmul (lower half
/// only, half the flops); the upper half is mirrored at the end.
pub(crate) fn weighted_gram(z: MatRef<'_, f64>, w: Option<&[f64]>, threads: usize) -> Mat<f64> {
    let (n, p) = (z.nrows(), z.ncols());
    let blocks = n.div_ceil(BLOCK_ROWS);
    let lanes = LANES.min(blocks.max(1));
    let threads = resolve_threads(threads).min(lanes);

    let lane_sum = |lane: usize| -> Mat<f64> {
        let mut acc = Mat::<f64>::zeros(p, p);
        let mut s = Mat::<f64>::zeros(BLOCK_ROWS, p);
        let mut b = lane;
        while b < blocks {
            let start = b * BLOCK_ROWS;
            let len = BLOCK_ROWS.min(n - start);
            for k in 0..p {
                let src = z.col(k).subrows(start, len);
                let dst = &mut s.col_as_slice_mut(k)[..len];
                match w {
                    Some(w) => {
                        for (i, d) in dst.iter_mut().enumerate() {
                            *d = src[i] * w[start + i].sqrt();
                        }
                    }
                    None => {
                        for (i, d) in dst.iter_mut().enumerate() {
                            *d = src[i];
                        }
                    }
                }
            }
            let sb = s.as_ref().subrows(0, len);
            faer::linalg::matmul::triangular::matmul(
                acc.as_mut(),
                BlockStructure::TriangularLower,
                Accum::Add,
                sb.transpose(),
                BlockStructure::Rectangular,
                sb,
                BlockStructure::Rectangular,
                1.0,
                Par::Seq,
            );
            b += lanes;
        }
        acc
    };

    let mut parts: Vec<Option<Mat<f64>>> = (0..lanes).map(|_| None).collect();
    if threads <= 1 {
        for (lane, slot) in parts.iter_mut().enumerate() {
            *slot = Some(lane_sum(lane));
        }
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    let lane_sum = &lane_sum;
                    scope.spawn(move || {
                        (t..lanes)
                            .step_by(threads)
                            .map(|lane| (lane, lane_sum(lane)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for h in handles {
                // A panic inside faer would be a bug in faer or here; re-raise it.
                for (lane, m) in h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)) {
                    parts[lane] = Some(m);
                }
            }
        });
    }

    let mut total = Mat::<f64>::zeros(p, p);
    for m in parts.into_iter().flatten() {
        for j in 0..p {
            let dst = total.col_as_slice_mut(j);
            let src = m.col_as_slice(j);
            for i in j..p {
                dst[i] += src[i];
            }
        }
    }
    for j in 0..p {
        for i in (j + 1)..p {
            let v = total[(i, j)];
            total[(j, i)] = v;
        }
    }
    total
}

/// `Z v` as a vector.
pub(crate) fn mat_vec(z: MatRef<'_, f64>, v: &[f64]) -> Vec<f64> {
    let vm = MatRef::from_column_major_slice(v, v.len(), 1);
    let mut out = Mat::<f64>::zeros(z.nrows(), 1);
    faer::linalg::matmul::matmul(out.as_mut(), Accum::Replace, z, vm, 1.0, Par::Seq);
    out.col_as_slice(0).to_vec()
}

/// `Zᵀ v` as a vector.
pub(crate) fn mat_t_vec(z: MatRef<'_, f64>, v: &[f64]) -> Vec<f64> {
    let vm = MatRef::from_column_major_slice(v, v.len(), 1);
    let mut out = Mat::<f64>::zeros(z.ncols(), 1);
    faer::linalg::matmul::matmul(
        out.as_mut(),
        Accum::Replace,
        z.transpose(),
        vm,
        1.0,
        Par::Seq,
    );
    out.col_as_slice(0).to_vec()
}

/// A Cholesky factor `A = L Lᵀ` of a symmetric positive definite matrix.
pub(crate) struct Cholesky {
    l: Mat<f64>,
}

impl Cholesky {
    /// Factors `a` (only its lower triangle is read). `what` names the matrix
    /// in the error when it is not positive definite.
    pub(crate) fn new(a: MatRef<'_, f64>, what: &'static str) -> Result<Self> {
        let n = a.nrows();
        let mut l = Mat::<f64>::zeros(n, n);
        l.copy_from_triangular_lower(a);
        let par = Par::Seq;
        let mut mem = MemBuffer::new(
            faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
                n,
                par,
                Default::default(),
            ),
        );
        let stack = MemStack::new(&mut mem);
        faer::linalg::cholesky::llt::factor::cholesky_in_place(
            l.as_mut(),
            Default::default(),
            par,
            stack,
            Default::default(),
        )
        .map_err(|e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                LearnError::NotPositiveDefinite { what, pivot: index }
            }
        })?;
        Ok(Self { l })
    }

    /// Solves `A X = B` for a column-major `n x k` right-hand side in place.
    pub(crate) fn solve_in_place(&self, b: &mut Mat<f64>) {
        let par = Par::Seq;
        let mut mem = MemBuffer::new(
            faer::linalg::cholesky::llt::solve::solve_in_place_scratch::<f64>(
                self.l.nrows(),
                b.ncols(),
                par,
            ),
        );
        let stack = MemStack::new(&mut mem);
        faer::linalg::cholesky::llt::solve::solve_in_place(self.l.as_ref(), b.as_mut(), par, stack);
    }

    pub(crate) fn solve_vec(&self, b: &[f64]) -> Vec<f64> {
        let mut m = Mat::<f64>::from_fn(b.len(), 1, |i, _| b[i]);
        self.solve_in_place(&mut m);
        m.col_as_slice(0).to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_gram(z: &Mat<f64>, w: Option<&[f64]>) -> Mat<f64> {
        let (n, p) = (z.nrows(), z.ncols());
        Mat::from_fn(p, p, |a, b| {
            (0..n)
                .map(|i| z[(i, a)] * z[(i, b)] * w.map_or(1.0, |w| w[i]))
                .sum::<f64>()
        })
    }

    fn pseudo(i: usize) -> f64 {
        // Cheap deterministic pseudo-random values in [-1, 1).
        let x = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
        (x as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn gram_matches_naive_and_is_thread_independent() {
        // Several blocks and lanes, with a ragged last block.
        let (n, p) = (3 * BLOCK_ROWS * LANES / 2 + 37, 7);
        let z = Mat::from_fn(n, p, |i, j| pseudo(i * p + j));
        let w: Vec<f64> = (0..n).map(|i| 0.25 * pseudo(i + 99).abs()).collect();
        let reference = naive_gram(&z, Some(&w));
        let g1 = weighted_gram(z.as_ref(), Some(&w), 1);
        let g2 = weighted_gram(z.as_ref(), Some(&w), 2);
        let g3 = weighted_gram(z.as_ref(), Some(&w), 3);
        for a in 0..p {
            for b in 0..p {
                let r = reference[(a, b)];
                assert!((g1[(a, b)] - r).abs() <= 1e-9 * (1.0 + r.abs()), "{a},{b}");
                assert_eq!(g1[(a, b)].to_bits(), g2[(a, b)].to_bits());
                assert_eq!(g1[(a, b)].to_bits(), g3[(a, b)].to_bits());
                assert_eq!(g1[(a, b)].to_bits(), g1[(b, a)].to_bits());
            }
        }
        let unweighted = weighted_gram(z.as_ref(), None, 2);
        let reference = naive_gram(&z, None);
        assert!((unweighted[(3, 5)] - reference[(3, 5)]).abs() < 1e-9);
    }

    #[test]
    fn cholesky_solves_and_rejects_indefinite() {
        let a = faer::mat![[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x_true = [1.0, -2.0, 0.5];
        let b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a[(i, j)] * x_true[j]).sum())
            .collect();
        let x = Cholesky::new(a.as_ref(), "test").unwrap().solve_vec(&b);
        for i in 0..3 {
            assert!((x[i] - x_true[i]).abs() < 1e-12);
        }
        let bad = faer::mat![[1.0, 2.0], [2.0, 1.0]];
        assert!(matches!(
            Cholesky::new(bad.as_ref(), "test"),
            Err(LearnError::NotPositiveDefinite { pivot: 1, .. })
        ));
    }
}
