//! Durations as config files write them: `"1ms"`, `"250us"`, `"0.5s"`, `"100Hz"`, `"1kHz"`.

use std::time::Duration;

/// Parses a duration or a rate (a rate gives its period).
pub fn parse_duration(text: &str) -> Result<Duration, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num.parse().map_err(|_| {
        format!("'{text}' is not a duration (write e.g. \"1ms\", \"0.1s\", \"100Hz\")")
    })?;
    let seconds = match unit.trim() {
        "s" => value,
        "ms" => value * 1e-3,
        "us" | "µs" => value * 1e-6,
        "ns" => value * 1e-9,
        "Hz" | "hz" if value > 0.0 => 1.0 / value,
        "kHz" | "khz" if value > 0.0 => 1.0 / (value * 1e3),
        "" => return Err(format!("'{text}' has no unit (s, ms, us, ns, Hz, kHz)")),
        u => {
            return Err(format!(
                "'{text}': unknown unit '{u}' (s, ms, us, ns, Hz, kHz)"
            ));
        }
    };
    if !seconds.is_finite() || !(0.0..=86_400.0).contains(&seconds) {
        return Err(format!("'{text}' is out of range"));
    }
    Ok(Duration::from_secs_f64(seconds))
}

/// Formats a duration the way config files write it.
pub fn format_duration(d: Duration) -> String {
    let ns = d.as_nanos();
    if ns == 0 {
        "0s".into()
    } else if ns.is_multiple_of(1_000_000_000) {
        format!("{}s", ns / 1_000_000_000)
    } else if ns.is_multiple_of(1_000_000) {
        format!("{}ms", ns / 1_000_000)
    } else if ns.is_multiple_of(1_000) {
        format!("{}us", ns / 1_000)
    } else {
        format!("{ns}ns")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn units_and_rates() {
        assert_eq!(parse_duration("1ms"), Ok(Duration::from_millis(1)));
        assert_eq!(parse_duration("250us"), Ok(Duration::from_micros(250)));
        assert_eq!(parse_duration("0.1s"), Ok(Duration::from_millis(100)));
        assert_eq!(parse_duration("1kHz"), Ok(Duration::from_millis(1)));
        assert_eq!(parse_duration("10Hz"), Ok(Duration::from_millis(100)));
        assert!(parse_duration("10").is_err());
        assert!(parse_duration("0Hz").is_err());
        assert!(parse_duration("fast").is_err());
    }

    proptest! {
        #[test]
        fn never_panics(s in "\\PC*") {
            let _ = parse_duration(&s);
        }

        #[test]
        fn format_parses_back(us in 1u64..10_000_000) {
            let d = Duration::from_micros(us);
            prop_assert_eq!(parse_duration(&format_duration(d)), Ok(d));
        }
    }
}
