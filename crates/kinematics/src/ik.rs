//! Inverse kinematics for grasps: put the grasp centre at a point with the
//! hand approaching along a direction, and (when given) the fingers closing
//! along an axis. A 5-dof arm cannot reach arbitrary 6-D poses (Sec. 5,
//! footnote 9), so the approach and the closing axis are targets a solution
//! must meet within tolerance, and everything else is left free.
//!
//! Damped least squares on the geometric Jacobian, projected onto the joint
//! limits after every step, with seeded random restarts. The WAM's full 6-D
//! IK with KDL's LMA solver lives in `ompl_bridge`; this one serves both arms
//! without C++ and is what the simulator's scripted grasps use.

use nalgebra::{Matrix3, Matrix6, Point3, Rotation3, Unit, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use crate::{KinematicsError, Robot};

/// Where the hand should be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspTarget {
    /// Grasp centre in the base frame.
    pub position: Point3<f64>,
    /// Direction the hand moves in to grasp (the tool's z axis).
    pub approach: Unit<Vector3<f64>>,
    /// Axis the fingers close along; its sign does not matter (the fingers
    /// are symmetric). `None` leaves the rotation about the approach free.
    pub closing: Option<Unit<Vector3<f64>>>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Allowed grasp-centre error, metres.
    pub position_tolerance: f64,
    /// Allowed approach (and closing) direction error, radians.
    pub angle_tolerance: f64,
    /// Iterations per start.
    pub max_iterations: usize,
    /// Random starts after the caller's seed configuration.
    pub restarts: usize,
    /// Seeds the random starts: the same seed gives the same solution.
    pub rng_seed: u64,
    /// Levenberg damping of the least-squares step.
    pub damping: f64,
    /// Weight of the direction error against the position error (metres
    /// per radian); below 1 the solver gives up orientation first when it
    /// cannot have both, as when lifting with a 5-dof arm.
    pub orientation_weight: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            position_tolerance: 1e-4,
            angle_tolerance: 1e-3,
            max_iterations: 150,
            restarts: 30,
            rng_seed: 0,
            damping: 0.02,
            orientation_weight: 1.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub position_error: f64,
    pub approach_error: f64,
    /// Angle between the fingers' closing axis and the requested one
    /// (0 when none was requested).
    pub closing_error: f64,
    /// Starts used (1 = the caller's seed converged).
    pub starts: usize,
}

#[derive(Debug, Error, PartialEq)]
pub enum IkError {
    #[error("grasp target: {what} is not finite")]
    NotFinite { what: &'static str },
    #[error("{robot}: no joint configuration within limits reaches the grasp after {starts} starts; best: position off by {position_error:.4} m, approach off by {approach_error:.4} rad")]
    Unreachable {
        robot: String,
        starts: usize,
        position_error: f64,
        approach_error: f64,
    },
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

struct Residual {
    error: Vector6<f64>,
    position: f64,
    approach: f64,
    closing: f64,
}

fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

fn residual(robot: &Robot, target: &GraspTarget, q: &[f64]) -> Result<Residual, KinematicsError> {
    let tool = robot.tool_pose(q)?;
    let p = tool.translation.vector;
    let z = tool.rotation * Vector3::z();
    let ep = target.position.coords - p;
    let approach = angle_between(&z, &target.approach);
    let (er, closing) = match target.closing {
        None => (z.cross(&target.approach), 0.0),
        Some(c) => {
            let closing_axis = Vector3::from(robot.config().gripper.closing_axis);
            let have = tool.rotation * closing_axis;
            // The fingers are symmetric: aim for whichever sign is nearer.
            let want = if have.dot(&c) < 0.0 {
                -c.into_inner()
            } else {
                c.into_inner()
            };
            // Orthonormal target frame with z = approach and the closing axis
            // made perpendicular to it.
            let want_perp = want - target.approach.into_inner() * want.dot(&target.approach);
            let closing = angle_between(&have, &want_perp);
            let target_rot = tool_rotation(&target.approach, &want_perp, &closing_axis);
            let err = (target_rot * tool.rotation.inverse()).scaled_axis();
            (err, closing)
        }
    };
    let mut error = Vector6::zeros();
    error.fixed_rows_mut::<3>(0).copy_from(&ep);
    error.fixed_rows_mut::<3>(3).copy_from(&er);
    Ok(Residual {
        error,
        position: ep.norm(),
        approach,
        closing,
    })
}

/// The tool rotation whose z axis is `approach` and which maps the tool's
/// `closing_axis` (in the tool frame, perpendicular to z) onto `closing`
/// made perpendicular to the approach (any direction across it if
/// `closing` runs along it). Built from the two orthonormal frames
/// directly: nalgebra's iterative `from_matrix` starts at the identity and
/// stays there for a half turn, which is what every downward hand is (with
/// the fingers closing along the tool's own closing axis it returned a hand
/// pointing up).
pub fn tool_rotation(
    approach: &Unit<Vector3<f64>>,
    closing: &Vector3<f64>,
    closing_axis: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    let world = frame_with(approach, closing);
    let tool = frame_with(&Vector3::z_axis(), closing_axis);
    UnitQuaternion::from_rotation_matrix(&(world * tool.inverse()))
}

/// The right-handed frame with columns (c, z x c, z): z the given axis, c
/// `towards` made perpendicular to it.
fn frame_with(z: &Unit<Vector3<f64>>, towards: &Vector3<f64>) -> Rotation3<f64> {
    let z = z.into_inner();
    let c = (towards - z * towards.dot(&z))
        .try_normalize(1e-9)
        .or_else(|| z.cross(&Vector3::x()).try_normalize(1e-9))
        .unwrap_or_else(|| z.cross(&Vector3::y()).normalize());
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[c, z.cross(&c), z]))
}

impl Robot {
    /// Solves for a configuration within limits that reaches `target`,
    /// starting from `seed` and then from seeded random configurations.
    pub fn ik(
        &self,
        target: &GraspTarget,
        seed: &[f64],
        options: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        if !target.position.coords.iter().all(|c| c.is_finite()) {
            return Err(IkError::NotFinite { what: "position" });
        }
        if !target.approach.iter().all(|c| c.is_finite()) {
            return Err(IkError::NotFinite { what: "approach" });
        }
        if let Some(c) = target.closing {
            if !c.iter().all(|c| c.is_finite()) {
                return Err(IkError::NotFinite {
                    what: "closing axis",
                });
            }
        }
        self.check_shape(seed)?;
        let lower = self.lower_limits();
        let upper = self.upper_limits();
        let mut rng = ChaCha8Rng::seed_from_u64(options.rng_seed);
        let mut best: Option<(f64, f64)> = None;
        let total = options.restarts + 1;
        for start in 0..total {
            let mut q: Vec<f64> = if start == 0 {
                seed.iter()
                    .zip(lower.iter().zip(&upper))
                    .map(|(&v, (&lo, &hi))| v.clamp(lo, hi))
                    .collect()
            } else {
                lower
                    .iter()
                    .zip(&upper)
                    .map(|(&lo, &hi)| rng.gen_range(lo..=hi))
                    .collect()
            };
            for _ in 0..options.max_iterations {
                let r = residual(self, target, &q)?;
                if r.position <= options.position_tolerance
                    && r.approach <= options.angle_tolerance
                    && r.closing <= options.angle_tolerance
                {
                    return Ok(IkSolution {
                        q,
                        position_error: r.position,
                        approach_error: r.approach,
                        closing_error: r.closing,
                        starts: start + 1,
                    });
                }
                let mut j = self.jacobian(&q)?;
                let mut error = r.error;
                let w = options.orientation_weight;
                for row in 3..6 {
                    j.row_mut(row).scale_mut(w);
                    error[row] *= w;
                }
                let jjt = &j * j.transpose() + Matrix6::identity() * options.damping.powi(2);
                let Some(chol) = jjt.cholesky() else { break };
                let mut dq = j.transpose() * chol.solve(&error);
                // Long steps overshoot in the nonlinear regime.
                let norm = dq.norm();
                if norm > 0.5 {
                    dq *= 0.5 / norm;
                }
                for (i, qi) in q.iter_mut().enumerate() {
                    *qi = (*qi + dq[i]).clamp(lower[i], upper[i]);
                }
                if norm < 1e-12 {
                    break;
                }
            }
            let r = residual(self, target, &q)?;
            if r.position <= options.position_tolerance
                && r.approach <= options.angle_tolerance
                && r.closing <= options.angle_tolerance
            {
                return Ok(IkSolution {
                    q,
                    position_error: r.position,
                    approach_error: r.approach,
                    closing_error: r.closing,
                    starts: start + 1,
                });
            }
            let score = (r.position, r.approach);
            if best.is_none_or(|b| score.0 + 0.1 * score.1 < b.0 + 0.1 * b.1) {
                best = Some(score);
            }
        }
        let (position_error, approach_error) = best.unwrap_or((f64::INFINITY, f64::INFINITY));
        Err(IkError::Unreachable {
            robot: self.name().to_string(),
            starts: total,
            position_error,
            approach_error,
        })
    }
}
