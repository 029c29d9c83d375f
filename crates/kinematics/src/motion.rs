//! How a joint trajectory moves between its waypoints: cubic Hermite
//! segments through each point's position and velocity. The simulator's arm
//! follows exactly this, and the executive uses it to know where the arm is
//! commanded to be at a moment (to notice contact on a guarded approach).

/// Position and velocity of every joint `time` seconds from the start of a
/// trajectory with waypoints at `times` (increasing, first at 0), holding
/// the last point afterwards. `positions[k][i]` and `velocities[k][i]` are
/// waypoint k's values for joint i. Empty input gives empty output.
pub fn hermite_sample(
    times: &[f64],
    positions: &[Vec<f64>],
    velocities: &[Vec<f64>],
    time: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = times.len().min(positions.len()).min(velocities.len());
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    if time >= times[n - 1] || n == 1 {
        let last = &positions[n - 1];
        return (last.clone(), vec![0.0; last.len()]);
    }
    let time = time.max(0.0);
    let k = times[..n].partition_point(|&t| t <= time).clamp(1, n - 1) - 1;
    let (t0, t1) = (times[k], times[k + 1]);
    let h = t1 - t0;
    let s = (time - t0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let (h00, h10, h01, h11) = (
        2.0 * s3 - 3.0 * s2 + 1.0,
        s3 - 2.0 * s2 + s,
        -2.0 * s3 + 3.0 * s2,
        s3 - s2,
    );
    let (d00, d10, d01, d11) = (
        (6.0 * s2 - 6.0 * s) / h,
        3.0 * s2 - 4.0 * s + 1.0,
        (-6.0 * s2 + 6.0 * s) / h,
        3.0 * s2 - 2.0 * s,
    );
    let (p0, p1) = (&positions[k], &positions[k + 1]);
    let (v0, v1) = (&velocities[k], &velocities[k + 1]);
    let pos = (0..p0.len())
        .map(|i| h00 * p0[i] + h10 * h * v0[i] + h01 * p1[i] + h11 * h * v1[i])
        .collect();
    let vel = (0..p0.len())
        .map(|i| d00 * p0[i] + d10 * v0[i] + d01 * p1[i] + d11 * v1[i])
        .collect();
    (pos, vel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_through_the_waypoints_and_holds_the_last() {
        let times = [0.0, 1.0, 3.0];
        let positions = vec![vec![0.0, 1.0], vec![0.5, 0.0], vec![2.0, -1.0]];
        let velocities = vec![vec![0.0, 0.0], vec![0.7, -0.3], vec![0.0, 0.0]];
        for (k, &t) in times.iter().enumerate() {
            let (p, v) = hermite_sample(&times, &positions, &velocities, t);
            assert_eq!(p, positions[k], "position at waypoint {k}");
            if k < 2 {
                assert!((v[0] - velocities[k][0]).abs() < 1e-12, "velocity at {k}");
            }
        }
        let (p, v) = hermite_sample(&times, &positions, &velocities, 10.0);
        assert_eq!((p, v), (positions[2].clone(), vec![0.0, 0.0]));
        // Between points the velocity is the position's derivative.
        let (a, _) = hermite_sample(&times, &positions, &velocities, 1.7);
        let (b, _) = hermite_sample(&times, &positions, &velocities, 1.7 + 1e-6);
        let (_, v) = hermite_sample(&times, &positions, &velocities, 1.7);
        assert!(((b[0] - a[0]) / 1e-6 - v[0]).abs() < 1e-4);
        assert!(hermite_sample(&[], &[], &[], 0.0).0.is_empty());
    }
}
