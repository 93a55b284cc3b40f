//! SIGTERM and SIGINT: the first sets a flag that the process checks at a period boundary
//! (it then stops safely); a second one exits at once.
//!
//! The way out (the safe torque, the closing sample, joining the loop's thread, closing the
//! iceoryx2 ports) has 100 ms, and most of it runs on the process's SCHED_OTHER threads: the
//! signal's own thread and the supervisor. On a loaded machine every one of their wake-ups
//! waits behind the other processes, so a process with a real-time thread moves its other
//! threads to SCHED_FIFO [`STOPPING_PRIORITY`] at the first signal: above every ordinary
//! process, below every real-time thread (its own loop's included).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit status after a second signal.
pub const SECOND_SIGNAL_EXIT: i32 = 130;

/// The real-time priority of the way out: the lowest.
pub const STOPPING_PRIORITY: i32 = 1;

/// Installs the handler; the flag turns true at the first signal.
pub fn install() -> Result<Arc<AtomicBool>, ctrlc::Error> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            std::process::exit(SECOND_SIGNAL_EXIT);
        }
        raise_for_exit();
    })?;
    Ok(flag)
}

/// Moves every SCHED_OTHER thread of this process to SCHED_FIFO [`STOPPING_PRIORITY`] if one
/// of its threads is real-time (a process set up without real-time stays as it is); returns
/// how many moved. A thread the kernel refuses stays where it was.
pub fn raise_for_exit() -> usize {
    let threads = crate::rt::process_threads();
    if !threads.iter().any(|t| t.is_realtime()) {
        return 0;
    }
    threads
        .iter()
        .filter(|t| !t.is_realtime())
        .filter(|t| crate::rt::set_fifo(t.tid, STOPPING_PRIORITY).is_ok())
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::process_threads;

    const CHILD: &str = "SVC_SIGNALS_RAISE_CHILD";

    /// In a process of its own (this test binary again, this test only), since it changes
    /// the scheduling of every thread there: nothing moves while no thread is real-time; once
    /// one is, every other moves to SCHED_FIFO 1 and the real-time one keeps its priority.
    #[test]
    fn the_way_out_runs_real_time_only_in_a_real_time_process() {
        if std::env::var_os(CHILD).is_some() {
            let (tx, rx) = std::sync::mpsc::channel::<()>();
            let sleeper = std::thread::spawn(move || rx.recv());
            assert_eq!(raise_for_exit(), 0, "no real-time thread: nothing moves");
            assert!(process_threads().iter().all(|t| !t.is_realtime()));
            if crate::rt::set_fifo(0, 10).is_err() {
                println!("SKIP: SCHED_FIFO not allowed here");
                return;
            }
            let others = process_threads().len() - 1;
            assert_eq!(raise_for_exit(), others);
            let me = crate::rt::gettid();
            for t in process_threads() {
                let want = if t.tid == me { 10 } else { STOPPING_PRIORITY };
                assert_eq!(
                    (t.policy, t.priority),
                    (libc::SCHED_FIFO, want),
                    "{}",
                    t.name
                );
            }
            tx.send(()).unwrap();
            sleeper.join().unwrap().unwrap();
            return;
        }
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "signals::tests::the_way_out_runs_real_time_only_in_a_real_time_process",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD, "1")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains("1 passed"), "the child ran no test: {text}");
        if let Some(line) = text.lines().find(|l| l.starts_with("SKIP")) {
            eprintln!("{line}: only the first half ran");
        }
    }
}
