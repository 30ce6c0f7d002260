//! The 8-bit CIELAB conversion against `palette`'s (f64, D65).

use palette::{IntoColor, Lab, Srgb, white_point::D65};
use ravs_tests::Rng;
use vision::colour::{CHROMA_OFFSET, LIGHTNESS_SCALE, lab};

fn reference(rgb: [u8; 3]) -> [f64; 3] {
    let [r, g, b] = rgb.map(|v| v as f64 / 255.0);
    let c: Lab<D65, f64> = Srgb::new(r, g, b).into_linear().into_color();
    [c.l * LIGHTNESS_SCALE as f64, c.a + CHROMA_OFFSET as f64, c.b + CHROMA_OFFSET as f64]
}

#[test]
fn lab_is_the_rounded_reference() {
    let mut rng = Rng(11);
    let mut colours: Vec<[u8; 3]> = (0..=255).map(|v| [v; 3]).collect();
    colours.extend((0..8).map(|i| [0, 1, 2].map(|c| if i >> c & 1 == 1 { 255 } else { 0 })));
    colours.extend((0..200_000).map(|_| [0; 3].map(|_| rng.below(256) as u8)));
    let (mut off, total) = (0, 3 * colours.len());
    for rgb in colours {
        let (got, want) = (lab(rgb), reference(rgb));
        for c in 0..3 {
            let d = (got[c] as f64 - want[c]).abs();
            // Within half a level is exact rounding; a value this near a half may round either way.
            assert!(d <= 0.5 + 1e-3, "lab({rgb:?})[{c}] = {}, reference {:.4}", got[c], want[c]);
            off += (d > 0.5) as usize;
        }
    }
    assert!(off * 1000 <= total, "{off} of {total} values rounded the other way");
}

#[test]
fn greys_have_no_chroma_and_lightness_spans_the_byte() {
    let l: Vec<u8> = (0..=255).map(|v| lab([v; 3])[0]).collect();
    for v in 0..=255 {
        assert_eq!(lab([v; 3])[1..], [128, 128], "grey {v}");
    }
    assert_eq!((l[0], l[255]), (0, 255));
    assert!(l.windows(2).all(|p| p[0] <= p[1]), "lightness rises with grey");
}
