//! `ravs-control`: the servo thread and the cycle. The servo thread waits for each new feature
//! set and runs the law on it; the cycle (the real-time thread) reads the newest command
//! lock-free, judges its freshness, and moves the joints through the drive under every limit
//! and the operator's mode ([`crate::cycle`]); the robot state goes out every cycle. The two
//! exchange only triple buffers (the joints one way, the command the other) and bounded
//! queues for the operator's commands to the law, so a slow law never delays a cycle.
//!
//! The law and the drive are the two seams: [`Law`] ([`HoldLaw`], which keeps the arm still,
//! or the IBVS law of [`crate::servo_law`]) and [`Drive`] ([`SimulatedDrive`], an ideal arm
//! that follows the limited velocity, or [`EthercatDrive`], the CiA 402 drives on the bus).
//! Nothing moves until an operator enables the drives and starts the servo.

use crate::cycle::{Cycle, Handled};
use crate::drive::{Drive, EthercatDrive, SimulatedDrive};
use crate::error::CellError;
use crate::law::{CycleView, Law, ServoCommand};
use ipc::clock::now_ns;
use ipc::services::{newest, wait_event};
use ipc::{Services, Shutdown};
use kinematics::Joints;
use realtime::{Periodic, apply};
use rt_config::CellConfig;
use shm_schemas::{CommandRecord, CommandResult, OperatorCommand, Refusal};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::Duration;

/// Commands the queue to the law holds (and results the one back): more than an operator
/// sends in a frame period. Bounded: nothing allocates once made, and neither side waits.
const LAW_QUEUE: usize = 16;

/// Longest wait for a feature set before the servo thread looks at the shutdown flag.
const FEATURE_WAIT: Duration = Duration::from_millis(100);

/// The servo thread: waits for each feature set, runs `law` on it with the newest view of the
/// cycle (joints, engagement), and hands the command to the cycle, until `stop`. Its own
/// iceoryx2 node (ports stay on the thread that made them).
fn servo(
    cell: &CellConfig,
    law: &mut dyn Law,
    cycle_view: &mut triple_buffer::Output<CycleView>,
    commands: &mut triple_buffer::Input<ServoCommand>,
    operator: (&Receiver<OperatorCommand>, &SyncSender<(OperatorCommand, CommandResult)>),
    stop: &AtomicBool,
) -> Result<(), CellError> {
    // Just below the cycle, on its CPUs: the law waits for nothing but the cycle (it would
    // wait for camera and vision at the normal scheduler, and the features grow stale).
    let s = &cell.processes.control;
    apply("control servo", &rt_config::Scheduling { priority: s.priority.saturating_sub(1), ..s.clone() });
    let services = Services::open("control-servo", cell)?;
    let features = services.feature_subscriber()?;
    let listener = services.feature_listener()?;
    let mut skipped = 0u64;
    while !stop.load(Ordering::Relaxed) {
        wait_event(&listener, FEATURE_WAIT)?;
        while let Ok(c) = operator.0.try_recv() {
            // The result queue is as long as the command queue: a full one means the cycle is
            // gone, and then nobody waits for the answer.
            let _ = operator.1.try_send((c, law.command(&c)));
        }
        let Some(f) = newest(&features, &mut skipped)? else { continue };
        if let Err(e) = shm_schemas::check_schema(f.schema) {
            tracing::error!("feature set refused: {e}");
            continue;
        }
        let arrived_ns = now_ns();
        let output = law.on_features(&f, cycle_view.read());
        commands.write(ServoCommand {
            output,
            arrived_ns,
            capture_ns: f.times.capture_ns,
            frame_sequence: f.frame_sequence,
        });
    }
    Ok(())
}

/// Runs the servo thread and the cycle until a termination signal (or `cycles_limit` cycles);
/// returns the cycles run. An error of the servo thread ends the run with that error.
pub fn run(
    cell: &CellConfig,
    shutdown: &Shutdown,
    law: &mut dyn Law,
    cycles_limit: Option<u64>,
) -> Result<u64, CellError> {
    let (mut view_in, mut view_out) = triple_buffer::triple_buffer(&CycleView::idle(Joints::zeros()));
    let (mut commands_in, mut commands_out) = triple_buffer::triple_buffer(&ServoCommand::NONE);
    let (to_law, law_commands) = sync_channel::<OperatorCommand>(LAW_QUEUE);
    let (law_results, from_law) = sync_channel::<(OperatorCommand, CommandResult)>(LAW_QUEUE);
    let law_servoes = law.servoes();
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let (view_out, commands_in, stop_servo) = (&mut view_out, &mut commands_in, &stop);
        let servo_thread = std::thread::Builder::new()
            .name("servo".into())
            // The law's queue ends move to the servo thread: they are its alone.
            .spawn_scoped(scope, move || {
                let r = servo(cell, law, view_out, commands_in, (&law_commands, &law_results), stop_servo);
                stop_servo.store(true, Ordering::Relaxed);
                r
            })
            .map_err(|e| CellError::Thread(format!("servo thread: {e}")))?;
        let ends = CycleEnds { view: &mut view_in, law_out: &mut commands_out, to_law: &to_law, from_law: &from_law };
        let cycled = cycle(cell, shutdown, ends, law_servoes, &stop, cycles_limit);
        stop.store(true, Ordering::Relaxed);
        let served = servo_thread.join().unwrap_or_else(|_| Err(CellError::Thread("the servo thread panicked".into())));
        // The servo thread's error is the cause when it ended the cycle.
        served.and(cycled)
    })
}

/// The cycle's ends of what it shares with the servo thread.
struct CycleEnds<'a> {
    /// The newest joints and engagement, to the law.
    view: &'a mut triple_buffer::Input<CycleView>,
    /// The law's newest command.
    law_out: &'a mut triple_buffer::Output<ServoCommand>,
    /// The operator's commands for the law.
    to_law: &'a SyncSender<OperatorCommand>,
    /// The law's answers to them, each with its command.
    from_law: &'a Receiver<(OperatorCommand, CommandResult)>,
}

/// The cycle, on the calling thread, until `shutdown`, `stop` (the servo thread ended) or
/// `cycles_limit`.
fn cycle(
    cell: &CellConfig,
    shutdown: &Shutdown,
    ends: CycleEnds<'_>,
    law_servoes: bool,
    stop: &AtomicBool,
    cycles_limit: Option<u64>,
) -> Result<u64, CellError> {
    let services = Services::open("control", cell)?;
    let iox = |what: &'static str| move |e: &dyn std::fmt::Debug| ipc::IpcError::iceoryx(what, e);
    let state_out = services.state_publisher()?;
    let results_out = services.result_publisher()?;
    let log_out = services.command_log_publisher()?;
    let commands = services.command_subscriber()?;
    let home = Joints::from_iterator(cell.robot.home_deg.iter().map(|d| d.to_radians()));
    let dt = cell.bus.cycle_us as f64 * 1e-6;
    let (drive, home): (Box<dyn Drive>, Joints) = match cell.bus.drive {
        rt_config::DriveKind::Ethercat => {
            let d = EthercatDrive::open(cell)?;
            let q = d.positions();
            (Box::new(d), q)
        }
        rt_config::DriveKind::Simulated => (Box::new(SimulatedDrive::for_cell(cell, home, dt)), home),
    };
    let mut c = Cycle::new(cell, drive, home, law_servoes)?;
    ends.view.write(CycleView::idle(home));
    let period_ns = cell.bus.cycle_us as u64 * 1000;
    // The cycle runs on this thread, with the configured scheduling.
    apply("control", &cell.processes.control);
    ipc::systemd::ready("cycling");
    tracing::info!(
        cycle_us = cell.bus.cycle_us,
        law = %cell.control.law,
        drive = %cell.bus.drive,
        start = ?cell.control.start,
        "control cycling; the arm moves only on an operator's command"
    );
    let mut wakeup = ethercat::timing::Timing::histogram();
    let mut watchdog = ipc::systemd::Watchdog::from_env();
    let mut periodic = Periodic::new(period_ns, now_ns());
    // The answer to the sender, and the command whole with it to control's log.
    let publish = |command: OperatorCommand, result: CommandResult, answered_ns: u64| {
        results_out.send_copy(result).map_err(|e| iox("command result send")(&e))?;
        log_out.send_copy(CommandRecord { answered_ns, command, result }).map_err(|e| iox("command log send")(&e))?;
        Ok::<_, ipc::IpcError>(())
    };
    while !shutdown.requested() && !stop.load(Ordering::Relaxed) && cycles_limit.is_none_or(|n| c.cycles() < n) {
        let now = now_ns();
        let latency = now.saturating_sub(periodic.deadline_ns());
        ethercat::timing::Timing::record(&mut wakeup, latency);
        let servo_command = *ends.law_out.read();
        while let Some(sample) = commands.receive().map_err(|e| iox("command receive")(&e))? {
            let command = *sample.payload();
            let result = match c.command(&command, now, &servo_command) {
                Handled::Done(r) => Some(r),
                Handled::ToLaw => ends.to_law.try_send(command).err().map(|_| {
                    CommandResult::new(
                        command.kind,
                        command.sequence,
                        Some(Refusal::WrongMode),
                        format_args!("the law has {LAW_QUEUE} commands waiting: send it again"),
                    )
                }),
            };
            if let Some(r) = result {
                c.took(r);
                publish(command, r, now)?;
            }
        }
        while let Ok((command, r)) = ends.from_law.try_recv() {
            c.took(r);
            publish(command, r, now)?;
        }
        if c.take_recovering() {
            // This drive cycle may configure the bus again, holding the loop meanwhile.
            watchdog.allow(ethercat::drives::RECOVERY_BOUND);
            c.step(now, &servo_command);
            watchdog.restore();
        } else {
            c.step(now, &servo_command);
        }
        ends.view.write(CycleView { q: c.q(), engagement: c.engagement() });
        let p99 = c.cycles().is_multiple_of(1000).then(|| wakeup.value_at_quantile(0.99));
        c.set_timing(latency, periodic.overruns, p99);
        state_out.send_copy(*c.state()).map_err(|e| iox("robot state send")(&e))?;
        watchdog.kick();
        periodic.wait(now_ns());
    }
    let (cycles, overruns) = (c.cycles(), periodic.overruns);
    ipc::systemd::stopping();
    let w = ethercat::timing::Timing::summary(&wakeup);
    tracing::info!(
        cycles,
        overruns,
        wakeup_p50_us = w.p50,
        wakeup_p99_us = w.p99,
        wakeup_max_us = w.max,
        "control stopped"
    );
    Ok(cycles)
}
