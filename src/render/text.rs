//! Text in the picture: the public-domain 8×8 bitmap font of `font8x8`, scaled by whole pixels.

use super::Image;
use font8x8::UnicodeFonts;

/// Draws `s` with its top-left corner at `(x, y)`, each font pixel `scale × scale` pixels.
pub fn draw(image: &mut Image, s: &str, x: i64, y: i64, scale: u32, color: [u8; 3]) {
    let scale = scale.max(1) as i64;
    for (n, ch) in s.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS.get(ch).unwrap_or([0; 8]);
        let gx = x + n as i64 * 8 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits >> col & 1 == 1 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            image.put(gx + col * scale + dx, y + row as i64 * scale + dy, color);
                        }
                    }
                }
            }
        }
    }
}
