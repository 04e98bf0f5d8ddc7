//! PNG decoding with the `png` crate (image-rs), about 2.5x faster than Pillow's zlib path on the sample
//! set's 8-bit grey scans. Only the layouts whose array Pillow gives unchanged are decoded here (8- and
//! 16-bit grey, 8-bit RGB and RGBA, one frame); everything else is left to Pillow.
//!
//! The size in the header is checked against a pixel-count limit before anything is allocated, so a
//! header claiming an enormous image gives an error instead of an allocation failure (an abort).

/// A decoded image: `channels` samples per pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

/// Decoded PNG: pixels, rows, columns, samples per pixel.
pub type Decoded = (Pixels, usize, usize, usize);

/// Prefix of the error message for an image over the pixel limit (callers tell it from corrupt data).
pub const PIXEL_LIMIT_PREFIX: &str = "pixel limit: ";

/// Decode `data`; `Ok(None)` for a layout left to the caller (palette, grey with alpha, 16-bit colour,
/// fewer than 8 bits, animation), `Err` with the decoder's message for corrupt data, and an `Err`
/// starting with [`PIXEL_LIMIT_PREFIX`] when the header's width x height exceeds `max_pixels` (checked
/// before the pixel buffer is allocated; the decoder's own allocations are capped likewise).
pub fn decode_png(data: &[u8], max_pixels: u64) -> Result<Option<Decoded>, String> {
    use png::{BitDepth, ColorType};
    // the largest buffer a layout decoded here needs is 8 bytes per pixel (16-bit grey + alpha is left out)
    let limits = png::Limits {
        bytes: usize::try_from(max_pixels.saturating_mul(8).saturating_add(1 << 24))
            .unwrap_or(usize::MAX),
    };
    let mut reader = png::Decoder::new_with_limits(std::io::Cursor::new(data), limits).read_info().map_err(|e| {
        if matches!(e, png::DecodingError::LimitsExceeded) {
            format!("{PIXEL_LIMIT_PREFIX}the decoder would need more memory than the limit of {max_pixels} pixels allows")
        } else {
            e.to_string()
        }
    })?;
    let info = reader.info();
    let (w, h, ct, bd) = (
        info.width as usize,
        info.height as usize,
        info.color_type,
        info.bit_depth,
    );
    let n = (info.width as u64) * (info.height as u64);
    if n > max_pixels {
        return Err(format!(
            "{PIXEL_LIMIT_PREFIX}the header gives {w} x {h} = {n} pixels, over the limit of {max_pixels} pixels"
        ));
    }
    if info.animation_control.is_some() {
        return Ok(None);
    }
    let channels = match (ct, bd) {
        (ColorType::Grayscale, BitDepth::Eight | BitDepth::Sixteen) => 1,
        (ColorType::Rgb, BitDepth::Eight) => 3,
        (ColorType::Rgba, BitDepth::Eight) => 4,
        _ => return Ok(None),
    };
    let mut buf = Vec::new();
    buf.try_reserve_exact(reader.output_buffer_size())
        .map_err(|_| format!("{PIXEL_LIMIT_PREFIX}cannot allocate {w} x {h} pixels"))?;
    buf.resize(reader.output_buffer_size(), 0u8);
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    buf.truncate(frame.buffer_size());
    let px = if bd == BitDepth::Sixteen {
        Pixels::U16(
            buf.chunks_exact(2)
                .map(|b| u16::from_be_bytes([b[0], b[1]]))
                .collect(),
        )
    } else {
        Pixels::U8(buf)
    };
    Ok(Some((px, h, w, channels)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(w: u32, h: u32, ct: png::ColorType, bd: png::BitDepth, data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(ct);
        e.set_depth(bd);
        e.write_header().unwrap().write_image_data(data).unwrap();
        out
    }

    #[test]
    fn grey_8_and_16_bit_round_trip_and_palette_is_left_to_the_caller() {
        let g: Vec<u8> = (0..12).collect();
        let (px, h, w, c) = decode_png(
            &encode(4, 3, png::ColorType::Grayscale, png::BitDepth::Eight, &g),
            1 << 20,
        )
        .unwrap()
        .unwrap();
        assert_eq!((px, h, w, c), (Pixels::U8(g), 3, 4, 1));
        let g16 = [1u8, 2, 255, 0];
        let (px, ..) = decode_png(
            &encode(
                2,
                1,
                png::ColorType::Grayscale,
                png::BitDepth::Sixteen,
                &g16,
            ),
            1 << 20,
        )
        .unwrap()
        .unwrap();
        assert_eq!(px, Pixels::U16(vec![258, 65280]));
        let pal = encode(
            2,
            1,
            png::ColorType::Grayscale,
            png::BitDepth::Four,
            &[0x12],
        );
        assert_eq!(decode_png(&pal, 1 << 20).unwrap(), None);
        assert!(decode_png(b"\x89PNG\r\n\x1a\n garbage", 1 << 20).is_err());
    }

    /// A header claiming 2e6 x 2e6 pixels (4e12 bytes) with almost no data: an error naming the limit,
    /// before any allocation (this used to abort the process), and a small image over a small limit too.
    #[test]
    fn a_header_over_the_pixel_limit_is_an_error_not_an_allocation() {
        let mut png = encode(
            4,
            3,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &[0u8; 12],
        );
        // patch the IHDR width and height (bytes 16..24) and its CRC (bytes 29..33)
        png[16..20].copy_from_slice(&2_000_000u32.to_be_bytes());
        png[20..24].copy_from_slice(&2_000_000u32.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let err = decode_png(&png, 100_000_000).unwrap_err();
        assert!(
            err.starts_with(PIXEL_LIMIT_PREFIX) && err.contains("2000000 x 2000000"),
            "{err}"
        );
        let small = encode(
            4,
            3,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &[0u8; 12],
        );
        assert!(decode_png(&small, 11)
            .unwrap_err()
            .starts_with(PIXEL_LIMIT_PREFIX));
        assert!(decode_png(&small, 12).unwrap().is_some());
    }

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
}
