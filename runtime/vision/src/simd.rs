//! Which instruction-set form of each kernel runs: chosen at run time from the CPU, and capped
//! on request (`ravs bench vision --simd avx2` times the AVX2 forms on an AVX-512 machine).

use std::sync::atomic::{AtomicU8, Ordering};

/// Calls `$f::<R>(args)` with a window's radius `$r` as the constant `R` where it is 1..=9 (a
/// Gaussian's σ up to about 3.4), and `R = 0` (the radius taken at run time) beyond. Called once
/// per row: with the radius constant, a window's taps unroll, its weights stay in registers and
/// one check of its extent proves the taps in bounds. Dispatched per block of taps (a jump
/// through a table) or taken at run time (a loop, and a check per tap), the Harris pass cost
/// 1.2x and the default Gaussian's horizontal pass 1.1x. `$f::<_, G>(args)` passes one
/// further const generic G after R.
macro_rules! by_radius {
    ($r:expr, $f:ident($($a:expr),* $(,)?)) => {
        by_radius!(@ $r, $f, [], ($($a),*))
    };
    ($r:expr, $f:ident::<_, $g:ident>($($a:expr),* $(,)?)) => {
        by_radius!(@ $r, $f, [$g], ($($a),*))
    };
    (@ $r:expr, $f:ident, [$($g:ident)?], $args:tt) => {
        match $r {
            1 => $f::<1 $(, $g)?> $args,
            2 => $f::<2 $(, $g)?> $args,
            3 => $f::<3 $(, $g)?> $args,
            4 => $f::<4 $(, $g)?> $args,
            5 => $f::<5 $(, $g)?> $args,
            6 => $f::<6 $(, $g)?> $args,
            7 => $f::<7 $(, $g)?> $args,
            8 => $f::<8 $(, $g)?> $args,
            9 => $f::<9 $(, $g)?> $args,
            _ => $f::<0 $(, $g)?> $args,
        }
    };
}

/// Defines `$form`: the function `$body` with these arguments, compiled for one instruction
/// set, `avx2` (with FMA, BMI1/2, LZCNT and POPCNT: what [`avx2`] checks) or `avx512` (F and BW
/// besides: what [`avx512`] checks). `$body` is `#[inline(always)]`, so that the compiler
/// vectorises it at that width; the caller checks the CPU before calling the form.
///
/// Several forms of one body take its signature once: `simd_form!(fn(args) -> ret = body;`
/// then each form's doc, instruction set and name, comma-separated, e.g. `avx2 name_256`; a
/// form may name a body of its own, e.g. `avx512 name_512 = body::<16>`.
macro_rules! simd_form {
    (fn $args:tt $(-> $ret:ty)? = $body:path; $($forms:tt)*) => {
        simd_form!(@each $args [$($ret)?] $body; $($forms)*);
    };
    (@each $args:tt [$($ret:ty)?] $body:path;) => {};
    (@each $args:tt [$($ret:ty)?] $body:path; $(#[$m:meta])* $isa:ident $form:ident = $own:path $(, $($rest:tt)*)?) => {
        simd_form!($isa, $(#[$m])* fn $form $args $(-> $ret)? = $own);
        simd_form!(@each $args [$($ret)?] $body; $($($rest)*)?);
    };
    (@each $args:tt [$($ret:ty)?] $body:path; $(#[$m:meta])* $isa:ident $form:ident $(, $($rest:tt)*)?) => {
        simd_form!($isa, $(#[$m])* fn $form $args $(-> $ret)? = $body);
        simd_form!(@each $args [$($ret)?] $body; $($($rest)*)?);
    };
    (avx2, $($rest:tt)*) => { simd_form!(@ "avx2,fma,bmi1,bmi2,lzcnt,popcnt", $($rest)*); };
    (avx512, $($rest:tt)*) => { simd_form!(@ "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt", $($rest)*); };
    (@ $features:literal, $(#[$m:meta])* fn $form:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $body:path) => {
        $(#[$m])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $form($($arg: $ty),*) $(-> $ret)? {
            $body($($arg),*)
        }
    };
}

/// The kernel forms, narrowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// Plain x86-64 (SSE2) or another architecture: what the compiler makes of the scalar code.
    Portable,
    /// AVX2 with FMA, BMI1/2, LZCNT and POPCNT (x86-64-v3 less F16C and MOVBE).
    Avx2,
    /// AVX-512 F and BW besides what AVX2 needs.
    Avx512,
}

impl SimdLevel {
    /// Every level, narrowest first.
    pub const ALL: [SimdLevel; 3] = [SimdLevel::Portable, SimdLevel::Avx2, SimdLevel::Avx512];

    /// Its name: "portable", "avx2" or "avx-512".
    pub fn as_str(self) -> &'static str {
        match self {
            SimdLevel::Portable => "portable",
            SimdLevel::Avx2 => "avx2",
            SimdLevel::Avx512 => "avx-512",
        }
    }
}

impl std::fmt::Display for SimdLevel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for SimdLevel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        SimdLevel::ALL.into_iter().find(|l| l.as_str() == s).ok_or_else(|| {
            let names: Vec<_> = SimdLevel::ALL.iter().map(|l| l.as_str()).collect();
            format!("`{s}` is not a SIMD level (expected one of {})", names.join(", "))
        })
    }
}

/// The widest level allowed ([`cap`]); `u8::MAX` until capped.
static CAP: AtomicU8 = AtomicU8::new(u8::MAX);

/// Caps the kernels at `level` for the rest of the process (a level the CPU lacks stays
/// unused). For benchmarks and tests: every level gives the same output, bit for bit.
///
/// ```
/// vision::cap_simd(vision::SimdLevel::Portable);
/// assert_eq!(vision::simd_level(), vision::SimdLevel::Portable);
/// ```
pub fn cap(level: SimdLevel) {
    CAP.store(level as u8, Ordering::Relaxed);
}

/// Whether the cap allows `level`.
fn allowed(level: SimdLevel) -> bool {
    CAP.load(Ordering::Relaxed) >= level as u8
}

/// The widest kernels that run: the CPU's, within the cap.
///
/// ```
/// assert!(vision::SimdLevel::ALL.contains(&vision::simd_level()));
/// ```
pub fn level() -> SimdLevel {
    #[cfg(target_arch = "x86_64")]
    if avx512() {
        return SimdLevel::Avx512;
    } else if avx2() {
        return SimdLevel::Avx2;
    }
    SimdLevel::Portable
}

/// Whether the AVX2 forms run: the CPU has AVX2 and FMA with the bit-manipulation
/// instructions every AVX2 CPU has, and the cap allows them. The build assumes plain x86-64
/// (SSE2), so this is checked at run time (a few cached loads).
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2() -> bool {
    use std::arch::is_x86_feature_detected as has;
    allowed(SimdLevel::Avx2)
        && has!("avx2")
        && has!("fma")
        && has!("bmi1")
        && has!("bmi2")
        && has!("lzcnt")
        && has!("popcnt")
}

/// Whether the AVX-512 (F and BW) forms run, besides what [`avx2`] checks.
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx512() -> bool {
    allowed(SimdLevel::Avx512)
        && avx2()
        && std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
}

/// Asks the cache for the line holding `values[i]`, where there is one (a hint: it reads
/// nothing and changes no result).
#[inline(always)]
pub(crate) fn prefetch<T>(values: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(v) = values.get(i) {
        // SAFETY: a prefetch never faults and reads nothing; the address is in `values`.
        unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((v as *const T).cast()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (values, i);
}
