//! A small indexed-colour canvas for the clips: filled polygons (even-odd scanline), thick
//! lines, discs and rectangles, on a fixed palette (so a frame is already a GIF frame and
//! the bytes do not depend on a colour quantiser).

/// The palette's colours, by index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Ink {
    Background,
    Road,
    Trail,
    Ego,
    EgoDark,
    Vehicle,
    VehicleDark,
    Walker,
    Static,
    Red,
    Amber,
    Green,
    StripBackground,
    Grid,
    Speed,
    Accel,
    Faint,
    Cursor,
}

/// RGB of each [`Ink`], in its order.
pub const PALETTE: [[u8; 3]; 18] = [
    [244, 244, 240], // background
    [206, 208, 212], // road
    [147, 197, 253], // trail
    [37, 99, 235],   // ego
    [23, 37, 84],    // ego outline
    [120, 120, 128], // vehicle
    [55, 55, 60],    // vehicle outline
    [217, 119, 6],   // walker
    [90, 90, 90],    // static
    [220, 38, 38],   // red
    [245, 158, 11],  // amber
    [22, 163, 74],   // green
    [255, 255, 255], // strip background
    [209, 213, 219], // grid
    [37, 99, 235],   // speed
    [22, 163, 74],   // acceleration
    [203, 213, 225], // faint (the whole drive's curve)
    [17, 24, 39],    // cursor
];

/// Where the 6×6×6 colour cube the camera images are drawn in starts in the palette.
pub const CUBE: u8 = PALETTE.len() as u8;

/// The cube's level of a channel value, 0–5.
fn level(v: u8) -> u8 {
    ((u16::from(v) * 5 + 127) / 255) as u8
}

/// The palette index of the cube colour nearest `rgb` channel by channel.
pub fn cube_index(rgb: [u8; 3]) -> u8 {
    CUBE + level(rgb[0]) * 36 + level(rgb[1]) * 6 + level(rgb[2])
}

/// The palette as GIF wants it: the inks, then the colour cube (18 + 216 colours), padded
/// to 256 entries.
pub fn gif_palette() -> Vec<u8> {
    let mut p: Vec<u8> = PALETTE.iter().flatten().copied().collect();
    for k in 0..216u32 {
        p.extend([k / 36, k / 6 % 6, k % 6].map(|l| (l * 51) as u8));
    }
    p.resize(256 * 3, 0);
    p
}

#[derive(Debug, Clone)]
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

impl Canvas {
    pub fn new(width: usize, height: usize, ink: Ink) -> Self {
        Canvas { width, height, pixels: vec![ink as u8; width * height] }
    }

    pub fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, ink: Ink) {
        let cx = |x: f64| (x.round().max(0.0) as usize).min(self.width);
        let cy = |y: f64| (y.round().max(0.0) as usize).min(self.height);
        let (xa, xb, ya, yb) = (cx(x0.min(x1)), cx(x0.max(x1)), cy(y0.min(y1)), cy(y0.max(y1)));
        for y in ya..yb {
            self.pixels[y * self.width + xa..y * self.width + xb].fill(ink as u8);
        }
    }

    /// Fills the polygon `pts` (pixel coordinates, pixel centres at +0.5), even-odd rule.
    pub fn fill_polygon(&mut self, pts: &[[f64; 2]], ink: Ink) {
        if pts.len() < 3 {
            return;
        }
        let (lo, hi) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
        if !(lo.is_finite() && hi.is_finite()) || hi < 0.0 || lo > self.height as f64 {
            return;
        }
        let (y0, y1) = ((lo - 0.5).ceil().max(0.0) as usize, ((hi - 0.5).floor().min(self.height as f64 - 1.0)).max(-1.0) as i64);
        let mut xs = Vec::with_capacity(8);
        for y in y0 as i64..=y1 {
            let yc = y as f64 + 0.5;
            xs.clear();
            for k in 0..pts.len() {
                let (a, b) = (pts[k], pts[(k + 1) % pts.len()]);
                if (a[1] <= yc) != (b[1] <= yc) {
                    xs.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let xa = (pair[0] - 0.5).ceil().max(0.0) as usize;
                let xb = ((pair[1] - 0.5).floor() + 1.0).clamp(0.0, self.width as f64) as usize;
                if xa < xb {
                    let row = y as usize * self.width;
                    self.pixels[row + xa..row + xb].fill(ink as u8);
                }
            }
        }
    }

    /// A line `width` px thick from `a` to `b`, with square ends.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, ink: Ink) {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let h = width.max(1.0) / 2.0;
        let (nx, ny) = if len > 1e-9 { (-dy / len * h, dx / len * h) } else { (0.0, h) };
        let (ex, ey) = if len > 1e-9 { (dx / len * h * 0.5, dy / len * h * 0.5) } else { (h, 0.0) };
        let quad =
            [[a[0] + nx - ex, a[1] + ny - ey], [b[0] + nx + ex, b[1] + ny + ey], [b[0] - nx + ex, b[1] - ny + ey], [a[0] - nx - ex, a[1] - ny - ey]];
        self.fill_polygon(&quad, ink);
    }

    pub fn disc(&mut self, c: [f64; 2], r: f64, ink: Ink) {
        let pts: Vec<[f64; 2]> = (0..16).map(|k| k as f64 * std::f64::consts::TAU / 16.0).map(|t| [c[0] + r * t.cos(), c[1] + r * t.sin()]).collect();
        self.fill_polygon(&pts, ink);
    }

    /// The canvas as RGB bytes.
    pub fn rgb(&self) -> Vec<u8> {
        let palette = gif_palette();
        self.pixels.iter().flat_map(|&i| [palette[3 * i as usize], palette[3 * i as usize + 1], palette[3 * i as usize + 2]]).collect()
    }

    /// Draws the RGB image `rgb` (`w`×`h`) at (`x0`, `y0`) in the colour cube.
    pub fn image(&mut self, rgb: &[u8], w: usize, h: usize, x0: usize, y0: usize) {
        for y in 0..h.min(self.height.saturating_sub(y0)) {
            for x in 0..w.min(self.width.saturating_sub(x0)) {
                let p = (y * w + x) * 3;
                self.pixels[(y0 + y) * self.width + x0 + x] = cube_index([rgb[p], rgb[p + 1], rgb[p + 2]]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(c: &Canvas, ink: Ink) -> usize {
        c.pixels.iter().filter(|&&p| p == ink as u8).count()
    }

    #[test]
    fn a_square_fills_its_area_and_a_triangle_half_of_it() {
        let mut c = Canvas::new(20, 20, Ink::Background);
        c.fill_polygon(&[[2.0, 3.0], [12.0, 3.0], [12.0, 13.0], [2.0, 13.0]], Ink::Ego);
        assert_eq!(count(&c, Ink::Ego), 100);
        let mut t = Canvas::new(20, 20, Ink::Background);
        t.fill_polygon(&[[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]], Ink::Red);
        let n = count(&t, Ink::Red) as f64;
        assert!((n - 200.0).abs() <= 20.0, "{n}");
        // Outside the canvas nothing is drawn and nothing panics.
        t.fill_polygon(&[[-50.0, -50.0], [-40.0, -50.0], [-40.0, -40.0]], Ink::Green);
        t.line([-100.0, 5.0], [300.0, 5.0], 3.0, Ink::Green);
        assert_eq!(count(&t, Ink::Green), 20 * 3);
    }

    #[test]
    fn a_disc_is_round_and_rgb_follows_the_palette() {
        let mut c = Canvas::new(40, 40, Ink::Background);
        c.disc([20.0, 20.0], 10.0, Ink::Amber);
        let n = count(&c, Ink::Amber) as f64;
        assert!((n - std::f64::consts::PI * 100.0).abs() < 0.05 * std::f64::consts::PI * 100.0, "{n}");
        assert_eq!(&c.rgb()[..3], &PALETTE[0]);
        assert_eq!(gif_palette().len(), 768);
        // The cube: black, white and pure red land on their own colours.
        let p = gif_palette();
        for (rgb, want) in
            [([0, 0, 0], [0, 0, 0]), ([255, 255, 255], [255, 255, 255]), ([250, 3, 10], [255, 0, 0]), ([120, 130, 140], [102, 153, 153])]
        {
            let i = cube_index(rgb) as usize;
            assert_eq!([p[3 * i], p[3 * i + 1], p[3 * i + 2]], want, "{rgb:?}");
        }
    }
}
