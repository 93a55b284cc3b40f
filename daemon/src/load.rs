//! A `load` request into what the cycle runs: the options as shm-schema checks them, the
//! controller and its gains as the controller checks its own table form.

use control::switching::{Transfer, MAX_RAMP_PERIODS};
use control::{ControlOptions, FractionalMethod, GainSet};
use shm_schema::{DaemonRequest, Method, TransferKind, WireEnum};

/// The gain set and options of a `load`, every field checked; a Grünwald–Letnikov memory must
/// lie in `1..=max_gl_memory`. The error names the field and what is allowed.
pub fn decode(
    req: &DaemonRequest,
    max_gl_memory: u32,
) -> Result<(GainSet, ControlOptions), String> {
    // 0 is no filter; anything else is a cut-off, checked with the gains.
    let filters = req.filters.map(|c| (c != 0.0).then_some(c));
    let gains = GainSet::from_table(req.controller, &req.gains, "wire")
        .and_then(|g| {
            let g = g
                .gains
                .with_filters(filters)
                .with_friction_wire(req.friction);
            GainSet::new(g, "wire")
        })
        .map_err(|e| format!("gains: {e}"))?;
    let o = req
        .decode_load_options(max_gl_memory)
        .map_err(|e| e.to_string())?;
    let method = match o.method {
        Method::Oustaloup => FractionalMethod::Oustaloup,
        Method::GrunwaldLetnikov => FractionalMethod::GrunwaldLetnikov {
            memory: o.gl_memory as usize,
        },
    };
    Ok((
        gains,
        ControlOptions {
            method,
            feedforward: o.feedforward,
        },
    ))
}

/// `transfer`'s wire fields (`DaemonReply.switch`'s, `DaemonRequest`'s): kind and ramp periods;
/// [`decode_switch`] reads them back.
pub fn transfer_fields(transfer: Transfer) -> (u32, u32) {
    let (kind, n) = match transfer {
        Transfer::Bumpless => (TransferKind::Bumpless, 0),
        Transfer::Plain => (TransferKind::Plain, 0),
        Transfer::Ramp(n) => (TransferKind::Ramp, n),
    };
    (kind.to_wire(), n)
}

/// The take-over of a `switch` or `set` and the run tick it is due at (`None`: the next
/// state), every field checked and named in the error.
pub fn decode_switch(req: &DaemonRequest) -> Result<(Transfer, Option<u64>), String> {
    let transfer = match TransferKind::decode(req.transfer).map_err(|e| e.to_string())? {
        TransferKind::Bumpless => Transfer::Bumpless,
        TransferKind::Plain => Transfer::Plain,
        TransferKind::Ramp => {
            if !(1..=MAX_RAMP_PERIODS).contains(&req.ramp_periods) {
                return Err(format!(
                    "ramp_periods = {} is out of range; allowed: 1 to {MAX_RAMP_PERIODS} periods",
                    req.ramp_periods
                ));
            }
            Transfer::Ramp(req.ramp_periods)
        }
    };
    let max_s = shm_schema::wire::MAX_TICKS as f64 * arm::TS;
    let at_tick = if req.at_t.is_nan() {
        None
    } else if (0.0..=max_s).contains(&req.at_t) {
        Some((req.at_t / arm::TS).round() as u64)
    } else {
        return Err(format!(
            "at_t = {} s is out of range; allowed: 0 to {max_s} s of run time, or NaN for the next state",
            req.at_t
        ));
    };
    Ok((transfer, at_tick))
}

#[cfg(test)]
mod tests {
    use super::*;
    use control::ControllerId;
    use shm_schema::wire::LoadOptions;

    fn request(g: &GainSet, method: Method, gl_memory: u32, feedforward: bool) -> DaemonRequest {
        let o = LoadOptions {
            method,
            gl_memory,
            feedforward,
        };
        DaemonRequest::load(
            g.controller().code(),
            g.gains.table(),
            g.gains.filters().map(|c| c.unwrap_or(0.0)),
            g.gains.friction_wire(),
            o,
        )
    }

    #[test]
    fn gains_and_options_round_trip_for_every_controller() {
        for id in ControllerId::ALL {
            let g = GainSet::resolve("paper", id).unwrap();
            let (back, o) =
                decode(&request(&g, Method::GrunwaldLetnikov, 300, true), 1000).unwrap();
            assert_eq!(back.gains, g.gains, "{id}");
            assert_eq!(
                o,
                ControlOptions {
                    method: FractionalMethod::GrunwaldLetnikov { memory: 300 },
                    feedforward: true
                }
            );
            assert_eq!(ControllerId::from_code(id.code()), Some(id));
        }
    }

    /// The derivative filters travel with the gains, and a bad cut-off is refused by name.
    #[test]
    fn filters_round_trip_and_are_checked() {
        let g = GainSet::resolve("tuned", ControllerId::FofpdFopid).unwrap();
        let g = GainSet::new(g.gains.with_filters([Some(150.0), None, Some(2999.5)]), "x").unwrap();
        let (back, _) = decode(&request(&g, Method::Oustaloup, 0, false), 10).unwrap();
        assert_eq!(back.gains, g.gains);
        assert_eq!(back.gains.filters(), [Some(150.0), None, Some(2999.5)]);
        let mut req = request(&g, Method::Oustaloup, 0, false);
        req.filters[1] = 5000.0;
        let e = decode(&req, 10).unwrap_err();
        assert!(
            e.contains("[L2]") && e.contains("derivative_cutoff_rad_s") && e.contains("3000"),
            "{e}"
        );
        req.filters[1] = f64::NAN;
        assert!(decode(&req, 10).is_err());
    }

    /// The friction compensation travels with the gains; a bad coefficient is refused by name.
    #[test]
    fn friction_compensation_round_trips_and_is_checked() {
        use control::gains::FrictionTerms;
        let g = GainSet::resolve("hardware", ControllerId::FofpdI).unwrap();
        let t = FrictionTerms {
            viscous: Some(0.05),
            coulomb: None,
        };
        let g = GainSet::new(g.gains.with_friction([t, FrictionTerms::default(), t]), "x").unwrap();
        let (back, _) = decode(&request(&g, Method::Oustaloup, 0, false), 10).unwrap();
        assert_eq!(back.gains, g.gains);
        let mut req = request(&g, Method::Oustaloup, 0, false);
        req.friction[2][1] = -1.0;
        let e = decode(&req, 10).unwrap_err();
        assert!(
            e.contains("[L3]") && e.contains("friction_coulomb_nm"),
            "{e}"
        );
        req.friction[2][1] = f64::NAN;
        assert!(decode(&req, 10).is_err());
    }

    #[test]
    fn switch_fields_are_checked() {
        let mut req = DaemonRequest::command(shm_schema::DaemonCommand::Switch);
        assert_eq!(decode_switch(&req), Ok((Transfer::Bumpless, None)));
        req.at_t = 5.0;
        req.transfer = TransferKind::Ramp.to_wire();
        req.ramp_periods = 50;
        assert_eq!(decode_switch(&req), Ok((Transfer::Ramp(50), Some(5000))));
        req.ramp_periods = 0;
        assert!(decode_switch(&req).unwrap_err().contains("ramp_periods"));
        req.ramp_periods = 1;
        req.at_t = -1.0;
        assert!(decode_switch(&req).unwrap_err().contains("at_t"));
        req.at_t = f64::INFINITY;
        assert!(decode_switch(&req).unwrap_err().contains("at_t"));
        req.at_t = 0.0;
        req.transfer = 7;
        assert!(decode_switch(&req).unwrap_err().contains("transfer"));
    }

    #[test]
    fn bad_loads_name_the_field() {
        let g = GainSet::resolve("paper", ControllerId::FofpdI).unwrap();
        let mut req = request(&g, Method::Oustaloup, 0, false);
        req.gains[1][4] = 1.5; // L2 mu
        let e = decode(&req, 10).unwrap_err();
        assert!(e.contains("[L2]") && e.contains("`mu`"), "{e}");
        let mut req = request(&g, Method::Oustaloup, 0, false);
        req.controller = 9;
        let e = decode(&req, 10).unwrap_err();
        assert!(
            e.contains("controller code 9") && e.contains("6 fofpd-fopid"),
            "{e}"
        );
        let req = request(&g, Method::GrunwaldLetnikov, 11, false);
        let e = decode(&req, 10).unwrap_err();
        assert!(e.contains("gl_memory") && e.contains("1..=10"), "{e}");
    }
}
