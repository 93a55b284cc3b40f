//! Many runs at once: jobs of one controller structure and one run length advance together in
//! SIMD lanes (structure of arrays), each lane bit for bit the scalar run, each with its own
//! early cut-off. Both plant sides run in lanes; the lanes of a batch share the rig (one plant
//! file, one noise realisation, as the scalar runs of the same jobs would).

use control::ControlOptions;
use control::Gains;

use crate::run::{Rig, RunOutcome, Score};

/// One run of a batch: a controller's gains, its scenario, and (for scoring) its cut-off.
#[derive(Clone, Debug)]
pub struct Job {
    pub gains: Gains,
    pub scenario: arm::Scenario,
    pub cutoff: f64,
}

/// How a batch is computed: the lane width and the instructions. Every path gives the same
/// bits (no fused multiply-adds anywhere, the same operations in the same order per lane);
/// only the speed differs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BatchPath {
    /// 4 × f64 in plain Rust (SSE2 pairs on x86-64), on any CPU.
    Portable,
    /// 4 × f64 in 256-bit AVX2 registers.
    Avx2,
    /// 8 × f64 in AVX2: two independent groups of four in flight.
    Avx2x8,
    /// 8 × f64 in 512-bit AVX-512 registers.
    Avx512,
}

impl BatchPath {
    pub const ALL: [BatchPath; 4] = [
        BatchPath::Portable,
        BatchPath::Avx2,
        BatchPath::Avx2x8,
        BatchPath::Avx512,
    ];

    /// Runs per batch.
    pub fn lanes(self) -> usize {
        match self {
            BatchPath::Portable | BatchPath::Avx2 => 4,
            BatchPath::Avx2x8 | BatchPath::Avx512 => 8,
        }
    }

    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            BatchPath::Portable => "portable",
            BatchPath::Avx2 => "avx2",
            BatchPath::Avx2x8 => "avx2x8",
            BatchPath::Avx512 => "avx512",
        }
    }

    /// The name with the lane width, for messages.
    pub fn name(self) -> &'static str {
        match self {
            BatchPath::Portable => "portable (4 × f64)",
            BatchPath::Avx2 => "avx2 (4 × f64)",
            BatchPath::Avx2x8 => "avx2 (8 × f64: two groups of 4)",
            BatchPath::Avx512 => "avx512 (8 × f64)",
        }
    }

    /// Whether this CPU runs the path.
    pub fn runs_here(self) -> bool {
        match self {
            BatchPath::Portable => true,
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx2 | BatchPath::Avx2x8 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The paths this CPU can run, portable first.
    pub fn available() -> Vec<BatchPath> {
        BatchPath::ALL
            .into_iter()
            .filter(|p| p.runs_here())
            .collect()
    }

    /// The fastest path on this CPU: the widest registers, one group in flight (on the CPUs
    /// measured, two AVX2 groups of four were slower than one, and on Zen 5 two AVX-512 groups
    /// of eight than one: the register file is too small for both groups' chains; see the
    /// README's engine section).
    pub fn best() -> BatchPath {
        [BatchPath::Avx512, BatchPath::Avx2, BatchPath::Portable]
            .into_iter()
            .find(|p| p.runs_here())
            .unwrap_or(BatchPath::Portable)
    }

    /// Jobs of one group (one structure, one length), in batches of `self.lanes()` that
    /// advance together and are compacted as runs stop (see `engine::run`).
    fn run(
        self,
        jobs: &[Job],
        rig: &Rig,
        options: ControlOptions,
        record: bool,
    ) -> Vec<(Score, RunOutcome)> {
        use crate::kernels::*;
        let out = match self {
            BatchPath::Portable => portable_x4::run(jobs, rig, options, record),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx2 => avx2_x4::run(jobs, rig, options, record),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx2x8 => avx2_x8::run(jobs, rig, options, record),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx512 => avx512_x8::run(jobs, rig, options, record),
            #[cfg(not(target_arch = "x86_64"))]
            _ => None,
        };
        // A path this CPU does not run (only a caller that did not check `runs_here` asks for
        // one) runs as portable batches of four: the same results.
        out.unwrap_or_else(|| BatchPath::Portable.run(jobs, rig, options, record))
    }
}

/// The most batches that advance together in one group: enough for a tuner's share of a
/// league (half of the paper's 40 players on each of two cores), few enough that their state
/// stays in L2 (a batch of four FOFPD-FOPID controllers is 32 kB, the stand-in's plant 4 kB;
/// eight of them fit in these EPYCs' 512 kB).
pub const MAX_BATCHES: usize = 8;

/// Which SIMD path the batches take on this machine.
pub fn batch_path() -> &'static str {
    BatchPath::best().name()
}

/// Runs `jobs` on `rig` in SIMD lanes on the fastest path of this CPU ([`BatchPath::best`]),
/// and a group of one job (one structure, one length) alone on the scalar path: a batch
/// costs about as much for one run as for all its lanes (the others run copies), more than
/// one scalar run (on Zen 5, an AVX-512 batch of eight 10 s runs 27 ms, one scalar run 19
/// ms). Each result is bit for bit the scalar one.
pub fn run_batch(
    jobs: &[Job],
    rig: &Rig,
    options: ControlOptions,
    record: bool,
) -> Vec<(Score, RunOutcome)> {
    let best = BatchPath::best();
    run_groups(jobs, rig, options, record, &|n| (n > 1).then_some(best))
}

/// Runs `jobs` on `path`, `path.lanes()` at a time, up to [`MAX_BATCHES`] batches advancing
/// together and compacted as runs stop (a batch's lanes past its last job run copies of its
/// first, whose results are dropped). Jobs of different structures or lengths, or whose
/// gains filter or compensate the friction of different joints (the lanes of one group share
/// their operators' shape), are grouped apart; the results come back in the order of `jobs`.
pub fn run_batch_with(
    path: BatchPath,
    jobs: &[Job],
    rig: &Rig,
    options: ControlOptions,
    record: bool,
) -> Vec<(Score, RunOutcome)> {
    run_groups(jobs, rig, options, record, &|_| Some(path))
}

/// `jobs` in groups (one structure, one length, one operator shape), each group on the path
/// `path_for(its size)` gives, or alone on the scalar path for `None`.
fn run_groups(
    jobs: &[Job],
    rig: &Rig,
    options: ControlOptions,
    record: bool,
    path_for: &dyn Fn(usize) -> Option<BatchPath>,
) -> Vec<(Score, RunOutcome)> {
    let mut out: Vec<Option<(Score, RunOutcome)>> = (0..jobs.len()).map(|_| None).collect();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, j) in jobs.iter().enumerate() {
        match groups.iter_mut().find(|g| {
            let f = &jobs[g[0]];
            f.gains.controller() == j.gains.controller()
                && f.scenario.ticks == j.scenario.ticks
                && f.gains.shape() == j.gains.shape()
        }) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    for g in groups {
        let Some(path) = path_for(g.len()) else {
            for &i in &g {
                out[i] = Some(crate::run::scalar(&jobs[i], rig, options, record));
            }
            continue;
        };
        for chunk in g.chunks(path.lanes() * MAX_BATCHES) {
            let group: Vec<Job> = chunk.iter().map(|&i| jobs[i].clone()).collect();
            let results = path.run(&group, rig, options, record);
            for (&i, r) in chunk.iter().zip(results) {
                out[i] = Some(r);
            }
        }
    }
    out.into_iter().map(|r| r.expect("every job ran")).collect()
}
