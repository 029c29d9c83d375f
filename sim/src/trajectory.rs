//! Checking and interpolating `joint_trajectory_t` the way an arm driver
//! does: refuse anything the arm could not follow (wrong joints, NaN,
//! times not increasing, positions or velocities past the limits), then
//! follow cubic Hermite segments through the waypoints.

use kinematics::Robot;
use lcmtypes::stair::joint_trajectory_t;

/// A trajectory accepted for execution, in the robot's joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub plan_id: i64,
    pub times: Vec<f64>,
    /// positions[k][i]: waypoint k, joint i (config order).
    pub positions: Vec<Vec<f64>>,
    pub velocities: Vec<Vec<f64>>,
}

/// How far the first waypoint may be from where the arm is, radians: a
/// trajectory must start where the arm is, not jump there.
pub const START_TOLERANCE: f64 = 0.1;
/// Rounding allowance on velocity limits (planners write limits exactly).
const VELOCITY_SLACK: f64 = 1e-6;

impl Trajectory {
    /// Checks `msg` against the robot and the arm's current position `q`.
    /// The error names the joint and point and the limit broken.
    pub fn from_message(
        msg: &joint_trajectory_t,
        robot: &Robot,
        q: &[f64],
    ) -> Result<Trajectory, String> {
        let cfg = robot.config();
        if msg.robot != cfg.name {
            return Err(format!(
                "trajectory is for robot {:?}, this is {:?}",
                msg.robot, cfg.name
            ));
        }
        let names = robot.joint_names();
        if msg.num_joints as usize != names.len() || msg.joint_names.len() != names.len() {
            return Err(format!(
                "trajectory has {} joints, {} has {} ({})",
                msg.joint_names.len(),
                cfg.name,
                names.len(),
                names.join(", ")
            ));
        }
        // index in the message of each config joint
        let mut order = Vec::with_capacity(names.len());
        for n in &names {
            match msg.joint_names.iter().position(|m| m == n) {
                Some(k) => order.push(k),
                None => {
                    return Err(format!(
                        "trajectory does not name joint {n:?} (it names {})",
                        msg.joint_names.join(", ")
                    ))
                }
            }
        }
        if msg.points.is_empty() {
            return Err("trajectory has no points".into());
        }
        let mut t = Trajectory {
            plan_id: msg.plan_id,
            times: Vec::new(),
            positions: Vec::new(),
            velocities: Vec::new(),
        };
        for (k, p) in msg.points.iter().enumerate() {
            let time = p.time_from_start;
            if !time.is_finite() {
                return Err(format!("point {k}: time_from_start is {time}"));
            }
            if k == 0 && time != 0.0 {
                return Err(format!("point 0: time_from_start is {time} s, expected 0"));
            }
            if let Some(&prev) = t.times.last() {
                if time <= prev {
                    return Err(format!(
                        "point {k}: time_from_start {time} s is not after point {}'s {prev} s",
                        k - 1
                    ));
                }
            }
            if p.positions.len() != names.len() || p.velocities.len() != names.len() {
                return Err(format!(
                    "point {k}: {} positions and {} velocities, expected {}",
                    p.positions.len(),
                    p.velocities.len(),
                    names.len()
                ));
            }
            let mut pos = Vec::with_capacity(names.len());
            let mut vel = Vec::with_capacity(names.len());
            for (i, (j, &m)) in cfg.joints.iter().zip(&order).enumerate() {
                let (x, v) = (p.positions[m], p.velocities[m]);
                if !x.is_finite() || !v.is_finite() {
                    return Err(format!(
                        "point {k}: joint {} position {x} velocity {v}, expected finite numbers",
                        j.name
                    ));
                }
                if x < j.lower || x > j.upper {
                    return Err(format!(
                        "point {k}: joint {} position {x:.4} rad is outside its limits {:.4} .. {:.4}",
                        j.name, j.lower, j.upper
                    ));
                }
                if v.abs() > j.max_velocity * (1.0 + VELOCITY_SLACK) {
                    return Err(format!(
                        "point {k}: joint {} velocity {v:.4} rad/s exceeds its limit {:.4} rad/s",
                        j.name, j.max_velocity
                    ));
                }
                if let (Some(&t0), Some(prev)) = (t.times.last(), t.positions.last()) {
                    let mean = (x - prev[i]) / (time - t0);
                    if mean.abs() > j.max_velocity * (1.0 + VELOCITY_SLACK) {
                        return Err(format!(
                            "points {}..{k}: joint {} moves at {mean:.4} rad/s on average, over its limit {:.4} rad/s",
                            k - 1,
                            j.name,
                            j.max_velocity
                        ));
                    }
                }
                if k == 0 && (x - q[i]).abs() > START_TOLERANCE {
                    return Err(format!(
                        "point 0: joint {} starts at {x:.4} rad but the arm is at {:.4} rad (more than {START_TOLERANCE} rad away)",
                        j.name, q[i]
                    ));
                }
                pos.push(x);
                vel.push(v);
            }
            t.times.push(time);
            t.positions.push(pos);
            t.velocities.push(vel);
        }
        Ok(t)
    }

    pub fn duration(&self) -> f64 {
        *self.times.last().unwrap_or(&0.0)
    }

    /// Position and velocity of every joint at `time` from the start
    /// (held at the last point afterwards).
    pub fn sample(&self, time: f64) -> (Vec<f64>, Vec<f64>) {
        kinematics::motion::hermite_sample(&self.times, &self.positions, &self.velocities, time)
    }
}

/// A trajectory message from `from` to `to` in `duration` seconds with
/// zero end velocities (`points` >= 2 waypoints on a smooth-step profile),
/// as a planner would publish it. For scripted moves and tests.
pub fn straight_line(
    robot: &Robot,
    plan_id: i64,
    utime: i64,
    from: &[f64],
    to: &[f64],
    duration: f64,
    points: usize,
) -> joint_trajectory_t {
    let points = points.max(2);
    let names = robot.joint_names();
    let pts = (0..points)
        .map(|k| {
            let s = k as f64 / (points - 1) as f64;
            // smoothstep: 3s² - 2s³, derivative 6s(1-s)/duration
            let f = 3.0 * s * s - 2.0 * s * s * s;
            let df = 6.0 * s * (1.0 - s) / duration;
            lcmtypes::stair::trajectory_point_t {
                time_from_start: s * duration,
                num_joints: names.len() as i32,
                positions: from.iter().zip(to).map(|(a, b)| a + (b - a) * f).collect(),
                velocities: from.iter().zip(to).map(|(a, b)| (b - a) * df).collect(),
            }
        })
        .collect::<Vec<_>>();
    joint_trajectory_t {
        utime,
        plan_id,
        robot: robot.name().to_string(),
        num_joints: names.len() as i32,
        joint_names: names,
        num_points: pts.len() as i32,
        points: pts,
    }
}

/// The shortest duration for a smooth-step move from `from` to `to` that
/// keeps every joint within 90 % of its velocity and acceleration limits.
pub fn min_duration(robot: &Robot, from: &[f64], to: &[f64]) -> f64 {
    robot
        .config()
        .joints
        .iter()
        .zip(from.iter().zip(to))
        .map(|(j, (a, b))| {
            let d = (b - a).abs();
            // smoothstep peaks at 1.5 d / T in velocity, 6 d / T² in acceleration
            let tv = 1.5 * d / (0.9 * j.max_velocity);
            let ta = (6.0 * d / (0.9 * j.max_acceleration)).sqrt();
            tv.max(ta)
        })
        .fold(0.2, f64::max)
}
