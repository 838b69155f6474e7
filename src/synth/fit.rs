//! ADSR phases fitted to measured FAP curves (the paper's §3.1: motion-capture
//! displacements, normalised to FAPU, "simulated" with the ADSR model), and
//! the FAPs of one facial area that move together up to a proportional factor
//! ("the four [FAPs] describing the movement of an eyebrow have the same
//! movement with a proportional factor").
//!
//! The other direction of [`super::envelope`]: a .fap file (from a capture, or
//! from `synth`) goes in; phases, intensities, durations and the fit error
//! come out, for `animatron fit`.
//!
//! Method, per FAP: split the curve into movements (runs away from rest by
//! more than 5 % of the curve's largest excursion, at least 2 FAPU); in each,
//! take the extreme as the attack's peak, then place the five phase
//! boundaries (start, peak, end of decay, end of sustain, end) by coordinate
//! descent on the squared error of the [`Envelope`] they define, the sustain
//! level being the mean of the curve over the sustain. A decay shorter than a
//! frame or dropping less than 3 % of the peak is reported as absent, as is
//! an empty sustain: the shape is the n-tuple of phases that remain.

use super::envelope::{Envelope, Phase, PhaseKind};
use crate::mpeg4::fap;
use crate::mpeg4::frame::FapSequence;

/// One fitted movement.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseFit {
    /// The phases present, e.g. "ADSR" or "ASR".
    pub shape: String,
    /// Start of the attack, seconds from the first frame.
    pub start: f64,
    pub attack: f64,
    pub decay: f64,
    pub sustain: f64,
    pub release: f64,
    /// The attack's peak, FAPU (signed).
    pub peak: f64,
    /// The sustain level, FAPU (signed).
    pub sustain_level: f64,
    /// Root-mean-square error of the fitted envelope over the movement, FAPU.
    pub rms: f64,
}

impl PhaseFit {
    /// The fit error relative to the peak.
    pub fn relative_error(&self) -> f64 {
        if self.peak == 0.0 {
            0.0
        } else {
            self.rms / self.peak.abs()
        }
    }

    /// The fitted curve.
    pub fn envelope(&self) -> Envelope {
        envelope_of(
            self.start,
            [self.attack, self.decay, self.sustain, self.release],
            self.peak,
            self.sustain_level,
        )
    }
}

/// The fits of one FAP.
#[derive(Clone, Debug, PartialEq)]
pub struct FapFit {
    pub fap: u8,
    pub movements: Vec<PhaseFit>,
}

/// FAPs of one facial area that move as one, each as `factor × reference`.
#[derive(Clone, Debug, PartialEq)]
pub struct Together {
    /// The MPEG-4 FAP group (facial area), 2–10.
    pub group: u8,
    pub reference: u8,
    /// (FAP, factor, R² of `FAP ≈ factor × reference`), the reference first.
    pub members: Vec<(u8, f64, f64)>,
}

/// Everything `animatron fit` reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    pub fps: f64,
    pub frames: usize,
    pub faps: Vec<FapFit>,
    pub together: Vec<Together>,
}

impl Report {
    /// Mean RMS error over all movements, FAPU.
    pub fn mean_rms(&self) -> f64 {
        let all: Vec<f64> = self
            .faps
            .iter()
            .flat_map(|f| f.movements.iter().map(|m| m.rms))
            .collect();
        if all.is_empty() {
            0.0
        } else {
            all.iter().sum::<f64>() / all.len() as f64
        }
    }
}

/// Agreement needed to call two FAPs one movement: R² of the proportional fit.
pub const TOGETHER_R2: f64 = 0.95;

fn envelope_of(start: f64, d: [f64; 4], peak: f64, sustain: f64) -> Envelope {
    use PhaseKind::*;
    Envelope::new(
        start,
        vec![
            Phase::new(Attack, d[0], peak),
            Phase::new(Decay, d[1], sustain),
            Phase::new(Sustain, d[2], sustain),
            Phase::new(Release, d[3], 0.0),
        ],
    )
}

/// The curves of a sequence with the players' hold rule (an unset FAP keeps
/// its last value, neutral before it is first set).
pub fn curves(seq: &FapSequence) -> Vec<(u8, Vec<f64>)> {
    let held: Vec<_> = seq.held().collect();
    (3u8..=68)
        .filter_map(|n| {
            let v: Vec<f64> = held
                .iter()
                .map(|h| h.get_or_neutral(n as usize) as f64)
                .collect();
            let first = *v.first()?;
            v.iter().any(|&x| x != first).then_some((n, v))
        })
        .collect()
}

/// Fit every moving FAP of a sequence and find what moves together.
pub fn fit_sequence(seq: &FapSequence) -> Report {
    let fps = if seq.fps > 0.0 { seq.fps } else { 25.0 };
    let curves = curves(seq);
    let faps = curves
        .iter()
        .map(|(n, v)| FapFit {
            fap: *n,
            movements: fit_curve(v, fps),
        })
        .collect();
    Report {
        fps,
        frames: seq.frames.len(),
        faps,
        together: together(&curves),
    }
}

/// Fit the movements of one curve sampled at `fps`.
pub fn fit_curve(v: &[f64], fps: f64) -> Vec<PhaseFit> {
    let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if big == 0.0 {
        return Vec::new();
    }
    let thr = (0.05 * big).max(2.0);
    let mut out = Vec::new();
    let mut i = 0;
    while i < v.len() {
        if v[i].abs() <= thr {
            i += 1;
            continue;
        }
        // A run away from rest; join runs split by a brief dip (< 3 frames).
        let mut j = i;
        let mut quiet = 0;
        let mut k = i;
        while k < v.len() {
            if v[k].abs() > thr {
                j = k;
                quiet = 0;
            } else {
                quiet += 1;
                if quiet >= 3 {
                    break;
                }
            }
            k += 1;
        }
        // Extend to the rest frames on either side.
        let mut s = i;
        while s > 0 && v[s - 1].abs() < v[s].abs() && v[s].abs() > 0.5 {
            s -= 1;
        }
        let mut e = j;
        while e + 1 < v.len() && v[e + 1].abs() < v[e].abs() && v[e].abs() > 0.5 {
            e += 1;
        }
        out.push(fit_movement(v, s, e, fps));
        i = e + 1;
    }
    out
}

fn fit_movement(v: &[f64], s: usize, e: usize, fps: f64) -> PhaseFit {
    // The first frame at the extreme (a plateau's start, not its end).
    let p = (s..=e).fold(s, |m, k| if v[k].abs() > v[m].abs() { k } else { m });
    let peak = v[p];
    // Error window: the movement plus a frame of rest either side.
    let w0 = s.saturating_sub(1);
    let w1 = (e + 1).min(v.len() - 1);
    let sustain_mean = |b: &[usize; 5]| -> f64 {
        if b[3] > b[2] {
            (b[2]..=b[3]).map(|k| v[k]).sum::<f64>() / (b[3] - b[2] + 1) as f64
        } else {
            v[b[2]]
        }
    };
    let sse = |b: &[usize; 5]| -> f64 {
        let lvl = sustain_mean(b);
        let env = envelope_of(
            b[0] as f64,
            [
                (b[1] - b[0]) as f64,
                (b[2] - b[1]) as f64,
                (b[3] - b[2]) as f64,
                (b[4] - b[3]) as f64,
            ],
            peak,
            lvl,
        );
        (w0..=w1)
            .map(|k| (env.value(k as f64) - v[k]).powi(2))
            .sum()
    };
    // Initial guess: sustain = where the curve stays within 5 % of its
    // plateau after the peak.
    let after: Vec<f64> = (p..=e)
        .map(|k| v[k])
        .filter(|x| x.abs() >= 0.5 * peak.abs())
        .collect();
    let plateau = if after.is_empty() {
        peak
    } else {
        median(after)
    };
    let near = |k: usize| (v[k] - plateau).abs() <= 0.05 * peak.abs();
    let t2 = (p..=e).find(|&k| near(k)).unwrap_or(p);
    let t3 = (t2..=e).rev().find(|&k| near(k)).unwrap_or(t2);
    let mut b = [s, p, t2, t3, e];
    let mut best = sse(&b);
    for _ in 0..50 {
        let mut improved = false;
        for idx in 0..5 {
            for step in [-8i64, -4, -2, -1, 1, 2, 4, 8] {
                let mut c = b;
                let nv = c[idx] as i64 + step;
                if nv < 0 || nv as usize >= v.len() {
                    continue;
                }
                c[idx] = nv as usize;
                if !(c[0] < c[1] && c[1] <= c[2] && c[2] <= c[3] && c[3] < c[4]) {
                    continue;
                }
                let err = sse(&c);
                if err < best - 1e-9 {
                    best = err;
                    b = c;
                    improved = true;
                }
            }
        }
        if !improved {
            break;
        }
    }
    let lvl = sustain_mean(&b);
    let n = (w1 - w0 + 1) as f64;
    let mut d = [
        (b[1] - b[0]) as f64 / fps,
        (b[2] - b[1]) as f64 / fps,
        (b[3] - b[2]) as f64 / fps,
        (b[4] - b[3]) as f64 / fps,
    ];
    let mut lvl_out = lvl;
    let has_decay = d[1] > 0.0 && (peak - lvl).abs() >= 0.03 * peak.abs();
    if !has_decay {
        // Fold a negligible decay into the sustain.
        d[2] += d[1];
        d[1] = 0.0;
        lvl_out = if d[2] > 0.0 { lvl } else { peak };
    }
    let mut shape = String::from("A");
    if has_decay {
        shape.push('D');
    }
    if d[2] > 0.0 {
        shape.push('S');
    }
    shape.push('R');
    PhaseFit {
        shape,
        start: b[0] as f64 / fps,
        attack: d[0],
        decay: d[1],
        sustain: d[2],
        release: d[3],
        peak,
        sustain_level: lvl_out,
        rms: (best / n).sqrt(),
    }
}

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    let m = x.len() / 2;
    if x.len() % 2 == 1 {
        x[m]
    } else {
        (x[m - 1] + x[m]) / 2.0
    }
}

/// Within each facial area (MPEG-4 FAP group), the FAPs that are a constant
/// multiple of another: the largest-moving FAP is the reference, each other
/// FAP's factor is the least-squares `k = Σ r·x / Σ r²`, and it belongs when
/// `R² = 1 − Σ (x − k·r)² / Σ x²` reaches [`TOGETHER_R2`]. What is left
/// forms further sets the same way.
pub fn together(curves: &[(u8, Vec<f64>)]) -> Vec<Together> {
    let mut out = Vec::new();
    let mut groups: Vec<u8> = curves
        .iter()
        .filter_map(|(n, _)| fap::by_number(*n).map(|f| f.group))
        .collect();
    groups.sort_unstable();
    groups.dedup();
    for g in groups {
        let mut left: Vec<&(u8, Vec<f64>)> = curves
            .iter()
            .filter(|(n, _)| fap::by_number(*n).is_some_and(|f| f.group == g))
            .collect();
        while left.len() >= 2 {
            let energy = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
            let (ri, _) = left
                .iter()
                .enumerate()
                .max_by(|a, b| {
                    energy(&a.1.1)
                        .total_cmp(&energy(&b.1.1))
                        .then(b.1.0.cmp(&a.1.0))
                })
                .unwrap();
            let r = left.remove(ri);
            let rr = energy(&r.1);
            let mut members = vec![(r.0, 1.0, 1.0)];
            left.retain(|(n, x)| {
                let k = r.1.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() / rr;
                let res: f64 = r.1.iter().zip(x).map(|(a, b)| (b - k * a).powi(2)).sum();
                let r2 = 1.0 - res / energy(x);
                if r2 >= TOGETHER_R2 {
                    members.push((*n, k, r2));
                    false
                } else {
                    true
                }
            });
            if members.len() >= 2 {
                members.sort_by_key(|m| m.0);
                out.push(Together {
                    group: g,
                    reference: r.0,
                    members,
                });
            }
        }
    }
    out
}

/// The name of a facial area (MPEG-4 FAP group).
pub fn area_name(group: u8) -> &'static str {
    match group {
        2 => "jaw, chin, inner lip",
        3 => "eyes",
        4 => "eyebrows",
        5 => "cheeks",
        6 => "tongue",
        7 => "head",
        8 => "outer lip",
        9 => "nose",
        10 => "ears",
        _ => "visemes and expressions",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::envelope::Envelope;

    #[test]
    fn recovers_known_adsr_phases() {
        // A curve drawn from known phases at 25 fps: start 0.4 s, A 0.6,
        // D 0.32, S 1.2, R 0.8, peak 300, sustain 240.
        let env = Envelope::adsr(0.4, 0.6, 0.32, 1.2, 0.8, 300.0, 240.0);
        let v: Vec<f64> = (0..100)
            .map(|i| env.value(i as f64 / 25.0).round())
            .collect();
        let fits = fit_curve(&v, 25.0);
        assert_eq!(fits.len(), 1);
        let f = &fits[0];
        assert_eq!(f.shape, "ADSR");
        let close = |a: f64, b: f64| (a - b).abs() <= 0.041;
        assert!(close(f.start, 0.4) && close(f.attack, 0.6), "{f:?}");
        assert!(
            close(f.decay, 0.32) && close(f.sustain, 1.2) && close(f.release, 0.8),
            "{f:?}"
        );
        assert_eq!(f.peak, 300.0);
        assert!((f.sustain_level - 240.0).abs() < 1.0);
        assert!(f.rms < 3.0, "{}", f.rms);
    }

    #[test]
    fn a_movement_without_decay_is_asr_and_negative_peaks_fit() {
        let env = Envelope::adsr(0.2, 0.4, 0.0, 1.0, 0.4, -200.0, -200.0);
        let v: Vec<f64> = (0..60)
            .map(|i| env.value(i as f64 / 25.0).round())
            .collect();
        let f = &fit_curve(&v, 25.0)[0];
        assert_eq!(f.shape, "ASR");
        assert_eq!(f.peak, -200.0);
        assert!(f.relative_error() < 0.02, "{f:?}");
    }

    #[test]
    fn two_movements_in_one_curve() {
        let a = Envelope::adsr(0.2, 0.3, 0.0, 0.4, 0.3, 150.0, 150.0);
        let b = Envelope::adsr(2.0, 0.3, 0.0, 0.4, 0.3, 150.0, 150.0);
        let v: Vec<f64> = (0..90)
            .map(|i| (a.value(i as f64 / 25.0) + b.value(i as f64 / 25.0)).round())
            .collect();
        assert_eq!(fit_curve(&v, 25.0).len(), 2);
    }

    #[test]
    fn eyebrow_faps_move_together_with_their_factor() {
        let env = Envelope::adsr(0.2, 0.4, 0.2, 0.8, 0.4, 1.0, 0.9);
        let c = |k: f64| -> Vec<f64> {
            (0..60)
                .map(|i| (k * env.value(i as f64 / 25.0)).round())
                .collect()
        };
        let other = Envelope::adsr(1.0, 0.2, 0.0, 0.2, 0.2, 1.0, 1.0);
        let curves = vec![
            (31u8, c(200.0)),
            (33, c(100.0)),
            (35, c(-60.0)),
            // The squeeze moves on its own time.
            (
                37,
                (0..60)
                    .map(|i| (80.0 * other.value(i as f64 / 25.0)).round())
                    .collect(),
            ),
        ];
        let t = together(&curves);
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].group, 4);
        assert_eq!(t[0].reference, 31);
        let f = |n: u8| t[0].members.iter().find(|m| m.0 == n).map(|m| m.1);
        assert!((f(33).unwrap() - 0.5).abs() < 0.01);
        assert!((f(35).unwrap() + 0.3).abs() < 0.01);
        assert_eq!(f(37), None);
    }
}
