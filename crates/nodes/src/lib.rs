//! The stack's processes as library loops (DESIGN.md: "library first").
//! Each node is a function over an [`lcm::Lcm`] that tests drive in-process
//! over `memq://` and the `stair node ...` commands run over udpm.
//!
//! - [`detector`]: `image_t` in, `grasp_candidates_t` out (Sec. 3.3,
//!   Eq. 1-2), with the image's camera model copied through so that the
//!   locator needs no other message.
//! - [`executive`]: serves `pick_request_t`: views, locate, plan, grasp,
//!   lift, hold check, `pick_result_t` (Sec. 6), every wait with a timeout
//!   naming the process that did not answer.
//! - [`locator`]: `grasp_candidates_t` + `locate_request_t` in,
//!   `grasp_hypotheses_t` out (Sec. 3.4-3.5, Eq. 9, counting algorithm).
//! - [`planner`]: `plan_request_t` in, `plan_result_t` out (Sec. 5).

pub mod detector;
pub mod executive;
pub mod locator;
pub mod planner;

pub use self::planner::{plan_request, run_planner, PlannerNodeConfig, PlannerStats, Planners};
pub use detector::{
    detect_image, run_detector, DetectorNodeConfig, DetectorStats, ImageError, NodeError,
};
pub use locator::{
    locate_request, robot_grid, run_locator, LocateRequestError, LocatorNodeConfig, LocatorStats,
};
