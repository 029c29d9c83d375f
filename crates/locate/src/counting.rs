//! The counting algorithm of Sec. 3.5: walk each candidate ray (P above the
//! threshold) through the grid, visiting only cells whose centres can be
//! within 3 sigma of it, and keep each view's field there. Then score only
//! what can win: every reached cell gets a cheap upper bound on its Eq. 9
//! sum, and exact sums are computed best-bound first until no unscored cell
//! could enter the top k. Cells are evaluated through the same functions as
//! the reference, so the result is the reference's, bit for bit.

use crate::model::{Field, PreparedView, Ray, Spread};
use crate::{select, GrayView, Grid, Hypothesis, LocatorConfig, ScoredCell};

/// Reusable per-call memory: dense per-view fields over the whole grid
/// (one load per visit), reset after each call only where touched.
pub(crate) struct Scratch {
    cells: usize,
    /// Per view, per cell: the best ln P of a monocular / stereo candidate.
    mono: Vec<Vec<f64>>,
    stereo: Vec<Vec<f64>>,
    /// Per view: cells whose field is set, in touch order.
    touched: Vec<Vec<u32>>,
    /// Per cell: bit set of the views that reach it.
    views: Vec<u32>,
}

impl Scratch {
    pub(crate) fn new(cells: usize) -> Self {
        Self {
            cells,
            mono: Vec::new(),
            stereo: Vec::new(),
            touched: Vec::new(),
            views: vec![0; cells],
        }
    }

    /// Undoes the previous call's writes and makes room for `views` views.
    fn begin(&mut self, views: usize) {
        for i in 0..self.touched.len() {
            for &j in &self.touched[i] {
                let j = j as usize;
                self.mono[i][j] = f64::NEG_INFINITY;
                self.stereo[i][j] = f64::NEG_INFINITY;
                self.views[j] = 0;
            }
            self.touched[i].clear();
        }
        while self.mono.len() < views {
            self.mono.push(vec![f64::NEG_INFINITY; self.cells]);
            self.stereo.push(vec![f64::NEG_INFINITY; self.cells]);
            self.touched.push(Vec::new());
        }
    }

    #[inline]
    fn field(&self, view: usize, cell: usize) -> Field {
        let (ln_mono, ln_stereo) = (self.mono[view][cell], self.stereo[view][cell]);
        Field {
            ln_mono,
            ln_stereo,
            reached: ln_mono > f64::NEG_INFINITY || ln_stereo > f64::NEG_INFINITY,
        }
    }
}

/// One candidate ray's walk through the grid: every cell whose centre may lie
/// within its 3-sigma cone is visited (a superset; the caller tests each
/// exactly).
///
/// Slices go along the ray's dominant axis a. In the slice where the ray is
/// at p = o + t d, a cell centre q within angle theta of the ray satisfies
/// |q - p| |d_a| <= |q - o| sin(theta) <= (t + |q - p|) alpha, where alpha =
/// 3 sigma / f_min bounds theta (a pinhole maps angles to at least f_min
/// pixels per radian); so rows lie within alpha t / (|d_a| - alpha) of p.
/// Along each row the cone condition is a quadratic in the cell index
/// (pixel distance <= 3 sigma, multiplied through by depth squared), whose
/// roots bound the cells to test, with a cell of margin for rounding.
struct RayWalk {
    o: nalgebra::Point3<f64>,
    d: nalgebra::Vector3<f64>,
    to_cam: nalgebra::Matrix3<f64>,
    axis: [usize; 3],
    alpha: f64,
    denom: f64,
    depth: Option<(f64, f64)>,
    depth_per_t: f64,
    /// Row step in camera coordinates, normalised candidate pixel, quadratic's A.
    e: nalgebra::Vector3<f64>,
    un: f64,
    vn: f64,
    fx2: f64,
    fy2: f64,
    r2: f64,
    a1: f64,
    b1: f64,
    qa: f64,
}

impl RayWalk {
    fn new(grid: &Grid, v: &PreparedView, r: &Ray) -> Self {
        let c = &r.candidate;
        let ray = v.camera.ray(c.u, c.v);
        let (o, d) = (ray.origin, ray.direction.into_inner());
        let k = *v.camera.intrinsics();
        let (reach_px, reach_depth) = v.reach();
        let alpha = reach_px / k.fx.min(k.fy);
        let to_cam = v
            .camera
            .pose()
            .rotation
            .inverse()
            .to_rotation_matrix()
            .into_inner();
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
        let mut unit = nalgebra::Vector3::zeros();
        unit[row] = grid.cell_size();
        let e = to_cam * unit;
        let (un, vn) = ((c.u - k.cx) / k.fx, (c.v - k.cy) / k.fy);
        let (fx2, fy2, r2) = (k.fx * k.fx, k.fy * k.fy, reach_px * reach_px);
        let (a1, b1) = (e.x - un * e.z, e.y - vn * e.z);
        Self {
            o,
            d,
            to_cam,
            axis: [a, b, row],
            alpha,
            denom: d[a].abs() - alpha,
            depth: c.depth.map(|w| (w, reach_depth)),
            depth_per_t: d.dot(&(v.camera.pose().rotation * nalgebra::Vector3::z())),
            e,
            un,
            vn,
            fx2,
            fy2,
            r2,
            a1,
            b1,
            qa: fx2 * a1 * a1 + fy2 * b1 * b1 - r2 * e.z * e.z,
        }
    }

    /// The cells of slice `s` (along this ray's dominant axis) to test.
    #[inline]
    fn slice(&self, grid: &Grid, s: usize, mut visit: impl FnMut(usize, &nalgebra::Point3<f64>)) {
        let [axis_a, axis_b, axis_c] = self.axis;
        let dims = grid.dims();
        let (min, cell) = (grid.min(), grid.cell_size());
        let xa = min[axis_a] + (s as f64 + 0.5) * cell;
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
        let first = ceil_f(lo_b).max(0.0);
        let last = floor_f(hi_b).min(dims[axis_b] as f64 - 1.0);
        if first > last {
            return;
        }
        let mut ijk = [0usize; 3];
        ijk[axis_a] = s;
        for ib in first as usize..=last as usize {
            ijk[axis_b] = ib;
            ijk[axis_c] = 0;
            let q0 = self.to_cam * (grid.centre_ijk(ijk) - self.o);
            let (a0, b0) = (q0.x - self.un * q0.z, q0.y - self.vn * q0.z);
            let (lo, hi) = if self.qa > 1e-12 {
                let qb = 2.0
                    * (self.fx2 * a0 * self.a1 + self.fy2 * b0 * self.b1
                        - self.r2 * q0.z * self.e.z);
                let qc = self.fx2 * a0 * a0 + self.fy2 * b0 * b0 - self.r2 * q0.z * q0.z;
                let disc = qb * qb - 4.0 * self.qa * qc;
                if disc < 0.0 {
                    continue;
                }
                let root = disc.sqrt();
                let lo = ((-qb - root) / (2.0 * self.qa)).max(-2.0);
                let hi = ((-qb + root) / (2.0 * self.qa)).min(dims[axis_c] as f64 + 1.0);
                (floor_f(lo) - 1.0, ceil_f(hi) + 1.0)
            } else {
                (0.0, dims[axis_c] as f64)
            };
            let (lo, hi) = (lo.max(0.0), hi.min(dims[axis_c] as f64 - 1.0));
            if lo > hi {
                continue;
            }
            let (lo, hi) = (lo as usize, hi as usize);
            ijk[axis_c] = lo;
            let mut j = grid.index(ijk);
            let stride = grid.strides()[axis_c];
            let mut p = grid.centre_ijk(ijk);
            for ic in lo..=hi {
                p[axis_c] = grid.coordinate(axis_c, ic);
                visit(j, &p);
                j += stride;
            }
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

    #[inline]
    fn bound(&self, f: &Field) -> f64 {
        let mono = if f.ln_mono == f64::NEG_INFINITY {
            self.background
        } else {
            let i = ceil_f(((f.ln_mono - self.lo) / self.step).min(BOUND_BINS as f64));
            if i < 0.0 {
                self.background.max(self.table[0])
            } else {
                // ln P <= 0, so the last bin is exact at P = 1.
                self.table[(i as usize).min(BOUND_BINS)]
            }
        };
        mono.max(f.ln_stereo)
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
    scratch.begin(views.len());
    let min_z = cfg.table_z.unwrap_or(f64::NEG_INFINITY);
    let mut reached = 0usize;
    for (i, v) in views.iter().enumerate() {
        let (mono, stereo) = (&mut scratch.mono[i], &mut scratch.stereo[i]);
        let (touched, masks) = (&mut scratch.touched[i], &mut scratch.views);
        let walks: Vec<RayWalk> = v.rays.iter().map(|r| RayWalk::new(grid, v, r)).collect();
        // Slice by slice across all rays sharing a dominant axis, so that the
        // cells being written stay in cache.
        for axis in 0..3 {
            let group: Vec<usize> = (0..walks.len())
                .filter(|&k| walks[k].axis[0] == axis)
                .collect();
            if group.is_empty() {
                continue;
            }
            for s in 0..grid.dims()[axis] {
                for &k in &group {
                    let r = &v.rays[k];
                    walks[k].slice(grid, s, |j, p| {
                        if p.z < min_z {
                            return;
                        }
                        let Some((u, pv, z)) = v.project(p) else {
                            return;
                        };
                        let (slot, value) = match v.spread(r, u, pv, z) {
                            Spread::None => return,
                            Spread::Mono(x) => (&mut mono[j], x),
                            Spread::Stereo(x) => (&mut stereo[j], x),
                        };
                        if masks[j] & (1 << i) == 0 {
                            if masks[j] == 0 {
                                reached += 1;
                            }
                            masks[j] |= 1 << i;
                            touched.push(j as u32);
                        }
                        if value > *slot {
                            *slot = value;
                        }
                    });
                }
            }
        }
    }

    // Upper bounds, one pass over each view's touched list: a cell reached by
    // one view is bounded by that view's bound plus every other view's
    // background; a cell several views reach is bounded once, by the first.
    let k_floor = *grid.dims().iter().min().expect("three axes") as f64;
    let bounds: Vec<TermBound> = views
        .iter()
        .map(|v| TermBound::new(v, cfg, k_floor))
        .collect();
    let all_background: f64 = bounds.iter().map(|b| b.background).sum();
    let mut m = 64 * cfg.top_k;
    loop {
        // The m best bounds (a bounded min-heap: one comparison for most
        // cells) and the best bound left out.
        let mut best = std::collections::BinaryHeap::with_capacity(m + 1);
        let mut best_outside = f64::NEG_INFINITY;
        let mut offer = |bound: f64, j: u32| {
            if best.len() == m {
                let std::cmp::Reverse(worst) = best.peek().expect("m >= 1");
                if Ranked(bound, j) < *worst {
                    best_outside = best_outside.max(bound);
                    return;
                }
            }
            best.push(std::cmp::Reverse(Ranked(bound, j)));
            if best.len() > m {
                let std::cmp::Reverse(Ranked(out, _)) = best.pop().expect("non-empty");
                best_outside = best_outside.max(out);
            }
        };
        for (i, touched) in scratch.touched.iter().enumerate().take(views.len()) {
            for &j in touched {
                let mask = scratch.views[j as usize];
                if mask == 1 << i {
                    let f = scratch.field(i, j as usize);
                    offer(
                        all_background - bounds[i].background + bounds[i].bound(&f),
                        j,
                    );
                } else if mask.trailing_zeros() as usize == i {
                    let sum = (0..views.len())
                        .map(|k| bounds[k].bound(&scratch.field(k, j as usize)))
                        .sum::<f64>();
                    offer(sum, j);
                }
            }
        }
        let mut cells: Vec<ScoredCell> = best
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
