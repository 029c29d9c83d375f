//! The per-view probability model: Eq. 1's camera-error Gaussian around each
//! detected candidate, Eq. 4 for monocular views and Eq. 8 for stereo depth,
//! and the per-cell log term that Eq. 9 sums. Both the counting algorithm and
//! the reference implementation evaluate cells only through [`View::term`],
//! so they cannot disagree about the model.

use crate::{Grid, LocateError, LocatorConfig};
use camera::PinholeCamera;
use lcmtypes::stair::grasp_candidates_t;
use nalgebra::{Matrix3, Point3};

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
        Self {
            name: view.name.clone(),
            to_camera: view
                .camera
                .pose()
                .rotation
                .inverse()
                .to_rotation_matrix()
                .into_inner(),
            centre: view.camera.centre(),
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

    /// How ray `r` supports a point at pixel (u, v) and camera depth z, in
    /// log space: ln p + ln of the Eq. 1 Gaussian, -d^2 / 2 sigma^2, within
    /// 3 sigma; for a stereo candidate also within 3 sigma_w of the measured
    /// depth (Eq. 6, 8). Log space spares the exponential per visited cell.
    #[inline]
    pub fn spread(&self, r: &Ray, u: f64, v: f64, z: f64) -> Spread {
        let c = &r.candidate;
        let d2 = (u - c.u) * (u - c.u) + (v - c.v) * (v - c.v);
        if d2 > self.max_px2 {
            return Spread::None;
        }
        let s = r.ln_p - d2 * self.inv_two_sigma2;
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

    /// The view's field at a point, from every candidate (the reference way).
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
