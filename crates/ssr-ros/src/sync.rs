//! Choosing one synchronised set of frames: the latest set, at or before a
//! time, whose header stamps all lie within a window.
//!
//! Every stream (each camera's colour and depth) offers its messages' header
//! stamps. A candidate set is anchored on a message of the first stream (the
//! first camera's colour); each other stream contributes its message
//! nearest that anchor, at or before the time asked for. The set's spread
//! is its latest stamp minus its earliest. Candidates are tried from the
//! latest anchor backwards; the first whose spread is within the window is
//! the answer. A set is never mixed from frames farther apart than the
//! window, so a camera that stalled makes the read fail rather than pair
//! an old frame with new ones.

use crate::error::RosError;

/// How many anchors are tried before giving up (a recording at 30 frames
/// a second: over half a minute back).
pub const MAX_ANCHORS: usize = 1000;

/// One stream's header stamps (nanoseconds, ascending) and its topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Stream {
    /// The topic, for errors.
    pub topic: String,
    /// Header stamps, nanoseconds since the epoch, ascending.
    pub stamps: Vec<u64>,
}

/// The chosen set: one index into each stream, and its spread.
#[derive(Debug, Clone, PartialEq)]
pub struct Synchronised {
    /// Index of the chosen message in each stream, in the streams' order.
    pub indices: Vec<usize>,
    /// The anchor's stamp, nanoseconds.
    pub anchor_ns: u64,
    /// Latest minus earliest stamp of the set, seconds.
    pub spread_s: f64,
}

/// The index of the stamp nearest `t` among `stamps[..end]` (ascending).
fn nearest(stamps: &[u64], end: usize, t: u64) -> Option<usize> {
    let s = &stamps[..end];
    let i = s.partition_point(|&x| x < t);
    [i.checked_sub(1), (i < s.len()).then_some(i)]
        .into_iter()
        .flatten()
        .min_by_key(|&j| s[j].abs_diff(t))
}

/// The latest set at or before `at_ns` whose stamps spread at most
/// `window_s` seconds.
pub fn synchronise(
    streams: &[Stream],
    at_ns: u64,
    window_s: f64,
) -> Result<Synchronised, RosError> {
    let window_ns = (window_s * 1e9).round() as u64;
    let mut ends = Vec::with_capacity(streams.len());
    for s in streams {
        let end = s.stamps.partition_point(|&x| x <= at_ns);
        if end == 0 {
            return Err(RosError::TooEarly {
                topic: s.topic.clone(),
                time_s: at_ns as f64 * 1e-9,
                first_s: s.stamps.first().map_or(f64::NAN, |&x| x as f64 * 1e-9),
            });
        }
        ends.push(end);
    }
    let Some(anchor_stream) = streams.first() else {
        return Err(RosError::BadMessage {
            topic: "(none)".into(),
            reason: "no camera streams to synchronise".into(),
        });
    };
    // (spread, farthest topic) of the tightest set seen, for the error.
    let mut best: Option<(u64, usize)> = None;
    for a in (0..ends[0]).rev().take(MAX_ANCHORS) {
        let anchor = anchor_stream.stamps[a];
        let mut indices = vec![a];
        let (mut lo, mut hi) = (anchor, anchor);
        let (mut farthest, mut farthest_gap) = (0, 0);
        for (k, s) in streams.iter().enumerate().skip(1) {
            // `ends[k] > 0`, so a nearest stamp exists.
            let j = nearest(&s.stamps, ends[k], anchor).unwrap_or(0);
            let t = s.stamps[j];
            lo = lo.min(t);
            hi = hi.max(t);
            if t.abs_diff(anchor) >= farthest_gap {
                (farthest, farthest_gap) = (k, t.abs_diff(anchor));
            }
            indices.push(j);
        }
        let spread = hi - lo;
        if spread <= window_ns {
            return Ok(Synchronised {
                indices,
                anchor_ns: anchor,
                spread_s: spread as f64 * 1e-9,
            });
        }
        if best.is_none_or(|(b, _)| spread < b) {
            best = Some((spread, farthest));
        }
    }
    let (spread, farthest) = best.unwrap_or((u64::MAX, 0));
    Err(RosError::Unsynchronised {
        time_s: at_ns as f64 * 1e-9,
        topic: streams[farthest].topic.clone(),
        spread_s: spread as f64 * 1e-9,
        window_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stream(topic: &str, ms: &[u64]) -> Stream {
        Stream {
            topic: topic.into(),
            stamps: ms.iter().map(|m| m * 1_000_000).collect(),
        }
    }

    #[test]
    fn the_latest_set_within_the_window_wins() -> Result<(), RosError> {
        let streams = [
            stream("a", &[0, 33, 66, 100]),
            stream("b", &[2, 35, 90]),
            stream("c", &[1, 34, 67, 101]),
        ];
        // At 100 ms, b's nearest is 90 (10 ms off): outside 5 ms, so the
        // set anchored at 33 (b 35, c 34) wins over 66 (b 90 / 35).
        let s = synchronise(&streams, 100_000_000, 0.005)?;
        assert_eq!(s.indices, vec![1, 1, 1]);
        assert!((s.spread_s - 0.002).abs() < 1e-9);
        // A wider window takes the latest anchor (c's 101 ms is now in).
        let s = synchronise(&streams, 101_000_000, 0.02)?;
        assert_eq!(s.indices, vec![3, 2, 3]);
        // A frame after the time asked for is never used.
        let s = synchronise(&streams, 40_000_000, 0.005)?;
        assert_eq!(s.indices, vec![1, 1, 1]);
        Ok(())
    }

    #[test]
    fn a_stalled_camera_is_named() {
        let streams = [stream("a", &[0, 33, 66]), stream("stalled", &[500])];
        let err = synchronise(&streams, 600_000_000, 0.03).unwrap_err();
        assert!(
            matches!(&err, RosError::Unsynchronised { topic, .. } if topic == "stalled"),
            "{err}"
        );
        let err = synchronise(&streams, 100_000_000, 0.03).unwrap_err();
        assert!(
            matches!(&err, RosError::TooEarly { topic, .. } if topic == "stalled"),
            "{err}"
        );
    }
}
