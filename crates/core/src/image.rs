//! Decoded 8-bit RGB images: the plain type every stage passes around (sources decode into it,
//! perception reads it, annotation draws on it), and the sRGB transfer functions between their
//! levels and linear light.

/// Largest accepted image side, in pixels.
pub const MAX_SIDE: u32 = 16_384;

/// An image that does not hold together (zero or oversized sides, a byte count that does not match).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ImageError(pub String);

/// An image made only where and when something asks for it: a view of a frame that costs a pass
/// over the frame (a conditioned frame, a second view of it), so that a reader which samples a few
/// regions — a hand's crop while it is tracked — pays for those and a frame which needs no look
/// pays nothing. Its size is known before it is made.
pub trait LazyImage {
    /// Width and height in pixels, known without making the image.
    fn size(&self) -> (u32, u32);
    /// The whole image, made on the first call (the same one after).
    fn get(&mut self) -> &RgbImage;
    /// The image with at least the pixels of `boxes` made, the same as [`LazyImage::get`]'s
    /// there; pixels outside every box asked for on this image may hold anything. The default
    /// makes the whole image.
    fn regions(&mut self, boxes: &[PixelBox]) -> &RgbImage {
        let _ = boxes;
        self.get()
    }
}

/// A rectangle of an image's pixels: columns `x0..x1`, rows `y0..y1` (the ends excluded).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelBox {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Column after the last.
    pub x1: u32,
    /// Row after the last.
    pub y1: u32,
}

/// An image there already, as a [`LazyImage`] (a frame that needs no conditioning).
pub struct Made<'a>(pub &'a RgbImage);

impl LazyImage for Made<'_> {
    fn size(&self) -> (u32, u32) {
        (self.0.width, self.0.height)
    }
    fn get(&mut self) -> &RgbImage {
        self.0
    }
}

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
    pub fn new(width: u32, height: u32, data: Vec<u8>) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError(format!("image is {width}×{height}: zero-size")));
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(ImageError(format!("image is {width}×{height}: larger than {MAX_SIDE} px a side")));
        }
        if data.len() != width as usize * height as usize * 3 {
            return Err(ImageError(format!("{} bytes for a {width}×{height} RGB image", data.len())));
        }
        Ok(RgbImage { width, height, data })
    }
}

/// The sRGB decoding (IEC 61966-2-1) of a value in [0, 1]: linear light.
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light → its sRGB encoding, the light clamped to [0, 1] first.
pub fn linear_to_srgb(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The sRGB decoding of every 8-bit level.
pub fn srgb_decode_table() -> [f32; 256] {
    let mut d = [0.0f32; 256];
    for (i, v) in d.iter_mut().enumerate() {
        *v = srgb_to_linear(i as f32 / 255.0);
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_images_are_errors() {
        assert!(RgbImage::new(0, 10, vec![]).is_err());
        assert!(RgbImage::new(20_000, 1, vec![0; 60_000]).is_err());
        assert!(RgbImage::new(2, 2, vec![0; 5]).is_err());
        assert!(RgbImage::new(2, 2, vec![0; 12]).is_ok());
    }
}
