//! Colours: a categorical palette for integer properties, viridis for floats.

/// Grey for "no label" (-1 and any negative id).
pub const NO_LABEL: [u8; 3] = [150, 150, 150];

/// A categorical colour for integer id `id`: hues stepped by the golden ratio, so consecutive ids
/// land far apart on the colour wheel, with saturation and value alternating so that ids whose
/// hues happen to be close still differ in lightness. Negative ids are grey.
pub fn categorical(id: i64) -> [u8; 3] {
    if id < 0 {
        return NO_LABEL;
    }
    let h = (id as f64 * 0.618_033_988_749_895 + 0.11).fract();
    let s = if id % 2 == 0 { 0.80 } else { 0.60 };
    let v = if (id / 2) % 2 == 0 { 0.95 } else { 0.78 };
    hsv(h, s, v)
}

fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    let (r, g, b) = match i as i64 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// Viridis at `t` ∈ [0, 1] (clamped), by the 6th-degree polynomial fit of the matplotlib map
/// (max error well below one 8-bit step).
pub fn viridis(t: f32) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0) as f64
    } else {
        0.0
    };
    const C: [[f64; 3]; 7] = [
        [
            0.277_727_327_223_417_7,
            0.005_407_344_544_966_578,
            0.334_099_805_335_306_1,
        ],
        [
            0.105_093_043_108_577_4,
            1.404_613_529_898_575,
            1.384_590_162_594_685,
        ],
        [
            -0.330_861_828_725_556_3,
            0.214_847_559_468_213,
            0.095_095_163_028_236_59,
        ],
        [
            -4.634_230_498_983_486,
            -5.799_100_973_351_585,
            -19.332_440_956_279_87,
        ],
        [
            6.228_269_936_347_081,
            14.179_933_366_805_09,
            56.690_552_600_681_05,
        ],
        [
            4.776_384_997_670_288,
            -13.745_145_377_746_01,
            -65.353_032_633_372_34,
        ],
        [
            -5.435_455_855_934_631,
            4.645_852_612_178_535,
            26.312_435_249_583_2,
        ],
    ];
    let mut out = [0u8; 3];
    for (ch, o) in out.iter_mut().enumerate() {
        let mut v = C[6][ch];
        for k in (0..6).rev() {
            v = C[k][ch] + t * v;
        }
        *o = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    }
    out
}

/// Euclidean distance between two colours in 8-bit RGB.
pub fn distance(a: [u8; 3], b: [u8; 3]) -> f32 {
    let d = |i: usize| a[i] as f32 - b[i] as f32;
    (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbouring_ids_differ_clearly() {
        for id in 0..200 {
            let d = distance(categorical(id), categorical(id + 1));
            assert!(d > 60.0, "ids {id} and {} too close: {d}", id + 1);
            assert!(
                distance(categorical(id), NO_LABEL) > 30.0,
                "id {id} looks unlabelled"
            );
        }
        assert_eq!(categorical(-1), NO_LABEL);
    }

    #[test]
    fn viridis_endpoints() {
        assert_eq!(viridis(0.0), [71, 1, 85]);
        let end = viridis(1.0);
        assert!(end[0] > 240 && end[1] > 220 && end[2] < 50, "{end:?}");
        assert_eq!(viridis(f32::NAN), viridis(0.0));
    }
}
