//! The four services as real processes in a domain of their own, started, killed, stopped and
//! continued one by one by a fault test (`tests/faults.rs`, `tests/soak.rs`): the test is the
//! supervisor, so it knows each fault's moment.

use crate::{Proc, hexa_exe};
pub use hexa::launch::ServiceName;
use hexa::launch::StackSpec;
use hexa_service::Clock;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The services in start order (the plant last: its clock starts when the others listen).
pub const SERVICES: [ServiceName; 4] = ServiceName::START_ORDER;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The paper's scenario.
pub fn paper_sim() -> PathBuf {
    root().join("deploy/scenarios/paper-sim.toml")
}

/// A fresh temporary directory for one test.
pub fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hexa-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

/// How a stack runs.
#[derive(Debug, Clone)]
pub struct StackOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Real-time speed-up.
    pub speed: f64,
    /// Extra flags per service.
    pub extra: BTreeMap<ServiceName, Vec<String>>,
}

impl Default for StackOptions {
    fn default() -> Self {
        Self {
            scenario: paper_sim(),
            speed: 2.0,
            extra: BTreeMap::new(),
        }
    }
}

/// Running services of one domain.
pub struct Stack {
    /// The iceoryx2 domain.
    pub domain: String,
    /// The test's directory (logs).
    pub dir: PathBuf,
    spec: StackSpec,
    procs: BTreeMap<ServiceName, Proc>,
}

impl Stack {
    /// An empty stack in a new domain (nothing started).
    pub fn new(tag: &str, opts: StackOptions) -> Self {
        let dir = tmp_dir(tag);
        let domain = crate::unique(tag);
        let spec = StackSpec {
            scenario: opts.scenario,
            clock: Clock::Realtime,
            speed: opts.speed,
            domain: domain.clone(),
            log: dir.join("log.mcap"),
            record_scenario: false,
            extra: opts.extra,
            live: None,
        };
        Self {
            domain,
            dir,
            spec,
            procs: BTreeMap::new(),
        }
    }

    /// Starts every service in [`SERVICES`] order.
    pub fn start_all(&mut self) {
        for s in SERVICES {
            self.start(s);
        }
    }

    /// The command line of a service.
    pub fn args(&self, name: ServiceName) -> Vec<String> {
        self.spec.argv(name)
    }

    /// Starts (or restarts) `name` and waits for its `ready` line, which it returns.
    pub fn start(&mut self, name: ServiceName) -> String {
        assert!(!self.procs.contains_key(&name), "{name} is already running");
        let mut p = Proc::spawn_exe(&hexa_exe(), name.as_str(), &self.args(name)).expect("spawn");
        let line = p
            .wait_line("ready", Duration::from_secs(60))
            .unwrap_or_else(|e| panic!("{name} ready: {e:#}"));
        self.procs.insert(name, p);
        line
    }

    /// Waits for a line of `name`'s stdout starting with `prefix` (lines before it are read
    /// and passed over).
    pub fn wait_line(&mut self, name: ServiceName, prefix: &str, timeout: Duration) -> String {
        let p = self.procs.get_mut(&name).expect("running");
        p.wait_line(prefix, timeout)
            .unwrap_or_else(|e| panic!("{name}: a line starting {prefix:?}: {e:#}"))
    }

    /// SIGKILL: no chance to clean up.
    pub fn kill(&mut self, name: ServiceName) {
        let p = self.procs.remove(&name).expect("running");
        p.kill().expect("SIGKILL");
    }

    /// Sends `signal` (`STOP`, `CONT`, …) with the `kill` command.
    pub fn signal(&self, name: ServiceName, signal: &str) {
        let pid = self.pid(name);
        let ok = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(pid.to_string())
            .status()
            .expect("kill runs")
            .success();
        assert!(ok, "kill -{signal} {pid}");
    }

    /// The process id of a running service.
    pub fn pid(&self, name: ServiceName) -> u32 {
        self.procs.get(&name).expect("running").pid()
    }

    /// The resident memory of a running service \[kB\] (`None` if it is gone).
    pub fn rss_kb(&self, name: ServiceName) -> Option<u64> {
        rss_kb(self.procs.get(&name)?.pid())
    }

    /// True while `name` runs.
    pub fn is_running(&mut self, name: ServiceName) -> bool {
        match self.procs.get_mut(&name) {
            Some(p) => matches!(p.try_wait(), Ok(None)),
            None => false,
        }
    }

    /// SIGTERM and wait; returns whether it exited 0.
    pub fn stop(&mut self, name: ServiceName) -> bool {
        let p = self.procs.remove(&name).expect("running");
        p.terminate().expect("terminates").success()
    }

    /// Stops the logger with SIGTERM and returns the lines it printed after (its counts).
    pub fn stop_logger(&mut self) -> Vec<String> {
        let mut p = self.procs.remove(&ServiceName::Logger).expect("running");
        let pid = p.pid();
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(pid.to_string())
            .status();
        let mut lines = Vec::new();
        while let Some(l) = p.next_line(Duration::from_secs(10)) {
            let done = l.starts_with("logged ");
            lines.push(l);
            if done {
                break;
            }
        }
        assert!(p.wait().expect("logger exits").success(), "logger exit 0");
        lines
    }

    /// Stops everything still running (plant first, logger last); returns the services that
    /// did not exit 0.
    pub fn stop_all(&mut self) -> Vec<ServiceName> {
        let mut failed = Vec::new();
        for name in ServiceName::STOP_ORDER {
            if let Some(p) = self.procs.remove(&name)
                && !p.terminate().expect("terminates").success()
            {
                failed.push(name);
            }
        }
        failed
    }

    /// The logger's first output file.
    pub fn log_path(&self) -> &Path {
        &self.spec.log
    }

    /// The real-time speed-up.
    pub fn speed(&self) -> f64 {
        self.spec.speed
    }
}

/// The first process whose command line holds every one of `words` (as whole arguments),
/// from `/proc`: a service `hexa run` started, found by its subcommand and a path of the test's.
pub fn pid_with_args(words: &[&str]) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: u32 = e.file_name().to_str()?.parse().ok()?;
        let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
        let argv: Vec<&[u8]> = cmdline.split(|&b| b == 0).collect();
        words
            .iter()
            .all(|w| argv.contains(&w.as_bytes()))
            .then_some(pid)
    })
}

/// Resident memory of a process \[kB\], from `/proc/PID/status`.
pub fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Clearance of the true trajectory to the scenario's obstacles (at their true positions):
/// the minimum of `|p − c_i(t)| − r_i`, and how many samples came closer than `r_safe`.
pub fn clearance(
    scenario: &hexa_scenario::Scenario,
    true_state: &[hexa_msgs::VehicleState],
) -> (f64, usize) {
    let r_safe = scenario.spec.controller.nmpc.safety_radius_m;
    let mut obstacles = Vec::new();
    let (mut min, mut violations) = (f64::INFINITY, 0);
    for s in true_state {
        hexa_sim::obstacles_at(scenario, s.stamp_s, &mut obstacles);
        let mut violated = false;
        for o in &obstacles {
            let d = ((s.x[0] - o.position[0]).powi(2)
                + (s.x[1] - o.position[1]).powi(2)
                + (s.x[2] - o.position[2]).powi(2))
            .sqrt()
                - o.radius;
            min = min.min(d);
            violated |= d < r_safe;
        }
        violations += usize::from(violated);
    }
    (min, violations)
}
