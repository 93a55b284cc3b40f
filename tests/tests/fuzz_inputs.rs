//! The fuzz targets' bodies (src/fuzzing.rs) over the seed corpus (`fuzz/seeds/`) and every
//! input a fuzzer found that once failed (`fuzz/regressions/`), in the normal suite: no
//! nightly toolchain, no libFuzzer. A failure here names the file.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The largest single allocation since the last reset: a decoder that allocates what an input
/// declares instead of what it holds shows here, as libFuzzer's malloc limit shows it there.
struct Largest;
static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only records the size.
unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static ALLOC: Largest = Largest;

/// What one input may allocate at once: its own size many times over, never gigabytes.
const LIMIT: usize = 64 << 20;

fn inputs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn every_seed_and_every_found_input_passes_its_target() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    for (name, body) in e2e_tests::fuzzing::TARGETS {
        let seeds = inputs(&root.join("seeds").join(name));
        assert!(!seeds.is_empty(), "{name}: no seeds in fuzz/seeds/{name}");
        let found = inputs(&root.join("regressions").join(name));
        for p in seeds.iter().chain(&found) {
            let data = std::fs::read(p).unwrap();
            LARGEST.store(0, Ordering::Relaxed);
            let r = std::panic::catch_unwind(|| body(&data));
            assert!(r.is_ok(), "{name}: {} fails its target", p.display());
            let most = LARGEST.load(Ordering::Relaxed);
            assert!(
                most <= LIMIT,
                "{name}: {} made one allocation of {most} bytes",
                p.display()
            );
        }
        if name == "recording" {
            // Real recordings (with their run metadata and summary) pass the length checks.
            for p in &seeds {
                let data = std::fs::read(p).unwrap();
                let r = ops::recording::Recording::from_bytes(&data, p);
                assert!(r.is_ok(), "{}: {:?}", p.display(), r.err());
                assert!(r.unwrap().run().is_ok(), "{}: no run metadata", p.display());
            }
        }
        eprintln!(
            "{name}: {} seeds, {} found inputs",
            seeds.len(),
            found.len()
        );
    }
}
