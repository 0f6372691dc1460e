//! `hexa deploy up`: a compose deployment started and supervised from the host, so that a
//! container stopped outside Docker's restart policy comes back as a crashed one does.
//!
//! Docker applies a container's restart policy only when its process dies by itself. A
//! `docker kill` or `docker stop` marks the container stopped by its operator, and no policy
//! brings it back. This command runs `compose up -d` and then follows the project's `die`
//! events:
//!
//! * a container Docker is restarting (its own policy applied) is left to Docker;
//! * a container that died with a non-zero status and that Docker left stopped is started
//!   again (`docker start`) when its policy (`on-failure`, `always`, `unless-stopped`) would
//!   have restarted a crash, at most `--max-restarts` times per service;
//! * a container that exited 0 stopped cleanly and stays stopped; one whose policy is `no`
//!   stays down (a shared-memory holder: a new one would be a new IPC namespace; a plant: a
//!   new one would be a new flight);
//! * `--exit-with SERVICE`: once that service's container is down for good, the others are
//!   stopped (`compose stop`) and this exits 0 if it exited 0, else 1. Without it, this
//!   returns once no container of the project runs.
//! * SIGINT or SIGTERM stops the deployment (`compose stop`) and exits 0.
//!
//! Everything goes through the `docker` and compose command lines, as an operator's shell
//! would: no socket is opened and nothing runs inside a container.

use anyhow::{Context, bail};
use hexa_service::StopFlag;
use std::collections::BTreeMap;
use std::io::BufRead;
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
}

/// How long a `docker events` line is waited for before the stop flag and the running
/// containers are looked at again.
const POLL: Duration = Duration::from_millis(200);

/// How often, without `--exit-with`, the project is checked for a running container.
const RUNNING_CHECK: Duration = Duration::from_secs(2);

/// How long `compose stop` gives each container (the logger closes its file on SIGTERM).
const STOP_TIMEOUT_S: &str = "20";

/// One container's death, from `docker events`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Death {
    id: String,
    exit_code: i64,
    service: String,
    name: String,
}

/// The `--format` of the watched events: one line per death, parsed by [`parse_death`].
const EVENT_FORMAT: &str = "{{.Actor.ID}} {{.Actor.Attributes.exitCode}} \
     {{index .Actor.Attributes \"com.docker.compose.service\"}} {{.Actor.Attributes.name}}";

/// A line of [`EVENT_FORMAT`], or `None` when it is not one.
fn parse_death(line: &str) -> Option<Death> {
    let mut words = line.split_whitespace();
    let id = words.next()?.to_string();
    let exit_code = words.next()?.parse().ok()?;
    let service = words.next()?.to_string();
    let name = words.next()?.to_string();
    if words.next().is_some() || id.len() < 12 || !id.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    Some(Death {
        id,
        exit_code,
        service,
        name,
    })
}

/// A container's state after a death, from `docker inspect`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AfterDeath {
    /// Docker is restarting it (its policy applied) or already has.
    DockerRestarts,
    /// Stopped, with a policy that restarts a crash.
    StoppedRestartable,
    /// Stopped, with policy `no`.
    StoppedForGood,
    /// Gone (removed by `compose down` elsewhere).
    Gone,
}

/// What a container's `{{.State.Status}} {{.HostConfig.RestartPolicy.Name}}` means after a
/// death with `exit_code`.
fn after_death(inspected: &str, exit_code: i64) -> AfterDeath {
    let mut words = inspected.split_whitespace();
    let status = words.next().unwrap_or_default();
    let policy = words.next().unwrap_or("no");
    match status {
        "restarting" | "running" => AfterDeath::DockerRestarts,
        "" => AfterDeath::Gone,
        _ if exit_code == 0 => AfterDeath::StoppedForGood,
        _ => match policy {
            "on-failure" | "always" | "unless-stopped" => AfterDeath::StoppedRestartable,
            _ => AfterDeath::StoppedForGood,
        },
    }
}

/// What happened to one service's containers.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    died: u32,
    by_docker: u32,
    by_us: u32,
    left_down: bool,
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

/// `docker events` for the project's container deaths, from `since` on; each line is sent
/// on the returned channel by a reader thread.
fn watch_deaths(project: &str, since: &str) -> anyhow::Result<(Child, mpsc::Receiver<String>)> {
    let mut child = Command::new("docker")
        .args(["events", "--since", since, "--filter"])
        .arg(format!("label=com.docker.compose.project={project}"))
        .args([
            "--filter",
            "type=container",
            "--filter",
            "event=die",
            "--format",
            EVENT_FORMAT,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .context("docker events: could not run docker")?;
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
    tallies: BTreeMap<String, Tally>,
    malformed: u64,
    started: Instant,
}

/// What a death means for the deployment.
enum Next {
    GoOn,
    /// The `--exit-with` service is down for good, with this status.
    End(i64),
}

impl Supervisor<'_> {
    fn say(&self, text: &str) {
        println!(
            "hexa deploy: [{:7.1} s] {text}",
            self.started.elapsed().as_secs_f64()
        );
    }

    fn on_line(&mut self, line: &str) -> anyhow::Result<Next> {
        let Some(d) = parse_death(line) else {
            self.malformed += 1;
            eprintln!("hexa deploy: an event line not understood, ignored: {line:?}");
            return Ok(Next::GoOn);
        };
        self.tallies.entry(d.service.clone()).or_default().died += 1;
        let inspected = Command::new("docker")
            .args([
                "inspect",
                "-f",
                "{{.State.Status}} {{.HostConfig.RestartPolicy.Name}}",
                &d.id,
            ])
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default();
        let is_end = self.args.exit_with.as_deref() == Some(d.service.as_str());
        match after_death(&inspected, d.exit_code) {
            AfterDeath::DockerRestarts => {
                self.tallies.get_mut(&d.service).expect("tallied").by_docker += 1;
                self.say(&format!(
                    "{} ({}) died (exit {}); Docker restarts it (its policy)",
                    d.service, d.name, d.exit_code
                ));
            }
            AfterDeath::StoppedRestartable => {
                let t = self.tallies.get_mut(&d.service).expect("tallied");
                if t.by_us >= self.args.max_restarts {
                    t.left_down = true;
                    let ours = t.by_us;
                    self.say(&format!(
                        "{} ({}) died (exit {}) after {ours} restarts of ours: left down",
                        d.service, d.name, d.exit_code
                    ));
                    return Ok(if is_end {
                        Next::End(d.exit_code)
                    } else {
                        Next::GoOn
                    });
                }
                t.by_us += 1;
                let k = t.by_us;
                let asked = Instant::now();
                if let Err(e) = output(
                    Command::new("docker").args(["start", &d.id]),
                    &format!("starting {} again", d.name),
                ) {
                    t.left_down = true;
                    self.say(&format!(
                        "{} ({}) died (exit {}); {e:#}: left down",
                        d.service, d.name, d.exit_code
                    ));
                    return Ok(if is_end {
                        Next::End(d.exit_code)
                    } else {
                        Next::GoOn
                    });
                }
                self.say(&format!(
                    "{} ({}) died (exit {}) and Docker left it stopped (docker kill or docker \
                     stop): started again in {:.2} s ({k} of {})",
                    d.service,
                    d.name,
                    d.exit_code,
                    asked.elapsed().as_secs_f64(),
                    self.args.max_restarts
                ));
            }
            AfterDeath::StoppedForGood => {
                self.tallies.get_mut(&d.service).expect("tallied").left_down = true;
                let why = if d.exit_code == 0 {
                    "done"
                } else {
                    "its restart policy is `no`: left down"
                };
                self.say(&format!(
                    "{} ({}) stopped (exit {}); {why}",
                    d.service, d.name, d.exit_code
                ));
                if is_end {
                    return Ok(Next::End(d.exit_code));
                }
            }
            AfterDeath::Gone => {
                self.say(&format!("{} ({}) is gone (removed)", d.service, d.name));
                if is_end {
                    return Ok(Next::End(d.exit_code));
                }
            }
        }
        Ok(Next::GoOn)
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
    let (mut events, lines) = watch_deaths(&args.project, &since)?;
    let mut sup = Supervisor {
        args,
        tallies: BTreeMap::new(),
        malformed: 0,
        started: Instant::now(),
    };
    let result = supervise(args, &services, &stop, &lines, &mut sup);
    if !matches!(result, Ok(Some(_))) {
        // Stopped by a signal, or an error: the deployment is stopped too, never left
        // running unsupervised.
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
    let status = compose(args)
        .args(["up", "-d"])
        .stdin(Stdio::null())
        .status()
        .context("compose up: could not run compose")?;
    if !status.success() {
        bail!("compose up -d failed ({status})");
    }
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
                if let Next::End(code) = sup.on_line(&line)? {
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
        if args.exit_with.is_none() && last_check.elapsed() >= RUNNING_CHECK {
            last_check = Instant::now();
            if running(&args.project)? == 0 {
                sup.say("no container of the project runs any more");
                return Ok(None);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_death_line_parses_and_anything_else_does_not() {
        let id = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";
        assert_eq!(
            parse_death(&format!("{id} 137 controller hexa_controller_1")),
            Some(Death {
                id: id.into(),
                exit_code: 137,
                service: "controller".into(),
                name: "hexa_controller_1".into(),
            })
        );
        for bad in [
            "",
            "zzzz 137 controller c",
            &format!("{id} nan controller c"),
            &format!("{id} 137 controller"),
            &format!("{id} 137 controller c extra"),
        ] {
            assert_eq!(parse_death(bad), None, "{bad:?}");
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
        assert_eq!(after_death("", 137), Gone);
    }
}
