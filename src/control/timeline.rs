//! The animation the loop plays, and the sampler that reads it at tick time.
//!
//! A [`Timeline`] is what synthesis or a file hands the controller: a FAP
//! sequence and/or a BAP sequence at their frame rate (25 fps from Greta).
//! [`Sampler`] compiles it for one rig before the loop starts: only the
//! parameters the rig's channels read, the players' hold rule applied, one
//! dense row per frame. Sampling at a tick is then a binary search and one
//! interpolation per used parameter, with nothing allocated.

use crate::mpeg4::frame::{BapSequence, FapSequence, Frame, Held};
use crate::rig::Param;

/// FAP and BAP streams to play together.
#[derive(Clone, Debug, Default)]
pub struct Timeline {
    pub fap: Option<FapSequence>,
    pub bap: Option<BapSequence>,
}

impl Timeline {
    pub fn from_fap(seq: FapSequence) -> Self {
        Timeline {
            fap: Some(seq),
            bap: None,
        }
    }

    pub fn from_bap(seq: BapSequence) -> Self {
        Timeline {
            fap: None,
            bap: Some(seq),
        }
    }

    /// Seconds until the last frame of either stream ends.
    pub fn duration(&self) -> f64 {
        let f = self.fap.as_ref().map_or(0.0, |s| s.duration());
        let b = self.bap.as_ref().map_or(0.0, |s| s.duration());
        f.max(b)
    }
}

#[derive(Clone, Debug)]
struct Track {
    /// Time of each frame, seconds from the first.
    times: Vec<f64>,
    /// Indices into the rig's parameter list this track provides.
    cols: Vec<usize>,
    /// frames × cols: the held value (the players' rule).
    held: Vec<f32>,
    /// frames × cols: the value where the frame masks it, else 0.
    masked: Vec<f32>,
}

/// A timeline compiled for one rig's parameters.
#[derive(Clone, Debug)]
pub struct Sampler {
    tracks: Vec<Track>,
    params: usize,
    duration: f64,
}

fn track<const N: usize>(
    frames: &[Frame<N>],
    fps: f64,
    wanted: &[(usize, usize)],
) -> Option<Track> {
    if wanted.is_empty()
        || frames.is_empty()
        || fps.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return None;
    }
    let first = frames[0].number;
    let mut held = Held::<N>::default();
    let mut t = Track {
        times: Vec::with_capacity(frames.len()),
        cols: wanted.iter().map(|w| w.0).collect(),
        held: Vec::with_capacity(frames.len() * wanted.len()),
        masked: Vec::with_capacity(frames.len() * wanted.len()),
    };
    let mut last_time = f64::NEG_INFINITY;
    for f in frames {
        let time = f64::from(f.number.saturating_sub(first)) / fps;
        if time <= last_time {
            // A repeated or out-of-order frame number: the later frame
            // replaces the earlier one's values at that time.
            held.apply(f);
            let row = t.times.len() - 1;
            for (j, &(_, slot)) in wanted.iter().enumerate() {
                let v = held.get_or_neutral(slot) as f32;
                t.held[row * wanted.len() + j] = v;
                if f.mask.get(slot) {
                    t.masked[row * wanted.len() + j] = v;
                }
            }
            continue;
        }
        last_time = time;
        held.apply(f);
        t.times.push(time);
        for &(_, slot) in wanted {
            let v = held.get_or_neutral(slot) as f32;
            t.held.push(v);
            t.masked.push(if f.mask.get(slot) { v } else { 0.0 });
        }
    }
    Some(t)
}

impl Sampler {
    /// Compile `timeline` for the parameters `params` (a rig's
    /// [`crate::rig::Rig::params`]). Parameters the timeline never sets read
    /// 0, the neutral face.
    pub fn new(timeline: &Timeline, params: &[Param]) -> Sampler {
        let mut faps = Vec::new();
        let mut baps = Vec::new();
        for (i, p) in params.iter().enumerate() {
            match *p {
                Param::Fap(n) => faps.push((i, n as usize)),
                Param::Bap(n) => baps.push((i, n as usize)),
            }
        }
        let mut tracks = Vec::new();
        if let Some(s) = &timeline.fap {
            tracks.extend(track(&s.frames, s.fps, &faps));
        }
        if let Some(s) = &timeline.bap {
            tracks.extend(track(&s.frames, s.fps, &baps));
        }
        Sampler {
            tracks,
            params: params.len(),
            duration: timeline.duration(),
        }
    }

    /// Seconds of animation.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Number of parameters a sample fills.
    pub fn params(&self) -> usize {
        self.params
    }

    /// The parameters at time `t` (seconds from the start), interpolated
    /// linearly between the frames around it: `held` with the hold rule,
    /// `masked` reading 0 where a frame does not set the parameter. Both
    /// slices must have [`Sampler::params`] entries.
    #[inline]
    pub fn sample(&self, t: f64, held: &mut [f64], masked: &mut [f64]) {
        held.fill(0.0);
        masked.fill(0.0);
        for tr in &self.tracks {
            let n = tr.times.len();
            let w = tr.cols.len();
            let i = tr.times.partition_point(|&x| x <= t);
            let (k0, k1, a) = if i == 0 {
                (0, 0, 0.0)
            } else if i >= n {
                (n - 1, n - 1, 0.0)
            } else {
                let (t0, t1) = (tr.times[i - 1], tr.times[i]);
                (i - 1, i, ((t - t0) / (t1 - t0)) as f32)
            };
            let (r0, r1) = (k0 * w, k1 * w);
            for (j, &col) in tr.cols.iter().enumerate() {
                let (h0, h1) = (tr.held[r0 + j], tr.held[r1 + j]);
                let (m0, m1) = (tr.masked[r0 + j], tr.masked[r1 + j]);
                held[col] = f64::from(h0 + a * (h1 - h0));
                masked[col] = f64::from(m0 + a * (m1 - m0));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg4::frame::FapFrame;

    #[test]
    fn interpolates_between_frames_and_honours_masks() {
        let mut seq = FapSequence::new("t", 25.0);
        let mut a = FapFrame::new(0);
        a.set(3, 0);
        a.set(31, 100);
        let mut b = FapFrame::new(1);
        b.set(3, 400); // 31 not masked: held at 100, or 0 where masks count
        seq.frames = vec![a, b];
        let s = Sampler::new(&Timeline::from_fap(seq), &[Param::Fap(3), Param::Fap(31)]);
        let (mut h, mut m) = ([0.0; 2], [0.0; 2]);
        // Halfway between frame 0 (0 s) and frame 1 (0.04 s).
        s.sample(0.02, &mut h, &mut m);
        assert!((h[0] - 200.0).abs() < 1e-4, "{h:?}");
        assert!((h[1] - 100.0).abs() < 1e-4);
        assert!((m[1] - 50.0).abs() < 1e-4);
        // Past the end: the last frame holds.
        s.sample(5.0, &mut h, &mut m);
        assert_eq!(h, [400.0, 100.0]);
        assert_eq!(m, [400.0, 0.0]);
    }

    #[test]
    fn parameters_never_set_read_neutral() {
        let mut seq = FapSequence::new("t", 25.0);
        let mut a = FapFrame::new(0);
        a.set(3, 10);
        seq.frames = vec![a];
        let s = Sampler::new(&Timeline::from_fap(seq), &[Param::Fap(19), Param::Bap(49)]);
        let (mut h, mut m) = ([9.0; 2], [9.0; 2]);
        s.sample(0.0, &mut h, &mut m);
        assert_eq!(h, [0.0, 0.0]);
    }
}
