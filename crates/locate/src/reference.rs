//! The plain implementation: Eq. 9 summed over every cell of the grid, each
//! view's field computed from all its candidates. Slow (the paper's "over
//! 110 seconds"), obviously right, and what the counting algorithm is tested
//! against.

use crate::model::PreparedView;
use crate::{
    finish, prepare, select, GrayView, Grid, LocateError, Located, LocatorConfig, ScoredCell, View,
};

/// Every cell some view's rays reach, with its Eq. 9 sum.
pub fn score_all(cfg: &LocatorConfig, grid: &Grid, views: &[PreparedView]) -> Vec<ScoredCell> {
    let min_z = cfg.table_z.unwrap_or(f64::NEG_INFINITY);
    let mut out = Vec::new();
    for j in 0..grid.len() {
        let ijk = grid.ijk(j);
        if grid.coordinate(2, ijk[2]) < min_z {
            continue;
        }
        let mut sum = 0.0;
        let mut mask = 0u32;
        for (i, v) in views.iter().enumerate() {
            let f = v.field_cell(ijk);
            if f.reached {
                mask |= 1 << i;
            }
            sum += v.term(&f, v.cells_on_ray());
        }
        if mask != 0 {
            out.push(ScoredCell {
                cell: j,
                log_likelihood: sum,
                views: mask,
            });
        }
    }
    out
}

/// [`crate::Locator::locate`] without the counting algorithm.
pub fn locate(
    cfg: &LocatorConfig,
    views: &[View],
    images: Option<&[GrayView<'_>]>,
) -> Result<Located, LocateError> {
    cfg.validate()?;
    let grid = Grid::new(&cfg.grid)?;
    let prepared = prepare(cfg, &grid, views)?;
    let mut cells = score_all(cfg, &grid, &prepared);
    let (hypotheses, rejected) = select(cfg, &grid, &prepared, &mut cells, images);
    finish(cfg, &grid, &prepared, hypotheses, rejected, cells.len())
}
