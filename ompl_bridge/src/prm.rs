//! Safe API over the OMPL half of the bridge.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Once};
use std::time::Duration;

use cxx::UniquePtr;

use crate::ffi;
use crate::kdl::{check_finite, check_limits, BridgeError, JointLimits};

type Check = dyn Fn(&[f64]) -> bool + Send + Sync;

/// The validity closure and what happened when it was called. Shared between
/// the C++ checker (through [`ValidityFn`]) and [`Prm`]'s own checks.
struct Checker {
    f: Box<Check>,
    calls: AtomicU64,
    panics: AtomicU64,
    /// `panics` when the current query began: more than that stops planning.
    panics_before_query: AtomicU64,
    first_panic: Mutex<Option<String>>,
}

impl Checker {
    fn check(&self, state: &[f64]) -> bool {
        self.calls.fetch_add(1, Ordering::Relaxed);
        match catch_unwind(AssertUnwindSafe(|| (self.f)(state))) {
            Ok(valid) => valid,
            Err(payload) => {
                self.panics.fetch_add(1, Ordering::Relaxed);
                let msg = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "non-string panic payload".into());
                let mut first = self.first_panic.lock().unwrap_or_else(|e| e.into_inner());
                first.get_or_insert(msg);
                false
            }
        }
    }
}

/// Opaque handle C++ holds on the Rust validity closure.
pub struct ValidityFn(Arc<Checker>);

pub(crate) fn validity_call(f: &ValidityFn, state: &[f64]) -> bool {
    f.0.check(state)
}

pub(crate) fn validity_panicked(f: &ValidityFn) -> bool {
    f.0.panics.load(Ordering::Relaxed) > f.0.panics_before_query.load(Ordering::Relaxed)
}

pub(crate) fn ompl_log(level: i32, text: &[u8]) {
    // Nothing may unwind into OMPL's console code.
    let _ = catch_unwind(|| {
        let text = String::from_utf8_lossy(text);
        let text = text.trim_end();
        // OMPL's "inform" is per-query chatter: debug here.
        match level {
            3 => tracing::error!(target: "ompl", "{text}"),
            2 => tracing::warn!(target: "ompl", "{text}"),
            1 => tracing::debug!(target: "ompl", "{text}"),
            _ => tracing::trace!(target: "ompl", "{text}"),
        }
    });
}

/// Which OMPL console messages reach `tracing` (target `ompl`). Process-wide.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OmplLogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Off,
}

static LOG_INIT: Once = Once::new();

/// Routes OMPL's console into `tracing` and sets OMPL's own filter. Without a
/// call, the first [`Prm`] installs the route at [`OmplLogLevel::Warn`].
pub fn set_ompl_log_level(level: OmplLogLevel) {
    LOG_INIT.call_once(|| {});
    ffi::set_ompl_log_level(match level {
        OmplLogLevel::Debug => 0,
        OmplLogLevel::Info => 1,
        OmplLogLevel::Warn => 2,
        OmplLogLevel::Error => 3,
        OmplLogLevel::Off => 4,
    });
}

fn ensure_log_route() {
    LOG_INIT.call_once(|| ffi::set_ompl_log_level(2));
}

/// Settings of a [`Prm`].
#[derive(Clone, Debug, PartialEq)]
pub struct PrmOptions {
    /// Motion-check resolution as a fraction of the space's extent (its
    /// diagonal), OMPL's `setLongestValidSegmentFraction`.
    pub resolution: f64,
    /// Seed of every sampler, the planner and the simplifier: the same seed,
    /// bounds, validity and query sequence give the same paths.
    pub rng_seed: u64,
    /// LazyPRM (edges checked only on candidate paths) instead of PRM.
    pub lazy: bool,
    /// Shortcut the raw roadmap path (fixed rounds of OMPL's reduceVertices
    /// and shortcutPath with a seeded RNG).
    pub simplify: bool,
    /// Neighbours a new milestone tries to connect to.
    pub max_neighbors: u32,
    /// PRM roadmap growth step, in milestones, between connectivity checks.
    pub batch: u32,
}

impl Default for PrmOptions {
    fn default() -> Self {
        PrmOptions {
            resolution: 0.01,
            rng_seed: 0,
            lazy: false,
            simplify: true,
            max_neighbors: 10,
            batch: 50,
        }
    }
}

/// A collision-free path from start to goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// Vertices of the (simplified) path, start first and goal last.
    pub waypoints: Vec<Vec<f64>>,
    /// The path interpolated at the motion-check resolution; every state was
    /// re-checked with the validity closure before returning.
    pub states: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Input(#[from] BridgeError),
    #[error("{what}: value {index} = {value} is outside the bounds [{lower}, {upper}]")]
    OutOfBounds {
        what: &'static str,
        index: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("start state is invalid (rejected by the validity check)")]
    StartInvalid,
    #[error("goal state is invalid (rejected by the validity check)")]
    GoalInvalid,
    #[error("no path found within {time_limit:?} ({milestones} milestones in the roadmap)")]
    NoPath {
        time_limit: Duration,
        milestones: usize,
    },
    #[error("the validity check panicked {count} times (counted as invalid); first: {message}")]
    ValidityPanicked { count: u64, message: String },
    #[error("interpolated state {index} of the planned path failed the validity re-check")]
    InvalidPathState { index: usize },
}

/// PRM (or LazyPRM) on a box of `n` dimensions whose roadmap is kept across
/// queries. Validity is a Rust closure; every call is wrapped in
/// `catch_unwind`, so a panic counts as invalid and surfaces as
/// [`PlanError::ValidityPanicked`].
pub struct Prm {
    inner: UniquePtr<ffi::Planner>,
    bounds: Vec<JointLimits>,
    checker: Arc<Checker>,
    options: PrmOptions,
}

impl std::fmt::Debug for Prm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prm")
            .field("bounds", &self.bounds)
            .field("options", &self.options)
            .field("milestones", &self.milestone_count())
            .finish()
    }
}

fn new_checker<F>(f: F) -> Arc<Checker>
where
    F: Fn(&[f64]) -> bool + Send + Sync + 'static,
{
    Arc::new(Checker {
        f: Box::new(f),
        calls: AtomicU64::new(0),
        panics: AtomicU64::new(0),
        panics_before_query: AtomicU64::new(0),
        first_panic: Mutex::new(None),
    })
}

impl Prm {
    pub fn new<F>(
        bounds: &[JointLimits],
        validity: F,
        options: &PrmOptions,
    ) -> Result<Self, PlanError>
    where
        F: Fn(&[f64]) -> bool + Send + Sync + 'static,
    {
        if bounds.is_empty() {
            return Err(BridgeError::InvalidOption(
                "planner bounds need at least one dimension".into(),
            )
            .into());
        }
        check_limits(bounds)?;
        if let Some((i, _)) = bounds.iter().enumerate().find(|(_, b)| b.lower >= b.upper) {
            return Err(BridgeError::InvalidOption(format!(
                "planner bounds of dimension {i} are empty: lower must be below upper"
            ))
            .into());
        }
        if !(options.resolution > 0.0 && options.resolution <= 1.0) {
            return Err(BridgeError::InvalidOption(format!(
                "resolution must be in (0, 1], got {}",
                options.resolution
            ))
            .into());
        }
        if options.max_neighbors == 0 || options.batch == 0 {
            return Err(BridgeError::InvalidOption(
                "max_neighbors and batch must be positive".into(),
            )
            .into());
        }
        ensure_log_route();
        let checker = new_checker(validity);
        let lower: Vec<f64> = bounds.iter().map(|b| b.lower).collect();
        let upper: Vec<f64> = bounds.iter().map(|b| b.upper).collect();
        let config = ffi::PlannerConfig {
            resolution: options.resolution,
            seed: options.rng_seed,
            lazy: options.lazy,
            simplify: options.simplify,
            max_neighbors: options.max_neighbors,
            batch: options.batch,
        };
        let inner = ffi::new_planner(
            &lower,
            &upper,
            Box::new(ValidityFn(checker.clone())),
            &config,
        )
        .map_err(BridgeError::from)?;
        Ok(Prm {
            inner,
            bounds: bounds.to_vec(),
            checker,
            options: options.clone(),
        })
    }

    pub fn dim(&self) -> usize {
        self.bounds.len()
    }

    pub fn options(&self) -> &PrmOptions {
        &self.options
    }

    pub fn milestone_count(&self) -> usize {
        self.inner.milestone_count()
    }

    pub fn edge_count(&self) -> usize {
        self.inner.edge_count()
    }

    /// Calls of the validity closure so far (all threads).
    pub fn validity_calls(&self) -> u64 {
        self.checker.calls.load(Ordering::Relaxed)
    }

    /// Drops the roadmap: the next query behaves as on a new planner.
    pub fn clear(&mut self) {
        self.inner.pin_mut().clear();
    }

    /// Replaces the validity closure (the scene changed) and drops the roadmap.
    pub fn set_validity<F>(&mut self, validity: F)
    where
        F: Fn(&[f64]) -> bool + Send + Sync + 'static,
    {
        self.checker = new_checker(validity);
        self.inner
            .pin_mut()
            .set_validity(Box::new(ValidityFn(self.checker.clone())));
    }

    /// Adds `milestones` roadmap vertices ahead of queries (deterministic:
    /// bounded by count; `time_limit` only stops it early). Returns how many
    /// were added.
    pub fn grow(&mut self, milestones: u32, time_limit: Duration) -> Result<usize, PlanError> {
        let panics = self.begin_query();
        let added = self
            .inner
            .pin_mut()
            .grow(milestones, time_limit.as_secs_f64())
            .map_err(BridgeError::from)?;
        self.panic_error(panics)?;
        Ok(added)
    }

    fn check_state(&self, what: &'static str, q: &[f64]) -> Result<(), PlanError> {
        if q.len() != self.dim() {
            return Err(BridgeError::WrongJointCount {
                what,
                expected: self.dim(),
                got: q.len(),
            }
            .into());
        }
        check_finite(what, q)?;
        for (index, (v, b)) in q.iter().zip(&self.bounds).enumerate() {
            if !b.contains(*v) {
                return Err(PlanError::OutOfBounds {
                    what,
                    index,
                    value: *v,
                    lower: b.lower,
                    upper: b.upper,
                });
            }
        }
        Ok(())
    }

    fn begin_query(&self) -> u64 {
        let panics = self.checker.panics.load(Ordering::Relaxed);
        self.checker
            .panics_before_query
            .store(panics, Ordering::Relaxed);
        panics
    }

    fn panic_error(&self, before: u64) -> Result<(), PlanError> {
        let now = self.checker.panics.load(Ordering::Relaxed);
        if now > before {
            let message = self
                .checker
                .first_panic
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .clone()
                .unwrap_or_default();
            return Err(PlanError::ValidityPanicked {
                count: now - before,
                message,
            });
        }
        Ok(())
    }

    /// Plans from `start` to `goal`, reusing (and extending) the roadmap.
    pub fn solve(
        &mut self,
        start: &[f64],
        goal: &[f64],
        time_limit: Duration,
    ) -> Result<Path, PlanError> {
        self.check_state("start", start)?;
        self.check_state("goal", goal)?;
        let panics = self.begin_query();
        let start_ok = self.checker.check(start);
        self.panic_error(panics)?;
        if !start_ok {
            return Err(PlanError::StartInvalid);
        }
        let goal_ok = self.checker.check(goal);
        self.panic_error(panics)?;
        if !goal_ok {
            return Err(PlanError::GoalInvalid);
        }

        let (mut waypoints, mut dense) = (Vec::new(), Vec::new());
        let status = self
            .inner
            .pin_mut()
            .solve(
                start,
                goal,
                time_limit.as_secs_f64(),
                &mut waypoints,
                &mut dense,
            )
            .map_err(BridgeError::from)?;
        self.panic_error(panics)?;
        match status {
            0 => {}
            1 => return Err(PlanError::StartInvalid),
            2 => return Err(PlanError::GoalInvalid),
            _ => {
                return Err(PlanError::NoPath {
                    time_limit,
                    milestones: self.milestone_count(),
                })
            }
        }
        let n = self.dim();
        let states: Vec<Vec<f64>> = dense.chunks_exact(n).map(<[f64]>::to_vec).collect();
        // The motion validator already checked these; re-checking here is the
        // contract with callers, independent of OMPL's internals.
        for (index, s) in states.iter().enumerate() {
            let inside = s.iter().zip(&self.bounds).all(|(v, b)| b.contains(*v));
            if !inside || !self.checker.check(s) {
                self.panic_error(panics)?;
                return Err(PlanError::InvalidPathState { index });
            }
        }
        Ok(Path {
            waypoints: waypoints.chunks_exact(n).map(<[f64]>::to_vec).collect(),
            states,
        })
    }
}
