//! A number as a message shows it: plain decimals where they read well, scientific
//! notation where `{}` would spell out dozens of digits (`1e30`, not
//! `1000000000000000000000000000000`).

/// `x` in the shortest form that round-trips: `{}` for 0 and 1e-4 ≤ |x| < 1e9 (and for
/// NaN and ±inf), `{:e}` otherwise.
///
/// ```
/// use shakebench::signal::num;
/// assert_eq!(num(0.005), "0.005");
/// assert_eq!(num(690e6), "690000000");
/// assert_eq!(num(1e30), "1e30");
/// assert_eq!(num(-2.5e-30), "-2.5e-30");
/// assert_eq!(num(0.0), "0");
/// ```
pub fn num(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() || a == 0.0 || (1e-4..1e9).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// [`num`] of `x` rounded to `digits` significant digits (a derived figure, where the
/// last digits are noise): `num_sig(6.3239e17, 3)` is `"6.32e17"`.
///
/// ```
/// use shakebench::signal::num_sig;
/// assert_eq!(num_sig(632_390_505_519_980_544.0, 3), "6.32e17");
/// assert_eq!(num_sig(26.934, 3), "26.9");
/// ```
pub fn num_sig(x: f64, digits: usize) -> String {
    let d = digits.clamp(1, 17) - 1;
    num(format!("{x:.d$e}").parse().unwrap_or(x))
}

#[cfg(test)]
mod tests {
    use super::num;

    /// Why: the scientific form must still be the exact value (a message's number can be
    /// pasted back as an argument).
    #[test]
    fn scientific_form_round_trips_to_the_bit() {
        for x in [
            1e300,
            1.234_567_890_123e-300,
            -7.5e12,
            3e-7,
            f64::MIN_POSITIVE,
        ] {
            let s = num(x);
            assert!(s.contains('e'), "{s}");
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }
}
