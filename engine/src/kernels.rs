//! The loop's two stages, the controller step and the plant step, compiled once per
//! instruction set and lane width, as `control::fuzzy`'s centroid is: each kernel is one
//! function with that ISA's `#[target_feature]`, whose body (the stage, always inlined into it)
//! is compiled with those instructions; the loop calls them through [`Kernels`], chosen once.
//!
//! Inside the controller stage the fuzzy map, one joint's law and the feedback linearisation
//! are separate kernels of the same ISA (a joint's law calls the fuzzy map one or two times),
//! so no function holds more than one copy of the fuzzy map or of the arm model. Every kernel
//! does the same IEEE operations in the same order as the scalar code (no fused
//! multiply-add): only the speed differs.

use arm::lanes::Real;
use arm::Plant;
use control::fuzzy::FuzzyPd;
use control::linearisation::FeedbackLinearisation;
use control::structures::JointController;
use control::ControlOptions;
use control::Controller;
use nalgebra::Vector3;

use crate::run::{Rig, RunOutcome, Score};
use crate::Job;

/// A controller step: `(controller, e, q, dq, θ̇r, θ̈r) → τ`.
pub type ControllerStep<R> = fn(
    &mut Controller<R>,
    &Vector3<R>,
    &Vector3<R>,
    &Vector3<R>,
    &Vector3<R>,
    &Vector3<R>,
) -> Vector3<R>;

/// A plant step: integrate one period with the applied torque held.
pub type PlantStep<R> = fn(&mut Plant<R>, &Vector3<R>);

/// The stages of one lane width on one instruction set. Only made by [`Kernels::scalar`] and
/// by the per-ISA constructors, which check that the CPU has the instructions.
#[derive(Clone, Copy)]
pub struct Kernels<R: Real> {
    name: &'static str,
    controller: ControllerStep<R>,
    plant: PlantStep<R>,
}

impl<R: Real> Kernels<R> {
    /// The path's name (`avx2 (4 × f64)`, ...).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The controller's torque for this tick.
    #[inline]
    pub fn control(
        &self,
        c: &mut Controller<R>,
        e: &Vector3<R>,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        ddr: &Vector3<R>,
    ) -> Vector3<R> {
        (self.controller)(c, e, q, dq, dr, ddr)
    }

    /// One period of the arm with `tau` applied.
    #[inline]
    pub fn integrate(&self, p: &mut Plant<R>, tau: &Vector3<R>) {
        (self.plant)(p, tau)
    }
}

impl<R: Real> Kernels<R> {
    /// The kernels of `path`, if it is a path of lane type `R` that this CPU runs.
    pub fn of(path: crate::BatchPath) -> Option<Kernels<R>> {
        use crate::BatchPath::*;
        use std::any::Any;
        fn erase<T: 'static>(k: Option<T>) -> Option<Box<dyn Any>> {
            k.map(|k| Box::new(k) as Box<dyn Any>)
        }
        let k = match path {
            Portable => erase(portable_x4::kernels()),
            #[cfg(target_arch = "x86_64")]
            Avx2 => erase(avx2_x4::kernels()),
            #[cfg(target_arch = "x86_64")]
            Avx2x8 => erase(avx2_x8::kernels()),
            #[cfg(target_arch = "x86_64")]
            Avx512 => erase(avx512_x8::kernels()),
            #[cfg(not(target_arch = "x86_64"))]
            _ => None,
        };
        k?.downcast::<Kernels<R>>().ok().map(|b| *b)
    }
}

impl Kernels<f64> {
    /// One run: the very functions fofpidd's cycle and plant-sim call.
    pub fn scalar() -> Self {
        Kernels {
            name: "scalar (1 × f64)",
            controller: Controller::step,
            plant: |p, tau| {
                p.step(tau);
            },
        }
    }
}

/// The kernels of lane type `$R` in module `$name`, compiled for `$feature` (or for the
/// baseline when none is given); `$name::kernels()` returns them if this CPU runs them.
macro_rules! stages {
    ($name:ident, $R:ty, $label:literal $(, $feature:tt)?) => {
        pub(crate) mod $name {
            use super::*;
            type R = $R;

            // SAFETY (every call below): these functions are reachable only through
            // `kernels()`, which returns them only on a CPU with `$feature`.

            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            unsafe fn fuzzy(f: &FuzzyPd, a: R, b: R) -> R {
                f.eval_inline(a, b)
            }

            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            unsafe fn joint(j: &mut JointController<R>, f: &FuzzyPd, e: R) -> R {
                j.step_with(e, |a, b| unsafe { fuzzy(f, a, b) })
            }

            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            unsafe fn torque(
                fl: &FeedbackLinearisation<R>,
                q: &Vector3<R>,
                dq: &Vector3<R>,
                dr: &Vector3<R>,
                v: &Vector3<R>,
            ) -> Vector3<R> {
                fl.torque_inline(q, dq, dr, v)
            }

            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            unsafe fn plant(p: &mut Plant<R>, tau: &Vector3<R>) {
                p.step_inline(tau);
            }

            fn controller(
                c: &mut Controller<R>,
                e: &Vector3<R>,
                q: &Vector3<R>,
                dq: &Vector3<R>,
                dr: &Vector3<R>,
                ddr: &Vector3<R>,
            ) -> Vector3<R> {
                c.step_with(
                    e,
                    q,
                    dq,
                    dr,
                    ddr,
                    |j, f, e| unsafe { joint(j, f, e) },
                    |fl, q, dq, dr, v| unsafe { torque(fl, q, dq, dr, v) },
                )
            }

            /// The kernels, whether or not this CPU runs them (see `kernels`).
            const KERNELS: Kernels<R> = Kernels {
                name: $label,
                controller,
                plant: |p, tau| unsafe { plant(p, tau) },
            };

            $(#[target_feature(enable = $feature)])?
            unsafe fn lanes(
                jobs: &[Job],
                rig: &Rig,
                options: ControlOptions,
                record: bool,
            ) -> Vec<(Score, RunOutcome)> {
                crate::run::lanes::<R>(jobs, rig, options, record, &KERNELS)
            }

            /// Jobs of one group on these kernels, in batches of `R::LANES`, if this CPU has
            /// their instructions: the loop and everything around the stages compiled with
            /// them too.
            pub(crate) fn run(
                jobs: &[Job],
                rig: &Rig,
                options: ControlOptions,
                record: bool,
            ) -> Option<Vec<(Score, RunOutcome)>> {
                kernels()?;
                Some(unsafe { lanes(jobs, rig, options, record) })
            }

            /// These kernels, if this CPU has their instructions.
            pub(crate) fn kernels() -> Option<Kernels<R>> {
                $(
                    if !std::arch::is_x86_feature_detected!($feature) {
                        return None;
                    }
                )?
                Some(KERNELS)
            }
        }
    };
}

stages!(portable_x4, arm::F64x4, "portable (4 × f64)");
#[cfg(target_arch = "x86_64")]
stages!(avx2_x4, arm::lanes::x86::Avx2x4, "avx2 (4 × f64)", "avx2");
#[cfg(target_arch = "x86_64")]
stages!(
    avx2_x8,
    arm::lanes::x86::Avx2x8,
    "avx2 (8 × f64: two groups of 4)",
    "avx2"
);
#[cfg(target_arch = "x86_64")]
stages!(
    avx512_x8,
    arm::lanes::x86::Avx512x8,
    "avx512 (8 × f64)",
    "avx512f"
);
