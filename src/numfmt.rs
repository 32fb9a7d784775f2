//! Numbers in messages, in short form: an error about `1e300` must not print 301 digits (Rust's
//! `{}` for f64 never switches to an exponent).

use std::fmt;

/// Where [`Short`] switches from plain digits to an exponent.
const PLAIN_MIN: f64 = 1e-3;
const PLAIN_MAX: f64 = 1e15;

/// An f64 for a message: the shortest text that reads back to the same value, plain between
/// 1e-3 and 1e15 (`0.3`, `12.5`), with an exponent outside (`1e300`, `2.6e-155`, `5e-324`);
/// `NaN`, `inf` and `-inf` as Rust writes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Short(pub f64);

impl fmt::Display for Short {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (PLAIN_MIN..PLAIN_MAX).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            // `{:e}` of an f64 is also the shortest round-trip form.
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_forms_round_trip_and_stay_short() {
        for (x, text) in [
            (0.3, "0.3"),
            (10.0, "10"),
            (1e300, "1e300"),
            (-2.6e-155, "-2.6e-155"),
            (5e-324, "5e-324"),
            (f64::MAX, "1.7976931348623157e308"),
            (0.0, "0"),
            (f64::NEG_INFINITY, "-inf"),
            (1e-5, "1e-5"),
            (0.00123, "0.00123"),
            (0.000123, "1.23e-4"),
        ] {
            assert_eq!(Short(x).to_string(), text);
            if x.is_finite() {
                assert_eq!(text.parse::<f64>().unwrap(), x);
            }
        }
        assert_eq!(Short(f64::NAN).to_string(), "NaN");
    }
}
