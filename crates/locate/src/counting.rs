//! The counting algorithm of Sec. 3.5: find, for each candidate ray (P above
//! the threshold), the cells whose centres lie within 3 sigma of it, without
//! testing the others; then score only what can win: the cells several views
//! reach get a cheap upper bound on their Eq. 9 sum, and exact sums are
//! computed best-bound first until no unscored cell could enter the top k.
//!
//! A ray's cells are found as spans along x: on each grid line parallel to x
//! that its 3-sigma cone crosses, the cone's cells are an interval, the roots
//! of a quadratic. Only cells within [`EDGE`] of an interval's ends are
//! tested one by one. The spans of all rays of all views, sorted by line,
//! give how many cells some ray reaches and which cells several views reach,
//! cell by cell along a line, with no memory the size of the grid.
//!
//! Every membership test, bound and exact score goes through the reference's
//! own functions ([`PreparedView::project_cell`], [`PreparedView::spread`],
//! [`PreparedView::field_cell`], [`PreparedView::term`]), so the result is
//! the reference's, bit for bit.

use crate::model::{project_h, Field, PreparedView, Spread};
use crate::{select, GrayView, Grid, Hypothesis, LocatorConfig, ScoredCell};

/// How close to a computed end of a cone interval, in cells, a cell is
/// tested one by one rather than taken to be inside or outside: far more
/// than the rounding of the quadratic (about 1e-7 cells where a line is
/// tangent to the cone, 1e-13 elsewhere), and rarely met.
const EDGE: f64 = 1e-3;

/// The cells `lo..=hi` of grid line `line` (the line along x at y index
/// `line % ny`, z index `line / ny`) that ray `ray` reaches.
#[derive(Debug, Clone, Copy, Default)]
struct Span {
    line: u32,
    lo: u32,
    hi: u32,
    ray: u32,
}

/// Reusable per-call memory.
pub(crate) struct Scratch {
    spans: Vec<Span>,
    sorted: Vec<Span>,
    /// Where each line's spans start in `sorted` (one more entry than lines).
    line_start: Vec<u32>,
    /// Per x index of the line being swept: the views reaching the cell.
    mask: Vec<u32>,
    /// Per x index and view of the line being swept: the best monocular
    /// ln P, then the best stereo ln P.
    best: Vec<f64>,
    /// Runs of cells at least two views reach.
    segments: Vec<Segment>,
    /// Overlaps of spans on the line being sorted.
    pieces: Vec<(u32, u32)>,
}

impl Scratch {
    pub(crate) fn new() -> Self {
        Self {
            spans: Vec::new(),
            sorted: Vec::new(),
            line_start: Vec::new(),
            mask: Vec::new(),
            best: Vec::new(),
            segments: Vec::new(),
            pieces: Vec::new(),
        }
    }
}

/// A candidate ray by view and index.
#[derive(Debug, Clone, Copy)]
struct RayId {
    view: usize,
    ray: usize,
}

/// Whether ray `r` of view `v` reaches the centre of cell (i, j, k): the
/// reference's test, through the reference's functions.
#[inline]
fn hits(v: &PreparedView, r: usize, ijk: [usize; 3]) -> bool {
    match v.project_cell(ijk) {
        Some((u, pv, z)) => !matches!(v.spread(&v.rays[r], u, pv, z), Spread::None),
        None => false,
    }
}

/// One ray's cone in the homogeneous pixel coordinates of cells: with h
/// affine in the cell indices, A = h_x - u h_z, B = h_y - v h_z, the cone is
/// A^2 + B^2 <= (3 sigma)^2 h_z^2.
struct Cone {
    /// (A, B, h_z) at cell (0, 0, 0) and per unit step along each axis.
    base: [f64; 3],
    step: [[f64; 3]; 3],
    r2: f64,
}

impl Cone {
    fn new(v: &PreparedView, r: usize) -> Self {
        let c = &v.rays[r].candidate;
        let to_abz = |h: [f64; 3]| [h[0] - c.u * h[2], h[1] - c.v * h[2], h[2]];
        let (base, steps) = v.affine_h();
        let reach_px = v.reach().0;
        Self {
            base: to_abz(base),
            step: steps.map(to_abz),
            r2: reach_px * reach_px,
        }
    }

    /// The cone's quadratic form and its bilinear form.
    #[inline]
    fn q(&self, a: &[f64; 3]) -> f64 {
        a[0] * a[0] + a[1] * a[1] - self.r2 * a[2] * a[2]
    }

    #[inline]
    fn b(&self, a: &[f64; 3], b: &[f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] - self.r2 * a[2] * b[2]
    }

    /// At least the ray's ln P - d^2 / 2 sigma^2 (Eq. 1) at the cells of x
    /// line (j, k) from x index `a` to `b`, the ray reaching them: with
    /// Q(t) = A^2 + B^2 - (3 sigma)^2 h_z^2 along the line, d^2 = (3 sigma)^2 +
    /// Q / h_z^2 >= (3 sigma)^2 + min Q / (min h_z)^2 there (Q <= 0 at
    /// reached cells), less a hair for rounding (of the terms of Q, which
    /// cancel).
    fn most(&self, j: usize, k: usize, a: f64, b: f64, ln_p: f64, inv_two_sigma2: f64) -> f64 {
        let row: [f64; 3] = std::array::from_fn(|m| {
            self.base[m] + j as f64 * self.step[1][m] + k as f64 * self.step[2][m]
        });
        let e = &self.step[0];
        let (qa, half_qb, qc) = (self.q(e), self.b(&row, e), self.q(&row));
        if qa <= 0.0 {
            return ln_p;
        }
        let t = (-half_qb / qa).clamp(a, b);
        let q_min = (qa * t * t + 2.0 * half_qb * t + qc).min(0.0);
        let z_min = (row[2] + a * e[2]).min(row[2] + b * e[2]);
        if z_min <= 0.0 {
            return ln_p;
        }
        let rounding = 1e-6 * (1.0 + self.r2)
            + 1e-9 * (qa * t * t + (2.0 * half_qb * t).abs() + qc.abs()) / (z_min * z_min);
        let d2 = self.r2 + q_min / (z_min * z_min) - rounding;
        ln_p - d2.max(0.0) * inv_two_sigma2
    }

    /// The leading coefficient along `axis` and its inverse, if the axis
    /// points far enough outside the cone for the roots to be well
    /// conditioned.
    fn along(&self, axis: usize) -> Option<(f64, f64)> {
        let e = &self.step[axis];
        let qa = self.q(e);
        let scale = e[0] * e[0] + e[1] * e[1] + self.r2 * e[2] * e[2];
        (qa > 1e-3 * scale).then(|| (qa, 1.0 / qa))
    }
}

/// The spans of ray `r` of view `v` (global ray id `id`), if its cone can be
/// cut into lines along x: lines are enumerated over the outer axis (y or
/// z, whichever the ray moves along faster) and, at each outer index, over
/// an inner range from the cone's angular width. A cell centre q in the
/// cone is q = o + s w with |w| = 1 and |w - d| <= alpha, where alpha = 3
/// sigma / f_min bounds the cone's half-angle (a pinhole maps angles to at
/// least f_min pixels per radian); so at outer coordinate q_o, s lies within
/// (q_o - o_o) / (d_o +- alpha), and q_i - o_i = s w_i within the products
/// of those ends with d_i +- alpha. Returns false (no spans pushed) for a
/// ray too close to the x axis, whose lines along x would run inside it.
#[allow(clippy::too_many_arguments)]
fn line_spans(
    grid: &Grid,
    v: &PreparedView,
    r: usize,
    id: u32,
    cone: &Cone,
    k_min: usize,
    alpha: f64,
    out: &mut Vec<Span>,
) -> bool {
    let c = &v.rays[r].candidate;
    let ray = v.camera.ray(c.u, c.v);
    let (o, d) = (ray.origin, ray.direction.into_inner());
    let (outer, inner) = if d.y.abs() >= d.z.abs() {
        (1, 2)
    } else {
        (2, 1)
    };
    let big = d[outer].abs();
    let Some((qa, inv_qa)) = cone.along(0) else {
        return false;
    };
    if big <= 3.0 * alpha {
        return false;
    }
    let dims = grid.dims();
    let (nx, n_in) = (dims[0], dims[inner]);
    // The range of s within which cone points have x within the grid's
    // cell centres (padded by a cell), when d_x keeps its sign over the cone.
    let (s_lo, s_hi) = if d.x.abs() > alpha {
        let (x1, x2) = (
            grid.coordinate(0, 0) - grid.cell_size() - o.x,
            grid.coordinate(0, nx - 1) + grid.cell_size() - o.x,
        );
        let (w1, w2) = (d.x - alpha, d.x + alpha);
        let corners = [x1 / w1, x1 / w2, x2 / w1, x2 / w2];
        let lo = corners.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let hi = corners.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        (lo.max(0.0), hi)
    } else {
        (0.0, f64::INFINITY)
    };
    let sign = d[outer].signum();
    let (wi1, wi2) = (d[inner] - alpha, d[inner] + alpha);
    let (cell, min) = (grid.cell_size(), grid.min());
    let stereo = c.depth.is_some();
    let e = cone.step[0];
    let first_outer = if outer == 2 { k_min } else { 0 };
    for io in first_outer..dims[outer] {
        let w = sign * (grid.coordinate(outer, io) - o[outer]);
        if w <= 0.0 {
            continue; // behind the camera
        }
        let sa = (w / (big + alpha)).max(s_lo);
        let sb = (w / (big - alpha)).min(s_hi);
        if sa > sb {
            continue;
        }
        let ends = [sa * wi1, sa * wi2, sb * wi1, sb * wi2];
        let off_lo = ends.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let off_hi = ends.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        let to_index = |x: f64| (x - min[inner]) / cell - 0.5;
        let lo_i = ceil_f(to_index(o[inner] + off_lo).max(-1.0) - 1e-6).max(0.0);
        let hi_i = floor_f(to_index(o[inner] + off_hi).min(n_in as f64) + 1e-6);
        let hi_i = hi_i.min(n_in as f64 - 1.0);
        if lo_i > hi_i {
            continue;
        }
        // Tighter: the lines of this plane that meet the cone (the x-line
        // quadratic's discriminant, itself a quadratic in the inner index,
        // is >= 0), when that is well conditioned. Expanded about the inner
        // index ii0 mid-range, next to the cone, so that its terms do not
        // cancel.
        let ii0 = floor_f(0.5 * (lo_i + hi_i));
        let at_ref: [f64; 3] = std::array::from_fn(|m| {
            cone.base[m] + io as f64 * cone.step[outer][m] + ii0 * cone.step[inner][m]
        });
        let g = &cone.step[inner];
        let (hb0, hb1) = (cone.b(&at_ref, &e), cone.b(g, &e));
        let (c0, c1, c2) = (cone.q(&at_ref), cone.b(&at_ref, g), cone.q(g));
        let d2 = hb1 * hb1 - qa * c2;
        // With it, a line's discriminant is d2 ((ii - c)^2 - w2).
        let (lo_i, hi_i, by_plane) = if d2 < -1e-3 * (hb1 * hb1 + qa * c2.abs()) {
            let d1 = hb0 * hb1 - qa * c1;
            let d0 = hb0 * hb0 - qa * c0;
            let w2 = (d1 * d1 - d2 * d0) / (d2 * d2);
            if w2 < -(EDGE * EDGE) {
                continue;
            }
            let (centre, w) = (ii0 - d1 / d2, w2.max(0.0).sqrt() + EDGE);
            (
                lo_i.max(ceil_f((centre - w).max(-1.0))),
                hi_i.min(floor_f((centre + w).min(n_in as f64))),
                Some((centre, w2, -d2 * inv_qa * inv_qa)),
            )
        } else {
            (lo_i, hi_i, None)
        };
        if lo_i > hi_i {
            continue;
        }
        let mut lo_i = lo_i as usize;
        if inner == 2 {
            lo_i = lo_i.max(k_min);
        }
        for ii in lo_i..=hi_i as usize {
            let fi = ii as f64;
            let row_z = at_ref[2] + (fi - ii0) * g[2];
            let (half_qb, hw2) = match by_plane {
                Some((centre, w2, k2)) => (
                    hb0 + (fi - ii0) * hb1,
                    k2 * (w2 - (fi - centre) * (fi - centre)),
                ),
                None => {
                    let row: [f64; 3] = std::array::from_fn(|m| at_ref[m] + (fi - ii0) * g[m]);
                    let half_qb = cone.b(&row, &e);
                    (
                        half_qb,
                        (half_qb * half_qb - qa * cone.q(&row)) * inv_qa * inv_qa,
                    )
                }
            };
            if hw2 < -(EDGE * EDGE) {
                continue;
            }
            let hw = hw2.max(0.0).sqrt();
            let mid = -half_qb * inv_qa;
            let (lo_f, hi_f) = (mid - hw, mid + hw);
            let lo = ceil_f((lo_f - EDGE).max(-1.0)).max(0.0);
            let hi = floor_f((hi_f + EDGE).min(nx as f64)).min(nx as f64 - 1.0);
            if lo > hi {
                continue;
            }
            let (lo, hi) = (lo as usize, hi as usize);
            let (j, k) = if outer == 1 { (io, ii) } else { (ii, io) };
            let line = (j + dims[1] * k) as u32;
            let depth = |i: usize| row_z + i as f64 * e[2];
            if stereo || depth(lo).min(depth(hi)) <= 1e-6 {
                // Depth limits (or cells next to the camera plane): every cell.
                push_hits(v, r, id, line, [lo, j, k], hi, out);
                continue;
            }
            // Cells further than EDGE inside both ends are in the cone.
            let (mut lo, mut hi) = (lo as i64, hi as i64);
            while lo <= hi && (lo as f64) < lo_f + EDGE && !hits(v, r, [lo as usize, j, k]) {
                lo += 1;
            }
            while hi >= lo && (hi as f64) > hi_f - EDGE && !hits(v, r, [hi as usize, j, k]) {
                hi -= 1;
            }
            if lo <= hi {
                out.push(Span {
                    line,
                    lo: lo as u32,
                    hi: hi as u32,
                    ray: id,
                });
            }
        }
    }
    true
}

/// Tests the cells from `first` to x index `hi` of one line one by one and
/// pushes the runs of hits.
fn push_hits(
    v: &PreparedView,
    r: usize,
    id: u32,
    line: u32,
    first: [usize; 3],
    hi: usize,
    out: &mut Vec<Span>,
) {
    let [lo, j, k] = first;
    let mut run: Option<usize> = None;
    for i in lo..=hi {
        match (hits(v, r, [i, j, k]), run) {
            (true, None) => run = Some(i),
            (false, Some(start)) => {
                out.push(Span {
                    line,
                    lo: start as u32,
                    hi: i as u32 - 1,
                    ray: id,
                });
                run = None;
            }
            _ => {}
        }
    }
    if let Some(start) = run {
        out.push(Span {
            line,
            lo: start as u32,
            hi: hi as u32,
            ray: id,
        });
    }
}

/// The spans of a ray too close to the x axis for [`line_spans`]: a walk
/// slice by slice along the ray's dominant axis, testing every cell whose
/// centre may lie within the cone. In the slice where the ray is at
/// p = o + t d, such a cell centre q satisfies |q - p| |d_a| <= |q - o|
/// sin(theta) <= (t + |q - p|) alpha, so its rows lie within
/// alpha t / (|d_a| - alpha) of p; along each row the quadratic's roots,
/// widened by [`EDGE`], bound the cells to test.
#[allow(clippy::too_many_arguments)]
fn walk_spans(
    grid: &Grid,
    v: &PreparedView,
    r: usize,
    id: u32,
    cone: &Cone,
    k_min: usize,
    alpha: f64,
    out: &mut Vec<Span>,
) {
    let c = &v.rays[r].candidate;
    let ray = v.camera.ray(c.u, c.v);
    let (o, d) = (ray.origin, ray.direction.into_inner());
    let a = (0..3)
        .max_by(|&i, &j| d[i].abs().total_cmp(&d[j].abs()))
        .expect("three axes");
    let (row, b) = match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let qa = cone.along(row);
    let denom = d[a].abs() - alpha;
    let dims = grid.dims();
    let (min, cell) = (grid.min(), grid.cell_size());
    let n_c = dims[row];
    for s in 0..dims[a] {
        if a == 2 && s < k_min {
            continue; // below the table
        }
        let t = (grid.coordinate(a, s) - o[a]) / d[a];
        if t <= 0.0 {
            continue; // behind the camera
        }
        let p = o + d * t;
        let radius = if denom > 0.0 {
            alpha * t / denom + 1e-9
        } else {
            f64::INFINITY
        };
        // Clamped first: an infinite radius must not reach the integer casts.
        let lo_b = ((p[b] - radius - min[b]) / cell - 0.5).max(-1.0);
        let hi_b = ((p[b] + radius - min[b]) / cell - 0.5).min(dims[b] as f64);
        let first = ceil_f(lo_b).max(0.0);
        let last = floor_f(hi_b).min(dims[b] as f64 - 1.0);
        if first > last {
            continue;
        }
        let mut first = first as usize;
        if b == 2 {
            first = first.max(k_min);
        }
        for ib in first..=last as usize {
            let mut ijk = [0usize; 3];
            ijk[a] = s;
            ijk[b] = ib;
            let (lo, hi) = match qa {
                Some((qa, inv_qa)) => {
                    let at: [f64; 3] = std::array::from_fn(|m| {
                        cone.base[m] + s as f64 * cone.step[a][m] + ib as f64 * cone.step[b][m]
                    });
                    let half_qb = cone.b(&at, &cone.step[row]);
                    let hw2 = (half_qb * half_qb - qa * cone.q(&at)) * inv_qa * inv_qa;
                    if hw2 < -(EDGE * EDGE) {
                        continue;
                    }
                    let hw = hw2.max(0.0).sqrt() + EDGE;
                    let mid = -half_qb * inv_qa;
                    let lo = ceil_f((mid - hw).max(-1.0)).max(0.0);
                    let hi = floor_f((mid + hw).min(n_c as f64)).min(n_c as f64 - 1.0);
                    if lo > hi {
                        continue;
                    }
                    (lo as usize, hi as usize)
                }
                None => (0, n_c - 1),
            };
            for ic in lo..=hi {
                ijk[row] = ic;
                if hits(v, r, ijk) {
                    let line = (ijk[1] + dims[1] * ijk[2]) as u32;
                    match out.last_mut() {
                        Some(last)
                            if last.ray == id
                                && last.line == line
                                && last.hi + 1 == ijk[0] as u32 =>
                        {
                            last.hi += 1;
                        }
                        _ => out.push(Span {
                            line,
                            lo: ijk[0] as u32,
                            hi: ijk[0] as u32,
                            ray: id,
                        }),
                    }
                }
            }
        }
    }
}

/// floor and ceil without libm calls (the baseline x86-64 target has no
/// rounding instruction, and these run for every line).
#[inline]
fn floor_f(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x {
        i - 1.0
    } else {
        i
    }
}

#[inline]
fn ceil_f(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i < x {
        i + 1.0
    } else {
        i
    }
}

/// Bins of ln P, shared by all views: code c >= 1 stands for ln P in
/// (lo + (c - 2) step, lo + (c - 1) step] (code 1 for everything at or below
/// lo). Every hit has ln P > ln(threshold) - 4.5 (3 sigma of Eq. 1) > lo.
#[derive(Clone, Copy)]
struct Bins {
    lo: f64,
    step: f64,
    inv_step: f64,
}

const BOUND_BINS: usize = 512;

impl Bins {
    fn new(cfg: &LocatorConfig) -> Self {
        let lo = cfg.threshold.max(1e-300).ln() - 4.5 - 1.0;
        let step = -lo / BOUND_BINS as f64;
        Self {
            lo,
            step,
            inv_step: 1.0 / step,
        }
    }

    #[inline]
    fn code(&self, ln_p: f64) -> usize {
        let x = ((ln_p - self.lo) * self.inv_step).clamp(0.0, BOUND_BINS as f64);
        1 + ceil_f(x) as usize
    }

    /// The upper end of the ln P of code `c >= 1`.
    fn edge(&self, c: usize) -> f64 {
        self.lo + self.step * (c - 1) as f64
    }
}

/// Upper bounds on a view's term, by table: the term rises with ln P, so
/// entry c >= 1 holds it at the upper end of code c's ln P (with a hair of
/// slack for the rounding of the ends), and entry 0, for a view with no
/// monocular candidate reaching the cell, is the background term itself.
struct TermBound {
    table: Vec<f64>,
}

impl TermBound {
    fn new(v: &PreparedView, bins: &Bins, k_floor: f64) -> Self {
        let at = |ln_p: f64| {
            v.term(
                &Field {
                    ln_mono: ln_p,
                    ..Field::default()
                },
                k_floor,
            )
        };
        let background = at(f64::NEG_INFINITY);
        let mut table = vec![background];
        for c in 1..=BOUND_BINS + 1 {
            // ln P <= 0, so the last code is exact at P = 1. Made to rise
            // to the last bit, so that a bound from a larger ln P is larger.
            let t = at(bins.edge(c));
            let t = (t + 1e-9 * (1.0 + t.abs())).max(table[c - 1]);
            table.push(t);
        }
        Self { table }
    }

    #[inline]
    fn background(&self) -> f64 {
        self.table[0]
    }

    /// At least the view's term where its best monocular and stereo ln P
    /// are `mono` and `stereo` (NEG_INFINITY for none).
    #[inline]
    fn bound(&self, bins: &Bins, mono: f64, stereo: f64) -> f64 {
        let c = if mono > f64::NEG_INFINITY {
            bins.code(mono)
        } else {
            0
        };
        self.table[c].max(stereo)
    }
}

/// The `m` best cells by bound (a bounded min-heap: one comparison for most
/// cells) and the best bound left out.
struct Best {
    m: usize,
    heap: std::collections::BinaryHeap<std::cmp::Reverse<Ranked>>,
    outside: f64,
}

impl Best {
    fn new(m: usize) -> Self {
        Self {
            m,
            heap: std::collections::BinaryHeap::with_capacity(m + 1),
            outside: f64::NEG_INFINITY,
        }
    }

    #[inline]
    fn offer(&mut self, bound: f64, j: u32) {
        if self.heap.len() == self.m {
            let std::cmp::Reverse(worst) = self.heap.peek().expect("m >= 1");
            if Ranked(bound, j) < *worst {
                self.outside = self.outside.max(bound);
                return;
            }
        }
        self.heap.push(std::cmp::Reverse(Ranked(bound, j)));
        if self.heap.len() > self.m {
            let std::cmp::Reverse(Ranked(out, _)) = self.heap.pop().expect("non-empty");
            self.outside = self.outside.max(out);
        }
    }

    /// Whether no cell with a bound of at most `bound` can enter.
    fn excludes(&self, bound: f64) -> bool {
        self.heap.len() == self.m
            && self
                .heap
                .peek()
                .is_some_and(|std::cmp::Reverse(Ranked(worst, _))| bound < *worst)
    }
}

/// Sorts `spans` into `out` by `key` (below `keys`), stably, and sets
/// `start` to where each key's spans start (one more entry than keys).
fn counting_sort(
    spans: &[Span],
    out: &mut Vec<Span>,
    start: &mut Vec<u32>,
    keys: usize,
    key: impl Fn(&Span) -> u32,
) {
    start.clear();
    start.resize(keys + 1, 0);
    for s in spans {
        start[key(s) as usize + 1] += 1;
    }
    for k in 0..keys {
        start[k + 1] += start[k];
    }
    out.clear();
    out.resize(spans.len(), Span::default());
    let mut next = start[..keys].to_vec();
    for s in spans {
        let at = &mut next[key(s) as usize];
        out[*at as usize] = *s;
        *at += 1;
    }
}

/// A run of cells on one line that at least two views reach, with a bound
/// on the Eq. 9 sum of every cell in it.
#[derive(Debug, Clone, Copy)]
struct Segment {
    bound: f64,
    line: u32,
    lo: u32,
    hi: u32,
}

/// From each line's spans (sorted by first cell): counts the cells some ray
/// reaches (the union of the spans), and lists the segments where spans of
/// different views overlap, each bounded by what the spans overlapping it
/// can give its cells ([`Cone::most`]). Returns the number of cells reached.
fn segments(
    grid: &Grid,
    views: &[PreparedView],
    rays: &[RayId],
    cones: &[Option<Cone>],
    bins: &Bins,
    bounds: &[TermBound],
    scratch: &mut Scratch,
) -> usize {
    let Scratch {
        sorted,
        line_start,
        segments,
        pieces,
        ..
    } = scratch;
    segments.clear();
    let ny = grid.dims()[1];
    let mut reached = 0usize;
    let mut mono = vec![f64::NEG_INFINITY; views.len()];
    let mut stereo = vec![f64::NEG_INFINITY; views.len()];
    for line in 0..line_start.len() - 1 {
        let spans = &sorted[line_start[line] as usize..line_start[line + 1] as usize];
        if spans.is_empty() {
            continue;
        }
        // The union, and the overlaps of spans of different views.
        pieces.clear();
        let (mut run_lo, mut run_hi) = (spans[0].lo, spans[0].hi);
        for (n, a) in spans.iter().enumerate() {
            if a.lo > run_hi {
                reached += (run_hi - run_lo + 1) as usize;
                (run_lo, run_hi) = (a.lo, a.hi);
            } else {
                run_hi = run_hi.max(a.hi);
            }
            let view = rays[a.ray as usize].view;
            for b in &spans[n + 1..] {
                if b.lo > a.hi {
                    break;
                }
                if rays[b.ray as usize].view != view {
                    pieces.push((b.lo, a.hi.min(b.hi)));
                }
            }
        }
        reached += (run_hi - run_lo + 1) as usize;
        if pieces.is_empty() {
            continue;
        }
        pieces.sort_unstable();
        let (j, k) = (line % ny, line / ny);
        let mut push = |lo: u32, hi: u32| {
            for s in spans.iter().take_while(|s| s.lo <= hi) {
                if s.hi >= lo {
                    let id = rays[s.ray as usize];
                    let v = &views[id.view];
                    let r = &v.rays[id.ray];
                    let (a, b) = (s.lo.max(lo) as f64, s.hi.min(hi) as f64);
                    let top = match &cones[s.ray as usize] {
                        Some(cone) => cone.most(j, k, a, b, r.ln_p, v.inv_two_sigma2()),
                        None => r.ln_p,
                    };
                    if r.candidate.depth.is_some() {
                        stereo[id.view] = stereo[id.view].max(top);
                    } else {
                        mono[id.view] = mono[id.view].max(top);
                    }
                }
            }
            let mut bound = 0.0;
            for (view, b) in bounds.iter().enumerate() {
                bound += b.bound(bins, mono[view], stereo[view]);
                mono[view] = f64::NEG_INFINITY;
                stereo[view] = f64::NEG_INFINITY;
            }
            segments.push(Segment {
                bound,
                line: line as u32,
                lo,
                hi,
            });
        };
        let (mut lo, mut hi) = pieces[0];
        for &(a, b) in &pieces[1..] {
            if a > hi + 1 {
                push(lo, hi);
                (lo, hi) = (a, b);
            } else {
                hi = hi.max(b);
            }
        }
        push(lo, hi);
    }
    reached
}

/// Offers every cell of `segment` with its bound: the views' exact best ln P
/// there, from the spans covering it, through the bound tables.
#[allow(clippy::too_many_arguments)]
fn refine(
    grid: &Grid,
    views: &[PreparedView],
    rays: &[RayId],
    bins: &Bins,
    bounds: &[TermBound],
    scratch: &mut Scratch,
    segment: &Segment,
    best: &mut Best,
) {
    let dims = grid.dims();
    let n_views = views.len();
    let line = segment.line as usize;
    let (j, k) = (line % dims[1], line / dims[1]);
    let (lo, hi) = (segment.lo as usize, segment.hi as usize);
    let width = (hi - lo + 1) * n_views;
    let Scratch {
        sorted,
        line_start,
        best: field,
        ..
    } = scratch;
    field.clear();
    field.resize(2 * width, f64::NEG_INFINITY);
    let (mono, stereo) = field.split_at_mut(width);
    for s in &sorted[line_start[line] as usize..line_start[line + 1] as usize] {
        let (a, b) = ((s.lo as usize).max(lo), (s.hi as usize).min(hi));
        if a > b {
            continue;
        }
        let id = rays[s.ray as usize];
        let v = &views[id.view];
        let r = &v.rays[id.ray];
        let t = v.axis_terms();
        let (y, z) = (&t[1][j], &t[2][k]);
        let yz = [y[0] + z[0], y[1] + z[1], y[2] + z[2]];
        for (i, x) in t[0].iter().enumerate().take(b + 1).skip(a) {
            let Some((u, pv, depth)) = project_h(x, &yz) else {
                continue;
            };
            let at = (i - lo) * n_views + id.view;
            match v.spread(r, u, pv, depth) {
                Spread::None => {}
                Spread::Mono(x) => mono[at] = mono[at].max(x),
                Spread::Stereo(x) => stereo[at] = stereo[at].max(x),
            }
        }
    }
    for i in lo..=hi {
        let at = (i - lo) * n_views;
        let mut bound = 0.0;
        for (view, b) in bounds.iter().enumerate() {
            bound += b.bound(bins, mono[at + view], stereo[at + view]);
        }
        debug_assert!(bound <= segment.bound, "{bound} > {}", segment.bound);
        best.offer(bound, (i + line * dims[0]) as u32);
    }
}

/// Offers every cell that only view `v` reaches, for the views with
/// `wanted[v]`, with its bound (as [`refine`] does).
#[allow(clippy::too_many_arguments)]
fn singles(
    grid: &Grid,
    views: &[PreparedView],
    rays: &[RayId],
    bins: &Bins,
    bounds: &[TermBound],
    scratch: &mut Scratch,
    wanted: &[bool],
    best: &mut Best,
) {
    let dims = grid.dims();

    let Scratch {
        sorted,
        line_start,
        mask,
        best: field,
        ..
    } = scratch;
    mask.clear();
    mask.resize(dims[0], 0);
    field.clear();
    field.resize(2 * dims[0], f64::NEG_INFINITY);
    let (mono, stereo) = field.split_at_mut(dims[0]);
    for line in 0..line_start.len() - 1 {
        let spans = &sorted[line_start[line] as usize..line_start[line + 1] as usize];
        for s in spans {
            let bit = 1u32 << rays[s.ray as usize].view;
            for m in &mut mask[s.lo as usize..=s.hi as usize] {
                *m |= bit;
            }
        }
        let (j, k) = (line % dims[1], line / dims[1]);
        for s in spans {
            let id = rays[s.ray as usize];
            let v = &views[id.view];
            let r = &v.rays[id.ray];
            for i in s.lo as usize..=s.hi as usize {
                let m = mask[i];
                if m != 1 << id.view || !wanted[id.view] {
                    continue;
                }
                let Some((u, pv, depth)) = v.project_cell([i, j, k]) else {
                    continue;
                };
                match v.spread(r, u, pv, depth) {
                    Spread::None => {}
                    Spread::Mono(x) => mono[i] = mono[i].max(x),
                    Spread::Stereo(x) => stereo[i] = stereo[i].max(x),
                }
            }
        }
        for s in spans {
            for i in s.lo as usize..=s.hi as usize {
                let m = std::mem::take(&mut mask[i]);
                if m == 0 || m & (m - 1) != 0 || !wanted[m.trailing_zeros() as usize] {
                    continue;
                }
                let view = m.trailing_zeros() as usize;
                let mut bound = 0.0;
                for (w, b) in bounds.iter().enumerate() {
                    bound += if w == view {
                        b.bound(bins, mono[i], stereo[i])
                    } else {
                        b.background()
                    };
                }
                mono[i] = f64::NEG_INFINITY;
                stereo[i] = f64::NEG_INFINITY;
                best.offer(bound, (i + line * dims[0]) as u32);
            }
        }
    }
}

/// The counting algorithm: hypotheses, cells rejected by the
/// correspondence check, and how many cells some ray reaches.
pub(crate) fn locate(
    cfg: &LocatorConfig,
    grid: &Grid,
    views: &[PreparedView],
    scratch: &mut Scratch,
    images: Option<&[GrayView<'_>]>,
) -> (Vec<Hypothesis>, usize, usize) {
    let min_z = cfg.table_z.unwrap_or(f64::NEG_INFINITY);
    let dims = grid.dims();
    // Cells with z index below k_min lie below the table.
    let k_min = (0..dims[2])
        .take_while(|&k| grid.coordinate(2, k) < min_z)
        .count();

    // Every ray's spans, then sorted by line (a counting sort).
    let rays: Vec<RayId> = views
        .iter()
        .enumerate()
        .flat_map(|(view, v)| (0..v.rays.len()).map(move |ray| RayId { view, ray }))
        .collect();
    scratch.spans.clear();
    let mut cones = Vec::with_capacity(rays.len());
    for (id, &RayId { view, ray }) in rays.iter().enumerate() {
        let v = &views[view];
        let k = v.camera.intrinsics();
        let alpha = v.reach().0 / k.fx.min(k.fy);
        let cone = Cone::new(v, ray);
        let id = id as u32;
        let lines = line_spans(grid, v, ray, id, &cone, k_min, alpha, &mut scratch.spans);
        if !lines {
            walk_spans(grid, v, ray, id, &cone, k_min, alpha, &mut scratch.spans);
        }
        cones.push(lines.then_some(cone));
    }
    // By first cell, then (stably) by line: sorted by line, then first cell.
    let Scratch {
        spans,
        sorted,
        line_start,
        ..
    } = &mut *scratch;
    counting_sort(spans, sorted, line_start, dims[0], |s| s.lo);
    counting_sort(sorted, spans, line_start, dims[1] * dims[2], |s| s.line);
    std::mem::swap(spans, sorted);

    // Upper bounds on Eq. 9, summed in view order like the exact sum (so
    // each is at least its cell's exact sum): first of the cells several
    // views reach; then of the cells one view reaches, but only for views
    // whose best such bound could still enter the best m (most lie far below
    // the cells where views meet).
    let bins = Bins::new(cfg);
    let k_floor = *dims.iter().min().expect("three axes") as f64;
    let bounds: Vec<TermBound> = views
        .iter()
        .map(|v| TermBound::new(v, &bins, k_floor))
        .collect();
    let reached = segments(grid, views, &rays, &cones, &bins, &bounds, scratch);
    let mut segments = std::mem::take(&mut scratch.segments);
    segments.sort_unstable_by(|a, b| b.bound.total_cmp(&a.bound));
    let single_most: Vec<f64> = (0..views.len())
        .map(|i| {
            let top = |stereo: bool| {
                views[i]
                    .rays
                    .iter()
                    .filter(|r| r.candidate.depth.is_some() == stereo)
                    .map(|r| r.ln_p)
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let most = bounds[i].bound(&bins, top(false), top(true));
            let mut sum = 0.0;
            for (k, b) in bounds.iter().enumerate() {
                sum += if k == i { most } else { b.background() };
            }
            sum
        })
        .collect();
    let mut m = 64 * cfg.top_k;
    let result = loop {
        // Segments best bound first, cell by cell until none can enter.
        let mut best = Best::new(m);
        for segment in &segments {
            if best.excludes(segment.bound) {
                best.outside = best.outside.max(segment.bound);
                break;
            }
            refine(
                grid, views, &rays, &bins, &bounds, scratch, segment, &mut best,
            );
        }
        let wanted: Vec<bool> = single_most
            .iter()
            .map(|&most| {
                let skip = best.excludes(most);
                if skip {
                    best.outside = best.outside.max(most);
                }
                !skip
            })
            .collect();
        if wanted.iter().any(|&w| w) {
            singles(
                grid, views, &rays, &bins, &bounds, scratch, &wanted, &mut best,
            );
        }
        let best_outside = best.outside;
        let mut cells: Vec<ScoredCell> = best
            .heap
            .into_iter()
            .map(|std::cmp::Reverse(Ranked(bound, j))| {
                let cell = exact(grid, views, j as usize);
                debug_assert!(cell.log_likelihood <= bound, "cell {j}: {cell:?} > {bound}");
                cell
            })
            .collect();
        let (hypotheses, rejected) = select(cfg, grid, views, &mut cells, images);
        let complete = best_outside == f64::NEG_INFINITY;
        let settled = hypotheses.len() == cfg.top_k
            && hypotheses
                .last()
                .is_some_and(|h| h.log_likelihood > best_outside);
        if complete || settled {
            break (hypotheses, rejected, reached);
        }
        m *= 8;
    };
    scratch.segments = segments;
    result
}

/// A cell ranked by its bound, ties by index (the order `select` uses).
#[derive(PartialEq)]
struct Ranked(f64, u32);

impl Eq for Ranked {}

impl PartialOrd for Ranked {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Ranked {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(other.1.cmp(&self.1))
    }
}

/// Eq. 9 for one cell exactly as the reference computes it: each view's
/// field from all its candidates, summed in view order.
fn exact(grid: &Grid, views: &[PreparedView], j: usize) -> ScoredCell {
    let ijk = grid.ijk(j);
    let mut sum = 0.0;
    let mut mask = 0u32;
    for (i, v) in views.iter().enumerate() {
        let f = v.field_cell(ijk);
        if f.reached {
            mask |= 1 << i;
        }
        sum += v.term(&f, v.cells_on_ray());
    }
    ScoredCell {
        cell: j,
        log_likelihood: sum,
        views: mask,
    }
}

#[cfg(test)]
mod tests {
    //! The walk against the reference cell by cell: the same cells reached,
    //! by the same views, on problems chosen to stress the walk's edges.

    use super::*;
    use crate::{prepare, reference, Candidate, GridSpec, View};
    use camera::{Intrinsics, PinholeCamera};
    use nalgebra::{Point3, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn problem(rng: &mut ChaCha8Rng, cfg: &LocatorConfig, n: usize, rays: usize) -> Vec<View> {
        let (lo, hi) = (Point3::from(cfg.grid.min), Point3::from(cfg.grid.max));
        let target = nalgebra::center(&lo, &hi);
        (0..n)
            .map(|i| {
                // Outside the grid: above it, beside it, or along an axis.
                let eye = match rng.gen_range(0..4) {
                    0 => Point3::new(target.x, target.y, hi.z + rng.gen_range(0.1..0.6)),
                    1 => Point3::new(lo.x - rng.gen_range(0.1..0.6), target.y, target.z),
                    _ => Point3::new(
                        lo.x - rng.gen_range(0.05..0.5),
                        target.y + rng.gen_range(-0.8..0.8),
                        hi.z + rng.gen_range(0.0..0.5),
                    ),
                };
                let look = target
                    + Vector3::new(
                        rng.gen_range(-0.1..0.1),
                        rng.gen_range(-0.1..0.1),
                        rng.gen_range(-0.1..0.1),
                    );
                let up = if (look - eye).normalize().z.abs() > 0.99 {
                    Vector3::x()
                } else {
                    Vector3::z()
                };
                let fov = rng.gen_range(30.0f64..90.0).to_radians();
                let camera =
                    PinholeCamera::look_at(Intrinsics::from_fov(320, 240, fov), eye, look, up)
                        .unwrap();
                let candidates = (0..rays)
                    .map(|_| Candidate {
                        u: rng.gen_range(-20.0..340.0),
                        v: rng.gen_range(-20.0..260.0),
                        probability: rng.gen_range(0.05..1.0),
                        wrist_angle: 0.0,
                        depth: if rng.gen_bool(0.1) {
                            Some(rng.gen_range(0.2..1.5))
                        } else {
                            None
                        },
                    })
                    .collect();
                View {
                    name: format!("v{i}"),
                    camera,
                    candidates,
                    background: 0.02,
                }
            })
            .collect()
    }

    fn check(cfg: &LocatorConfig, views: &[View], what: &str) {
        let grid = Grid::new(&cfg.grid).unwrap();
        let prepared = prepare(cfg, &grid, views).unwrap();
        let mut scratch = Scratch::new();
        // Twice, so that the second call runs on used memory.
        for _ in 0..2 {
            let (fast, _, reached) = locate(cfg, &grid, &prepared, &mut scratch, None);
            let rays: Vec<usize> = prepared
                .iter()
                .enumerate()
                .flat_map(|(i, v)| std::iter::repeat_n(i, v.rays.len()))
                .collect();
            let mut walked = std::collections::HashMap::<usize, u32>::new();
            for s in &scratch.sorted {
                for i in s.lo..=s.hi {
                    let cell = i as usize + grid.dims()[0] * s.line as usize;
                    *walked.entry(cell).or_default() |= 1 << rays[s.ray as usize];
                }
            }
            let mut all = reference::score_all(cfg, &grid, &prepared);
            assert_eq!(reached, all.len(), "{what}: cells reached");
            assert_eq!(walked.len(), all.len(), "{what}: cells in spans");
            for c in &all {
                assert_eq!(
                    walked.get(&c.cell),
                    Some(&c.views),
                    "{what}: views reaching cell {}",
                    c.cell
                );
            }
            let (slow, _) = select(cfg, &grid, &prepared, &mut all, None);
            assert_eq!(fast, slow, "{what}: hypotheses");
        }
    }

    #[test]
    fn the_walk_reaches_exactly_the_reference_cells() {
        for seed in 0..40u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let cell = [0.01, 0.013, 0.02][seed as usize % 3];
            let cfg = LocatorConfig {
                grid: GridSpec {
                    min: [0.2, -0.2, 0.0],
                    max: [0.6, 0.2, 0.3],
                    cell,
                },
                sigma_px: rng.gen_range(1.0..6.0),
                table_z: (seed % 4 == 0).then_some(0.05),
                top_k: rng.gen_range(1..8),
                ..Default::default()
            };
            let n = rng.gen_range(1..5);
            let rays = rng.gen_range(1..30);
            let views = problem(&mut rng, &cfg, n, rays);
            if prepare(&cfg, &Grid::new(&cfg.grid).unwrap(), &views).is_err() {
                continue;
            }
            check(&cfg, &views, &format!("seed {seed}"));
        }
    }
}
