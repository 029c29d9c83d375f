//! The counting algorithm against the reference on many random problems
//! (grid, sigma, table, thresholds, 1-5 views from anywhere, stereo depths,
//! clutter), each located twice on one Locator: any difference stops it.
//! More problems than the unit test can afford in a debug build.
//! Run: cargo run --release -p locate --example stress [PROBLEMS] [CELL_M]
use camera::{Intrinsics, PinholeCamera};
use locate::{reference, Candidate, GridSpec, Locator, LocatorConfig, View};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map_or(50, |a| a.parse().expect("PROBLEMS: a whole number"));
    let mut checked = 0;
    for seed in 0..n {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let cell: f64 = match std::env::args().nth(2) {
            Some(c) => c.parse().expect("CELL_M: a cell size in metres"),
            None => [0.01, 0.0137, 0.02, 0.008][seed as usize % 4],
        };
        let cfg = LocatorConfig {
            grid: GridSpec {
                min: [0.0, -0.5, 0.0],
                max: [1.0, 0.5, 0.6],
                cell,
            },
            sigma_px: rng.gen_range(1.0..6.0),
            table_z: (seed % 3 == 0).then_some(rng.gen_range(0.0..0.2)),
            top_k: rng.gen_range(1..10),
            threshold: rng.gen_range(0.0..0.3),
            ..Default::default()
        };
        let nv = rng.gen_range(1..6);
        let truth: Point3<f64> = Point3::new(
            rng.gen_range(0.2..0.8),
            rng.gen_range(-0.3..0.3),
            rng.gen_range(0.05..0.3),
        );
        let views: Vec<View> = (0..nv)
            .map(|i| {
                let eye: Point3<f64> = match rng.gen_range(0..5) {
                    0 => Point3::new(
                        truth.x + rng.gen_range(-0.01..0.01),
                        truth.y,
                        0.6 + rng.gen_range(0.05..0.6),
                    ),
                    1 => Point3::new(
                        -rng.gen_range(0.05..0.6),
                        truth.y + rng.gen_range(-0.01..0.01),
                        truth.z,
                    ),
                    2 => Point3::new(truth.x, 0.5 + rng.gen_range(0.05..0.6), truth.z),
                    _ => Point3::new(
                        -rng.gen_range(0.05..0.5),
                        rng.gen_range(-0.9..0.9),
                        0.6 + rng.gen_range(0.0..0.5),
                    ),
                };
                let up = if (truth - eye).normalize().z.abs() > 0.99 {
                    Vector3::x()
                } else {
                    Vector3::z()
                };
                let fov = rng.gen_range(10.0f64..110.0).to_radians();
                let cam =
                    PinholeCamera::look_at(Intrinsics::from_fov(320, 240, fov), eye, truth, up)
                        .unwrap();
                let px = cam.project(&truth).unwrap();
                let mut candidates = vec![Candidate {
                    u: px.x,
                    v: px.y,
                    probability: 0.9,
                    wrist_angle: 0.1,
                    depth: None,
                }];
                let k: usize = rng.gen_range(0..60);
                candidates.extend((0..k).map(|_| Candidate {
                    u: rng.gen_range(-30.0..350.0),
                    v: rng.gen_range(-30.0..270.0),
                    probability: rng.gen_range(0.0..1.0),
                    wrist_angle: 0.0,
                    depth: if rng.gen_bool(0.05) {
                        Some(rng.gen_range(0.2..1.5))
                    } else {
                        None
                    },
                }));
                View {
                    name: format!("v{i}"),
                    camera: cam,
                    candidates,
                    background: rng.gen_range(0.005..0.1),
                }
            })
            .collect();
        let slow = reference::locate(&cfg, &views, None);
        let mut l = Locator::new(cfg.clone()).unwrap();
        let fast = l.locate(&views, None);
        let fast2 = l.locate(&views, None);
        assert_eq!(fast, slow, "seed {seed}");
        assert_eq!(fast2, slow, "seed {seed} (second call)");
        if slow.is_ok() {
            checked += 1;
        }
    }
    println!("{n} problems, {checked} located, all equal");
}
