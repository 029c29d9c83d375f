//! `stair spy`: Debian's lcm-spy, with our message types decodable.
//!
//! lcm-spy finds message classes on its classpath by fingerprint, so we build
//! a jar from `lcm-gen --java` on the very `.lcm` files this binary was built
//! from (cached by their content). Debian's `/usr/bin/lcm-spy` passes
//! `-Xincgc`, which OpenJDK 17 refuses, so we start the JVM ourselves.

use anyhow::{bail, Context, Result};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;

const LCM_JAR: &str = "/usr/share/java/lcm.jar";
const JCHART2D_JAR: &str = "/usr/share/java/jchart2d.jar";

#[derive(clap::Args)]
pub struct SpyArgs {
    /// Print the classpath (building the types jar if needed) and exit, for scripts.
    #[arg(long)]
    classpath: bool,
    /// LCM URL to watch (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    lcm_url: Option<String>,
}

fn cache_dir() -> Result<PathBuf> {
    if let Some(d) = std::env::var_os("STAIR_CACHE_DIR") {
        return Ok(PathBuf::from(d));
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return Ok(PathBuf::from(d).join("stair"));
    }
    match std::env::var_os("HOME") {
        Some(h) => Ok(PathBuf::from(h).join(".cache").join("stair")),
        None => bail!("no cache directory: set STAIR_CACHE_DIR, XDG_CACHE_HOME or HOME"),
    }
}

/// FNV-1a over the sources: a cache key that is stable across builds and Rust versions.
fn sources_key() -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for (path, text) in lcmtypes::sources::LCM_SOURCES {
        for b in path.bytes().chain([0]).chain(text.bytes()).chain([0]) {
            h = (h ^ b as u64).wrapping_mul(0x100000001b3);
        }
    }
    format!("{h:016x}")
}

fn run(cmd: &mut Command, what: &str, package: &str) -> Result<()> {
    let out = cmd.output().map_err(|e| {
        anyhow::anyhow!(
            "{what}: could not start {:?} ({e}); install it with apt-get install {package}",
            cmd.get_program()
        )
    })?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// The jar of our message classes, built on first use.
pub fn types_jar() -> Result<PathBuf> {
    let dir = cache_dir()?.join("spy").join(sources_key());
    let jar = dir.join("stair_lcmtypes.jar");
    if jar.is_file() {
        return Ok(jar);
    }
    for (dep, package) in [(LCM_JAR, "liblcm-java")] {
        if !Path::new(dep).is_file() {
            bail!("{dep} is missing: apt-get install {package}");
        }
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let work = tempdir_in(&dir)?;
    let src = work.join("lcm");
    let mut lcm_files = Vec::new();
    for (rel, text) in lcmtypes::sources::LCM_SOURCES {
        let path = src.join(rel);
        std::fs::create_dir_all(path.parent().expect("a file has a parent"))?;
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        lcm_files.push(path);
    }
    let java = work.join("java");
    let classes = work.join("classes");
    std::fs::create_dir_all(&classes)?;
    run(
        Command::new("lcm-gen")
            .arg("--java")
            .arg("--jpath")
            .arg(&java)
            .args(&lcm_files),
        "lcm-gen --java",
        "liblcm-bin",
    )?;
    let mut java_files = Vec::new();
    collect_files(&java, "java", &mut java_files)?;
    run(
        Command::new("javac")
            .arg("-nowarn")
            .arg("-cp")
            .arg(LCM_JAR)
            .arg("-d")
            .arg(&classes)
            .args(&java_files),
        "javac",
        "openjdk-17-jdk-headless",
    )?;
    let tmp_jar = work.join("types.jar");
    run(
        Command::new("jar")
            .arg("cf")
            .arg(&tmp_jar)
            .arg("-C")
            .arg(&classes)
            .arg("."),
        "jar",
        "openjdk-17-jdk-headless",
    )?;
    // Rename into place so a concurrent or interrupted build never leaves a half jar.
    std::fs::rename(&tmp_jar, &jar).with_context(|| format!("installing {}", jar.display()))?;
    let _ = std::fs::remove_dir_all(&work);
    Ok(jar)
}

fn tempdir_in(dir: &Path) -> Result<PathBuf> {
    let work = dir.join(format!("build-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    Ok(work)
}

fn collect_files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.is_dir() {
            collect_files(&path, ext, out)?;
        } else if path.extension().is_some_and(|e| e == ext) {
            out.push(path);
        }
    }
    out.sort();
    Ok(())
}

/// lcm.jar, jchart2d and our types, as lcm-spy needs them.
pub fn classpath() -> Result<String> {
    if !Path::new(JCHART2D_JAR).is_file() {
        bail!("{JCHART2D_JAR} is missing: apt-get install libjchart2d-java");
    }
    let jar = types_jar()?;
    Ok(format!("{LCM_JAR}:{JCHART2D_JAR}:{}", jar.display()))
}

pub fn run_spy(args: &SpyArgs) -> Result<()> {
    let cp = classpath()?;
    if args.classpath {
        println!("{cp}");
        return Ok(());
    }
    let url = match &args.lcm_url {
        Some(u) => u.clone(),
        None => std::env::var(lcm::URL_ENV).unwrap_or_else(|_| lcm::DEFAULT_URL.to_string()),
    };
    tracing::info!("starting lcm-spy on {url}");
    let err = Command::new("java")
        .args([
            "-server",
            "-Djava.net.preferIPv4Stack=true",
            "-Xmx128m",
            "-Xms64m",
            "-ea",
            "-cp",
        ])
        .arg(&cp)
        .arg("lcm.spy.Spy")
        .arg(format!("--lcm-url={url}"))
        .exec();
    Err(err).context("starting java (apt-get install openjdk-17-jre)")
}
