//! The HTTP server: routes, the operator's command thread, and serving until shutdown.

use crate::access::{Access, Denied};
use crate::monitor::Monitor;
use crate::video::{self, View};
use crate::{HmiError, metrics};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use prometheus_client::registry::Registry;
use shm_schemas::{CommandKind, CommandResult, JOINTS, JogFrame, Refusal, faults};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::Duration;

/// How long a command waits for control's answer.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

/// The commands `POST /api/command/NAME` sends: those without a payload.
fn simple() -> impl Iterator<Item = CommandKind> {
    CommandKind::ALL.into_iter().filter(|k| !k.takes_payload())
}

/// What a command carries besides its kind.
#[derive(Clone, Copy, Debug)]
enum Payload {
    None,
    /// The target's pose in the camera frame: m, θu in radians.
    Pose([f64; 6]),
    /// Joint velocities, rad/s.
    JointJog([f64; 6]),
}

/// A request to the command thread: the command and where its answer goes.
type Request = (CommandKind, Payload, tokio::sync::oneshot::Sender<Result<CommandResult, String>>);

/// An HMI ready to serve: the cell's monitor, the access policy, the command thread.
pub struct Hmi {
    monitor: Monitor,
    registry: Registry,
    access: Access,
    commands: mpsc::Sender<Request>,
    bind: SocketAddr,
    views: tokio::sync::watch::Sender<Option<Arc<View>>>,
    limits_rad: Vec<(f64, f64)>,
    stop_video: Arc<std::sync::atomic::AtomicBool>,
}

impl Drop for Hmi {
    fn drop(&mut self) {
        self.stop_video.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Hmi {
    /// The HMI of `cell` on `bind` (the cell file's `hmi.bind`, else 127.0.0.1:8080, unless
    /// given).
    pub fn new(cell: &rt_config::CellConfig, bind: Option<SocketAddr>) -> Result<Self, HmiError> {
        let bind = bind.unwrap_or_else(|| {
            cell.hmi.bind.as_deref().and_then(|b| b.parse().ok()).unwrap_or(SocketAddr::from(([127, 0, 0, 1], 8080)))
        });
        let access = Access::for_bind(bind, cell.hmi.token.clone(), cell.hmi.read_only)?;
        let monitor = Monitor::start(cell)?;
        let limits_rad: Vec<(f64, f64)> =
            cell.robot.joints.iter().map(|j| (j.min_deg.to_radians(), j.max_deg.to_radians())).collect();
        let registry = metrics::registry(monitor.snapshot.clone(), &monitor.times, limits_rad.clone());
        let commands = command_thread(cell)?;
        let (views, _) = tokio::sync::watch::channel(None);
        let stop_video = Arc::new(std::sync::atomic::AtomicBool::new(false));
        video::start(cell, cell.hmi.video_fps, views.clone(), stop_video.clone())?;
        Ok(Self { monitor, registry, access, commands, bind, views, limits_rad, stop_video })
    }

    /// The metrics as `/metrics` serves them.
    pub fn metrics(&self) -> String {
        metrics::encode(&self.registry)
    }
}

/// The thread that owns the operator's command port (iceoryx2 ports stay on their thread).
fn command_thread(cell: &rt_config::CellConfig) -> Result<mpsc::Sender<Request>, HmiError> {
    let (tx, rx) = mpsc::channel::<Request>();
    let cell = cell.clone();
    crate::port_thread(
        "hmi-commands",
        move || {
            let s = ipc::Services::open("hmi-operator", &cell)?;
            Ok((ipc::Operator::new(&s)?, s))
        },
        move |(mut operator, _services)| {
            for (kind, payload, answer) in rx {
                let mut c = operator.command(kind);
                match payload {
                    Payload::None => {}
                    Payload::Pose(p) => c.pose = p,
                    Payload::JointJog(v) => {
                        c.jog_frame = JogFrame::Joint as u32;
                        c.values = v;
                    }
                }
                let r = operator.send(c, COMMAND_TIMEOUT).map_err(|e| e.to_string());
                let _ = answer.send(r);
            }
        },
    )?;
    Ok(tx)
}

/// Serves `hmi` until `shutdown` is requested; `on_listening` gets the bound address (the
/// port, when `:0` was asked for).
pub fn serve(hmi: Hmi, shutdown: ipc::Shutdown, on_listening: impl FnOnce(SocketAddr)) -> Result<(), HmiError> {
    let bind = hmi.bind;
    let io = |what| move |source| HmiError::Io { what, addr: bind, source };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(io("starting"))?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind(bind).await.map_err(io("binding"))?;
        let local = listener.local_addr().map_err(io("binding"))?;
        on_listening(local);
        let shared = Arc::new(hmi);
        let app = Router::new()
            .route("/", get(|| async { page("text/html; charset=utf-8", include_str!("../assets/index.html")) }))
            .route(
                "/app.js",
                get(|| async { page("text/javascript; charset=utf-8", include_str!("../assets/app.js")) }),
            )
            .route("/style.css", get(|| async { page("text/css; charset=utf-8", include_str!("../assets/style.css")) }))
            .route("/metrics", get(metrics_page))
            .route("/live", get(live))
            .route("/api/state", get(state))
            .route("/api/command/{name}", post(command))
            .route("/api/target", post(target))
            .route("/api/jog", post(jog))
            .with_state(shared);
        // The watchdog is kicked from the server's own runtime: a wedged server stops kicking.
        let mut watchdog = ipc::systemd::Watchdog::from_env();
        let stop = async move {
            while !shutdown.requested() {
                watchdog.kick();
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            ipc::systemd::stopping();
        };
        axum::serve(listener, app).with_graceful_shutdown(stop).await.map_err(io("serving"))
    })
}

async fn metrics_page(State(s): State<Arc<Hmi>>) -> Response {
    ([(header::CONTENT_TYPE, "application/openmetrics-text; version=1.0.0; charset=utf-8")], s.metrics())
        .into_response()
}

/// `GET /api/state`: the robot state as the page gets it, with the camera's and vision's
/// rates, as JSON.
async fn state(State(s): State<Arc<Hmi>>) -> Response {
    let snap = s.monitor.snapshot();
    let Some(st) = snap.fresh_state() else {
        return error(StatusCode::SERVICE_UNAVAILABLE, "no robot state: is control running?");
    };
    let mut v = state_json(&st);
    v["camera_fps"] = serde_json::json!(snap.camera_fps);
    v["vision_fps"] = serde_json::json!(snap.vision_fps);
    v["read_only"] = serde_json::json!(s.access.read_only());
    Json(v).into_response()
}

/// A page asset, served by the binary (the page works without the internet).
fn page(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

/// An error answer with its reason.
fn error(status: StatusCode, reason: impl Into<String>) -> Response {
    (status, Json(serde_json::json!({ "error": reason.into() }))).into_response()
}

/// Sends a command through the command thread, if `headers` may command; control's answer.
async fn send(s: &Hmi, headers: &HeaderMap, kind: CommandKind, payload: Payload) -> Response {
    let value = |h| headers.get(h).and_then(|v| v.to_str().ok());
    if let Err(d) = s.access.may_command(value(header::AUTHORIZATION), value(header::COOKIE)) {
        let status = if d == Denied::ReadOnly { StatusCode::FORBIDDEN } else { StatusCode::UNAUTHORIZED };
        return error(status, d.to_string());
    }
    let (tx, rx) = tokio::sync::oneshot::channel();
    if s.commands.send((kind, payload, tx)).is_err() {
        return error(StatusCode::SERVICE_UNAVAILABLE, "the command thread stopped");
    }
    match rx.await {
        Ok(Ok(r)) => Json(result_json(&r)).into_response(),
        Ok(Err(e)) => error(StatusCode::GATEWAY_TIMEOUT, e),
        Err(_) => error(StatusCode::SERVICE_UNAVAILABLE, "the command thread stopped"),
    }
}

/// Control's answer to a command as the API, `ravs status --json` and the page read it.
pub fn result_json(r: &CommandResult) -> serde_json::Value {
    serde_json::json!({
        "command": r.kind().map_or("?", |k| k.name()),
        "sequence": r.sequence,
        "accepted": r.accepted(),
        "refusal": r.refusal().map(Refusal::name),
        "reason": r.reason(),
    })
}

/// `POST /api/command/NAME`: one of the operator's commands without a payload.
async fn command(State(s): State<Arc<Hmi>>, Path(name): Path<String>, headers: HeaderMap) -> Response {
    let Some(kind) = simple().find(|k| k.name() == name) else {
        let known: Vec<_> = simple().map(|k| k.name()).collect();
        return error(StatusCode::NOT_FOUND, format!("unknown command {name:?}: one of {}", known.join(", ")));
    };
    send(&s, &headers, kind, Payload::None).await
}

/// Six numbers from a JSON body's `key`, or why not.
fn six(body: &serde_json::Value, key: &str, what: &str) -> Result<[f64; 6], Response> {
    let bad = |why: String| error(StatusCode::BAD_REQUEST, format!("{key}: {why}; expected {what}"));
    let list = body.get(key).and_then(|v| v.as_array()).ok_or_else(|| bad("missing or not a list".into()))?;
    if list.len() != 6 {
        return Err(bad(format!("{} numbers", list.len())));
    }
    let mut out = [0.0; 6];
    for (i, v) in list.iter().enumerate() {
        out[i] = v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| bad(format!("value {} is {v}", i + 1)))?;
    }
    Ok(out)
}

/// `POST /api/target {"pose": [x, y, z, rx, ry, rz]}`: the goal as the target's pose in the
/// camera frame (m, θu in degrees), as `ravs cmd target`; control checks it can be reached
/// and seen, and says why not.
async fn target(State(s): State<Arc<Hmi>>, headers: HeaderMap, Json(body): Json<serde_json::Value>) -> Response {
    match six(&body, "pose", "X Y Z in m and RX RY RZ (θu) in degrees") {
        Ok(p) => {
            let pose = [p[0], p[1], p[2], p[3].to_radians(), p[4].to_radians(), p[5].to_radians()];
            send(&s, &headers, CommandKind::SetDesiredPose, Payload::Pose(pose)).await
        }
        Err(r) => r,
    }
}

/// `POST /api/jog {"velocity": [6 joint rad/s]}`: one jog command, in force for 100 ms; the
/// page renews it while the button is held (the deadman), and the arm stops when it is not.
async fn jog(State(s): State<Arc<Hmi>>, headers: HeaderMap, Json(body): Json<serde_json::Value>) -> Response {
    match six(&body, "velocity", "six joint velocities in rad/s") {
        Ok(v) => send(&s, &headers, CommandKind::Jog, Payload::JointJog(v)).await,
        Err(r) => r,
    }
}

/// `GET /live`: a WebSocket with the page's live data: a JSON text message ten times a second
/// (state, features, limits) and the newest camera view as a binary JPEG message whenever
/// there is a new one. A slow page skips views; it never holds the others back.
async fn live(State(s): State<Arc<Hmi>>, ws: WebSocketUpgrade) -> Response {
    ws.on_upgrade(move |socket| stream(s, socket))
}

async fn stream(s: Arc<Hmi>, mut socket: WebSocket) {
    let mut views = s.views.subscribe();
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        tokio::select! {
            _ = tick.tick() => {
                let text = live_json(&s).to_string();
                if socket.send(Message::Text(text.into())).await.is_err() {
                    break;
                }
            }
            changed = views.changed() => {
                if changed.is_err() {
                    break;
                }
                let view = views.borrow_and_update().clone();
                if let Some(v) = view
                    && socket.send(Message::Binary(v.jpeg.clone())).await.is_err()
                {
                    break;
                }
            }
            message = socket.recv() => {
                if !matches!(message, Some(Ok(m)) if !matches!(m, Message::Close(_))) {
                    break;
                }
            }
        }
    }
}

/// Edge points sent to the page at most (every n-th of the feature set's).
const PAGE_EDGE_POINTS: usize = 1500;

/// The robot state as JSON: what the page shows of it and what `/api/state` answers.
fn state_json(st: &shm_schemas::RobotState) -> serde_json::Value {
    let last = &st.last_command;
    serde_json::json!({
        "mode": st.mode().map_or("unknown", |m| m.name()),
        "faults": faults::names(st.faults).collect::<Vec<_>>(),
        "fault_slave": st.fault_slave,
        "feature_error_px": (st.faults & faults::STALE_FEATURES == 0).then_some(st.servo_error_px),
        "joint_positions_rad": st.joint_positions,
        "joint_velocities_rad_s": st.joint_velocities,
        "desired_px": st.desired_px[..(st.desired_count as usize).min(st.desired_px.len())],
        "camera_velocity": st.camera_velocity,
        "drives": (0..JOINTS).filter(|&i| st.drive_states[i] != 0).map(|i| serde_json::json!({
            "drive": i + 1,
            "state": cia402::State::from_code(st.drive_states[i]).map_or("unknown".into(), |d| d.to_string()),
            "error": cia402::errors::error_code_text(st.drive_error_codes[i]),
            "error_code": st.drive_error_codes[i],
        })).collect::<Vec<_>>(),
        "cycle_overruns": st.cycle_overruns,
        "bus_lost_cycles": st.bus_lost_cycles,
        "bus_roundtrip_p99_us": st.bus_roundtrip_p99_ns as f64 / 1e3,
        "wakeup_bounds_us": shm_schemas::LatencyHistogram::BOUNDS_NS.map(|b| b as f64 / 1e3),
        "wakeup_counts": st.wakeup_latency.counts,
        "last_command": (last.kind != 0).then(|| result_json(last)),
    })
}

/// What the page shows, as JSON.
fn live_json(s: &Hmi) -> serde_json::Value {
    let snap = s.monitor.snapshot();
    let state = snap.fresh_state().map(|st| state_json(&st));
    let features = snap.features.map(|f| {
        let corners: Vec<[f32; 2]> = f.corners().iter().map(|c| [c.x, c.y]).collect();
        let points = f.edge_points();
        let step = points.len().div_ceil(PAGE_EDGE_POINTS).max(1);
        let edges: Vec<[f32; 2]> = points.iter().step_by(step).map(|p| [p.x, p.y]).collect();
        serde_json::json!({ "frame": f.frame_sequence, "corners": corners, "edges": edges, "edge_pixels": f.edge_pixel_count,
            "camera_frames_lost": f.camera_frames_lost, "frames_dropped": f.frames_dropped, "frames_rejected": f.frames_rejected })
    });
    let view = s
        .views
        .borrow()
        .as_ref()
        .map(|v| serde_json::json!({ "frame": v.sequence, "size": [v.frame_size.0, v.frame_size.1] }));
    serde_json::json!({
        "state": state,
        "features": features,
        "view": view,
        "camera_fps": snap.camera_fps,
        "vision_fps": snap.vision_fps,
        "limits_rad": s.limits_rad,
        "joints": JOINTS,
        "read_only": s.access.read_only(),
        "token_needed": s.access.token_needed(),
    })
}
