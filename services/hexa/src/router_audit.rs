//! The router's audit trail: what its access control denies, at the shipped log level.
//!
//! Zenoh's ACL reports each decision only at TRACE, once per message, on the target
//! [`ACL_TARGET`]. [`install`] sets up the process's `tracing` output: RUST_LOG's directives
//! (default `warn`) to stderr, as before, and beside them a layer that listens to that one
//! target at TRACE (no other TRACE call site is enabled) and keeps only the messages denied.
//!
//! * The first denied message of each (identity, action, key) is written at once:
//!   `audit: denied: uav1 Put (ingress) on hexa/uav0/state (zid …)`.
//! * Repeats are counted and written as one line per key every [`AUDIT_PERIOD`] while they go
//!   on (`audit: denied 49 more: …`), so a flood costs a line per period, not per message.
//! * [`Audit::flush`] writes what is still counted (the router calls it as it stops).
//!
//! * Only messages checked against a key's cached permissions are counted: zenoh logs the same
//!   way the permissions it computes to fill that cache (every kind of message, for each key a
//!   face touches, sent or not), which are no attempts. A message to a key no one subscribes
//!   to has no cache and is not counted (it reaches no one either way).
//!
//! The identity is the certificate's common name of the subject the zid's decisions were made
//! under (the cached decisions name only the zid).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;
use tracing::field::{Field, Visit};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::{EnvFilter, Layer, filter::Targets, util::SubscriberInitExt};

/// Zenoh's access-control interceptor, whose decisions are logged at TRACE.
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// How often repeated denials are summed up.
pub const AUDIT_PERIOD: Duration = Duration::from_secs(10);

/// One access-control decision, as zenoh logs it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Decision {
    /// The sender's (ingress) or receiver's (egress) zenoh id.
    pub zid: String,
    /// The identity it came under, when zenoh names it: the certificate's common name when
    /// the subject holds one, else zenoh's subject name.
    pub subject: Option<String>,
    /// Allowed or denied.
    pub allowed: bool,
    /// A message was checked against the key's cached permissions. The uncached decisions
    /// are mostly zenoh filling that cache, every kind of message for each key a face
    /// touches, whether sent or not, so only cached ones count as attempts.
    pub cached: bool,
    /// What was decided (`Put (ingress)`, `Declare Subscriber (egress)`, …).
    pub action: String,
    /// The key expression.
    pub key: String,
}

impl Decision {
    /// Reads zenoh's decision messages, `ZID on SUBJECT is [un]authorized to ACTION on KEY`
    /// and `Using cached result: ZID is [un]authorized to ACTION on KEY`; anything else is
    /// `None`.
    pub fn parse(message: &str) -> Option<Self> {
        let (who, rest, allowed) = match message.split_once(" is unauthorized to ") {
            Some((who, rest)) => (who, rest, false),
            None => {
                let (who, rest) = message.split_once(" is authorized to ")?;
                (who, rest, true)
            }
        };
        let (action, key) = rest.rsplit_once(" on ")?;
        let (who, cached) = match who.strip_prefix("Using cached result: ") {
            Some(who) => (who, true),
            None => (who, false),
        };
        let (zid, subject) = match who.split_once(" on ") {
            Some((zid, subject)) => (zid, Some(common_name(subject.trim()))),
            None => (who, None),
        };
        Some(Self {
            zid: zid.trim().to_string(),
            subject,
            allowed,
            cached,
            action: action.trim().to_string(),
            key: key.trim().to_string(),
        })
    }
}

/// `X` of a subject name holding `CertCommonName(X)`, else the name.
fn common_name(subject: &str) -> String {
    subject
        .split('+')
        .find_map(|part| part.strip_prefix("CertCommonName(")?.strip_suffix(')'))
        .unwrap_or(subject)
        .to_string()
}

/// Where the trail's lines go.
type Sink = Box<dyn Fn(&str) + Send + Sync>;

/// (identity, action, key).
type TrailKey = (String, String, String);

#[derive(Default)]
struct Trail {
    /// zid → the subject it was first denied under.
    subjects: HashMap<String, String>,
    /// Every (identity, action, key) written once.
    seen: HashSet<TrailKey>,
    /// Repeats not yet written.
    pending: BTreeMap<TrailKey, u64>,
}

/// The audit trail (shared by the layer and its periodic writer).
#[derive(Clone)]
pub struct Audit {
    trail: Arc<Mutex<Trail>>,
    sink: Arc<Sink>,
}

impl Audit {
    /// A trail writing each line to `sink`.
    pub fn new(sink: impl Fn(&str) + Send + Sync + 'static) -> Self {
        Self {
            trail: Arc::default(),
            sink: Arc::new(Box::new(sink)),
        }
    }

    /// Notes one decision: the subject of its zid; and, for a denied message, the denial
    /// (written at once the first time, counted after).
    pub fn note(&self, d: &Decision) {
        let mut t = self.trail.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(s) = &d.subject {
            t.subjects.entry(d.zid.clone()).or_insert_with(|| s.clone());
        }
        if d.allowed || !d.cached {
            return;
        }
        let who = t
            .subjects
            .get(&d.zid)
            .cloned()
            .unwrap_or_else(|| format!("zid {}", d.zid));
        let key = (who, d.action.clone(), d.key.clone());
        if t.seen.insert(key.clone()) {
            drop(t);
            (self.sink)(&format!(
                "audit: denied: {} {} on {} (zid {})",
                key.0, key.1, key.2, d.zid
            ));
        } else {
            *t.pending.entry(key).or_default() += 1;
        }
    }

    /// Writes the repeats counted since the last flush, one line per (identity, action, key).
    pub fn flush(&self) {
        let pending = {
            let mut t = self.trail.lock().unwrap_or_else(PoisonError::into_inner);
            std::mem::take(&mut t.pending)
        };
        for ((who, action, key), n) in pending {
            (self.sink)(&format!("audit: denied {n} more: {who} {action} on {key}"));
        }
    }
}

/// The `tracing` layer feeding an [`Audit`].
struct AuditLayer(Audit);

/// The formatted message of an event.
#[derive(Default)]
struct MessageText(String);

impl Visit for MessageText {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl<S: tracing::Subscriber> Layer<S> for AuditLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let mut text = MessageText::default();
        event.record(&mut text);
        if let Some(d) = Decision::parse(&text.0) {
            self.0.note(&d);
        }
    }
}

/// Installs the process's `tracing` output with the audit trail on stderr, and a thread that
/// flushes its counts every [`AUDIT_PERIOD`]. Returns the trail (flush it before exiting).
pub fn install() -> Audit {
    let audit = Audit::new(|line| eprintln!("{line}"));
    let logs = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("warn"));
    let acl_only = Targets::new().with_target(ACL_TARGET, tracing::Level::TRACE);
    let installed = tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(logs),
        )
        .with(AuditLayer(audit.clone()).with_filter(acl_only))
        .try_init();
    if installed.is_ok() {
        let periodic = audit.clone();
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(AUDIT_PERIOD);
                periodic.flush();
            }
        });
    }
    audit
}

#[cfg(test)]
mod tests {
    use super::*;

    const SUBJECT: &str = "Interface(eth1)+CertCommonName(uav1)+Transport(Quic)+a1b2";

    #[test]
    fn zenohs_decision_messages_parse_and_others_do_not() {
        let d = Decision::parse(&format!(
            "a1b2 on {SUBJECT} is unauthorized to Put (ingress) on hexa/uav0/state"
        ))
        .expect("a decision");
        assert_eq!(d.zid, "a1b2");
        assert_eq!(d.subject.as_deref(), Some("uav1"));
        assert!(!d.allowed && !d.cached);
        assert_eq!(d.action, "Put (ingress)");
        assert_eq!(d.key, "hexa/uav0/state");
        let cached = Decision::parse(
            "Using cached result: a1b2 is unauthorized to Declare Subscriber (ingress) on hexa/uav0/state",
        )
        .expect("a cached decision");
        assert!(cached.cached && !cached.allowed && cached.subject.is_none());
        assert_eq!(cached.action, "Declare Subscriber (ingress)");
        let allowed =
            Decision::parse("a1b2 on uav1 is authorized to Put (ingress) on hexa/uav1/state")
                .expect("an allowed decision");
        assert!(allowed.allowed);
        assert!(Decision::parse("Access control is enabled").is_none());
    }

    /// Events on the ACL's target at TRACE reach the trail through the layer. The cache's
    /// filling is not counted; the denied messages are, named by their zid's subject: one
    /// line for the first, then a count.
    #[test]
    fn a_flood_of_denied_messages_is_one_line_then_a_count() {
        let lines = Arc::new(Mutex::new(Vec::<String>::new()));
        let out = lines.clone();
        let audit = Audit::new(move |l| out.lock().expect("lines").push(l.to_string()));
        let subscriber = tracing_subscriber::registry().with(
            AuditLayer(audit.clone())
                .with_filter(Targets::new().with_target(ACL_TARGET, tracing::Level::TRACE)),
        );
        tracing::subscriber::with_default(subscriber, || {
            tracing::trace!(target: ACL_TARGET, "ACL (ingress): caching permissions for `hexa/uav0/state` ...");
            for action in ["Query (ingress)", "Put (ingress)", "Delete (ingress)"] {
                tracing::trace!(
                    target: ACL_TARGET,
                    "{} on {} is unauthorized to {} on {}",
                    "a1b2",
                    SUBJECT,
                    action,
                    "hexa/uav0/state"
                );
            }
            for _ in 0..50 {
                tracing::trace!(
                    target: ACL_TARGET,
                    "Using cached result: {} is unauthorized to {} on {}",
                    "a1b2",
                    "Put (ingress)",
                    "hexa/uav0/state"
                );
            }
            tracing::trace!(
                target: ACL_TARGET,
                "Using cached result: {} is authorized to {} on {}",
                "a1b2",
                "Put (ingress)",
                "hexa/uav1/state"
            );
            // Another target: not the ACL's, not heard.
            tracing::trace!(
                target: "zenoh::other",
                "Using cached result: x is unauthorized to Put (ingress) on k"
            );
        });
        audit.flush();
        let lines = lines.lock().expect("lines").clone();
        assert_eq!(
            lines,
            [
                "audit: denied: uav1 Put (ingress) on hexa/uav0/state (zid a1b2)",
                "audit: denied 49 more: uav1 Put (ingress) on hexa/uav0/state",
            ]
        );
    }
}
