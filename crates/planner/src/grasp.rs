//! From a 3-D grasp point and a wrist angle to a hand pose (Sec. 5).
//!
//! * 5-dof arm (STAIR 1, footnote 9): the wrist rotation is the last joint,
//!   so it is chosen from the predicted angle alone; the approach is
//!   downward for objects near the base and outward (along the horizontal
//!   direction from the base) for far ones, where a downward hand cannot
//!   reach, with approaches tilted between the two as fallbacks. All lie in
//!   the arm's vertical plane, which is what a 5-dof arm can orient.
//! * 7-dof arm (STAIR 2): the approach and closing axis fix six dof; the
//!   seventh (the arm's self-motion) is sampled by solving from many seeds
//!   and the solution with the most clearance from obstacles wins.
//!
//! Wrist angle convention: the grasp hypothesis gives the direction the
//! fingers should close along as an azimuth in the base frame's horizontal
//! plane (radians from +x towards +y, modulo pi: the fingers are symmetric);
//! see `locate::Hypothesis::wrist_angle`. Each approach closes along that
//! direction as seen across it: exactly for a downward hand, and for a
//! sideways one along the horizontal across its approach.

use kinematics::{GraspTarget, Robot};
use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};

/// How the hand comes in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApproachKind {
    /// From above, straight down.
    Downward,
    /// Horizontally, away from the base.
    Outward,
    /// From above, tilted towards outward (where neither extreme works).
    Tilted,
}

impl ApproachKind {
    pub fn name(self) -> &'static str {
        match self {
            ApproachKind::Downward => "downward",
            ApproachKind::Outward => "outward",
            ApproachKind::Tilted => "tilted",
        }
    }
}

/// A hand pose candidate for a grasp point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspPose {
    pub kind: ApproachKind,
    pub target: GraspTarget,
    /// Where the straight-line approach starts: `approach_distance` back
    /// along the approach direction.
    pub pre_grasp: Point3<f64>,
}

/// The horizontal unit direction from the base axis to `p` (x if p is on
/// the axis).
pub fn outward_direction(p: &Point3<f64>) -> Unit<Vector3<f64>> {
    Unit::try_new(Vector3::new(p.x, p.y, 0.0), 1e-9).unwrap_or(Vector3::x_axis())
}

/// The closing axis for an approach and a closing azimuth (see the module
/// doc): the horizontal direction at `azimuth` with its component along the
/// approach removed. Where that direction runs (nearly) along the approach,
/// no closing across it can follow it, and the fingers close along the
/// horizontal across the approach.
pub fn closing_axis(approach: &Unit<Vector3<f64>>, azimuth: f64) -> Unit<Vector3<f64>> {
    let wanted = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
    let across = wanted - approach.into_inner() * wanted.dot(approach);
    Unit::try_new(across, ALONG_APPROACH_SIN)
        .or_else(|| Unit::try_new(Vector3::z().cross(approach), 1e-9))
        .unwrap_or_else(|| Unit::new_normalize(approach.cross(&Vector3::y())))
}

/// A closing direction within about 11 degrees of the approach runs along it.
const ALONG_APPROACH_SIN: f64 = 0.2;

/// The hand poses to try for a grasp point, most preferred first.
pub fn candidate_poses(
    robot: &Robot,
    point: &Point3<f64>,
    wrist_angle: f64,
    approach_distance: f64,
    downward_radius: f64,
) -> Vec<GraspPose> {
    let down = -Vector3::z_axis();
    let out = outward_direction(point);
    let make = |kind: ApproachKind, approach: Unit<Vector3<f64>>| {
        let closing = closing_axis(&approach, wrist_angle);
        pose_at(kind, point, approach, closing, approach_distance)
    };
    let downward = make(ApproachKind::Downward, down);
    let outward = make(ApproachKind::Outward, out);
    // From above at an angle: the approach tilted from vertical towards the
    // object as seen from the base, 30 and 60 degrees. It stays in the
    // vertical plane through the base axis, so a 5-dof arm can orient it
    // too (its last joint turns the fingers about the approach).
    let tilted: Vec<GraspPose> = [30f64, 60.0]
        .iter()
        .map(|tilt| {
            let t = tilt.to_radians();
            let approach =
                Unit::new_normalize(down.into_inner() * t.cos() + out.into_inner() * t.sin());
            make(ApproachKind::Tilted, approach)
        })
        .collect();
    let radius = (point.x * point.x + point.y * point.y).sqrt();
    if robot.dof() <= 5 && radius > downward_radius {
        // Footnote 9: outward far from the base, then ever more downward
        // where the arm cannot stretch that far.
        let mut poses = vec![outward];
        poses.extend(tilted.into_iter().rev());
        poses.push(downward);
        poses
    } else {
        // Downward near the base (footnote 9; and first for a 7-dof arm),
        // tilting towards outward where a vertical hand cannot reach or is
        // blocked.
        let mut poses = vec![downward];
        poses.extend(tilted);
        poses.push(outward);
        poses
    }
}

/// The hand pose at `point` whose tool orientation is `rotation` (as
/// [`crate::plan::target_rotation`] gives it: tool z along the approach, the
/// gripper's closing axis along the closing direction). Its kind names the
/// approach nearest it, for the logs.
pub fn oriented_pose(
    robot: &Robot,
    point: &Point3<f64>,
    rotation: &UnitQuaternion<f64>,
    approach_distance: f64,
) -> GraspPose {
    let approach = Unit::new_normalize(rotation * Vector3::z());
    let tool_closing = Vector3::from(robot.config().gripper.closing_axis);
    let closing = Unit::new_normalize(rotation * tool_closing);
    let kind = if approach.z < -SAME_APPROACH_DEG.to_radians().cos() {
        ApproachKind::Downward
    } else if approach.z.abs() < SAME_APPROACH_DEG.to_radians().sin() {
        ApproachKind::Outward
    } else {
        ApproachKind::Tilted
    };
    pose_at(kind, point, approach, closing, approach_distance)
}

/// The hand at `point` coming in along `approach`, its pre-grasp
/// `approach_distance` back along it.
fn pose_at(
    kind: ApproachKind,
    point: &Point3<f64>,
    approach: Unit<Vector3<f64>>,
    closing: Unit<Vector3<f64>>,
    approach_distance: f64,
) -> GraspPose {
    GraspPose {
        kind,
        target: GraspTarget {
            position: *point,
            approach,
            closing: Some(closing),
        },
        pre_grasp: point - approach.into_inner() * approach_distance,
    }
}

/// Approaches within this angle of each other are the same way in.
const SAME_APPROACH_DEG: f64 = 5.0;

/// The other ways into a grasp point whose approach `blocked` met something
/// on the way to its pre-grasp (an object is not in the planner's world: a
/// downward hand to a glass's stem passes through its bowl): the approaches
/// of [`candidate_poses`] other than the blocked one, the most different
/// from it first, since the nearer ones pass close to what stopped it.
pub fn approach_alternatives(
    robot: &Robot,
    point: &Point3<f64>,
    wrist_angle: f64,
    blocked: &Unit<Vector3<f64>>,
) -> Vec<GraspTarget> {
    let mut others: Vec<(f64, GraspTarget)> = candidate_poses(robot, point, wrist_angle, 0.0, 0.0)
        .into_iter()
        .map(|p| (p.target.approach.angle(blocked), p.target))
        .filter(|(angle, _)| *angle > SAME_APPROACH_DEG.to_radians())
        .collect();
    others.sort_by(|a, b| b.0.total_cmp(&a.0));
    others.into_iter().map(|(_, t)| t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingers_close_along_the_azimuth_as_seen_across_each_approach() {
        use std::f64::consts::FRAC_PI_2;
        let down = -Vector3::z_axis();
        for azimuth in [0.0, 0.5, FRAC_PI_2, 2.5] {
            let c = closing_axis(&down, azimuth);
            let wanted = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
            assert!((c.into_inner() - wanted).norm() < 1e-12, "{azimuth}");
        }
        // From the side, a closing direction across the approach is kept;
        // one along it cannot be, and the fingers close sideways.
        let out = outward_direction(&Point3::new(0.3, 0.3, 0.1));
        let sideways = Vector3::z().cross(&out);
        let across = sideways.y.atan2(sideways.x);
        assert!((closing_axis(&out, across).into_inner() - sideways).norm() < 1e-12);
        let along = out.y.atan2(out.x);
        let c = closing_axis(&out, along);
        assert!(c.dot(&out).abs() < 1e-12 && c.dot(&sideways).abs() > 1.0 - 1e-12);
        // Tilted, the closing stays across the approach and as near the
        // wanted direction as that allows.
        let tilted = Unit::new_normalize(down.into_inner() + out.into_inner());
        let c = closing_axis(&tilted, 0.2);
        assert!(c.dot(&tilted).abs() < 1e-12);
        assert!(c.dot(&Vector3::new(0.2f64.cos(), 0.2f64.sin(), 0.0)) > 0.7);
    }

    #[test]
    fn katana_prefers_downward_near_the_base_and_outward_far_away() {
        let robot = Robot::load("stair1").unwrap();
        let near = candidate_poses(&robot, &Point3::new(0.25, 0.0, 0.05), 0.0, 0.1, 0.35);
        assert_eq!(near[0].kind, ApproachKind::Downward);
        let far = candidate_poses(&robot, &Point3::new(0.45, 0.1, 0.05), 0.0, 0.1, 0.35);
        assert_eq!(far[0].kind, ApproachKind::Outward);
        // Between the extremes, tilted approaches from nearest the first
        // choice, all in the arm's vertical plane through the point.
        let kinds = |p: &[GraspPose]| p.iter().map(|p| p.kind).collect::<Vec<_>>();
        use ApproachKind::*;
        assert_eq!(kinds(&near), [Downward, Tilted, Tilted, Outward]);
        assert_eq!(kinds(&far), [Outward, Tilted, Tilted, Downward]);
        let elevation = |p: &GraspPose| (-p.target.approach.z).asin().to_degrees();
        let far_tilts: Vec<f64> = far[1..3].iter().map(elevation).collect();
        assert!((far_tilts[0] - 30.0).abs() < 1e-9 && (far_tilts[1] - 60.0).abs() < 1e-9);
        let plane_normal = Vector3::z().cross(&Vector3::new(0.45, 0.1, 0.0));
        for p in &far {
            assert!(p.target.approach.dot(&plane_normal).abs() < 1e-12);
        }
        // The pre-grasp point lies back along the approach, towards the base
        // for an outward grasp.
        let p = far[0];
        assert!((p.pre_grasp - p.target.position).norm() - 0.1 < 1e-12);
        assert!(p.pre_grasp.coords.xy().norm() < p.target.position.coords.xy().norm());
    }

    #[test]
    fn another_way_in_is_every_other_approach_the_most_different_first() {
        use crate::plan::target_rotation;
        for name in ["stair1", "stair2"] {
            let robot = Robot::load(name).unwrap();
            let point = Point3::new(0.28, 0.05, 0.03);
            let down = -Vector3::z_axis();
            let others = approach_alternatives(&robot, &point, 0.4, &down);
            let angles: Vec<f64> = others
                .iter()
                .map(|t| t.approach.angle(&down).to_degrees())
                .collect();
            assert_eq!(angles.len(), 3, "{name}: {angles:?}");
            for (got, want) in angles.iter().zip([90.0, 60.0, 30.0]) {
                assert!((got - want).abs() < 1e-9, "{name}: {angles:?}");
            }
            // Blocked outward, downward is the most different.
            let out = outward_direction(&point);
            let others = approach_alternatives(&robot, &point, 0.4, &out);
            assert!(others[0].approach.angle(&down) < 1e-12, "{name}");
            assert!(others.iter().all(|t| t.approach.angle(&out) > 0.1));
            // Each, asked for by its tool orientation, is the same hand pose
            // again (how the executive asks the planner for it).
            for t in &others {
                let q = target_rotation(&robot, t);
                let p = oriented_pose(&robot, &point, &q, 0.1);
                assert!(p.target.approach.angle(&t.approach) < 1e-9, "{name}");
                let (got, want) = (p.target.closing.unwrap(), t.closing.unwrap());
                assert!(got.angle(&want) < 1e-9, "{name}");
                assert!((p.pre_grasp - (point - t.approach.into_inner() * 0.1)).norm() < 1e-12);
            }
        }
        let robot = Robot::load("stair1").unwrap();
        let q = target_rotation(
            &robot,
            &candidate_poses(&robot, &Point3::new(0.3, 0.0, 0.05), 0.0, 0.1, 0.35)[0].target,
        );
        assert_eq!(
            oriented_pose(&robot, &Point3::new(0.3, 0.0, 0.05), &q, 0.1).kind,
            ApproachKind::Downward
        );
    }
}
