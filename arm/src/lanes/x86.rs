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

/// Eight lanes in one 512-bit AVX-512 register, their mask in a mask register (one bit a
/// lane, what AVX-512's compares produce and its blends take). Only AVX-512F instructions:
/// the bitwise work on doubles is done on the integer view (`vpxorq`, `vpandq`), since
/// `vxorpd` and `vandpd` on 512 bits are AVX-512DQ.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
pub struct Avx512x8(__m512d);

/// A mask: bit `i` is lane `i`.
#[derive(Clone, Copy, Debug)]
pub struct Avx512Mask8(__mmask8);

impl Avx512x8 {
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(__m512d, __m512d) -> __m512d) -> Self {
        Avx512x8(f(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn v_add(a: __m512d, b: __m512d) -> __m512d {
        _mm512_add_pd(a, b)
    }
    #[inline(always)]
    unsafe fn v_sub(a: __m512d, b: __m512d) -> __m512d {
        _mm512_sub_pd(a, b)
    }
    #[inline(always)]
    unsafe fn v_mul(a: __m512d, b: __m512d) -> __m512d {
        _mm512_mul_pd(a, b)
    }
    #[inline(always)]
    unsafe fn v_div(a: __m512d, b: __m512d) -> __m512d {
        _mm512_div_pd(a, b)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 8] {
        let mut a = [0.0; 8];
        unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    #[inline(always)]
    fn from_array(a: [f64; 8]) -> Self {
        Avx512x8(unsafe { _mm512_loadu_pd(a.as_ptr()) })
    }
    /// Integer work on the representations.
    #[inline(always)]
    fn int(self, f: impl Fn(__m512i) -> __m512i) -> Self {
        Avx512x8(unsafe { _mm512_castsi512_pd(f(_mm512_castpd_si512(self.0))) })
    }
    #[inline(always)]
    fn int2(self, o: Self, f: impl Fn(__m512i, __m512i) -> __m512i) -> Self {
        Avx512x8(unsafe {
            _mm512_castsi512_pd(f(_mm512_castpd_si512(self.0), _mm512_castpd_si512(o.0)))
        })
    }
    #[inline(always)]
    fn cmp_with(self, o: Self, f: impl Fn(__m512d, __m512d) -> __mmask8) -> Avx512Mask8 {
        Avx512Mask8(f(self.0, o.0))
    }
}
common_ops!(Avx512x8);

impl Mask for Avx512Mask8 {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        Avx512Mask8(self.0 & o.0)
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        Avx512Mask8(self.0 | o.0)
    }
    #[inline(always)]
    fn not(self) -> Self {
        Avx512Mask8(!self.0)
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0 != 0
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        (self.0 >> i) & 1 != 0
    }
}

impl Real for Avx512x8 {
    type Mask = Avx512Mask8;
    const LANES: usize = 8;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        Avx512x8(unsafe { _mm512_set1_pd(v) })
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut a = [0.0; 8];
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
    fn lt(self, o: Self) -> Avx512Mask8 {
        self.cmp_with(o, |a, b| unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, b) })
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Avx512Mask8 {
        self.cmp_with(o, |a, b| unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(a, b) })
    }
    #[inline(always)]
    fn eq_mask(self, o: Self) -> Avx512Mask8 {
        self.cmp_with(o, |a, b| unsafe { _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(a, b) })
    }
    #[inline(always)]
    fn is_nan(self) -> Avx512Mask8 {
        self.cmp_with(self, |a, b| unsafe {
            _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(a, b)
        })
    }
    #[inline(always)]
    fn is_finite(self) -> Avx512Mask8 {
        self.abs().lt(Self::splat(f64::INFINITY))
    }
    #[inline(always)]
    fn select(m: Avx512Mask8, a: Self, b: Self) -> Self {
        // `mask_blend(k, x, y)` takes `y` where `k`.
        Avx512x8(unsafe { _mm512_mask_blend_pd(m.0, b.0, a.0) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.int(|a| unsafe { _mm512_and_si512(a, _mm512_set1_epi64(i64::MAX)) })
    }
    #[inline(always)]
    fn round(self) -> Self {
        // Scale 0, round to nearest (ties to even), no exceptions.
        Avx512x8(unsafe {
            _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(self.0)
        })
    }
    #[inline(always)]
    fn round_half_away(self) -> Self {
        via_array!(self, f64::round)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Avx512x8(unsafe {
            _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(self.0)
        })
    }
    #[inline(always)]
    fn zip_lanes(self, o: Self, mut f: impl FnMut(f64, f64) -> f64) -> Self {
        // In memory, one call site for `f` (inlined into the caller's target features).
        let (a, b) = (self.to_array(), o.to_array());
        let mut r = [0.0; 8];
        for i in 0..8 {
            r[i] = f(a[i], b[i]);
        }
        Self::from_array(r)
    }
    #[inline(always)]
    fn bits_eq(self, mask: u64, value: u64) -> Avx512Mask8 {
        Avx512Mask8(unsafe {
            let x = _mm512_and_si512(_mm512_castpd_si512(self.0), _mm512_set1_epi64(mask as i64));
            _mm512_cmpeq_epi64_mask(x, _mm512_set1_epi64(value as i64))
        })
    }
    #[inline(always)]
    fn xor_bits(self, o: Self) -> Self {
        self.int2(o, |a, b| unsafe { _mm512_xor_si512(a, b) })
    }
    #[inline(always)]
    fn pick_lt(self, o: Self) -> Self {
        // vminpd: `if a < b { a } else { b }`, as on 256 bits.
        self.zip(o, |a, b| unsafe { _mm512_min_pd(a, b) })
    }
    #[inline(always)]
    fn pick_gt(self, o: Self) -> Self {
        self.zip(o, |a, b| unsafe { _mm512_max_pd(a, b) })
    }
    #[inline(always)]
    fn bits_and(self, m: u64) -> Self {
        self.int(|a| unsafe { _mm512_and_si512(a, _mm512_set1_epi64(m as i64)) })
    }
    #[inline(always)]
    fn bits_sub(self, o: Self) -> Self {
        self.int2(o, |a, b| unsafe { _mm512_sub_epi64(a, b) })
    }
    #[inline(always)]
    fn bits_shr<const N: i32>(self) -> Self {
        // The immediate form takes a `u32` count, which a generic `i32` cannot become in a
        // const argument on stable Rust; the count in a register folds to the same `vpsrlq`.
        self.int(|a| unsafe { _mm512_srl_epi64(a, _mm_cvtsi32_si128(N)) })
    }
    #[inline(always)]
    fn bits_shl<const N: i32>(self) -> Self {
        self.int(|a| unsafe { _mm512_sll_epi64(a, _mm_cvtsi32_si128(N)) })
    }
    #[inline(always)]
    fn from_bits_splat(b: u64) -> Self {
        Avx512x8(unsafe { _mm512_castsi512_pd(_mm512_set1_epi64(b as i64)) })
    }
}
