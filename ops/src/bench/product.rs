//! Phases 2 and 4: the real processes, free-coupled (the trigger's wake-up) and in lockstep (the
//! round trip), placed as the floors are.

use super::*;

pub(super) fn system(opts: &BenchOptions) -> Result<System> {
    System::start(SystemOptions {
        daemon_args: vec![
            "--cpu".into(),
            opts.cpu.to_string(),
            "--priority".into(),
            opts.priority.to_string(),
            "--trigger".into(),
            opts.trigger.as_str().into(),
        ],
        plant_args: vec![
            "--cpu".into(),
            opts.plant_cpu.to_string(),
            "--priority".into(),
            opts.priority.to_string(),
        ],
        ..SystemOptions::default()
    })
}

pub(super) fn free_run(
    sys: &System,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<crate::collect::IpcRun> {
    let mut scenario = ScenarioId::Tracking.scenario();
    scenario.ticks = cycles;
    let settings = RunSettings {
        sync: SyncMode::Free,
        pace: Pace::Realtime,
        control: ControlOptions::default(),
        plant_path: [0; shm_schema::PLANT_PATH_LEN],
        switch: None,
    };
    ipc::run(
        sys.connection(),
        &hold_still()?.gains,
        &scenario,
        settings,
        false,
        stop,
    )
}

pub(super) fn lockstep_run(
    sys: &System,
    cycles: u64,
    stop: &AtomicBool,
) -> Result<crate::collect::IpcRun> {
    let gains = GainSet::resolve("tuned", ControllerId::FofpdFopid)?;
    let mut scenario = ScenarioId::Tracking.scenario();
    scenario.ticks = cycles;
    let settings = RunSettings {
        sync: SyncMode::Lockstep,
        pace: Pace::Realtime,
        control: ControlOptions::default(),
        plant_path: [0; shm_schema::PLANT_PATH_LEN],
        switch: None,
    };
    ipc::run(
        sys.connection(),
        &gains.gains,
        &scenario,
        settings,
        false,
        stop,
    )
}

// ---------------------------------------------------------------- OS floor
