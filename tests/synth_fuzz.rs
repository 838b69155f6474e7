//! User input never panics: garbled APML, FML and timing files give an error
//! or a result, nothing else.

use animatron::synth::{self, Options, Timing};
use proptest::prelude::*;

const GREETING: &str = include_str!("../examples/greeting.xml");
const FML: &str = include_str!("../examples/welcome-fml.xml");

fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("<APML>".to_string()),
        Just("</APML>".to_string()),
        Just("<fml-apml><bml><speech id=\"s1\">".to_string()),
        Just("</speech></bml><fml>".to_string()),
        Just("</fml></fml-apml>".to_string()),
        Just("<tm id=\"tm1\"/>".to_string()),
        "<(affect|emphasis|performative|boundary|emotion|theme|rheme|certainty) (type|start|end|level|intensity|importance)=\"[a-z0-9.:+#@-]{0,8}\"/?>",
        "</(affect|emphasis|performative|theme|rheme|certainty)>",
        "[a-zA-Z ,.?!]{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_markup_never_panics(parts in proptest::collection::vec(fragment(), 0..16), seed in 0u64..4) {
        let text: String = parts.concat();
        let opts = Options { seed, ..Options::default() };
        let _ = synth::synthesize_apml(&text, "fuzz.xml", &opts);
    }

    #[test]
    fn cut_examples_never_panic(a in 0usize..1500, len in 0usize..80, which in 0usize..2) {
        let src = if which == 0 { GREETING } else { FML };
        let a = a.min(src.len());
        let b = (a + len).min(src.len());
        if src.is_char_boundary(a) && src.is_char_boundary(b) {
            let text = format!("{}{}", &src[..a], &src[b..]);
            let _ = synth::synthesize_apml(&text, "cut.xml", &Options::default());
        }
    }

    #[test]
    fn random_timing_files_never_panic(lines in proptest::collection::vec("(word|ph|x) [0-9.e+-]{0,6} [0-9.e+-]{0,6} [a-z]{0,4}", 0..8)) {
        let _ = Timing::parse(&lines.join("\n"), "t.timing");
    }
}

#[test]
fn absurd_times_are_errors_not_a_huge_allocation() {
    let text = r#"<fml-apml><bml><speech id="s1"><tm id="tm1"/>hi<tm id="tm2"/></speech></bml>
<fml><emotion type="joy" start="s1:tm1" end="1e300"/></fml></fml-apml>"#;
    let e = synth::synthesize_apml(text, "big.xml", &Options::default()).unwrap_err();
    assert!(e.to_string().contains("within 0 to 86400"), "{e}");
    let e = synth::synthesize_apml(
        &text.replace("1e300", "s1:tm2+inf"),
        "big.xml",
        &Options::default(),
    );
    assert!(e.is_err());
    let deep = format!(
        "<APML>{}x{}</APML>",
        "<theme>".repeat(500),
        "</theme>".repeat(500)
    );
    assert!(synth::synthesize_apml(&deep, "deep.xml", &Options::default()).is_err());
    assert!(Timing::parse("word 0 1e12 hi", "t").is_err());
}
