//! Time parameterisation: a joint-space path becomes a trajectory that
//! respects every joint's velocity and acceleration limit.
//!
//! Each segment between path waypoints is a synchronised rest-to-rest
//! trapezoid: all joints follow one normalised profile s(t) in [0, 1], whose
//! peak speed and acceleration are the largest every joint can follow. The
//! arm stops at waypoints, which after shortcutting are few; in exchange the
//! limits hold exactly and the executed path is the planned one (no corner
//! cutting into obstacles).

use kinematics::Robot;
use lcmtypes::stair::{joint_trajectory_t, trajectory_point_t};

use crate::PlanError;

/// One sample of a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPoint {
    pub time: f64,
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub joint_names: Vec<String>,
    pub points: Vec<TrajectoryPoint>,
}

/// The normalised profile of one segment: peak speed `v` and acceleration
/// `a` of s(t), and its duration.
#[derive(Debug, Clone, Copy)]
struct Profile {
    v: f64,
    a: f64,
    duration: f64,
    /// Time spent accelerating (and, symmetrically, decelerating).
    ramp: f64,
}

impl Profile {
    fn new(v: f64, a: f64) -> Self {
        if v * v / a >= 1.0 {
            // Triangular: never reaches v.
            let ramp = (1.0 / a).sqrt();
            Self {
                v: a * ramp,
                a,
                duration: 2.0 * ramp,
                ramp,
            }
        } else {
            let ramp = v / a;
            Self {
                v,
                a,
                duration: 1.0 / v + ramp,
                ramp,
            }
        }
    }

    /// s and ds/dt at time t.
    fn at(&self, t: f64) -> (f64, f64) {
        let t = t.clamp(0.0, self.duration);
        if t < self.ramp {
            (0.5 * self.a * t * t, self.a * t)
        } else if t > self.duration - self.ramp {
            let r = self.duration - t;
            (1.0 - 0.5 * self.a * r * r, self.a * r)
        } else {
            let s_ramp = 0.5 * self.a * self.ramp * self.ramp;
            (s_ramp + self.v * (t - self.ramp), self.v)
        }
    }
}

impl Trajectory {
    /// Times a path of joint configurations (the first is where the arm is)
    /// with samples every `sample_dt` seconds. `speed_scale` in (0, 1]
    /// slows everything down uniformly.
    pub fn from_path(
        robot: &Robot,
        path: &[Vec<f64>],
        sample_dt: f64,
        speed_scale: f64,
    ) -> Result<Self, PlanError> {
        if path.is_empty() {
            return Err(PlanError::BadInput(
                "a trajectory needs at least one waypoint".into(),
            ));
        }
        if !(sample_dt > 0.0 && sample_dt.is_finite()) {
            return Err(PlanError::BadInput(format!(
                "sample_dt {sample_dt}, expected a positive number of seconds"
            )));
        }
        if !(speed_scale > 0.0 && speed_scale <= 1.0) {
            return Err(PlanError::BadInput(format!(
                "speed_scale {speed_scale}, expected a number in (0, 1]"
            )));
        }
        for q in path {
            robot.check_limits(q)?;
        }
        let joints = &robot.config().joints;
        let n = robot.dof();
        let mut points = vec![TrajectoryPoint {
            time: 0.0,
            positions: path[0].clone(),
            velocities: vec![0.0; n],
        }];
        let mut t0 = 0.0;
        for pair in path.windows(2) {
            let (from, to) = (&pair[0], &pair[1]);
            let delta: Vec<f64> = to.iter().zip(from).map(|(b, a)| b - a).collect();
            let mut v = f64::INFINITY;
            let mut a = f64::INFINITY;
            for (d, j) in delta.iter().zip(joints) {
                if d.abs() > 0.0 {
                    v = v.min(speed_scale * j.max_velocity / d.abs());
                    a = a.min(speed_scale * j.max_acceleration / d.abs());
                }
            }
            if !v.is_finite() {
                continue; // a repeated waypoint
            }
            let profile = Profile::new(v, a);
            let steps = (profile.duration / sample_dt).ceil().max(1.0) as usize;
            for k in 1..=steps {
                let t = profile.duration * k as f64 / steps as f64;
                let (s, sd) = profile.at(t);
                let (s, sd) = if k == steps { (1.0, 0.0) } else { (s, sd) };
                points.push(TrajectoryPoint {
                    time: t0 + t,
                    positions: from.iter().zip(&delta).map(|(a, d)| a + s * d).collect(),
                    velocities: delta.iter().map(|d| sd * d).collect(),
                });
            }
            t0 += profile.duration;
        }
        Ok(Self {
            joint_names: robot.joint_names(),
            points,
        })
    }

    /// Times a dense, smooth path (a Cartesian line solved step by step)
    /// as one motion without stops: a single trapezoidal profile over its
    /// joint-space arc length, slowed until every sampled velocity and
    /// acceleration (finite difference between samples) is within limits.
    pub fn from_polyline(
        robot: &Robot,
        path: &[Vec<f64>],
        sample_dt: f64,
        speed_scale: f64,
    ) -> Result<Self, PlanError> {
        if path.len() < 3 {
            return Self::from_path(robot, path, sample_dt, speed_scale);
        }
        // Validates the arguments and the waypoints.
        Self::from_path(robot, &path[..1], sample_dt, speed_scale)?;
        for q in path {
            robot.check_limits(q)?;
        }
        let joints = &robot.config().joints;
        let n = robot.dof();
        let lengths: Vec<f64> = path
            .windows(2)
            .map(|w| {
                w[1].iter()
                    .zip(&w[0])
                    .map(|(b, a)| (b - a).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let total: f64 = lengths.iter().sum();
        if total == 0.0 {
            return Self::from_path(robot, &path[..1], sample_dt, speed_scale);
        }
        // Largest |dq_j/ds| over the segments bounds how fast s may move.
        let mut slope = vec![0.0f64; n];
        for (w, len) in path.windows(2).zip(&lengths) {
            if *len > 0.0 {
                for j in 0..n {
                    slope[j] = slope[j].max((w[1][j] - w[0][j]).abs() / len);
                }
            }
        }
        let mut v = f64::INFINITY;
        let mut a = f64::INFINITY;
        for (sl, j) in slope.iter().zip(joints) {
            if *sl > 0.0 {
                v = v.min(speed_scale * j.max_velocity / sl);
                a = a.min(speed_scale * j.max_acceleration / sl);
            }
        }
        let at = |s: f64| -> (Vec<f64>, Vec<f64>) {
            let mut acc = 0.0;
            for (k, len) in lengths.iter().enumerate() {
                if s <= acc + len || k + 1 == lengths.len() {
                    let f = if *len > 0.0 {
                        ((s - acc) / len).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (p0, p1) = (&path[k], &path[k + 1]);
                    let q = p0.iter().zip(p1).map(|(a, b)| a + f * (b - a)).collect();
                    let dir = p0
                        .iter()
                        .zip(p1)
                        .map(|(a, b)| if *len > 0.0 { (b - a) / len } else { 0.0 })
                        .collect();
                    return (q, dir);
                }
                acc += len;
            }
            unreachable!("the loop returns on the last segment")
        };
        // Corners between segments turn the velocity abruptly; slow down
        // until the sampled accelerations are within limits.
        for _ in 0..30 {
            // Profile over s in [0, total]: the normalised one scaled.
            let profile = Profile::new(v / total, a / total);
            let steps = (profile.duration / sample_dt).ceil().max(1.0) as usize;
            let mut points = Vec::with_capacity(steps + 1);
            for k in 0..=steps {
                let t = profile.duration * k as f64 / steps as f64;
                let (s, sd) = profile.at(t);
                let (s, sd) = if k == steps { (1.0, 0.0) } else { (s, sd) };
                let (q, dir) = at(s * total);
                points.push(TrajectoryPoint {
                    time: t,
                    positions: if k == steps {
                        path[path.len() - 1].clone()
                    } else {
                        q
                    },
                    velocities: dir.iter().map(|d| d * sd * total).collect(),
                });
            }
            let mut worst: f64 = 0.0;
            for w in points.windows(2) {
                let dt = w[1].time - w[0].time;
                for (j, cfg) in joints.iter().enumerate() {
                    worst = worst.max(
                        (w[1].velocities[j] - w[0].velocities[j]).abs() / dt / cfg.max_acceleration,
                    );
                    worst = worst.max(w[1].velocities[j].abs() / cfg.max_velocity);
                }
            }
            if worst <= 1.0 {
                return Ok(Self {
                    joint_names: robot.joint_names(),
                    points,
                });
            }
            v /= worst * 1.05;
            a /= worst * 1.05;
        }
        // Smoothness could not be reached: stop at every waypoint instead.
        Self::from_path(robot, path, sample_dt, speed_scale)
    }

    pub fn duration(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time)
    }

    pub fn final_positions(&self) -> &[f64] {
        &self
            .points
            .last()
            .expect("a trajectory has a point")
            .positions
    }

    /// Appends `other`, which must start where this one ends.
    pub fn then(mut self, other: &Trajectory) -> Self {
        let t0 = self.duration();
        for p in other.points.iter().skip(1) {
            self.points.push(TrajectoryPoint {
                time: t0 + p.time,
                ..p.clone()
            });
        }
        self
    }

    /// The wire form the arm driver executes.
    pub fn to_lcm(&self, robot: &str, plan_id: i64, utime: i64) -> joint_trajectory_t {
        joint_trajectory_t {
            utime,
            plan_id,
            robot: robot.to_string(),
            num_joints: self.joint_names.len() as i32,
            joint_names: self.joint_names.clone(),
            num_points: self.points.len() as i32,
            points: self
                .points
                .iter()
                .map(|p| trajectory_point_t {
                    time_from_start: p.time,
                    num_joints: p.positions.len() as i32,
                    positions: p.positions.clone(),
                    velocities: p.velocities.clone(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_reaches_one_with_zero_speed_and_respects_its_peaks() {
        for (v, a) in [(0.5, 2.0), (10.0, 1.0), (1.0, 1.0)] {
            let p = Profile::new(v, a);
            let (s_end, sd_end) = p.at(p.duration);
            assert!(
                (s_end - 1.0).abs() < 1e-12 && sd_end.abs() < 1e-12,
                "{v} {a}"
            );
            let mut prev = p.at(0.0);
            let dt = p.duration / 1000.0;
            for k in 1..=1000 {
                let cur = p.at(dt * k as f64);
                assert!(cur.1 <= v + 1e-12);
                assert!(((cur.1 - prev.1) / dt).abs() <= a * (1.0 + 1e-6) + 1e-9);
                assert!(cur.0 >= prev.0 - 1e-15);
                prev = cur;
            }
        }
    }
}
