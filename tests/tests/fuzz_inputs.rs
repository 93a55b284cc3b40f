//! The fuzz targets' bodies (src/fuzzing.rs) over the seed corpus (`fuzz/seeds/`) and every
//! input a fuzzer found that once failed (`fuzz/regressions/`), in the normal suite: no
//! nightly toolchain, no libFuzzer. A failure here names the file.

use std::path::{Path, PathBuf};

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
            let r = std::panic::catch_unwind(|| body(&data));
            assert!(r.is_ok(), "{name}: {} fails its target", p.display());
        }
        eprintln!(
            "{name}: {} seeds, {} found inputs",
            seeds.len(),
            found.len()
        );
    }
}
