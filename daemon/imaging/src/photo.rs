//! Decoding a user's photo into 8-bit RGB, refusing bad input before it costs
//! memory: the format is sniffed from the bytes, the size is checked from the
//! header before any pixel is decoded, EXIF orientation is applied, grey and
//! 16-bit images are converted, and transparency is composited onto white.
//! And the photo as it is kept ([`without_metadata`]): what the camera
//! wrote about where and when stripped, its orientation kept.

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits, RgbImage};

/// What a photo may be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhotoLimits {
    /// Most pixels (width × height) accepted.
    pub max_pixels: u64,
    /// Smallest width and height accepted.
    pub min_side: u32,
}

impl Default for PhotoLimits {
    /// 50 megapixels (a full-frame camera's photo), at least 32 pixels a side.
    fn default() -> Self {
        Self {
            max_pixels: 50_000_000,
            min_side: 32,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PhotoError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("the file is empty")]
    Empty,
    #[error("not an image in a supported format (PNG, JPEG, TIFF, WebP, BMP)")]
    UnknownFormat,
    #[error("photo is {width}×{height} = {pixels} pixels, over the limit of {max} pixels")]
    TooLarge {
        width: u32,
        height: u32,
        pixels: u64,
        max: u64,
    },
    #[error("photo is {width}×{height} pixels; the smallest accepted is {min}×{min}")]
    TooSmall { width: u32, height: u32, min: u32 },
    #[error("cannot decode the image (truncated or corrupt?): {0}")]
    Decode(String),
}

/// Reads and decodes the photo at `path`.
pub fn read_photo(path: &Path, limits: PhotoLimits) -> Result<RgbImage, PhotoError> {
    let bytes = std::fs::read(path).map_err(|source| PhotoError::Io {
        path: path.display().to_string(),
        source,
    })?;
    decode_photo(&bytes, limits)
}

/// Decodes an encoded photo into upright 8-bit RGB.
pub fn decode_photo(bytes: &[u8], limits: PhotoLimits) -> Result<RgbImage, PhotoError> {
    if bytes.is_empty() {
        return Err(PhotoError::Empty);
    }
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| PhotoError::Decode(e.to_string()))?;
    match reader.format() {
        None => return Err(PhotoError::UnknownFormat),
        Some(ImageFormat::Jpeg) if !jpeg_is_complete(bytes) => {
            return Err(PhotoError::Decode(
                "the JPEG data ends before its end-of-image marker".into(),
            ));
        }
        Some(_) => {}
    }
    let mut decoder_limits = Limits::default();
    // Room for the decoded image at 16 bits per channel with alpha, twice
    // over. This binds the decoder's own allocations; `from_decoder`'s main
    // buffer (at most 8 bytes a pixel) is bound by the pixel check below,
    // made before it is allocated.
    decoder_limits.max_alloc = Some(limits.max_pixels.saturating_mul(16));
    reader.limits(decoder_limits);
    let mut decoder = reader.into_decoder().map_err(|e| PhotoError::Decode(e.to_string()))?;
    let (width, height) = decoder.dimensions();
    let pixels = u64::from(width) * u64::from(height);
    if pixels > limits.max_pixels {
        return Err(PhotoError::TooLarge {
            width,
            height,
            pixels,
            max: limits.max_pixels,
        });
    }
    if width < limits.min_side || height < limits.min_side {
        return Err(PhotoError::TooSmall {
            width,
            height,
            min: limits.min_side,
        });
    }
    let orientation = decoder.orientation().map_err(|e| PhotoError::Decode(e.to_string()))?;
    let mut img = DynamicImage::from_decoder(decoder).map_err(|e| PhotoError::Decode(e.to_string()))?;
    img.apply_orientation(orientation);
    Ok(to_rgb8(img))
}

/// The width and height an encoded photo declares, from its header alone
/// (nothing decoded; before its orientation is applied).
pub fn photo_size(bytes: &[u8]) -> Result<(u32, u32), PhotoError> {
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| PhotoError::Decode(e.to_string()))?;
    if reader.format().is_none() {
        return Err(PhotoError::UnknownFormat);
    }
    reader.into_dimensions().map_err(|e| PhotoError::Decode(e.to_string()))
}

/// Whether an end-of-image marker follows the last start-of-scan marker. The
/// JPEG decoder fills a truncated scan with grey instead of failing, which
/// would hand a half-grey photo to the face detector without a word.
fn jpeg_is_complete(bytes: &[u8]) -> bool {
    let last_scan = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    last_scan.is_some_and(|s| bytes[s..].windows(2).any(|w| w == [0xFF, 0xD9]))
}

fn to_rgb8(img: DynamicImage) -> RgbImage {
    if !img.color().has_alpha() {
        return img.into_rgb8();
    }
    let rgba = img.into_rgba8();
    let mut out = RgbImage::new(rgba.width(), rgba.height());
    for (o, p) in out.pixels_mut().zip(rgba.pixels()) {
        let a = u16::from(p[3]);
        for c in 0..3 {
            // Over white: c·a + 255·(1 − a), rounded.
            o[c] = ((u16::from(p[c]) * a + 255 * (255 - a) + 127) / 255) as u8;
        }
    }
    out
}

/// `bytes` (a photo [`decode_photo`] accepts) as it is kept on disk, with
/// nothing of what the camera or an editor wrote about it — EXIF (GPS, time,
/// device), XMP, IPTC, comments — but its orientation, so that it decodes to
/// the same pixels. A JPEG keeps its compressed data (its APP1, APP13 and
/// COM segments dropped; an orientation other than upright re-tagged in an
/// EXIF segment of its own); any other format is stored as the decoded
/// pixels in PNG, which carries no metadata.
pub fn without_metadata(bytes: &[u8], limits: PhotoLimits) -> Result<Vec<u8>, PhotoError> {
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| PhotoError::Decode(e.to_string()))?;
    if reader.format() == Some(ImageFormat::Jpeg) {
        let orientation = reader
            .into_decoder()
            .and_then(|mut d| d.orientation())
            .map_err(|e| PhotoError::Decode(e.to_string()))?;
        return jpeg_without_metadata(bytes, orientation.to_exif())
            .ok_or_else(|| PhotoError::Decode("the JPEG's segments do not parse".into()));
    }
    let mut png = Vec::new();
    decode_photo(bytes, limits)?
        .write_to(&mut Cursor::new(&mut png), ImageFormat::Png)
        .map_err(|e| PhotoError::Decode(format!("cannot re-encode as PNG: {e}")))?;
    Ok(png)
}

/// The JPEG without its APP1 (EXIF, XMP), APP13 (IPTC) and COM segments
/// before the first scan, and with an EXIF segment holding only
/// `orientation` unless it is 1 (upright); `None` if the segments do not
/// parse. From the first scan on the data is copied as it is.
fn jpeg_without_metadata(bytes: &[u8], orientation: u8) -> Option<Vec<u8>> {
    const SOS: u8 = 0xDA;
    let body = bytes.strip_prefix(&[0xFF, 0xD8])?;
    let mut out = vec![0xFF, 0xD8];
    if orientation != 1 {
        out.extend(exif_orientation_segment(orientation));
    }
    let mut i = 0;
    loop {
        if *body.get(i)? != 0xFF {
            return None;
        }
        match *body.get(i + 1)? {
            // Fill bytes before a marker.
            0xFF => i += 1,
            SOS => {
                out.extend(&body[i..]);
                return Some(out);
            }
            // Markers without a length.
            0x01 | 0xD0..=0xD7 => {
                out.extend(&body[i..i + 2]);
                i += 2;
            }
            marker => {
                let len = usize::from(u16::from_be_bytes([*body.get(i + 2)?, *body.get(i + 3)?]));
                let segment = body.get(i..i + 2 + len).filter(|_| len >= 2)?;
                if !matches!(marker, 0xE1 | 0xED | 0xFE) {
                    out.extend(segment);
                }
                i += 2 + len;
            }
        }
    }
}

/// An APP1 segment whose EXIF holds one tag: Orientation (0x0112) =
/// `orientation` (big-endian TIFF, one IFD).
fn exif_orientation_segment(orientation: u8) -> Vec<u8> {
    let mut tiff = b"MM\0\x2a".to_vec();
    tiff.extend(8u32.to_be_bytes()); // IFD0 right after the header
    tiff.extend(1u16.to_be_bytes()); // one entry:
    tiff.extend(0x0112u16.to_be_bytes()); // Orientation,
    tiff.extend(3u16.to_be_bytes()); // SHORT,
    tiff.extend(1u32.to_be_bytes()); // one value,
    tiff.extend([0, orientation, 0, 0]); // left-justified in the field;
    tiff.extend(0u32.to_be_bytes()); // no next IFD.
    let payload = [b"Exif\0\0".as_slice(), &tiff].concat();
    let len = u16::try_from(payload.len() + 2).expect("a few dozen bytes");
    [[0xFF, 0xE1].as_slice(), &len.to_be_bytes(), &payload].concat()
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, ImageFormat, Luma, LumaA, Rgb};

    fn encode(img: DynamicImage, format: ImageFormat) -> Vec<u8> {
        let mut buf = Cursor::new(Vec::new());
        img.write_to(&mut buf, format).unwrap();
        buf.into_inner()
    }

    #[test]
    fn grey_sixteen_bit_and_transparent_pngs_become_rgb() {
        let grey16: ImageBuffer<Luma<u16>, _> =
            ImageBuffer::from_fn(40, 40, |x, _| Luma([if x < 20 { 0 } else { 65535 }]));
        let rgb = decode_photo(
            &encode(DynamicImage::ImageLuma16(grey16), ImageFormat::Png),
            PhotoLimits::default(),
        )
        .unwrap();
        assert_eq!(rgb.get_pixel(0, 0), &Rgb([0, 0, 0]));
        assert_eq!(rgb.get_pixel(39, 0), &Rgb([255, 255, 255]));

        let la: ImageBuffer<LumaA<u8>, _> =
            ImageBuffer::from_fn(40, 40, |x, _| LumaA([0, if x < 20 { 0 } else { 255 }]));
        let rgb = decode_photo(
            &encode(DynamicImage::ImageLumaA8(la), ImageFormat::Png),
            PhotoLimits::default(),
        )
        .unwrap();
        assert_eq!(
            rgb.get_pixel(0, 0),
            &Rgb([255, 255, 255]),
            "transparent is composited onto white"
        );
        assert_eq!(rgb.get_pixel(39, 0), &Rgb([0, 0, 0]));
    }

    #[test]
    fn exif_orientation_is_applied() {
        use image::ImageEncoder;
        use image::codecs::jpeg::JpegEncoder;
        // 60 wide, 40 high, left half black, right half white.
        let img = RgbImage::from_fn(
            60,
            40,
            |x, _| if x < 30 { Rgb([0, 0, 0]) } else { Rgb([255, 255, 255]) },
        );
        // A minimal big-endian TIFF block with one entry: Orientation = 6 (rotate 90° clockwise).
        let exif: Vec<u8> = [
            &b"MM\x00\x2a\x00\x00\x00\x08"[..],
            &[
                0x00, 0x01, 0x01, 0x12, 0x00, 0x03, 0x00, 0x00, 0x00, 0x01, 0x00, 0x06, 0x00, 0x00,
            ],
            &[0x00, 0x00, 0x00, 0x00],
        ]
        .concat();
        let mut buf = Vec::new();
        let mut enc = JpegEncoder::new_with_quality(&mut buf, 95);
        enc.set_exif_metadata(exif).unwrap();
        enc.write_image(img.as_raw(), 60, 40, image::ExtendedColorType::Rgb8)
            .unwrap();
        let rgb = decode_photo(&buf, PhotoLimits::default()).unwrap();
        assert_eq!(rgb.dimensions(), (40, 60), "portrait after rotation");
        // Rotating clockwise puts the original left (black) half on top.
        assert!(rgb.get_pixel(20, 5)[0] < 30 && rgb.get_pixel(20, 55)[0] > 225);
    }

    #[test]
    fn bad_input_is_refused_with_a_reason() {
        let limits = PhotoLimits::default();
        assert!(matches!(decode_photo(&[], limits), Err(PhotoError::Empty)));
        assert!(matches!(
            decode_photo(b"hello, not an image", limits),
            Err(PhotoError::UnknownFormat)
        ));
        let png = encode(DynamicImage::ImageRgb8(RgbImage::new(64, 64)), ImageFormat::Png);
        assert!(matches!(
            decode_photo(&png[..png.len() / 2], limits),
            Err(PhotoError::Decode(_))
        ));
        let noise = RgbImage::from_fn(64, 64, |x, y| {
            Rgb([(x * 37 % 251) as u8, (y * 91 % 241) as u8, ((x * y) % 255) as u8])
        });
        let jpeg = encode(DynamicImage::ImageRgb8(noise), ImageFormat::Jpeg);
        assert!(decode_photo(&jpeg, limits).is_ok());
        assert!(matches!(
            decode_photo(&jpeg[..jpeg.len() * 2 / 3], limits),
            Err(PhotoError::Decode(_))
        ));
        let tiny = encode(DynamicImage::ImageRgb8(RgbImage::new(1, 1)), ImageFormat::Png);
        assert!(matches!(
            decode_photo(&tiny, limits),
            Err(PhotoError::TooSmall {
                width: 1,
                height: 1,
                ..
            })
        ));
        assert_eq!(
            photo_size(&jpeg).unwrap(),
            decode_photo(&jpeg, limits).unwrap().dimensions()
        );
        assert!(matches!(
            photo_size(b"hello, not an image"),
            Err(PhotoError::UnknownFormat)
        ));
        let small_limit = PhotoLimits {
            max_pixels: 1000,
            ..limits
        };
        assert!(matches!(
            decode_photo(&png, small_limit),
            Err(PhotoError::TooLarge { pixels: 4096, .. })
        ));
    }

    #[test]
    fn an_oversized_header_is_refused_before_decoding() {
        // A PNG header claiming 100000×100000 pixels with no pixel data behind it.
        let mut png = encode(DynamicImage::ImageRgb8(RgbImage::new(64, 64)), ImageFormat::Png);
        png[16..20].copy_from_slice(&100_000u32.to_be_bytes());
        png[20..24].copy_from_slice(&100_000u32.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        assert!(matches!(
            decode_photo(&png, PhotoLimits::default()),
            Err(PhotoError::TooLarge {
                width: 100_000,
                height: 100_000,
                ..
            })
        ));
    }

    /// CRC-32 (IEEE) as PNG chunks use it.
    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    #[test]
    fn kept_photos_lose_their_metadata_but_not_their_orientation_or_pixels() {
        use image::ImageEncoder;
        use image::codecs::jpeg::JpegEncoder;
        let img = RgbImage::from_fn(60, 40, |x, y| Rgb([(x * 4) as u8, (y * 6) as u8, 128]));
        // EXIF: Orientation = 6 and Make = "SECRETCAM" (what a camera writes
        // beside GPS), big-endian TIFF, the string after the IFD.
        let mut exif = b"MM\x00\x2a\x00\x00\x00\x08\x00\x02".to_vec();
        exif.extend([0x01, 0x12, 0x00, 0x03, 0x00, 0x00, 0x00, 0x01, 0x00, 0x06, 0x00, 0x00]);
        exif.extend([0x01, 0x0F, 0x00, 0x02, 0x00, 0x00, 0x00, 0x0A, 0x00, 0x00, 0x00, 0x26]);
        exif.extend([0, 0, 0, 0]);
        exif.extend(b"SECRETCAM\0");
        let mut jpeg = Vec::new();
        let mut enc = JpegEncoder::new_with_quality(&mut jpeg, 95);
        enc.set_exif_metadata(exif).unwrap();
        enc.write_image(img.as_raw(), 60, 40, image::ExtendedColorType::Rgb8)
            .unwrap();
        // A comment segment after SOI, as editors write them.
        let comment = [&[0xFF, 0xFE, 0x00, 0x0C][..], b"a comment!"].concat();
        let jpeg = [&jpeg[..2], &comment, &jpeg[2..]].concat();
        let has = |hay: &[u8], needle: &[u8]| hay.windows(needle.len()).any(|w| w == needle);
        assert!(has(&jpeg, b"SECRETCAM") && has(&jpeg, b"a comment!"));

        let kept = without_metadata(&jpeg, PhotoLimits::default()).unwrap();
        assert!(
            !has(&kept, b"SECRETCAM") && !has(&kept, b"a comment!"),
            "the metadata is gone"
        );
        let (before, after) = (
            decode_photo(&jpeg, PhotoLimits::default()).unwrap(),
            decode_photo(&kept, PhotoLimits::default()).unwrap(),
        );
        assert_eq!(after.dimensions(), (40, 60), "still turned upright");
        assert_eq!(before, after, "the same pixels: the compressed data is untouched");
        let scan = |b: &[u8]| b.windows(2).position(|w| w == [0xFF, 0xDA]).map(|i| b[i..].to_vec());
        assert_eq!(scan(&kept), scan(&jpeg), "from the first scan on, byte for byte");

        // Upright: no EXIF segment at all.
        let mut plain = Vec::new();
        JpegEncoder::new_with_quality(&mut plain, 90)
            .write_image(img.as_raw(), 60, 40, image::ExtendedColorType::Rgb8)
            .unwrap();
        let plain = [&plain[..2], &comment, &plain[2..]].concat();
        let kept = without_metadata(&plain, PhotoLimits::default()).unwrap();
        assert!(!has(&kept, b"Exif") && !has(&kept, b"a comment!"));
        assert_eq!(
            decode_photo(&kept, PhotoLimits::default()).unwrap(),
            decode_photo(&plain, PhotoLimits::default()).unwrap()
        );

        // Another format is kept as its pixels in PNG.
        let bmp = encode(DynamicImage::ImageRgb8(img.clone()), ImageFormat::Bmp);
        let kept = without_metadata(&bmp, PhotoLimits::default()).unwrap();
        assert!(kept.starts_with(b"\x89PNG"));
        assert_eq!(decode_photo(&kept, PhotoLimits::default()).unwrap(), img);
        assert!(
            without_metadata(&[0xFF, 0xD8, 0xFF, 0xE1, 0xFF], PhotoLimits::default()).is_err(),
            "a broken JPEG is an error"
        );
    }
}
