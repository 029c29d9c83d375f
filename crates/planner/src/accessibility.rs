//! Which grasp point to take first when there are several objects: Sec. 6.3,
//! "the robot chooses the grasping point that is most accessible to the
//! robotic arm using a criterion based on the grasping point's height,
//! distance to the robot arm, and distance from obstacles".
//!
//! The paper names the three terms but not how it weighs them. Here each is
//! a length in metres and the score is their weighted sum: higher points
//! (the top of a stack, the rim of a rack) come out before lower ones,
//! nearer before farther, and points with room around them before points
//! wedged against a wire. Clearance stops counting at
//! [`AccessibilityWeights::clearance_cap`]: beyond a hand's width more room
//! does not make a grasp easier.

use kinematics::Robot;
use nalgebra::Point3;

use crate::world::CollisionWorld;
use crate::PlanError;

/// Weights of the three terms, per metre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccessibilityWeights {
    /// Per metre above the table top.
    pub height: f64,
    /// Per metre from the arm's base axis, horizontally (subtracted).
    pub distance: f64,
    /// Per metre of clearance to the nearest obstacle other than the table,
    /// up to `clearance_cap`.
    pub clearance: f64,
    pub clearance_cap: f64,
}

impl Default for AccessibilityWeights {
    fn default() -> Self {
        // Equal weights: a centimetre higher is worth a centimetre nearer,
        // or a centimetre more room up to 5 cm (about a fingertip's width
        // either side, Sec. 3.1's 0.5 cm tolerance leaves little more).
        Self {
            height: 1.0,
            distance: 1.0,
            clearance: 1.0,
            clearance_cap: 0.05,
        }
    }
}

/// The terms of one grasp point and its score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accessibility {
    /// Above the table top, metres.
    pub height: f64,
    /// From the base axis, horizontally, metres.
    pub distance: f64,
    /// To the nearest obstacle other than the table, metres (infinite when
    /// there is none).
    pub clearance: f64,
    pub score: f64,
}

/// How accessible `p` (base frame) is to `robot` in `world`.
pub fn accessibility(
    robot: &Robot,
    world: &CollisionWorld,
    p: &Point3<f64>,
    weights: &AccessibilityWeights,
) -> Result<Accessibility, PlanError> {
    if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
        return Err(PlanError::BadInput(format!(
            "grasp point {:?}: expected finite metres",
            [p.x, p.y, p.z]
        )));
    }
    let height = p.z - robot.config().table.top_z;
    let distance = p.x.hypot(p.y);
    // The table is what the height measures; counting it again as an
    // obstacle would only repeat that term.
    let clearance = world.distance_to_obstacles(p, |o| o.name != "table");
    let score = weights.height * height - weights.distance * distance
        + weights.clearance * clearance.min(weights.clearance_cap);
    Ok(Accessibility {
        height,
        distance,
        clearance,
        score,
    })
}

/// Indices of `points`, most accessible first (ties keep their order).
pub fn most_accessible_first(
    robot: &Robot,
    world: &CollisionWorld,
    points: &[Point3<f64>],
    weights: &AccessibilityWeights,
) -> Result<Vec<usize>, PlanError> {
    let scores = points
        .iter()
        .map(|p| accessibility(robot, world, p, weights).map(|a| a.score))
        .collect::<Result<Vec<_>, _>>()?;
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenes;

    fn setup() -> (Robot, CollisionWorld) {
        let r = Robot::load("stair1").unwrap();
        let w = scenes::world(&r, "dishwasher", 0.0).unwrap();
        (r, w)
    }

    #[test]
    fn higher_nearer_and_roomier_points_come_first() {
        let (r, w) = setup();
        let (x0, y0) = scenes::work_centre(&r);
        let top = r.config().table.top_z;
        let base = Point3::new(x0, y0 + 0.04, top + 0.1);
        let points = [
            base,
            // Lower by 3 cm.
            Point3::new(base.x, base.y, base.z - 0.03),
            // Higher by 3 cm.
            Point3::new(base.x, base.y, base.z + 0.03),
            // 3 cm farther from the base, straight out.
            Point3::new(base.x + 0.03, base.y, base.z),
        ];
        let order = most_accessible_first(&r, &w, &points, &Default::default()).unwrap();
        assert_eq!(order[0], 2, "{order:?}");
        assert_eq!(order[3], 1, "{order:?}");
        let a = |p| accessibility(&r, &w, p, &Default::default()).unwrap();
        assert!(a(&points[0]).score > a(&points[3]).score);
        assert!((a(&points[2]).height - a(&points[0]).height - 0.03).abs() < 1e-12);
    }

    #[test]
    fn a_point_against_a_wire_loses_to_one_with_room() {
        let (r, w) = setup();
        let (x0, y0) = scenes::work_centre(&r);
        let top = r.config().table.top_z;
        // The rack's near row of tines (objects::fixtures::dishwasher_rack):
        // 5 across x0 +- 0.17 at y0 - 0.08, 5 cm tall on its floor.
        let spacing = 2.0 * objects::fixtures::RACK_HALF_SIZE[0] / 5.0;
        let tine_x = x0 - objects::fixtures::RACK_HALF_SIZE[0] + 1.5 * spacing;
        let (y, z) = (y0 - 0.08, objects::fixtures::rack_floor(top) + 0.03);
        let by_wire = Point3::new(tine_x + 0.006, y, z);
        let between = Point3::new(tine_x + spacing / 2.0, y, z);
        // Only clearance differs in what is weighed.
        let weights = AccessibilityWeights {
            distance: 0.0,
            ..Default::default()
        };
        let (a, b) = (
            accessibility(&r, &w, &by_wire, &weights).unwrap(),
            accessibility(&r, &w, &between, &weights).unwrap(),
        );
        assert!(a.clearance < 0.005, "{a:?}");
        assert!(b.clearance > 0.025, "{b:?}");
        assert!(b.score > a.score + 0.02, "{a:?} vs {b:?}");
    }

    #[test]
    fn the_table_does_not_count_as_an_obstacle_and_bad_points_are_errors() {
        let r = Robot::load("stair1").unwrap();
        let w = scenes::world(&r, "table", 0.0).unwrap();
        let top = r.config().table.top_z;
        let a = accessibility(
            &r,
            &w,
            &Point3::new(0.3, 0.0, top + 0.01),
            &Default::default(),
        )
        .unwrap();
        assert!(a.clearance.is_infinite(), "{a:?}");
        let e = accessibility(
            &r,
            &w,
            &Point3::new(f64::NAN, 0.0, 0.1),
            &Default::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("expected finite"), "{e}");
    }
}
