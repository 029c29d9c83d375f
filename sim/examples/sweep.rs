//! Scripted picks of every object class on both robots with the paper's
//! 30 s hold (or `--hold S`), one line per pick and a summary per robot.
//!
//! `cargo run --release -p sim --example sweep [-- --hold 30 --seed 1]`

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str, default: f64| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let options = sim::pick::PickOptions {
        hold: value("--hold", 30.0),
        ..Default::default()
    };
    let seed = value("--seed", 1.0) as u64;
    for name in ["stair1", "stair2"] {
        let robot = match kinematics::Robot::load(name) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        };
        let rows = sim::pick::sweep(&robot, seed, &options);
        let mut ok = (0, 0);
        for r in &rows {
            let success = r.report.as_ref().is_some_and(|p| p.success);
            match &r.report {
                Some(p) => println!(
                    "{name} {:16} {} lifted {:.3} m, after the hold {:.3} m, slip {:.1} mm {:.1} deg, {:.2} s wall {}",
                    r.class.name(),
                    if success { "ok  " } else { "FAIL" },
                    p.lifted_by,
                    p.held_at,
                    p.slip_m * 1e3,
                    p.slip_deg,
                    r.wall_s,
                    r.reason
                ),
                None => println!("{name} {:16} FAIL {}", r.class.name(), r.reason),
            }
            if success {
                if r.class.is_training() {
                    ok.0 += 1
                } else {
                    ok.1 += 1
                }
            }
        }
        println!(
            "{name}: {}/5 training, {}/{} novel classes picked and held {} s",
            ok.0,
            ok.1,
            objects::ObjectClass::novel().count(),
            options.hold
        );
    }
}
