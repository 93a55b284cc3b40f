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
    let load = ops::connection::load_request(&gains.gains, control::ControlOptions::default());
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

fn ask_plant(
    client: &iceoryx2::port::client::Client<
        iceoryx2::prelude::ipc::Service,
        PlantRequest,
        (),
        PlantReply,
        (),
    >,
    req: PlantRequest,
) -> PlantReply {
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

/// Huge values in a state, malformed commands to either service, a refused injection: each is
/// refused (or faults the run) with a reason, and both keep serving.
#[test]
fn huge_states_and_malformed_commands_are_refused_with_a_reason() {
    let sys = e2e_tests::start_with(
        "malformed",
        e2e_tests::SystemOptions {
            deadline_ms: Some(1000),
            ..Default::default()
        },
    );
    let names = Names::new(&sys.namespace).unwrap();
    let node = node("malformed-test").unwrap();
    let daemon = daemon_client(&node, &names).unwrap();
    let plant = plant_client(&node, &names).unwrap();

    // Unknown command kinds, named with the valid ones.
    let r = ask(
        &daemon,
        DaemonRequest {
            kind: 99,
            ..Default::default()
        },
    );
    let m = message(&r.message);
    assert!(
        r.ok == 0 && m.contains("code 99") && m.contains("1 load"),
        "{m}"
    );
    let r = ask_plant(
        &plant,
        PlantRequest {
            kind: 42,
            ..Default::default()
        },
    );
    let m = message(&r.message);
    assert!(
        r.ok == 0 && m.contains("code 42") && m.contains("1 setup"),
        "{m}"
    );
    // A plant request of another protocol, and a set-up with a non-finite field.
    let r = ask_plant(
        &plant,
        PlantRequest {
            protocol: 1,
            ..Default::default()
        },
    );
    assert!(r.ok == 0 && message(&r.message).contains("protocol mismatch"));
    let mut setup = PlantRequest::setup(
        &arm::ScenarioId::Tracking.scenario(),
        1,
        SyncMode::Lockstep,
        Pace::Asap,
    );
    setup.q0[2] = f64::INFINITY;
    let r = ask_plant(&plant, setup);
    let m = message(&r.message);
    assert!(r.ok == 0 && m.contains("q0") && m.contains("finite"), "{m}");
    // Fault injection is off unless the daemon was started with --allow-inject.
    let r = ask(
        &daemon,
        DaemonRequest {
            arg: 100,
            ..DaemonRequest::command(DaemonCommand::Inject)
        },
    );
    let m = message(&r.message);
    assert!(r.ok == 0 && m.contains("--allow-inject"), "{m}");
    // Bad loads: a controller code out of range, a GL memory beyond the limit.
    let gains = control::GainSet::resolve("paper", control::ControllerId::FofpdI).unwrap();
    let mut load = ops::connection::load_request(&gains.gains, control::ControlOptions::default());
    load.controller = 8;
    assert!(message(&ask(&daemon, load).message).contains("controller code 8"));
    let mut load = ops::connection::load_request(&gains.gains, control::ControlOptions::default());
    load.method = Method::GrunwaldLetnikov.to_wire();
    load.gl_memory = 10_000_000;
    let m = message(&ask(&daemon, load).message);
    assert!(m.contains("gl_memory") && m.contains("1..=10000"), "{m}");

    // A huge (finite) joint angle faults the run with a zero torque.
    let load = ops::connection::load_request(&gains.gains, control::ControlOptions::default());
    assert_eq!(ask(&daemon, load).ok, 1);
    let run_id = 77;
    let start = DaemonRequest {
        run_id,
        ..DaemonRequest::command(DaemonCommand::Start)
    };
    assert_eq!(ask(&daemon, start).ok, 1);
    let states = joint_state_publisher(&node, &names).unwrap();
    let torques = torque_subscriber(&node, &names).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let huge = JointState {
        run_id,
        q: [1e300, -0.6, -0.9],
        publish_ns: timing::monotonic_ns(),
        ..Default::default()
    };
    states.send_copy(huge).unwrap();
    let answer = wait_torque(&torques, 0);
    assert_eq!((answer.tau, answer.status), ([0.0; 3], STATUS_SAFE));
    let r = ask(&daemon, DaemonRequest::default());
    assert_eq!(r.state(), Ok(DaemonState::Fault));
    assert_eq!(r.fault.cause(), Cause::BadState);
    // Both still serve.
    assert_eq!(
        ask(&daemon, DaemonRequest::command(DaemonCommand::Stop)).ok,
        1
    );
    assert_eq!(ask_plant(&plant, PlantRequest::default()).ok, 1);
}
