//! `ravs-control`: the control cycle.

fn main() -> std::process::ExitCode {
    cell::process_main(
        "ravs-control",
        "Run the control cycle on the newest features and publish the robot state",
        |cell, shutdown, count| {
            let mut law: Box<dyn cell::control::Law> = match cell.control.law.as_str() {
                "ibvs" => Box::new(cell::servo_law::IbvsLaw::new(cell)?),
                _ => Box::new(cell::control::HoldLaw),
            };
            cell::control::run(cell, shutdown, law.as_mut(), count).map(|_| ())
        },
    )
}
