//! What a started program inherits: none of our descriptors but its standard streams.

use std::process::Command;

/// Whether `/bin/sh`, started by `cmd`, has descriptor `fd` open.
fn child_has(mut cmd: Command, fd: i32) -> bool {
    cmd.args(["-c", &format!("test -e /proc/$$/fd/{fd}")])
        .status()
        .expect("/bin/sh runs")
        .success()
}

#[test]
fn a_started_program_inherits_none_of_our_descriptors() {
    // A descriptor without close-on-exec, as iceoryx2 opens its files, at a number the shell
    // does not use itself.
    // SAFETY: open(2)/fcntl(2)/close(2) on descriptors this test owns.
    let fd = unsafe {
        let f = libc::open(c"/dev/null".as_ptr(), libc::O_RDONLY);
        assert!(f >= 0, "open /dev/null");
        let high = libc::fcntl(f, libc::F_DUPFD, 900);
        libc::close(f);
        high
    };
    assert!(fd >= 900, "F_DUPFD gave {fd}");
    assert!(
        child_has(Command::new("/bin/sh"), fd),
        "a plain Command passes descriptor {fd} on: the case this guards against"
    );
    assert!(
        !child_has(ops::launch::command("/bin/sh"), fd),
        "ops::launch::command let descriptor {fd} through"
    );
    // Its standard streams still reach it.
    let out = ops::launch::command("/bin/sh")
        .args(["-c", "echo through"])
        .output()
        .expect("/bin/sh runs");
    assert_eq!(String::from_utf8_lossy(&out.stdout), "through\n");
    // SAFETY: our own descriptor.
    unsafe { libc::close(fd) };
}
