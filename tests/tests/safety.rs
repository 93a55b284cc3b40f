//! The daemon's guards, exercised through its real iceoryx2 services from this test process:
//! a request in another protocol version is refused by name, and a NaN joint state stops the
//! run in `fault` with a zero torque, without taking the daemon down.

use std::time::{Duration, Instant};

use shm_schema::*;

fn ask(
    client: &iceoryx2::port::client::Client<
        iceoryx2::prelude::ipc::Service,
        DaemonRequest,
        (),
        DaemonReply,
        (),
    >,
    req: DaemonRequest,
) -> DaemonReply {
    let pending = client.send_copy(req).expect("send");
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        if let Some(r) = pending.receive().expect("receive") {
            return *r.payload();
        }
        assert!(Instant::now() < deadline, "no reply");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn protocol_mismatch_and_nan_state() {
    // This test feeds the states by hand, at its own pace: a long state deadline.
    let sys = e2e_tests::start_with(
        "safety",
        e2e_tests::SystemOptions {
            deadline_ms: Some(1000),
            ..Default::default()
        },
    );
    let names = Names::new(&sys.namespace).unwrap();
    let node = node("safety-test").unwrap();
    let client = daemon_client(&node, &names).unwrap();

    let r = ask(
        &client,
        DaemonRequest {
            protocol: PROTOCOL_VERSION + 1,
            ..Default::default()
        },
    );
    assert_eq!(r.ok, 0);
    let m = message(&r.message);
    assert!(
        m.contains("protocol mismatch") && m.contains(&format!("v{}", PROTOCOL_VERSION + 1)),
        "{m}"
    );

    // Load fofpd-i with small valid gains and start a run, then feed it states ourselves.
    let gains = control::GainSet::from_flat(
        control::ControllerId::FofpdI,
        &[1.0, 0.1, -1.0, -1.0, 0.5, 0.5].repeat(3),
    )
    .unwrap();
    let load = DaemonRequest::load(&gains.gains, control::ControlOptions::default());
    let r = ask(&client, load);
    assert_eq!(r.ok, 1, "{}", message(&r.message));
    // An out-of-range order is refused with the joint and field named.
    let mut bad = load;
    bad.gains[1][4] = 1.5;
    let r = ask(&client, bad);
    let m = message(&r.message);
    assert!(r.ok == 0 && m.contains("[L2]") && m.contains("mu"), "{m}");

    let run_id = 4242;
    let r = ask(
        &client,
        DaemonRequest {
            run_id,
            sync: SyncMode::Lockstep as u32,
            ..DaemonRequest::command(DaemonCommand::Start)
        },
    );
    assert_eq!(r.ok, 1, "{}", message(&r.message));
    let states = joint_state_publisher(&node, &names).unwrap();
    let torques = torque_subscriber(&node, &names).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let good = JointState {
        run_id,
        seq: 0,
        t: 0.0,
        q: [0.1, -0.6, -0.9],
        publish_ns: timing::monotonic_ns(),
        ..Default::default()
    };
    states.send_copy(good).unwrap();
    let first = wait_torque(&torques, 0);
    assert!(first.tau.iter().all(|t| t.is_finite()) && first.status == 0);

    let nan = JointState {
        seq: 1,
        t: 0.001,
        q: [f64::NAN, -0.6, -0.9],
        publish_ns: timing::monotonic_ns(),
        ..good
    };
    states.send_copy(nan).unwrap();
    let answer = wait_torque(&torques, 1);
    assert_eq!(answer.tau, [0.0; 3], "a bad state gets a zero torque");
    assert_eq!(answer.status, STATUS_SAFE);
    assert_eq!(answer.cause, Cause::BadState.to_wire());
    let r = ask(&client, DaemonRequest::default());
    assert_eq!(r.state(), Ok(DaemonState::Fault));
    let m = message(&r.message);
    assert!(
        m.contains("not finite") && m.contains("state 1") && m.contains("fault"),
        "{m}"
    );
    // Still serving: STOP clears the fault.
    let r = ask(&client, DaemonRequest::command(DaemonCommand::Stop));
    assert_eq!((r.ok, r.state()), (1, Ok(DaemonState::Idle)));
}

fn wait_torque(
    sub: &iceoryx2::port::subscriber::Subscriber<
        iceoryx2::prelude::ipc::Service,
        TorqueCommand,
        (),
    >,
    seq: u64,
) -> TorqueCommand {
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        while let Some(c) = sub.receive().unwrap() {
            if c.answers_seq == seq {
                return *c.payload();
            }
        }
        assert!(Instant::now() < deadline, "no torque for state {seq}");
        std::thread::sleep(Duration::from_micros(200));
    }
}
