//! The drawing kit under every picture: an RGB canvas with clipped primitives (pixels,
//! rectangles, frames, rings), colours as `[f32; 3]` with linear interpolation and
//! piecewise-linear ramps, a 5 × 7 bitmap font with its text measure, and PNG encoding.
//! The terrain preview, the tile sheets and the evaluation's heatmap all draw with it, so
//! they share one font and one look.

use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder, Rgb, RgbImage};

/// Text colour.
pub(crate) const INK: Colour = [34.0, 34.0, 38.0];

/// A colour: red, green, blue in 0..=255 (rounded and saturated when drawn).
pub(crate) type Colour = [f32; 3];

/// A colour ramp over t ∈ [0, 1].
pub(crate) type RampFn<'a> = &'a dyn Fn(f32) -> Colour;

/// `a` blended toward `b` by `s` (0 gives `a`, 1 gives `b`).
pub(crate) fn lerp(a: Colour, b: Colour, s: f32) -> Colour {
    [
        a[0] + (b[0] - a[0]) * s,
        a[1] + (b[1] - a[1]) * s,
        a[2] + (b[2] - a[2]) * s,
    ]
}

/// `c` with every channel multiplied by `f`.
pub(crate) fn scaled(c: Colour, f: f32) -> Colour {
    [c[0] * f, c[1] * f, c[2] * f]
}

/// `c` as 8-bit RGB.
pub(crate) fn to_rgb(c: Colour) -> [u8; 3] {
    // `as u8` saturates (and maps NaN to 0), so no value can panic here; + 0.5 rounds
    [(c[0] + 0.5) as u8, (c[1] + 0.5) as u8, (c[2] + 0.5) as u8]
}

/// Piecewise-linear colour ramp through `stops` (positions ascending in [0, 1]).
pub(crate) fn ramp(stops: &[(f32, Colour)], t: f32) -> Colour {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if t <= t1 {
            return lerp(c0, c1, ((t - t0) / (t1 - t0)).clamp(0.0, 1.0));
        }
    }
    stops[stops.len() - 1].1
}

// ---------------------------------------------------------------------------------------------
// Drawing primitives (all clipped to the image)

/// Sets pixel `(x, y)` to `c` if it lies in the image.
pub(crate) fn put(img: &mut RgbImage, x: i64, y: i64, c: Colour) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, Rgb(to_rgb(c)));
    }
}

/// Fills the rectangle `[x, x + w) × [y, y + h)` with `c`.
pub(crate) fn fill_rect(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, c: Colour) {
    let (x0, y0) = (x.max(0), y.max(0));
    let (x1, y1) = (
        (x + w).min(img.width() as i64),
        (y + h).min(img.height() as i64),
    );
    let px = Rgb(to_rgb(c));
    for yy in y0..y1 {
        for xx in x0..x1 {
            img.put_pixel(xx as u32, yy as u32, px);
        }
    }
}

/// Outline of the rectangle `[x, x + w) × [y, y + h)`, `t` pixels thick, drawn inside it.
pub(crate) fn frame(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, t: i64, c: Colour) {
    fill_rect(img, x, y, w, t, c);
    fill_rect(img, x, y + h - t, w, t, c);
    fill_rect(img, x, y, t, h, c);
    fill_rect(img, x + w - t, y, t, h, c);
}

/// Pixels whose centre lies within `r_out` of the centre of pixel `(cx, cy)` but not within
/// `r_in`.
pub(crate) fn ring(img: &mut RgbImage, cx: i64, cy: i64, r_in: f32, r_out: f32, c: Colour) {
    let r = r_out.ceil() as i64;
    for dy in -r..=r {
        for dx in -r..=r {
            let d = ((dx * dx + dy * dy) as f32).sqrt();
            if d <= r_out && d > r_in {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Text: a 5 × 7 bitmap font

/// The glyph of `c`: 5 columns, 7 rows above the baseline and 2 for descenders, one byte per
/// row (bit 4 = leftmost column). Upper case is drawn as lower case; characters without a
/// glyph are drawn as `?`.
pub(crate) fn glyph(c: char) -> [u8; 9] {
    match c.to_ascii_lowercase() {
        ' ' => [0; 9],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E, 0x00, 0x00],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F, 0x00, 0x00],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E, 0x00, 0x00],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02, 0x00, 0x00],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E, 0x00, 0x00],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E, 0x00, 0x00],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08, 0x00, 0x00],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E, 0x00, 0x00],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C, 0x00, 0x00],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C, 0x00, 0x00],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C, 0x04, 0x08],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00, 0x00, 0x00],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F, 0x00, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02, 0x00, 0x00],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08, 0x00, 0x00],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00, 0x00, 0x00],
        '<' => [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02, 0x00, 0x00],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08, 0x00, 0x00],
        'a' => [0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F, 0x00, 0x00],
        'b' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E, 0x00, 0x00],
        'c' => [0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E, 0x00, 0x00],
        'd' => [0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F, 0x00, 0x00],
        'e' => [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E, 0x00, 0x00],
        'f' => [0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08, 0x00, 0x00],
        'g' => [0x00, 0x00, 0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E],
        'h' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00],
        'i' => [0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00],
        'j' => [0x02, 0x00, 0x06, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'k' => [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12, 0x00, 0x00],
        'l' => [0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00],
        'm' => [0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11, 0x00, 0x00],
        'n' => [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00],
        'o' => [0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E, 0x00, 0x00],
        'p' => [0x00, 0x00, 0x1E, 0x11, 0x11, 0x11, 0x1E, 0x10, 0x10],
        'q' => [0x00, 0x00, 0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x01],
        'r' => [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10, 0x00, 0x00],
        's' => [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E, 0x00, 0x00],
        't' => [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06, 0x00, 0x00],
        'u' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D, 0x00, 0x00],
        'v' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04, 0x00, 0x00],
        'w' => [0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A, 0x00, 0x00],
        'x' => [0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x00, 0x00],
        'y' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E],
        'z' => [0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F, 0x00, 0x00],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04, 0x00, 0x00],
    }
}

/// Width of `s` drawn at `scale`, pixels (glyphs 5 wide with 1 column between them).
pub(crate) fn text_width(s: &str, scale: u32) -> u32 {
    let n = s.chars().count() as u32;
    (n * 6 * scale).saturating_sub(scale)
}

/// Draws `s` with its top-left corner at `(x, y)`; glyphs are 7 · `scale` pixels tall above
/// the baseline, descenders reach 2 · `scale` below it.
pub(crate) fn draw_text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: u32, c: Colour) {
    let sc = scale as i64;
    for (k, ch) in s.chars().enumerate() {
        let gx = x + k as i64 * 6 * sc;
        for (row, bits) in glyph(ch).iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0 {
                    fill_rect(img, gx + col * sc, y + row as i64 * sc, sc, sc, c);
                }
            }
        }
    }
}

/// A length or height for a label: at most two decimals, trailing zeros dropped.
pub(crate) fn fmt_num(x: f32) -> String {
    let s = format!("{x:.2}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// Encodes `image` as PNG into `w`.
pub fn write_png(w: &mut dyn std::io::Write, image: &RgbImage) -> std::io::Result<()> {
    PngEncoder::new(w)
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            ExtendedColorType::Rgb8,
        )
        .map_err(std::io::Error::other)
}
