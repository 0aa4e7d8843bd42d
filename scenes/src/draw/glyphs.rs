//! A small embedded bitmap font, so pictures can carry labels without a font file.
//!
//! The font is a 5×9 monospace cell drawn for this project (capitals and digits 7 pixels
//! tall, lower case with descenders): every printable ASCII character (32–126) plus a few
//! characters labels often need (— – ° × ² → ↑ ↓). Anything else is drawn as `?`.
//!
//! Text is drawn into a [`tiny_skia::Pixmap`] at an integer scale (each font pixel becomes a
//! `scale × scale` square), in a straight-alpha RGBA colour blended over what is there, with an
//! optional halo (a one-font-pixel outline around the ink) or background box for legibility on
//! busy pictures. Drawing is clipped at the pixmap's borders: any position is safe, including
//! far outside the picture.
//!
//! ```
//! use spatialnav_scenes::draw::glyphs::{draw_text, text_size};
//! let mut pixmap = tiny_skia::Pixmap::new(100, 30).unwrap();
//! let (w, h) = text_size("kitchen", 2);
//! assert_eq!((w, h), (82, 18));
//! draw_text(&mut pixmap, "kitchen", 4, 4, 2, [0, 0, 0, 255], Some([255, 255, 255, 255]));
//! ```

use tiny_skia::{Pixmap, PremultipliedColorU8};

/// The width of a glyph's ink cell in font pixels.
pub const GLYPH_WIDTH: u32 = 5;
/// The height of a glyph's cell in font pixels: 7 above the baseline, 2 for descenders.
pub const GLYPH_HEIGHT: u32 = 9;
/// The rows above the baseline (the height of capitals and digits) in font pixels.
pub const CAP_HEIGHT: u32 = 7;
/// The horizontal distance from one character to the next, in font pixels.
pub const ADVANCE: u32 = GLYPH_WIDTH + 1;
/// The vertical distance from one line to the next, in font pixels.
pub const LINE_HEIGHT: u32 = GLYPH_HEIGHT + 1;

/// Where a point given to [`draw_text_anchored`] sits on the text's box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Anchor {
    /// The point is the box's top-left corner (as for [`draw_text`]).
    #[default]
    TopLeft,
    /// The middle of the top edge.
    Top,
    /// The top-right corner.
    TopRight,
    /// The middle of the left edge.
    Left,
    /// The centre.
    Center,
    /// The middle of the right edge.
    Right,
    /// The bottom-left corner.
    BottomLeft,
    /// The middle of the bottom edge.
    Bottom,
    /// The bottom-right corner.
    BottomRight,
}

impl Anchor {
    /// The top-left corner of a `w × h` box anchored at `(x, y)`.
    pub fn top_left(self, x: i32, y: i32, w: u32, h: u32) -> (i32, i32) {
        let (w, h) = (w as i32, h as i32);
        let dx = match self {
            Self::TopLeft | Self::Left | Self::BottomLeft => 0,
            Self::Top | Self::Center | Self::Bottom => w / 2,
            Self::TopRight | Self::Right | Self::BottomRight => w,
        };
        let dy = match self {
            Self::TopLeft | Self::Top | Self::TopRight => 0,
            Self::Left | Self::Center | Self::Right => h / 2,
            Self::BottomLeft | Self::Bottom | Self::BottomRight => h,
        };
        (x.saturating_sub(dx), y.saturating_sub(dy))
    }
}

/// How the area behind text is treated.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Backdrop {
    /// Nothing: only the ink is drawn.
    #[default]
    None,
    /// A one-font-pixel outline of this colour around the ink.
    Halo([u8; 4]),
    /// A filled box of this colour behind the text, `padding` screen pixels larger than the
    /// text on every side.
    Box {
        /// The box's colour.
        colour: [u8; 4],
        /// The margin around the text, in screen pixels.
        padding: u32,
    },
}

/// The bitmap of a character: [`GLYPH_HEIGHT`] rows, top first, each [`GLYPH_WIDTH`] bits with
/// the leftmost pixel in bit 4. Characters the font lacks get the bitmap of `?`.
pub fn glyph(c: char) -> &'static [u8; GLYPH_HEIGHT as usize] {
    if (' '..='~').contains(&c) {
        return &ASCII[c as usize - 32];
    }
    EXTRA
        .iter()
        .find(|(e, _)| *e == c)
        .map(|(_, g)| g)
        .unwrap_or(&ASCII[b'?' as usize - 32])
}

/// Whether the font has a glyph of its own for a character (rather than drawing `?`).
pub fn has_glyph(c: char) -> bool {
    (' '..='~').contains(&c) || EXTRA.iter().any(|(e, _)| *e == c)
}

/// The size in screen pixels `(width, height)` of the ink box of `text` drawn at `scale`
/// (a scale of 0 counts as 1). Lines are split at `\n`; the width is that of the longest line,
/// the height covers every line including the last one's descenders. The empty string
/// measures `(0, 0)`. A halo adds `scale` pixels on every side.
pub fn text_size(text: &str, scale: u32) -> (u32, u32) {
    if text.is_empty() {
        return (0, 0);
    }
    let scale = scale.max(1);
    let lines = text.split('\n').count() as u32;
    let longest = text
        .split('\n')
        .map(|l| l.chars().count() as u32)
        .max()
        .unwrap_or(0);
    let w = if longest == 0 {
        0
    } else {
        (longest.saturating_mul(ADVANCE) - 1).saturating_mul(scale)
    };
    let h = (lines.saturating_mul(LINE_HEIGHT) - 1).saturating_mul(scale);
    (w, h)
}

/// Draws `text` with the top-left corner of its ink box at `(x, y)` (screen pixels, y down)
/// at an integer `scale` (0 counts as 1), in `colour` (straight RGBA, blended over the
/// pixmap), with an optional halo of another colour one font pixel wide around the ink.
/// Lines are split at `\n`. Anything outside the pixmap is clipped.
pub fn draw_text(
    pixmap: &mut Pixmap,
    text: &str,
    x: i32,
    y: i32,
    scale: u32,
    colour: [u8; 4],
    halo: Option<[u8; 4]>,
) {
    let backdrop = halo.map_or(Backdrop::None, Backdrop::Halo);
    draw_text_styled(pixmap, text, x, y, scale, colour, backdrop);
}

/// Draws `text` with the point `(x, y)` at `anchor` on its ink box (for example
/// [`Anchor::Center`] to centre a label on a point), otherwise as [`draw_text_styled`].
/// Returns the top-left corner the text was drawn at.
#[allow(clippy::too_many_arguments)]
pub fn draw_text_anchored(
    pixmap: &mut Pixmap,
    text: &str,
    x: i32,
    y: i32,
    anchor: Anchor,
    scale: u32,
    colour: [u8; 4],
    backdrop: Backdrop,
) -> (i32, i32) {
    let (w, h) = text_size(text, scale);
    let (x0, y0) = anchor.top_left(x, y, w, h);
    draw_text_styled(pixmap, text, x0, y0, scale, colour, backdrop);
    (x0, y0)
}

/// The pixels `[x0, y0, x1, y1]` (exclusive of `x1`, `y1`, not clipped to any image) of the
/// [`Backdrop::Box`] with `padding` behind `text` drawn at `(x, y)` with `scale`.
pub fn backdrop_box(text: &str, x: i32, y: i32, scale: u32, padding: u32) -> [i64; 4] {
    let (w, h) = text_size(text, scale);
    let (x, y, p) = (i64::from(x), i64::from(y), i64::from(padding));
    [x - p, y - p, x + w as i64 + p, y + h as i64 + p]
}

/// Draws `text` as [`draw_text`] does, with any [`Backdrop`]: none, a halo or a box.
pub fn draw_text_styled(
    pixmap: &mut Pixmap,
    text: &str,
    x: i32,
    y: i32,
    scale: u32,
    colour: [u8; 4],
    backdrop: Backdrop,
) {
    if text.is_empty() {
        return;
    }
    let s = scale.max(1) as i64;
    let (x, y) = (x as i64, y as i64);
    match backdrop {
        Backdrop::None => {}
        Backdrop::Box {
            colour: box_colour,
            padding,
        } => {
            let [x0, y0, x1, y1] = backdrop_box(text, x as i32, y as i32, scale, padding);
            fill_block(pixmap, x0, y0, x1 - x0, y1 - y0, box_colour);
        }
        Backdrop::Halo(halo) => {
            // Font pixels next to ink (8-neighbourhood) that are not ink themselves.
            let ink = ink_grid(text);
            let (gw, gh) = (ink.width as i64, ink.height as i64);
            for gy in -1..=gh {
                for gx in -1..=gw {
                    if ink.get(gx, gy) {
                        continue;
                    }
                    let near = (-1..=1).any(|dy| (-1..=1).any(|dx| ink.get(gx + dx, gy + dy)));
                    if near {
                        fill_block(pixmap, x + gx * s, y + gy * s, s, s, halo);
                    }
                }
            }
        }
    }
    for_each_ink(text, |gx, gy| {
        fill_block(pixmap, x + gx * s, y + gy * s, s, s, colour);
    });
}

/// Calls `f(column, row)` for every ink font pixel of `text`, in font pixels from the
/// top-left of the text box.
fn for_each_ink(text: &str, mut f: impl FnMut(i64, i64)) {
    for (line_no, line) in text.split('\n').enumerate() {
        let top = line_no as i64 * LINE_HEIGHT as i64;
        for (col, c) in line.chars().enumerate() {
            let left = col as i64 * ADVANCE as i64;
            for (row, bits) in glyph(c).iter().enumerate() {
                for bit in 0..GLYPH_WIDTH {
                    if bits >> (GLYPH_WIDTH - 1 - bit) & 1 == 1 {
                        f(left + bit as i64, top + row as i64);
                    }
                }
            }
        }
    }
}

/// The ink of a text as a grid of font pixels.
struct InkGrid {
    width: usize,
    height: usize,
    cells: Vec<bool>,
}

impl InkGrid {
    fn get(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.cells[y as usize * self.width + x as usize]
    }
}

fn ink_grid(text: &str) -> InkGrid {
    let (w, h) = text_size(text, 1);
    let (width, height) = (w as usize, h as usize);
    let mut cells = vec![false; width * height];
    for_each_ink(text, |x, y| cells[y as usize * width + x as usize] = true);
    InkGrid {
        width,
        height,
        cells,
    }
}

/// Blends a straight-alpha colour over an axis-aligned block of pixels, clipped to the pixmap.
fn fill_block(pixmap: &mut Pixmap, x: i64, y: i64, w: i64, h: i64, colour: [u8; 4]) {
    let (pw, ph) = (pixmap.width() as i64, pixmap.height() as i64);
    let (x0, y0) = (x.max(0), y.max(0));
    let (x1, y1) = (x.saturating_add(w).min(pw), y.saturating_add(h).min(ph));
    if x0 >= x1 || y0 >= y1 || colour[3] == 0 {
        return;
    }
    let a = colour[3] as u32;
    let premul = |c: u8| ((c as u32 * a + 127) / 255) as u8;
    let (sr, sg, sb) = (premul(colour[0]), premul(colour[1]), premul(colour[2]));
    let pixels = pixmap.pixels_mut();
    for row in y0..y1 {
        let start = (row * pw) as usize;
        for p in &mut pixels[start + x0 as usize..start + x1 as usize] {
            *p = if a == 255 {
                PremultipliedColorU8::from_rgba(sr, sg, sb, 255).unwrap_or(*p)
            } else {
                let keep = 255 - a;
                let mix = |s: u8, d: u8| (s as u32 + (d as u32 * keep + 127) / 255).min(255) as u8;
                let out_a = mix(a as u8, p.alpha());
                PremultipliedColorU8::from_rgba(
                    mix(sr, p.red()).min(out_a),
                    mix(sg, p.green()).min(out_a),
                    mix(sb, p.blue()).min(out_a),
                    out_a,
                )
                .unwrap_or(*p)
            };
        }
    }
}

// The glyph tables. Each row is one line of pixels, leftmost pixel in the highest of the five
// bits; rows 0–6 reach from the cap line to the baseline, rows 7–8 hold descenders.

const ASCII: [[u8; 9]; 95] = [
    // 0x20 space
    [
        0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x21 !
    [
        0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100, 0b00000, 0b00000,
    ],
    // 0x22 "
    [
        0b01010, 0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x23 #
    [
        0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010, 0b00000, 0b00000,
    ],
    // 0x24 $
    [
        0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100, 0b00000, 0b00000,
    ],
    // 0x25 %
    [
        0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011, 0b00000, 0b00000,
    ],
    // 0x26 &
    [
        0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101, 0b00000, 0b00000,
    ],
    // 0x27 '
    [
        0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x28 (
    [
        0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010, 0b00000, 0b00000,
    ],
    // 0x29 )
    [
        0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000, 0b00000, 0b00000,
    ],
    // 0x2a *
    [
        0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000, 0b00000, 0b00000,
    ],
    // 0x2b +
    [
        0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000, 0b00000, 0b00000,
    ],
    // 0x2c ,
    [
        0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100, 0b00100, 0b01000,
    ],
    // 0x2d -
    [
        0b00000, 0b00000, 0b00000, 0b01110, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x2e .
    [
        0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100, 0b00000, 0b00000,
    ],
    // 0x2f /
    [
        0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x30 0
    [
        0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x31 1
    [
        0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000, 0b00000,
    ],
    // 0x32 2
    [
        0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111, 0b00000, 0b00000,
    ],
    // 0x33 3
    [
        0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x34 4
    [
        0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010, 0b00000, 0b00000,
    ],
    // 0x35 5
    [
        0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x36 6
    [
        0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x37 7
    [
        0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00000, 0b00000,
    ],
    // 0x38 8
    [
        0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x39 9
    [
        0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100, 0b00000, 0b00000,
    ],
    // 0x3a :
    [
        0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000, 0b00000, 0b00000,
    ],
    // 0x3b ;
    [
        0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00100, 0b01000, 0b00000,
    ],
    // 0x3c <
    [
        0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00000, 0b00000,
    ],
    // 0x3d =
    [
        0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x3e >
    [
        0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000, 0b00000, 0b00000,
    ],
    // 0x3f ?
    [
        0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100, 0b00000, 0b00000,
    ],
    // 0x40 @
    [
        0b01110, 0b10001, 0b00001, 0b01101, 0b10101, 0b10101, 0b01110, 0b00000, 0b00000,
    ],
    // 0x41 A
    [
        0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x42 B
    [
        0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110, 0b00000, 0b00000,
    ],
    // 0x43 C
    [
        0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x44 D
    [
        0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100, 0b00000, 0b00000,
    ],
    // 0x45 E
    [
        0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111, 0b00000, 0b00000,
    ],
    // 0x46 F
    [
        0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000, 0b00000, 0b00000,
    ],
    // 0x47 G
    [
        0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111, 0b00000, 0b00000,
    ],
    // 0x48 H
    [
        0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x49 I
    [
        0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000, 0b00000,
    ],
    // 0x4a J
    [
        0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100, 0b00000, 0b00000,
    ],
    // 0x4b K
    [
        0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001, 0b00000, 0b00000,
    ],
    // 0x4c L
    [
        0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111, 0b00000, 0b00000,
    ],
    // 0x4d M
    [
        0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x4e N
    [
        0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x4f O
    [
        0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x50 P
    [
        0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000, 0b00000, 0b00000,
    ],
    // 0x51 Q
    [
        0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101, 0b00000, 0b00000,
    ],
    // 0x52 R
    [
        0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001, 0b00000, 0b00000,
    ],
    // 0x53 S
    [
        0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110, 0b00000, 0b00000,
    ],
    // 0x54 T
    [
        0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00000,
    ],
    // 0x55 U
    [
        0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x56 V
    [
        0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00000, 0b00000,
    ],
    // 0x57 W
    [
        0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010, 0b00000, 0b00000,
    ],
    // 0x58 X
    [
        0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x59 Y
    [
        0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00000,
    ],
    // 0x5a Z
    [
        0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111, 0b00000, 0b00000,
    ],
    // 0x5b [
    [
        0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110, 0b00000, 0b00000,
    ],
    // 0x5c \
    [
        0b00000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00000, 0b00000, 0b00000,
    ],
    // 0x5d ]
    [
        0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110, 0b00000, 0b00000,
    ],
    // 0x5e ^
    [
        0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x5f _
    [
        0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111, 0b00000,
    ],
    // 0x60 `
    [
        0b01000, 0b00100, 0b00010, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
    // 0x61 a
    [
        0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111, 0b00000, 0b00000,
    ],
    // 0x62 b
    [
        0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110, 0b00000, 0b00000,
    ],
    // 0x63 c
    [
        0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x64 d
    [
        0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111, 0b00000, 0b00000,
    ],
    // 0x65 e
    [
        0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110, 0b00000, 0b00000,
    ],
    // 0x66 f
    [
        0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000, 0b00000, 0b00000,
    ],
    // 0x67 g
    [
        0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b10011, 0b01101, 0b00001, 0b01110,
    ],
    // 0x68 h
    [
        0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x69 i
    [
        0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000, 0b00000,
    ],
    // 0x6a j
    [
        0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100,
    ],
    // 0x6b k
    [
        0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b00000, 0b00000,
    ],
    // 0x6c l
    [
        0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000, 0b00000,
    ],
    // 0x6d m
    [
        0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10101, 0b10101, 0b00000, 0b00000,
    ],
    // 0x6e n
    [
        0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001, 0b00000, 0b00000,
    ],
    // 0x6f o
    [
        0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000, 0b00000,
    ],
    // 0x70 p
    [
        0b00000, 0b00000, 0b11110, 0b10001, 0b10001, 0b11001, 0b10110, 0b10000, 0b10000,
    ],
    // 0x71 q
    [
        0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b10011, 0b01101, 0b00001, 0b00001,
    ],
    // 0x72 r
    [
        0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000, 0b00000, 0b00000,
    ],
    // 0x73 s
    [
        0b00000, 0b00000, 0b01111, 0b10000, 0b01110, 0b00001, 0b11110, 0b00000, 0b00000,
    ],
    // 0x74 t
    [
        0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110, 0b00000, 0b00000,
    ],
    // 0x75 u
    [
        0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101, 0b00000, 0b00000,
    ],
    // 0x76 v
    [
        0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00000, 0b00000,
    ],
    // 0x77 w
    [
        0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010, 0b00000, 0b00000,
    ],
    // 0x78 x
    [
        0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b00000, 0b00000,
    ],
    // 0x79 y
    [
        0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101, 0b00001, 0b01110,
    ],
    // 0x7a z
    [
        0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111, 0b00000, 0b00000,
    ],
    // 0x7b {
    [
        0b00010, 0b00100, 0b00100, 0b01000, 0b00100, 0b00100, 0b00010, 0b00000, 0b00000,
    ],
    // 0x7c |
    [
        0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00000,
    ],
    // 0x7d }
    [
        0b01000, 0b00100, 0b00100, 0b00010, 0b00100, 0b00100, 0b01000, 0b00000, 0b00000,
    ],
    // 0x7e ~
    [
        0b00000, 0b00000, 0b01000, 0b10101, 0b00010, 0b00000, 0b00000, 0b00000, 0b00000,
    ],
];

const EXTRA: [(char, [u8; 9]); 8] = [
    // U+2014 em dash
    (
        '\u{2014}',
        [
            0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
        ],
    ),
    // U+2013 en dash
    (
        '\u{2013}',
        [
            0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
        ],
    ),
    // U+00B0 degree sign
    (
        '\u{00b0}',
        [
            0b01100, 0b10010, 0b10010, 0b01100, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
        ],
    ),
    // U+00D7 multiplication sign
    (
        '\u{00d7}',
        [
            0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000,
        ],
    ),
    // U+00B2 superscript two
    (
        '\u{00b2}',
        [
            0b01100, 0b00010, 0b00100, 0b01110, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
        ],
    ),
    // U+2192 rightwards arrow
    (
        '\u{2192}',
        [
            0b00000, 0b00100, 0b00010, 0b11111, 0b00010, 0b00100, 0b00000, 0b00000, 0b00000,
        ],
    ),
    // U+2191 upwards arrow
    (
        '\u{2191}',
        [
            0b00100, 0b01110, 0b10101, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00000,
        ],
    ),
    // U+2193 downwards arrow
    (
        '\u{2193}',
        [
            0b00100, 0b00100, 0b00100, 0b00100, 0b10101, 0b01110, 0b00100, 0b00000, 0b00000,
        ],
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn ink_count(p: &Pixmap, colour: [u8; 3]) -> usize {
        p.pixels()
            .iter()
            .filter(|c| c.alpha() == 255 && [c.red(), c.green(), c.blue()] == colour)
            .count()
    }

    #[test]
    fn every_printable_ascii_character_has_its_own_glyph() {
        for c in ' '..='~' {
            assert!(has_glyph(c), "{c:?}");
            let g = glyph(c);
            assert!(g.iter().all(|r| *r < 1 << GLYPH_WIDTH), "{c:?}");
            if c != ' ' {
                assert!(g.iter().any(|r| *r != 0), "{c:?} has no ink");
            }
        }
        // No two printable characters share a bitmap.
        for a in ' '..='~' {
            for b in ' '..='~' {
                if a < b {
                    assert_ne!(glyph(a), glyph(b), "{a:?} and {b:?}");
                }
            }
        }
        assert!(has_glyph('—'));
        assert!(!has_glyph('é'));
        assert_eq!(glyph('é'), glyph('?'));
        assert_eq!(glyph('\u{7}'), glyph('?'));
    }

    #[test]
    fn sizes() {
        assert_eq!(text_size("", 3), (0, 0));
        assert_eq!(text_size("a", 1), (5, 9));
        assert_eq!(text_size("ab", 1), (11, 9));
        assert_eq!(text_size("ab", 2), (22, 18));
        assert_eq!(text_size("ab\nc", 1), (11, 19));
        assert_eq!(text_size("x", 0), text_size("x", 1));
    }

    #[test]
    fn draws_ink_with_a_halo() {
        let mut p = Pixmap::new(40, 20).unwrap();
        draw_text(
            &mut p,
            "H",
            2,
            2,
            2,
            [255, 0, 0, 255],
            Some([0, 0, 255, 255]),
        );
        // 'H' has 17 ink pixels; at scale 2 each is 4 screen pixels.
        assert_eq!(ink_count(&p, [255, 0, 0]), 17 * 4);
        assert!(ink_count(&p, [0, 0, 255]) > 0);
        // Top-left of the H is ink; the pixel left of it is halo.
        let at = |x: u32, y: u32| {
            let c = p.pixel(x, y).unwrap();
            [c.red(), c.green(), c.blue(), c.alpha()]
        };
        assert_eq!(at(2, 2), [255, 0, 0, 255]);
        assert_eq!(at(1, 2), [0, 0, 255, 255]);
        assert_eq!(at(39, 19), [0, 0, 0, 0]);
    }

    #[test]
    fn boxes_and_anchors() {
        let mut p = Pixmap::new(60, 30).unwrap();
        let (x, y) = draw_text_anchored(
            &mut p,
            "ok",
            30,
            15,
            Anchor::Center,
            1,
            [0, 0, 0, 255],
            Backdrop::Box {
                colour: [255, 255, 255, 255],
                padding: 2,
            },
        );
        assert_eq!((x, y), (30 - 5, 15 - 4));
        let c = p.pixel((x - 2) as u32, (y - 2) as u32).unwrap();
        assert_eq!((c.red(), c.alpha()), (255, 255));
        assert_eq!(p.pixel((x - 3) as u32, y as u32).unwrap().alpha(), 0);
    }

    #[test]
    fn translucent_colour_blends() {
        let mut p = Pixmap::new(10, 10).unwrap();
        p.fill(tiny_skia::Color::WHITE);
        draw_text(&mut p, "#", 0, 0, 1, [0, 0, 0, 128], None);
        let c = p.pixel(1, 0).unwrap();
        assert_eq!(c.alpha(), 255);
        assert!((120..=135).contains(&c.red()), "{c:?}");
    }

    #[test]
    fn clips_at_every_border_without_panicking() {
        let mut p = Pixmap::new(16, 12).unwrap();
        let text = "Clip me—é\nsecond line ~";
        for &(x, y) in &[
            (-5, -5),
            (10, 8),
            (-100, 3),
            (3, -100),
            (15, 11),
            (16, 12),
            (i32::MIN, i32::MIN),
            (i32::MAX, i32::MAX),
            (i32::MAX - 3, 0),
        ] {
            for scale in [0, 1, 3, 50] {
                draw_text(
                    &mut p,
                    text,
                    x,
                    y,
                    scale,
                    [9, 9, 9, 255],
                    Some([250, 250, 250, 255]),
                );
                draw_text_anchored(
                    &mut p,
                    text,
                    x,
                    y,
                    Anchor::BottomRight,
                    scale,
                    [9, 9, 9, 255],
                    Backdrop::Box {
                        colour: [1, 2, 3, 255],
                        padding: u32::MAX,
                    },
                );
            }
        }
        // Text starting left of the picture still shows its right part.
        let mut q = Pixmap::new(20, 10).unwrap();
        draw_text(&mut q, "IIII", -12, 0, 1, [9, 9, 9, 255], None);
        assert!(ink_count(&q, [9, 9, 9]) > 0);
    }
}
