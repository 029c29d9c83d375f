//! Summed-area tables (integral images) with exact fractional box sums.
//!
//! `F(x, y)` is the integral of the plane over `[0, x) x [0, y)`, treating
//! pixel `(i, j)` as the unit square `[i, i + 1) x [j, j + 1)` holding a
//! constant value. At integer corners `F` is the usual table; inside a cell
//! `F` is bilinear, so bilinear interpolation of the table gives the exact
//! area-weighted sum over any real-valued box. The coarse scales need that:
//! a super-patch rarely starts on a whole pixel of the 1/3 or 1/9 image.
//! Accumulation is in `f64` because squared NB responses reach 1e10 and a
//! table's corner holds the whole image's energy.

/// A box corner coordinate split once into cell and fraction, so queries
/// need no `floor` (per patch column/row, not per lookup).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Edge {
    i: usize,
    f: f64,
}

impl Edge {
    /// `x` in `0..=n`. Integers give `f == 0` (including `x == n`, table
    /// column `n`); otherwise `i = floor(x) < n`.
    pub(crate) fn new(x: f64, n: usize) -> Self {
        let i = (x.max(0.0).floor() as usize).min(n);
        let f = if i == n { 0.0 } else { x - i as f64 };
        Self { i, f }
    }
}

#[derive(Default)]
pub(crate) struct Sat {
    w: usize,
    h: usize,
    /// `(w + 1) x (h + 1)`, row 0 and column 0 zero.
    data: Vec<f64>,
    /// One row of the values being summed (f64).
    row: Vec<f64>,
}

impl Sat {
    /// Prepares for a `w x h` plane, `w, h >= 1`. Rows are then pushed in
    /// order `0..h`; only row 0 is cleared here, since every other entry is
    /// overwritten by its push.
    pub(crate) fn reset(&mut self, w: usize, h: usize) {
        self.w = w;
        self.h = h;
        self.data.resize((w + 1) * (h + 1), 0.0);
        self.data[..w + 1].fill(0.0);
        self.row.resize(w, 0.0);
    }

    /// Row `y` of the table from the squares of `values`.
    pub(crate) fn push_squares(&mut self, y: usize, values: &[f32]) {
        for (r, &v) in self.row.iter_mut().zip(values) {
            let v = v as f64;
            *r = v * v;
        }
        self.push_row(y);
    }

    /// Row `y` from the squares of `values` where `mask` is 1 (mask is 0/1).
    pub(crate) fn push_masked_squares(&mut self, y: usize, values: &[f32], mask: &[f32]) {
        for ((r, &v), &m) in self.row.iter_mut().zip(values).zip(mask) {
            let v = v as f64;
            *r = v * v * m as f64;
        }
        self.push_row(y);
    }

    /// Row `y` from `values` themselves (for the validity masks).
    pub(crate) fn push_values(&mut self, y: usize, values: &[f32]) {
        for (r, &v) in self.row.iter_mut().zip(values) {
            *r = v as f64;
        }
        self.push_row(y);
    }

    /// Turns `self.row` into table row `y + 1`: an inclusive prefix sum plus
    /// the row above. The prefix is a serial chain, so it runs as four
    /// interleaved chains over the row's quarters (latency-bound otherwise),
    /// then each quarter is offset by the totals before it.
    fn push_row(&mut self, y: usize) {
        let s = self.w + 1;
        let (before, after) = self.data.split_at_mut((y + 1) * s);
        let prev = &before[y * s + 1..];
        let cur = &mut after[..s];
        cur[0] = 0.0;
        let cur = &mut cur[1..];
        let row = &mut self.row[..];
        let q = row.len() / 4;
        let (a, rest) = row.split_at_mut(q);
        let (b, rest) = rest.split_at_mut(q);
        let (c, d) = rest.split_at_mut(q);
        let (d, tail) = d.split_at_mut(q);
        let (mut sa, mut sb, mut sc, mut sd) = (0.0, 0.0, 0.0, 0.0);
        for (((a, b), c), d) in a
            .iter_mut()
            .zip(b.iter_mut())
            .zip(c.iter_mut())
            .zip(d.iter_mut())
        {
            sa += *a;
            *a = sa;
            sb += *b;
            *b = sb;
            sc += *c;
            *c = sc;
            sd += *d;
            *d = sd;
        }
        for t in tail.iter_mut() {
            sd += *t;
            *t = sd;
        }
        let offsets = [0.0, sa, sa + sb, sa + sb + sc];
        // Segment k of the row is [k q, (k + 1) q), the last one to the end.
        let w = self.row.len();
        for (k, off) in offsets.into_iter().enumerate() {
            let lo = k * q;
            let hi = if k == 3 { w } else { lo + q };
            for ((o, &p), &r) in cur[lo..hi]
                .iter_mut()
                .zip(&prev[lo..hi])
                .zip(&self.row[lo..hi])
            {
                *o = p + (r + off);
            }
        }
    }

    /// `F` at a corner.
    fn at(&self, x: Edge, y: Edge) -> f64 {
        let s = self.w + 1;
        let d = &self.data;
        let k = y.i * s + x.i;
        match (x.f == 0.0, y.f == 0.0) {
            (true, true) => d[k],
            (false, true) => d[k] + x.f * (d[k + 1] - d[k]),
            (true, false) => d[k] + y.f * (d[k + s] - d[k]),
            (false, false) => {
                let t = d[k] + x.f * (d[k + 1] - d[k]);
                let b = d[k + s] + x.f * (d[k + s + 1] - d[k + s]);
                t + y.f * (b - t)
            }
        }
    }

    /// Area-weighted sum over `[x0, x1) x [y0, y1)` (plane pixel units,
    /// inside the plane). Exact table lookups when the corners are integers.
    pub(crate) fn box_sum(&self, (x0, x1): (Edge, Edge), (y0, y1): (Edge, Edge)) -> f64 {
        debug_assert!(x1.i <= self.w && y1.i <= self.h);
        self.at(x1, y1) - self.at(x0, y1) - self.at(x1, y0) + self.at(x0, y0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(w: usize, vals: &[f32]) -> Sat {
        let mut sat = Sat::default();
        sat.reset(w, vals.len() / w);
        for (y, row) in vals.chunks_exact(w).enumerate() {
            sat.push_values(y, row);
        }
        sat
    }

    fn e(x: f64, n: usize) -> Edge {
        Edge::new(x, n)
    }

    #[test]
    fn fractional_box_is_the_area_weighted_sum() {
        // 3x2 plane, values 1..6.
        let sat = table(3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            sat.box_sum((e(0.0, 3), e(3.0, 3)), (e(0.0, 2), e(2.0, 2))),
            21.0
        );
        assert_eq!(
            sat.box_sum((e(1.0, 3), e(2.0, 3)), (e(1.0, 2), e(2.0, 2))),
            5.0
        );
        // Half of pixel (0,0), all of (1,0), a quarter of (2,0); row 0 and half of row 1.
        let got = sat.box_sum((e(0.5, 3), e(2.25, 3)), (e(0.0, 2), e(1.5, 2)));
        let expect = (0.5 * 1.0 + 2.0 + 0.25 * 3.0) + 0.5 * (0.5 * 4.0 + 5.0 + 0.25 * 6.0);
        assert!((got - expect).abs() < 1e-12);
    }

    #[test]
    fn chained_prefix_equals_the_serial_one() {
        for w in [1usize, 2, 3, 4, 5, 7, 8, 13, 64, 67] {
            let vals: Vec<f32> = (0..w * 3).map(|i| ((i * 37) % 11) as f32 - 3.0).collect();
            let sat = table(w, &vals);
            for y1 in 0..=3 {
                for x1 in 0..=w {
                    let serial: f64 = (0..y1)
                        .flat_map(|y| (0..x1).map(move |x| (y, x)))
                        .map(|(y, x)| vals[y * w + x] as f64)
                        .sum();
                    assert_eq!(
                        sat.at(e(x1 as f64, w), e(y1 as f64, 3)),
                        serial,
                        "w {w} at {x1},{y1}"
                    );
                }
            }
        }
    }

    #[test]
    fn squares_and_masks() {
        let mut sat = Sat::default();
        sat.reset(2, 1);
        let all = ((e(0.0, 2), e(2.0, 2)), (e(0.0, 1), e(1.0, 1)));
        sat.push_masked_squares(0, &[3.0, 4.0], &[1.0, 0.0]);
        assert_eq!(sat.box_sum(all.0, all.1), 9.0);
        sat.push_squares(0, &[3.0, 4.0]);
        assert_eq!(sat.box_sum(all.0, all.1), 25.0);
    }
}
