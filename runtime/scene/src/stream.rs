//! Copies a frame's rows past the cache: a 4096x2160 frame is larger than the last-level
//! cache, so ordinary stores first read every line they write (read for ownership) and evict
//! what the next row needs; non-temporal stores write whole lines to memory directly, which
//! halves the traffic of the synthetic camera's copy of its paper.

/// Non-temporal copies on one thread, fenced when it is dropped: the stores are weakly ordered,
/// so whatever synchronises with this thread afterwards (rayon's join, a shared-memory
/// publish) sees the bytes only after the fence. One fence for many rows: each one waits for
/// the write-combining buffers to drain.
pub(crate) struct Stream(());

impl Stream {
    /// Copies made on this thread until the returned value is dropped.
    pub(crate) fn new() -> Self {
        Self(())
    }

    /// Copies `src` into `dst` (same length), with non-temporal stores on x86-64.
    pub(crate) fn copy(&self, dst: &mut [u8], src: &[u8]) {
        assert_eq!(dst.len(), src.len(), "streaming copy of equal lengths");
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{__m128i, _mm_loadu_si128, _mm_stream_si128};
            // Stores of 16 bytes must be aligned: the unaligned head and tail go the usual way.
            let head = dst.as_ptr().align_offset(16).min(dst.len());
            let body = (dst.len() - head) / 16 * 16;
            dst[..head].copy_from_slice(&src[..head]);
            for i in (head..head + body).step_by(16) {
                // SAFETY: i + 16 <= head + body <= len for both slices; the load is unaligned,
                // the store's address is 16-byte aligned (head aligns it, i steps by 16); SSE2
                // is part of x86-64.
                unsafe {
                    let v = _mm_loadu_si128(src.as_ptr().add(i).cast::<__m128i>());
                    _mm_stream_si128(dst.as_mut_ptr().add(i).cast::<__m128i>(), v);
                }
            }
            dst[head + body..].copy_from_slice(&src[head + body..]);
        }
        #[cfg(not(target_arch = "x86_64"))]
        dst.copy_from_slice(src);
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE is part of x86-64; the fence touches no memory.
        unsafe {
            std::arch::x86_64::_mm_sfence()
        };
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn copies_every_byte_at_every_alignment_and_length() {
        let src: Vec<u8> = (0..300u32).map(|i| (i * 37 % 251) as u8).collect();
        for start in 0..17 {
            for len in [0, 1, 15, 16, 17, 31, 64, 100, 283 - start] {
                let mut dst = vec![0u8; 300];
                super::Stream::new().copy(&mut dst[start..start + len], &src[start..start + len]);
                assert_eq!(dst[start..start + len], src[start..start + len], "start {start}, length {len}");
                assert!(dst[..start].iter().chain(&dst[start + len..]).all(|&b| b == 0), "nothing else written");
            }
        }
    }
}
