//! Histograms out of the process: HdrHistogram's percentile-distribution text (`.hgrm`, what
//! HdrHistogram's plotter and `hdr-plot` read) and its V2 binary encoding (lossless, so runs
//! on different days or machines can be merged with [`Histogram::add`]).

use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use hdrhistogram::Histogram;

/// Quantile steps per halving of the distance to 100 %, as HdrHistogram's own tools use.
const TICKS_PER_HALF: u32 = 5;

/// `(quantile, value)` points of the distribution, from the minimum to the maximum: the
/// percentile curve that `.hgrm` files and log-percentile plots show.
pub fn quantile_points(h: &Histogram<u64>) -> Vec<(f64, u64)> {
    h.iter_quantiles(TICKS_PER_HALF)
        .map(|v| (v.quantile_iterated_to(), v.value_iterated_to()))
        .collect()
}

/// HdrHistogram's percentile distribution text, values divided by `unit` (1000.0: ns → µs).
pub fn hgrm(h: &Histogram<u64>, unit: f64) -> String {
    let mut out = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    let mut total = 0u64;
    for v in h.iter_quantiles(TICKS_PER_HALF) {
        total += v.count_since_last_iteration();
        let q = v.quantile_iterated_to();
        let value = h.highest_equivalent(v.value_iterated_to()) as f64 / unit;
        if q < 1.0 {
            out += &format!(
                "{value:12.3} {q:2.12} {total:10} {:14.2}\n",
                1.0 / (1.0 - q)
            );
        } else {
            out += &format!("{value:12.3} {q:2.12} {total:10}\n");
        }
    }
    let buckets = h.buckets();
    out += &format!(
        "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]\n",
        h.mean() / unit,
        h.stdev() / unit
    );
    out += &format!(
        "#[Max     = {:12.3}, Total count    = {:12}]\n",
        h.max() as f64 / unit,
        h.len()
    );
    out += &format!(
        "#[Buckets = {buckets:12}, SubBuckets     = {:12}]\n",
        h.distinct_values() / buckets.max(1) as usize
    );
    out
}

/// One `.hgrm` data row read back: value (in the file's unit), quantile, cumulative count.
pub fn parse_hgrm(text: &str) -> Result<Vec<(f64, f64, u64)>, String> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("Value") {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let bad = || {
            format!(
                "line {}: `{line}` is not `value quantile count [1/(1-q)]`",
                i + 1
            )
        };
        if f.len() < 3 {
            return Err(bad());
        }
        let value = f[0].parse::<f64>().map_err(|_| bad())?;
        let q = f[1].parse::<f64>().map_err(|_| bad())?;
        let n = f[2].parse::<u64>().map_err(|_| bad())?;
        rows.push((value, q, n));
    }
    if rows.is_empty() {
        return Err("no percentile rows".into());
    }
    Ok(rows)
}

/// The histogram in HdrHistogram's V2 binary encoding.
pub fn to_v2(h: &Histogram<u64>) -> Vec<u8> {
    let mut buf = Vec::new();
    // Writing to a Vec cannot fail, and V2 encodes any u64 histogram.
    V2Serializer::new()
        .serialize(h, &mut buf)
        .expect("V2 encoding into memory");
    buf
}

/// A histogram from its V2 binary encoding.
pub fn from_v2(bytes: &[u8]) -> Result<Histogram<u64>, String> {
    let mut r = bytes;
    Deserializer::new()
        .deserialize(&mut r)
        .map_err(|e| format!("not an HdrHistogram V2 encoding: {e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TimingHistogram;

    #[test]
    fn v2_round_trip_and_merge() {
        let mut a = TimingHistogram::new();
        for v in 1..=10_000 {
            a.record(v * 100);
        }
        let back = from_v2(&to_v2(a.histogram())).unwrap();
        assert_eq!(&back, a.histogram());
        let mut merged = back.clone();
        merged.add(a.histogram()).unwrap();
        assert_eq!(merged.len(), 20_000);
        assert_eq!(
            merged.value_at_quantile(0.5),
            a.histogram().value_at_quantile(0.5)
        );
        assert!(from_v2(b"nonsense").is_err());
    }

    #[test]
    fn hgrm_rows_rise_to_the_total() {
        let mut a = TimingHistogram::new();
        for v in 1..=1000 {
            a.record(v * 1000);
        }
        let text = hgrm(a.histogram(), 1000.0);
        let rows = parse_hgrm(&text).unwrap();
        let last = rows.last().unwrap();
        assert_eq!((last.1, last.2), (1.0, 1000));
        assert!((last.0 - 1000.0).abs() < 1.0, "{last:?}");
        assert!(rows
            .windows(2)
            .all(|w| w[0].0 <= w[1].0 && w[0].2 <= w[1].2));
        assert!(text.contains("Total count    =         1000"), "{text}");
        let p = quantile_points(a.histogram());
        assert_eq!(p.last().unwrap().0, 1.0);
    }
}
