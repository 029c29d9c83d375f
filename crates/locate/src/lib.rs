//! The 3-D grasp point from several views (Sec. 3.4, 3.5).
//!
//! Each view is one image's detections (candidates with P(z = 1) after
//! Eq. 1) and its camera. The workspace is a grid G of cells y_j; a view says
//! of a cell what its candidates' rays say ([`model`]): Eq. 4 for a
//! monocular ray over its K cells, Eq. 8 for a stereo candidate at its
//! measured depth. Eq. 9 sums the per-view log terms, and the best cells are
//! the grasp hypotheses.
//!
//! [`Locator::locate`] is the counting algorithm of Sec. 3.5: only rays with
//! P > 0.1 (footnote 7), only cells within 3 sigma of one of them, found as
//! runs of cells without testing each, and fields evaluated only where the
//! views meet and could win ([`counting`]);
//! [`reference::locate`] sums Eq. 9 over every cell and is what the tests
//! hold it to. Both then move each chosen cell's centre to where Eq. 9
//! peaks off the grid (`refine`), so a hypothesis is not limited to the
//! cell size.

mod correspondence;
pub mod counting;
pub mod grid;
pub mod model;
pub mod reference;

pub use correspondence::{CorrespondenceConfig, GrayView};
pub use grid::{Grid, GridSpec};
pub use model::{Candidate, View};

use camera::CameraError;
use model::PreparedView;
use nalgebra::{Point3, Vector3};
use serde::Deserialize;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocateError {
    #[error("locator grid: {reason}")]
    BadGrid { reason: String },
    #[error("locator config: {reason}")]
    BadConfig { reason: String },
    #[error("view {view}: {source}")]
    Camera { view: String, source: CameraError },
    #[error("view {view}: {what}")]
    BadCandidate { view: String, what: String },
    #[error("view {view}: the camera at {position:?} is inside the workspace grid; rays must enter it from outside")]
    CameraInsideGrid { view: String, position: [f64; 3] },
    #[error(
        "triangulation needs two monocular views or one stereo view with candidates above P = {threshold}; \
         usable: [{usable}], without candidates: [{without}]"
    )]
    NotEnoughViews {
        threshold: f64,
        usable: String,
        without: String,
    },
    #[error("at most {max} views can be combined, got {got}")]
    TooManyViews { max: usize, got: usize },
    #[error("no cell of the grid is reached by a candidate ray (are the cameras pointing at the workspace?)")]
    NoCellReached,
    #[error(
        "the best point is reached by the rays of only one view ({view}): the views share no \
         grasp point; check that the cameras see the same object"
    )]
    SingleViewSupport { view: String },
    #[error(
        "the rays supporting the best point meet at {angle_deg:.2} degrees, below the {min_deg} degrees \
         needed to triangulate: the views are (nearly) parallel; move the camera further between views"
    )]
    ParallelRays { angle_deg: f64, min_deg: f64 },
    #[error(
        "the correspondence check (footnote 5) rejected {rejected} point(s) whose image windows \
         disagree between the views, and then: {then}"
    )]
    AfterCorrespondence {
        rejected: usize,
        then: Box<LocateError>,
    },
}

/// The most hypotheses a locator returns. Each is a separate peak after
/// non-maximum suppression and the search keeps 64 candidates per wanted
/// one, so a count from the bus is bounded before anything is allocated.
pub const MAX_TOP_K: usize = 100;

/// Locator parameters; every field has a default, so a config file may give any subset.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocatorConfig {
    pub grid: GridSpec,
    /// Eq. 1's camera-position error, as a standard deviation in pixels.
    pub sigma_px: f64,
    /// Stereo depth error sigma_w of Eq. 6, metres.
    pub sigma_depth: f64,
    /// Rays are used only from candidates with P above this (footnote 7).
    pub threshold: f64,
    /// The prior P(y_j = 1) of Sec. 3.4 as a known table height: no cell
    /// whose centre lies below it can be the grasp point. Metres, base frame.
    pub table_z: Option<f64>,
    /// The prior P(y_j = 1) over heights above `table_z` (Sec. 3.4):
    /// where grasp points lie on a table, learnt from the training objects.
    /// `None` = uniform. Needs `table_z`.
    pub height_prior: Option<HeightPrior>,
    /// How many hypotheses to return (1 to [`MAX_TOP_K`]).
    pub top_k: usize,
    /// Non-maximum suppression: hypotheses are at least this far apart, metres.
    pub nms_distance: f64,
    /// The rays supporting the best point must span at least this angle.
    pub min_triangulation_angle_deg: f64,
    /// The image-window similarity check of footnote 5; `None` = off.
    pub correspondence: Option<CorrespondenceConfig>,
}

impl Default for LocatorConfig {
    fn default() -> Self {
        Self {
            grid: GridSpec::default(),
            sigma_px: 3.0,
            sigma_depth: 0.01,
            threshold: 0.1,
            table_z: None,
            height_prior: None,
            top_k: 5,
            nms_distance: 0.03,
            min_triangulation_angle_deg: 2.0,
            correspondence: None,
        }
    }
}

/// A prior over the grasp point's height above the table: a kernel density
/// of the heights of labelled grasp points in training scenes, with a floor
/// so that no height is ruled out (a tall object's handle, a book on end).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightPrior {
    /// Heights above the table of training grasp points, metres.
    pub heights: Vec<f64>,
    /// Gaussian kernel width, metres.
    pub bandwidth: f64,
    /// Density added everywhere, relative to a kernel's peak.
    pub floor: f64,
}

impl HeightPrior {
    /// From sampled heights, with Silverman's rule-of-thumb bandwidth
    /// (1.06 sigma n^-1/5) and a floor of [`HEIGHT_PRIOR_FLOOR`].
    pub fn from_heights(heights: Vec<f64>) -> Self {
        let n = heights.len().max(1) as f64;
        let mean = heights.iter().sum::<f64>() / n;
        let var = heights.iter().map(|h| (h - mean).powi(2)).sum::<f64>() / n;
        Self {
            bandwidth: (1.06 * var.sqrt() * n.powf(-0.2)).max(1e-4),
            heights,
            floor: HEIGHT_PRIOR_FLOOR,
        }
    }

    /// ln P(y_j = 1) up to a constant, for a cell `height` above the table.
    pub fn log_prior(&self, height: f64) -> f64 {
        let inv = 1.0 / (2.0 * self.bandwidth * self.bandwidth);
        let density = self
            .heights
            .iter()
            .map(|h| (-(height - h).powi(2) * inv).exp())
            .sum::<f64>()
            / self.heights.len().max(1) as f64;
        (density + self.floor).ln()
    }

    fn validate(&self, table_z: Option<f64>) -> Result<(), String> {
        if table_z.is_none() {
            return Err("height_prior is relative to the table: set table_z too".into());
        }
        if self.heights.is_empty() || !self.heights.iter().all(|h| h.is_finite()) {
            return Err(format!(
                "height_prior.heights: expected finite heights, got {} value(s){}",
                self.heights.len(),
                if self.heights.is_empty() {
                    ""
                } else {
                    " with a non-finite one"
                }
            ));
        }
        if !(self.bandwidth.is_finite() && self.bandwidth > 0.0) {
            return Err(format!(
                "height_prior.bandwidth = {}, expected > 0 m",
                self.bandwidth
            ));
        }
        if !(self.floor > 0.0 && self.floor <= 1.0) {
            return Err(format!(
                "height_prior.floor = {}, expected in (0, 1]",
                self.floor
            ));
        }
        Ok(())
    }
}

/// A height no training grasp point came near is this much less likely
/// (relative to a kernel's peak) than the likeliest, never impossible.
pub const HEIGHT_PRIOR_FLOOR: f64 = 1e-3;

impl LocatorConfig {
    pub fn validate(&self) -> Result<(), LocateError> {
        let bad = |reason: String| Err(LocateError::BadConfig { reason });
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if let Some(prior) = &self.height_prior {
            if let Err(reason) = prior.validate(self.table_z) {
                return bad(reason);
            }
        }
        if !positive(self.sigma_px) {
            return bad(format!("sigma_px = {}, expected > 0 pixels", self.sigma_px));
        }
        if !positive(self.sigma_depth) {
            return bad(format!(
                "sigma_depth = {}, expected > 0 m",
                self.sigma_depth
            ));
        }
        if !(0.0..1.0).contains(&self.threshold) {
            return bad(format!(
                "threshold = {}, expected in [0, 1)",
                self.threshold
            ));
        }
        if self.top_k == 0 || self.top_k > MAX_TOP_K {
            return bad(format!("top_k = {}, expected 1 to {MAX_TOP_K}", self.top_k));
        }
        if !(self.nms_distance.is_finite() && self.nms_distance >= 0.0) {
            return bad(format!(
                "nms_distance = {}, expected >= 0 m",
                self.nms_distance
            ));
        }
        if !(self.min_triangulation_angle_deg.is_finite()
            && self.min_triangulation_angle_deg >= 0.0)
        {
            return bad(format!(
                "min_triangulation_angle_deg = {}, expected >= 0",
                self.min_triangulation_angle_deg
            ));
        }
        if let Some(z) = self.table_z {
            if !z.is_finite() {
                return bad(format!("table_z = {z}, expected a finite height"));
            }
        }
        if let Some(c) = &self.correspondence {
            c.validate()?;
        }
        Ok(())
    }
}

/// One 3-D grasp point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    /// The point near the winning cell where Eq. 9 peaks (refined off the
    /// grid from the cell's centre), base frame, metres.
    pub position: Point3<f64>,
    /// The winning cell; `position` may lie up to a few cells from it.
    pub cell: usize,
    /// Eq. 9: the sum over views of log P(y_j = 1 | C_i), plus the log
    /// height prior when one is configured (then a log posterior, up to a
    /// constant).
    pub log_likelihood: f64,
    /// How many views have a candidate ray (or stereo point) reaching the cell.
    pub num_views: usize,
    /// The direction the fingers should close along, as an azimuth in the
    /// base frame's horizontal plane: radians from +x towards +y, in
    /// [0, pi) (the fingers are symmetric). From the views' predicted image
    /// angles (the Appendix's theta), carried onto the plane through
    /// `position`; 0 when no view predicts one there.
    pub wrist_angle: f64,
}

/// A scored cell: Eq. 9's sum and which views reach it (bit i = view i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoredCell {
    pub cell: usize,
    pub log_likelihood: f64,
    pub views: u32,
}

/// What [`Locator::locate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    /// Best first, at least `nms_distance` apart.
    pub hypotheses: Vec<Hypothesis>,
    /// How many cells some candidate ray reaches (all others have no support).
    pub cells_scored: usize,
    /// Hypotheses dropped by the correspondence check, if enabled.
    pub rejected_by_correspondence: usize,
}

/// Most views one call combines (views are a bit set per cell).
pub const MAX_VIEWS: usize = 32;

/// The counting-algorithm locator, keeping its scratch memory between calls.
pub struct Locator {
    cfg: LocatorConfig,
    grid: Grid,
    scratch: counting::Scratch,
}

impl Locator {
    pub fn new(cfg: LocatorConfig) -> Result<Self, LocateError> {
        cfg.validate()?;
        let grid = Grid::new(&cfg.grid)?;
        Ok(Self {
            scratch: counting::Scratch::new(),
            cfg,
            grid,
        })
    }

    pub fn config(&self) -> &LocatorConfig {
        &self.cfg
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The MAP grasp points of Eq. 9 by the counting algorithm. `images`,
    /// if given (one per view, same order), enables the correspondence check.
    pub fn locate(
        &mut self,
        views: &[View],
        images: Option<&[GrayView<'_>]>,
    ) -> Result<Located, LocateError> {
        let prepared = prepare(&self.cfg, &self.grid, views)?;
        let (hypotheses, rejected, reached) =
            counting::locate(&self.cfg, &self.grid, &prepared, &mut self.scratch, images);
        finish(
            &self.cfg, &self.grid, &prepared, hypotheses, rejected, reached,
        )
    }
}

/// Checks the views and keeps each one's rays above the threshold.
pub(crate) fn prepare(
    cfg: &LocatorConfig,
    grid: &Grid,
    views: &[View],
) -> Result<Vec<PreparedView>, LocateError> {
    if views.len() > MAX_VIEWS {
        return Err(LocateError::TooManyViews {
            max: MAX_VIEWS,
            got: views.len(),
        });
    }
    let mut prepared = Vec::with_capacity(views.len());
    for v in views {
        v.validate()?;
        let c = v.camera.centre();
        if grid.contains(&c) {
            return Err(LocateError::CameraInsideGrid {
                view: v.name.clone(),
                position: [c.x, c.y, c.z],
            });
        }
        prepared.push(PreparedView::new(v, cfg, grid));
    }
    let mono = prepared.iter().filter(|p| !p.rays.is_empty()).count();
    let stereo = prepared
        .iter()
        .any(|p| p.rays.iter().any(|r| r.candidate.depth.is_some()));
    if mono < 2 && !stereo {
        let names = |with: bool| {
            views
                .iter()
                .zip(&prepared)
                .filter(|(_, p)| p.rays.is_empty() != with)
                .map(|(v, _)| v.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(LocateError::NotEnoughViews {
            threshold: cfg.threshold,
            usable: names(true),
            without: names(false),
        });
    }
    Ok(prepared)
}

/// Ranking and non-maximum suppression over `cells` (best first, ties by
/// index so both algorithms agree exactly), with the correspondence check.
/// Returns the hypotheses and how many cells the check rejected.
pub(crate) fn select(
    cfg: &LocatorConfig,
    grid: &Grid,
    views: &[PreparedView],
    cells: &mut [ScoredCell],
    images: Option<&[GrayView<'_>]>,
) -> (Vec<Hypothesis>, usize) {
    if let (Some(prior), Some(table_z)) = (&cfg.height_prior, cfg.table_z) {
        // One prior term per layer of the grid; MAP of Eq. 9 times the prior.
        let layers: Vec<f64> = (0..grid.dims()[2])
            .map(|k| prior.log_prior(grid.coordinate(2, k) - table_z))
            .collect();
        for c in cells.iter_mut() {
            c.log_likelihood += layers[grid.ijk(c.cell)[2]];
        }
    }
    cells.sort_unstable_by(|a, b| {
        b.log_likelihood
            .total_cmp(&a.log_likelihood)
            .then(a.cell.cmp(&b.cell))
    });
    let mut hypotheses: Vec<Hypothesis> = Vec::with_capacity(cfg.top_k);
    let mut rejected = 0;
    let nms2 = cfg.nms_distance * cfg.nms_distance;
    let min_z = cfg.table_z.unwrap_or(f64::NEG_INFINITY);
    let near = |points: &[Point3<f64>], p: &Point3<f64>| {
        points.iter().any(|q| (q - p).norm_squared() < nms2)
    };
    // Cell centres taken (suppression is on the grid, so each cell is looked
    // at once), and where refinement led (accepted or rejected): a cell whose
    // refined point joins an earlier one is the same peak, dropped.
    let (mut taken, mut refined): (Vec<Point3<f64>>, Vec<Point3<f64>>) = (Vec::new(), Vec::new());
    for c in cells.iter() {
        if hypotheses.len() == cfg.top_k {
            break;
        }
        let centre = grid.centre(c.cell);
        if near(&taken, &centre) {
            continue;
        }
        taken.push(centre);
        let p = refine(grid, views, centre, min_z);
        if near(&refined, &p) {
            continue;
        }
        refined.push(p);
        // The image check looks at the refined point: that is where the
        // grasp would be attempted.
        if let (Some(check), Some(images)) = (&cfg.correspondence, images) {
            if !check.consistent(views, images, &p, c.views) {
                rejected += 1;
                continue;
            }
        }
        hypotheses.push(Hypothesis {
            position: p,
            cell: c.cell,
            log_likelihood: c.log_likelihood,
            num_views: c.views.count_ones() as usize,
            wrist_angle: closing_azimuth(views, grid.ijk(c.cell), &p),
        });
    }
    (hypotheses, rejected)
}

/// How far [`refine`] may move a hypothesis from its cell centre, in cells.
const REFINE_REACH_CELLS: f64 = 5.0;

/// The point near `centre` (within [`REFINE_REACH_CELLS`], inside the grid,
/// not below `min_z`) where Eq. 9 peaks: Gauss-Newton on each view's
/// dominant ray (its pixel residual over sigma, weighted by how fast the
/// view's term changes), with a line search on the exact sum.
///
/// Why: where the views' rays meet at a narrow angle their intersection is
/// a long ridge, and the cell centre nearest to both rays can lie
/// centimetres along it from where they actually cross. With exact rays
/// this finds the crossing itself.
fn refine(grid: &Grid, views: &[PreparedView], centre: Point3<f64>, min_z: f64) -> Point3<f64> {
    let reach = REFINE_REACH_CELLS * grid.cell_size();
    let (lo, hi) = (grid.min(), grid.max());
    let allowed = |p: &Point3<f64>| {
        (0..3).all(|a| (p[a] - centre[a]).abs() <= reach && p[a] >= lo[a] && p[a] <= hi[a])
            && p.z >= min_z
    };
    // Only the rays that can reach the search region matter; the others
    // give the same (background) term everywhere in it.
    let local: Vec<(&PreparedView, Vec<model::Ray>)> = views
        .iter()
        .map(|v| {
            let rays = match v.project(&centre) {
                Some((u, px_v, depth)) => {
                    let k = v.camera.intrinsics();
                    let near = (depth - 2.0 * reach).max(1e-3);
                    let radius = v.reach().0 + 2.0 * k.fx.max(k.fy) * reach / near;
                    v.rays
                        .iter()
                        .filter(|r| (r.candidate.u - u).hypot(r.candidate.v - px_v) <= radius)
                        .copied()
                        .collect()
                }
                None => Vec::new(),
            };
            (v, rays)
        })
        .collect();
    let score = |p: &Point3<f64>| -> f64 {
        local
            .iter()
            .map(|(v, rays)| {
                let mut f = model::Field::default();
                if let Some((u, px_v, z)) = v.project(p) {
                    for r in rays {
                        f.add(v.spread(r, u, px_v, z));
                    }
                }
                v.term(&f, v.cells_on_ray())
            })
            .sum()
    };
    let mut best = centre;
    let mut best_score = score(&best);
    for _ in 0..30 {
        let (mut normal, mut rhs) = (nalgebra::Matrix3::zeros(), Vector3::zeros());
        for (v, rays) in &local {
            if let Some(lin) = v.linearise(&best, rays) {
                for (residual, gradient) in &lin.rows {
                    normal += gradient * gradient.transpose() * lin.weight;
                    rhs -= gradient * (residual * lin.weight);
                }
            }
        }
        // A little damping: with one supporting view the step along its ray
        // is free, and should then be zero rather than undefined.
        let damping = 1e-9 * normal.trace().max(1e-12);
        let Some(step) = (normal + nalgebra::Matrix3::identity() * damping)
            .cholesky()
            .map(|c| c.solve(&rhs))
        else {
            break;
        };
        let mut t = 1.0;
        let mut accepted = None;
        while t > 1.0 / 64.0 {
            let p = best + step * t;
            if allowed(&p) {
                let s = score(&p);
                if s > best_score {
                    accepted = Some((p, s));
                    break;
                }
            }
            t /= 2.0;
        }
        let Some((p, s)) = accepted else { break };
        let moved = (p - best).norm();
        (best, best_score) = (p, s);
        if moved < 1e-5 {
            break;
        }
    }
    best
}

/// The checks shared by both algorithms once the hypotheses are chosen.
pub(crate) fn finish(
    cfg: &LocatorConfig,
    grid: &Grid,
    views: &[PreparedView],
    hypotheses: Vec<Hypothesis>,
    rejected_by_correspondence: usize,
    cells_scored: usize,
) -> Result<Located, LocateError> {
    let named = |e: LocateError| match rejected_by_correspondence {
        0 => e,
        rejected => LocateError::AfterCorrespondence {
            rejected,
            then: Box::new(e),
        },
    };
    let Some(best) = hypotheses.first() else {
        return Err(named(LocateError::NoCellReached));
    };
    check_triangulation(cfg, views, best, grid.ijk(best.cell)).map_err(named)?;
    Ok(Located {
        hypotheses,
        cells_scored,
        rejected_by_correspondence,
    })
}

/// Where the fingers should close at `point`, found in cell `ijk`: the
/// azimuth in the base frame (see [`Hypothesis::wrist_angle`]). Each view's
/// strongest candidate there predicted an angle in its image (Appendix);
/// carried onto the horizontal plane through the point, the views vote as
/// doubled angles (directions modulo pi), weighted by their support.
fn closing_azimuth(views: &[PreparedView], ijk: [usize; 3], point: &Point3<f64>) -> f64 {
    let mut vote = nalgebra::Vector2::zeros();
    for v in views {
        let Some((u, px_v, z)) = v.project_cell(ijk) else {
            continue;
        };
        let strongest = v
            .rays
            .iter()
            .filter_map(|r| match v.spread(r, u, px_v, z) {
                model::Spread::Mono(s) | model::Spread::Stereo(s) => Some((s, r)),
                model::Spread::None => None,
            })
            .max_by(|a, b| a.0.total_cmp(&b.0));
        let Some((s, r)) = strongest else {
            continue;
        };
        if let Some(azimuth) = v.camera.horizontal_azimuth(point, r.candidate.wrist_angle) {
            vote += nalgebra::Vector2::new((2.0 * azimuth).cos(), (2.0 * azimuth).sin()) * s.exp();
        }
    }
    (vote.y.atan2(vote.x) / 2.0).rem_euclid(std::f64::consts::PI) % std::f64::consts::PI
}

/// Monocular support must come from rays that actually cross: the widest
/// angle between the supporting cameras' lines of sight to the point.
fn check_triangulation(
    cfg: &LocatorConfig,
    views: &[PreparedView],
    best: &Hypothesis,
    ijk: [usize; 3],
) -> Result<(), LocateError> {
    let supporting: Vec<&PreparedView> =
        views.iter().filter(|v| v.field_cell(ijk).reached).collect();
    if supporting
        .iter()
        .any(|v| v.field_cell(ijk).ln_stereo.is_finite())
    {
        return Ok(());
    }
    if supporting.len() < 2 {
        let view = match supporting.first() {
            Some(v) => v.name.clone(),
            None => "none".into(),
        };
        return Err(LocateError::SingleViewSupport { view });
    }
    let dirs: Vec<_> = supporting
        .iter()
        .map(|v| (best.position - v.camera.centre()).normalize())
        .collect();
    let mut widest = 0.0f64;
    for (i, a) in dirs.iter().enumerate() {
        for b in &dirs[i + 1..] {
            widest = widest.max(a.dot(b).clamp(-1.0, 1.0).acos());
        }
    }
    let angle_deg = widest.to_degrees();
    if angle_deg < cfg.min_triangulation_angle_deg {
        return Err(LocateError::ParallelRays {
            angle_deg,
            min_deg: cfg.min_triangulation_angle_deg,
        });
    }
    Ok(())
}
