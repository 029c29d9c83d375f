//! The per-view probability model: Eq. 1's camera-error Gaussian around each
//! detected candidate, Eq. 4 for monocular views and Eq. 8 for stereo depth,
//! and the per-cell log term that Eq. 9 sums. Both the counting algorithm and
//! the reference implementation evaluate cells only through [`View::term`],
//! so they cannot disagree about the model.

use crate::{Grid, LocateError, LocatorConfig};
use camera::PinholeCamera;
use lcmtypes::stair::grasp_candidates_t;
use nalgebra::{Matrix3, Point3, Vector3};

/// One 2-D grasp candidate of a view (from `grasp_candidates_t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Pixel coordinates (see the camera crate for the convention).
    pub u: f64,
    pub v: f64,
    /// P(z = 1) after Eq. 1, in [0, 1].
    pub probability: f64,
    /// Image-plane wrist angle, radians, modulo pi.
    pub wrist_angle: f64,
    /// Stereo depth along the optical axis, metres, if measured (Eq. 8).
    pub depth: Option<f64>,
}

/// One image's detections with the camera that took it.
#[derive(Debug, Clone)]
pub struct View {
    pub name: String,
    pub camera: PinholeCamera,
    pub candidates: Vec<Candidate>,
    /// Probability of a grasp at a pixel no candidate explains: the floor of
    /// the per-view field, so that such cells still get an exact term.
    pub background: f64,
}

impl View {
    /// From the detector's message. Rejects NaN or out-of-range values with
    /// an error naming the view and the candidate.
    pub fn from_lcm(msg: &grasp_candidates_t, background: f64) -> Result<Self, LocateError> {
        let name = format!("{}@{}", msg.camera, msg.image_utime);
        let camera = PinholeCamera::from_lcm(&msg.camera_model, msg.image_width, msg.image_height)
            .map_err(|source| LocateError::Camera {
                view: name.clone(),
                source,
            })?;
        let candidates = msg
            .candidates
            .iter()
            .map(|c| Candidate {
                u: c.u,
                v: c.v,
                probability: c.probability,
                wrist_angle: c.wrist_angle,
                depth: (c.depth.is_finite() && c.depth > 0.0).then_some(c.depth),
            })
            .collect();
        let view = Self {
            name,
            camera,
            candidates,
            background,
        };
        view.validate()?;
        Ok(view)
    }

    pub fn validate(&self) -> Result<(), LocateError> {
        let bad = |what: String| LocateError::BadCandidate {
            view: self.name.clone(),
            what,
        };
        if !(self.background > 0.0 && self.background < 1.0) {
            return Err(bad(format!(
                "background probability {}, expected in (0, 1)",
                self.background
            )));
        }
        for (i, c) in self.candidates.iter().enumerate() {
            if !(c.u.is_finite() && c.v.is_finite()) {
                return Err(bad(format!(
                    "candidate {i} at ({}, {}), expected finite pixels",
                    c.u, c.v
                )));
            }
            if !(0.0..=1.0).contains(&c.probability) {
                return Err(bad(format!(
                    "candidate {i} probability {}, expected in [0, 1]",
                    c.probability
                )));
            }
        }
        Ok(())
    }
}

/// A candidate ray above the threshold, with ln p precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub candidate: Candidate,
    pub ln_p: f64,
}

/// A view prepared for evaluation: candidates above the threshold only
/// (footnote 7), with the constants each term needs.
#[derive(Debug, Clone)]
pub struct PreparedView {
    pub name: String,
    pub camera: PinholeCamera,
    /// Base-to-camera rotation as a matrix, and the camera centre: projecting
    /// every visited cell is the hot loop.
    to_camera: Matrix3<f64>,
    centre: Point3<f64>,
    /// Per grid axis, per index along it: that coordinate's share of the
    /// homogeneous pixel h = K R (p - c) of a cell centre p, so that a cell's
    /// projection is three table reads and six additions ([`Self::project_cell`]).
    axis_terms: [Vec<[f64; 3]>; 3],
    /// The same shares per cell step along each axis (K R times the cell
    /// edge): the affine map the tables sample, up to rounding.
    axis_steps: [[f64; 3]; 3],
    pub rays: Vec<Ray>,
    background: f64,
    k_cells: f64,
    inv_two_sigma2: f64,
    inv_two_sigma_w2: f64,
    max_px2: f64,
    max_depth: f64,
}

impl PreparedView {
    pub fn new(view: &View, cfg: &LocatorConfig, grid: &Grid) -> Self {
        let rays: Vec<Ray> = view
            .candidates
            .iter()
            .filter(|c| c.probability > cfg.threshold)
            .map(|&candidate| Ray {
                candidate,
                ln_p: candidate.probability.ln(),
            })
            .collect();
        let sigma = cfg.sigma_px;
        let sigma_w = cfg.sigma_depth;
        let to_camera = view
            .camera
            .pose()
            .rotation
            .inverse()
            .to_rotation_matrix()
            .into_inner();
        let centre = view.camera.centre();
        let k = view.camera.intrinsics();
        let kr = Matrix3::new(k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0) * to_camera;
        let axis_terms = std::array::from_fn(|a| {
            let col = kr.column(a);
            (0..grid.dims()[a])
                .map(|i| {
                    let x = grid.coordinate(a, i) - centre[a];
                    [col[0] * x, col[1] * x, col[2] * x]
                })
                .collect()
        });
        let axis_steps = std::array::from_fn(|a| {
            let col = kr.column(a);
            [
                col[0] * grid.cell_size(),
                col[1] * grid.cell_size(),
                col[2] * grid.cell_size(),
            ]
        });
        Self {
            name: view.name.clone(),
            to_camera,
            centre,
            axis_terms,
            axis_steps,
            camera: view.camera,
            rays,
            background: view.background,
            k_cells: grid.cells_on_ray(
                &view
                    .camera
                    .ray_through(&nalgebra::center(&grid.min(), &grid.max())),
            ),
            inv_two_sigma2: 1.0 / (2.0 * sigma * sigma),
            inv_two_sigma_w2: 1.0 / (2.0 * sigma_w * sigma_w),
            max_px2: (3.0 * sigma) * (3.0 * sigma),
            max_depth: 3.0 * sigma_w,
        }
    }

    /// The 3-sigma half-widths: pixels, and metres of depth.
    pub fn reach(&self) -> (f64, f64) {
        (self.max_px2.sqrt(), self.max_depth)
    }

    /// 1 / (2 sigma^2) of Eq. 1, per square pixel.
    pub(crate) fn inv_two_sigma2(&self) -> f64 {
        self.inv_two_sigma2
    }

    /// Pixel coordinates and camera depth of a base-frame point, if in front.
    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let c = self.to_camera * (p - self.centre);
        if c.z <= 1e-9 {
            return None;
        }
        let k = self.camera.intrinsics();
        Some((k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy, c.z))
    }

    /// Pixel coordinates and camera depth of the centre of grid cell
    /// (i, j, k), if in front: h = T_x[i] + (T_y[j] + T_z[k]), u = h_x / h_z,
    /// v = h_y / h_z through one reciprocal. This is the one formula both
    /// algorithms use for cells (the counting walk hoists T_y[j] + T_z[k]
    /// out of a row along x), so they agree bit for bit; [`Self::project`]
    /// is the same map for arbitrary points, equal up to rounding.
    #[inline]
    pub fn project_cell(&self, [i, j, k]: [usize; 3]) -> Option<(f64, f64, f64)> {
        let (x, y, z) = (
            &self.axis_terms[0][i],
            &self.axis_terms[1][j],
            &self.axis_terms[2][k],
        );
        project_h(x, &[y[0] + z[0], y[1] + z[1], y[2] + z[2]])
    }

    /// The per-axis tables of [`Self::project_cell`]: cell (i, j, k) projects
    /// by [`project_h`] from `t[0][i]` and `t[1][j] + t[2][k]`.
    #[inline]
    pub(crate) fn axis_terms(&self) -> &[Vec<[f64; 3]>; 3] {
        &self.axis_terms
    }

    /// The homogeneous pixel as an affine map of the cell indices: its value
    /// at cell (0, 0, 0) and its step along each axis (equal to
    /// [`Self::project_cell`]'s h up to rounding).
    pub(crate) fn affine_h(&self) -> ([f64; 3], [[f64; 3]; 3]) {
        let t = &self.axis_terms;
        let base = std::array::from_fn(|m| t[0][0][m] + t[1][0][m] + t[2][0][m]);
        (base, self.axis_steps)
    }

    /// How ray `r` supports a point at pixel (u, v) and camera depth z, in
    /// log space: ln p + ln of the Eq. 1 Gaussian, -d^2 / 2 sigma^2, within
    /// 3 sigma; for a stereo candidate also within 3 sigma_w of the measured
    /// depth (Eq. 6, 8). Log space spares the exponential per visited cell.
    #[inline]
    pub fn spread(&self, r: &Ray, u: f64, v: f64, z: f64) -> Spread {
        let c = &r.candidate;
        let Some(s) = self.gauss(r, u, v) else {
            return Spread::None;
        };
        match c.depth {
            None => Spread::Mono(s),
            Some(w) => {
                let dz = z - w;
                if dz.abs() > self.max_depth {
                    Spread::None
                } else {
                    Spread::Stereo(s - dz * dz * self.inv_two_sigma_w2)
                }
            }
        }
    }

    /// The pixel part of [`Self::spread`]: ln p - d^2 / 2 sigma^2 within 3 sigma.
    #[inline]
    pub fn gauss(&self, r: &Ray, u: f64, v: f64) -> Option<f64> {
        let c = &r.candidate;
        let d2 = (u - c.u) * (u - c.u) + (v - c.v) * (v - c.v);
        if d2 > self.max_px2 {
            return None;
        }
        Some(r.ln_p - d2 * self.inv_two_sigma2)
    }

    /// The view's field at a cell's centre, from every candidate (the reference way).
    pub fn field_cell(&self, ijk: [usize; 3]) -> Field {
        let mut f = Field::default();
        if let Some((u, v, z)) = self.project_cell(ijk) {
            for r in &self.rays {
                f.add(self.spread(r, u, v, z));
            }
        }
        f
    }

    /// The view's field at a point, from every candidate.
    pub fn field(&self, p: &Point3<f64>) -> Field {
        let mut f = Field::default();
        if let Some((u, v, z)) = self.project(p) {
            for r in &self.rays {
                f.add(self.spread(r, u, v, z));
            }
        }
        f
    }

    /// The Eq. 9 log term of a cell with field `f`, whose ray crosses
    /// `k_cells` cells (K of Eq. 4). The background is the floor of the
    /// monocular probability, so cells no ray reaches still get an exact term.
    #[inline]
    pub fn term(&self, f: &Field, k_cells: f64) -> f64 {
        let p4 = f.ln_mono.exp().max(self.background);
        // 1 - (1 - P)^(1/K) without cancellation: -expm1(ln(1 - P) / K).
        let eq4 = (-((-p4).ln_1p() / k_cells).exp_m1()).ln();
        eq4.max(f.ln_stereo)
    }

    /// Eq. 9's term of this view near `p`, linearised for Gauss-Newton:
    /// the ray (or stereo point) that dominates the field at `p`, as scaled
    /// residuals (pixels over sigma, and depth over sigma_w for stereo) with
    /// their Jacobians in the base frame, and the weight d term / d spread
    /// that turns the squared residuals into the term's local change.
    /// `None` where no ray reaches `p` (the term is the flat background).
    pub(crate) fn linearise(&self, p: &Point3<f64>, rays: &[Ray]) -> Option<Linearised> {
        let c = self.to_camera * (p - self.centre);
        if c.z <= 1e-9 {
            return None;
        }
        let k = self.camera.intrinsics();
        let (u, v) = (k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy);
        let mut active: Option<(f64, &Ray, bool)> = None;
        for r in rays {
            let (s, stereo) = match self.spread(r, u, v, c.z) {
                Spread::None => continue,
                Spread::Mono(s) => (s, false),
                Spread::Stereo(s) => (s, true),
            };
            if active.is_none_or(|(best, _, _)| s > best) {
                active = Some((s, r, stereo));
            }
        }
        let (spread, ray, stereo) = active?;
        let weight = if stereo {
            1.0
        } else {
            let p4 = spread.exp();
            if p4 <= self.background {
                return None;
            }
            // d/ds of ln(1 - (1 - e^s)^(1/K)).
            let q = (1.0 - p4).max(1e-300);
            let root = q.powf(1.0 / self.k_cells);
            root / q / self.k_cells * p4 / (1.0 - root)
        };
        let inv_sigma = (2.0 * self.inv_two_sigma2).sqrt();
        let (iz, r) = (1.0 / c.z, &self.to_camera);
        let du = (r.row(0) * k.fx - r.row(2) * (k.fx * c.x * iz)) * iz;
        let dv = (r.row(1) * k.fy - r.row(2) * (k.fy * c.y * iz)) * iz;
        let mut rows = vec![
            (
                (u - ray.candidate.u) * inv_sigma,
                du.transpose() * inv_sigma,
            ),
            (
                (v - ray.candidate.v) * inv_sigma,
                dv.transpose() * inv_sigma,
            ),
        ];
        if let (true, Some(w)) = (stereo, ray.candidate.depth) {
            let inv_sigma_w = (2.0 * self.inv_two_sigma_w2).sqrt();
            rows.push(((c.z - w) * inv_sigma_w, r.row(2).transpose() * inv_sigma_w));
        }
        Some(Linearised { weight, rows })
    }

    /// K of Eq. 4: one value per view, the cells on the ray from the camera
    /// through the grid's centre. Per-ray K would vary only with where the
    /// grid's boundary cuts each ray, which says nothing about grasps but
    /// pulls the maximum of Eq. 9 towards the grid's edges (seen on rendered
    /// scenes: the best cell slid along the rays' crossing to the floor).
    #[inline]
    pub fn cells_on_ray(&self) -> f64 {
        self.k_cells
    }
}

/// [`PreparedView::project_cell`] from a cell's x share and the sum of its
/// y and z shares.
#[inline]
pub(crate) fn project_h(x: &[f64; 3], yz: &[f64; 3]) -> Option<(f64, f64, f64)> {
    let hz = x[2] + yz[2];
    if hz <= 1e-9 {
        return None;
    }
    let r = 1.0 / hz;
    Some(((x[0] + yz[0]) * r, (x[1] + yz[1]) * r, hz))
}

/// One candidate's support for one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spread {
    None,
    /// A monocular ray: ln P(z_i(u, v) = 1), to go through Eq. 4.
    Mono(f64),
    /// A stereo point: ln P(z_i(u, v, w) = 1), used directly (Eq. 8).
    Stereo(f64),
}

/// The best support a view gives a point, over its candidates, in log space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Field {
    pub ln_mono: f64,
    pub ln_stereo: f64,
    /// Some candidate's ray (or stereo point) reaches the point.
    pub reached: bool,
}

impl Default for Field {
    fn default() -> Self {
        Self {
            ln_mono: f64::NEG_INFINITY,
            ln_stereo: f64::NEG_INFINITY,
            reached: false,
        }
    }
}

impl Field {
    #[inline]
    pub fn add(&mut self, s: Spread) {
        match s {
            Spread::None => {}
            Spread::Mono(p) => {
                self.reached = true;
                self.ln_mono = self.ln_mono.max(p);
            }
            Spread::Stereo(p) => {
                self.reached = true;
                self.ln_stereo = self.ln_stereo.max(p);
            }
        }
    }
}

/// One view's term near a point, linearised ([`PreparedView::linearise`]).
#[derive(Debug, Clone)]
pub(crate) struct Linearised {
    pub weight: f64,
    /// (scaled residual, its gradient with respect to the point).
    pub rows: Vec<(f64, Vector3<f64>)>,
}
