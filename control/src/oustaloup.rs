//! Oustaloup's recursive approximation of `s^α` (SPEC §6), discretised by Tustin per first-order
//! factor and run as a cascade.
//!
//! `s^α ≈ K Π_{k=−N..N} (s + ωz_k)/(s + ωp_k)`, `N = 5`, band `[ωb, ωh] = [1e-3, 1e3]` rad/s,
//! `ωz_k = ωb (ωh/ωb)^((k + N + (1−α)/2)/(2N+1))`, `ωp_k = ωb (ωh/ωb)^((k + N + (1+α)/2)/(2N+1))`,
//! `K = ωh^α`. Multiplying the factors out into one polynomial in `z` loses all precision, so
//! each factor keeps its own state.

use arm::lanes::Real;
use nalgebra::Complex;

/// `N` of the approximation: `2N + 1 = 11` zero/pole pairs.
pub const N: i32 = 5;
/// Number of first-order sections.
pub const SECTIONS: usize = (2 * N + 1) as usize;
/// Lower edge of the fitted band, rad/s.
pub const OMEGA_B: f64 = 1e-3;
/// Upper edge of the fitted band, rad/s.
pub const OMEGA_H: f64 = 1e3;

/// The continuous-time design: corner frequencies and gain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OustaloupDesign {
    pub alpha: f64,
    /// `ωz_k`, k = −N..N (the zeros are at `s = −ωz_k`).
    pub omega_z: [f64; SECTIONS],
    /// `ωp_k`, k = −N..N (the poles are at `s = −ωp_k`).
    pub omega_p: [f64; SECTIONS],
    pub gain: f64,
}

impl OustaloupDesign {
    pub fn new(alpha: f64) -> Self {
        let ratio = OMEGA_H / OMEGA_B;
        let den = (2 * N + 1) as f64;
        // libm's pow: the same bits on every platform.
        let corner =
            |k: i32, shift: f64| OMEGA_B * libm::pow(ratio, ((k + N) as f64 + shift) / den);
        let omega_z = std::array::from_fn(|i| corner(i as i32 - N, (1.0 - alpha) / 2.0));
        let omega_p = std::array::from_fn(|i| corner(i as i32 - N, (1.0 + alpha) / 2.0));
        OustaloupDesign {
            alpha,
            omega_z,
            omega_p,
            gain: libm::pow(OMEGA_H, alpha),
        }
    }

    /// Continuous frequency response at `ω` rad/s.
    pub fn response(&self, omega: f64) -> Complex<f64> {
        let jw = Complex::new(0.0, omega);
        self.omega_z
            .iter()
            .zip(&self.omega_p)
            .fold(Complex::new(self.gain, 0.0), |h, (&z, &p)| {
                h * (jw + z) / (jw + p)
            })
    }

    /// The Tustin-discretised cascade at sample time `ts`.
    pub fn discretise(&self, ts: f64) -> OustaloupFilter {
        OustaloupFilter::from_designs(&[*self], ts)
    }

    /// One Tustin factor `(s + z)/(s + p)` of section `i`.
    fn section(&self, i: usize, ts: f64) -> Section<f64> {
        let c = 2.0 / ts;
        let (z, p) = (self.omega_z[i], self.omega_p[i]);
        Section {
            b0: (c + z) / (c + p),
            b1: (z - c) / (c + p),
            a1: (p - c) / (c + p),
        }
    }
}

/// One Tustin-discretised factor `(s + z)/(s + p)`: `y_k = b0 x_k + b1 x_{k−1} − a1 y_{k−1}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section<R = f64> {
    pub b0: R,
    pub b1: R,
    pub a1: R,
}

/// Discrete Oustaloup filter: the gain `K` on the input, then 11 sections in cascade
/// (k = −N first), all starting at rest. One filter per lane, each with its own order.
#[derive(Clone, Debug)]
pub struct OustaloupFilter<R: Real = f64> {
    gain: R,
    sections: [Section<R>; SECTIONS],
    x1: [R; SECTIONS],
    y1: [R; SECTIONS],
}

arm::lane_fields!(Section { b0, b1, a1 });
arm::lane_fields!(OustaloupFilter {
    gain,
    sections,
    x1,
    y1
});

impl OustaloupFilter<f64> {
    pub fn new(alpha: f64, ts: f64) -> Self {
        OustaloupDesign::new(alpha).discretise(ts)
    }

    /// Frequency response of the discrete cascade at `ω` rad/s (`z = e^{jωTs}`).
    pub fn response(&self, omega: f64, ts: f64) -> Complex<f64> {
        let zinv = Complex::from_polar(1.0, -omega * ts);
        self.sections
            .iter()
            .fold(Complex::new(self.gain, 0.0), |h, s| {
                h * (zinv * s.b1 + s.b0) / (zinv * s.a1 + 1.0)
            })
    }
}

impl<R: Real> OustaloupFilter<R> {
    /// Lane `i` realises `designs[i]` (one design per lane).
    pub fn from_designs(designs: &[OustaloupDesign], ts: f64) -> Self {
        assert_eq!(designs.len(), R::LANES, "one design per lane");
        let secs: Vec<[Section<f64>; SECTIONS]> = designs
            .iter()
            .map(|d| std::array::from_fn(|i| d.section(i, ts)))
            .collect();
        OustaloupFilter {
            gain: R::from_lanes(|l| designs[l].gain),
            sections: std::array::from_fn(|i| Section {
                b0: R::from_lanes(|l| secs[l][i].b0),
                b1: R::from_lanes(|l| secs[l][i].b1),
                a1: R::from_lanes(|l| secs[l][i].a1),
            }),
            x1: [R::splat(0.0); SECTIONS],
            y1: [R::splat(0.0); SECTIONS],
        }
    }

    /// Lane `i` of order `alpha.lane(i)`.
    pub fn lanes(alpha: R, ts: f64) -> Self {
        let designs: Vec<OustaloupDesign> = (0..R::LANES)
            .map(|l| OustaloupDesign::new(alpha.lane(l)))
            .collect();
        Self::from_designs(&designs, ts)
    }

    pub fn reset(&mut self) {
        self.x1 = [R::splat(0.0); SECTIONS];
        self.y1 = [R::splat(0.0); SECTIONS];
    }

    /// Settles the cascade as if its input had been `x` forever (each section at its DC
    /// gain `(b0 + b1)/(1 + a1)`); returns the output it then gives. For a bumpless
    /// take-over ([`crate::switching`]).
    pub fn settle(&mut self, x: R) -> R {
        let mut v = self.gain * x;
        for i in 0..SECTIONS {
            let s = &self.sections[i];
            let y = v * (s.b0 + s.b1) / (R::splat(1.0) + s.a1);
            self.x1[i] = v;
            self.y1[i] = y;
            v = y;
        }
        v
    }

    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        let mut v = self.gain * x;
        for i in 0..SECTIONS {
            let s = &self.sections[i];
            let y = s.b0 * v + s.b1 * self.x1[i] - s.a1 * self.y1[i];
            self.x1[i] = v;
            self.y1[i] = y;
            v = y;
        }
        v
    }
}

/// Magnitude in dB and phase in degrees.
pub fn bode(h: Complex<f64>) -> (f64, f64) {
    (20.0 * h.norm().log10(), h.arg().to_degrees())
}
