//! The Docker Compose driver of the deployment tests (`tests/deploy.rs`): the engine check,
//! the image built with no registry (`deploy/build-image.sh`), and [`Deployment`], one
//! compose project brought up, watched and always taken down (its containers' output kept
//! when a test fails).

use crate::stack::root;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The image the compose files run.
pub const IMAGE: &str = "hexa:local";

/// `docker inspect -f FORMAT ID`, trimmed.
fn inspect(id: &str, format: &str) -> String {
    stdout(&run(
        Command::new("docker").args(["inspect", "-f", format, id])
    ))
}

/// Wall-clock time \[ns since the epoch\].
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock after 1970")
        .as_nanos() as u64
}

/// False (skip) only when `HEXA_SKIP_DOCKER=1`; panics when docker is missing otherwise.
pub fn docker_ready() -> bool {
    if std::env::var("HEXA_SKIP_DOCKER").as_deref() == Ok("1") {
        eprintln!("HEXA_SKIP_DOCKER=1: docker deployment test skipped");
        return false;
    }
    let ok = Command::new("docker")
        .args(["info", "--format", "{{.ServerVersion}}"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        // One line, not a backtrace: what is wrong and how to fix it.
        eprintln!(
            "deploy tests: no Docker engine answers `docker info`: start it (`sudo service docker \
             start` or `sudo systemctl start docker`), or set HEXA_SKIP_DOCKER=1 to skip them"
        );
        std::panic::resume_unwind(Box::new("no Docker engine"));
    }
    IMAGE_BUILT.get_or_init(build_image);
    true
}

static IMAGE_BUILT: OnceLock<()> = OnceLock::new();

/// Builds the image with `deploy/build-image.sh` (no registry; skipped when unchanged).
pub fn build_image() {
    let started = Instant::now();
    let out = run(Command::new("bash")
        .arg(root().join("deploy/build-image.sh"))
        .arg(IMAGE));
    eprintln!(
        "{} ({:.1} s)",
        String::from_utf8_lossy(&out.stdout).trim(),
        started.elapsed().as_secs_f64()
    );
}

/// Runs a command to completion; panics with its output unless it succeeded.
pub fn run(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("spawning a command");
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A command's standard output, trimmed.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// `docker-compose` (Debian's compose v1) or the `docker compose` plugin.
pub fn compose_cmd() -> Vec<String> {
    static CMD: OnceLock<Vec<String>> = OnceLock::new();
    CMD.get_or_init(|| {
        let v1 = Command::new("docker-compose")
            .arg("version")
            .output()
            .is_ok_and(|o| o.status.success());
        if v1 {
            vec!["docker-compose".into()]
        } else {
            vec!["docker".into(), "compose".into()]
        }
    })
    .clone()
}

/// A fresh temporary directory the containers' user (uid 10001) can write to.
pub fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hexa-deploy-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).expect("chmod");
    d
}

/// One compose project: its files, environment and log folder; taken down on drop.
pub struct Deployment {
    /// The compose project name (unique per test process and tag).
    pub project: String,
    args: Vec<String>,
    env: Vec<(String, String)>,
    /// The test's folder (logs, certificates; kept when the test fails).
    pub dir: PathBuf,
    started_s: u64,
    down: bool,
    /// `docker events` of the project's containers dying, watched from the start: dockerd
    /// keeps only its last 256 events for a later `--since` query, which deployments side by
    /// side overrun.
    deaths: Option<std::process::Child>,
    /// `hexa deploy up`, when the project runs under it ([`Deployment::up_supervised`]).
    supervisor: Option<std::process::Child>,
}

impl Deployment {
    /// A project of compose `file` (under `deploy/`) with `env_file`, logging to a fresh folder.
    pub fn new(tag: &str, file: &str, env_file: Option<&str>) -> Self {
        let dir = tmp_dir(tag);
        let project = format!("hexa{}{tag}", std::process::id());
        let mut args = vec![
            "-p".to_string(),
            project.clone(),
            "-f".into(),
            root().join("deploy").join(file).display().to_string(),
        ];
        if let Some(e) = env_file {
            args.push("--env-file".into());
            args.push(root().join("deploy").join(e).display().to_string());
        }
        let logs = dir.join("logs");
        std::fs::create_dir_all(&logs).expect("log dir");
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&logs, std::fs::Permissions::from_mode(0o777)).expect("chmod");
        let env = vec![
            ("HEXA_IMAGE".into(), IMAGE.into()),
            ("HEXA_LOG_DIR".into(), logs.display().to_string()),
            ("HEXA_CERTS".into(), dir.join("certs").display().to_string()),
            // The live view on a free port of the host's loopback (tests run side by side).
            ("HEXA_VIEWER_PUBLISH".into(), "127.0.0.1:".into()),
        ];
        Self {
            project,
            args,
            env,
            dir,
            started_s: now_ns() / 1_000_000_000,
            down: false,
            deaths: None,
            supervisor: None,
        }
    }

    fn deaths_file(&self) -> PathBuf {
        self.dir.join("deaths.txt")
    }

    /// Starts watching the project's containers die (before anything of it starts).
    fn watch_deaths(&mut self) {
        if self.deaths.is_some() {
            return;
        }
        let out = std::fs::File::create(self.deaths_file()).expect("deaths file");
        let child = Command::new("docker")
            .args([
                "events",
                "--since",
                &self.started_s.to_string(),
                "--filter",
                &format!("label=com.docker.compose.project={}", self.project),
                "--filter",
                "event=die",
                "--format",
                "{{.Actor.Attributes.name}} {{.Actor.Attributes.exitCode}}",
            ])
            .stdout(out)
            .spawn()
            .expect("docker events");
        self.deaths = Some(child);
    }

    /// The project's certificate folder.
    pub fn certs(&self) -> PathBuf {
        self.dir.join("certs")
    }

    /// A log file the containers write.
    pub fn log(&self, name: &str) -> PathBuf {
        self.dir.join("logs").join(name)
    }

    /// Test certificates for the router, ground, air and a rogue identity.
    pub fn make_certs(&self) {
        self.make_certs_for(&["ground", "air", "rogue"]);
    }

    /// Test certificates for the router and each of `identities`.
    pub fn make_certs_for(&self, identities: &[&str]) {
        run(Command::new("bash")
            .arg(root().join("deploy/certs.sh"))
            .arg(self.certs())
            .args(identities));
    }

    /// Runs `compose ARGS` on the project.
    pub fn compose(&self, args: &[&str]) -> Output {
        let cmd = compose_cmd();
        run(Command::new(&cmd[0])
            .args(&cmd[1..])
            .args(&self.args)
            .args(args)
            .envs(self.env.iter().map(|(k, v)| (k, v))))
    }

    /// `up -d`: starts every container.
    pub fn up(&mut self) {
        self.watch_deaths();
        self.compose(&["up", "-d", "--no-build"]);
    }

    /// `hexa deploy up --exit-with SERVICE` on the project, in the background (its output in
    /// the test's `supervisor.log`): the deployment comes up, and a container stopped by
    /// `docker kill` is started again.
    pub fn up_supervised(&mut self, exit_with: &str) {
        self.watch_deaths();
        let log = std::fs::File::create(self.supervisor_log()).expect("supervisor log");
        let child = Command::new(crate::hexa_exe())
            .args(["deploy", "up"])
            .args(&self.args)
            .args(["--exit-with", exit_with, "--no-build"])
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("log handle"))
            .stderr(log)
            .spawn()
            .expect("hexa deploy up");
        self.supervisor = Some(child);
        // Up once every service's container runs.
        let deadline = Instant::now() + Duration::from_secs(120);
        while !self.supervisor_output().contains(" up (") {
            if let Some(status) = self
                .supervisor
                .as_mut()
                .and_then(|c| c.try_wait().expect("supervisor"))
            {
                panic!(
                    "{}: hexa deploy up exited {status}:\n{}",
                    self.project,
                    self.supervisor_output()
                );
            }
            assert!(
                Instant::now() < deadline,
                "{}: hexa deploy up not up after 120 s:\n{}",
                self.project,
                self.supervisor_output()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn supervisor_log(&self) -> PathBuf {
        self.dir.join("supervisor.log")
    }

    /// What `hexa deploy up` printed so far.
    pub fn supervisor_output(&self) -> String {
        std::fs::read_to_string(self.supervisor_log()).unwrap_or_default()
    }

    /// Waits (up to `timeout`) for `hexa deploy up` to end; its exit code and output.
    pub fn wait_supervisor(&mut self, timeout: Duration) -> (i32, String) {
        let child = self.supervisor.as_mut().expect("up_supervised first");
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = child.try_wait().expect("supervisor") {
                self.supervisor = None;
                return (status.code().unwrap_or(-1), self.supervisor_output());
            }
            assert!(
                Instant::now() < deadline,
                "{}: hexa deploy up still running after {timeout:?}:\n{}",
                self.project,
                self.supervisor_output()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// The host pid of `service`'s main process.
    pub fn pid(&self, service: &str) -> String {
        inspect(&self.container(service), "{{.State.Pid}}")
    }

    /// `docker kill` of `service`'s container (SIGKILL, an operator's stop to Docker); returns
    /// the wall time.
    pub fn docker_kill(&self, service: &str) -> u64 {
        let id = self.container(service);
        let at = now_ns();
        run(Command::new("docker").args(["kill", &id]));
        at
    }

    /// Waits (up to `timeout`) until `service`'s container runs a process other than
    /// `old_pid`; returns the wall time it was seen running.
    pub fn wait_running_again(&self, service: &str, old_pid: &str, timeout: Duration) -> u64 {
        let id = self.container(service);
        let deadline = Instant::now() + timeout;
        loop {
            let s = inspect(&id, "{{.State.Status}} {{.State.Pid}}");
            if s.strip_prefix("running ").is_some_and(|pid| pid != old_pid) {
                return now_ns();
            }
            assert!(
                Instant::now() < deadline,
                "{}: {service} not running again after {timeout:?}: {s}\n{}",
                self.project,
                self.supervisor_output()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Where the host publishes `service`'s container port `port` (`HOST:PORT`).
    pub fn published(&self, service: &str, port: u16) -> String {
        let addr = stdout(&self.compose(&["port", service, &port.to_string()]));
        assert!(
            addr.contains(':'),
            "{}: {service}:{port} is not published ({addr:?})",
            self.project
        );
        addr.trim().to_string()
    }

    /// The container id of a service.
    pub fn container(&self, service: &str) -> String {
        let id = stdout(&self.compose(&["ps", "-q", service]));
        assert!(
            !id.is_empty(),
            "{}: no container for {service}",
            self.project
        );
        id
    }

    /// Every container of the project: (name, status, exit code).
    pub fn states(&self) -> Vec<(String, String, i64)> {
        let ids = stdout(&self.compose(&["ps", "-q"]));
        let mut out = Vec::new();
        for id in ids.lines().filter(|l| !l.is_empty()) {
            let s = inspect(id, "{{.Name}} {{.State.Status}} {{.State.ExitCode}}");
            let mut p = s.split_whitespace();
            let name = p.next().unwrap_or_default().trim_start_matches('/').into();
            let status = p.next().unwrap_or_default().into();
            let code = p.next().and_then(|c| c.parse().ok()).unwrap_or(-1);
            out.push((name, status, code));
        }
        out
    }

    /// Waits (up to `timeout`) for a service's container to exit; its exit code.
    pub fn wait_exit(&self, service: &str, timeout: Duration) -> i64 {
        let id = self.container(service);
        let deadline = Instant::now() + timeout;
        loop {
            let s = inspect(&id, "{{.State.Status}} {{.State.ExitCode}}");
            if let Some(code) = s.strip_prefix("exited ") {
                return code.parse().expect("exit code");
            }
            assert!(
                Instant::now() < deadline,
                "{}: {service} still {s} after {timeout:?}",
                self.project
            );
            std::thread::sleep(Duration::from_secs(1));
        }
    }

    /// `compose down`: the exit code of every container that stopped during the test, read
    /// from the engine's `die` events (the containers are gone afterwards).
    pub fn down(&mut self) -> Vec<(String, i64)> {
        if let Some(mut supervisor) = self.supervisor.take() {
            let _ = supervisor.kill();
            let _ = supervisor.wait();
        }
        // Every container's output, kept with the logs (a failed test keeps its folder).
        let logs = self.compose(&["logs", "--no-color", "--timestamps"]);
        let _ = std::fs::write(self.dir.join("compose.log"), &logs.stdout);
        self.compose(&["down", "-v", "--timeout", "20"]);
        self.down = true;
        // The last deaths reach the watcher within moments of `down`.
        std::thread::sleep(Duration::from_secs(1));
        if let Some(mut watcher) = self.deaths.take() {
            let _ = watcher.kill();
            let _ = watcher.wait();
        }
        std::fs::read_to_string(self.deaths_file())
            .unwrap_or_default()
            .lines()
            .filter_map(|l| {
                let (n, c) = l.rsplit_once(' ')?;
                Some((n.to_string(), c.parse().ok()?))
            })
            .collect()
    }

    /// `down`, then every container must have exited 0.
    pub fn down_all_zero(&mut self, expected: usize) {
        let exits = self.down();
        eprintln!("figure {} exit codes: {exits:?}", self.project);
        assert_eq!(
            exits.len(),
            expected,
            "{}: die events {exits:?}",
            self.project
        );
        assert!(
            exits.iter().all(|(_, c)| *c == 0),
            "{}: a container exited non-zero: {exits:?}",
            self.project
        );
    }

    /// Kills `service`'s main process with SIGKILL from the host, as a crash or the kernel's
    /// OOM killer does; returns the wall time. (Not `docker kill`: Docker counts that as an
    /// operator's stop and never restarts the container.)
    pub fn crash(&self, service: &str) -> u64 {
        let pid = self.pid(service);
        let at = now_ns();
        run(Command::new("kill").args(["-KILL", pid.trim()]));
        at
    }

    /// Waits (up to `timeout`) until `service`'s container has been restarted `times` times
    /// and runs again; returns the wall time it was seen running.
    pub fn wait_restarted(&self, service: &str, times: u32, timeout: Duration) -> u64 {
        let id = self.container(service);
        let deadline = Instant::now() + timeout;
        loop {
            let s = inspect(&id, "{{.RestartCount}} {{.State.Status}}");
            let mut p = s.split_whitespace();
            let count: u32 = p.next().and_then(|c| c.parse().ok()).unwrap_or(0);
            if count >= times && p.next() == Some("running") {
                return now_ns();
            }
            assert!(
                Instant::now() < deadline,
                "{}: {service} not restarted after {timeout:?}: {s}",
                self.project
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// `down`, then: `expected` containers, each of `crashed` died once by SIGKILL (137) and
    /// then exited 0 at the end, every other container exited 0.
    pub fn down_after_crashes(&mut self, expected: usize, crashed: &[&str]) {
        let exits = self.down();
        eprintln!("figure {} exit codes: {exits:?}", self.project);
        for service in crashed {
            let tag = format!("_{service}_");
            let mut codes: Vec<i64> = exits
                .iter()
                .filter(|(n, _)| n.contains(&tag))
                .map(|(_, c)| *c)
                .collect();
            codes.sort_unstable();
            assert_eq!(
                codes,
                [0, 137],
                "{}: {service} died {codes:?}",
                self.project
            );
        }
        assert_eq!(
            exits.len(),
            expected + crashed.len(),
            "{}: die events {exits:?}",
            self.project
        );
        assert!(
            exits.iter().all(|(n, c)| *c == 0
                || (*c == 137 && crashed.iter().any(|s| n.contains(&format!("_{s}_"))))),
            "{}: a container exited non-zero: {exits:?}",
            self.project
        );
    }

    /// Runs a one-off container of the image on one of the project's networks.
    pub fn docker_run(&self, network: &str, certs: &Path, args: &[&str]) -> Output {
        Command::new("docker")
            .args(["run", "--rm", "--network"])
            .arg(format!("{}_{network}", self.project))
            .arg("-v")
            .arg(format!("{}:/etc/hexa/certs:ro", certs.display()))
            .arg(IMAGE)
            .args(args)
            .output()
            .expect("docker run")
    }
}

impl Drop for Deployment {
    fn drop(&mut self) {
        if let Some(mut supervisor) = self.supervisor.take() {
            let _ = supervisor.kill();
            let _ = supervisor.wait();
        }
        if let Some(mut watcher) = self.deaths.take() {
            let _ = watcher.kill();
            let _ = watcher.wait();
        }
        if self.down {
            if !std::thread::panicking() {
                // Passed: the logs and test keys go; a failure keeps them for a look.
                let _ = std::fs::remove_dir_all(&self.dir);
            }
            return;
        }
        let cmd = compose_cmd();
        let base = || {
            let mut c = Command::new(&cmd[0]);
            c.args(&cmd[1..])
                .args(&self.args)
                .envs(self.env.iter().map(|(k, v)| (k, v)));
            c
        };
        if std::thread::panicking() {
            // Every container's whole output stays in the failed test's folder.
            if let Ok(logs) = base().args(["logs", "--no-color", "--timestamps"]).output() {
                let _ = std::fs::write(self.dir.join("compose.log"), &logs.stdout);
            }
            let _ = base().args(["logs", "--no-color", "--tail", "20"]).status();
        }
        let _ = base()
            .args(["down", "-v", "--timeout", "5"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
}
