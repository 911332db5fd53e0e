//! Thinning long series for SVG: a plot line never needs more points than the plot has pixels.
//!
//! - [`min_max`] for time series: the samples are split into buckets by index and each bucket
//!   keeps its smallest and largest value in time order, so spikes survive (a stride would
//!   skip them) and the line's envelope is exact.
//! - [`stride`] for planar paths, which are smooth: every k-th point plus the last one.
//!
//! Both keep at most `max` points, keep the first and last point, and return the input
//! unchanged when it is already short enough.

/// At most `max` points (`max >= 4`) of a time series `(t, v)`, keeping each bucket's extremes.
pub(crate) fn min_max(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let max = max.max(4);
    if points.len() <= max {
        return points.to_vec();
    }
    // First and last points are kept separately; the interior gets (max - 2) / 2 buckets.
    let interior = &points[1..points.len() - 1];
    let buckets = (max - 2) / 2;
    let mut out = Vec::with_capacity(max);
    out.push(points[0]);
    for b in 0..buckets {
        let lo = b * interior.len() / buckets;
        let hi = (b + 1) * interior.len() / buckets;
        let bucket = &interior[lo..hi];
        // Extremes over the finite values only; a non-finite value marks a gap in the data.
        let mut imin: Option<usize> = None;
        let mut imax: Option<usize> = None;
        let mut gap: Option<usize> = None;
        for (i, p) in bucket.iter().enumerate() {
            if !p.1.is_finite() {
                gap = gap.or(Some(i));
                continue;
            }
            if imin.is_none_or(|m| p.1 < bucket[m].1) {
                imin = Some(i);
            }
            if imax.is_none_or(|m| p.1 > bucket[m].1) {
                imax = Some(i);
            }
        }
        // Two points per bucket: both extremes, or (to keep a gap visible) the gap and the
        // smallest finite value.
        let pair = match gap {
            Some(g) => [imin, Some(g)],
            None => [imin, imax],
        };
        let mut keep: Vec<usize> = pair.into_iter().flatten().collect();
        keep.sort_unstable();
        keep.dedup();
        out.extend(keep.into_iter().map(|i| bucket[i]));
    }
    out.push(points[points.len() - 1]);
    out
}

/// At most `max` points (`max >= 2`) of a path: every k-th point and the last one.
pub(crate) fn stride<T: Copy>(points: &[T], max: usize) -> Vec<T> {
    let max = max.max(2);
    if points.len() <= max {
        return points.to_vec();
    }
    let k = (points.len() - 1).div_ceil(max - 1);
    let mut out: Vec<T> = points.iter().step_by(k).copied().collect();
    if !(points.len() - 1).is_multiple_of(k) {
        out.push(points[points.len() - 1]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.01;
                (t, (t * 0.7).sin())
            })
            .collect()
    }

    #[test]
    fn short_series_are_unchanged() {
        let s = series(100);
        assert_eq!(min_max(&s, 2000), s);
        assert_eq!(stride(&s, 2000), s);
    }

    #[test]
    fn min_max_bounds_count_keeps_ends_spike_and_order() {
        let mut s = series(100_000);
        s[54_321].1 = 25.0;
        s[77_777].1 = -30.0;
        let d = min_max(&s, 2000);
        assert!(d.len() <= 2000, "{} points", d.len());
        assert!(d.len() >= 1000, "{} points", d.len());
        assert_eq!(d[0], s[0]);
        assert_eq!(*d.last().unwrap(), *s.last().unwrap());
        assert!(d.contains(&s[54_321]));
        assert!(d.contains(&s[77_777]));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "time order kept");
    }

    #[test]
    fn min_max_keeps_a_gap_visible() {
        let mut s = series(50_000);
        s[20_000].1 = f64::NAN;
        let d = min_max(&s, 1000);
        assert!(d.len() <= 1000);
        assert!(d.iter().any(|p| p.1.is_nan()));
    }

    #[test]
    fn stride_bounds_count_and_keeps_ends() {
        for n in [2001, 2002, 4000, 4001, 99_999] {
            let s: Vec<usize> = (0..n).collect();
            let d = stride(&s, 2000);
            assert!(d.len() <= 2000, "n={n}: {} points", d.len());
            assert!(d.len() >= 1000, "n={n}: {} points", d.len());
            assert_eq!(d[0], 0);
            assert_eq!(*d.last().unwrap(), n - 1);
        }
    }
}
