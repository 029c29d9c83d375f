//! `stair plan`: plan a pick of a given grasp point in a named scene and
//! print the trajectory summary; writes a picture of the path.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use kinematics::Robot;
use nalgebra::Point3;
use planner::{scenes, Planner, PlannerOptions};

#[derive(Args)]
pub struct PlanArgs {
    /// Built-in robot (stair1, stair2) or a robot .toml file.
    #[arg(long, default_value = "stair2")]
    robot: String,
    /// Obstacle scene: table, clutter or dishwasher.
    #[arg(long, default_value = "table")]
    scene: String,
    /// Grasp point in the base frame, metres, and optionally the direction
    /// the fingers close along, as an azimuth from the base x axis towards
    /// y in radians: x,y,z[,angle].
    #[arg(long, allow_hyphen_values = true)]
    grasp: String,
    /// Seeds IK restarts, redundancy sampling and PRM.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// PRM time limit, seconds.
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// Plan the gripper opening as an extra dimension (Katana in clutter).
    #[arg(long)]
    plan_opening: bool,
    /// Where to write the picture of the path.
    #[arg(long, default_value = "plan.png")]
    picture: PathBuf,
}

fn parse_grasp(s: &str) -> Result<(Point3<f64>, f64)> {
    let values: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--grasp {s:?}: expected numbers x,y,z[,angle]"))?;
    match values.as_slice() {
        [x, y, z] => Ok((Point3::new(*x, *y, *z), 0.0)),
        [x, y, z, a] => Ok((Point3::new(*x, *y, *z), *a)),
        _ => bail!(
            "--grasp {s:?}: expected 3 or 4 comma-separated numbers x,y,z[,angle], got {}",
            values.len()
        ),
    }
}

pub fn run(args: &PlanArgs) -> Result<()> {
    let (point, angle) = parse_grasp(&args.grasp)?;
    if !(args.time_limit > 0.0 && args.time_limit.is_finite()) {
        bail!(
            "--time-limit {}: expected a positive number of seconds",
            args.time_limit
        );
    }
    let robot = Arc::new(Robot::load(&args.robot)?);
    let options = PlannerOptions {
        seed: args.seed,
        time_limit: Duration::from_secs_f64(args.time_limit),
        plan_opening: args.plan_opening,
        ..PlannerOptions::default()
    };
    let world = scenes::world(&robot, &args.scene, options.margin)?;
    let mut planner = Planner::new(robot.clone(), world, options)?;
    let start = robot.config().driver.home.clone();
    let started = Instant::now();
    let plan = planner.plan_pick(&start, &point, angle).with_context(|| {
        format!(
            "planning a pick at {point:?} for {} in scene {}",
            robot.name(),
            args.scene
        )
    })?;
    let elapsed = started.elapsed();
    println!(
        "robot {} scene {} grasp ({:.3}, {:.3}, {:.3}) wrist angle {angle:.3} rad",
        robot.name(),
        args.scene,
        point.x,
        point.y,
        point.z
    );
    println!(
        "planned in {:.1} ms (roadmap {} milestones)",
        elapsed.as_secs_f64() * 1e3,
        planner.roadmap_size()
    );
    for (pose, reason) in &plan.rejected {
        println!("  rejected {} approach: {reason}", pose.kind.name());
    }
    println!(
        "approach {}, hand opening {:.1} mm, clearance at the grasp {:.1} mm",
        plan.grasp.kind.name(),
        plan.opening * 1e3,
        plan.clearance * 1e3
    );
    for (name, t) in [
        ("transit", &plan.transit),
        ("approach", &plan.approach),
        ("lift", &plan.lift),
    ] {
        println!(
            "  {name:<8} {:>3} points {:>6.2} s",
            t.points.len(),
            t.duration()
        );
    }
    println!("  transit waypoints (rad):");
    for w in &plan.transit_waypoints {
        let row: Vec<String> = w.iter().map(|v| format!("{v:7.3}")).collect();
        println!("    [{}]", row.join(", "));
    }
    let mut shown: Vec<Vec<f64>> = plan.transit_waypoints.clone();
    shown.push(plan.q_grasp.clone());
    let picture = planner::picture::render_plan(
        &robot,
        planner.world(),
        &shown,
        plan.opening,
        &point,
        480,
        360,
    )?;
    picture
        .save(&args.picture)
        .with_context(|| format!("writing the picture {}", args.picture.display()))?;
    println!("picture: {}", args.picture.display());
    Ok(())
}
