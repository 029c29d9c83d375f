//! C++ programs on the bus with the stack's processes, over udpm inside a
//! private network namespace (`stair netns`), with message types generated
//! by Debian's `lcm-gen -x` from lcmtypes/stair/*.lcm and Debian's LCM C++
//! API:
//! - tests/cpp/detect_client.cpp publishes a malformed and a good `image_t`;
//!   `stair node detector` must skip the first with an error log and answer
//!   the second with the Rust API's candidates and the camera model copied;
//! - tests/cpp/arm_driver.cpp is driven by Rust publishers (`stair bus
//!   publish`): its `arm_status_t` must reach a trajectory's end point, and a
//!   trajectory that leaves the joint limits must put it in FAULT.

#[path = "../ffi/scene.rs"]
mod scene;

use lcm::Message;
use lcmtypes::stair::{arm_status_t, gripper_command_t, joint_trajectory_t, trajectory_point_t};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const STAIR: &str = env!("CARGO_BIN_EXE_stair");
/// Private to each test's namespace.
const URL: &str = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152";

fn run(cmd: &mut Command) -> Output {
    let line = format!("{cmd:?}");
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("starting {line}: {e} (tests/setup.sh installs the tools)"));
    assert!(
        out.status.success(),
        "{line} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("workspace root")
        .to_path_buf()
}

struct Programs {
    detect_client: PathBuf,
    arm_driver: PathBuf,
}

/// lcm-gen -x on the contract, then both programs against Debian's liblcm.
fn programs() -> &'static Programs {
    static P: OnceLock<Programs> = OnceLock::new();
    P.get_or_init(|| {
        // Not a TempDir: one in a static is never dropped, so each run left
        // its build in /tmp. Here the next run replaces it.
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("lcm-interop");
        let _ = std::fs::remove_dir_all(&dir);
        let gen = dir.join("gen");
        std::fs::create_dir_all(&gen).unwrap();
        let lcm_files: Vec<PathBuf> = std::fs::read_dir(root().join("lcmtypes/stair"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "lcm"))
            .collect();
        run(Command::new("lcm-gen")
            .arg("-x")
            .arg("--cpp-hpath")
            .arg(&gen)
            .args(&lcm_files));
        let flags = run(Command::new("pkg-config").args(["--cflags", "--libs", "lcm"]));
        let flags: Vec<String> = String::from_utf8_lossy(&flags.stdout)
            .split_whitespace()
            .map(str::to_string)
            .collect();
        let build = |name: &str| {
            let exe = dir.join(name);
            run(Command::new("c++")
                .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-O1", "-g"])
                .arg("-isystem")
                .arg(&gen)
                .arg(root().join(format!("tests/cpp/{name}.cpp")))
                .arg("-o")
                .arg(&exe)
                .args(&flags));
            exe
        };
        Programs {
            detect_client: build("detect_client"),
            arm_driver: build("arm_driver"),
        }
    })
}

/// Runs a bash script in a fresh private network namespace.
fn in_netns(script: &str, dir: &Path) -> Output {
    run(Command::new(STAIR)
        .args(["netns", "--", "bash", "-euo", "pipefail", "-c", script])
        .env("STAIR", STAIR)
        .env("URL", URL)
        .env("LCM_DEFAULT_URL", URL)
        .current_dir(dir))
}

#[test]
fn detector_node_answers_a_cpp_lcm_client_with_the_rust_apis_candidates() {
    let p = programs();
    let scene = scene::build();
    let dir = tempfile::tempdir().unwrap();
    let scene_file = scene::write(&scene, dir.path());
    let script = format!(
        "$STAIR node detector --model {model} --image-channel LAB_CAMERA \
           --candidates-channel LAB_CANDIDATES --ready-file ready --max-images 2 \
           --lcm-url \"$URL\" 2> node.err &
         node=$!
         for _ in $(seq 600); do [ -e ready ] && break; sleep 0.05; done
         [ -e ready ] || {{ cat node.err >&2; exit 1; }}
         {client} \"$URL\" LAB_CAMERA LAB_CANDIDATES {scene}
         wait $node
         cat node.err >&2",
        model = scene::model_path().display(),
        client = p.detect_client.display(),
        scene = scene_file.display(),
    );
    let out = in_netns(&script, dir.path());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("skipping image \"lab_camera\" at utime 1: data has"),
        "the malformed image is logged with the reason:\n{stderr}"
    );
    assert!(
        stderr.contains("2 images, 1 published, 1 rejected"),
        "{stderr}"
    );
    assert!(stdout.contains("image_utime 2\n"), "{stdout}");
    assert!(
        stdout.contains(&format!(
            "source lab_camera {}x{} model default",
            scene::WIDTH,
            scene::HEIGHT
        )),
        "{stdout}"
    );
    // The camera model comes back exactly as sent.
    let sent: Vec<f64> = scene::camera_fields(&scene.views[0].camera)
        .split_whitespace()
        .skip(2)
        .map(|x| x.parse().unwrap())
        .collect();
    let echoed: Vec<f64> = stdout
        .lines()
        .find_map(|l| l.strip_prefix("camera "))
        .expect("camera line")
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(sent, echoed);
    // Candidates: exactly the Rust API's for view 0.
    let printed = scene::parse(&stdout);
    assert_eq!(printed.candidates.len(), 1, "{stdout}");
    let want = &scene.views[0].candidates;
    assert_eq!(printed.candidates[0].len(), want.len());
    let mut exact = 0;
    for (g, w) in printed.candidates[0].iter().zip(want) {
        for (a, b) in g.iter().zip([w.u, w.v, w.probability, w.wrist_angle]) {
            scene::close(*a, b, "LCM candidate", &mut exact);
        }
    }
    eprintln!("{exact} of {} numbers bit-identical", 4 * want.len());
}

const JOINTS: [&str; 3] = ["shoulder", "elbow", "wrist"];
const LOWER: [f64; 3] = [-1.0, -2.0, -1.5];
const UPPER: [f64; 3] = [1.0, 0.5, 1.5];

fn json_line<T: Message>(channel: &str, msg: &T) -> String {
    serde_json::json!({"channel": channel, "type": T::TYPE_NAME, "message": msg.to_json()})
        .to_string()
}

fn trajectory(plan_id: i64, points: &[(f64, [f64; 3])]) -> joint_trajectory_t {
    joint_trajectory_t {
        utime: 0,
        plan_id,
        robot: "stair1".into(),
        num_joints: 3,
        joint_names: JOINTS.iter().map(|s| s.to_string()).collect(),
        num_points: points.len() as i32,
        points: points
            .iter()
            .map(|(t, q)| trajectory_point_t {
                time_from_start: *t,
                num_joints: 3,
                positions: q.to_vec(),
                velocities: vec![0.0; 3],
            })
            .collect(),
    }
}

#[test]
fn cpp_arm_driver_tracks_a_trajectory_to_its_end_and_faults_outside_the_limits() {
    let p = programs();
    let dir = tempfile::tempdir().unwrap();
    let end = [0.4, -0.7, 0.9];
    let good = trajectory(
        11,
        &[(0.0, [0.0, 0.0, 0.0]), (0.3, [0.2, -0.3, 0.5]), (0.6, end)],
    );
    // Starts where the first ends, then the elbow goes past its upper limit.
    let bad = trajectory(12, &[(0.0, end), (0.4, [0.4, 0.8, 0.9])]);
    let grip = gripper_command_t {
        utime: 0,
        robot: "stair1".into(),
        opening: 0.05,
        max_force: 10.0,
    };
    std::fs::write(
        dir.path().join("good.jsonl"),
        json_line("STAIR1_TRAJECTORY", &good),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("bad.jsonl"),
        json_line("STAIR1_TRAJECTORY", &bad),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("grip.jsonl"),
        json_line("STAIR1_GRIPPER", &grip),
    )
    .unwrap();
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let script = format!(
        "trap 'cat driver.err >&2' EXIT
         {driver} --lcm-url \"$URL\" --robot stair1 --joints {joints} --lower {lower} \
           --upper {upper} --rate 50 2> driver.err &
         drv=$!
         $STAIR bus listen --url \"$URL\" --channel STAIR1_STATUS --timeout 1 \
           --ready-file listening > status.jsonl &
         lis=$!
         for _ in $(seq 200); do [ -e listening ] && break; sleep 0.05; done
         sleep 0.3
         $STAIR bus publish --url \"$URL\" good.jsonl
         $STAIR bus publish --url \"$URL\" grip.jsonl
         sleep 1.2
         $STAIR bus publish --url \"$URL\" bad.jsonl
         sleep 0.4
         kill -TERM $drv
         wait $drv
         wait $lis",
        driver = p.arm_driver.display(),
        joints = JOINTS.join(","),
        lower = list(&LOWER),
        upper = list(&UPPER),
    );
    let out = in_netns(&script, dir.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("arm_driver: stopped"),
        "clean stop on SIGTERM:\n{stderr}"
    );
    let text = std::fs::read_to_string(dir.path().join("status.jsonl")).unwrap();
    let statuses: Vec<arm_status_t> = text
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            arm_status_t::from_json(&v["message"]).expect("an arm_status_t")
        })
        .collect();
    assert!(statuses.len() > 50, "{} statuses", statuses.len());
    assert!(statuses
        .iter()
        .all(|s| s.robot == "stair1" && s.joint_names == JOINTS));

    // A fixed rate: the median gap between statuses is 20 ms (50 Hz).
    let mut gaps: Vec<i64> = statuses
        .windows(2)
        .map(|w| w[1].utime - w[0].utime)
        .collect();
    gaps.sort_unstable();
    let median = gaps[gaps.len() / 2];
    assert!(
        (15_000..=25_000).contains(&median),
        "median status gap {median} us"
    );

    assert_eq!(statuses[0].state, arm_status_t::STATE_IDLE);
    assert_eq!(statuses[0].positions, vec![0.0; 3]);
    let moving: Vec<&arm_status_t> = statuses
        .iter()
        .filter(|s| s.plan_id == 11 && s.state == arm_status_t::STATE_MOVING)
        .collect();
    assert!(
        moving.len() >= 10,
        "{} MOVING statuses over 0.6 s",
        moving.len()
    );
    // Ideal tracking between waypoints: each joint moves monotonically
    // from the start to the end point (both segments go the same way).
    for w in moving.windows(2) {
        for (j, e) in end.iter().enumerate() {
            let step = w[1].positions[j] - w[0].positions[j];
            assert!(step * e >= -1e-12, "joint {j} went back: {:?}", w);
        }
    }
    let done = statuses
        .iter()
        .find(|s| s.plan_id == 11 && s.state == arm_status_t::STATE_DONE)
        .expect("plan 11 finished");
    assert_eq!(
        done.positions,
        end.to_vec(),
        "the status reaches the end point"
    );
    assert_eq!(done.velocities, vec![0.0; 3]);

    let fault = statuses
        .iter()
        .find(|s| s.state == arm_status_t::STATE_FAULT)
        .expect("the limit-violating plan faults");
    assert_eq!(fault.plan_id, 12);
    assert!(
        fault
            .fault_message
            .contains("point 1: joint elbow position 0.8 outside its limits [-2, 0.5]"),
        "{}",
        fault.fault_message
    );
    assert_eq!(
        fault.positions,
        end.to_vec(),
        "a rejected plan does not move the arm"
    );
    let last = statuses.last().unwrap();
    assert_eq!(last.state, arm_status_t::STATE_FAULT);
    assert!(
        (last.gripper_opening - 0.05).abs() < 1e-12,
        "gripper reached its command: {}",
        last.gripper_opening
    );
}

#[test]
fn the_detector_node_refuses_udpm_outside_a_private_namespace() {
    let out = Command::new(STAIR)
        .args([
            "node",
            "detector",
            "--image-channel",
            "A",
            "--candidates-channel",
            "B",
        ])
        .args(["--lcm-url", URL])
        .env_remove("STAIR_IN_NETNS")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("outside a private network namespace"),
        "{stderr}"
    );
}
