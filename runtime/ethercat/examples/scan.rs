//! Scans an EtherCAT bus and lists its slaves (position, name, identity, station address),
//! as `ravs bus scan` does: `sudo target/release/examples/scan ravs-bus0` after `ravs bus up`
//! (or your NIC's name for a real bus; raw sockets need CAP_NET_RAW).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let interface = std::env::args().nth(1).unwrap_or_else(|| "ravs-bus0".into());
    let mut master = ethercat::Master::open(&interface)?;
    let slaves = master.scan()?;
    println!("{} slaves on {interface}", slaves.len());
    for s in slaves {
        println!(
            "  {:>2}: {:<24} vendor {:#010x} product {:#010x} revision {:#010x} station {:#06x}",
            s.position, s.name, s.vendor, s.product, s.revision, s.station
        );
    }
    Ok(())
}
