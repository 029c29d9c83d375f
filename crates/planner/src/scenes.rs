//! Named obstacle scenes for planning: the table alone, the table with
//! clutter, and a dishwasher-like wire rack (Sec. 6.3). Placed relative to
//! the robot's table so that both robots get the same layout in reach.

use kinematics::Robot;
use nalgebra::{Isometry3, Vector3};

use crate::world::{CollisionWorld, Obstacle};
use crate::PlanError;

pub const SCENES: [&str; 3] = ["table", "clutter", "dishwasher"];

/// Where the scenes put their centre: in front of the base, at a distance
/// both arms reach comfortably.
pub fn work_centre(robot: &Robot) -> (f64, f64) {
    let t = &robot.config().table;
    (t.centre_xy[0].min(0.45), t.centre_xy[1])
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

/// A dishwasher-like rack of thin wire bars on the table: floor, four
/// walls and two rows of upright tines.
pub fn rack_world(robot: &Robot, margin: f64) -> CollisionWorld {
    let mut w = CollisionWorld::with_table(robot, margin);
    let top = robot.config().table.top_z;
    let (x0, y0) = work_centre(robot);
    let (hx, hy, wall_h, wire) = (0.17, 0.24, 0.08, 0.003);
    let floor = top + 0.03;
    let mut add = |name: String, c: Vector3<f64>, he: Vector3<f64>| {
        w.add(Obstacle::cuboid(
            name,
            Isometry3::translation(c.x, c.y, c.z),
            he,
        ));
    };
    add(
        "rack floor".into(),
        Vector3::new(x0, y0, floor - wire),
        Vector3::new(hx, hy, wire),
    );
    for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
        add(
            format!("rack wall x{k}"),
            Vector3::new(x0 + s * hx, y0, floor + wall_h / 2.0),
            Vector3::new(wire, hy, wall_h / 2.0),
        );
        add(
            format!("rack wall y{k}"),
            Vector3::new(x0, y0 + s * hy, floor + wall_h / 2.0),
            Vector3::new(hx, wire, wall_h / 2.0),
        );
    }
    for (row, s) in [-0.5, 0.5].into_iter().enumerate() {
        for k in 0..8 {
            let tx = x0 - hx + (k as f64 + 0.5) * (2.0 * hx / 8.0);
            add(
                format!("rack tine {row}.{k}"),
                Vector3::new(tx, y0 + s * hy, floor + 0.06),
                Vector3::new(wire, wire, 0.06),
            );
        }
    }
    w
}
