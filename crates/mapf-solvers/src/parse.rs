//! Range-checked parsers for the solver options and the CLI's other numbers: each says
//! what it wanted and what it got, so the command line and the experiment files give the
//! same messages.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use dp_ecbs::Distribution;
use ecbs_serial::HlHeuristic;
use improve::Neighbourhoods;
use pb_ecbs::RootOrder;
use std::time::Duration;

/// The largest `ll_greed`: beyond it the low level's key `K * f` would pass 32 bits on
/// paths longer than 65535 steps and stop meaning `g + K/(K-1) * h`.
pub const MAX_GREED: u32 = 65535;

/// The largest `--root-safe`: a safe-interval search holds up to 8 nodes of 20 bytes
/// per interval it may expand, so this keeps one search's scratch under about 2.7 GB.
pub const MAX_ROOT_SAFE: u64 = 1 << 24;

/// `--root-safe`: a whole number from 0 to [`MAX_ROOT_SAFE`].
pub fn root_safe(s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(n) if n <= MAX_ROOT_SAFE => Ok(n),
        _ => Err(format!("must be a whole number from 0 to {MAX_ROOT_SAFE}, not '{s}'")),
    }
}

/// A suboptimality bound: finite and `>= 1`.
pub fn w(s: &str) -> Result<f64, String> {
    let w: f64 = s.trim().parse().map_err(|_| format!("w must be a number >= 1, not '{s}'"))?;
    check_w(w).map_err(|_| format!("w must be a finite number >= 1, not {s}"))
}

pub(crate) fn check_w(w: f64) -> Result<f64, ()> {
    if w.is_finite() && w >= 1.0 { Ok(w) } else { Err(()) }
}

/// A time limit: a finite number of seconds `> 0`.
pub fn seconds(s: &str) -> Result<Duration, String> {
    let t: f64 = s.trim().parse().map_err(|_| format!("the time limit must be a number of seconds, not '{s}'"))?;
    if !t.is_finite() || t <= 0.0 {
        return Err(format!("the time limit must be a finite number of seconds > 0, not {s}"));
    }
    Duration::try_from_secs_f64(t).map_err(|_| format!("the time limit {s} s is too large"))
}

/// A number of seconds `>= 0` (`--improve`).
pub fn seconds_or_zero(s: &str) -> Result<f64, String> {
    let t: f64 = s.trim().parse().map_err(|_| format!("must be a number of seconds, not '{s}'"))?;
    check_seconds_or_zero(t).map_err(|()| format!("must be a finite number of seconds >= 0, not {s}"))
}

pub(crate) fn check_seconds_or_zero(t: f64) -> Result<f64, ()> {
    if t.is_finite() && t >= 0.0 && Duration::try_from_secs_f64(t).is_ok() { Ok(t) } else { Err(()) }
}

/// A share: a number from 0 to 1 (`--min-yield`).
pub fn share(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(y) if (0.0..=1.0).contains(&y) => Ok(y),
        _ => Err(format!("must be a number from 0 to 1, not '{s}'")),
    }
}

/// A whole number `>= 1`.
pub fn count(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1, not 0".to_string()),
        Ok(n) => Ok(n),
        Err(_) if !s.trim().is_empty() && s.trim().bytes().all(|b| b.is_ascii_digit()) => {
            Err(format!("{} is too large (at most {})", s.trim(), usize::MAX))
        }
        Err(_) => Err(format!("must be a whole number >= 1, not '{s}'")),
    }
}

/// [`count`] as a `u64`.
pub fn count_u64(s: &str) -> Result<u64, String> {
    count(s).map(|n| n as u64)
}

/// A whole number `>= 0` (`--ll-cap`, `--root-cap`: 0 means unlimited).
pub fn count_or_zero(s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(n) => Ok(n),
        Err(_) => Err(format!("must be a whole number >= 0, not '{s}'")),
    }
}

/// `--root-penalty`: a whole number from 0 to [`MAX_GREED`] (the same range as greed).
pub fn penalty(s: &str) -> Result<u32, String> {
    greed(s)
}

/// `--ll-greed`: a whole number from 0 to [`MAX_GREED`].
pub fn greed(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(k) if k <= MAX_GREED => Ok(k),
        _ => Err(format!("must be a whole number from 0 to {MAX_GREED}, not '{s}'")),
    }
}

/// `on` or `off` (a switch whose default is the solver's).
pub fn on_off() -> impl TypedValueParser<Value = bool> {
    PossibleValuesParser::new(["on", "off"]).map(|s: String| s == "on")
}

/// The name [`on_off`] reads back as `on`.
pub fn on_off_name(on: bool) -> &'static str {
    if on { "on" } else { "off" }
}

/// One of [`RootOrder`]'s names (clap lists them in the help and in the error).
pub fn root_order() -> impl TypedValueParser<Value = RootOrder> {
    PossibleValuesParser::new(RootOrder::ALL.map(RootOrder::name))
        .map(|s: String| RootOrder::parse(&s).expect("a possible value"))
}

/// One of [`Neighbourhoods`]' names.
pub fn improve_rule() -> impl TypedValueParser<Value = Neighbourhoods> {
    PossibleValuesParser::new(Neighbourhoods::ALL.map(Neighbourhoods::name))
        .map(|s: String| Neighbourhoods::parse(&s).expect("a possible value"))
}

/// One of [`HlHeuristic`]'s names.
pub fn hl_heuristic() -> impl TypedValueParser<Value = HlHeuristic> {
    PossibleValuesParser::new(HlHeuristic::ALL.map(HlHeuristic::name))
        .map(|s: String| HlHeuristic::parse(&s).expect("a possible value"))
}

/// One of [`Distribution`]'s names.
pub fn distribution() -> impl TypedValueParser<Value = Distribution> {
    PossibleValuesParser::new(Distribution::ALL.map(Distribution::name))
        .map(|s: String| Distribution::parse(&s).expect("a possible value"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_reject_out_of_range_values() {
        assert_eq!(w("1"), Ok(1.0));
        assert_eq!(w("2.5"), Ok(2.5));
        for bad in ["0.5", "NaN", "inf", "-3", "x", ""] {
            assert!(w(bad).is_err(), "{bad}");
        }
        assert_eq!(seconds("0.25"), Ok(Duration::from_millis(250)));
        for bad in ["0", "-1", "NaN", "inf", "1e300", "soon"] {
            assert!(seconds(bad).is_err(), "{bad}");
        }
        assert_eq!(seconds_or_zero("0"), Ok(0.0));
        for bad in ["-1", "NaN", "inf", "1e300"] {
            assert!(seconds_or_zero(bad).is_err(), "{bad}");
        }
        assert_eq!(greed("0"), Ok(0));
        assert_eq!(greed("65535"), Ok(65535));
        for bad in ["65536", "-1", "1.5", "x", ""] {
            assert!(greed(bad).is_err(), "{bad}");
        }
        assert_eq!(count("7"), Ok(7));
        for bad in ["0", "-1", "1.5", "many"] {
            assert!(count(bad).is_err(), "{bad}");
        }
        assert!(count("99999999999999999999999").unwrap_err().contains("too large"));
        assert_eq!(count_or_zero("0"), Ok(0));
        assert!(count_or_zero("-1").is_err());
        assert_eq!(share("0.5"), Ok(0.5));
        assert!(share("1.5").is_err());
    }
}
