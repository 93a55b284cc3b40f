//! Instruction order where it decides the speed.

/// A scheduling boundary: it emits no instruction, but it ends a basic block (on x86-64 an
/// empty `asm!` with a label operand, which LLVM must treat as a possible jump; a no-op
/// elsewhere), and LLVM's instruction schedulers reorder only within a block. So the work
/// the source puts before it is issued ahead of the work that comes after. (An optimisation
/// that moves an instruction to where its value is used could still carry it across; in the
/// plant's stage the machine code keeps the source's order, docs/performance.md.)
///
/// For interleaving independent dependency chains: an out-of-order core overlaps two chains
/// only if both are in its window at once, and LLVM's scheduler, left alone, puts each chain
/// in one run (to save registers), so that the operations waiting on one chain's slow steps
/// fill the window while the other chain's ready work waits behind them. A boundary between
/// the steps of each keeps them interleaved in the order the source gives
/// ([`crate::Dynamics::stage`]).
#[inline(always)]
pub fn boundary() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the template is a comment: it never jumps to the label, touches no memory,
    // stack or flags, and the label's block does nothing.
    unsafe {
        core::arch::asm!(
            "/* {} */",
            label {},
            options(nomem, nostack, preserves_flags)
        )
    }
}
