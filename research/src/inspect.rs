//! Inspection commands, as MATLAB users know them: the fuzzy map (`evalfis`), its surface
//! (`gensurf`) and the Oustaloup filter's zeros, poles and Bode figures (`zpk`, `bode`).

use control::fuzzy::FuzzyPd;
use control::oustaloup::{bode, OustaloupDesign};
use serde_json::{json, Value};

/// Default frequencies for `oustaloup` (rad/s): one per decade over the fitted band.
pub const DEFAULT_FREQS: [f64; 7] = [1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3];

/// `(a, b, u)` over an `n × n` grid of the input universe.
pub fn fuzzy_surface(n: usize) -> Vec<(f64, f64, f64)> {
    let f = FuzzyPd::new();
    let at = |i: usize| {
        if n <= 1 {
            0.0
        } else {
            -10.0 + 20.0 * i as f64 / (n - 1) as f64
        }
    };
    (0..n)
        .flat_map(|i| (0..n).map(move |j| (at(i), at(j))))
        .map(|(a, b)| (a, b, f.eval(a, b)))
        .collect()
}

/// Zeros and poles (as s-plane roots, `−ωz_k` and `−ωp_k`), gain, and the continuous and
/// Tustin-discrete responses at each frequency.
pub fn oustaloup_json(alpha: f64, freqs: &[f64], ts: f64) -> Value {
    let d = OustaloupDesign::new(alpha);
    let filter = d.discretise(ts);
    let response: Vec<Value> = freqs
        .iter()
        .map(|&w| {
            let (mag, ph) = bode(d.response(w));
            let (magd, phd) = bode(filter.response(w, ts));
            json!({"w": w, "mag_db": mag, "phase_deg": ph, "mag_db_discrete": magd, "phase_deg_discrete": phd})
        })
        .collect();
    json!({
        "order": alpha,
        "zeros": d.omega_z.iter().map(|z| -z).collect::<Vec<_>>(),
        "poles": d.omega_p.iter().map(|p| -p).collect::<Vec<_>>(),
        "gain": d.gain,
        "response": response,
    })
}
