//! Typed descriptions of the transport topologies that `hexa bench-transport` measures and
//! `tests/transport.rs` checks: where an endpoint sits ([`Link`]), the `hexa bus echo` and
//! `hexa bus burst` ends of a measurement, a router, and two bridges joined over Zenoh. Each
//! gives the command line of its process, so the bench and the tests build the same ones.

use hexa_msgs::TopicName;

/// Where a process joins the bus: its transport flags.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    /// An iceoryx2 domain on this host.
    Iceoryx {
        /// The domain.
        domain: String,
    },
    /// A Zenoh peer listening on an endpoint.
    ZenohListen {
        /// e.g. `tcp/127.0.0.1:7447`.
        endpoint: String,
    },
    /// A Zenoh peer connecting to an endpoint.
    ZenohConnect {
        /// The endpoint.
        endpoint: String,
    },
    /// A Zenoh client of a router at an endpoint.
    ZenohClient {
        /// The router's endpoint.
        endpoint: String,
    },
}

impl Link {
    /// An iceoryx2 domain.
    pub fn iceoryx(domain: &str) -> Self {
        Link::Iceoryx {
            domain: domain.to_string(),
        }
    }

    /// The flags.
    pub fn flags(&self) -> Vec<String> {
        let v: Vec<&str> = match self {
            Link::Iceoryx { domain } => vec!["--transport", "iceoryx2", "--domain", domain],
            Link::ZenohListen { endpoint } => vec!["--transport", "zenoh", "--listen", endpoint],
            Link::ZenohConnect { endpoint } => {
                vec!["--transport", "zenoh", "--connect", endpoint]
            }
            Link::ZenohClient { endpoint } => vec![
                "--transport",
                "zenoh",
                "--zenoh-mode",
                "client",
                "--connect",
                endpoint,
            ],
        };
        strings(&v)
    }
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// `hexa bus echo`: the receiving end.
#[derive(Debug, Clone, PartialEq)]
pub struct Echo {
    /// The topic.
    pub topic: TopicName,
    /// Where it listens.
    pub link: Link,
    /// Stop after this many messages.
    pub count: Option<u64>,
    /// Stop after this long without a message \[s\] (the command's default when `None`).
    pub idle_timeout_s: Option<f64>,
    /// Messages left out of the latency figures.
    pub warmup: u64,
    /// Busy-poll this long before blocking \[µs\].
    pub spin_us: u64,
    /// Print only the summary.
    pub quiet: bool,
}

impl Echo {
    /// A quiet echo of `topic` on `link` with the command's defaults.
    pub fn new(topic: TopicName, link: Link) -> Self {
        Self {
            topic,
            link,
            count: None,
            idle_timeout_s: None,
            warmup: 0,
            spin_us: 0,
            quiet: true,
        }
    }

    /// The command line (after the executable).
    pub fn argv(&self) -> Vec<String> {
        let mut v = strings(&["bus", "echo", self.topic.as_str()]);
        if self.quiet {
            v.push("--quiet".into());
        }
        if let Some(n) = self.count {
            v.extend(["--count".into(), n.to_string()]);
        }
        if let Some(s) = self.idle_timeout_s {
            v.extend(["--idle-timeout".into(), s.to_string()]);
        }
        if self.warmup > 0 {
            v.extend(["--warmup".into(), self.warmup.to_string()]);
        }
        if self.spin_us > 0 {
            v.extend(["--spin-us".into(), self.spin_us.to_string()]);
        }
        v.extend(self.link.flags());
        v
    }
}

/// `hexa bus burst`: the publishing end.
#[derive(Debug, Clone, PartialEq)]
pub struct Burst {
    /// The topic (state, obstacles or command).
    pub topic: TopicName,
    /// Where it publishes.
    pub link: Link,
    /// Messages.
    pub count: u64,
    /// Rate \[Hz\].
    pub rate_hz: f64,
    /// Wait before the first message \[s\] (subscriptions propagating on Zenoh).
    pub settle_s: f64,
    /// `x[0]` of published states (tells publishers apart).
    pub marker: f64,
    /// Obstacles per set (obstacles topic).
    pub obstacles: usize,
}

impl Burst {
    /// `count` messages of `topic` at `rate_hz` on `link`, no settling, 64 obstacles a set.
    pub fn new(topic: TopicName, link: Link, count: u64, rate_hz: f64) -> Self {
        Self {
            topic,
            link,
            count,
            rate_hz,
            settle_s: 0.0,
            marker: 0.0,
            obstacles: 64,
        }
    }

    /// The same, waiting `settle_s` before the first message.
    pub fn settled(self, settle_s: f64) -> Self {
        Self { settle_s, ..self }
    }

    /// The command line (after the executable).
    pub fn argv(&self) -> Vec<String> {
        let mut v = strings(&["bus", "burst", "--topic", self.topic.as_str()]);
        v.extend([
            "--count".into(),
            self.count.to_string(),
            "--rate".into(),
            self.rate_hz.to_string(),
            "--settle".into(),
            self.settle_s.to_string(),
            "--marker".into(),
            self.marker.to_string(),
            "--obstacles".into(),
            self.obstacles.to_string(),
        ]);
        v.extend(self.link.flags());
        v
    }
}

/// `hexa bus router --listen ENDPOINT`.
pub fn router_argv(endpoint: &str) -> Vec<String> {
    strings(&["bus", "router", "--listen", endpoint])
}

/// Two hosts' bridges joined over Zenoh: `b` listens on `endpoint` with domain `domain_b`;
/// `a` connects from domain `domain_a` and waits for `b`'s liveliness before it is ready.
/// Topics in `a_to_b` go from `a`'s domain to `b`'s, those in `b_to_a` back.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgePair {
    /// The Zenoh endpoint `b` listens on.
    pub endpoint: String,
    /// `a`'s iceoryx2 domain.
    pub domain_a: String,
    /// `a`'s node name.
    pub node_a: String,
    /// `b`'s iceoryx2 domain.
    pub domain_b: String,
    /// `b`'s node name.
    pub node_b: String,
    /// Forwarded from `a` to `b`.
    pub a_to_b: Vec<TopicName>,
    /// Forwarded from `b` to `a`.
    pub b_to_a: Vec<TopicName>,
}

impl BridgePair {
    /// Bridge `a`'s command line (start it after `b` is ready).
    pub fn argv_a(&self) -> Vec<String> {
        let mut v = strings(&[
            "bridge",
            "--node",
            &self.node_a,
            "--domain",
            &self.domain_a,
            "--connect",
            &self.endpoint,
            "--wait-peer",
            &self.node_b,
        ]);
        routes(&mut v, &self.a_to_b, &self.b_to_a);
        v
    }

    /// Bridge `b`'s command line.
    pub fn argv_b(&self) -> Vec<String> {
        let mut v = strings(&[
            "bridge",
            "--node",
            &self.node_b,
            "--domain",
            &self.domain_b,
            "--listen",
            &self.endpoint,
        ]);
        routes(&mut v, &self.b_to_a, &self.a_to_b);
        v
    }
}

fn routes(v: &mut Vec<String>, to_zenoh: &[TopicName], from_zenoh: &[TopicName]) {
    for t in to_zenoh {
        v.extend(["--to-zenoh".into(), t.as_str().into()]);
    }
    for t in from_zenoh {
        v.extend(["--from-zenoh".into(), t.as_str().into()]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn parses(argv: Vec<String>) {
        let mut full = vec!["hexa".to_string()];
        full.extend(argv);
        if let Err(e) = crate::cli::Cli::try_parse_from(&full) {
            panic!("{full:?}: {e}");
        }
    }

    /// Every command line the topologies build parses as `hexa`'s own flags.
    #[test]
    fn every_command_line_parses() {
        let links = [
            Link::iceoryx("d"),
            Link::ZenohListen {
                endpoint: "tcp/127.0.0.1:7447".into(),
            },
            Link::ZenohConnect {
                endpoint: "tcp/127.0.0.1:7447".into(),
            },
            Link::ZenohClient {
                endpoint: "tcp/127.0.0.1:7447".into(),
            },
        ];
        for link in links {
            let echo = Echo {
                count: Some(5),
                idle_timeout_s: Some(3.0),
                warmup: 1,
                spin_us: 10,
                ..Echo::new(TopicName::Command, link.clone())
            };
            parses(echo.argv());
            parses(Burst::new(TopicName::Obstacles, link, 10, 100.0).argv());
        }
        parses(router_argv("tcp/127.0.0.1:7447"));
        let pair = BridgePair {
            endpoint: "tcp/127.0.0.1:7447".into(),
            domain_a: "a".into(),
            node_a: "na".into(),
            domain_b: "b".into(),
            node_b: "nb".into(),
            a_to_b: vec![TopicName::State],
            b_to_a: vec![TopicName::Command],
        };
        parses(pair.argv_a());
        parses(pair.argv_b());
        let a = pair.argv_a().join(" ");
        assert!(a.contains("--to-zenoh state --from-zenoh command"), "{a}");
        let b = pair.argv_b().join(" ");
        assert!(b.contains("--to-zenoh command --from-zenoh state"), "{b}");
    }
}
