//! Motion JPEG frames decoded into a buffer made once.

use zune_core::bytestream::ZCursor;
use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;
use zune_jpeg::JpegDecoder;

/// Decodes one JPEG frame of `width` x `height` into `out` (grey or interleaved RGB, tightly
/// packed); a frame of another size, or one that does not decode, is refused with why.
///
/// ```
/// let mut out = vec![0u8; 16 * 8];
/// assert!(webcam::decode(b"not a jpeg", 16, 8, true, &mut out).is_err());
/// ```
pub fn decode(jpeg: &[u8], width: usize, height: usize, grey: bool, out: &mut [u8]) -> Result<(), String> {
    let space = if grey { ColorSpace::Luma } else { ColorSpace::RGB };
    let options = DecoderOptions::default().jpeg_set_out_colorspace(space);
    let mut d = JpegDecoder::new_with_options(ZCursor::new(jpeg), options);
    d.decode_headers().map_err(|e| format!("{e:?}"))?;
    let info = d.info().ok_or("no image information")?;
    if (info.width as usize, info.height as usize) != (width, height) {
        return Err(format!("{}x{}, not the {width}x{height} the device was set to", info.width, info.height));
    }
    let need = width * height * if grey { 1 } else { 3 };
    if out.len() != need {
        return Err(format!("a buffer of {} bytes for a frame of {need}", out.len()));
    }
    d.decode_into(out).map_err(|e| format!("{e:?}"))
}
