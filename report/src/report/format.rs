//! Text helpers shared by the writers: CSV and HTML escaping, number formatting, robot names.

use crate::record::RunRecord;

/// Quotes a CSV field when it holds a comma, a quote or a line break (RFC 4180): the field is
/// wrapped in double quotes and each quote doubled. Other fields are returned unchanged.
pub(crate) fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

/// Escapes text for HTML element content and double- or single-quoted attributes.
pub(crate) fn html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// `v` with `decimals` digits after the point; `NaN`, `inf`, `-inf` spelled out.
pub(crate) fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        // Avoid printing "-0.00" for tiny negatives.
        let s = format!("{v:.decimals$}");
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    } else if v.is_nan() {
        "NaN".into()
    } else if v > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

/// The display name of a robot id: its name in the record, "team" for 0 (the world / team),
/// `#id` for an id the record does not list.
pub(crate) fn robot_name(rec_robots: &[crate::record::RobotInfo], id: u16) -> String {
    if id == 0 {
        return "team".into();
    }
    rec_robots
        .iter()
        .find(|r| r.id == id)
        .map_or_else(|| format!("#{id}"), |r| r.name.clone())
}

/// The record's time span over every robot and object sample, s; `(0, 1)` without samples so
/// that plots always get a non-empty axis.
pub(crate) fn time_span(rec: &RunRecord) -> (f64, f64) {
    let times = rec
        .series
        .iter()
        .flatten()
        .map(|s| s.t)
        .chain(rec.object.iter().map(|o| o.t))
        .filter(|t| t.is_finite());
    let (lo, hi) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
        (lo.min(t), hi.max(t))
    });
    if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo, lo + 1.0)
    } else {
        (0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_field_quotes_only_when_needed() {
        assert_eq!(csv_field("plain text"), "plain text");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
    }

    #[test]
    fn html_escapes_markup() {
        assert_eq!(
            html("<a href='x'>&\"</a>"),
            "&lt;a href=&#39;x&#39;&gt;&amp;&quot;&lt;/a&gt;"
        );
    }

    #[test]
    fn num_formats_and_spells_non_finite() {
        assert_eq!(num(1.23456, 2), "1.23");
        assert_eq!(num(-0.0001, 2), "0.00");
        assert_eq!(num(-1.5, 1), "-1.5");
        assert_eq!(num(f64::NAN, 2), "NaN");
        assert_eq!(num(f64::NEG_INFINITY, 2), "-inf");
    }
}
