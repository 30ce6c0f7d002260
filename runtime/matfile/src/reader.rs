//! Parsing of the level-5 element stream.

use crate::error::MatError;
use crate::value::{Class, NumericArray, StructArray, Value};
use flate2::read::ZlibDecoder;
use std::io::Read;
use std::path::Path;

/// Most bytes one compressed element may inflate to; beyond this the file is refused.
pub const MAX_DECOMPRESSED: usize = 1 << 30;
/// Deepest nesting of cells and structs accepted.
const MAX_DEPTH: usize = 32;

const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_INT16: u32 = 3;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_SINGLE: u32 = 7;
const MI_DOUBLE: u32 = 9;
const MI_INT64: u32 = 12;
const MI_UINT64: u32 = 13;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const MI_UTF8: u32 = 16;
const MI_UTF16: u32 = 17;

/// The variables of a `.mat` file, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct MatFile {
    /// (name, value) pairs.
    pub variables: Vec<(String, Value)>,
}

impl MatFile {
    /// The variable called `name`.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.variables.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

/// Reads and parses a `.mat` file.
pub fn read_file(path: &Path) -> Result<MatFile, MatError> {
    parse(&std::fs::read(path)?)
}

/// A byte slice with the file's byte order and its offset in the file (for messages).
#[derive(Clone, Copy)]
struct Buf<'a> {
    bytes: &'a [u8],
    base: usize,
    big: bool,
}

/// One data element: its type, its data, and where the data starts in the file.
struct Element<'a> {
    ty: u32,
    data: Buf<'a>,
    offset: usize,
}

impl<'a> Buf<'a> {
    fn u32_at(&self, i: usize) -> u32 {
        let b: [u8; 4] = self.bytes[i..i + 4].try_into().unwrap();
        if self.big { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) }
    }

    fn sub(&self, start: usize, len: usize) -> Buf<'a> {
        Buf { bytes: &self.bytes[start..start + len], base: self.base + start, big: self.big }
    }

    /// The element at `pos` and the position of the next one.
    fn element(&self, pos: usize) -> Result<(Element<'a>, usize), MatError> {
        let left = self.bytes.len() - pos;
        if left < 8 {
            return Err(MatError::Truncated { offset: self.base + pos, needed: 8, available: left });
        }
        let first = self.u32_at(pos);
        if first >> 16 != 0 {
            // Small data element: type and length share the first word, data in the second.
            let (ty, n) = (first & 0xffff, (first >> 16) as usize);
            if n > 4 {
                return Err(MatError::Malformed {
                    offset: self.base + pos,
                    what: format!("small element claims {n} bytes, at most 4 fit"),
                });
            }
            return Ok((Element { ty, data: self.sub(pos + 4, n), offset: self.base + pos }, pos + 8));
        }
        let n = self.u32_at(pos + 4) as usize;
        if n > left - 8 {
            return Err(MatError::Truncated { offset: self.base + pos, needed: n + 8, available: left });
        }
        let next =
            if first == MI_COMPRESSED { pos + 8 + n } else { (pos + 8 + n.div_ceil(8) * 8).min(self.bytes.len()) };
        Ok((Element { ty: first, data: self.sub(pos + 8, n), offset: self.base + pos }, next))
    }
}

/// Parses the bytes of a `.mat` file.
pub fn parse(bytes: &[u8]) -> Result<MatFile, MatError> {
    if bytes.len() < 128 {
        return Err(MatError::NotMat("shorter than the 128-byte header"));
    }
    if !bytes.starts_with(b"MATLAB 5.0") {
        return Err(MatError::NotMat("header text does not start with 'MATLAB 5.0'"));
    }
    let big = match &bytes[126..128] {
        b"IM" => false,
        b"MI" => true,
        _ => return Err(MatError::NotMat("byte-order mark at offset 126 is neither 'IM' nor 'MI'")),
    };
    let buf = Buf { bytes, base: 0, big };
    let mut variables = Vec::new();
    let mut pos = 128;
    while pos < bytes.len() {
        let (el, next) = buf.element(pos)?;
        let (name, value) = match el.ty {
            MI_COMPRESSED => {
                let inflated = inflate(&el)?;
                let inner = Buf { bytes: &inflated, base: el.data.base, big };
                let (el, _) = inner.element(0)?;
                matrix_element(&el, 0)?
            }
            MI_MATRIX => matrix_element(&el, 0)?,
            t => {
                return Err(MatError::BadType {
                    offset: el.offset,
                    found: t,
                    context: "a top-level variable must be miMATRIX or miCOMPRESSED",
                });
            }
        };
        variables.push((name, value));
        pos = next;
    }
    Ok(MatFile { variables })
}

fn inflate(el: &Element<'_>) -> Result<Vec<u8>, MatError> {
    let mut out = Vec::new();
    ZlibDecoder::new(el.data.bytes)
        .take(MAX_DECOMPRESSED as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| MatError::Decompress { offset: el.offset, reason: e.to_string() })?;
    if out.len() > MAX_DECOMPRESSED {
        return Err(MatError::Decompress {
            offset: el.offset,
            reason: format!("inflates to more than {MAX_DECOMPRESSED} bytes"),
        });
    }
    Ok(out)
}

fn expect_type(el: &Element<'_>, types: &[u32], context: &'static str) -> Result<(), MatError> {
    if types.contains(&el.ty) { Ok(()) } else { Err(MatError::BadType { offset: el.offset, found: el.ty, context }) }
}

/// Element values as i64 (for dimensions and lengths).
fn ints(el: &Element<'_>, context: &'static str) -> Result<Vec<i64>, MatError> {
    expect_type(el, &[MI_INT32, MI_UINT32, MI_INT16, MI_UINT16, MI_INT8, MI_UINT8], context)?;
    Ok(numbers(el)?.into_iter().map(|v| v as i64).collect())
}

/// Element values widened to f64.
fn numbers(el: &Element<'_>) -> Result<Vec<f64>, MatError> {
    let d = el.data;
    let size = match el.ty {
        MI_INT8 | MI_UINT8 | MI_UTF8 => 1,
        MI_INT16 | MI_UINT16 | MI_UTF16 => 2,
        MI_INT32 | MI_UINT32 | MI_SINGLE => 4,
        MI_DOUBLE | MI_INT64 | MI_UINT64 => 8,
        t => return Err(MatError::BadType { offset: el.offset, found: t, context: "expected a numeric data type" }),
    };
    if !d.bytes.len().is_multiple_of(size) {
        return Err(MatError::Malformed {
            offset: el.offset,
            what: format!("{} data bytes is not a multiple of the {size}-byte element size", d.bytes.len()),
        });
    }
    let big = d.big;
    Ok(d.bytes
        .chunks_exact(size)
        .map(|c| {
            let mut b = [0u8; 8];
            if big {
                b[..size].copy_from_slice(c);
                b[..size].reverse();
            } else {
                b[..size].copy_from_slice(c);
            }
            let u = u64::from_le_bytes(b);
            match el.ty {
                MI_INT8 => u as u8 as i8 as f64,
                MI_UINT8 | MI_UTF8 => u as u8 as f64,
                MI_INT16 => u as u16 as i16 as f64,
                MI_UINT16 | MI_UTF16 => u as u16 as f64,
                MI_INT32 => u as u32 as i32 as f64,
                MI_UINT32 => u as u32 as f64,
                MI_SINGLE => f32::from_bits(u as u32) as f64,
                MI_DOUBLE => f64::from_bits(u),
                MI_INT64 => u as i64 as f64,
                _ => u as f64,
            }
        })
        .collect())
}

/// Sub-elements of a matrix, read in order.
struct Parts<'a> {
    buf: Buf<'a>,
    pos: usize,
    owner: usize,
}

impl<'a> Parts<'a> {
    fn next(&mut self, what: &'static str) -> Result<Element<'a>, MatError> {
        if self.pos >= self.buf.bytes.len() {
            return Err(MatError::Malformed { offset: self.owner, what: format!("matrix ends before its {what}") });
        }
        let (el, next) = self.buf.element(self.pos)?;
        self.pos = next;
        Ok(el)
    }
}

/// A miMATRIX element: its name and value.
fn matrix_element(el: &Element<'_>, depth: usize) -> Result<(String, Value), MatError> {
    expect_type(el, &[MI_MATRIX], "expected miMATRIX")?;
    if depth > MAX_DEPTH {
        return Err(MatError::Malformed {
            offset: el.offset,
            what: format!("cells and structs nested deeper than {MAX_DEPTH}"),
        });
    }
    if el.data.bytes.is_empty() {
        // An empty miMATRIX stands for an empty array, e.g. an unset cell.
        return Ok((
            String::new(),
            Value::Numeric(NumericArray { class: Class::Double, logical: false, dims: vec![0, 0], data: vec![] }),
        ));
    }
    let mut parts = Parts { buf: el.data, pos: 0, owner: el.offset };
    let flags_el = parts.next("array flags")?;
    let flags = ints(&flags_el, "array flags must be miUINT32")?;
    let Some(&flags) = flags.first() else {
        return Err(MatError::Malformed { offset: flags_el.offset, what: "empty array flags".into() });
    };
    let (class_code, complex, logical) = ((flags & 0xff) as u8, flags & 0x800 != 0, flags & 0x200 != 0);
    let dims_el = parts.next("dimensions")?;
    let dims = ints(&dims_el, "dimensions must be miINT32")?;
    if dims.len() < 2 || dims.iter().any(|&d| d < 0) {
        return Err(MatError::Malformed {
            offset: dims_el.offset,
            what: format!("dimensions {dims:?}: expected at least two non-negative sizes"),
        });
    }
    let dims: Vec<usize> = dims.into_iter().map(|d| d as usize).collect();
    let count = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| MatError::Malformed { offset: dims_el.offset, what: format!("dimensions {dims:?} overflow") })?;
    let name_el = parts.next("name")?;
    expect_type(&name_el, &[MI_INT8, MI_UINT8, MI_UTF8], "array name must be miINT8")?;
    let name = String::from_utf8_lossy(name_el.data.bytes).into_owned();
    let value = match class_code {
        1 => {
            // Each cell is a whole miMATRIX, so a count beyond the bytes left is a lie.
            if count > parts.buf.bytes.len() / 8 {
                return Err(MatError::Malformed {
                    offset: el.offset,
                    what: format!("{count} cells cannot fit in {} bytes", parts.buf.bytes.len()),
                });
            }
            let mut items = Vec::with_capacity(count);
            for _ in 0..count {
                let item = parts.next("cells")?;
                items.push(matrix_element(&item, depth + 1)?.1);
            }
            Value::Cell { dims, items }
        }
        2 => {
            let len_el = parts.next("field name length")?;
            let len = ints(&len_el, "field name length must be miINT32")?.first().copied().unwrap_or(0);
            let names_el = parts.next("field names")?;
            expect_type(&names_el, &[MI_INT8, MI_UINT8], "field names must be miINT8")?;
            if len <= 0 || names_el.data.bytes.len() % len as usize != 0 {
                return Err(MatError::Malformed {
                    offset: names_el.offset,
                    what: format!(
                        "{} bytes of field names is not a multiple of the name length {len}",
                        names_el.data.bytes.len()
                    ),
                });
            }
            let fields: Vec<String> = names_el
                .data
                .bytes
                .chunks_exact(len as usize)
                .map(|c| String::from_utf8_lossy(&c[..c.iter().position(|&b| b == 0).unwrap_or(c.len())]).into_owned())
                .collect();
            let total =
                count.checked_mul(fields.len()).filter(|&t| t <= parts.buf.bytes.len() / 8).ok_or_else(|| {
                    MatError::Malformed {
                        offset: el.offset,
                        what: format!(
                            "{count} elements of {} fields cannot fit in {} bytes",
                            fields.len(),
                            parts.buf.bytes.len()
                        ),
                    }
                })?;
            let mut values = Vec::with_capacity(total);
            for _ in 0..total {
                let item = parts.next("struct fields")?;
                values.push(matrix_element(&item, depth + 1)?.1);
            }
            Value::Struct(StructArray { dims, fields, values })
        }
        4 => {
            let data = parts.next("characters")?;
            let codes = numbers(&data)?;
            let text = codes.iter().map(|&c| char::from_u32(c as u32).unwrap_or('\u{fffd}')).collect();
            Value::Char { dims, text }
        }
        3 => return Err(MatError::Unsupported { offset: el.offset, class: 3, name: "object" }),
        5 => return Err(MatError::Unsupported { offset: el.offset, class: 5, name: "sparse" }),
        c => {
            let class = Class::from_code(c).ok_or(MatError::Unsupported {
                offset: el.offset,
                class: c,
                name: "unknown class",
            })?;
            if complex {
                return Err(MatError::Unsupported { offset: el.offset, class: c, name: "complex numeric" });
            }
            let real = parts.next("real part")?;
            let data = numbers(&real)?;
            if data.len() != count {
                return Err(MatError::Malformed {
                    offset: real.offset,
                    what: format!("{} values for dimensions {dims:?} ({count} expected)", data.len()),
                });
            }
            Value::Numeric(NumericArray { class, logical, dims, data })
        }
    };
    Ok((name, value))
}
