//! `hardware::sensor`.

use fofpid_hardware::sensor::*;
use nalgebra::Vector3;
use proptest::prelude::*;

const T: f64 = 1e-3;

fn v(a: f64, b: f64, c: f64) -> Vector3<f64> {
    Vector3::new(a, b, c)
}

#[test]
fn quantisation_steps_are_visible() {
    let mut s = Sensor::<f64>::new(
        SensorConfig {
            counts_per_rev: Some(4096),
            ..Default::default()
        },
        T,
    );
    let step = std::f64::consts::TAU / 4096.0;
    // A slow ramp: the measurement moves in whole counts only.
    let mut seen = Vec::new();
    for k in 0..1000 {
        let q = 1e-5 * k as f64;
        let (qm, _) = s.step(&v(q, -q, 0.3), &v(0.0, 0.0, 0.0));
        let counts = qm[0] / step;
        assert!((counts - counts.round()).abs() < 1e-9, "{counts}");
        assert!((qm[0] - q).abs() <= step / 2.0 + 1e-15);
        seen.push(qm[0]);
    }
    seen.dedup();
    // 0.01 rad of ramp is 6.5 counts, rounded to the nearest: levels 0 to 7, not 1000.
    assert_eq!(seen.len(), 8, "{seen:?}");
}

#[test]
fn delay_is_exactly_k_samples() {
    for d in [1usize, 3, 7] {
        let mut s = Sensor::<f64>::new(
            SensorConfig {
                delay: d,
                ..Default::default()
            },
            T,
        );
        for k in 0..50usize {
            let (qm, dqm) = s.step(&v(k as f64, 0.0, 0.0), &v(2.0 * k as f64, 0.0, 0.0));
            let want = k.saturating_sub(d) as f64;
            assert_eq!((qm[0], dqm[0]), (want, 2.0 * want), "d {d} k {k}");
        }
    }
}

#[test]
fn differencing_gives_the_slope_of_the_measured_positions() {
    let mut s = Sensor::<f64>::new(
        SensorConfig {
            velocity: Velocity::Differencing,
            ..Default::default()
        },
        T,
    );
    let (_, dq0) = s.step(&v(0.0, 0.0, 0.0), &v(9.0, 9.0, 9.0));
    assert_eq!(dq0, v(0.0, 0.0, 0.0), "no previous sample");
    let (_, dq1) = s.step(&v(0.002, -0.001, 0.0), &v(9.0, 9.0, 9.0));
    assert!((dq1 - v(2.0, -1.0, 0.0)).norm() < 1e-12, "{dq1}");
}

#[test]
fn noise_is_seeded_and_of_the_given_sigma() {
    let cfg = SensorConfig {
        position_sigma: 1e-3,
        velocity: Velocity::Tachometer { sigma: 0.01 },
        seed: 42,
        ..Default::default()
    };
    let (mut a, mut b) = (Sensor::<f64>::new(cfg, T), Sensor::<f64>::new(cfg, T));
    let mut sq = 0.0;
    for _ in 0..20_000 {
        let x = a.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0));
        let y = b.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0));
        assert_eq!(x, y, "same seed, same bits");
        sq += (x.0[0] - 0.5).powi(2);
    }
    let sigma = (sq / 20_000.0).sqrt();
    assert!((sigma - 1e-3).abs() < 3e-5, "{sigma}");
    a.reset();
    let mut c = Sensor::<f64>::new(cfg, T);
    assert_eq!(
        a.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0)),
        c.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0))
    );
}

/// A sensor replaying a tape of its seed measures what the live one does, with a tape of
/// exactly its draws (`draws_per_step` a measurement) and with one that runs out early.
#[test]
fn a_sensor_replaying_its_noise_measures_the_same() {
    let tacho = Velocity::Tachometer { sigma: 0.01 };
    let configs = [
        (SensorConfig::default(), 0),
        (
            SensorConfig {
                counts_per_rev: Some(4096),
                velocity: Velocity::Differencing,
                ..Default::default()
            },
            0,
        ),
        (
            SensorConfig {
                position_sigma: 1e-3,
                seed: 5,
                ..Default::default()
            },
            3,
        ),
        (
            SensorConfig {
                velocity: tacho,
                seed: 6,
                ..Default::default()
            },
            3,
        ),
        (
            SensorConfig {
                position_sigma: 1e-3,
                velocity: tacho,
                delay: 2,
                seed: 7,
                ..Default::default()
            },
            6,
        ),
    ];
    let steps = 200;
    for (cfg, draws) in configs {
        assert_eq!(cfg.draws_per_step(), draws, "{cfg:?}");
        for len in [draws * steps, draws * steps / 2] {
            let mut live = Sensor::<f64>::new(cfg, T);
            let mut taped = Sensor::<f64>::new(cfg, T);
            taped.replay(&fofpid_hardware::noise::Tape::record(cfg.seed, len));
            for k in 0..steps {
                let x = 1e-3 * k as f64;
                let (q, dq) = (v(x, -x, 0.5 * x), v(1.0, -1.0, 0.5));
                assert_eq!(live.step(&q, &dq), taped.step(&q, &dq), "{cfg:?} k {k}");
            }
        }
    }
}

proptest! {
    /// Off means the true state, to the bit.
    #[test]
    fn an_ideal_sensor_changes_nothing(q in prop::array::uniform3(-10.0f64..10.0), dq in prop::array::uniform3(-50.0f64..50.0)) {
        let mut s = Sensor::<f64>::new(SensorConfig::default(), T);
        let (qm, dqm) = s.step(&Vector3::from(q), &Vector3::from(dq));
        prop_assert_eq!(qm.map(f64::to_bits), Vector3::from(q).map(f64::to_bits));
        prop_assert_eq!(dqm.map(f64::to_bits), Vector3::from(dq).map(f64::to_bits));
    }
}
