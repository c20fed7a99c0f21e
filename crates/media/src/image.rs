//! Decoding image files into [`RgbImage`]: JPEG (strict, with the scan walked to tell a damaged
//! file from a complete one) and PNG (grayscale, alpha and 16-bit converted), within limits that
//! hold whatever a file claims about its size.

use crate::MediaError;
use diversign_core::image::{RgbImage, MAX_SIDE};
use std::path::Path;

/// Decodes a JPEG or PNG file; grayscale, alpha and 16-bit images are converted to 8-bit RGB.
/// A damaged JPEG whose picture can still be decoded is an error here; see
/// [`open_checked`] to take it with a note.
pub fn open(path: &Path) -> Result<RgbImage, MediaError> {
    match open_checked(path)? {
        (img, None) => Ok(img),
        (_, Some(damage)) => Err(MediaError::Image(format!("{}: {damage}", path.display()))),
    }
}

/// Decodes a JPEG or PNG file, taking a damaged JPEG whose picture can still be decoded (the
/// damaged part comes out grey) together with what is wrong with it.
pub fn open_checked(path: &Path) -> Result<(RgbImage, Option<String>), MediaError> {
    let name = path.display().to_string();
    let size =
        std::fs::metadata(path).map_err(|source| MediaError::Image(format!("{name}: {source}")))?.len();
    if size > MAX_FILE_BYTES {
        return Err(MediaError::Image(format!(
            "{name}: {size} bytes: larger than {} MB, not read",
            MAX_FILE_BYTES >> 20
        )));
    }
    let bytes = std::fs::read(path).map_err(|source| MediaError::Image(format!("{name}: {source}")))?;
    decode_checked(&bytes).map_err(|e| MediaError::Image(format!("{name}: {e}")))
}

/// Decodes image bytes (JPEG or PNG); a damaged JPEG is an error.
pub fn decode(bytes: &[u8]) -> Result<RgbImage, MediaError> {
    match decode_checked(bytes)? {
        (img, None) => Ok(img),
        (_, Some(damage)) => Err(MediaError::Image(damage)),
    }
}

/// Decodes image bytes (JPEG or PNG), within [`MAX_PIXELS`] and [`MAX_DECODE_BYTES`] whatever
/// the file claims (a small file can describe a huge image). A JPEG is decoded strictly; if
/// that fails but a lenient decode succeeds, the picture is returned with the strict error.
/// Bytes after a JPEG's end-of-image marker (phones write them) are ignored.
pub fn decode_checked(bytes: &[u8]) -> Result<(RgbImage, Option<String>), MediaError> {
    if bytes.starts_with(&[0xFF, 0xD8]) {
        return decode_jpeg(bytes);
    }
    let reader = ::image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| MediaError::Image(format!("cannot read image: {e}")))?;
    // A PNG's size from its header first: on a 32-bit machine the decoder refuses a large one
    // before it says how large ("Memory limit exceeded"), and the user is told the size.
    if let Some((w, h)) = png_size(bytes) {
        check_size(w, h)?;
    }
    let (w, h) =
        reader.into_dimensions().map_err(|e| MediaError::Image(format!("cannot decode image: {e}")))?;
    check_size(w, h)?;
    let mut reader = ::image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| MediaError::Image(format!("cannot read image: {e}")))?;
    let mut limits = ::image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    let img = reader.decode().map_err(|e| MediaError::Image(format!("cannot decode image: {e}")))?;
    let rgb = img.to_rgb8();
    let (w, h) = rgb.dimensions();
    Ok((RgbImage::new(w, h, rgb.into_raw()).map_err(|e| MediaError::Image(e.to_string()))?, None))
}

/// Largest image file read, in bytes.
pub const MAX_FILE_BYTES: u64 = 256 << 20;
/// Largest image accepted, in pixels (50 megapixels: an 8K frame is 33).
pub const MAX_PIXELS: u64 = 50_000_000;
/// Most memory a decoder may allocate for one image (a 16-bit RGBA PNG of [`MAX_PIXELS`] needs
/// 400 MB); with the 8-bit RGB result, one image stays under 1 GB.
pub const MAX_DECODE_BYTES: u64 = 512 << 20;

/// The width and height a PNG's header (its first chunk, IHDR) claims, if `bytes` start as one.
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1A, b'\n'];
    if !bytes.starts_with(&SIGNATURE) || bytes.get(12..16) != Some(b"IHDR") {
        return None;
    }
    let be = |i: usize| Some(u32::from_be_bytes(bytes.get(i..i + 4)?.try_into().ok()?));
    Some((be(16)?, be(20)?))
}

fn check_size(w: u32, h: u32) -> Result<(), MediaError> {
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(MediaError::Image(format!("image is {w}×{h}: outside 1..={MAX_SIDE} px a side")));
    }
    if w as u64 * h as u64 > MAX_PIXELS {
        return Err(MediaError::Image(format!(
            "image is {w}×{h} ({:.0} megapixels): more than {} megapixels",
            w as f64 * h as f64 / 1e6,
            MAX_PIXELS / 1_000_000
        )));
    }
    Ok(())
}

fn decode_jpeg(bytes: &[u8]) -> Result<(RgbImage, Option<String>), MediaError> {
    use zune_core::bytestream::ZCursor;
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let options = |strict: bool| {
        DecoderOptions::default()
            .jpeg_set_out_colorspace(ColorSpace::RGB)
            .set_strict_mode(strict)
            // The format's own limit: the size is checked by `check_size`, with its message.
            .set_max_width(u16::MAX as usize)
            .set_max_height(u16::MAX as usize)
    };
    // Too large is said once, in these words, before anything is decoded or walked.
    {
        let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options(false));
        if d.decode_headers().is_ok() {
            if let Some((w, h)) = d.dimensions() {
                check_size(w as u32, h as u32)?;
            }
        }
    }
    let run = |strict: bool| -> Result<RgbImage, String> {
        let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options(strict));
        d.decode_headers().map_err(|e| e.to_string())?;
        let (w, h) = d.dimensions().ok_or("no image size in the headers")?;
        check_size(w as u32, h as u32).map_err(|e| e.to_string())?;
        let px = d.decode().map_err(|e| e.to_string())?;
        RgbImage::new(w as u32, h as u32, px).map_err(|e| e.to_string())
    };
    // Decoders fill a scan cut short (or damaged) with made-up blocks without a word: the scan is
    // walked first. Progressive files are not walked; for them an end-of-image marker after the
    // last start-of-scan is the test.
    // The walk runs beside the strict decode, on the core the decode leaves idle.
    let (scan, strict) = std::thread::scope(|sc| {
        let walk = sc.spawn(|| crate::jpeg_check::check(bytes));
        let strict = run(true);
        (walk.join().unwrap_or(crate::jpeg_check::ScanCheck::Unknown), strict)
    });
    let damage = match scan {
        crate::jpeg_check::ScanCheck::Complete => None,
        crate::jpeg_check::ScanCheck::Damaged(m) => Some(m),
        crate::jpeg_check::ScanCheck::Unknown => {
            let sos = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]);
            let complete = sos.is_some_and(|s| bytes[s..].windows(2).any(|w| w == [0xFF, 0xD9]));
            (!complete).then(|| "no end-of-image marker".to_string())
        }
    };
    match (strict, damage) {
        (Ok(img), None) => Ok((img, None)),
        (strict, damage) => {
            let why = damage.unwrap_or_else(|| strict.err().unwrap_or_default());
            match run(false) {
                Ok(img) => Ok((
                    img,
                    Some(format!("damaged JPEG ({why}): decoded what could be, the rest is made up")),
                )),
                Err(e) => Err(MediaError::Image(format!("cannot decode JPEG ({why}): {e}"))),
            }
        }
    }
}

/// The JPEG and PNG files among `paths`, folders searched (any depth), in name order. A path
/// that is not there is an error naming it; a folder can hold no image (the list is then empty).
pub fn find(paths: &[std::path::PathBuf]) -> Result<Vec<std::path::PathBuf>, MediaError> {
    let unreadable = |d: &Path, e: std::io::Error| MediaError::Source {
        source_name: d.display().to_string(),
        msg: format!("cannot be listed: {e}"),
    };
    let is_image = |p: &Path| {
        p.extension()
            .and_then(|x| x.to_str())
            .is_some_and(|x| matches!(x.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
    };
    let mut out = Vec::new();
    for p in paths {
        if !p.is_dir() {
            if !p.exists() {
                return Err(MediaError::Source {
                    source_name: p.display().to_string(),
                    msg: "no such file or folder".into(),
                });
            }
            out.push(p.clone());
            continue;
        }
        let mut dirs = vec![p.clone()];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(&d).map_err(|e| unreadable(&d, e))? {
                let f = e.map_err(|e| unreadable(&d, e))?.path();
                if f.is_dir() {
                    dirs.push(f);
                } else if is_image(&f) {
                    out.push(f);
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_images_are_errors() {
        assert!(decode(b"definitely not a picture").is_err());
        // A truncated PNG.
        let mut png = Vec::new();
        ::image::RgbImage::new(8, 8)
            .write_to(&mut std::io::Cursor::new(&mut png), ::image::ImageFormat::Png)
            .unwrap();
        assert!(decode(&png[..png.len() / 2]).is_err());
        // A JPEG cut in the middle of its scan.
        let mut jpg = Vec::new();
        ::image::RgbImage::from_fn(64, 64, |x, y| ::image::Rgb([x as u8 * 4, y as u8 * 4, 7]))
            .write_to(&mut std::io::Cursor::new(&mut jpg), ::image::ImageFormat::Jpeg)
            .unwrap();
        assert!(decode(&jpg).is_ok());
        let e = decode(&jpg[..jpg.len() * 2 / 3]).unwrap_err().to_string();
        assert!(e.contains("damaged JPEG"), "{e}");
    }

    fn real_jpeg() -> Vec<u8> {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../hands/tests/fixtures/sparrow/peace/0.jpg");
        std::fs::read(p).unwrap()
    }

    #[test]
    fn jpeg_trailing_bytes_are_fine_damage_is_reported() {
        let good = real_jpeg();
        let (img, note) = decode_checked(&good).unwrap();
        assert_eq!(((img.width, img.height), note), ((480, 360), None));
        // Bytes after the end-of-image marker, as phones write them: accepted, no note.
        let mut trailing = good.clone();
        trailing.extend_from_slice(&[0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88, 0x99]);
        trailing.extend_from_slice(b"Exif trailer written after the image");
        let (t, note) = decode_checked(&trailing).unwrap();
        assert_eq!((t, note), (img.clone(), None));
        // Cut in half with an end-of-image marker appended: decoded, with a note.
        let mut cut = good[..good.len() / 2].to_vec();
        cut.extend_from_slice(&[0xFF, 0xD9]);
        let (c, note) = decode_checked(&cut).unwrap();
        assert_eq!((c.width, c.height), (480, 360));
        assert!(note.is_some_and(|n| n.contains("JPEG")), "the cut is reported");
        assert!(decode(&cut).is_err(), "and is an error where no note can be carried");
        // 2 kB overwritten in the middle of the scan: decoded, with a note.
        let mut hit = good.clone();
        let mid = hit.len() / 2;
        for (i, b) in hit[mid..mid + 2048].iter_mut().enumerate() {
            *b = (i * 37 % 251) as u8;
        }
        let (_, note) = decode_checked(&hit).unwrap();
        assert!(note.is_some(), "overwritten data is reported");
        // Cut with nothing appended: still decoded, still reported.
        let (_, note) = decode_checked(&good[..good.len() * 2 / 3]).unwrap();
        assert!(note.is_some_and(|n| n.contains("damaged JPEG")));
    }

    #[test]
    fn decompression_bombs_are_refused_before_decoding() {
        // A 16384 × 16384 PNG compresses to a few hundred kB; decoding it would take GBs.
        let png = png_header(16_384, 16_384, 6, 16);
        let e = decode_checked(&png).unwrap_err().to_string();
        assert!(e.contains("megapixels"), "{e}");
    }

    /// The signature and IHDR chunk of a PNG (no image data: the size check comes first).
    fn png_header(w: u32, h: u32, color: u8, depth: u8) -> Vec<u8> {
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&w.to_be_bytes());
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[depth, color, 0, 0, 0]);
        let mut chunk = b"IHDR".to_vec();
        chunk.extend_from_slice(&ihdr);
        let crc = crc32(&chunk);
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        out.extend_from_slice(&(ihdr.len() as u32).to_be_bytes());
        out.extend_from_slice(&chunk);
        out.extend_from_slice(&crc.to_be_bytes());
        // A first (empty) data chunk, so that the header can be read.
        let idat = b"IDAT".to_vec();
        out.extend_from_slice(&0u32.to_be_bytes());
        out.extend_from_slice(&idat);
        out.extend_from_slice(&crc32(&idat).to_be_bytes());
        out
    }

    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }

    #[test]
    fn grayscale_alpha_and_16_bit_are_converted() {
        let mut buf = Vec::new();
        let g = ::image::GrayImage::from_pixel(4, 3, ::image::Luma([200]));
        g.write_to(&mut std::io::Cursor::new(&mut buf), ::image::ImageFormat::Png).unwrap();
        let img = decode(&buf).unwrap();
        assert_eq!((img.width, img.height), (4, 3));
        assert_eq!(&img.data[..3], &[200, 200, 200]);
        let mut buf = Vec::new();
        let a = ::image::RgbaImage::from_pixel(2, 2, ::image::Rgba([10, 20, 30, 0]));
        a.write_to(&mut std::io::Cursor::new(&mut buf), ::image::ImageFormat::Png).unwrap();
        assert_eq!(&decode(&buf).unwrap().data[..3], &[10, 20, 30]);
        let mut buf = Vec::new();
        let s: ::image::ImageBuffer<::image::Rgb<u16>, Vec<u16>> =
            ::image::ImageBuffer::from_pixel(2, 2, ::image::Rgb([65535, 0, 32896]));
        s.write_to(&mut std::io::Cursor::new(&mut buf), ::image::ImageFormat::Png).unwrap();
        assert_eq!(&decode(&buf).unwrap().data[..3], &[255, 0, 128]);
    }
}
