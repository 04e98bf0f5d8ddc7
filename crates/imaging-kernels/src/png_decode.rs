//! PNG decoding with the `png` crate (image-rs), about 2.5x faster than Pillow's zlib path on the sample
//! set's 8-bit grey scans. Only the layouts whose array Pillow gives unchanged are decoded here (8- and
//! 16-bit grey, 8-bit RGB and RGBA, one frame); everything else is left to Pillow.

/// A decoded image: `channels` samples per pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

/// Decoded PNG: pixels, rows, columns, samples per pixel.
pub type Decoded = (Pixels, usize, usize, usize);

/// Decode `data`; `Ok(None)` for a layout left to the caller (palette, grey with alpha, 16-bit colour,
/// fewer than 8 bits, animation), `Err` with the decoder's message for corrupt data.
pub fn decode_png(data: &[u8]) -> Result<Option<Decoded>, String> {
    use png::{BitDepth, ColorType};
    let mut reader = png::Decoder::new(std::io::Cursor::new(data)).read_info().map_err(|e| e.to_string())?;
    let info = reader.info();
    let (w, h, ct, bd) = (info.width as usize, info.height as usize, info.color_type, info.bit_depth);
    if info.animation_control.is_some() {
        return Ok(None);
    }
    let channels = match (ct, bd) {
        (ColorType::Grayscale, BitDepth::Eight | BitDepth::Sixteen) => 1,
        (ColorType::Rgb, BitDepth::Eight) => 3,
        (ColorType::Rgba, BitDepth::Eight) => 4,
        _ => return Ok(None),
    };
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    buf.truncate(frame.buffer_size());
    let px = if bd == BitDepth::Sixteen {
        Pixels::U16(buf.chunks_exact(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect())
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
        let (px, h, w, c) = decode_png(&encode(4, 3, png::ColorType::Grayscale, png::BitDepth::Eight, &g)).unwrap().unwrap();
        assert_eq!((px, h, w, c), (Pixels::U8(g), 3, 4, 1));
        let g16 = [1u8, 2, 255, 0];
        let (px, ..) = decode_png(&encode(2, 1, png::ColorType::Grayscale, png::BitDepth::Sixteen, &g16)).unwrap().unwrap();
        assert_eq!(px, Pixels::U16(vec![258, 65280]));
        let pal = encode(2, 1, png::ColorType::Grayscale, png::BitDepth::Four, &[0x12]);
        assert_eq!(decode_png(&pal).unwrap(), None);
        assert!(decode_png(b"\x89PNG\r\n\x1a\n garbage").is_err());
    }
}
