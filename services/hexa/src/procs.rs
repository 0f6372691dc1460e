//! Child processes for benchmarks and cross-process tests: spawn with stdout read line by
//! line, wait for a `ready` line, stop with SIGTERM or SIGKILL; and OS-assigned ports.

use anyhow::{Context, bail};
use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// A child process that prints `ready` (or `ready: …`) when set up.
pub struct Proc {
    name: String,
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
}

impl Proc {
    /// Spawns `hexa ARGS…` (this executable) with stdout captured.
    pub fn spawn(name: &str, args: &[String]) -> anyhow::Result<Self> {
        let exe = std::env::current_exe().context("locating the hexa executable")?;
        Self::spawn_exe(&exe, name, args)
    }

    /// Spawns `hexa ARGS…` (this executable) with stdout captured line by line and also
    /// printed on this process's stdout as `NAME: line` (a supervisor whose output is the
    /// log, as a container's is).
    pub fn spawn_echoed(name: &str, args: &[String]) -> anyhow::Result<Self> {
        let exe = std::env::current_exe().context("locating the hexa executable")?;
        Self::spawn_with(&exe, name, args, true)
    }

    /// Spawns `exe ARGS…` with stdout captured line by line.
    pub fn spawn_exe(exe: &std::path::Path, name: &str, args: &[String]) -> anyhow::Result<Self> {
        Self::spawn_with(exe, name, args, false)
    }

    fn spawn_with(
        exe: &std::path::Path,
        name: &str,
        args: &[String],
        echo: bool,
    ) -> anyhow::Result<Self> {
        let mut child = Command::new(exe)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("spawning {name}"))?;
        let stdout: ChildStdout = child.stdout.take().context("stdout")?;
        let (tx, rx) = std::sync::mpsc::channel();
        let label = name.to_string();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if echo {
                    println!("{label}: {line}");
                }
                // The reader may have gone (the process was reaped); an echo goes on.
                if tx.send(line).is_err() && !echo {
                    break;
                }
            }
        });
        Ok(Self {
            name: name.to_string(),
            child,
            lines: rx,
        })
    }

    /// Waits for a line starting with `prefix`.
    pub fn wait_line(&mut self, prefix: &str, timeout: Duration) -> anyhow::Result<String> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) if line.starts_with(prefix) => return Ok(line),
                Ok(_) => {}
                Err(_) => bail!("{} did not print {prefix:?} within {timeout:?}", self.name),
            }
        }
    }

    /// The exit status if the process has ended.
    pub fn try_wait(&mut self) -> anyhow::Result<Option<std::process::ExitStatus>> {
        Ok(self.child.try_wait()?)
    }

    /// Sends SIGTERM and waits for the exit (SIGKILL after 5 s).
    pub fn terminate(mut self) -> anyhow::Result<std::process::ExitStatus> {
        let pid = self.child.id() as libc::pid_t;
        // Not the `kill` command: a minimal image (a container's) need not have one.
        // SAFETY: kill(2) takes no pointers; the pid is our own child, not yet reaped, so it
        // names no other process.
        let _ = unsafe { libc::kill(pid, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Some(status) = self.child.try_wait()? {
                return Ok(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.child.kill()?;
        Ok(self.child.wait()?)
    }

    /// The next line, waiting up to `timeout`.
    pub fn next_line(&mut self, timeout: Duration) -> Option<String> {
        self.lines.recv_timeout(timeout).ok()
    }

    /// Kills the process with SIGKILL (no chance to clean up) and reaps it.
    pub fn kill(mut self) -> anyhow::Result<()> {
        self.child.kill()?;
        self.child.wait()?;
        Ok(())
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits for the process to end.
    pub fn wait(mut self) -> anyhow::Result<std::process::ExitStatus> {
        Ok(self.child.wait()?)
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A free TCP port on loopback, chosen by the OS.
pub fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}
