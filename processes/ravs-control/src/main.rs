//! `ravs-control`: the control cycle.

fn main() -> std::process::ExitCode {
    cell::process_main(
        "ravs-control",
        "Run the control cycle on the newest features and publish the robot state",
        |cell, shutdown, count| {
            let mut law: Box<dyn cell::law::Law> = match cell.control.law {
                rt_config::LawKind::Ibvs => Box::new(cell::servo_law::IbvsLaw::new(cell)?),
                rt_config::LawKind::Hold => Box::new(cell::law::HoldLaw),
            };
            cell::control::run(cell, shutdown, law.as_mut(), count).map(|_| ())
        },
    )
}
