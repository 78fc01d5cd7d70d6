//! Train descriptors laid out eight to a block, word-major (`block[w][lane]` is word `w` of
//! descriptor `8·block + lane`), so that one pass of AVX-512 `vpopcntq` measures a query
//! against eight train descriptors at once, and the running nearest-two search stays in
//! vector registers (one best and one second per lane, merged at the end).
//!
//! Written with intrinsics because the compiler does not vectorize the scalar scan: its
//! running minimum is a loop-carried dependency, and enabling `avx512vpopcntdq` on it gained
//! nothing (BENCH_NOTES.md, "Hardware popcount"). The kernel is chosen at run time, the
//! highest at most the [`Kernel`] asked for that the CPU supports ([`scan_for`]); CPUs with
//! AVX-512BW but not VPOPCNTDQ count bits by nibble lookup in the same scan, CPUs with AVX2
//! alone (AMD Zen 2 and 3, for one) do the same on 256-bit registers, a block as two halves of
//! four lanes, and the rest scan the same layout with scalar `popcnt` (or software counts). All
//! give the answer of a linear scan exactly, ties going to the lowest index.

use crate::features::Descriptor;
use crate::kernel::Kernel;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::{__m256i, __m512i};

const LANES: usize = 8;
/// Eight descriptors, word-major.
type Block = [[u64; LANES]; 4];

/// Descriptors stored for the nearest-two scan.
#[derive(Debug, Clone, Default)]
pub(super) struct DescriptorBlocks {
    blocks: Vec<Block>,
    /// Each descriptor's group ([`DescriptorBlocks::set_groups`]), lane by lane.
    groups: Vec<[u64; LANES]>,
    len: usize,
}

/// The scan code that runs for a [`Kernel`] on this CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scan {
    /// AVX-512F and VPOPCNTDQ.
    Vpopcnt,
    /// AVX-512F and BW.
    Nibble,
    /// AVX2.
    Avx2,
    /// Scalar hardware `popcnt`.
    Popcnt,
    /// Software bit counts.
    Scalar,
}

/// The highest scan at most `kernel` whose CPU features `is_x86_feature_detected!` finds here:
/// [`Scan::Vpopcnt`] only with AVX-512F and VPOPCNTDQ, [`Scan::Nibble`] only with AVX-512F and
/// BW, [`Scan::Avx2`] only with AVX2, [`Scan::Popcnt`] only with `popcnt`. The dispatch in
/// [`DescriptorBlocks`] relies on this for the kernels' `# Safety` conditions.
fn scan_for(kernel: Kernel) -> Scan {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        let avx512 = kernel >= Kernel::Avx512Bw && has!("avx512f");
        if kernel >= Kernel::Avx512Vpopcntdq && avx512 && has!("avx512vpopcntdq") {
            return Scan::Vpopcnt;
        }
        if avx512 && has!("avx512bw") {
            return Scan::Nibble;
        }
        if kernel >= Kernel::Avx2 && has!("avx2") {
            return Scan::Avx2;
        }
        if kernel >= Kernel::Popcnt && has!("popcnt") {
            return Scan::Popcnt;
        }
    }
    let _ = kernel;
    Scan::Scalar
}

impl DescriptorBlocks {
    pub fn new(descriptors: &[Descriptor]) -> Self {
        let mut blocks = vec![[[0u64; LANES]; 4]; descriptors.len().div_ceil(LANES)];
        for (i, d) in descriptors.iter().enumerate() {
            for (w, word) in d.iter().enumerate() {
                blocks[i / LANES][w][i % LANES] = *word;
            }
        }
        Self { blocks, groups: Vec::new(), len: descriptors.len() }
    }

    /// Gives descriptor `i` the group `groups[i]`, for [`DescriptorBlocks::nearest_outside`].
    pub fn set_groups(&mut self, groups: &[u32]) {
        debug_assert_eq!(groups.len(), self.len);
        self.groups = vec![[u64::MAX; LANES]; self.blocks.len()];
        for (i, &g) in groups.iter().enumerate() {
            self.groups[i / LANES][i % LANES] = u64::from(g);
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Nearest and second-nearest descriptor to `q`: `(index, best, second)`, as a linear scan
    /// keeping the first of equals finds them; `best` and `second` are `u32::MAX` where there
    /// are fewer than one or two descriptors. Scanned with the highest scan at most `kernel`
    /// this CPU supports; every scan gives the same answer.
    pub fn best_two(&self, q: &Descriptor, kernel: Kernel) -> (usize, u32, u32) {
        let (blocks, len) = (&self.blocks, self.len);
        match scan_for(kernel) {
            // SAFETY (each arm): `scan_for` returns this scan only when `is_x86_feature_detected!`
            // found the CPU features its kernel's `# Safety` section asks for.
            #[cfg(target_arch = "x86_64")]
            Scan::Vpopcnt => unsafe { best_two_avx512(blocks, len, q) },
            #[cfg(target_arch = "x86_64")]
            Scan::Nibble => unsafe { best_two_avx512bw(blocks, len, q) },
            #[cfg(target_arch = "x86_64")]
            Scan::Avx2 => unsafe { best_two_avx2(blocks, len, q) },
            #[cfg(target_arch = "x86_64")]
            Scan::Popcnt => unsafe { best_two_popcnt(blocks, len, q) },
            _ => best_two_scalar(blocks, len, q),
        }
    }

    /// Distance from `q` to the nearest descriptor whose group is not `group`; `u32::MAX` when
    /// none. Without [`DescriptorBlocks::set_groups`] no descriptor has a group. Scanned as
    /// [`DescriptorBlocks::best_two`].
    pub fn nearest_outside(&self, q: &Descriptor, group: u32, kernel: Kernel) -> u32 {
        if self.groups.len() != self.blocks.len() {
            return self.best_two(q, kernel).1;
        }
        let (blocks, groups, len) = (&self.blocks, &self.groups, self.len);
        match scan_for(kernel) {
            // SAFETY (each arm): `scan_for` returns this scan only when `is_x86_feature_detected!`
            // found the CPU features its kernel's `# Safety` section asks for.
            #[cfg(target_arch = "x86_64")]
            Scan::Vpopcnt => unsafe { nearest_outside_avx512(blocks, groups, len, q, group) },
            #[cfg(target_arch = "x86_64")]
            Scan::Nibble => unsafe { nearest_outside_avx512bw(blocks, groups, len, q, group) },
            #[cfg(target_arch = "x86_64")]
            Scan::Avx2 => unsafe { nearest_outside_avx2(blocks, groups, len, q, group) },
            #[cfg(target_arch = "x86_64")]
            Scan::Popcnt => unsafe { nearest_outside_popcnt(blocks, groups, len, q, group) },
            _ => nearest_outside_scalar(blocks, groups, len, q, group),
        }
    }
}

/// [`DescriptorBlocks::nearest_outside`] by scalar bit counts.
#[inline(always)]
fn nearest_outside_scalar(blocks: &[Block], groups: &[[u64; LANES]], len: usize, q: &Descriptor, group: u32) -> u32 {
    (0..len)
        .filter(|&i| groups[i / LANES][i % LANES] != u64::from(group))
        .map(|i| (0..4).map(|w| (blocks[i / LANES][w][i % LANES] ^ q[w]).count_ones()).sum::<u32>())
        .min()
        .unwrap_or(u32::MAX)
}

/// [`nearest_outside_scalar`] compiled with the `popcnt` instruction.
///
/// # Safety
///
/// The CPU must support `popcnt`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
unsafe fn nearest_outside_popcnt(
    blocks: &[Block],
    groups: &[[u64; LANES]],
    len: usize,
    q: &Descriptor,
    group: u32,
) -> u32 {
    nearest_outside_scalar(blocks, groups, len, q, group)
}

/// The linear scan over the blocked layout.
#[inline(always)]
fn best_two_scalar(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    let (mut best_i, mut best, mut second) = (0usize, u32::MAX, u32::MAX);
    for i in 0..len {
        let (block, lane) = (&blocks[i / LANES], i % LANES);
        let d = (0..4).map(|w| (block[w][lane] ^ q[w]).count_ones()).sum::<u32>();
        if d < best {
            second = best;
            best = d;
            best_i = i;
        } else if d < second {
            second = d;
        }
    }
    (best_i, best, second)
}

/// [`best_two_scalar`] compiled with the `popcnt` instruction.
///
/// # Safety
///
/// The CPU must support `popcnt`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
unsafe fn best_two_popcnt(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    best_two_scalar(blocks, len, q)
}

/// A block's eight distances to the query (one per 64-bit lane) with AVX-512 VPOPCNTDQ: one
/// `vpopcntq` per word.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
#[inline]
fn vpopcnt_distances(train: [__m512i; 4], query: &[__m512i; 4]) -> __m512i {
    use std::arch::x86_64::{_mm512_add_epi64, _mm512_popcnt_epi64, _mm512_xor_si512};
    let word = |w: usize| _mm512_popcnt_epi64(_mm512_xor_si512(train[w], query[w]));
    _mm512_add_epi64(_mm512_add_epi64(word(0), word(1)), _mm512_add_epi64(word(2), word(3)))
}

/// The nibble-table bit count of four XOR-ed words, summed per 64-bit lane, written once for
/// both register widths: each byte counted by a 16-entry table (`vpshufb`, the table repeated
/// per 128-bit lane), the bytes of the four words added (at most 32 a byte) and summed per
/// 64-bit lane by `vpsadbw` (Muła, Kurz & Lemire 2018). The callers name the intrinsics of
/// their width and give `$train` as a closure from word index to register.
#[cfg(target_arch = "x86_64")]
macro_rules! nibble_count {
    ($train:expr, $query:expr, $set1_epi8:ident, $and:ident, $xor:ident, $srli_epi16:ident, $shuffle_epi8:ident,
     $add_epi8:ident, $sad_epu8:ident, $setzero:ident, $table:expr) => {{
        let (table, low_nibbles) = ($table, $set1_epi8(0x0F));
        let byte_counts = |w: usize| {
            let x = $xor($train(w), $query[w]);
            let low = $shuffle_epi8(table, $and(x, low_nibbles));
            let high = $shuffle_epi8(table, $and($srli_epi16(x, 4), low_nibbles));
            $add_epi8(low, high)
        };
        let bytes = $add_epi8($add_epi8(byte_counts(0), byte_counts(1)), $add_epi8(byte_counts(2), byte_counts(3)));
        $sad_epu8(bytes, $setzero())
    }};
}

/// The same with AVX-512BW alone (Skylake-SP and Cascade Lake have no VPOPCNTDQ):
/// [`nibble_count!`] on 512-bit registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
fn nibble_distances(train: [__m512i; 4], query: &[__m512i; 4]) -> __m512i {
    use std::arch::x86_64::{
        _mm512_add_epi8, _mm512_and_si512, _mm512_sad_epu8, _mm512_set_epi8, _mm512_set1_epi8, _mm512_setzero_si512,
        _mm512_shuffle_epi8, _mm512_srli_epi16, _mm512_xor_si512,
    };
    // Inlined into the kernels, the constants are hoisted out of their loops.
    #[rustfmt::skip]
    let table = _mm512_set_epi8(
        4, 3, 3, 2, 3, 2, 2, 1, 3, 2, 2, 1, 2, 1, 1, 0, 4, 3, 3, 2, 3, 2, 2, 1, 3, 2, 2, 1, 2, 1, 1, 0,
        4, 3, 3, 2, 3, 2, 2, 1, 3, 2, 2, 1, 2, 1, 1, 0, 4, 3, 3, 2, 3, 2, 2, 1, 3, 2, 2, 1, 2, 1, 1, 0,
    );
    nibble_count!(
        |w: usize| train[w],
        query,
        _mm512_set1_epi8,
        _mm512_and_si512,
        _mm512_xor_si512,
        _mm512_srli_epi16,
        _mm512_shuffle_epi8,
        _mm512_add_epi8,
        _mm512_sad_epu8,
        _mm512_setzero_si512,
        table
    )
}

/// Nearest two by [`vpopcnt_distances`].
///
/// # Safety
///
/// The CPU must support AVX-512F and AVX-512 VPOPCNTDQ.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
unsafe fn best_two_avx512(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    // SAFETY: the caller guarantees AVX-512F (this function's `# Safety`), all that
    // `scan_blocks` asks for.
    unsafe { scan_blocks(blocks, len, q, |t, q| vpopcnt_distances(t, q)) }
}

/// Nearest two by [`nibble_distances`].
///
/// # Safety
///
/// The CPU must support AVX-512F and AVX-512BW.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn best_two_avx512bw(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    // SAFETY: the caller guarantees AVX-512F (this function's `# Safety`), all that
    // `scan_blocks` asks for.
    unsafe { scan_blocks(blocks, len, q, |t, q| nibble_distances(t, q)) }
}

/// Nearest outside a group by [`vpopcnt_distances`].
///
/// # Safety
///
/// The CPU must support AVX-512F and AVX-512 VPOPCNTDQ.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
unsafe fn nearest_outside_avx512(
    blocks: &[Block],
    groups: &[[u64; LANES]],
    len: usize,
    q: &Descriptor,
    group: u32,
) -> u32 {
    // SAFETY: the caller guarantees AVX-512F (this function's `# Safety`), all that
    // `scan_outside` asks for.
    unsafe { scan_outside(blocks, groups, len, q, group, |t, q| vpopcnt_distances(t, q)) }
}

/// Nearest outside a group by [`nibble_distances`].
///
/// # Safety
///
/// The CPU must support AVX-512F and AVX-512BW.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn nearest_outside_avx512bw(
    blocks: &[Block],
    groups: &[[u64; LANES]],
    len: usize,
    q: &Descriptor,
    group: u32,
) -> u32 {
    // SAFETY: the caller guarantees AVX-512F (this function's `# Safety`), all that
    // `scan_outside` asks for.
    unsafe { scan_outside(blocks, groups, len, q, group, |t, q| nibble_distances(t, q)) }
}

/// The nearest-outside scan shared by the AVX-512 kernels: lanes of `group`, and the last
/// block's empty lanes (group `u64::MAX`), count as far.
///
/// Always inlined, so that its intrinsics are compiled with the features of the kernel that
/// calls it (which the kernel's `distances` closure inherits).
///
/// # Safety
///
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn scan_outside(
    blocks: &[Block],
    groups: &[[u64; LANES]],
    len: usize,
    q: &Descriptor,
    group: u32,
    distances: impl Fn([__m512i; 4], &[__m512i; 4]) -> __m512i,
) -> u32 {
    use std::arch::x86_64::{
        _mm512_cmpeq_epu64_mask, _mm512_loadu_si512, _mm512_mask_blend_epi64, _mm512_min_epu64,
        _mm512_reduce_min_epu64, _mm512_set1_epi64,
    };
    // SAFETY (every intrinsic below): the CPU supports AVX-512F (this function's `# Safety`).
    // Each load reads 64 bytes, one `[u64; 8]`.
    unsafe {
        let broadcast = |w: usize| _mm512_set1_epi64(q[w] as i64);
        let query = [broadcast(0), broadcast(1), broadcast(2), broadcast(3)];
        let far = _mm512_set1_epi64(i64::from(u32::MAX));
        let (own, empty) = (_mm512_set1_epi64(i64::from(group)), _mm512_set1_epi64(-1));
        let mut best = far;
        for (block, ids) in blocks.iter().zip(groups).take(len.div_ceil(LANES)) {
            let load = |w: usize| _mm512_loadu_si512(block[w].as_ptr().cast::<__m512i>());
            let d = distances([load(0), load(1), load(2), load(3)], &query);
            let ids = _mm512_loadu_si512(ids.as_ptr().cast::<__m512i>());
            let skip = _mm512_cmpeq_epu64_mask(ids, own) | _mm512_cmpeq_epu64_mask(ids, empty);
            best = _mm512_min_epu64(best, _mm512_mask_blend_epi64(skip, d, far));
        }
        _mm512_reduce_min_epu64(best) as u32
    }
}

/// The nearest-two scan shared by the AVX-512 kernels, given how they measure a block's eight
/// distances (one per 64-bit lane): per lane a running best, second and the block of the best.
/// `blocks` holds `len` descriptors (`len.div_ceil(8)` blocks).
///
/// Always inlined, like [`scan_outside`].
///
/// # Safety
///
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn scan_blocks(
    blocks: &[Block],
    len: usize,
    q: &Descriptor,
    distances: impl Fn([__m512i; 4], &[__m512i; 4]) -> __m512i,
) -> (usize, u32, u32) {
    use std::arch::x86_64::{
        _mm512_add_epi64, _mm512_cmpeq_epu64_mask, _mm512_cmplt_epu64_mask, _mm512_loadu_si512,
        _mm512_mask_blend_epi64, _mm512_mask_reduce_min_epu64, _mm512_mask_set1_epi64, _mm512_max_epu64,
        _mm512_min_epu64, _mm512_reduce_min_epu64, _mm512_set_epi64, _mm512_set1_epi64, _mm512_setzero_si512,
        _mm512_slli_epi64,
    };
    // SAFETY (every intrinsic below): the CPU supports AVX-512F (this function's `# Safety`).
    unsafe {
        let broadcast = |w: usize| _mm512_set1_epi64(q[w] as i64);
        let query = [broadcast(0), broadcast(1), broadcast(2), broadcast(3)];
        let far = _mm512_set1_epi64(i64::from(u32::MAX));
        let (mut best, mut second, mut block_of_best) = (far, far, _mm512_setzero_si512());
        for (b, block) in blocks.iter().enumerate() {
            // `block[w]` is 8 u64 = 64 bytes, the width of an unaligned 512-bit load.
            // Written out: `array::map` was not inlined here, a call per block.
            let load = |w: usize| _mm512_loadu_si512(block[w].as_ptr().cast::<__m512i>());
            let train = [load(0), load(1), load(2), load(3)];
            let mut d = distances(train, &query);
            let valid = len - b * LANES;
            if valid < LANES {
                // The last block's empty lanes are never nearer than anything.
                d = _mm512_mask_blend_epi64(((1u16 << valid) - 1) as u8, far, d);
            }
            let closer = _mm512_cmplt_epu64_mask(d, best);
            second = _mm512_min_epu64(second, _mm512_max_epu64(best, d));
            best = _mm512_min_epu64(best, d);
            block_of_best = _mm512_mask_set1_epi64(block_of_best, closer, b as i64);
        }
        // Merged in registers: the winner is the lowest index among the lanes at the least
        // distance; the runner-up the least of the other lanes' bests and the winner's second.
        let nearest = _mm512_reduce_min_epu64(best);
        let at_nearest = _mm512_cmpeq_epu64_mask(best, _mm512_set1_epi64(nearest as i64));
        // `block · LANES + lane`, LANES being the 8 u64 lanes of a 512-bit register.
        const _: () = assert!(LANES == 8);
        let index = _mm512_add_epi64(_mm512_slli_epi64::<3>(block_of_best), _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0));
        let winner = _mm512_mask_reduce_min_epu64(at_nearest, index);
        let runner_up = _mm512_reduce_min_epu64(_mm512_mask_blend_epi64(1 << (winner % LANES as u64), best, second));
        (winner as usize, nearest as u32, runner_up as u32)
    }
}

/// Half `half` (lanes `4·half..4·half + 4`) of a block's distances to the query with AVX2, one
/// per 64-bit lane: [`nibble_count!`] on 256-bit registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn half_block_distances(block: &Block, half: usize, query: &[__m256i; 4]) -> __m256i {
    use std::arch::x86_64::{
        _mm256_add_epi8, _mm256_and_si256, _mm256_loadu_si256, _mm256_sad_epu8, _mm256_set1_epi8, _mm256_setr_epi8,
        _mm256_setzero_si256, _mm256_shuffle_epi8, _mm256_srli_epi16, _mm256_xor_si256,
    };
    #[rustfmt::skip]
    let table = _mm256_setr_epi8(
        0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4,
    );
    // SAFETY: `block[w][4 * half..][..4]` is four u64 (the slicing panics for a `half` past 1),
    // the 32 bytes of an unaligned 256-bit load.
    let train = |w: usize| unsafe { _mm256_loadu_si256(block[w][4 * half..][..4].as_ptr().cast::<__m256i>()) };
    nibble_count!(
        train,
        query,
        _mm256_set1_epi8,
        _mm256_and_si256,
        _mm256_xor_si256,
        _mm256_srli_epi16,
        _mm256_shuffle_epi8,
        _mm256_add_epi8,
        _mm256_sad_epu8,
        _mm256_setzero_si256,
        table
    )
}

/// The query's words broadcast to 256-bit registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn broadcast_avx2(q: &Descriptor) -> [__m256i; 4] {
    use std::arch::x86_64::_mm256_set1_epi64x;
    [0, 1, 2, 3].map(|w| _mm256_set1_epi64x(q[w] as i64))
}

/// Lane-wise minimum of 64-bit lanes holding values below 2⁶³ (AVX2 has only the signed
/// compare).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn min_epi64(a: __m256i, b: __m256i) -> __m256i {
    use std::arch::x86_64::{_mm256_blendv_epi8, _mm256_cmpgt_epi64};
    _mm256_blendv_epi8(a, b, _mm256_cmpgt_epi64(a, b))
}

/// The eight 64-bit lanes of a block's two halves, in lane order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn to_lanes(halves: [__m256i; 2]) -> [u64; LANES] {
    use std::arch::x86_64::_mm256_storeu_si256;
    let mut out = [0u64; LANES];
    for (half, v) in halves.into_iter().enumerate() {
        // SAFETY: `out[4 * half..][..4]` is four u64 (half is 0 or 1), the 32 bytes of an
        // unaligned store.
        unsafe { _mm256_storeu_si256(out[4 * half..][..4].as_mut_ptr().cast::<__m256i>(), v) };
    }
    out
}

/// Nearest two with AVX2: per lane of each half block a running best, second and the block of
/// the best, as in [`scan_blocks`], merged in a scalar pass over the eight lanes.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn best_two_avx2(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    use std::arch::x86_64::{
        _mm256_blendv_epi8, _mm256_cmpgt_epi64, _mm256_set1_epi64x, _mm256_setr_epi64x, _mm256_setzero_si256,
    };
    let query = broadcast_avx2(q);
    let far = _mm256_set1_epi64x(i64::from(u32::MAX));
    let (mut best, mut second, mut block_of_best) = ([far; 2], [far; 2], [_mm256_setzero_si256(); 2]);
    for (b, block) in blocks.iter().enumerate() {
        let valid = len - b * LANES;
        for half in 0..2 {
            let mut d = half_block_distances(block, half, &query);
            if valid < LANES {
                // The last block's empty lanes are never nearer than anything.
                let lane = _mm256_setr_epi64x(0, 1, 2, 3);
                let first = _mm256_set1_epi64x((valid as i64) - 4 * half as i64);
                d = _mm256_blendv_epi8(far, d, _mm256_cmpgt_epi64(first, lane));
            }
            let closer = _mm256_cmpgt_epi64(best[half], d);
            let larger = _mm256_blendv_epi8(best[half], d, _mm256_cmpgt_epi64(d, best[half]));
            second[half] = min_epi64(second[half], larger);
            best[half] = _mm256_blendv_epi8(best[half], d, closer);
            block_of_best[half] = _mm256_blendv_epi8(block_of_best[half], _mm256_set1_epi64x(b as i64), closer);
        }
    }
    let (best, second, block_of_best) = (to_lanes(best), to_lanes(second), to_lanes(block_of_best));
    // The winner is the lowest index among the lanes at the least distance; the runner-up the
    // least of the other lanes' bests and the winner's second.
    let nearest = best.iter().copied().min().unwrap_or(u64::from(u32::MAX));
    let winner = (0..LANES).filter(|&l| best[l] == nearest).map(|l| block_of_best[l] as usize * LANES + l).min();
    let winner = winner.unwrap_or(0);
    let runner_up = (0..LANES).map(|l| if l == winner % LANES { second[l] } else { best[l] }).min();
    (winner, nearest as u32, runner_up.unwrap_or(u64::from(u32::MAX)) as u32)
}

/// Nearest outside a group with AVX2, as [`scan_outside`] on half blocks.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn nearest_outside_avx2(
    blocks: &[Block],
    groups: &[[u64; LANES]],
    len: usize,
    q: &Descriptor,
    group: u32,
) -> u32 {
    use std::arch::x86_64::{
        _mm256_blendv_epi8, _mm256_cmpeq_epi64, _mm256_loadu_si256, _mm256_or_si256, _mm256_set1_epi64x,
    };
    let query = broadcast_avx2(q);
    let far = _mm256_set1_epi64x(i64::from(u32::MAX));
    let (own, empty) = (_mm256_set1_epi64x(i64::from(group)), _mm256_set1_epi64x(-1));
    let mut best = [far; 2];
    for (block, ids) in blocks.iter().zip(groups).take(len.div_ceil(LANES)) {
        for (half, best) in best.iter_mut().enumerate() {
            let d = half_block_distances(block, half, &query);
            // SAFETY: `ids[4 * half..][..4]` is four u64 (half is 0 or 1), the 32 bytes of an
            // unaligned load.
            let ids = unsafe { _mm256_loadu_si256(ids[4 * half..][..4].as_ptr().cast::<__m256i>()) };
            let skip = _mm256_or_si256(_mm256_cmpeq_epi64(ids, own), _mm256_cmpeq_epi64(ids, empty));
            *best = min_epi64(*best, _mm256_blendv_epi8(d, far, skip));
        }
    }
    to_lanes(best).into_iter().min().unwrap_or(u64::from(u32::MAX)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{available_kernels, default_kernel};
    use crate::matching::hamming;
    use proptest::prelude::*;

    /// The plain linear scan on the plain layout: the oracle.
    fn linear(q: &Descriptor, train: &[Descriptor]) -> (usize, u32, u32) {
        let (mut best_i, mut best, mut second) = (0, u32::MAX, u32::MAX);
        for (i, t) in train.iter().enumerate() {
            let d = hamming(q, t);
            if d < best {
                (second, best, best_i) = (best, d, i);
            } else if d < second {
                second = d;
            }
        }
        (best_i, best, second)
    }

    /// Mostly one of a few small words, so that distances tie often; sometimes any word.
    fn word() -> impl Strategy<Value = u64> {
        prop_oneof![3 => 0u64..6, 1 => any::<u64>()]
    }

    /// The scans `scan_for` picks for every level this CPU supports: the kernels the tests
    /// below run (each compared with the plain linear scan).
    #[test]
    fn each_supported_level_runs_its_own_scan() {
        let scans: Vec<(Kernel, Scan)> = available_kernels().into_iter().map(|k| (k, scan_for(k))).collect();
        println!("matching scans run: {scans:?}");
        let expected = |k: Kernel| match k {
            Kernel::Scalar => Scan::Scalar,
            Kernel::Popcnt => Scan::Popcnt,
            Kernel::Avx2 => Scan::Avx2,
            Kernel::Avx512Bw => Scan::Nibble,
            Kernel::Avx512Vpopcntdq => Scan::Vpopcnt,
        };
        assert!(scans.iter().all(|&(k, scan)| scan == expected(k)), "{scans:?}");
        // An unsupported level falls back to a supported one below it.
        for &k in Kernel::ALL {
            assert_eq!(scan_for(k), expected(k.or_below()), "{k}");
        }
    }

    proptest! {
        /// Every length from empty to past two blocks, so the partial last block is covered;
        /// every scan this CPU can run, not only the default one.
        #[test]
        fn blocked_scan_is_the_linear_scan(
            train in proptest::collection::vec(proptest::array::uniform4(word()), 0..20),
            q in proptest::array::uniform4(word()),
        ) {
            let blocks = DescriptorBlocks::new(&train);
            let expected = linear(&q, &train);
            prop_assert_eq!(best_two_scalar(&blocks.blocks, blocks.len, &q), expected);
            prop_assert_eq!(blocks.best_two(&q, default_kernel()), expected);
            for kernel in available_kernels() {
                prop_assert_eq!(blocks.best_two(&q, kernel), expected, "{}", kernel);
            }
        }

        /// The nearest outside a group, against a plain scan that skips the group; groups
        /// drawn from a few ids so that many descriptors share one.
        #[test]
        fn nearest_outside_is_the_linear_scan_skipping_the_group(
            train in proptest::collection::vec((proptest::array::uniform4(word()), 0u32..3), 0..20),
            q in proptest::array::uniform4(word()),
            group in 0u32..3,
        ) {
            let (descriptors, groups): (Vec<Descriptor>, Vec<u32>) = train.iter().copied().unzip();
            let expected = train.iter().filter(|t| t.1 != group).map(|t| hamming(&q, &t.0)).min().unwrap_or(u32::MAX);
            let mut blocks = DescriptorBlocks::new(&descriptors);
            blocks.set_groups(&groups);
            prop_assert_eq!(nearest_outside_scalar(&blocks.blocks, &blocks.groups, blocks.len, &q, group), expected);
            prop_assert_eq!(blocks.nearest_outside(&q, group, default_kernel()), expected);
            for kernel in available_kernels() {
                prop_assert_eq!(blocks.nearest_outside(&q, group, kernel), expected, "{}", kernel);
            }
        }
    }
}
