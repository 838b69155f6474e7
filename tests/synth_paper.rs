//! The paper's examples (Mancini et al., §3.2 and §5.3), with values computed
//! by hand from the profiles P(0) in config/lexicon/profiles.toml and the
//! activations and angles in config/lexicon/emotions.toml.
//!
//! Data used (FAPU; A = Whissell activation; ω = Plutchik angle):
//!   fear P_F(0):     F3 [102,480], F5 [-353,-83], F19 [-370,-118],
//!                    F21 [39,123], F31 [35,173], F33 [14,130];  A 4.9, ω 70.3
//!   sadness P_S(0):  F19 [41,265], F21 [41,265], F31 [30,140];   A 3.8, ω 108.5
//!   anger P_A(0):    F4 [22,124], F31 [-131,-25], F33 [-189,-109], F37 [29,85]; A 4.2, ω 212
//!   disgust P_D(0):  F4 [-343,-125], F19 [55,351], F33 [-123,-27]; A 5.0, ω 161.3
//!   worried A 3.9; terrified A 6.3; depressed A 4.2, ω 125.3;
//!   suspicious A 4.4, ω 182.7.

use animatron::synth::emotion::Archetype;
use animatron::synth::expression::{self, Choice, Recipe};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 0.01
}

fn range(e: &expression::Expression, n: u8) -> Option<(f64, f64)> {
    e.ranges.iter().find(|r| r.fap == n).map(|r| (r.lo, r.hi))
}

#[test]
fn worried_and_terrified_scale_fear_by_activation() {
    let p0 = Choice::centre(0);
    // worried: ratio 3.9 / 4.9 = 0.795918...
    //   F3  [102, 480] -> [81.18, 382.04], centre 291 * 0.795918 = 231.61 -> 232
    //   F19 centre -244 * 0.795918 = -194.20 -> -194
    let w = expression::expression("worried", &p0).unwrap();
    assert!(matches!(
        w.recipe,
        Recipe::Scaled {
            archetype: Archetype::Fear,
            ..
        }
    ));
    let (lo, hi) = range(&w, 3).unwrap();
    assert!(close(lo, 81.18) && close(hi, 382.04), "{lo} {hi}");
    let f = expression::apex_with("worried", &p0).unwrap();
    assert_eq!(f.get(3), Some(232));
    assert_eq!(f.get(19), Some(-194));
    // terrified: ratio 6.3 / 4.9 = 1.285714...
    //   F3 [131.14, 617.14], centre 374.14 -> 374; F19 centre -313.71 -> -314;
    //   F31 centre 104 * 1.285714 = 133.71 -> 134
    let t = expression::apex_with("terrified", &p0).unwrap();
    assert_eq!(t.get(3), Some(374));
    assert_eq!(t.get(19), Some(-314));
    assert_eq!(t.get(31), Some(134));
    // afraid is fear itself: the centres of P_F(0).
    let a = expression::apex_with("afraid", &p0).unwrap();
    assert_eq!(a.get(3), Some(291));
    // worried < afraid < terrified, FAP by FAP.
    for n in [3usize, 5, 19, 20, 21, 22, 31, 32, 33, 34] {
        let (w, a, t) = (
            f.get(n).unwrap().abs(),
            a.get(n).unwrap().abs(),
            t.get(n).unwrap().abs(),
        );
        assert!(w < a && a < t, "F{n}: {w} {a} {t}");
    }
}

#[test]
fn depressed_from_fear_and_sadness() {
    // d_fear = 125.3 - 70.3 = 55.0, d_sad = 125.3 - 108.5 = 16.8
    // w_fear = 16.8 / 71.8 = 0.233983, w_sad = 55.0 / 71.8 = 0.766017
    // fear scaled by 4.2/4.9 = 0.857143, sadness by 4.2/3.8 = 1.105263
    let e = expression::expression("depressed", &Choice::centre(0)).unwrap();
    let Recipe::Blend { parts } = e.recipe.clone() else {
        panic!("depressed is a blend")
    };
    assert_eq!(
        (parts[0].0, parts[1].0),
        (Archetype::Fear, Archetype::Sadness)
    );
    assert!((parts[0].2 - 0.233983).abs() < 1e-6 && (parts[1].2 - 0.766017).abs() < 1e-6);
    // F31 in both, same direction (up): kept.
    //   fear: centre 104 * 0.857143 = 89.143, length 138 * 0.857143 = 118.286
    //   sad:  centre 85 * 1.105263 = 93.947, length 110 * 1.105263 = 121.579
    //   centre 0.233983*89.143 + 0.766017*93.947 = 92.823
    //   length 0.233983*118.286 + 0.766017*121.579 = 120.808 -> [32.42, 153.23]
    let (lo, hi) = range(&e, 31).unwrap();
    assert!(close(lo, 32.42) && close(hi, 153.23), "{lo} {hi}");
    // F21 in both, up: fear centre 81 * 0.857143 = 69.429, sad 153 * 1.105263
    //   = 169.105; centre 0.233983*69.429 + 0.766017*169.105 = 145.78
    // F3 only in fear: averaged with neutral, 291 * 0.857143 * 0.233983 = 58.36
    // F33 only in fear: 72 * 0.857143 * 0.233983 = 14.44
    let f = expression::apex_with("depressed", &Choice::centre(0)).unwrap();
    assert_eq!(f.get(31), Some(93));
    assert_eq!(f.get(21), Some(146));
    assert_eq!(f.get(3), Some(58));
    assert_eq!(f.get(33), Some(14));
    // F19: fear widens the eyes (-), sadness closes them (+): cancelled.
    assert_eq!(range(&e, 19), None);
    assert_eq!(f.get(19), None);
    assert_eq!(f.get(20), None);
}

#[test]
fn suspicious_from_anger_and_disgust() {
    // Wheel neighbours of 182.7: disgust (161.3) and anger (212.0).
    // d_dis = 21.4, d_ang = 29.3; w_dis = 29.3/50.7 = 0.577909, w_ang = 0.422091
    // disgust scaled by 4.4/5.0 = 0.88, anger by 4.4/4.2 = 1.047619
    let e = expression::expression("suspicious", &Choice::centre(0)).unwrap();
    let Recipe::Blend { parts } = e.recipe.clone() else {
        panic!("suspicious is a blend")
    };
    assert_eq!(
        (parts[0].0, parts[1].0),
        (Archetype::Disgust, Archetype::Anger)
    );
    assert!((parts[0].2 - 0.577909).abs() < 1e-6);
    // F33 in both, down: centre 0.422091*(-149*1.047619) + 0.577909*(-75*0.88)
    //   = -65.886 - 38.142 = -104.03; length 0.422091*83.810 + 0.577909*84.48
    //   = 84.197 -> [-146.13, -61.93]
    let (lo, hi) = range(&e, 33).unwrap();
    assert!(close(lo, -146.13) && close(hi, -61.93), "{lo} {hi}");
    let f = expression::apex_with("suspicious", &Choice::centre(0)).unwrap();
    assert_eq!(f.get(33), Some(-104));
    // F37 only in anger: 57 * 1.047619 * 0.422091 = 25.20 -> 25
    assert_eq!(f.get(37), Some(25));
    // F31 only in anger: -78 * 1.047619 * 0.422091 = -34.49 -> -34
    assert_eq!(f.get(31), Some(-34));
    // F19 only in disgust: 203 * 0.88 * 0.577909 = 103.24 -> 103
    assert_eq!(f.get(19), Some(103));
    // F4: anger presses the upper lip down (+), disgust raises it (-): cancelled.
    assert_eq!(f.get(4), None);
}

#[test]
fn a_point_between_two_archetypes_blends_them() {
    // The same point as suspicious, named by the user.
    let a = expression::apex_with("4.4@182.7", &Choice::centre(0)).unwrap();
    let b = expression::apex_with("suspicious", &Choice::centre(0)).unwrap();
    assert_eq!(a.values, b.values);
    // A point inside fear's sector is fear scaled: 6.3@72 is terrified's face.
    let c = expression::apex_with("6.3@72", &Choice::centre(0)).unwrap();
    let t = expression::apex_with("terrified", &Choice::centre(0)).unwrap();
    assert_eq!(c.values, t.values);
}

#[test]
fn the_three_anger_profiles_of_figure_1_differ() {
    let f: Vec<_> = (0..3)
        .map(|k| expression::apex_with(&format!("angry#{k}"), &Choice::centre(0)).unwrap())
        .collect();
    assert_ne!(f[0].values, f[1].values);
    assert_ne!(f[1].values, f[2].values);
    // All three lower the inner brows.
    for x in &f {
        assert!(x.get(31).unwrap() < 0);
    }
}

#[test]
fn the_seed_chooses_profile_and_value_deterministically() {
    let a = expression::apex("angry", 7).unwrap();
    assert_eq!(a, expression::apex("angry", 7).unwrap());
    let distinct: std::collections::BTreeSet<Vec<i32>> = (0..20)
        .map(|s| expression::apex("angry", s).unwrap().values.to_vec())
        .collect();
    assert!(distinct.len() > 5, "seeds vary the face");
}
