//! The instruction-set levels the SIMD kernels are written for, and which one runs.
//!
//! Every stage with hand-written SIMD code (the Hamming scan of [`crate::matching`], the
//! pyramid resize, FAST and steered BRIEF of [`crate::features`], [`crate::remap`]) takes a
//! [`Kernel`] and runs the best code it has at or below that level which the CPU supports,
//! checked at run time with `is_x86_feature_detected!` where the kernel is called: a level the
//! CPU lacks is never executed, whatever is asked for. Stages without code for a level use the
//! next one below (FAST, for one, has AVX2 and scalar code only, so it runs AVX2 for the
//! AVX-512 levels and scalar code for `popcnt`). Every level gives the same results bit for
//! bit; only the speed differs.
//!
//! The level used when none is given is [`default_kernel`]: the best the CPU supports, or the
//! one the `SIGHTLINE_KERNEL` environment variable names (crate documentation).

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

/// An instruction-set level of the SIMD kernels, lowest first (the order is the fallback
/// order: a stage runs the highest level it has code for that is at most the one asked for
/// and that the CPU supports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum Kernel {
    /// Portable Rust, no run-time CPU features (bit counts in software).
    Scalar,
    /// Scalar code compiled with the `popcnt` instruction (the Hamming scan).
    Popcnt,
    /// AVX2, 256-bit registers (every SIMD stage).
    Avx2,
    /// AVX-512F and AVX-512BW: the Hamming scan on 512-bit registers, bits counted by nibble
    /// lookup; the other stages run their AVX2 code.
    Avx512Bw,
    /// AVX-512F and AVX-512 VPOPCNTDQ: the Hamming scan by `vpopcntq`; the other stages run
    /// their AVX2 code.
    Avx512Vpopcntdq,
}

impl Kernel {
    /// Every level, lowest first.
    pub const ALL: &'static [Kernel] =
        &[Kernel::Scalar, Kernel::Popcnt, Kernel::Avx2, Kernel::Avx512Bw, Kernel::Avx512Vpopcntdq];

    /// The name `SIGHTLINE_KERNEL` takes for this level: `scalar`, `popcnt`, `avx2`,
    /// `avx512bw` or `avx512vpopcntdq`.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Popcnt => "popcnt",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512Bw => "avx512bw",
            Kernel::Avx512Vpopcntdq => "avx512vpopcntdq",
        }
    }

    /// Whether this CPU has the features of this level (run-time detection; always true for
    /// [`Kernel::Scalar`], false for the others off x86-64).
    pub fn is_supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            match self {
                Kernel::Scalar => true,
                Kernel::Popcnt => has!("popcnt"),
                Kernel::Avx2 => has!("avx2"),
                Kernel::Avx512Bw => has!("avx512f") && has!("avx512bw"),
                Kernel::Avx512Vpopcntdq => has!("avx512f") && has!("avx512vpopcntdq"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Kernel::Scalar
        }
    }

    /// The highest supported level at most `self` ([`Kernel::Scalar`] at the least): the
    /// level that runs when `self` is asked for.
    pub fn or_below(self) -> Kernel {
        Kernel::ALL.iter().copied().rev().find(|k| *k <= self && k.is_supported()).unwrap_or(Kernel::Scalar)
    }

    /// The highest level this CPU supports.
    pub fn best() -> Kernel {
        Kernel::Avx512Vpopcntdq.or_below()
    }
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not one of [`Kernel::name`]'s.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownKernel(pub String);

impl fmt::Display for UnknownKernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = Kernel::ALL.iter().map(|k| k.name()).collect();
        write!(f, "unknown kernel {:?}: expected auto or one of {}", self.0, names.join(", "))
    }
}

impl std::error::Error for UnknownKernel {}

impl FromStr for Kernel {
    type Err = UnknownKernel;

    /// A level by its [`Kernel::name`], ignoring ASCII case and surrounding blanks.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let name = s.trim();
        Kernel::ALL
            .iter()
            .copied()
            .find(|k| k.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| UnknownKernel(s.to_owned()))
    }
}

/// The levels this CPU supports, lowest first ([`Kernel::Scalar`] always among them): what the
/// tests run each stage with.
pub fn available_kernels() -> Vec<Kernel> {
    Kernel::ALL.iter().copied().filter(|k| k.is_supported()).collect()
}

/// The level the stages run when not given one: `SIGHTLINE_KERNEL` read once, on the first
/// call, and passed through [`Kernel::or_below`] (so the value returned is the level that
/// runs). Unset, empty or `auto`: [`Kernel::best`]. A name that is none of the levels' is
/// reported once on standard error and treated as `auto`.
pub fn default_kernel() -> Kernel {
    static DEFAULT: OnceLock<Kernel> = OnceLock::new();
    *DEFAULT.get_or_init(|| {
        let value = std::env::var("SIGHTLINE_KERNEL").ok();
        match requested_kernel(value.as_deref()) {
            Ok(requested) => requested.or_below(),
            Err(unknown) => {
                eprintln!("sightline-vision: SIGHTLINE_KERNEL: {unknown}; using auto");
                Kernel::best()
            }
        }
    })
}

/// The level a value of `SIGHTLINE_KERNEL` asks for (before [`Kernel::or_below`]): the highest
/// level for none, an empty value or `auto`.
fn requested_kernel(value: Option<&str>) -> Result<Kernel, UnknownKernel> {
    match value.map(str::trim) {
        None | Some("") => Ok(Kernel::Avx512Vpopcntdq),
        Some(auto) if auto.eq_ignore_ascii_case("auto") => Ok(Kernel::Avx512Vpopcntdq),
        Some(name) => name.parse(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back() {
        for &k in Kernel::ALL {
            assert_eq!(k.name().parse::<Kernel>(), Ok(k));
            assert_eq!(k.name().to_uppercase().parse::<Kernel>(), Ok(k));
            assert_eq!(requested_kernel(Some(&format!(" {k} "))), Ok(k));
        }
        assert!("avx512".parse::<Kernel>().is_err());
        assert_eq!(requested_kernel(None), Ok(Kernel::Avx512Vpopcntdq));
        assert_eq!(requested_kernel(Some("")), Ok(Kernel::Avx512Vpopcntdq));
        assert_eq!(requested_kernel(Some("Auto")), Ok(Kernel::Avx512Vpopcntdq));
        assert_eq!(requested_kernel(Some("sse")), Err(UnknownKernel("sse".to_owned())));
    }

    #[test]
    fn a_level_runs_as_the_highest_supported_one_below_it() {
        let available = available_kernels();
        println!("kernels available on this CPU: {available:?}; default: {}", default_kernel());
        assert_eq!(available[0], Kernel::Scalar);
        for &k in Kernel::ALL {
            let runs = k.or_below();
            assert!(runs <= k && runs.is_supported(), "{k} runs as {runs}");
            assert!(available.iter().all(|&a| a <= runs || a > k), "{k} runs as {runs}, below an available level");
        }
        assert_eq!(Kernel::best(), *available.last().expect("scalar at least"));
        assert!(default_kernel().is_supported());
    }
}
