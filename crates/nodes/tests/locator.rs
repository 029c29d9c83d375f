//! The locator node in-process over memq://: views of a known 3-D point
//! give a hypothesis within one grid cell of it, whether the candidates
//! arrive before or after the request; a request whose images never all
//! arrive, or that cannot be triangulated, is answered with no hypotheses;
//! malformed messages are counted and the node goes on.

use camera::{Intrinsics, PinholeCamera};
use lcm::Lcm;
use lcmtypes::stair::{
    grasp_candidate_t, grasp_candidates_t, grasp_hypotheses_t, locate_request_t,
};
use nalgebra::{Point3, Vector3};
use nodes::{locate_request, run_locator, LocatorNodeConfig, LocatorStats};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// On stair1's table, inside the grid derived from the robot.
const TARGET: [f64; 3] = [0.32, 0.06, 0.05];
const EYES: [[f64; 3]; 3] = [[0.0, -0.4, 0.55], [0.05, 0.45, 0.5], [0.7, 0.0, 0.6]];
/// The direction the fingers should close along at the target, as a base
/// azimuth; each view's candidate predicts it as that view sees it.
const AZIMUTH: f64 = 0.4;

fn camera(eye: [f64; 3]) -> PinholeCamera {
    PinholeCamera::look_at(
        Intrinsics::from_fov(320, 240, 0.9),
        Point3::from(eye),
        Point3::from(TARGET),
        Vector3::z(),
    )
    .unwrap()
}

/// The detector's message for view `k` at `utime`: a P = 0.9 candidate on
/// the target's projection and a weaker one elsewhere.
fn candidates(k: usize, utime: i64) -> grasp_candidates_t {
    candidates_from(EYES[k], utime)
}

fn candidates_from(eye: [f64; 3], utime: i64) -> grasp_candidates_t {
    let cam = camera(eye);
    let px = cam.project(&Point3::from(TARGET)).expect("in front");
    let cand = |u: f64, v: f64, p: f64, a: f64| grasp_candidate_t {
        u,
        v,
        probability: p,
        wrist_angle: a,
        depth: f64::NAN,
    };
    let candidates = vec![
        cand(
            px.x,
            px.y,
            0.9,
            cam.horizontal_image_angle(&Point3::from(TARGET), AZIMUTH)
                .unwrap(),
        ),
        cand(px.x + 60.0, px.y - 40.0, 0.3, -1.0),
    ];
    grasp_candidates_t {
        utime,
        image_utime: utime,
        camera: "wrist".into(),
        camera_model: cam.to_lcm(),
        image_width: 320,
        image_height: 240,
        request_id: 0,
        model: "default".into(),
        patch_width: 10,
        patch_height: 10,
        grid_rows: 0,
        grid_cols: 0,
        probability: Vec::new(),
        num_candidates: candidates.len() as i32,
        candidates,
    }
}

fn request(id: i64, utimes: &[i64]) -> locate_request_t {
    locate_request_t {
        utime: 0,
        request_id: id,
        robot: "stair1".into(),
        num_images: utimes.len() as i32,
        cameras: vec!["wrist".into(); utimes.len()],
        image_utimes: utimes.to_vec(),
        max_hypotheses: 3,
    }
}

fn assert_near_target(h: &grasp_hypotheses_t, cell: f64) {
    assert!(h.num_hypotheses >= 1, "{h:?}");
    assert_eq!(h.num_hypotheses as usize, h.hypotheses.len());
    let best = &h.hypotheses[0];
    for (p, t) in best.position.iter().zip(TARGET) {
        assert!(
            (p - t).abs() <= cell,
            "best {:?} is more than a cell from {TARGET:?}",
            best.position
        );
    }
    assert_eq!(best.num_views, 3);
    // The views' image angles, carried back onto the table, agree on it.
    let off = (best.wrist_angle - AZIMUTH).rem_euclid(std::f64::consts::PI);
    assert!(
        off.min(std::f64::consts::PI - off) < 1f64.to_radians(),
        "closing azimuth {} for {AZIMUTH}",
        best.wrist_angle
    );
    assert_eq!(best.orientation, [0.0; 4]);
    for w in h.hypotheses.windows(2) {
        assert!(w[0].log_likelihood >= w[1].log_likelihood, "best first");
    }
}

#[test]
fn three_views_of_a_point_locate_it_within_a_cell() {
    let cfg = LocatorNodeConfig::default();
    let msgs: Vec<_> = (0..3).map(|k| candidates(k, 100 + k as i64)).collect();
    let images: Vec<_> = msgs.iter().map(Ok).collect();
    let out = locate_request(&cfg, &request(7, &[100, 101, 102]), &images).unwrap();
    assert_eq!((out.request_id, out.num_images), (7, 3));
    assert!(out.num_hypotheses <= 3, "max_hypotheses is respected");
    assert_near_target(&out, 0.01);
    // A single view cannot be triangulated: an error, not a guess.
    let e = locate_request(&cfg, &request(8, &[100]), &images[..1]).unwrap_err();
    assert!(e.to_string().contains("request 8"), "{e}");
    // An unknown robot has no workspace to search.
    let mut r = request(9, &[100, 101, 102]);
    r.robot = "stair9".into();
    let e = locate_request(&cfg, &r, &images).unwrap_err();
    assert!(e.to_string().contains("stair9"), "{e}");
}

/// `max_hypotheses` comes off the bus: an absurd count is an error naming
/// the field and its range, not an allocation that aborts the node.
#[test]
fn an_absurd_hypothesis_count_is_refused_not_allocated() {
    let cfg = LocatorNodeConfig::default();
    let msgs: Vec<_> = (0..3).map(|k| candidates(k, 100 + k as i64)).collect();
    let images: Vec<_> = msgs.iter().map(Ok).collect();
    for n in [i32::MAX, locate::MAX_TOP_K as i32 + 1] {
        let mut r = request(10, &[100, 101, 102]);
        r.max_hypotheses = n;
        let e = locate_request(&cfg, &r, &images).unwrap_err().to_string();
        assert!(
            e.contains("max_hypotheses") && e.contains(&n.to_string()),
            "{e}"
        );
    }
    // The largest allowed count is served.
    let mut r = request(11, &[100, 101, 102]);
    r.max_hypotheses = locate::MAX_TOP_K as i32;
    let out = locate_request(&cfg, &r, &images).unwrap();
    assert!(out.num_hypotheses >= 1);
}

#[test]
fn a_camera_low_over_the_table_lowers_the_grid_top_instead_of_failing() {
    // 0.25 m up is inside the robot's grid (table top + 0.3 m).
    let low = [0.3, 0.2, 0.25];
    let msgs = [candidates(0, 1), candidates(1, 2), candidates_from(low, 3)];
    let images: Vec<_> = msgs.iter().map(Ok).collect();
    let out = locate_request(
        &LocatorNodeConfig::default(),
        &request(1, &[1, 2, 3]),
        &images,
    )
    .unwrap();
    assert_near_target(&out, 0.01);
}

/// Runs the node while `feed` publishes, returning its stats and answers.
fn run(
    cfg: &LocatorNodeConfig,
    feed: impl FnOnce(&Lcm),
) -> (LocatorStats, Vec<grasp_hypotheses_t>) {
    let lcm = Lcm::new("memq://").unwrap();
    let out = lcm
        .subscribe::<grasp_hypotheses_t>(&cfg.hypotheses_channel, 64)
        .unwrap();
    let ready = tempfile::NamedTempFile::new().unwrap().into_temp_path();
    std::fs::remove_file(&ready).unwrap();
    let cfg = LocatorNodeConfig {
        ready_file: Some(ready.to_path_buf()),
        ..cfg.clone()
    };
    let stop = AtomicBool::new(false);
    let stats = std::thread::scope(|s| {
        let node = s.spawn(|| run_locator(&lcm, &cfg, &stop));
        while !ready.exists() {
            std::thread::sleep(Duration::from_millis(5));
        }
        feed(&lcm);
        node.join().unwrap().expect("node")
    });
    let mut answers = Vec::new();
    while let Some(m) = out.recv_timeout(&lcm, Duration::from_millis(100)).unwrap() {
        answers.push(m.expect("decodes").message);
    }
    (stats, answers)
}

#[test]
fn requests_complete_with_candidates_from_before_and_after_them() {
    let cfg = LocatorNodeConfig {
        max_requests: Some(2),
        ..Default::default()
    };
    let (stats, answers) = run(&cfg, |lcm| {
        // Request 1's images are all there before it.
        for k in 0..3 {
            lcm.publish(&cfg.candidates_channel, &candidates(k, 10 + k as i64))
                .unwrap();
        }
        lcm.publish(&cfg.request_channel, &request(1, &[10, 11, 12]))
            .unwrap();
        // Request 2 comes first, its images after a while.
        lcm.publish(&cfg.request_channel, &request(2, &[20, 21, 22]))
            .unwrap();
        std::thread::sleep(Duration::from_millis(150));
        for k in 0..3 {
            lcm.publish(&cfg.candidates_channel, &candidates(k, 20 + k as i64))
                .unwrap();
        }
    });
    assert_eq!(answers.len(), 2, "{stats:?}");
    for (id, a) in [1, 2].into_iter().zip(&answers) {
        assert_eq!(a.request_id, id);
        assert_near_target(a, 0.01);
    }
    assert_eq!(
        (
            stats.requests,
            stats.candidates,
            stats.published,
            stats.located
        ),
        (2, 6, 2, 2)
    );
    assert_eq!((stats.timed_out, stats.failed, stats.rejected), (0, 0, 0));
}

#[test]
fn a_request_missing_an_image_times_out_with_no_hypotheses() {
    let cfg = LocatorNodeConfig {
        request_timeout: Duration::from_millis(300),
        max_requests: Some(1),
        ..Default::default()
    };
    let started = std::time::Instant::now();
    let (stats, answers) = run(&cfg, |lcm| {
        for k in 0..2 {
            lcm.publish(&cfg.candidates_channel, &candidates(k, 30 + k as i64))
                .unwrap();
        }
        lcm.publish(&cfg.request_channel, &request(3, &[30, 31, 32]))
            .unwrap();
    });
    assert!(started.elapsed() >= Duration::from_millis(300));
    assert_eq!(answers.len(), 1);
    assert_eq!(
        (answers[0].request_id, answers[0].num_images),
        (3, 3),
        "the answer names the request"
    );
    assert_eq!(answers[0].num_hypotheses, 0);
    assert!(answers[0].hypotheses.is_empty());
    assert_eq!((stats.timed_out, stats.located), (1, 0));
}

#[test]
fn malformed_messages_are_counted_and_unlocatable_requests_answered_empty() {
    let cfg = LocatorNodeConfig {
        max_requests: Some(3),
        ..Default::default()
    };
    let (stats, answers) = run(&cfg, |lcm| {
        lcm.publish_raw(&cfg.candidates_channel, b"not a message")
            .unwrap();
        lcm.publish_raw(&cfg.request_channel, b"nor this").unwrap();
        // A camera model with NaN: the request for it fails at once.
        let mut nan = candidates(0, 40);
        nan.camera_model.pose.position[0] = f64::NAN;
        lcm.publish(&cfg.candidates_channel, &nan).unwrap();
        lcm.publish(&cfg.candidates_channel, &candidates(1, 41))
            .unwrap();
        lcm.publish(&cfg.request_channel, &request(4, &[40, 41]))
            .unwrap();
        // One view alone cannot be triangulated.
        lcm.publish(&cfg.request_channel, &request(5, &[41]))
            .unwrap();
        // The node still locates a good request afterwards.
        for k in 0..3 {
            lcm.publish(&cfg.candidates_channel, &candidates(k, 50 + k as i64))
                .unwrap();
        }
        lcm.publish(&cfg.request_channel, &request(6, &[50, 51, 52]))
            .unwrap();
    });
    assert_eq!(answers.len(), 3, "{stats:?}");
    assert_eq!(answers[0].request_id, 4);
    assert_eq!(answers[0].num_hypotheses, 0);
    assert_eq!(answers[1].request_id, 5);
    assert_eq!(answers[1].num_hypotheses, 0);
    assert_eq!(answers[2].request_id, 6);
    assert_near_target(&answers[2], 0.01);
    assert_eq!(stats.undecodable, 2);
    assert_eq!(stats.rejected, 1);
    assert_eq!(stats.failed, 2);
    assert_eq!(stats.timed_out, 0);
}

#[test]
fn bad_config_is_refused() {
    let lcm = Lcm::new("memq://").unwrap();
    let stop = AtomicBool::new(false);
    let cfg = LocatorNodeConfig {
        background: 1.5,
        ..Default::default()
    };
    let e = run_locator(&lcm, &cfg, &stop).unwrap_err();
    assert!(e.to_string().contains("background"), "{e}");
    let cfg = LocatorNodeConfig {
        grid: Some(locate::GridSpec {
            min: [0.0; 3],
            max: [1.0, 1.0, -1.0],
            cell: 0.01,
        }),
        ..Default::default()
    };
    assert!(run_locator(&lcm, &cfg, &stop).is_err());
}

#[test]
fn the_grid_leaves_out_the_arms_own_base_on_both_robots() {
    for name in ["stair1", "stair2"] {
        let robot = kinematics::Robot::load(name).unwrap();
        let grid = nodes::robot_grid(&robot);
        let base = robot
            .link_capsules(&robot.config().driver.home)
            .unwrap()
            .into_iter()
            .find(|c| robot.config().links[c.link].frame == 0)
            .expect("a fixed base link");
        let table = &robot.config().table;
        // The grid lies beyond the base towards the table's centre...
        assert!(
            grid.min[0] >= base.a.x + base.radius,
            "{name}: grid from x = {} but the base reaches {}",
            grid.min[0],
            base.a.x + base.radius
        );
        // ...and still covers the table's centre, where objects stand.
        assert!(
            grid.min[0] < table.centre_xy[0] && table.centre_xy[0] < grid.max[0],
            "{name}"
        );
    }
}
