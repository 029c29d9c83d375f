//! cxx bridge to Debian's OMPL 1.5 (PRM / LazyPRM planning) and Orocos KDL 1.5
//! (kinematic chains from standard DH tables: FK, Jacobian, LMA inverse
//! kinematics with seeded random restarts).
//!
//! The raw contract is the single [`ffi`] module; [`KdlChain`] and [`Prm`] are
//! the safe API on top, with plain types (no robot config crate here).

mod kdl;
mod prm;

pub use kdl::{
    kdl_link_order_ok, BridgeError, DhRow, IkError, IkOptions, IkSolution, JointLimits, KdlChain,
};
pub use prm::{set_ompl_log_level, OmplLogLevel, Path, PlanError, Prm, PrmOptions};

use prm::{ompl_log, validity_call, validity_panicked, ValidityFn};

#[cxx::bridge(namespace = "ompl_bridge")]
mod ffi {
    /// Planner settings passed to C++ once, at construction.
    struct PlannerConfig {
        /// Motion-check resolution as a fraction of the space's extent.
        resolution: f64,
        seed: u64,
        lazy: bool,
        simplify: bool,
        max_neighbors: u32,
        /// Milestones added per roadmap growth step (PRM only).
        batch: u32,
    }

    extern "Rust" {
        /// Wrapped validity closure (Send + Sync; OMPL may call it from any thread).
        type ValidityFn;
        /// Never unwinds: a panic in the closure counts as invalid and is recorded.
        fn validity_call(f: &ValidityFn, state: &[f64]) -> bool;
        /// Whether the closure has panicked since it was installed: planning stops.
        fn validity_panicked(f: &ValidityFn) -> bool;
        /// OMPL console line (level 0 debug .. 3 error) forwarded to tracing.
        fn ompl_log(level: i32, text: &[u8]);
    }

    unsafe extern "C++" {
        include!("ompl-bridge/include/kdl_bridge.h");
        include!("ompl-bridge/include/ompl_bridge.h");

        type KdlChain;
        fn new_kdl_chain(dh: &[f64], base: &[f64], tool: &[f64]) -> Result<UniquePtr<KdlChain>>;
        fn joint_count(self: &KdlChain) -> usize;
        fn fk(self: &KdlChain, q: &[f64], pose: &mut [f64]) -> Result<()>;
        fn jacobian(self: &KdlChain, q: &[f64], jac: &mut [f64]) -> Result<()>;

        fn kdl_svd_binds_to_kdl() -> bool;

        type LmaSolver;
        fn new_lma_solver(
            chain: &KdlChain,
            weights: &[f64],
            eps: f64,
            max_iter: i32,
        ) -> Result<UniquePtr<LmaSolver>>;
        fn solve(
            self: Pin<&mut LmaSolver>,
            seed: &[f64],
            target: &[f64],
            q_out: &mut [f64],
        ) -> Result<i32>;
        fn last_iterations(self: &LmaSolver) -> i32;

        type Planner;
        fn new_planner(
            lower: &[f64],
            upper: &[f64],
            validity: Box<ValidityFn>,
            config: &PlannerConfig,
        ) -> Result<UniquePtr<Planner>>;
        fn solve(
            self: Pin<&mut Planner>,
            start: &[f64],
            goal: &[f64],
            time_limit: f64,
            waypoints: &mut Vec<f64>,
            dense: &mut Vec<f64>,
        ) -> Result<i32>;
        fn grow(self: Pin<&mut Planner>, milestones: u32, time_limit: f64) -> Result<usize>;
        fn clear(self: Pin<&mut Planner>);
        fn set_validity(self: Pin<&mut Planner>, validity: Box<ValidityFn>);
        fn milestone_count(self: &Planner) -> usize;
        fn edge_count(self: &Planner) -> usize;

        fn set_ompl_log_level(level: i32);
    }
}

// SAFETY: every C++ method on KdlChain is const and builds its KDL solver per
// call, so the chain is immutable after construction and may be shared. (KDL's
// only mutable cache, in Joint::pose, serves RotAxis joints; ours are RotZ
// and fixed.)
unsafe impl Send for ffi::KdlChain {}
unsafe impl Sync for ffi::KdlChain {}
// SAFETY: an OMPL planner owns all its state and is only driven through
// `&mut Prm`, so moving it to another thread is fine (it is not Sync).
unsafe impl Send for ffi::Planner {}
