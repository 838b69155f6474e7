//! FAP and BAP frames with their masks, and sequences of them at a frame rate.
//!
//! A frame says, for each parameter, whether it is set in this frame (its mask
//! bit) and if so its value. Players hold an unset parameter at its last value
//! ([`Held`]); the sampler of the control loop and the renderer both rely on
//! that rule, so it lives here once.
//!
//! Values are indexed by parameter number (`values[3]` is FAP 3, open_jaw);
//! slot 0 is unused so the numbers read as the standard writes them. Frames
//! are fixed-size arrays so the real-time path can copy them without
//! allocating.

/// Slots in a FAP frame: FAPs 1..=68 plus the unused slot 0.
pub const FAP_SLOTS: usize = 69;
/// Slots in a BAP frame: BAPs 1..=296 plus the unused slot 0.
pub const BAP_SLOTS: usize = 297;

/// One bit per parameter number (up to 319).
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Mask([u64; 5]);

impl Mask {
    pub const EMPTY: Mask = Mask([0; 5]);

    #[inline]
    pub fn get(&self, n: usize) -> bool {
        n < 320 && self.0[n / 64] >> (n % 64) & 1 == 1
    }

    #[inline]
    pub fn set(&mut self, n: usize, on: bool) {
        if n >= 320 {
            return;
        }
        let bit = 1u64 << (n % 64);
        if on {
            self.0[n / 64] |= bit;
        } else {
            self.0[n / 64] &= !bit;
        }
    }

    pub fn count(&self) -> usize {
        self.0.iter().map(|w| w.count_ones() as usize).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.0 == [0; 5]
    }

    /// Parameter numbers whose bit is set, ascending.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        (0..320).filter(move |&n| self.get(n))
    }

    pub fn union(&self, other: &Mask) -> Mask {
        let mut m = *self;
        for (a, b) in m.0.iter_mut().zip(other.0) {
            *a |= b;
        }
        m
    }
}

impl std::fmt::Debug for Mask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_set().entries(self.iter()).finish()
    }
}

/// The tokens of a high-level FAP (1 viseme, 2 expression) as a file held
/// them: the standard's tuple (4 tokens for FAP 1, 6 for FAP 2) or Greta's
/// single integer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tokens<const K: usize> {
    pub len: u8,
    pub values: [i32; K],
}

impl<const K: usize> Default for Tokens<K> {
    fn default() -> Self {
        Tokens {
            len: 0,
            values: [0; K],
        }
    }
}

impl<const K: usize> Tokens<K> {
    pub fn as_slice(&self) -> &[i32] {
        &self.values[..self.len as usize]
    }

    pub fn from_slice(v: &[i32]) -> Self {
        let mut t = Tokens {
            len: v.len().min(K) as u8,
            values: [0; K],
        };
        t.values[..t.len as usize].copy_from_slice(&v[..t.len as usize]);
        t
    }
}

/// A frame of `N` parameter slots (see [`FAP_SLOTS`], [`BAP_SLOTS`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame<const N: usize> {
    /// The frame number as written in the file (frame index at the fps).
    pub number: u32,
    pub mask: Mask,
    /// `values[n]` is parameter n; meaningful where `mask.get(n)`.
    pub values: [i32; N],
    /// FAP 1 tokens (viseme select 1, select 2, blend, def) when masked.
    pub viseme: Tokens<4>,
    /// FAP 2 tokens (select 1, intensity 1, select 2, intensity 2, init_face,
    /// def) when masked.
    pub expression: Tokens<6>,
}

pub type FapFrame = Frame<FAP_SLOTS>;
pub type BapFrame = Frame<BAP_SLOTS>;

impl<const N: usize> Default for Frame<N> {
    fn default() -> Self {
        Frame {
            number: 0,
            mask: Mask::EMPTY,
            values: [0; N],
            viseme: Tokens::default(),
            expression: Tokens::default(),
        }
    }
}

impl<const N: usize> Frame<N> {
    /// An empty frame (nothing masked) with this number.
    pub fn new(number: u32) -> Self {
        Frame {
            number,
            ..Frame::default()
        }
    }

    /// Number of parameters (68 or 296).
    pub const fn param_count() -> usize {
        N - 1
    }

    /// The value of parameter `n` if this frame sets it.
    #[inline]
    pub fn get(&self, n: usize) -> Option<i32> {
        (n > 0 && n < N && self.mask.get(n)).then(|| self.values[n])
    }

    /// Set parameter `n` (ignored outside 1..N).
    #[inline]
    pub fn set(&mut self, n: usize, value: i32) {
        if n > 0 && n < N {
            self.values[n] = value;
            self.mask.set(n, true);
        }
    }

    /// Unset parameter `n`.
    pub fn clear(&mut self, n: usize) {
        if n < N {
            self.values[n] = 0;
            self.mask.set(n, false);
        }
    }

    /// Parameters set in this frame with their values, ascending.
    pub fn iter(&self) -> impl Iterator<Item = (usize, i32)> + '_ {
        self.mask
            .iter()
            .filter(|&n| n > 0 && n < N)
            .map(|n| (n, self.values[n]))
    }
}

/// Frames at a frame rate, as a .fap or .bap file holds them.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence<const N: usize> {
    /// The name from the file header (may contain spaces).
    pub name: String,
    pub fps: f64,
    pub frames: Vec<Frame<N>>,
}

pub type FapSequence = Sequence<FAP_SLOTS>;
pub type BapSequence = Sequence<BAP_SLOTS>;

impl<const N: usize> Sequence<N> {
    pub fn new(name: impl Into<String>, fps: f64) -> Self {
        Sequence {
            name: name.into(),
            fps,
            frames: Vec::new(),
        }
    }

    /// Time from the first frame to the end of the last one, in seconds.
    pub fn duration(&self) -> f64 {
        match (self.frames.first(), self.frames.last()) {
            (Some(a), Some(b)) if self.fps > 0.0 => {
                (b.number.saturating_sub(a.number) as f64 + 1.0) / self.fps
            }
            _ => 0.0,
        }
    }

    /// The frames with the players' hold rule applied: each yielded state has
    /// every parameter ever set so far, at its latest value.
    pub fn held(&self) -> impl Iterator<Item = Held<N>> + '_ {
        let mut held = Held::default();
        self.frames.iter().map(move |f| {
            held.apply(f);
            held.clone()
        })
    }
}

/// The state a player shows after a run of frames: every parameter that was
/// ever set, at the last value it was set to. Unset parameters stay unknown
/// (a rig decides whether unknown means neutral or hold).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Held<const N: usize> {
    pub known: Mask,
    pub values: [i32; N],
}

impl<const N: usize> Default for Held<N> {
    fn default() -> Self {
        Held {
            known: Mask::EMPTY,
            values: [0; N],
        }
    }
}

impl<const N: usize> Held<N> {
    /// Apply one frame: its set parameters overwrite, the rest keep their value.
    #[inline]
    pub fn apply(&mut self, frame: &Frame<N>) {
        for n in 1..N {
            if frame.mask.get(n) {
                self.values[n] = frame.values[n];
                self.known.set(n, true);
            }
        }
    }

    #[inline]
    pub fn get(&self, n: usize) -> Option<i32> {
        (n > 0 && n < N && self.known.get(n)).then(|| self.values[n])
    }

    /// The value, or 0 (the neutral face) when never set.
    #[inline]
    pub fn get_or_neutral(&self, n: usize) -> i32 {
        self.get(n).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_bits() {
        let mut m = Mask::EMPTY;
        m.set(3, true);
        m.set(68, true);
        m.set(296, true);
        assert!(m.get(3) && m.get(68) && m.get(296) && !m.get(4));
        assert_eq!(m.iter().collect::<Vec<_>>(), vec![3, 68, 296]);
        m.set(68, false);
        assert_eq!(m.count(), 2);
    }

    #[test]
    fn unmasked_parameter_keeps_its_last_value() {
        let mut seq = FapSequence::new("t", 25.0);
        let mut a = FapFrame::new(0);
        a.set(3, 100);
        a.set(31, 50);
        let mut b = FapFrame::new(1);
        b.set(3, 200); // 31 unmasked: holds 50
        let mut c = FapFrame::new(2);
        c.set(31, -20); // 3 unmasked: holds 200
        seq.frames = vec![a, b, c];
        let states: Vec<_> = seq.held().collect();
        assert_eq!((states[1].get(3), states[1].get(31)), (Some(200), Some(50)));
        assert_eq!(
            (states[2].get(3), states[2].get(31)),
            (Some(200), Some(-20))
        );
        assert_eq!(states[2].get(19), None);
        assert_eq!(states[2].get_or_neutral(19), 0);
        // 3 frames at 25 fps last 0.12 s.
        assert!((seq.duration() - 0.12).abs() < 1e-12);
    }

    #[test]
    fn set_outside_range_is_ignored() {
        let mut f = FapFrame::new(0);
        f.set(0, 5);
        f.set(69, 5);
        assert!(f.mask.is_empty());
    }
}
