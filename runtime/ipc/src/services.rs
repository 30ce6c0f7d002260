//! Nodes and services, created or opened the same way by every process.

use crate::error::{IpcError, iox};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use rt_config::{CellConfig, PixelFormat};
use shm_schemas::{CommandRecord, CommandResult, FeatureSet, FrameHeader, OperatorCommand, RobotState};

/// The iceoryx2 service flavour: inter-process.
pub type Svc = ipc::Service;

/// Subscribers a frame service admits: vision, the HMI's live view, and one observer (a test
/// or a recorder).
pub const FRAME_SUBSCRIBERS: usize = 3;
/// Commands control's log keeps for each reader until it reads them (a recorder polls every
/// millisecond; operators send a few a second, a held jog pad ten).
pub const COMMAND_LOG_DEPTH: usize = 64;
/// Subscribers of the small services: the consumers and observers (launcher, tests, tools).
pub const SMALL_SUBSCRIBERS: usize = 8;

/// The node of one process and the cell's services, each opened (or created) with the one
/// QoS every process of the cell uses.
///
/// ```
/// use ipc::Services;
/// let mut text = rt_config::DEMO.to_string();
/// text.push_str(&rt_config::services_under(&format!("doc{}", std::process::id())));
/// let cell = rt_config::parse(&text, "doc").unwrap();
/// let services = Services::open("doc-example", &cell).unwrap();
/// // Features go from vision to any number of readers, the newest one each.
/// let features = services.features().unwrap();
/// let publisher = features.publisher_builder().create().unwrap();
/// let subscriber = features.subscriber_builder().create().unwrap();
/// let mut set = shm_schemas::FeatureSet::empty();
/// set.frame_sequence = 7;
/// publisher.send_copy(set).unwrap();
/// let mut skipped = 0;
/// let got = ipc::services::newest(&subscriber, &mut skipped).unwrap().unwrap();
/// assert_eq!(got.frame_sequence, 7);
/// ```
pub struct Services {
    node: Node<Svc>,
    names: rt_config::Services,
    max_frame_bytes: usize,
}

impl Services {
    /// The node `ravs-<role>` for the cell; stale resources of crashed nodes are removed first.
    pub fn open(role: &str, cell: &CellConfig) -> Result<Self, IpcError> {
        set_log_level_from_env_or(LogLevel::Error);
        let name = NodeName::new(&format!("ravs-{role}")).map_err(|e| iox(format!("node name ravs-{role}"))(&e))?;
        let node = NodeBuilder::new()
            .name(&name)
            // Signals are ours (crate::shutdown): every loop polls one flag.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| iox(format!("node ravs-{role}"))(&e))?;
        let cleaned = node.try_cleanup_dead_nodes();
        if cleaned.cleanups > 0 || cleaned.failed_cleanups > 0 {
            tracing::info!(
                cleaned = cleaned.cleanups,
                failed = cleaned.failed_cleanups,
                "removed resources of dead nodes"
            );
        }
        let bpp = match cell.camera.format {
            PixelFormat::Grey => 1,
            PixelFormat::Rgb => 3,
        };
        Ok(Self { node, names: cell.services.clone(), max_frame_bytes: cell.camera.width * cell.camera.height * bpp })
    }

    /// The cell's service names.
    pub fn names(&self) -> &rt_config::Services {
        &self.names
    }

    /// The node.
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }

    /// The largest frame payload the frame service carries.
    pub fn max_frame_bytes(&self) -> usize {
        self.max_frame_bytes
    }

    fn name(&self, name: &str) -> Result<ServiceName, IpcError> {
        ServiceName::new(name).map_err(|e| iox(format!("service name {name:?}"))(&e))
    }

    /// Frames: pixel bytes with a [`FrameHeader`]. One buffer per subscriber (the newest frame
    /// wins), no history, safe overflow.
    pub fn frames(&self) -> Result<publish_subscribe::PortFactory<Svc, [u8], FrameHeader>, IpcError> {
        let n = &self.names.frames;
        self.node
            .service_builder(&self.name(n)?)
            .publish_subscribe::<[u8]>()
            .user_header::<FrameHeader>()
            .max_publishers(1)
            .max_subscribers(FRAME_SUBSCRIBERS)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox(format!("frame service {n:?}"))(&e))
    }

    /// A subscriber of the frames (one buffered frame, the newest).
    pub fn frame_subscriber(&self) -> Result<Subscriber<Svc, [u8], FrameHeader>, IpcError> {
        self.frames()?.subscriber_builder().create().map_err(|e| iox("frame subscriber")(&e))
    }

    /// The event that a new frame is there.
    pub fn frame_events(&self) -> Result<event::PortFactory<Svc>, IpcError> {
        self.ready_event(&self.names.frames, FRAME_SUBSCRIBERS)
    }

    /// Features: the newest feature set (latest value: a buffer of one).
    pub fn features(&self) -> Result<publish_subscribe::PortFactory<Svc, FeatureSet, ()>, IpcError> {
        self.latest::<FeatureSet>(&self.names.features)
    }

    /// The event that a new feature set is there.
    pub fn feature_events(&self) -> Result<event::PortFactory<Svc>, IpcError> {
        self.ready_event(&self.names.features, SMALL_SUBSCRIBERS)
    }

    /// The event `<service>.ready`: one notifier (the publisher), up to `listeners`.
    fn ready_event(&self, service: &str, listeners: usize) -> Result<event::PortFactory<Svc>, IpcError> {
        let n = format!("{service}.ready");
        self.node
            .service_builder(&self.name(&n)?)
            .event()
            .max_notifiers(1)
            .max_listeners(listeners)
            .open_or_create()
            .map_err(|e| iox(format!("event service {n:?}"))(&e))
    }

    /// The robot state control publishes (latest value).
    pub fn robot_state(&self) -> Result<publish_subscribe::PortFactory<Svc, RobotState, ()>, IpcError> {
        self.latest::<RobotState>(&self.names.robot_state)
    }

    /// Operator commands: queued (a buffer of 16), none lost silently.
    pub fn commands(&self) -> Result<publish_subscribe::PortFactory<Svc, OperatorCommand, ()>, IpcError> {
        let n = &self.names.commands;
        self.node
            .service_builder(&self.name(n)?)
            .publish_subscribe::<OperatorCommand>()
            .max_publishers(4)
            .max_subscribers(SMALL_SUBSCRIBERS)
            .subscriber_max_buffer_size(16)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| iox(format!("command service {n:?}"))(&e))
    }

    /// What control did with each command (`<commands>.results`): every sender subscribed, a
    /// buffer of 16 each so that a sender finds its own result among others'.
    pub fn command_results(&self) -> Result<publish_subscribe::PortFactory<Svc, CommandResult, ()>, IpcError> {
        self.control_queue(format!("{}.results", self.names.commands), 16)
    }

    /// Control's log of the commands it took (`<commands>.log`), each whole with its result, a
    /// buffer of [`COMMAND_LOG_DEPTH`] per reader: control publishes it, so a command stays
    /// readable after its sender exited.
    pub fn command_log(&self) -> Result<publish_subscribe::PortFactory<Svc, CommandRecord, ()>, IpcError> {
        self.control_queue(format!("{}.log", self.names.commands), COMMAND_LOG_DEPTH)
    }

    /// A queue control alone publishes on, `buffer` samples per reader. Safe overflow: a reader
    /// that stopped reading never blocks control.
    fn control_queue<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        n: String,
        buffer: usize,
    ) -> Result<publish_subscribe::PortFactory<Svc, T, ()>, IpcError> {
        self.node
            .service_builder(&self.name(&n)?)
            .publish_subscribe::<T>()
            .max_publishers(1)
            .max_subscribers(SMALL_SUBSCRIBERS)
            .subscriber_max_buffer_size(buffer)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox(format!("service {n:?}"))(&e))
    }

    fn latest<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        n: &str,
    ) -> Result<publish_subscribe::PortFactory<Svc, T, ()>, IpcError> {
        self.node
            .service_builder(&self.name(n)?)
            .publish_subscribe::<T>()
            .max_publishers(1)
            .max_subscribers(SMALL_SUBSCRIBERS)
            .subscriber_max_buffer_size(1)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox(format!("service {n:?}"))(&e))
    }
}

/// A listener of one of the cell's events.
pub type EventListener = Listener<Svc>;
/// The notifier of one of the cell's events.
pub type EventNotifier = iceoryx2::port::notifier::Notifier<Svc>;
/// A publisher of queued samples (commands, their results).
pub type QueuePublisher<T> = Publisher<Svc, T, ()>;
/// A subscriber of queued samples.
pub type QueueSubscriber<T> = Subscriber<Svc, T, ()>;

/// Typed ports of every service but the frames' (those are [`crate::FramePublisher`] and
/// [`crate::FrameReader`]): each made the same way, its error naming the port.
impl Services {
    /// Vision's publisher of feature sets.
    pub fn feature_publisher(&self) -> Result<LatestPublisher<FeatureSet>, IpcError> {
        self.features()?.publisher_builder().create().map_err(|e| iox("feature publisher")(&e))
    }

    /// A reader of the newest feature set.
    pub fn feature_subscriber(&self) -> Result<LatestSubscriber<FeatureSet>, IpcError> {
        self.features()?.subscriber_builder().create().map_err(|e| iox("feature subscriber")(&e))
    }

    /// Vision's signal that a feature set is out.
    pub fn feature_notifier(&self) -> Result<EventNotifier, IpcError> {
        self.feature_events()?.notifier_builder().create().map_err(|e| iox("feature notifier")(&e))
    }

    /// A waiter for feature sets.
    pub fn feature_listener(&self) -> Result<EventListener, IpcError> {
        self.feature_events()?.listener_builder().create().map_err(|e| iox("feature listener")(&e))
    }

    /// Control's publisher of the robot state.
    pub fn state_publisher(&self) -> Result<LatestPublisher<RobotState>, IpcError> {
        self.robot_state()?.publisher_builder().create().map_err(|e| iox("robot state publisher")(&e))
    }

    /// A reader of the newest robot state.
    pub fn state_subscriber(&self) -> Result<LatestSubscriber<RobotState>, IpcError> {
        self.robot_state()?.subscriber_builder().create().map_err(|e| iox("robot state subscriber")(&e))
    }

    /// An operator's publisher of commands.
    pub fn command_publisher(&self) -> Result<QueuePublisher<OperatorCommand>, IpcError> {
        self.commands()?.publisher_builder().create().map_err(|e| iox("command publisher")(&e))
    }

    /// Control's subscriber of commands.
    pub fn command_subscriber(&self) -> Result<QueueSubscriber<OperatorCommand>, IpcError> {
        self.commands()?.subscriber_builder().create().map_err(|e| iox("command subscriber")(&e))
    }

    /// Control's publisher of command results.
    pub fn result_publisher(&self) -> Result<QueuePublisher<CommandResult>, IpcError> {
        self.command_results()?.publisher_builder().create().map_err(|e| iox("command result publisher")(&e))
    }

    /// An operator's subscriber of command results.
    pub fn result_subscriber(&self) -> Result<QueueSubscriber<CommandResult>, IpcError> {
        self.command_results()?.subscriber_builder().create().map_err(|e| iox("command result subscriber")(&e))
    }

    /// Control's publisher of the commands it took.
    pub fn command_log_publisher(&self) -> Result<QueuePublisher<CommandRecord>, IpcError> {
        self.command_log()?.publisher_builder().create().map_err(|e| iox("command log publisher")(&e))
    }

    /// A reader of control's log of commands.
    pub fn command_log_subscriber(&self) -> Result<QueueSubscriber<CommandRecord>, IpcError> {
        self.command_log()?.subscriber_builder().create().map_err(|e| iox("command log subscriber")(&e))
    }

    /// The camera's signal that a frame is out.
    pub fn frame_notifier(&self) -> Result<EventNotifier, IpcError> {
        self.frame_events()?.notifier_builder().create().map_err(|e| iox("frame notifier")(&e))
    }

    /// A waiter for frames.
    pub fn frame_listener(&self) -> Result<EventListener, IpcError> {
        self.frame_events()?.listener_builder().create().map_err(|e| iox("frame listener")(&e))
    }
}

/// Waits up to `timeout` for the event (true when it came). A signal cuts the wait short
/// (false), so the caller's loop looks at its shutdown flag.
pub fn wait_event(listener: &EventListener, timeout: std::time::Duration) -> Result<bool, IpcError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(n) => Ok(n > 0),
        Err(ListenerWaitError::InterruptSignal) => Ok(false),
        Err(e) => Err(iox("event wait")(&e)),
    }
}

/// A publisher of latest values.
pub type LatestPublisher<T> = Publisher<Svc, T, ()>;
/// A subscriber of latest values.
pub type LatestSubscriber<T> = Subscriber<Svc, T, ()>;

/// The newest sample waiting on `subscriber` (older ones are dropped), copied out; the count of
/// samples it skipped goes to `skipped`.
pub fn newest<T: Copy + std::fmt::Debug + ZeroCopySend + 'static>(
    subscriber: &LatestSubscriber<T>,
    skipped: &mut u64,
) -> Result<Option<T>, IpcError> {
    let mut last = None;
    while let Some(sample) = subscriber.receive().map_err(|e| iox("receive")(&e))? {
        if last.is_some() {
            *skipped += 1;
        }
        last = Some(*sample.payload());
    }
    Ok(last)
}
