//! `stair spy`: lcm-spy with our types, on OpenJDK 17.

mod common;

use std::process::Command;

#[test]
fn the_classpath_lets_lcm_spy_discover_every_stair_type() {
    let dir = common::tempdir();
    let out = common::stair(&["spy", "--classpath"], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cp = String::from_utf8(out.stdout).unwrap().trim().to_string();
    let entries: Vec<&str> = cp.split(':').collect();
    assert_eq!(entries.len(), 3, "{cp}");
    assert!(entries.contains(&"/usr/share/java/lcm.jar"));
    assert!(entries.contains(&"/usr/share/java/jchart2d.jar"));
    for e in &entries {
        assert!(std::path::Path::new(e).is_file(), "{e} missing");
    }

    // lcm-spy finds message classes with lcm.util.ClassDiscoverer over the
    // classpath; ask it what it sees.
    let src = dir.path().join("Discover.java");
    std::fs::write(
        &src,
        r#"
        public class Discover {
            public static void main(String[] args) {
                lcm.util.ClassDiscoverer.findClasses(new lcm.util.ClassDiscoverer.ClassVisitor() {
                    public void classFound(String jar, Class cls) {
                        try {
                            long fp = cls.getField("LCM_FINGERPRINT").getLong(null);
                            System.out.println(cls.getName() + " " + Long.toHexString(fp));
                        } catch (Exception e) { }
                    }
                });
            }
        }"#,
    )
    .unwrap();
    let javac = Command::new("javac")
        .args(["-cp", &cp, "-d"])
        .arg(dir.path())
        .arg(&src)
        .output()
        .expect("javac (apt-get install openjdk-17-jdk-headless)");
    assert!(
        javac.status.success(),
        "{}",
        String::from_utf8_lossy(&javac.stderr)
    );
    let run = Command::new("java")
        .arg("-cp")
        .arg(format!("{cp}:{}", dir.path().display()))
        .arg("Discover")
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let found = String::from_utf8_lossy(&run.stdout);
    for t in lcmtypes::ALL_TYPES {
        let line = format!("{} {:x}", t.name, t.fingerprint);
        assert!(
            found.lines().any(|l| l == line),
            "lcm-spy would not decode {line}:\n{found}"
        );
    }

    // A second call reuses the cached jar.
    let again = common::stair(&["spy", "--classpath"], dir.path());
    assert_eq!(String::from_utf8(again.stdout).unwrap().trim(), cp);
}

#[test]
fn lcm_spy_starts_and_keeps_running_on_openjdk_17() {
    let dir = common::tempdir();
    // Debian's launcher passes -Xincgc and dies at once on OpenJDK 17; ours
    // must still be up when the timeout stops it (exit status 124).
    let out = common::in_netns(
        r#"
        set +e
        xvfb-run -a timeout 8 "$STAIR" spy > spy.out 2>&1
        echo "status $?"
        "#,
        dir.path(),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let log = std::fs::read_to_string(dir.path().join("spy.out")).unwrap_or_default();
    assert!(stdout.contains("status 124"), "{stdout}\n{log}");
    assert!(!log.contains("Unrecognized VM option"), "{log}");
    assert!(!log.contains("Exception"), "{log}");
}
