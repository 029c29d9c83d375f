//! Simulator speed: one simulated second of physics for each robot with a
//! mug on the table (arm holding still, and following a trajectory), the
//! paper's 30 s hold with a lifted mug, and camera frames rendered while
//! stepping. Divide the simulated seconds by the median to get the factor
//! over real time.
//!
//! `cargo bench -p sim --bench sim`

use criterion::{criterion_group, criterion_main, Criterion};
use kinematics::Robot;
use sim::pick::{placed_for_pick, run_pick, PickOptions};
use sim::trajectory::straight_line;
use sim::{ObjectSpec, SceneKind, Sim, SimOptions};

fn options() -> SimOptions {
    SimOptions::new(
        SceneKind::Table,
        ObjectSpec::Class(objects::ObjectClass::Mug),
        1,
    )
}

fn bench(c: &mut Criterion) {
    for name in ["stair1", "stair2"] {
        let robot = Robot::load(name).expect("robot");
        let mut g = c.benchmark_group(format!("{name} physics"));
        g.sample_size(10);
        let mut s = Sim::new(robot.clone(), options()).expect("sim");
        g.bench_function("1 s simulated, arm holding", |b| b.iter(|| s.run_for(1.0)));
        let mut s = Sim::new(robot.clone(), options()).expect("sim");
        g.bench_function("1 s simulated, arm moving", |b| {
            b.iter(|| {
                let q = s.joint_positions();
                let mut to = q.clone();
                to[0] = if q[0] > 0.0 { -0.4 } else { 0.4 };
                let m = straight_line(&robot, 1, 0, &q, &to, 1.0, 6);
                s.command_trajectory(&m).expect("trajectory");
                s.run_for(1.0)
            })
        });
        g.finish();

        let mut g = c.benchmark_group(format!("{name} hold"));
        g.sample_size(10);
        let hold0 = PickOptions {
            hold: 0.0,
            ..PickOptions::default()
        };
        let (mut s, _) = placed_for_pick(&robot, &options(), &hold0).expect("placement");
        assert!(run_pick(&mut s, &hold0).success, "the mug pick succeeds");
        g.bench_function("30 s simulated with a lifted mug", |b| {
            b.iter(|| s.run_for(30.0))
        });
        g.finish();

        let mut g = c.benchmark_group(format!("{name} cameras"));
        g.sample_size(10);
        let mut s = Sim::new(robot.clone(), options()).expect("sim");
        let cams = robot.config().cameras.clone();
        let mut frame = 0;
        for cam in cams {
            let label = format!(
                "{} {}x{}{} + 0.1 s of physics",
                cam.name,
                cam.width,
                cam.height,
                if cam.stereo { " with depth" } else { "" }
            );
            g.bench_function(label, |b| {
                b.iter(|| {
                    s.run_for(0.1);
                    frame += 1;
                    sim::view::camera_images(&s, &cam, frame).expect("render")
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
