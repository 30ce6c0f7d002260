//! Parsers of command-line values shared by several commands.

/// `WxH`, e.g. `4096x2160`.
pub(crate) fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}`: expected WxH, e.g. 4096x2160"))?;
    let p = |v: &str| v.trim().parse::<usize>().map_err(|_| format!("`{s}`: `{v}` is not a whole number"));
    Ok((p(w)?, p(h)?))
}
