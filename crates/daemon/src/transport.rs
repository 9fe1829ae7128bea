//! iceoryx2 services for the frames of `ankle-msgs`, named `<instance>/<frame>`.
//!
//! Every participant opens a service through [`open`], so all of them agree on its settings
//! (a later opener's settings are minimum requirements in iceoryx2). Pub/sub has no wake-up; the
//! control loop and the simulator each poll once per period, which is what a 1 kHz driver does.
//! Receiving keeps the newest frame ([`newest`]); older buffered frames are skipped.

use ankle_msgs::WireFrame;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// The iceoryx2 service flavour used: inter-process, one thread per port.
pub type Svc = ipc::Service;

/// Frames buffered per subscriber (the newest wins; 64 covers a 64 ms stall of a 1 kHz reader).
pub const SUBSCRIBER_BUFFER: usize = 64;

/// A transport failure, with the service it concerns.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2 service `{service}`: {what} failed: {message}")]
pub struct TransportError {
    pub service: String,
    pub what: &'static str,
    pub message: String,
}

fn err(service: &str, what: &'static str, e: impl std::fmt::Debug) -> TransportError {
    TransportError { service: service.to_string(), what, message: format!("{e:?}") }
}

/// Creates a node called `name` (for `iceoryx2 node list`).
pub fn node(name: &str) -> Result<Node<Svc>, TransportError> {
    set_log_level(LogLevel::Error);
    let n: NodeName = name.try_into().map_err(|e| err(name, "node name", e))?;
    NodeBuilder::new().name(&n).create::<Svc>().map_err(|e| err(name, "node create", e))
}

/// Opens (or creates) the pub/sub service for frame `T` as `<instance>/<service>`.
pub fn open<T: WireFrame + ZeroCopySend>(
    node: &Node<Svc>,
    instance: &str,
    service: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>,
    TransportError,
> {
    let full = format!("{instance}/{service}");
    let name: ServiceName = full.as_str().try_into().map_err(|e| err(&full, "service name", e))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .history_size(1)
        .max_publishers(2)
        .max_subscribers(8)
        .max_nodes(16)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err(&full, "open_or_create", e))
}

/// A publisher of `T` on `<instance>/<service>`.
pub fn publisher<T: WireFrame + ZeroCopySend>(
    node: &Node<Svc>,
    instance: &str,
    service: &str,
) -> Result<Publisher<Svc, T, ()>, TransportError> {
    open::<T>(node, instance, service)?
        .publisher_builder()
        .create()
        .map_err(|e| err(service, "publisher create", e))
}

/// A subscriber of `T` on `<instance>/<service>`.
pub fn subscriber<T: WireFrame + ZeroCopySend>(
    node: &Node<Svc>,
    instance: &str,
    service: &str,
) -> Result<Subscriber<Svc, T, ()>, TransportError> {
    open::<T>(node, instance, service)?
        .subscriber_builder()
        .create()
        .map_err(|e| err(service, "subscriber create", e))
}

/// Drains the subscriber, copying the newest frame into `into`; returns how many were received.
/// Bounded: at most [`SUBSCRIBER_BUFFER`] + 1 receive calls. A receive error counts as none.
pub fn newest<T: WireFrame + ZeroCopySend>(sub: &Subscriber<Svc, T, ()>, into: &mut T) -> usize {
    let mut n = 0;
    for _ in 0..=SUBSCRIBER_BUFFER {
        match sub.receive() {
            Ok(Some(s)) => {
                *into = *s.payload();
                n += 1;
            }
            _ => break,
        }
    }
    n
}

/// Drains every buffered frame into `f` (bounded like [`newest`]).
pub fn drain<T: WireFrame + ZeroCopySend>(
    sub: &Subscriber<Svc, T, ()>,
    mut f: impl FnMut(&T),
) -> usize {
    let mut n = 0;
    for _ in 0..=SUBSCRIBER_BUFFER {
        match sub.receive() {
            Ok(Some(s)) => {
                f(s.payload());
                n += 1;
            }
            _ => break,
        }
    }
    n
}

/// Publishes a copy of `v`; returns false if the send failed.
pub fn send<T: WireFrame + ZeroCopySend>(p: &Publisher<Svc, T, ()>, v: &T) -> bool {
    p.send_copy(*v).is_ok()
}

/// Whether a service `<instance>/<service>` for `T` exists (used by tests: "nothing started").
pub fn exists<T: WireFrame + ZeroCopySend>(instance: &str, service: &str) -> bool {
    let full = format!("{instance}/{service}");
    let Ok(name) = ServiceName::new(&full) else { return false };
    matches!(
        <Svc as iceoryx2::service::Service>::does_exist(
            &name,
            Config::global_config(),
            MessagingPattern::PublishSubscribe
        ),
        Ok(true)
    )
}
