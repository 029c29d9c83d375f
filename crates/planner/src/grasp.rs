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
//! Wrist angle convention: the fingers close along the reference axis
//! turned by `wrist_angle` about the approach direction; the reference
//! axis is the base x axis for a downward approach and the horizontal
//! perpendicular to the approach for an outward one (fingers closing
//! sideways, as on a standing mug). It is defined modulo pi (the fingers
//! are symmetric).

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

/// The closing axis for an approach and a wrist angle (see the module doc).
pub fn closing_axis(
    approach: &Unit<Vector3<f64>>,
    reference: &Vector3<f64>,
    wrist_angle: f64,
) -> Unit<Vector3<f64>> {
    let reference = reference - approach.into_inner() * reference.dot(approach);
    let reference = Unit::try_new(reference, 1e-9).unwrap_or_else(|| {
        // The reference is along the approach: any perpendicular will do.
        Unit::new_normalize(approach.cross(&Vector3::y()))
    });
    Unit::new_normalize(
        UnitQuaternion::from_axis_angle(approach, wrist_angle) * reference.into_inner(),
    )
}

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
    let make = |kind: ApproachKind, approach: Unit<Vector3<f64>>, reference: Vector3<f64>| {
        let closing = closing_axis(&approach, &reference, wrist_angle);
        GraspPose {
            kind,
            target: GraspTarget {
                position: *point,
                approach,
                closing: Some(closing),
            },
            pre_grasp: point - approach.into_inner() * approach_distance,
        }
    };
    let downward = make(ApproachKind::Downward, down, Vector3::x());
    let outward = make(ApproachKind::Outward, out, Vector3::z().cross(&out));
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
            make(ApproachKind::Tilted, approach, Vector3::x())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closing_axis_is_perpendicular_to_the_approach_and_turns_with_the_angle() {
        let down = -Vector3::z_axis();
        let c0 = closing_axis(&down, &Vector3::x(), 0.0);
        assert!((c0.into_inner() - Vector3::x()).norm() < 1e-12);
        let c90 = closing_axis(&down, &Vector3::x(), std::f64::consts::FRAC_PI_2);
        assert!(c90.dot(&down).abs() < 1e-12 && c90.dot(&c0).abs() < 1e-12);
        let out = outward_direction(&Point3::new(0.3, 0.3, 0.1));
        let sideways = Vector3::z().cross(&out);
        let c = closing_axis(&out, &sideways, 0.0);
        assert!((c.into_inner() - sideways).norm() < 1e-12);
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
}
