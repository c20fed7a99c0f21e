//! Decoded RGB images and the affine crop that turns a rotated region of interest into a model
//! input tensor, the way MediaPipe's ImageToTensorCalculator (OpenCV path) does it:
//! `warpPerspective` with bilinear interpolation on the 8-bit image — source coordinates in 1/32
//! pixel steps, 15-bit fixed-point weights, the result rounded to 8 bits — then scaled to [0, 1].

use crate::HandsError;
use std::path::Path;

/// Largest accepted image side, in pixels.
pub const MAX_SIDE: u32 = 16_384;

/// An 8-bit RGB image, rows top to bottom, never mirrored.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, RGB interleaved.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// Wraps RGB bytes, checking the size.
    pub fn new(width: u32, height: u32, data: Vec<u8>) -> Result<Self, HandsError> {
        if width == 0 || height == 0 {
            return Err(HandsError::Image(format!("image is {width}×{height}: zero-size")));
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(HandsError::Image(format!(
                "image is {width}×{height}: larger than {MAX_SIDE} px a side"
            )));
        }
        if data.len() != width as usize * height as usize * 3 {
            return Err(HandsError::Image(format!("{} bytes for a {width}×{height} RGB image", data.len())));
        }
        Ok(RgbImage { width, height, data })
    }

    /// Decodes a JPEG or PNG file; grayscale, alpha and 16-bit images are converted to 8-bit RGB.
    pub fn open(path: &Path) -> Result<Self, HandsError> {
        let name = path.display().to_string();
        let bytes =
            std::fs::read(path).map_err(|source| HandsError::Io { file: name.clone(), err: source })?;
        Self::decode(&bytes).map_err(|e| HandsError::Image(format!("{name}: {e}")))
    }

    /// Decodes image bytes (JPEG or PNG).
    pub fn decode(bytes: &[u8]) -> Result<Self, HandsError> {
        if bytes.starts_with(&[0xFF, 0xD8]) {
            // JPEG decoders fill a truncated scan with grey; refuse it instead.
            let end = bytes.iter().rposition(|&b| b != 0 && !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
            if !bytes[..end].ends_with(&[0xFF, 0xD9]) {
                return Err(HandsError::Image("truncated JPEG (no end-of-image marker)".into()));
            }
        }
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| HandsError::Image(format!("cannot read image: {e}")))?;
        let (w, h) =
            reader.into_dimensions().map_err(|e| HandsError::Image(format!("cannot decode image: {e}")))?;
        if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
            return Err(HandsError::Image(format!("image is {w}×{h}: outside 1..={MAX_SIDE} px a side")));
        }
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| HandsError::Image(format!("cannot read image: {e}")))?;
        reader.no_limits();
        let img = reader.decode().map_err(|e| HandsError::Image(format!("cannot decode image: {e}")))?;
        let rgb = img.to_rgb8();
        let (w, h) = rgb.dimensions();
        RgbImage::new(w, h, rgb.into_raw())
    }
}

/// How pixels outside the image are filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// Zero (palm detection's letterbox).
    Zero,
    /// Nearest edge pixel (the landmark crop).
    Replicate,
}

/// A rotated rectangle in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRect {
    /// Centre x.
    pub cx: f32,
    /// Centre y.
    pub cy: f32,
    /// Width.
    pub w: f32,
    /// Height.
    pub h: f32,
    /// Rotation in radians (clockwise on screen, y down).
    pub rotation: f32,
}

const TAB: i32 = 32;

/// Bilinear weights for each (fy, fx) in 1/32 steps, in 15-bit fixed point, summing to 32768.
fn weight_table() -> &'static [[i32; 4]; 1024] {
    use std::sync::OnceLock;
    static T: OnceLock<[[i32; 4]; 1024]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [[0i32; 4]; 1024];
        for fy in 0..32 {
            for fx in 0..32 {
                let (x, y) = (fx as f32 / 32.0, fy as f32 / 32.0);
                let w = [(1.0 - y) * (1.0 - x), (1.0 - y) * x, y * (1.0 - x), y * x];
                let mut iw = w.map(|v| (v * 32768.0).round() as i32);
                let diff: i32 = iw.iter().sum::<i32>() - 32768;
                if diff != 0 {
                    let k = if diff < 0 {
                        (0..4).max_by_key(|&k| iw[k]).unwrap_or(0)
                    } else {
                        (0..4).min_by_key(|&k| iw[k]).unwrap_or(0)
                    };
                    iw[k] -= diff;
                }
                t[(fy * 32 + fx) as usize] = iw;
            }
        }
        t
    })
}

/// `v / 255` for every byte value.
fn unit_lut() -> &'static [f32; 256] {
    use std::sync::OnceLock;
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| std::array::from_fn(|i| i as f32 / 255.0))
}

/// Round half to even (OpenCV's `cvRound`) without a libm call: adding and subtracting 1.5·2⁵²
/// leaves the nearest integer under the default rounding mode. Valid for |v| < 2⁵¹.
#[inline(always)]
fn round_even(v: f64) -> i32 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    ((v + MAGIC) - MAGIC) as i32
}

/// Samples `roi` of `img` into `out` (`out_w × out_h × 3` floats in [0, 1], NHWC), mapping the
/// rectangle's corners onto the tensor's edges. One pass, straight into the tensor; no allocation.
pub fn crop_to_tensor(
    img: &RgbImage,
    roi: &PixelRect,
    out_w: usize,
    out_h: usize,
    border: Border,
    out: &mut [f32],
) {
    let (c, s) = (roi.rotation.cos() as f64, roi.rotation.sin() as f64);
    // src = centre + R · ((x / W − ½)·w, (y / H − ½)·h), in 1/32 pixel units.
    let t = TAB as f64;
    let ax = t * c * roi.w as f64 / out_w as f64;
    let ay = t * s * roi.w as f64 / out_w as f64;
    let bx = -t * s * roi.h as f64 / out_h as f64;
    let by = t * c * roi.h as f64 / out_h as f64;
    let ox = t * (roi.cx as f64 - 0.5 * (c * roi.w as f64 - s * roi.h as f64));
    let oy = t * (roi.cy as f64 - 0.5 * (s * roi.w as f64 + c * roi.h as f64));
    let (w, h) = (img.width as i32, img.height as i32);
    let stride = img.width as usize * 3;
    let table = weight_table();
    let data = &img.data;
    // Coordinates far outside are clamped so that the integer maths cannot overflow.
    let lim = (16.0 * (w.max(h) as f64 + out_w as f64 + out_h as f64)) * t;
    let px = |x: i32, y: i32, ch: usize| -> i32 {
        match border {
            Border::Zero => {
                if x < 0 || y < 0 || x >= w || y >= h {
                    0
                } else {
                    data[y as usize * stride + x as usize * 3 + ch] as i32
                }
            }
            Border::Replicate => {
                let (x, y) = (x.clamp(0, w - 1), y.clamp(0, h - 1));
                data[y as usize * stride + x as usize * 3 + ch] as i32
            }
        }
    };
    // Weights are non-negative and sum to 2^15, so the rounded value is always 0..=255.
    let lut = unit_lut();
    let finish = |v: i32| lut[(((v + (1 << 14)) >> 15) & 0xff) as usize];
    // Two passes per row: the integer source coordinates of every output pixel (a tight loop the
    // compiler vectorises), then the gathers.
    let mut xs = [0i32; 512];
    let mut ys = [0i32; 512];
    let chunk = out_w.min(512);
    for (yy, row) in out.chunks_exact_mut(out_w * 3).take(out_h).enumerate() {
        let (rx, ry) = (ox + bx * yy as f64, oy + by * yy as f64);
        for start in (0..out_w).step_by(chunk) {
            let n = chunk.min(out_w - start);
            for k in 0..n {
                let xx = (start + k) as f64;
                xs[k] = round_even((rx + ax * xx).clamp(-lim, lim));
                ys[k] = round_even((ry + ay * xx).clamp(-lim, lim));
            }
            let row = &mut row[start * 3..(start + n) * 3];
            for ((o, &xi), &yi) in row.chunks_exact_mut(3).zip(&xs[..n]).zip(&ys[..n]) {
                let (x0, y0) = (xi >> 5, yi >> 5);
                let wt = &table[((yi & 31) * 32 + (xi & 31)) as usize];
                if x0 >= 0 && y0 >= 0 && x0 + 1 < w && y0 + 1 < h {
                    let i = y0 as usize * stride + x0 as usize * 3;
                    let (r0, r1) = (&data[i..i + 6], &data[i + stride..i + stride + 6]);
                    for ch in 0..3 {
                        let v = r0[ch] as i32 * wt[0]
                            + r0[ch + 3] as i32 * wt[1]
                            + r1[ch] as i32 * wt[2]
                            + r1[ch + 3] as i32 * wt[3];
                        o[ch] = finish(v);
                    }
                } else if border == Border::Zero && (x0 + 1 < 0 || y0 + 1 < 0 || x0 >= w || y0 >= h) {
                    o.fill(0.0);
                } else {
                    for (ch, o) in o.iter_mut().enumerate() {
                        let v = px(x0, y0, ch) * wt[0]
                            + px(x0 + 1, y0, ch) * wt[1]
                            + px(x0, y0 + 1, ch) * wt[2]
                            + px(x0 + 1, y0 + 1, ch) * wt[3];
                        *o = finish(v);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbImage {
        let mut d = Vec::new();
        for y in 0..h {
            for x in 0..w {
                d.extend_from_slice(&[(x % 256) as u8, (y % 256) as u8, 128]);
            }
        }
        RgbImage::new(w, h, d).unwrap()
    }

    #[test]
    fn identity_crop_reproduces_pixels() {
        let img = gradient(64, 48);
        let roi = PixelRect { cx: 32.0, cy: 24.0, w: 64.0, h: 48.0, rotation: 0.0 };
        let mut out = vec![0.0; 64 * 48 * 3];
        crop_to_tensor(&img, &roi, 64, 48, Border::Zero, &mut out);
        for (a, b) in out.iter().zip(&img.data) {
            assert_eq!((a * 255.0).round() as u8, *b);
        }
    }

    #[test]
    fn half_turn_flips_the_image() {
        let img = gradient(64, 48);
        let roi = PixelRect { cx: 31.5, cy: 23.5, w: 64.0, h: 48.0, rotation: std::f32::consts::PI };
        let mut out = vec![0.0; 64 * 48 * 3];
        crop_to_tensor(&img, &roi, 64, 48, Border::Replicate, &mut out);
        // Output (0, 0) samples the source's bottom-right pixel.
        assert_eq!((out[0] * 255.0).round() as u8, 63);
        assert_eq!((out[1] * 255.0).round() as u8, 47);
    }

    #[test]
    fn letterbox_is_zero_outside() {
        let img = gradient(64, 32);
        // A square ROI taller than the image: rows above and below are zero.
        let roi = PixelRect { cx: 32.0, cy: 16.0, w: 64.0, h: 64.0, rotation: 0.0 };
        let mut out = vec![1.0; 32 * 32 * 3];
        crop_to_tensor(&img, &roi, 32, 32, Border::Zero, &mut out);
        assert!(out[..32 * 3 * 4].iter().all(|&v| v == 0.0), "top rows are letterbox");
        assert!(out[32 * 3 * 16 + 2] > 0.4, "the middle is image");
    }

    #[test]
    fn rounding_is_half_to_even() {
        assert_eq!(round_even(2.5), 2);
        assert_eq!(round_even(3.5), 4);
        assert_eq!(round_even(-2.5), -2);
        assert_eq!(round_even(-2.6), -3);
        assert_eq!(round_even(7.49), 7);
    }

    #[test]
    fn far_outside_rois_do_not_overflow() {
        let img = gradient(8, 8);
        let roi = PixelRect { cx: 1e9, cy: -1e9, w: 1e9, h: 1e9, rotation: 0.3 };
        let mut out = vec![1.0; 4 * 4 * 3];
        crop_to_tensor(&img, &roi, 4, 4, Border::Zero, &mut out);
        assert!(out.iter().all(|&v| v == 0.0));
        crop_to_tensor(&img, &roi, 4, 4, Border::Replicate, &mut out);
        assert!(out.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bad_images_are_errors() {
        assert!(RgbImage::new(0, 10, vec![]).is_err());
        assert!(RgbImage::new(20_000, 1, vec![0; 60_000]).is_err());
        assert!(RgbImage::new(2, 2, vec![0; 5]).is_err());
        assert!(RgbImage::decode(b"definitely not a picture").is_err());
        // A truncated PNG.
        let mut png = Vec::new();
        image::RgbImage::new(8, 8)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        assert!(RgbImage::decode(&png[..png.len() / 2]).is_err());
        // A JPEG cut in the middle of its scan.
        let mut jpg = Vec::new();
        image::RgbImage::from_fn(64, 64, |x, y| image::Rgb([x as u8 * 4, y as u8 * 4, 7]))
            .write_to(&mut std::io::Cursor::new(&mut jpg), image::ImageFormat::Jpeg)
            .unwrap();
        assert!(RgbImage::decode(&jpg).is_ok());
        let e = RgbImage::decode(&jpg[..jpg.len() * 2 / 3]).unwrap_err().to_string();
        assert!(e.contains("truncated JPEG"), "{e}");
    }

    #[test]
    fn grayscale_alpha_and_16_bit_are_converted() {
        let mut buf = Vec::new();
        let g = image::GrayImage::from_pixel(4, 3, image::Luma([200]));
        g.write_to(&mut std::io::Cursor::new(&mut buf), image::ImageFormat::Png).unwrap();
        let img = RgbImage::decode(&buf).unwrap();
        assert_eq!((img.width, img.height), (4, 3));
        assert_eq!(&img.data[..3], &[200, 200, 200]);
        let mut buf = Vec::new();
        let a = image::RgbaImage::from_pixel(2, 2, image::Rgba([10, 20, 30, 0]));
        a.write_to(&mut std::io::Cursor::new(&mut buf), image::ImageFormat::Png).unwrap();
        assert_eq!(&RgbImage::decode(&buf).unwrap().data[..3], &[10, 20, 30]);
        let mut buf = Vec::new();
        let s: image::ImageBuffer<image::Rgb<u16>, Vec<u16>> =
            image::ImageBuffer::from_pixel(2, 2, image::Rgb([65535, 0, 32896]));
        s.write_to(&mut std::io::Cursor::new(&mut buf), image::ImageFormat::Png).unwrap();
        assert_eq!(&RgbImage::decode(&buf).unwrap().data[..3], &[255, 0, 128]);
    }
}
