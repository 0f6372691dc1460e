//! A PM QoS request on the CPUs' wake-up latency (`/dev/cpu_dma_latency`), held while a real-time
//! run lasts — the standard real-time Linux setting (cyclictest makes the same request).
//!
//! While the file is open with a value of `N` µs, the kernel's idle governor keeps every CPU out
//! of idle states that take longer than `N` to leave; `0` leaves only polling. On a virtual
//! machine that matters most: a halted vCPU goes back to the hypervisor, and waking it can take
//! milliseconds (docs/measurements.md has the figures and the commands that measure them).
//! The price is power and CPU: idle cores spin.

use std::fs::File;
use std::io::Write;

/// The kernel's PM QoS file for the CPU latency request.
pub const PATH: &str = "/dev/cpu_dma_latency";

/// The request; dropping it (closing the file) withdraws it.
#[derive(Debug)]
pub struct CpuLatencyRequest {
    _file: File,
    /// The requested latency \[µs\].
    pub latency_us: u32,
}

impl CpuLatencyRequest {
    /// Requests a wake-up latency of at most `latency_us` on every CPU until dropped.
    pub fn hold(latency_us: u32) -> anyhow::Result<Self> {
        let value = i32::try_from(latency_us)
            .map_err(|_| anyhow::anyhow!("--cpu-wakeup-latency-us {latency_us} is too large"))?;
        let mut file = File::options().write(true).open(PATH).map_err(|e| {
            anyhow::anyhow!(
                "--cpu-wakeup-latency-us: cannot open {PATH} ({e}); it needs root (or write access to it)"
            )
        })?;
        // The kernel takes a native-endian s32 (or a hex string); the request lives while the
        // file stays open.
        file.write_all(&value.to_ne_bytes())
            .map_err(|e| anyhow::anyhow!("--cpu-wakeup-latency-us: writing {PATH}: {e}"))?;
        Ok(Self {
            _file: file,
            latency_us,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    /// The kernel's current aggregate request (the smallest held), if the file is readable.
    fn current() -> Option<i32> {
        let mut b = [0u8; 4];
        File::open(PATH).ok()?.read_exact(&mut b).ok()?;
        Some(i32::from_ne_bytes(b))
    }

    #[test]
    fn the_request_holds_while_alive_or_the_error_names_the_file() {
        match CpuLatencyRequest::hold(7) {
            Ok(held) => {
                assert_eq!(held.latency_us, 7);
                if let Some(now) = current() {
                    assert!(now <= 7, "the kernel's request is {now} µs while 7 is held");
                }
            }
            Err(e) => assert!(e.to_string().contains(PATH), "{e}"),
        }
    }

    #[test]
    fn a_value_beyond_i32_is_refused() {
        let Err(e) = CpuLatencyRequest::hold(u32::MAX) else {
            panic!("a request beyond i32 was taken");
        };
        assert!(e.to_string().contains("too large"), "{e}");
    }
}
