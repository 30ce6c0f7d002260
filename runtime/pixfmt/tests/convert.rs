//! Every conversion against a reference written from the format's definition in another way:
//! packed formats by packing known values (a bit writer, not an unpacker), Bayer by the mean
//! of each colour's neighbours in the 3x3 window (no case analysis), YUYV by the BT.601
//! formula in floating point. Seeded random frames, odd sizes and strides with padding.

use pixfmt::{BayerOrder, Format, Output, PixError, convert};

/// A small seeded generator (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

const SIZES: [(usize, usize); 4] = [(1, 1), (7, 5), (16, 3), (33, 9)];

/// Values of `bits` bits, `w` x `h`.
fn values(rng: &mut Rng, w: usize, h: usize, bits: u32) -> Vec<u16> {
    (0..w * h).map(|_| (rng.next() & ((1 << bits) - 1)) as u16).collect()
}

/// Packs one row as `format` does, by its definition.
fn pack_row(format: Format, v: &[u16]) -> Vec<u8> {
    match format {
        Format::Mono8 => v.iter().map(|&x| x as u8).collect(),
        Format::Mono10 | Format::Mono12 | Format::Mono16 => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Format::Mono10p | Format::Mono12p => {
            // A bit writer: value after value, least significant bit first.
            let bits = format.bits() as usize;
            let mut out = vec![0u8; (bits * v.len()).div_ceil(8)];
            for (i, &x) in v.iter().enumerate() {
                for b in 0..bits {
                    if x >> b & 1 == 1 {
                        let at = i * bits + b;
                        out[at / 8] |= 1 << (at % 8);
                    }
                }
            }
            out
        }
        Format::Mono10Packed | Format::Mono12Packed => {
            // GigE Vision: byte 0 = pixel 0 >> low, byte 2 = pixel 1 >> low, byte 1 = the low
            // bits of pixel 0 in bits 0-3 and of pixel 1 in bits 4-7.
            let low = format.bits() - 8;
            let mut out = Vec::new();
            for pair in v.chunks(2) {
                let (a, b) = (pair[0], pair.get(1).copied().unwrap_or(0));
                let mask = (1 << low) - 1;
                out.extend([(a >> low) as u8, ((a & mask) | (b & mask) << 4) as u8, (b >> low) as u8]);
            }
            out.truncate(format.row_bytes(v.len()));
            out
        }
        _ => unreachable!(),
    }
}

/// `rows` laid out with `pad` bytes after each.
fn with_stride(rows: &[Vec<u8>], pad: usize) -> (Vec<u8>, usize) {
    let stride = rows[0].len() + pad;
    let mut buf = Vec::new();
    for r in rows {
        buf.extend_from_slice(r);
        buf.extend(std::iter::repeat_n(0xEE, pad));
    }
    (buf, stride)
}

#[test]
fn grey_formats_unpack_and_scale_as_defined() {
    let mut rng = Rng(1);
    for format in Format::ALL.into_iter().filter(|f| !f.colour() && *f != Format::Yuyv) {
        for (w, h) in SIZES {
            let bits = format.bits();
            let v = values(&mut rng, w, h, bits);
            let rows: Vec<Vec<u8>> = v.chunks(w).map(|r| pack_row(format, r)).collect();
            assert_eq!(rows[0].len(), format.row_bytes(w), "{format} row of {w}");
            for pad in [0, 3] {
                let (src, stride) = with_stride(&rows, pad);
                let mut g8 = vec![0; w * h];
                convert(format, &src, w, h, stride, Output::Grey8(&mut g8)).unwrap();
                let want: Vec<u8> = v.iter().map(|&x| (x >> (bits - 8)) as u8).collect();
                assert_eq!(g8, want, "{format} {w}x{h} to 8 bits, pad {pad}");
                let mut g16 = vec![0; w * h];
                convert(format, &src, w, h, stride, Output::Grey16(&mut g16)).unwrap();
                for (i, (&got, &x)) in g16.iter().zip(&v).enumerate() {
                    assert_eq!(got >> (16 - bits), x, "{format} pixel {i} to 16 bits: top bits");
                    let full = ((1u32 << bits) - 1) as u16;
                    assert_eq!(got == 0xFFFF, x == full, "{format} pixel {i}: white is 0xFFFF");
                    assert_eq!(got == 0, x == 0, "{format} pixel {i}: black is 0");
                }
                let mut rgb = vec![0; 3 * w * h];
                convert(format, &src, w, h, stride, Output::Rgb8(&mut rgb)).unwrap();
                assert!(rgb.chunks(3).zip(&want).all(|(p, &g)| p == [g, g, g]), "{format} to RGB");
            }
        }
    }
}

/// The mean, rounded half up, of the pixels of colour `ch` in the 3x3 window around (x, y),
/// the frame mirrored at its edges (row -1 is row 1).
fn window_mean(order: BayerOrder, m: &[u8], w: usize, h: usize, x: usize, y: usize, ch: usize) -> u8 {
    let mirror = |i: isize, n: usize| {
        if i < 0 {
            1
        } else if i as usize >= n {
            n - 2
        } else {
            i as usize
        }
    };
    let (mut sum, mut n) = (0u32, 0u32);
    for dy in -1..=1isize {
        for dx in -1..=1isize {
            let (xx, yy) = (x as isize + dx, y as isize + dy);
            // The colour of a mirrored pixel is that of where it lies in the extended mosaic.
            if order.channel(xx.rem_euclid(2) as usize, yy.rem_euclid(2) as usize) == ch {
                sum += m[mirror(yy, h) * w + mirror(xx, w)] as u32;
                n += 1;
            }
        }
    }
    // Own colour: the pixel itself (the window's only one of that colour at the centre).
    if order.channel(x, y) == ch {
        return m[y * w + x];
    }
    ((sum + n / 2) / n) as u8
}

#[test]
fn bayer_demosaics_as_the_mean_of_each_colours_neighbours() {
    let mut rng = Rng(2);
    for order in [BayerOrder::Rg, BayerOrder::Gb, BayerOrder::Gr, BayerOrder::Bg] {
        let format = Format::Bayer(order);
        for (w, h) in [(2, 2), (7, 5), (16, 3), (33, 9)] {
            let m: Vec<u8> = (0..w * h).map(|_| rng.next() as u8).collect();
            let rows: Vec<Vec<u8>> = m.chunks(w).map(|r| r.to_vec()).collect();
            let (src, stride) = with_stride(&rows, 5);
            let mut rgb = vec![0; 3 * w * h];
            convert(format, &src, w, h, stride, Output::Rgb8(&mut rgb)).unwrap();
            let mut grey = vec![0; w * h];
            convert(format, &src, w, h, stride, Output::Grey8(&mut grey)).unwrap();
            for y in 0..h {
                for x in 0..w {
                    let want: [u8; 3] = std::array::from_fn(|ch| window_mean(order, &m, w, h, x, y, ch));
                    let i = y * w + x;
                    assert_eq!(rgb[3 * i..3 * i + 3], want, "{format} {w}x{h} at ({x}, {y})");
                    assert_eq!(grey[i], pixfmt::luma(want[0], want[1], want[2]), "{format} luma at ({x}, {y})");
                }
            }
        }
    }
}

#[test]
fn yuyv_converts_by_bt601() {
    let mut rng = Rng(3);
    let (w, h) = (10, 3);
    let src: Vec<u8> = (0..2 * w * h).map(|_| rng.next() as u8).collect();
    let mut rgb = vec![0; 3 * w * h];
    convert(Format::Yuyv, &src, w, h, 2 * w, Output::Rgb8(&mut rgb)).unwrap();
    let mut grey = vec![0; w * h];
    convert(Format::Yuyv, &src, w, h, 2 * w, Output::Grey8(&mut grey)).unwrap();
    for i in 0..w * h {
        let pair = &src[i / 2 * 4..i / 2 * 4 + 4];
        let (y, u, v) = (pair[(i % 2) * 2] as f64, pair[1] as f64 - 128.0, pair[3] as f64 - 128.0);
        let c = 1.164 * (y - 16.0);
        let want = [c + 1.596 * v, c - 0.392 * u - 0.813 * v, c + 2.017 * u].map(|x| x.clamp(0.0, 255.0));
        for ch in 0..3 {
            let got = rgb[3 * i + ch] as f64;
            assert!((got - want[ch]).abs() <= 1.0, "pixel {i} channel {ch}: {got} against {:.2}", want[ch]);
        }
        assert_eq!(grey[i], pair[(i % 2) * 2], "pixel {i}: grey is Y");
    }
}

#[test]
fn rgb_passes_and_turns_to_luma() {
    let src: Vec<u8> = (0..3 * 6 * 2).map(|i| (i * 37 % 256) as u8).collect();
    let mut rgb = vec![0; 36];
    convert(Format::Rgb8, &src, 6, 2, 18, Output::Rgb8(&mut rgb)).unwrap();
    assert_eq!(rgb, src);
    let mut grey = vec![0; 12];
    convert(Format::Rgb8, &src, 6, 2, 18, Output::Grey8(&mut grey)).unwrap();
    assert!(grey.iter().zip(src.chunks(3)).all(|(&g, p)| g == pixfmt::luma(p[0], p[1], p[2])));
}

#[test]
fn short_buffers_and_bad_sizes_are_refused_precisely() {
    let mut out = vec![0; 16];
    let e = convert(Format::Mono12p, &[0; 23], 16, 1, 24, Output::Grey8(&mut out)).unwrap_err();
    assert_eq!(
        e,
        PixError::ShortSource { format: Format::Mono12p, width: 16, height: 1, stride: 24, need: 24, got: 23 }
    );
    assert!(e.to_string().contains("Mono12p 16x1"), "{e}");
    let e = convert(Format::Mono16, &[0; 64], 16, 1, 31, Output::Grey8(&mut out)).unwrap_err();
    assert!(matches!(e, PixError::ShortStride { row: 32, stride: 31, .. }), "{e:?}");
    let e = convert(Format::Mono8, &[0; 16], 16, 1, 16, Output::Grey8(&mut out[..15])).unwrap_err();
    assert!(matches!(e, PixError::Destination { need: 16, got: 15, .. }), "{e:?}");
    let e = convert(Format::Bayer(BayerOrder::Rg), &[0; 16], 16, 1, 16, Output::Grey8(&mut out)).unwrap_err();
    assert!(matches!(e, PixError::Size { .. }), "{e:?}");
    let e = convert(Format::Yuyv, &[0; 30], 15, 1, 30, Output::Grey8(&mut out[..15])).unwrap_err();
    assert!(matches!(e, PixError::Size { .. }), "{e:?}");
}

#[test]
fn names_and_codes_round_trip() {
    for f in Format::ALL {
        assert_eq!(Format::from_name(f.name()), Some(f));
        assert_eq!(Format::from_pfnc(f.pfnc()), Some(f));
    }
    assert_eq!(Format::from_name("RGB8Packed"), Some(Format::Rgb8));
    assert_eq!(Format::from_name("Mono14"), None);
}
