//! The counting algorithm of Sec. 3.5: walk each candidate ray (P above the
//! threshold) through the grid, visiting only cells whose centres can be
//! within 3 sigma of it, and keep each view's field there. Then score only
//! what can win: every reached cell gets a cheap upper bound on its Eq. 9
//! sum, and exact sums are computed best-bound first until no unscored cell
//! could enter the top k. Cells are evaluated through the same functions as
//! the reference (the same cell projection, [`PreparedView::project_cell`],
//! the same [`PreparedView::gauss`] and [`PreparedView::term`]), so the
//! result is the reference's, bit for bit.

use crate::model::{project_h, Field, PreparedView, Ray, Spread};
use crate::{select, GrayView, Grid, Hypothesis, LocatorConfig, ScoredCell};

/// Reusable per-call memory: dense per-view fields over the whole grid
/// (one load per visit), reset after each call only where touched.
pub(crate) struct Scratch {
    cells: usize,
    /// Per view, per cell: the best ln P of a monocular / stereo candidate.
    /// A view's stereo field is only written (and read) when the view has a
    /// stereo candidate.
    mono: Vec<Vec<f64>>,
    stereo: Vec<Vec<f64>>,
    has_stereo: Vec<bool>,
    /// Per view: cells whose field is set, in touch order, each once.
    touched: Vec<Vec<u32>>,
    /// Cells reached by at least two views, each once.
    shared: Vec<u32>,
    /// Per cell: bit set of the views that reach it.
    views: Vec<u32>,
}

impl Scratch {
    pub(crate) fn new(cells: usize) -> Self {
        Self {
            cells,
            mono: Vec::new(),
            stereo: Vec::new(),
            has_stereo: Vec::new(),
            touched: Vec::new(),
            shared: Vec::new(),
            views: vec![0; cells],
        }
    }

    /// Undoes the previous call's writes and makes room for `views` views.
    fn begin(&mut self, views: &[PreparedView]) {
        for i in 0..self.touched.len() {
            let (mono, stereo) = (&mut self.mono[i], &mut self.stereo[i]);
            let stereo_used = self.has_stereo[i];
            for &j in &self.touched[i] {
                let j = j as usize;
                mono[j] = f64::NEG_INFINITY;
                if stereo_used {
                    stereo[j] = f64::NEG_INFINITY;
                }
                self.views[j] = 0;
            }
            self.touched[i].clear();
        }
        self.shared.clear();
        while self.mono.len() < views.len() {
            self.mono.push(vec![f64::NEG_INFINITY; self.cells]);
            self.stereo.push(Vec::new());
            self.has_stereo.push(false);
            self.touched.push(Vec::new());
        }
        for (i, v) in views.iter().enumerate() {
            let stereo = v.rays.iter().any(|r| r.candidate.depth.is_some());
            if stereo && self.stereo[i].is_empty() {
                self.stereo[i] = vec![f64::NEG_INFINITY; self.cells];
            }
            self.has_stereo[i] = stereo;
        }
    }

    #[inline]
    fn field(&self, view: usize, cell: usize) -> Field {
        let ln_mono = self.mono[view][cell];
        let ln_stereo = if self.has_stereo[view] {
            self.stereo[view][cell]
        } else {
            f64::NEG_INFINITY
        };
        Field {
            ln_mono,
            ln_stereo,
            reached: ln_mono > f64::NEG_INFINITY || ln_stereo > f64::NEG_INFINITY,
        }
    }
}

/// Where one view's walk writes: its fields, and the bookkeeping of which
/// cells it reaches.
struct Sink<'a> {
    mono: &'a mut [f64],
    stereo: &'a mut [f64],
    masks: &'a mut [u32],
    touched: &'a mut Vec<u32>,
    shared: &'a mut Vec<u32>,
    bit: u32,
    reached: usize,
}

impl Sink<'_> {
    /// The first time this view sets a field at cell `j`.
    #[inline]
    fn mark(&mut self, j: usize) {
        let m = self.masks[j];
        if m & self.bit == 0 {
            if m == 0 {
                self.reached += 1;
            } else if m & (m - 1) == 0 {
                self.shared.push(j as u32);
            }
            self.masks[j] = m | self.bit;
            self.touched.push(j as u32);
        }
    }

    #[inline]
    fn mono(&mut self, j: usize, s: f64) {
        let old = self.mono[j];
        if s > old {
            if old == f64::NEG_INFINITY {
                self.mark(j);
            }
            self.mono[j] = s;
        }
    }

    #[inline]
    fn stereo(&mut self, j: usize, s: f64) {
        let old = self.stereo[j];
        if s > old {
            if old == f64::NEG_INFINITY {
                self.mark(j);
            }
            self.stereo[j] = s;
        }
    }
}

/// How far outside the computed ends of a row's cone interval cells are
/// still visited, in cells: far more than the rounding of the quadratic
/// (about 1e-7 cells where a row is tangent to the cone, 1e-13 elsewhere).
const ROW_MARGIN: f64 = 1e-3;

/// One candidate ray's walk through the grid: every cell whose centre may lie
/// within its 3-sigma cone is visited (a superset; each is tested exactly).
///
/// Slices go along the ray's dominant axis a. In the slice where the ray is
/// at p = o + t d, a cell centre q within angle theta of the ray satisfies
/// |q - p| |d_a| <= |q - o| sin(theta) <= (t + |q - p|) alpha, where alpha =
/// 3 sigma / f_min bounds theta (a pinhole maps angles to at least f_min
/// pixels per radian); so rows lie within alpha t / (|d_a| - alpha) of p.
/// Along each row the cone condition is a quadratic in the cell index: with
/// h the homogeneous pixel of a cell (affine in its indices), A = h_x - u
/// h_z, B = h_y - v h_z, it is A^2 + B^2 <= (3 sigma)^2 h_z^2. Its roots,
/// widened by [`ROW_MARGIN`], bound the cells to test.
struct RayWalk {
    ray: usize,
    o: nalgebra::Point3<f64>,
    d: nalgebra::Vector3<f64>,
    /// Dominant axis (slices), row axis (rows of a slice), cell axis (along a row).
    axis: [usize; 3],
    alpha: f64,
    denom: f64,
    depth: Option<(f64, f64)>,
    depth_per_t: f64,
    /// (A, B, h_z) at cell (0, 0, 0) and per unit step along each axis.
    base: [f64; 3],
    step: [[f64; 3]; 3],
    r2: f64,
    /// The quadratic's leading coefficient along rows, and its inverse;
    /// `None` when rows are too close to the cone's directions to solve
    /// (every cell of such a row is tested).
    qa: Option<(f64, f64)>,
}

impl RayWalk {
    fn new(v: &PreparedView, ray: usize) -> Self {
        let r: &Ray = &v.rays[ray];
        let c = &r.candidate;
        let camera_ray = v.camera.ray(c.u, c.v);
        let (o, d) = (camera_ray.origin, camera_ray.direction.into_inner());
        let k = *v.camera.intrinsics();
        let (reach_px, reach_depth) = v.reach();
        let alpha = reach_px / k.fx.min(k.fy);
        let a = (0..3)
            .max_by(|&i, &j| d[i].abs().total_cmp(&d[j].abs()))
            .expect("three axes");
        // Rows run along the other axis with the smaller memory stride (x
        // before y before z), so a row's cells are contiguous or nearly.
        let (row, b) = match a {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        // The homogeneous pixel is affine in the cell indices; its exact
        // per-axis tables give the affine map (up to rounding).
        let terms = v.axis_terms();
        let to_abz = |h: [f64; 3]| [h[0] - c.u * h[2], h[1] - c.v * h[2], h[2]];
        let mut base = [0.0; 3];
        let mut step = [[0.0; 3]; 3];
        for (axis, t) in terms.iter().enumerate() {
            let (first, last) = (t[0], t[t.len() - 1]);
            let n = (t.len() - 1).max(1) as f64;
            for m in 0..3 {
                base[m] += first[m];
            }
            step[axis] = to_abz([
                (last[0] - first[0]) / n,
                (last[1] - first[1]) / n,
                (last[2] - first[2]) / n,
            ]);
        }
        let base = to_abz(base);
        let r2 = reach_px * reach_px;
        let e = step[row];
        let qa = e[0] * e[0] + e[1] * e[1] - r2 * e[2] * e[2];
        let scale = e[0] * e[0] + e[1] * e[1] + r2 * e[2] * e[2];
        Self {
            ray,
            o,
            d,
            axis: [a, b, row],
            alpha,
            denom: d[a].abs() - alpha,
            depth: c.depth.map(|w| (w, reach_depth)),
            depth_per_t: d.dot(&(v.camera.pose().rotation * nalgebra::Vector3::z())),
            base,
            step,
            r2,
            qa: (qa > 1e-3 * scale).then(|| (qa, 1.0 / qa)),
        }
    }

    /// Walks slice `s` (along this ray's dominant axis): tests every
    /// candidate cell exactly and writes the hits to `sink`.
    #[inline]
    fn slice(&self, grid: &Grid, v: &PreparedView, k_min: usize, s: usize, sink: &mut Sink) {
        let [axis_a, axis_b, axis_c] = self.axis;
        if axis_a == 2 && s < k_min {
            return; // below the table
        }
        let dims = grid.dims();
        let (min, cell) = (grid.min(), grid.cell_size());
        let xa = grid.coordinate(axis_a, s);
        let t = (xa - self.o[axis_a]) / self.d[axis_a];
        if t <= 0.0 {
            return; // behind the camera: no cell there projects near the ray
        }
        let p = self.o + self.d * t;
        let radius = if self.denom > 0.0 {
            self.alpha * t / self.denom + 1e-9
        } else {
            f64::INFINITY
        };
        if let Some((w, reach)) = self.depth {
            let zp = t * self.depth_per_t;
            if zp + radius < w - reach || zp - radius > w + reach {
                return;
            }
        }
        // Clamped first: an infinite radius must not reach the integer casts.
        let lo_b = ((p[axis_b] - radius - min[axis_b]) / cell - 0.5).max(-1.0);
        let hi_b = ((p[axis_b] + radius - min[axis_b]) / cell - 0.5).min(dims[axis_b] as f64);
        let mut first = ceil_f(lo_b).max(0.0) as usize;
        let last = floor_f(hi_b).min(dims[axis_b] as f64 - 1.0);
        if last < 0.0 {
            return;
        }
        let last = last as usize;
        if axis_b == 2 {
            first = first.max(k_min);
        }
        let n_c = dims[axis_c];
        let sf = s as f64;
        let at_slice = [
            self.base[0] + sf * self.step[axis_a][0],
            self.base[1] + sf * self.step[axis_a][1],
            self.base[2] + sf * self.step[axis_a][2],
        ];
        let (gb, gc) = (self.step[axis_b], self.step[axis_c]);
        let terms = v.axis_terms();
        let strides = grid.strides();
        let r = &v.rays[self.ray];
        let mono = r.candidate.depth.is_none();
        for ib in first..=last {
            let (lo, hi) = match self.qa {
                Some((qa, inv_qa)) => {
                    let bf = ib as f64;
                    let ra = at_slice[0] + bf * gb[0];
                    let rb = at_slice[1] + bf * gb[1];
                    let rz = at_slice[2] + bf * gb[2];
                    let half_qb = ra * gc[0] + rb * gc[1] - self.r2 * rz * gc[2];
                    let qc = ra * ra + rb * rb - self.r2 * rz * rz;
                    let disc = half_qb * half_qb - qa * qc;
                    let hw2 = disc * inv_qa * inv_qa;
                    if hw2 < -(ROW_MARGIN * ROW_MARGIN) {
                        continue;
                    }
                    let hw = hw2.max(0.0).sqrt() + ROW_MARGIN;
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
            let mut ijk = [0usize; 3];
            ijk[axis_a] = s;
            ijk[axis_b] = ib;
            ijk[axis_c] = lo;
            let j0 = grid.index(ijk);
            if axis_c == 0 {
                // A row along x: the y and z shares are fixed.
                let (y, z) = (&terms[1][ijk[1]], &terms[2][ijk[2]]);
                let yz = [y[0] + z[0], y[1] + z[1], y[2] + z[2]];
                for (n, x) in terms[0][lo..=hi].iter().enumerate() {
                    let Some((u, pv, depth)) = project_h(x, &yz) else {
                        continue;
                    };
                    visit(v, r, mono, j0 + n, u, pv, depth, sink);
                }
            } else {
                // A row along y (rows never run along z).
                let (x, z) = (&terms[0][ijk[0]], &terms[2][ijk[2]]);
                let stride = strides[1];
                for (n, y) in terms[1][lo..=hi].iter().enumerate() {
                    let yz = [y[0] + z[0], y[1] + z[1], y[2] + z[2]];
                    let Some((u, pv, depth)) = project_h(x, &yz) else {
                        continue;
                    };
                    visit(v, r, mono, j0 + n * stride, u, pv, depth, sink);
                }
            }
        }
    }
}

/// One (cell, ray) test and, on a hit, the write.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn visit(
    v: &PreparedView,
    r: &Ray,
    mono: bool,
    j: usize,
    u: f64,
    pv: f64,
    depth: f64,
    sink: &mut Sink,
) {
    if mono {
        if let Some(s) = v.gauss(r, u, pv) {
            sink.mono(j, s);
        }
    } else {
        match v.spread(r, u, pv, depth) {
            Spread::None => {}
            Spread::Mono(s) => sink.mono(j, s),
            Spread::Stereo(s) => sink.stereo(j, s),
        }
    }
}

/// floor and ceil without libm calls (the baseline x86-64 target has no
/// rounding instruction, and these run for every row of every slice).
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

/// An upper bound on a view's term from its field, by table: the term rises
/// with ln P, so the table holds it at bin edges of ln P, read at the upper edge.
struct TermBound {
    lo: f64,
    step: f64,
    table: Vec<f64>,
    background: f64,
}

const BOUND_BINS: usize = 512;

impl TermBound {
    fn new(v: &PreparedView, cfg: &LocatorConfig, k_floor: f64) -> Self {
        // Reached cells have ln P > ln(threshold) - 4.5 (3 sigma of Eq. 1).
        let lo = cfg.threshold.max(1e-300).ln() - 4.5 - 1.0;
        let step = -lo / BOUND_BINS as f64;
        let at = |ln_p: f64| {
            v.term(
                &Field {
                    ln_mono: ln_p,
                    ..Field::default()
                },
                k_floor,
            )
        };
        Self {
            lo,
            step,
            table: (0..=BOUND_BINS).map(|i| at(lo + step * i as f64)).collect(),
            background: at(f64::NEG_INFINITY),
        }
    }

    /// The table bin read for a finite ln P (monotone in ln P).
    #[inline]
    fn bin(&self, ln_mono: f64) -> f64 {
        ceil_f(((ln_mono - self.lo) / self.step).min(BOUND_BINS as f64))
    }

    #[inline]
    fn bound(&self, f: &Field) -> f64 {
        let mono = if f.ln_mono == f64::NEG_INFINITY {
            self.background
        } else {
            let i = self.bin(f.ln_mono);
            if i < 0.0 {
                self.background.max(self.table[0])
            } else {
                // ln P <= 0, so the last bin is exact at P = 1.
                self.table[(i as usize).min(BOUND_BINS)]
            }
        };
        mono.max(f.ln_stereo)
    }

    /// The largest [`Self::bound`] of any field whose ln P values are at most
    /// `mono` and `stereo` (the table need not be monotone to the last bit).
    fn most(&self, mono: f64, stereo: f64) -> f64 {
        let mut m = self.background;
        if mono > f64::NEG_INFINITY {
            let i = self.bin(mono);
            let upto = if i < 0.0 {
                0
            } else {
                (i as usize).min(BOUND_BINS)
            };
            m = self.table[..=upto].iter().fold(m, |a, &b| a.max(b));
        }
        m.max(stereo)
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

/// The counting algorithm: hypotheses, cells rejected by the
/// correspondence check, and how many cells some ray reaches.
pub(crate) fn locate(
    cfg: &LocatorConfig,
    grid: &Grid,
    views: &[PreparedView],
    scratch: &mut Scratch,
    images: Option<&[GrayView<'_>]>,
) -> (Vec<Hypothesis>, usize, usize) {
    scratch.begin(views);
    let min_z = cfg.table_z.unwrap_or(f64::NEG_INFINITY);
    // Cells with z index below k_min lie below the table.
    let k_min = (0..grid.dims()[2])
        .take_while(|&k| grid.coordinate(2, k) < min_z)
        .count();
    let mut reached = 0usize;
    for (i, v) in views.iter().enumerate() {
        let mut sink = Sink {
            mono: &mut scratch.mono[i],
            stereo: &mut scratch.stereo[i],
            masks: &mut scratch.views,
            touched: &mut scratch.touched[i],
            shared: &mut scratch.shared,
            bit: 1 << i,
            reached: 0,
        };
        let walks: Vec<RayWalk> = (0..v.rays.len()).map(|r| RayWalk::new(v, r)).collect();
        // Slice by slice across all rays sharing a dominant axis, so that the
        // cells being written stay in cache.
        for axis in 0..3 {
            let group: Vec<&RayWalk> = walks.iter().filter(|w| w.axis[0] == axis).collect();
            if group.is_empty() {
                continue;
            }
            for s in 0..grid.dims()[axis] {
                for w in &group {
                    w.slice(grid, v, k_min, s, &mut sink);
                }
            }
        }
        reached += sink.reached;
    }

    // Upper bounds. A cell several views reach is bounded by the sum of
    // their bounds; a cell one view reaches, by that view's bound plus every
    // other view's background, and these are looked at only when some could
    // enter the best m: most lie far below the cells where views meet.
    let k_floor = *grid.dims().iter().min().expect("three axes") as f64;
    let bounds: Vec<TermBound> = views
        .iter()
        .map(|v| TermBound::new(v, cfg, k_floor))
        .collect();
    let all_background: f64 = bounds.iter().map(|b| b.background).sum();
    let single_most: Vec<f64> = views
        .iter()
        .zip(&bounds)
        .map(|(v, b)| {
            let top = |stereo: bool| {
                v.rays
                    .iter()
                    .filter(|r| r.candidate.depth.is_some() == stereo)
                    .map(|r| r.ln_p)
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            all_background - b.background + b.most(top(false), top(true))
        })
        .collect();
    let mut m = 64 * cfg.top_k;
    loop {
        let mut best = Best::new(m);
        for &j in &scratch.shared {
            let sum = (0..views.len())
                .map(|k| bounds[k].bound(&scratch.field(k, j as usize)))
                .sum::<f64>();
            best.offer(sum, j);
        }
        for (i, touched) in scratch.touched.iter().enumerate().take(views.len()) {
            if best.excludes(single_most[i]) {
                best.outside = best.outside.max(single_most[i]);
                continue;
            }
            let background = all_background - bounds[i].background;
            for &j in touched {
                if scratch.views[j as usize] == 1 << i {
                    let f = scratch.field(i, j as usize);
                    best.offer(background + bounds[i].bound(&f), j);
                }
            }
        }
        let best_outside = best.outside;
        let mut cells: Vec<ScoredCell> = best
            .heap
            .into_iter()
            .map(|std::cmp::Reverse(Ranked(_, j))| exact(views, scratch, j as usize))
            .collect();
        let (hypotheses, rejected) = select(cfg, grid, views, &mut cells, images);
        let complete = best_outside == f64::NEG_INFINITY;
        let settled = hypotheses.len() == cfg.top_k
            && hypotheses
                .last()
                .is_some_and(|h| h.log_likelihood > best_outside);
        if complete || settled {
            return (hypotheses, rejected, reached);
        }
        m *= 8;
    }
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

/// Eq. 9 for one cell, summed in view order exactly as the reference does.
fn exact(views: &[PreparedView], scratch: &Scratch, j: usize) -> ScoredCell {
    let mut sum = 0.0;
    for (i, v) in views.iter().enumerate() {
        sum += v.term(&scratch.field(i, j), v.cells_on_ray());
    }
    ScoredCell {
        cell: j,
        log_likelihood: sum,
        views: scratch.views[j],
    }
}
