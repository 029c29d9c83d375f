//! Prints the tool pose and link capsules of a robot at a configuration:
//! `cargo run -p kinematics --example tool_pose -- stair1 0,1.5,-1.2,-1.0,0`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robot = kinematics::Robot::load(&args[1]).unwrap();
    let q: Vec<f64> = args[2].split(',').map(|s| s.parse().unwrap()).collect();
    let t = robot.tool_pose(&q).unwrap();
    println!(
        "tool {:.3?} approach {:.3?}",
        t.translation.vector.as_slice(),
        (t.rotation * nalgebra::Vector3::z()).as_slice()
    );
    for c in robot.link_capsules(&q).unwrap() {
        println!(
            "{} {:.3?} {:.3?}",
            robot.config().links[c.link].name,
            c.a.coords.as_slice(),
            c.b.coords.as_slice()
        );
    }
}
