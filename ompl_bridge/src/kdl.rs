//! Safe API over the KDL half of the bridge.

use std::time::{Duration, Instant};

use cxx::UniquePtr;
use nalgebra::{Isometry3, Matrix3, Matrix6xX, Rotation3, Translation3, UnitQuaternion, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::ffi;

/// One standard Denavit-Hartenberg row of a revolute joint:
/// `T_i = Rz(theta_i + theta_offset) * Tz(d) * Tx(a) * Rx(alpha)` (metres, radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    pub a: f64,
    pub alpha: f64,
    pub d: f64,
    pub theta_offset: f64,
}

/// Closed joint interval `[lower, upper]` (radians). Also used for planner bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
}

impl JointLimits {
    pub fn contains(&self, v: f64) -> bool {
        v >= self.lower && v <= self.upper
    }
}

/// Invalid inputs to the kinematics (and the planner's bounds).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BridgeError {
    #[error("a chain needs at least one joint")]
    EmptyChain,
    #[error("{what}: expected {expected} values (one per joint), got {got}")]
    WrongJointCount {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{what}: value {index} is not finite ({value})")]
    NotFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("joint {joint}: lower limit {lower} is above upper limit {upper}")]
    LowerAboveUpper {
        joint: usize,
        lower: f64,
        upper: f64,
    },
    #[error("{0}")]
    InvalidOption(String),
    #[error("C++: {0}")]
    Cpp(String),
}

impl From<cxx::Exception> for BridgeError {
    fn from(e: cxx::Exception) -> Self {
        BridgeError::Cpp(e.what().to_string())
    }
}

/// Settings of [`KdlChain::ik`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Bound on the weighted pose error norm (metres / radians), the LMA's `eps`.
    pub tolerance: f64,
    /// Wall-clock budget for all attempts; the first attempt always runs.
    pub time_budget: Duration,
    /// Seed of the restart sequence: same seed and inputs, same solution.
    pub rng_seed: u64,
    /// Task-space weights (vx, vy, vz, wx, wy, wz) in the world frame; a zero
    /// lets a chain with fewer than 6 dof ignore that component.
    pub weights: [f64; 6],
    /// LMA iterations per attempt before restarting from a random configuration.
    pub max_iterations: u32,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tolerance: 1e-5,
            time_budget: Duration::from_millis(5),
            rng_seed: 0,
            weights: [1.0; 6],
            max_iterations: 100,
        }
    }
}

/// A configuration reaching the target within tolerance and within limits.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    /// LMA iterations over all attempts.
    pub iterations: u32,
    /// Attempts after the first (from random configurations).
    pub restarts: u32,
    /// Weighted pose error norm of `q`.
    pub residual: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error(transparent)]
    Input(#[from] BridgeError),
    #[error(
        "IK failed within {budget:?} ({attempts} attempts, {limit_rejections} converged outside the joint limits): best residual {best_residual:e} > tolerance {tolerance:e}"
    )]
    Failed {
        best_residual: f64,
        tolerance: f64,
        attempts: u32,
        limit_rejections: u32,
        budget: Duration,
    },
}

/// A serial chain of revolute DH joints between an optional fixed base
/// transform (world <- first joint frame) and tool transform (last frame <- tool).
pub struct KdlChain {
    inner: UniquePtr<ffi::KdlChain>,
    rows: Vec<DhRow>,
    limits: Vec<JointLimits>,
    base: Isometry3<f64>,
    tool: Isometry3<f64>,
}

impl std::fmt::Debug for KdlChain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdlChain")
            .field("rows", &self.rows)
            .field("limits", &self.limits)
            .field("base", &self.base)
            .field("tool", &self.tool)
            .finish()
    }
}

pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), BridgeError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(BridgeError::NotFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

pub(crate) fn check_limits(limits: &[JointLimits]) -> Result<(), BridgeError> {
    for (joint, l) in limits.iter().enumerate() {
        check_finite("limits", &[l.lower, l.upper])?;
        if l.lower > l.upper {
            return Err(BridgeError::LowerAboveUpper {
                joint,
                lower: l.lower,
                upper: l.upper,
            });
        }
    }
    Ok(())
}

fn to_row_major(t: &Isometry3<f64>) -> [f64; 16] {
    let h = t.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[4 * r + c] = h[(r, c)];
        }
    }
    out
}

fn from_row_major(m: &[f64; 16]) -> Isometry3<f64> {
    let rot = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    Isometry3::from_parts(
        Translation3::new(m[3], m[7], m[11]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot)),
    )
}

/// Moves each joint by a multiple of 2*pi into its limits when one exists
/// (LMA does not know the limits and may return an equivalent angle outside).
fn wrap_into_limits(q: &mut [f64], limits: &[JointLimits]) -> bool {
    use std::f64::consts::TAU;
    for (v, l) in q.iter_mut().zip(limits) {
        if l.contains(*v) {
            continue;
        }
        let shifted = *v + ((l.lower - *v) / TAU).ceil() * TAU;
        if !l.contains(shifted) {
            return false;
        }
        *v = shifted;
    }
    true
}

/// Whether KDL's LMA will use its own Eigen SVD code in this process (see
/// the README: libompl exports an incompatible copy; `KdlChain::new` fails
/// with [`BridgeError::Cpp`] rather than letting LMA abort later).
pub fn kdl_link_order_ok() -> bool {
    ffi::kdl_svd_binds_to_kdl()
}

impl KdlChain {
    /// Builds the chain; `limits` has one entry per row.
    pub fn new(
        rows: &[DhRow],
        limits: &[JointLimits],
        base: Option<Isometry3<f64>>,
        tool: Option<Isometry3<f64>>,
    ) -> Result<Self, BridgeError> {
        if rows.is_empty() {
            return Err(BridgeError::EmptyChain);
        }
        if limits.len() != rows.len() {
            return Err(BridgeError::WrongJointCount {
                what: "limits",
                expected: rows.len(),
                got: limits.len(),
            });
        }
        let dh: Vec<f64> = rows
            .iter()
            .flat_map(|r| [r.a, r.alpha, r.d, r.theta_offset])
            .collect();
        check_finite("DH table", &dh)?;
        check_limits(limits)?;
        let base = base.unwrap_or_else(Isometry3::identity);
        let tool = tool.unwrap_or_else(Isometry3::identity);
        let (b, t) = (to_row_major(&base), to_row_major(&tool));
        check_finite("base transform", &b)?;
        check_finite("tool transform", &t)?;
        let inner = ffi::new_kdl_chain(&dh, &b, &t)?;
        debug_assert_eq!(inner.joint_count(), rows.len());
        Ok(KdlChain {
            inner,
            rows: rows.to_vec(),
            limits: limits.to_vec(),
            base,
            tool,
        })
    }

    pub fn dof(&self) -> usize {
        self.rows.len()
    }

    pub fn rows(&self) -> &[DhRow] {
        &self.rows
    }

    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    pub fn base(&self) -> &Isometry3<f64> {
        &self.base
    }

    pub fn tool(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// Whether every joint value lies within its limits.
    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.len() == self.dof() && q.iter().zip(&self.limits).all(|(v, l)| l.contains(*v))
    }

    fn check_q(&self, what: &'static str, q: &[f64]) -> Result<(), BridgeError> {
        if q.len() != self.dof() {
            return Err(BridgeError::WrongJointCount {
                what,
                expected: self.dof(),
                got: q.len(),
            });
        }
        check_finite(what, q)
    }

    /// Tool pose in the world frame.
    pub fn fk(&self, q: &[f64]) -> Result<Isometry3<f64>, BridgeError> {
        self.check_q("q", q)?;
        let mut m = [0.0; 16];
        self.inner.fk(q, &mut m)?;
        Ok(from_row_major(&m))
    }

    /// 6 x n geometric Jacobian of the tool point: rows 0-2 linear, 3-5
    /// angular velocity, both in the world frame.
    pub fn jacobian(&self, q: &[f64]) -> Result<Matrix6xX<f64>, BridgeError> {
        self.check_q("q", q)?;
        let n = self.dof();
        let mut buf = vec![0.0; 6 * n];
        self.inner.jacobian(q, &mut buf)?;
        Ok(Matrix6xX::from_row_slice(&buf))
    }

    /// Weighted pose error norm between the pose at `q` and `target`, the
    /// quantity LMA drives below its `eps`.
    pub fn residual(
        &self,
        q: &[f64],
        target: &Isometry3<f64>,
        weights: &[f64; 6],
    ) -> Result<f64, BridgeError> {
        Ok(weighted_error(&self.fk(q)?, target, weights))
    }

    /// Inverse kinematics with `ChainIkSolverPos_LMA`: the first attempt
    /// starts at `seed`, later ones at uniform random in-limit configurations
    /// drawn from `opts.rng_seed`, until a result within tolerance and (after
    /// 2*pi wrapping) within limits is found or the time budget is spent.
    pub fn ik(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        opts: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        let started = Instant::now();
        self.check_q("seed", seed)?;
        let target_m = to_row_major(target);
        check_finite("target", &target_m)?;
        if !(opts.tolerance > 0.0 && opts.tolerance.is_finite()) {
            return Err(BridgeError::InvalidOption(format!(
                "IK tolerance must be positive, got {}",
                opts.tolerance
            ))
            .into());
        }
        check_finite("weights", &opts.weights)?;
        if opts.weights.iter().any(|w| *w < 0.0) || opts.weights.iter().all(|w| *w == 0.0) {
            return Err(BridgeError::InvalidOption(format!(
                "IK weights must be non-negative and not all zero, got {:?}",
                opts.weights
            ))
            .into());
        }
        if opts.max_iterations == 0 {
            return Err(
                BridgeError::InvalidOption("max_iterations must be positive".into()).into(),
            );
        }
        let max_iter = i32::try_from(opts.max_iterations).unwrap_or(i32::MAX);
        let mut solver = ffi::new_lma_solver(&self.inner, &opts.weights, opts.tolerance, max_iter)
            .map_err(BridgeError::from)?;

        let mut rng = ChaCha8Rng::seed_from_u64(opts.rng_seed);
        let mut q_init = seed.to_vec();
        let mut q = vec![0.0; self.dof()];
        let (mut attempts, mut iterations, mut limit_rejections) = (0u32, 0u32, 0u32);
        let mut best = f64::INFINITY;
        loop {
            attempts += 1;
            // The return code is advisory: acceptance is decided on our own
            // residual, which is the same weighted norm LMA uses.
            solver
                .pin_mut()
                .solve(&q_init, &target_m, &mut q)
                .map_err(BridgeError::from)?;
            iterations += u32::try_from(solver.last_iterations().max(0)).unwrap_or(0);
            if q.iter().all(|v| v.is_finite()) {
                let res = self.residual(&q, target, &opts.weights)?;
                if res <= opts.tolerance {
                    if wrap_into_limits(&mut q, &self.limits) {
                        return Ok(IkSolution {
                            q,
                            iterations,
                            restarts: attempts - 1,
                            residual: res,
                        });
                    }
                    limit_rejections += 1;
                }
                best = best.min(res);
            }
            if started.elapsed() >= opts.time_budget {
                break;
            }
            for (v, l) in q_init.iter_mut().zip(&self.limits) {
                *v = if l.upper > l.lower {
                    rng.gen_range(l.lower..=l.upper)
                } else {
                    l.lower
                };
            }
        }
        tracing::debug!(attempts, best, "IK failed within budget");
        Err(IkError::Failed {
            best_residual: best,
            tolerance: opts.tolerance,
            attempts,
            limit_rejections,
            budget: opts.time_budget,
        })
    }
}

/// KDL's `diff(current, target)` weighted: translation error and the
/// rotation vector of `R_target * R_current^T`, both in the world frame.
fn weighted_error(current: &Isometry3<f64>, target: &Isometry3<f64>, w: &[f64; 6]) -> f64 {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
    e.component_mul(&Vector6::from_column_slice(w)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_uses_two_pi_shifts_only_when_they_land_inside() {
        let limits = [
            JointLimits {
                lower: -1.0,
                upper: 1.0,
            },
            JointLimits {
                lower: -4.55,
                upper: 1.25,
            },
        ];
        let mut q = [2.0 * std::f64::consts::PI + 0.5, 2.0];
        assert!(wrap_into_limits(&mut q, &limits));
        assert!((q[0] - 0.5).abs() < 1e-12);
        assert!((q[1] - (2.0 - std::f64::consts::TAU)).abs() < 1e-12);
        let mut q = [2.0, 0.0];
        assert!(!wrap_into_limits(&mut q, &limits));
    }

    #[test]
    fn row_major_round_trip() {
        let t = Isometry3::new(
            nalgebra::Vector3::new(0.1, -0.2, 0.3),
            nalgebra::Vector3::new(0.4, 0.5, -0.6),
        );
        let back = from_row_major(&to_row_major(&t));
        assert!((back.to_homogeneous() - t.to_homogeneous()).abs().max() < 1e-14);
    }
}
