//! `hexa deploy up`: a compose deployment started and supervised from the host, so that a
//! container stopped outside Docker's restart policy comes back as a crashed one does.
//!
//! Docker applies a container's restart policy only when its process dies by itself. A
//! `docker kill` marks the container stopped by its operator, and no policy brings it back.
//! This command runs `compose up -d` and then follows the `die` and `stop` events of the
//! containers that `up` started:
//!
//! * a container Docker is restarting (its own policy applied) is left to Docker;
//! * a container that died with a non-zero status and that Docker left stopped is started
//!   again (`docker start`) when its policy (`on-failure`, `always`, `unless-stopped`) would
//!   have restarted a crash, at most `--max-restarts` times per service: a `docker kill`;
//! * a container stopped with `docker stop` (its `die` followed by a `stop` event within
//!   [`STOP_WINDOW`]) is its operator's wish and stays stopped, whatever its status;
//! * a container that exited 0 stays stopped; one whose policy is `no` stays down (a
//!   shared-memory holder: a new one would be a new IPC namespace; a plant: a new one would
//!   be a new flight);
//! * `--exit-with SERVICE`: once that service's container is down for good, the others are
//!   stopped (`compose stop`) and this exits 0 if it exited 0, else 1. Without it, this
//!   returns once no container of the project runs.
//! * SIGINT or SIGTERM stops the deployment (`compose stop`) and exits 0.
//!
//! Everything goes through the `docker` and compose command lines, as an operator's shell
//! would: no socket is opened and nothing runs inside a container.

use anyhow::{Context, bail};
use hexa_service::StopFlag;
use std::collections::{BTreeMap, HashSet};
use std::io::{BufRead, Write as _};
use std::os::unix::process::CommandExt as _;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// `hexa deploy up`.
#[derive(Debug, clap::Args)]
pub struct DeployUpArgs {
    /// The compose file (e.g. deploy/compose.yaml).
    #[arg(short = 'f', long = "file", value_name = "FILE")]
    pub file: PathBuf,
    /// The compose project's name (compose's `-p`; its containers carry it as a label).
    #[arg(short = 'p', long, default_value = "hexa")]
    pub project: String,
    /// An env file for compose (`--env-file`, e.g. deploy/split-ground.env).
    #[arg(long, value_name = "FILE")]
    pub env_file: Option<PathBuf>,
    /// The service whose end ends the deployment (e.g. plant-sim: the flight). Without it,
    /// this returns once no container of the project runs.
    #[arg(long, value_name = "SERVICE")]
    pub exit_with: Option<String>,
    /// Restarts per service made by this command (Docker's own are not counted).
    #[arg(long, default_value_t = 3)]
    pub max_restarts: u32,
    /// Never build an image (compose's `up --no-build`): a missing image is an error.
    #[arg(long)]
    pub no_build: bool,
}

/// How long a `docker events` line is waited for before the stop flag, the pending deaths
/// and the running containers are looked at again.
const POLL: Duration = Duration::from_millis(100);

/// How long after a death a `stop` event makes it an operator's `docker stop` (Docker emits
/// it right after the `die`).
pub const STOP_WINDOW: Duration = Duration::from_millis(500);

/// How often, without `--exit-with`, the project is checked for a running container.
const RUNNING_CHECK: Duration = Duration::from_secs(2);

/// How long `compose stop` gives each container (the logger closes its file on SIGTERM).
const STOP_TIMEOUT_S: &str = "20";

/// What happened to a container, from `docker events`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Action {
    /// Its main process ended, with this status.
    Die(i64),
    /// `docker stop` (or compose's) stopped it.
    Stop,
}

/// One event of a container.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Event {
    action: Action,
    id: String,
    service: String,
    name: String,
}

/// The `--format` of the watched events, `|`-separated (an absent attribute reads
/// `<no value>`), parsed by [`parse_event`].
const EVENT_FORMAT: &str = "{{.Action}}|{{.Actor.ID}}|{{.Actor.Attributes.exitCode}}|\
     {{index .Actor.Attributes \"com.docker.compose.service\"}}|{{.Actor.Attributes.name}}";

/// A line of [`EVENT_FORMAT`], or `None` when it is not one.
fn parse_event(line: &str) -> Option<Event> {
    let fields: Vec<&str> = line.trim().split('|').collect();
    let [action, id, exit_code, service, name] = fields[..] else {
        return None;
    };
    if id.len() < 12 || !id.bytes().all(|b| b.is_ascii_hexdigit()) || service.is_empty() {
        return None;
    }
    let action = match action {
        "die" => Action::Die(exit_code.parse().ok()?),
        "stop" => Action::Stop,
        _ => return None,
    };
    Some(Event {
        action,
        id: id.to_string(),
        service: service.to_string(),
        name: name.to_string(),
    })
}

/// A container's state after a death, from `docker inspect`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AfterDeath {
    /// Docker is restarting it (its policy applied) or already has.
    DockerRestarts,
    /// Stopped, with a policy that restarts a crash.
    StoppedRestartable,
    /// Stopped with status 0, or with policy `no`.
    StoppedForGood,
}

/// What a container's `{{.State.Status}} {{.HostConfig.RestartPolicy.Name}}` means after a
/// death with `exit_code`.
fn after_death(inspected: &str, exit_code: i64) -> AfterDeath {
    let mut words = inspected.split_whitespace();
    let status = words.next().unwrap_or_default();
    let policy = words.next().unwrap_or("no");
    match status {
        "restarting" | "running" => AfterDeath::DockerRestarts,
        _ if exit_code == 0 => AfterDeath::StoppedForGood,
        _ => match policy {
            "on-failure" | "always" | "unless-stopped" => AfterDeath::StoppedRestartable,
            _ => AfterDeath::StoppedForGood,
        },
    }
}

/// `docker inspect` of a container after its death: `Ok(None)` when it no longer exists.
fn inspect_after_death(id: &str) -> anyhow::Result<Option<String>> {
    let mut last = String::new();
    for _ in 0..3 {
        let out = Command::new("docker")
            .args([
                "inspect",
                "-f",
                "{{.State.Status}} {{.HostConfig.RestartPolicy.Name}}",
                id,
            ])
            .stdin(Stdio::null())
            .output()
            .context("docker inspect: could not run docker")?;
        if out.status.success() {
            return Ok(Some(String::from_utf8_lossy(&out.stdout).into_owned()));
        }
        last = String::from_utf8_lossy(&out.stderr).trim().to_string();
        if last.contains("No such") {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    bail!("docker inspect {id}: {last}")
}

/// What happened to one service's containers.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    died: u32,
    by_docker: u32,
    by_us: u32,
    left_down: u32,
}

/// The compose command line of the project: `docker-compose` (compose v1) when it runs,
/// else the `docker compose` plugin, with `-p`, `-f` and `--env-file`.
fn compose(args: &DeployUpArgs) -> Command {
    static V1: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let v1 = *V1.get_or_init(|| {
        Command::new("docker-compose")
            .arg("version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    });
    let mut cmd = if v1 {
        Command::new("docker-compose")
    } else {
        let mut c = Command::new("docker");
        c.arg("compose");
        c
    };
    cmd.arg("-p").arg(&args.project).arg("-f").arg(&args.file);
    if let Some(e) = &args.env_file {
        cmd.arg("--env-file").arg(e);
    }
    cmd
}

/// Runs a command to completion; its stdout, or an error with its stderr.
fn output(cmd: &mut Command, what: &str) -> anyhow::Result<String> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("{what}: could not run {:?}", cmd.get_program()))?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Checks the arguments before anything starts: the files exist, the project name is one
/// compose accepts, `--exit-with` is one of the file's services.
fn check(args: &DeployUpArgs) -> anyhow::Result<Vec<String>> {
    if !args.file.is_file() {
        bail!("--file {}: no such compose file", args.file.display());
    }
    if let Some(e) = &args.env_file
        && !e.is_file()
    {
        bail!("--env-file {}: no such file", e.display());
    }
    let name_ok = !args.project.is_empty()
        && args
            .project
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_');
    if !name_ok {
        bail!(
            "--project {:?}: a compose project name is lower-case letters, digits, '-' and '_'",
            args.project
        );
    }
    let services: Vec<String> = output(
        compose(args).args(["config", "--services"]),
        &format!("reading {}", args.file.display()),
    )?
    .lines()
    .map(str::trim)
    .filter(|l| !l.is_empty())
    .map(String::from)
    .collect();
    if let Some(s) = &args.exit_with
        && !services.contains(s)
    {
        bail!(
            "--exit-with {s:?} is not a service of {} ({})",
            args.file.display(),
            services.join(", ")
        );
    }
    Ok(services)
}

/// `docker events` for the project's container deaths and stops, from `since` on; each line
/// is sent on the returned channel by a reader thread. The child dies with this process.
fn watch_events(project: &str, since: &str) -> anyhow::Result<(Child, mpsc::Receiver<String>)> {
    let mut cmd = Command::new("docker");
    cmd.args(["events", "--since", since, "--filter"])
        .arg(format!("label=com.docker.compose.project={project}"))
        .args([
            "--filter",
            "type=container",
            "--filter",
            "event=die",
            "--filter",
            "event=stop",
            "--format",
            EVENT_FORMAT,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped());
    // SAFETY: prctl is async-signal-safe and touches no memory of this process; a
    // supervisor killed with SIGKILL must not leave its watcher running.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn().context("docker events: could not run docker")?;
    let stdout = child.stdout.take().context("docker events: no stdout")?;
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Ok((child, rx))
}

/// The ids of the project's containers (`compose ps -q`), running or not.
fn project_containers(args: &DeployUpArgs) -> anyhow::Result<HashSet<String>> {
    Ok(output(compose(args).args(["ps", "-q"]), "compose ps")?
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect())
}

/// The number of the project's containers running now.
fn running(project: &str) -> anyhow::Result<usize> {
    Ok(output(
        Command::new("docker")
            .args(["ps", "-q", "--filter"])
            .arg(format!("label=com.docker.compose.project={project}")),
        "docker ps",
    )?
    .lines()
    .filter(|l| !l.trim().is_empty())
    .count())
}

/// The supervisor's state while the deployment runs.
struct Supervisor<'a> {
    args: &'a DeployUpArgs,
    /// The containers `up` started: deaths of any other (an earlier deployment's, removed by
    /// `up`) are not ours to handle.
    ours: HashSet<String>,
    /// Deaths to act on once [`STOP_WINDOW`] has passed without a `stop` event.
    pending: Vec<(Event, i64, Instant)>,
    tallies: BTreeMap<String, Tally>,
    malformed: u64,
    started: Instant,
}

/// What an event means for the deployment.
enum Next {
    GoOn,
    /// The `--exit-with` service is down for good, with this status.
    End(i64),
}

impl Supervisor<'_> {
    /// One line on stdout; a closed stdout (a pipe whose reader went) never stops the
    /// supervision or the deployment's stop.
    fn say(&self, text: &str) {
        let _ = writeln!(
            std::io::stdout(),
            "hexa deploy: [{:7.1} s] {text}",
            self.started.elapsed().as_secs_f64()
        );
    }

    fn tally(&mut self, service: &str) -> &mut Tally {
        self.tallies.entry(service.to_string()).or_default()
    }

    fn is_end(&self, e: &Event) -> bool {
        self.args.exit_with.as_deref() == Some(e.service.as_str())
    }

    fn on_line(&mut self, line: &str) -> Next {
        let Some(e) = parse_event(line) else {
            self.malformed += 1;
            let _ = writeln!(
                std::io::stderr(),
                "hexa deploy: an event line not understood, ignored: {line:?}"
            );
            return Next::GoOn;
        };
        // Compared by prefix: a compose version may print ids shortened.
        let ours = self
            .ours
            .iter()
            .any(|o| e.id.starts_with(o.as_str()) || o.starts_with(e.id.as_str()));
        if !ours {
            return Next::GoOn;
        }
        match e.action {
            Action::Stop => {
                let Some(k) = self.pending.iter().position(|(p, _, _)| p.id == e.id) else {
                    return Next::GoOn;
                };
                let (e, code, _) = self.pending.remove(k);
                self.tally(&e.service).left_down += 1;
                self.say(&format!(
                    "{} ({}) stopped by `docker stop` (exit {code}): its operator's, left stopped",
                    e.service, e.name
                ));
                if self.is_end(&e) {
                    return Next::End(code);
                }
                Next::GoOn
            }
            Action::Die(code) => self.on_death(e, code),
        }
    }

    fn on_death(&mut self, e: Event, code: i64) -> Next {
        self.tally(&e.service).died += 1;
        let inspected = match inspect_after_death(&e.id) {
            Ok(Some(s)) => s,
            Ok(None) => {
                self.say(&format!("{} ({}) is gone (removed)", e.service, e.name));
                return if self.is_end(&e) {
                    Next::End(code)
                } else {
                    Next::GoOn
                };
            }
            Err(err) => {
                self.say(&format!(
                    "{} ({}) died (exit {code}), and {err:#}: left to Docker",
                    e.service, e.name
                ));
                return Next::GoOn;
            }
        };
        match after_death(&inspected, code) {
            AfterDeath::DockerRestarts => {
                self.tally(&e.service).by_docker += 1;
                self.say(&format!(
                    "{} ({}) died (exit {code}); Docker restarts it (its policy)",
                    e.service, e.name
                ));
                Next::GoOn
            }
            AfterDeath::StoppedRestartable => {
                self.pending.push((e, code, Instant::now() + STOP_WINDOW));
                Next::GoOn
            }
            AfterDeath::StoppedForGood => {
                self.tally(&e.service).left_down += 1;
                let why = if code == 0 {
                    "done"
                } else {
                    "its restart policy is `no`: left down"
                };
                self.say(&format!(
                    "{} ({}) stopped (exit {code}); {why}",
                    e.service, e.name
                ));
                if self.is_end(&e) {
                    Next::End(code)
                } else {
                    Next::GoOn
                }
            }
        }
    }

    /// Starts again every pending death whose [`STOP_WINDOW`] passed without a `stop`.
    fn restart_due(&mut self) -> Next {
        let now = Instant::now();
        let (due, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|(_, _, at)| *at <= now);
        self.pending = later;
        for (e, code, _) in due {
            if let Next::End(code) = self.restart(&e, code) {
                return Next::End(code);
            }
        }
        Next::GoOn
    }

    fn restart(&mut self, e: &Event, code: i64) -> Next {
        let max = self.args.max_restarts;
        let ours = self.tally(&e.service).by_us;
        let left_down = |sup: &mut Self, why: String| {
            sup.tally(&e.service).left_down += 1;
            sup.say(&format!(
                "{} ({}) died (exit {code}); {why}: left down",
                e.service, e.name
            ));
            if sup.is_end(e) {
                Next::End(code)
            } else {
                Next::GoOn
            }
        };
        if ours >= max {
            return left_down(self, format!("started again {ours} times already"));
        }
        let asked = Instant::now();
        if let Err(err) = output(
            Command::new("docker").args(["start", &e.id]),
            &format!("starting {} again", e.name),
        ) {
            return left_down(self, format!("{err:#}"));
        }
        self.tally(&e.service).by_us += 1;
        self.say(&format!(
            "{} ({}) died (exit {code}) and Docker left it stopped (docker kill): started \
             again in {:.2} s ({} of {max})",
            e.service,
            e.name,
            asked.elapsed().as_secs_f64(),
            ours + 1
        ));
        Next::GoOn
    }

    fn summary(&self) {
        let mut parts = Vec::new();
        for (service, t) in &self.tallies {
            let mut what = format!("{service}: died {}", t.died);
            if t.by_docker > 0 {
                what += &format!(", restarted by Docker {}", t.by_docker);
            }
            if t.by_us > 0 {
                what += &format!(", started again here {}", t.by_us);
            }
            if t.left_down > 0 && t.died > 0 {
                what += ", then left down";
            }
            parts.push(what);
        }
        if parts.is_empty() {
            parts.push("no container died while supervised".into());
        }
        if self.malformed > 0 {
            parts.push(format!("{} event lines not understood", self.malformed));
        }
        self.say(&format!("summary: {}", parts.join("; ")));
    }
}

/// Runs `hexa deploy up`.
pub fn run(args: &DeployUpArgs) -> anyhow::Result<ExitCode> {
    let services = check(args)?;
    let stop = StopFlag::install()?;
    let since = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .context("the clock is before 1970")?;
    let since = format!("{}.{:09}", since.as_secs(), since.subsec_nanos());
    let (mut events, lines) = watch_events(&args.project, &since)?;
    let mut sup = Supervisor {
        args,
        ours: HashSet::new(),
        pending: Vec::new(),
        tallies: BTreeMap::new(),
        malformed: 0,
        started: Instant::now(),
    };
    let result = supervise(args, &services, &stop, &lines, &mut sup);
    if !matches!(result, Ok(Some(_))) {
        // Stopped by a signal, or an error: the deployment is stopped too.
        sup.say("stopping the deployment");
    }
    let stopped = output(
        compose(args).args(["stop", "--timeout", STOP_TIMEOUT_S]),
        "compose stop",
    );
    let _ = events.kill();
    let _ = events.wait();
    sup.summary();
    let code = result?;
    stopped?;
    Ok(match code {
        Some(0) | None => ExitCode::SUCCESS,
        Some(_) => ExitCode::FAILURE,
    })
}

/// Brings the project up and watches it; `Some(status)` when the `--exit-with` service ended,
/// `None` when a signal stopped it or nothing runs any more.
fn supervise(
    args: &DeployUpArgs,
    services: &[String],
    stop: &StopFlag,
    lines: &mpsc::Receiver<String>,
    sup: &mut Supervisor<'_>,
) -> anyhow::Result<Option<i64>> {
    let mut up = compose(args);
    up.args(["up", "-d"]);
    if args.no_build {
        up.arg("--no-build");
    }
    let status = up
        .stdin(Stdio::null())
        .status()
        .context("compose up: could not run compose")?;
    if !status.success() {
        bail!("compose up -d failed ({status})");
    }
    sup.ours = project_containers(args)?;
    sup.say(&format!(
        "{} up ({} services: {}); a container that dies non-zero is started again by its \
         restart policy, a `docker kill` included{}",
        args.project,
        services.len(),
        services.join(", "),
        args.exit_with
            .as_deref()
            .map(|s| format!("; the deployment ends with {s}"))
            .unwrap_or_default()
    ));
    let mut last_check = Instant::now();
    loop {
        if stop.is_set() {
            return Ok(None);
        }
        match lines.recv_timeout(POLL) {
            Ok(line) => {
                if let Next::End(code) = sup.on_line(&line) {
                    return Ok(Some(code));
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                if stop.is_set() {
                    return Ok(None);
                }
                bail!("docker events ended: is the Docker engine still running?");
            }
        }
        if let Next::End(code) = sup.restart_due() {
            return Ok(Some(code));
        }
        if args.exit_with.is_none()
            && sup.pending.is_empty()
            && last_check.elapsed() >= RUNNING_CHECK
        {
            last_check = Instant::now();
            // A death may still be on its way: nothing running and nothing heard for a
            // while is the end.
            if running(&args.project)? == 0 {
                match lines.recv_timeout(RUNNING_CHECK) {
                    Ok(line) => {
                        if let Next::End(code) = sup.on_line(&line) {
                            return Ok(Some(code));
                        }
                    }
                    Err(_) => {
                        sup.say("no container of the project runs any more");
                        return Ok(None);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ID: &str = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

    #[test]
    fn an_event_line_parses_and_anything_else_does_not() {
        assert_eq!(
            parse_event(&format!("die|{ID}|137|controller|hexa_controller_1")),
            Some(Event {
                action: Action::Die(137),
                id: ID.into(),
                service: "controller".into(),
                name: "hexa_controller_1".into(),
            })
        );
        assert_eq!(
            parse_event(&format!("stop|{ID}|<no value>|logger|hexa_logger_1")).map(|e| e.action),
            Some(Action::Stop)
        );
        for bad in [
            String::new(),
            "die|zzzz|137|controller|c".into(),
            format!("die|{ID}|nan|controller|c"),
            format!("die|{ID}|<no value>|controller|c"),
            format!("die|{ID}|137|controller"),
            format!("die|{ID}|137|controller|c|extra"),
            format!("start|{ID}|137|controller|c"),
            format!("die|{ID}|137||c"),
        ] {
            assert_eq!(parse_event(&bad), None, "{bad:?}");
        }
    }

    #[test]
    fn a_stopped_container_is_started_again_only_by_a_policy_that_restarts_a_crash() {
        use AfterDeath::*;
        assert_eq!(after_death("restarting on-failure", 137), DockerRestarts);
        assert_eq!(after_death("running always", 1), DockerRestarts);
        assert_eq!(after_death("exited on-failure", 137), StoppedRestartable);
        assert_eq!(
            after_death("exited unless-stopped", 143),
            StoppedRestartable
        );
        assert_eq!(after_death("exited on-failure", 0), StoppedForGood);
        assert_eq!(after_death("exited no", 137), StoppedForGood);
        assert_eq!(after_death("exited", 137), StoppedForGood);
    }
}
