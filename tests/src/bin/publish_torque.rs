//! `publish_torque NAMESPACE`: tries to publish one torque command on `NAMESPACE/torque`, as an
//! intruder would; the access test runs it as another user. Exits 0 only if it published.

fn main() -> std::process::ExitCode {
    let ns = std::env::args().nth(1).unwrap_or_default();
    let result = (|| -> Result<(), shm_schema::TransportError> {
        let names = shm_schema::Names::new(&ns)?;
        let node = shm_schema::node("intruder")?;
        let publisher = shm_schema::torque_publisher(&node, &names)?;
        publisher
            .send_copy(shm_schema::TorqueCommand {
                tau: [200.0; 3],
                ..Default::default()
            })
            .map_err(|error| shm_schema::TransportError::Send {
                what: "torque",
                error,
            })?;
        Ok(())
    })();
    match result {
        Ok(()) => {
            println!("published a torque on {ns}/torque");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
