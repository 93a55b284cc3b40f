//! `cargo bench -p fofpidd --bench transport_alloc`: heap allocations of the iceoryx2 transport
//! itself, per sample, counted with a counting global allocator (publisher → subscriber in one
//! process, the same calls the daemon's cycle makes). The cycle's own code is proven
//! allocation-free by `daemon/tests/cycle_alloc.rs`; this is the part behind the seam.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use shm_schema::{Names, Telemetry, TorqueCommand};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count(label: &str, n: u64, mut f: impl FnMut()) {
    for _ in 0..100 {
        f();
    }
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..n {
        f();
    }
    let a = ALLOCS.load(Ordering::Relaxed) - before;
    println!(
        "{label:<44} {a:>7} allocations in {n} calls = {:.2} per call",
        a as f64 / n as f64
    );
}

fn main() {
    let names = Names::new(&format!("alloc-bench-{}", std::process::id())).expect("namespace");
    let node = shm_schema::node("alloc-bench").expect("node");
    let torque_pub = shm_schema::torque_publisher(&node, &names).expect("publisher");
    let torque_sub = shm_schema::torque_subscriber(&node, &names).expect("subscriber");
    let tel_pub = shm_schema::telemetry_publisher(&node, &names).expect("publisher");
    let tel_sub = shm_schema::telemetry_subscriber(&node, &names).expect("subscriber");
    let server = shm_schema::daemon_server(&node, &names).expect("server");
    const N: u64 = 10_000;
    println!(
        "iceoryx2 transport, heap allocations per call (counting global allocator, {N} calls):"
    );
    count("publisher.send_copy(TorqueCommand)", N, || {
        torque_pub
            .send_copy(TorqueCommand::default())
            .expect("send");
        while torque_sub.receive().expect("receive").is_some() {}
    });
    count("subscriber.receive() with nothing pending", N, || {
        assert!(torque_sub.receive().expect("receive").is_none());
    });
    count("publisher.send_copy(Telemetry) + receive", N, || {
        tel_pub.send_copy(Telemetry::default()).expect("send");
        while tel_sub.receive().expect("receive").is_some() {}
    });
    count("server.receive() with no request pending", N, || {
        assert!(server.receive().expect("receive").is_none());
    });
}
