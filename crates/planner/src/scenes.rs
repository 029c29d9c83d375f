//! Named obstacle scenes for planning: the table alone, the table with
//! clutter, and a dishwasher-like wire rack (Sec. 6.3). Placed relative to
//! the robot's table so that both robots get the same layout in reach.

use kinematics::Robot;
use nalgebra::{Isometry3, Vector3};

use crate::world::{CollisionWorld, Obstacle};
use crate::PlanError;

pub const SCENES: [&str; 3] = ["table", "clutter", "dishwasher"];

/// Where the scenes put their centre: where the simulator puts its object
/// and rack by default ([`Robot::work_xy`]), so that planning and the
/// simulated robot see the same layout.
pub fn work_centre(robot: &Robot) -> (f64, f64) {
    let [x, y] = robot.work_xy();
    (x, y)
}

/// The collision world of a named scene.
pub fn world(robot: &Robot, scene: &str, margin: f64) -> Result<CollisionWorld, PlanError> {
    match scene {
        "table" => Ok(CollisionWorld::with_table(robot, margin)),
        "clutter" => Ok(clutter_world(robot, margin)),
        "dishwasher" => Ok(rack_world(robot, margin)),
        other => Err(PlanError::BadInput(format!(
            "unknown scene `{other}`, expected one of {}",
            SCENES.join(", ")
        ))),
    }
}

/// The table with boxes standing around the work centre.
pub fn clutter_world(robot: &Robot, margin: f64) -> CollisionWorld {
    let mut w = CollisionWorld::with_table(robot, margin);
    let top = robot.config().table.top_z;
    let (x0, y0) = work_centre(robot);
    for (i, (dx, dy, hx, hy, hz)) in [
        (0.12, 0.1, 0.03, 0.05, 0.09),
        (0.05, -0.16, 0.04, 0.03, 0.12),
        (-0.08, 0.18, 0.03, 0.03, 0.07),
        (0.18, -0.05, 0.025, 0.04, 0.15),
    ]
    .into_iter()
    .enumerate()
    {
        w.add(Obstacle::cuboid(
            format!("box {}", i + 1),
            Isometry3::translation(x0 + dx, y0 + dy, top + hz),
            Vector3::new(hx, hy, hz),
        ));
    }
    w
}

/// The simulator's dishwasher rack (`objects::fixtures::dishwasher_rack`)
/// where the simulator puts it by default, [`work_centre`]: planning
/// against the obstacles the robot will meet.
pub fn rack_world(robot: &Robot, margin: f64) -> CollisionWorld {
    let mut w = CollisionWorld::with_table(robot, margin);
    let top = robot.config().table.top_z;
    let (x0, y0) = work_centre(robot);
    for b in objects::fixtures::dishwasher_rack([x0, y0], top) {
        w.add(Obstacle::cuboid(
            b.name,
            Isometry3::translation(b.centre.x, b.centre.y, b.centre.z),
            b.half_extents,
        ));
    }
    w
}
