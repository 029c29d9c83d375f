//! The workspace grid G of Sec. 3.4: a regular 3-D grid over the arm's
//! reachable volume, in the robot base frame.

use crate::LocateError;
use camera::Ray;
use nalgebra::{Point3, Vector3};
use serde::Deserialize;

/// Bounds and cell size of the grid, as read from config.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Lower corner in the base frame, metres.
    pub min: [f64; 3],
    /// Upper corner in the base frame, metres.
    pub max: [f64; 3],
    /// Edge length of a cubic cell, metres.
    pub cell: f64,
}

impl Default for GridSpec {
    /// 1 cm cells over 1 m x 1 m x 0.6 m in front of the base and above the table.
    fn default() -> Self {
        Self {
            min: [0.0, -0.5, 0.0],
            max: [1.0, 0.5, 0.6],
            cell: 0.01,
        }
    }
}

/// A validated grid: cell indices run x fastest, then y, then z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    min: Point3<f64>,
    max: Point3<f64>,
    cell: f64,
    dims: [usize; 3],
}

/// Most cells a grid may have (a 2 m cube at 5 mm): beyond this a config
/// mistake (a cell size in cm, say) would exhaust memory.
pub const MAX_CELLS: usize = 64_000_000;

impl Grid {
    pub fn new(spec: &GridSpec) -> Result<Self, LocateError> {
        let bad = |reason: String| LocateError::BadGrid { reason };
        if !(spec.cell.is_finite() && spec.cell > 0.0) {
            return Err(bad(format!(
                "cell size {} m, expected a positive number",
                spec.cell
            )));
        }
        let mut dims = [0usize; 3];
        for (a, dim) in dims.iter_mut().enumerate() {
            let (lo, hi) = (spec.min[a], spec.max[a]);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(bad(format!(
                    "axis {a}: bounds [{lo}, {hi}], expected finite min < max"
                )));
            }
            *dim = ((hi - lo) / spec.cell).round().max(1.0) as usize;
        }
        let cells = dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
        match cells {
            Some(n) if n <= MAX_CELLS => {}
            _ => {
                return Err(bad(format!(
                    "{dims:?} cells, more than the {MAX_CELLS} allowed"
                )))
            }
        }
        let min = Point3::from(spec.min);
        // Snap the upper corner to a whole number of cells.
        let max = min + Vector3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * spec.cell;
        Ok(Self {
            min,
            max,
            cell: spec.cell,
            dims,
        })
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    pub fn min(&self) -> Point3<f64> {
        self.min
    }

    pub fn max(&self) -> Point3<f64> {
        self.max
    }

    #[inline]
    pub fn index(&self, ijk: [usize; 3]) -> usize {
        ijk[0] + self.dims[0] * (ijk[1] + self.dims[1] * ijk[2])
    }

    #[inline]
    pub fn ijk(&self, index: usize) -> [usize; 3] {
        let (nx, ny) = (self.dims[0], self.dims[1]);
        [index % nx, (index / nx) % ny, index / (nx * ny)]
    }

    #[inline]
    pub fn centre(&self, index: usize) -> Point3<f64> {
        self.centre_ijk(self.ijk(index))
    }

    /// The centre of cell (i, j, k); every caller goes through [`Grid::coordinate`].
    #[inline]
    pub fn centre_ijk(&self, [i, j, k]: [usize; 3]) -> Point3<f64> {
        Point3::new(
            self.coordinate(0, i),
            self.coordinate(1, j),
            self.coordinate(2, k),
        )
    }

    /// The centre coordinate of index `i` along `axis`: the one formula, so
    /// that code building centres piecewise gets bit-identical points.
    #[inline]
    pub fn coordinate(&self, axis: usize, i: usize) -> f64 {
        // Through i64: converting usize to f64 takes several instructions on x86-64.
        self.min[axis] + (i as i64 as f64 + 0.5) * self.cell
    }

    /// Index distance between neighbours along each axis.
    #[inline]
    pub fn strides(&self) -> [usize; 3] {
        [1, self.dims[0], self.dims[0] * self.dims[1]]
    }

    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }

    /// The parameter interval [t_in, t_out] (t >= 0) where `ray` is inside the grid.
    pub fn clip(&self, ray: &Ray) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for a in 0..3 {
            let (o, d) = (ray.origin[a], ray.direction[a]);
            if d.abs() < 1e-15 {
                if o < self.min[a] || o > self.max[a] {
                    return None;
                }
                continue;
            }
            let (mut ta, mut tb) = ((self.min[a] - o) / d, (self.max[a] - o) / d);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
        }
        (t1 > t0).then_some((t0, t1))
    }

    /// K of Eq. 4: how many cells the ray crosses inside the grid, measured
    /// as its chord length in cells, but at least the grid's smallest
    /// dimension: a ray that merely clips a corner of G would otherwise
    /// concentrate its probability on a few cells and outscore every real
    /// intersection. Rays that cross the workspace are unaffected.
    pub fn cells_on_ray(&self, ray: &Ray) -> f64 {
        let floor = *self.dims.iter().min().expect("three axes") as f64;
        self.clip(ray)
            .map_or(floor, |(t0, t1)| ((t1 - t0) / self.cell).max(floor))
    }

    /// The cell index containing `p`, if inside.
    pub fn cell_of(&self, p: &Point3<f64>) -> Option<usize> {
        let mut ijk = [0usize; 3];
        for a in 0..3 {
            let f = (p[a] - self.min[a]) / self.cell;
            if f.is_nan() || f < 0.0 || f >= self.dims[a] as f64 {
                return None;
            }
            ijk[a] = f as usize;
        }
        Some(self.index(ijk))
    }
}
