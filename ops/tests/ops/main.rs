//! The operations' tests, through the library's public interface: one test binary (the
//! library compiled once, not again as a test harness).

mod bench {
    mod machine;
    mod os_floor;
}
mod calibrate;
mod chaos;
mod collect;
mod exporter;
mod launch;
mod monitor;
mod recording;
mod scene;
mod top;
