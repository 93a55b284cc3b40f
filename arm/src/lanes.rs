//! Numbers the model and the controller are written over: `f64` for one run, [`F64x4`] for four
//! runs at once in SIMD lanes (structure of arrays). Every operation is the same IEEE
//! operation in the same order in both, so each lane of a batched run is bit for bit the
//! scalar run with that lane's inputs. No fused multiply-add anywhere: it would change the bits.
//!
//! Comparisons give a mask; value-dependent branches of the scalar code are written as
//! [`Real::select`], so the batched code has no branches on lane values.

#[cfg(target_arch = "x86_64")]
pub mod x86;

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A lane mask: one truth value per lane.
pub trait Mask: Copy + Debug {
    fn and(self, o: Self) -> Self;
    fn or(self, o: Self) -> Self;
    fn not(self) -> Self;
    /// Whether any lane is true.
    fn any(self) -> bool;
    /// Lane `i`.
    fn lane(self, i: usize) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self | o
    }
    #[inline(always)]
    fn not(self) -> Self {
        !self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> bool {
        self
    }
}

/// The number type of the model and the controller (see the module docs).
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + num_traits::Zero
    + num_traits::One
    + Send
    + Sync
    + 'static
{
    type Mask: Mask;
    /// How many runs one value carries.
    const LANES: usize;

    fn splat(v: f64) -> Self;
    /// A value from one `f64` per lane.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    fn lane(self, i: usize) -> f64;

    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn eq_mask(self, o: Self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    /// `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Per lane 1, −1 or 0 by the sign of the value (0 for ±0 and NaN): friction's sign(q̇).
    fn sign(self) -> Self {
        let (one, zero) = (Self::one(), Self::zero());
        Self::select(self.gt(zero), one, Self::select(self.lt(zero), -one, zero))
    }

    fn abs(self) -> Self;
    /// `round_ties_even`.
    fn round(self) -> Self;
    /// `f64::round`: to the nearest integer, halves away from zero (an encoder's count).
    fn round_half_away(self) -> Self;
    fn floor(self) -> Self;
    /// Per lane, whether `to_bits() & mask == value`.
    fn bits_eq(self, mask: u64, value: u64) -> Self::Mask;
    /// Per lane, the bitwise exclusive or of the two representations (sign flips).
    fn xor_bits(self, o: Self) -> Self;
    /// Integer work on the representations, per lane (exponent tricks): `bits & m`,
    /// `bits − o.bits` (wrapping), `bits >> N`, `bits << N`, and the value whose bits are `b`.
    fn bits_and(self, m: u64) -> Self;
    fn bits_sub(self, o: Self) -> Self;
    fn bits_shr<const N: i32>(self) -> Self;
    fn bits_shl<const N: i32>(self) -> Self;
    fn from_bits_splat(b: u64) -> Self;
    /// Per lane `if self < o { self } else { o }`: x86's `minpd`, one instruction (differs
    /// from `f64::min` only for NaN and signed zeros).
    fn pick_lt(self, o: Self) -> Self;
    /// Per lane `if self > o { self } else { o }`: x86's `maxpd`.
    fn pick_gt(self, o: Self) -> Self;

    /// `f` of each lane's pair, lane by lane (for work that is better vectorised within a
    /// lane than across lanes, such as the fuzzy map's 101-point aggregation).
    #[inline(always)]
    fn zip_lanes(self, o: Self, mut f: impl FnMut(f64, f64) -> f64) -> Self {
        Self::from_lanes(|i| f(self.lane(i), o.lane(i)))
    }

    /// As `f64::min`: the smaller; if one operand is NaN, the other.
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Self::select(self.lt(o).or(o.is_nan()), self, o)
    }
    /// As `f64::max`: the larger; if one operand is NaN, the other.
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Self::select(self.gt(o).or(o.is_nan()), self, o)
    }
    /// As `f64::clamp(lo, hi)`: NaN stays NaN.
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        self.clamp_to(Self::splat(lo), Self::splat(hi))
    }
    /// As `f64::clamp` with bounds per lane (`lo ≤ hi` expected; a NaN bound leaves the
    /// value where its comparison is false, and never panics).
    #[inline(always)]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        let x = Self::select(self.lt(lo), lo, self);
        Self::select(x.gt(hi), hi, x)
    }
}

/// State held in lanes that a batch can move between lane slots: lane `i` of `self` becomes
/// lane `j` of `src`, every other lane of `self` unchanged. The engine compacts the runs of
/// several batches that advance together into fewer batches as their runs stop (all at the
/// same tick, so what the lanes share, such as a ring's head or the noise drawn, is the same in
/// both); a moved run goes on bit for bit as it would have in its own slot. Fields the lanes
/// share are not copied.
pub trait LaneState {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize);
}

impl<R: Real> LaneState for R {
    #[inline]
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        let (old, v) = (*self, src.lane(j));
        *self = R::from_lanes(|l| if l == i { v } else { old.lane(l) });
    }
}

impl<R: Real, const N: usize, const M: usize> LaneState for nalgebra::SMatrix<R, N, M> {
    #[inline]
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        for (a, b) in self.iter_mut().zip(src.iter()) {
            a.copy_lane(i, b, j);
        }
    }
}

impl<T: LaneState, const N: usize> LaneState for [T; N] {
    #[inline]
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        for (a, b) in self.iter_mut().zip(src) {
            a.copy_lane(i, b, j);
        }
    }
}

impl<T: LaneState> LaneState for Vec<T> {
    /// Element by element: both the same length (the same configuration).
    #[inline]
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        assert_eq!(self.len(), src.len(), "lane state of one shape");
        for (a, b) in self.iter_mut().zip(src) {
            a.copy_lane(i, b, j);
        }
    }
}

impl<A: LaneState, B: LaneState> LaneState for (A, B) {
    #[inline]
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        self.0.copy_lane(i, &src.0, j);
        self.1.copy_lane(i, &src.1, j);
    }
}

impl<T: LaneState> LaneState for Option<T> {
    /// `Some` in both or in neither: lanes that advance together are in the same phase (a
    /// first sample taken, a fault holding a value), which is shared.
    #[inline]
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        match (self, src) {
            (Some(a), Some(b)) => a.copy_lane(i, b, j),
            (None, None) => {}
            _ => panic!("lane state in different phases"),
        }
    }
}

/// `LaneState` for a struct `T<R>` whose lane state is the fields listed (each a
/// `LaneState`), copied one by one; the fields not listed are shared by the lanes.
#[macro_export]
macro_rules! lane_fields {
    ($(#[$m:meta])* $t:ident { $($f:ident),* $(,)? }) => {
        $(#[$m])*
        impl<R: $crate::lanes::Real> $crate::lanes::LaneState for $t<R> {
            fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
                $($crate::lanes::LaneState::copy_lane(&mut self.$f, i, &src.$f, j);)*
            }
        }
    };
}

/// Lane `i` of mask `m` set to lane `j` of `src`.
#[inline]
pub fn copy_mask_lane<R: Real>(m: &mut R::Mask, i: usize, src: R::Mask, j: usize) {
    let old = *m;
    let v = src.lane(j);
    let set = R::from_lanes(|l| {
        let b = if l == i { v } else { old.lane(l) };
        if b {
            1.0
        } else {
            0.0
        }
    });
    *m = set.gt(R::splat(0.0));
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn eq_mask(self, o: Self) -> bool {
        self == o
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn round(self) -> Self {
        f64::round_ties_even(self)
    }
    #[inline(always)]
    fn round_half_away(self) -> Self {
        f64::round(self)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        f64::floor(self)
    }
    #[inline(always)]
    fn bits_eq(self, mask: u64, value: u64) -> bool {
        self.to_bits() & mask == value
    }
    #[inline(always)]
    fn xor_bits(self, o: Self) -> Self {
        f64::from_bits(self.to_bits() ^ o.to_bits())
    }
    #[inline(always)]
    fn bits_and(self, m: u64) -> Self {
        f64::from_bits(self.to_bits() & m)
    }
    #[inline(always)]
    fn bits_sub(self, o: Self) -> Self {
        f64::from_bits(self.to_bits().wrapping_sub(o.to_bits()))
    }
    #[inline(always)]
    fn bits_shr<const N: i32>(self) -> Self {
        f64::from_bits(self.to_bits() >> N)
    }
    #[inline(always)]
    fn bits_shl<const N: i32>(self) -> Self {
        f64::from_bits(self.to_bits() << N)
    }
    #[inline(always)]
    fn from_bits_splat(b: u64) -> Self {
        f64::from_bits(b)
    }
    #[inline(always)]
    fn pick_lt(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn pick_gt(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
}

#[inline(always)]
fn bits(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

/// A type of `$n` runs at once and its mask. Plain arrays with element-wise operations written
/// as loops over the lanes (written out lane by lane, the 8-lane model is split by LLVM's
/// SLP vectoriser into odd pieces): LLVM turns them into SSE2 pairs or, in a function compiled
/// with `avx2` or `avx512f`, into 256- or 512-bit instructions.
macro_rules! lanes_type {
    ($(#[$doc:meta])* $name:ident, $mask:ident, $n:literal, $align:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[repr(C, align($align))]
        pub struct $name(pub [f64; $n]);

        /// Truth values of the lanes, as all-ones / all-zeros bit patterns (what vector
        /// compares produce).
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[repr(C, align($align))]
        pub struct $mask(pub [u64; $n]);

        impl $mask {
            #[inline(always)]
            fn map2(self, o: Self, f: impl Fn(u64, u64) -> u64) -> Self {
                let mut out = [0u64; $n];
                for i in 0..$n {
                    out[i] = f(self.0[i], o.0[i]);
                }
                $mask(out)
            }
        }

        impl Mask for $mask {
            #[inline(always)]
            fn and(self, o: Self) -> Self {
                self.map2(o, |a, b| a & b)
            }
            #[inline(always)]
            fn or(self, o: Self) -> Self {
                self.map2(o, |a, b| a | b)
            }
            #[inline(always)]
            fn not(self) -> Self {
                self.map2(self, |a, _| !a)
            }
            #[inline(always)]
            fn any(self) -> bool {
                self.0.iter().fold(0, |m, &a| m | a) != 0
            }
            #[inline(always)]
            fn lane(self, i: usize) -> bool {
                self.0[i] != 0
            }
        }

        impl $name {
            #[inline(always)]
            fn map(self, f: impl Fn(f64) -> f64) -> Self {
                let mut out = [0.0; $n];
                for i in 0..$n {
                    out[i] = f(self.0[i]);
                }
                $name(out)
            }
            #[inline(always)]
            fn map2(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
                let mut out = [0.0; $n];
                for i in 0..$n {
                    out[i] = f(self.0[i], o.0[i]);
                }
                $name(out)
            }
            #[inline(always)]
            fn compare(self, o: Self, f: impl Fn(f64, f64) -> bool) -> $mask {
                let mut out = [0u64; $n];
                for i in 0..$n {
                    out[i] = bits(f(self.0[i], o.0[i]));
                }
                $mask(out)
            }
        }

        impl Add for $name {
            type Output = $name;
            #[inline(always)]
            fn add(self, o: $name) -> $name {
                self.map2(o, |a, b| a + b)
            }
        }
        impl Sub for $name {
            type Output = $name;
            #[inline(always)]
            fn sub(self, o: $name) -> $name {
                self.map2(o, |a, b| a - b)
            }
        }
        impl Mul for $name {
            type Output = $name;
            #[inline(always)]
            fn mul(self, o: $name) -> $name {
                self.map2(o, |a, b| a * b)
            }
        }
        impl Div for $name {
            type Output = $name;
            #[inline(always)]
            fn div(self, o: $name) -> $name {
                self.map2(o, |a, b| a / b)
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
        impl Neg for $name {
            type Output = $name;
            #[inline(always)]
            fn neg(self) -> $name {
                self.map(|a| -a)
            }
        }

        impl num_traits::Zero for $name {
            #[inline(always)]
            fn zero() -> Self {
                $name([0.0; $n])
            }
            fn is_zero(&self) -> bool {
                self.0.iter().all(|x| *x == 0.0)
            }
        }

        impl num_traits::One for $name {
            #[inline(always)]
            fn one() -> Self {
                $name([1.0; $n])
            }
        }

        impl Real for $name {
            type Mask = $mask;
            const LANES: usize = $n;

            #[inline(always)]
            fn splat(v: f64) -> Self {
                $name([v; $n])
            }
            #[inline(always)]
            fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
                // A loop, not `array::from_fn` (whose closure LLVM keeps out of line) nor
                // written out (which would copy a large `f` once per lane).
                let mut out = [0.0; $n];
                for (i, o) in out.iter_mut().enumerate() {
                    *o = f(i);
                }
                $name(out)
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f64 {
                self.0[i]
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                self.compare(o, |a, b| a < b)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mask {
                self.compare(o, |a, b| a > b)
            }
            #[inline(always)]
            fn eq_mask(self, o: Self) -> $mask {
                self.compare(o, |a, b| a == b)
            }
            #[inline(always)]
            fn is_nan(self) -> $mask {
                self.eq_mask(self).not()
            }
            #[inline(always)]
            fn is_finite(self) -> $mask {
                self.abs().lt(Self::splat(f64::INFINITY))
            }
            #[inline(always)]
            fn select(m: $mask, a: Self, b: Self) -> Self {
                let mut out = [0.0; $n];
                for i in 0..$n {
                    out[i] = f64::from_bits(
                        (a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i]),
                    );
                }
                $name(out)
            }
            #[inline(always)]
            fn pick_lt(self, o: Self) -> Self {
                self.map2(o, |a, b| if a < b { a } else { b })
            }
            #[inline(always)]
            fn pick_gt(self, o: Self) -> Self {
                self.map2(o, |a, b| if a > b { a } else { b })
            }
            #[inline(always)]
            fn abs(self) -> Self {
                self.map(f64::abs)
            }
            #[inline(always)]
            fn round(self) -> Self {
                self.map(f64::round_ties_even)
            }
            #[inline(always)]
            fn round_half_away(self) -> Self {
                self.map(f64::round)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                self.map(f64::floor)
            }
            /// A loop, so that `f` has one call site and is inlined into it (into the
            /// caller's target features) rather than called once per lane out of line.
            #[inline(always)]
            fn zip_lanes(self, o: Self, mut f: impl FnMut(f64, f64) -> f64) -> Self {
                let mut out = [0.0; $n];
                for i in 0..$n {
                    out[i] = f(self.0[i], o.0[i]);
                }
                $name(out)
            }
            #[inline(always)]
            fn bits_eq(self, mask: u64, value: u64) -> $mask {
                let mut out = [0u64; $n];
                for i in 0..$n {
                    out[i] = bits(self.0[i].to_bits() & mask == value);
                }
                $mask(out)
            }
            #[inline(always)]
            fn xor_bits(self, o: Self) -> Self {
                self.map2(o, |a, b| f64::from_bits(a.to_bits() ^ b.to_bits()))
            }
            #[inline(always)]
            fn bits_and(self, m: u64) -> Self {
                self.map(|a| f64::from_bits(a.to_bits() & m))
            }
            #[inline(always)]
            fn bits_sub(self, o: Self) -> Self {
                self.map2(o, |a, b| f64::from_bits(a.to_bits().wrapping_sub(b.to_bits())))
            }
            #[inline(always)]
            fn bits_shr<const N: i32>(self) -> Self {
                self.map(|a| f64::from_bits(a.to_bits() >> N))
            }
            #[inline(always)]
            fn bits_shl<const N: i32>(self) -> Self {
                self.map(|a| f64::from_bits(a.to_bits() << N))
            }
            #[inline(always)]
            fn from_bits_splat(b: u64) -> Self {
                Self::splat(f64::from_bits(b))
            }
        }
    };
}

lanes_type!(
    /// Four runs at once (AVX2: one 256-bit register).
    F64x4, M4, 4, 32
);
lanes_type!(
    /// Eight values at once in plain arrays: the fuzzy map's tables (blocks of eight points).
    /// As the lanes of a run it is slow under AVX-512 (LLVM builds its vectors from pieces:
    /// 58–61 runs/s on Zen 5 against 279–297 for [`x86::Avx512x8`]), so the engine's
    /// AVX-512 path uses the intrinsic type.
    F64x8, M8, 8, 64
);
