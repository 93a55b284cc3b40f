//! Instruction order where it decides the speed.

/// A scheduling boundary: no instruction moves across it in the compiled code, so whatever
/// the source puts before it is issued before whatever comes after. It emits no instruction
/// (on x86-64 an empty `asm!` with a label operand, which LLVM treats as a block's end; a
/// no-op elsewhere).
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
