//! Lane types in x86 vector registers, written with the intrinsics of their instruction set
//! rather than left to the auto-vectoriser (which, across the arm model's many small
//! operations, rebuilt vectors from scalars and spilled them): `Avx2x4` (one 256-bit
//! register), `Avx2x8` (two, as two independent groups of four in flight) and `Avx512x8`
//! (one 512-bit register). Each lane does the IEEE operation `f64` does, so a lane is bit for
//! bit the scalar run.
//!
//! These types must only be used where the CPU has the instruction set: every operation is an
//! intrinsic of it. The offline engine makes and uses them only inside its per-ISA kernels,
//! which it runs after checking the CPU (`is_x86_feature_detected!`); their `splat` and
//! `from_lanes` are the only ways to make one.

#![allow(clippy::undocumented_unsafe_blocks)]

use core::fmt;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use std::arch::x86_64::*;

use super::{Mask, Real};

// SAFETY (every `unsafe` block in this file): the intrinsics need AVX2 (or AVX-512F for the
// 512-bit types); values of these types exist only on CPUs with it (see the module docs).

macro_rules! common_ops {
    ($name:ident) => {
        impl Add for $name {
            type Output = $name;
            #[inline(always)]
            fn add(self, o: $name) -> $name {
                self.zip(o, |a, b| unsafe { Self::v_add(a, b) })
            }
        }
        impl Sub for $name {
            type Output = $name;
            #[inline(always)]
            fn sub(self, o: $name) -> $name {
                self.zip(o, |a, b| unsafe { Self::v_sub(a, b) })
            }
        }
        impl Mul for $name {
            type Output = $name;
            #[inline(always)]
            fn mul(self, o: $name) -> $name {
                self.zip(o, |a, b| unsafe { Self::v_mul(a, b) })
            }
        }
        impl Div for $name {
            type Output = $name;
            #[inline(always)]
            fn div(self, o: $name) -> $name {
                self.zip(o, |a, b| unsafe { Self::v_div(a, b) })
            }
        }
        impl Neg for $name {
            type Output = $name;
            #[inline(always)]
            fn neg(self) -> $name {
                // Flipping the sign bit is what `-x` does to an f64.
                self.xor_bits(Self::splat(-0.0))
            }
        }
        impl AddAssign for $name {
            #[inline(always)]
            fn add_assign(&mut self, o: $name) {
                *self = *self + o;
            }
        }
        impl SubAssign for $name {
            #[inline(always)]
            fn sub_assign(&mut self, o: $name) {
                *self = *self - o;
            }
        }
        impl MulAssign for $name {
            #[inline(always)]
            fn mul_assign(&mut self, o: $name) {
                *self = *self * o;
            }
        }
        impl num_traits::Zero for $name {
            #[inline(always)]
            fn zero() -> Self {
                Self::splat(0.0)
            }
            #[inline(always)]
            fn is_zero(&self) -> bool {
                self.to_array().iter().all(|x| *x == 0.0)
            }
        }
        impl num_traits::One for $name {
            #[inline(always)]
            fn one() -> Self {
                Self::splat(1.0)
            }
        }
        impl PartialEq for $name {
            fn eq(&self, o: &Self) -> bool {
                self.to_array() == o.to_array()
            }
        }
        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({:?})", stringify!($name), self.to_array())
            }
        }
        // SAFETY: plain vector registers of f64, no pointers.
        unsafe impl Send for $name {}
        unsafe impl Sync for $name {}
    };
}

/// Per-lane work in memory, for what has no instruction (`f64::round`).
macro_rules! via_array {
    ($self:ident, $f:expr) => {{
        let mut a = $self.to_array();
        for x in a.iter_mut() {
            *x = $f(*x);
        }
        Self::from_array(a)
    }};
}

/// `$k` 256-bit registers of four lanes each, `4 × $k` lanes: with two, two independent
/// groups of four are in flight, so one group's long dependency chains (the arm model's
/// divisions, `sin_cos`) overlap the other's.
macro_rules! avx2_type {
    ($(#[$doc:meta])* $name:ident, $mask:ident, $k:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy)]
        #[repr(C, align(32))]
        pub struct $name([__m256d; $k]);

        /// A mask: all-ones or all-zeros per lane.
        #[derive(Clone, Copy, Debug)]
        #[repr(C, align(32))]
        pub struct $mask([__m256d; $k]);

        impl $name {
            #[inline(always)]
            fn zip(self, o: Self, f: impl Fn(__m256d, __m256d) -> __m256d) -> Self {
                let mut r = self.0;
                for i in 0..$k {
                    r[i] = f(self.0[i], o.0[i]);
                }
                $name(r)
            }
            #[inline(always)]
            fn map1(self, f: impl Fn(__m256d) -> __m256d) -> Self {
                let mut r = self.0;
                for i in 0..$k {
                    r[i] = f(self.0[i]);
                }
                $name(r)
            }
            #[inline(always)]
            fn cmp_with(self, o: Self, f: impl Fn(__m256d, __m256d) -> __m256d) -> $mask {
                let mut r = self.0;
                for i in 0..$k {
                    r[i] = f(self.0[i], o.0[i]);
                }
                $mask(r)
            }
            #[inline(always)]
            unsafe fn v_add(a: __m256d, b: __m256d) -> __m256d {
                _mm256_add_pd(a, b)
            }
            #[inline(always)]
            unsafe fn v_sub(a: __m256d, b: __m256d) -> __m256d {
                _mm256_sub_pd(a, b)
            }
            #[inline(always)]
            unsafe fn v_mul(a: __m256d, b: __m256d) -> __m256d {
                _mm256_mul_pd(a, b)
            }
            #[inline(always)]
            unsafe fn v_div(a: __m256d, b: __m256d) -> __m256d {
                _mm256_div_pd(a, b)
            }
            #[inline(always)]
            fn to_array(self) -> [f64; 4 * $k] {
                let mut a = [0.0; 4 * $k];
                for i in 0..$k {
                    unsafe { _mm256_storeu_pd(a.as_mut_ptr().add(4 * i), self.0[i]) };
                }
                a
            }
            #[inline(always)]
            fn from_array(a: [f64; 4 * $k]) -> Self {
                let mut r = [unsafe { _mm256_setzero_pd() }; $k];
                for (i, v) in r.iter_mut().enumerate() {
                    *v = unsafe { _mm256_loadu_pd(a.as_ptr().add(4 * i)) };
                }
                $name(r)
            }
            #[inline(always)]
            fn int(self, f: impl Fn(__m256i) -> __m256i) -> Self {
                self.map1(|a| unsafe { _mm256_castsi256_pd(f(_mm256_castpd_si256(a))) })
            }
        }
        common_ops!($name);

        impl $mask {
            #[inline(always)]
            fn zip(self, o: Self, f: impl Fn(__m256d, __m256d) -> __m256d) -> Self {
                let mut r = self.0;
                for i in 0..$k {
                    r[i] = f(self.0[i], o.0[i]);
                }
                $mask(r)
            }
            #[inline(always)]
            fn bits(self) -> u32 {
                let mut m = 0u32;
                for i in 0..$k {
                    m |= (unsafe { _mm256_movemask_pd(self.0[i]) } as u32) << (4 * i);
                }
                m
            }
        }

        impl Mask for $mask {
            #[inline(always)]
            fn and(self, o: Self) -> Self {
                self.zip(o, |a, b| unsafe { _mm256_and_pd(a, b) })
            }
            #[inline(always)]
            fn or(self, o: Self) -> Self {
                self.zip(o, |a, b| unsafe { _mm256_or_pd(a, b) })
            }
            #[inline(always)]
            fn not(self) -> Self {
                self.zip(self, |a, _| unsafe {
                    _mm256_xor_pd(a, _mm256_castsi256_pd(_mm256_set1_epi64x(-1)))
                })
            }
            #[inline(always)]
            fn any(self) -> bool {
                self.bits() != 0
            }
            #[inline(always)]
            fn lane(self, i: usize) -> bool {
                (self.bits() >> i) & 1 != 0
            }
        }

        impl Real for $name {
            type Mask = $mask;
            const LANES: usize = 4 * $k;

            #[inline(always)]
            fn splat(v: f64) -> Self {
                $name([unsafe { _mm256_set1_pd(v) }; $k])
            }
            #[inline(always)]
            fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
                let mut a = [0.0; 4 * $k];
                for (i, x) in a.iter_mut().enumerate() {
                    *x = f(i);
                }
                Self::from_array(a)
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f64 {
                self.to_array()[i]
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                self.cmp_with(o, |a, b| unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(a, b) })
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mask {
                self.cmp_with(o, |a, b| unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(a, b) })
            }
            #[inline(always)]
            fn eq_mask(self, o: Self) -> $mask {
                self.cmp_with(o, |a, b| unsafe { _mm256_cmp_pd::<_CMP_EQ_OQ>(a, b) })
            }
            #[inline(always)]
            fn is_nan(self) -> $mask {
                self.cmp_with(self, |a, b| unsafe { _mm256_cmp_pd::<_CMP_UNORD_Q>(a, b) })
            }
            #[inline(always)]
            fn is_finite(self) -> $mask {
                self.abs().lt(Self::splat(f64::INFINITY))
            }
            #[inline(always)]
            fn select(m: $mask, a: Self, b: Self) -> Self {
                let mut r = a.0;
                for i in 0..$k {
                    r[i] = unsafe { _mm256_blendv_pd(b.0[i], a.0[i], m.0[i]) };
                }
                $name(r)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                self.map1(|a| unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), a) })
            }
            #[inline(always)]
            fn round(self) -> Self {
                self.map1(|a| unsafe {
                    _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(a)
                })
            }
            #[inline(always)]
            fn round_half_away(self) -> Self {
                via_array!(self, f64::round)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                self.map1(|a| unsafe { _mm256_floor_pd(a) })
            }
            #[inline(always)]
            fn bits_eq(self, mask: u64, value: u64) -> $mask {
                let mut r = self.0;
                for i in 0..$k {
                    r[i] = unsafe {
                        let x = _mm256_and_si256(
                            _mm256_castpd_si256(self.0[i]),
                            _mm256_set1_epi64x(mask as i64),
                        );
                        _mm256_castsi256_pd(_mm256_cmpeq_epi64(x, _mm256_set1_epi64x(value as i64)))
                    };
                }
                $mask(r)
            }
            #[inline(always)]
            fn xor_bits(self, o: Self) -> Self {
                self.zip(o, |a, b| unsafe { _mm256_xor_pd(a, b) })
            }
            #[inline(always)]
            fn pick_lt(self, o: Self) -> Self {
                // minpd: `if a < b { a } else { b }`.
                self.zip(o, |a, b| unsafe { _mm256_min_pd(a, b) })
            }
            #[inline(always)]
            fn pick_gt(self, o: Self) -> Self {
                self.zip(o, |a, b| unsafe { _mm256_max_pd(a, b) })
            }
            #[inline(always)]
            fn bits_and(self, m: u64) -> Self {
                self.int(|a| unsafe { _mm256_and_si256(a, _mm256_set1_epi64x(m as i64)) })
            }
            #[inline(always)]
            fn bits_sub(self, o: Self) -> Self {
                self.zip(o, |a, b| unsafe {
                    _mm256_castsi256_pd(_mm256_sub_epi64(
                        _mm256_castpd_si256(a),
                        _mm256_castpd_si256(b),
                    ))
                })
            }
            #[inline(always)]
            fn bits_shr<const N: i32>(self) -> Self {
                self.int(|a| unsafe { _mm256_srli_epi64::<N>(a) })
            }
            #[inline(always)]
            fn bits_shl<const N: i32>(self) -> Self {
                self.int(|a| unsafe { _mm256_slli_epi64::<N>(a) })
            }
            #[inline(always)]
            fn from_bits_splat(b: u64) -> Self {
                $name([unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(b as i64)) }; $k])
            }
        }
    };
}

avx2_type!(
    /// Four lanes in one 256-bit AVX2 register.
    Avx2x4, Avx2Mask4, 1
);
avx2_type!(
    /// Eight lanes in two 256-bit AVX2 registers: two independent groups of four.
    Avx2x8, Avx2Mask8, 2
);
