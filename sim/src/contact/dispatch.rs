//! Which contact loop runs: [`ContactKernel`], the choice for this CPU (from its features and,
//! where they do not tell, its vendor and family), and [`entry_forces_through`], which hands a
//! range of the list to the chosen loop. Every loop gives the same forces bit for bit.

use super::kernel::{
    accumulate, entry_forces_on_4_lanes, entry_forces_on_widest_lanes, ContactStats, EntryForces,
    KernelInput,
};

/// Which loop computes the contact forces. All give the same forces bit for bit; they differ
/// only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactKernel {
    /// [`accumulate`]: one entry at a time.
    Scalar,
    /// `entry_forces_on_widest_lanes`: all entries on the widest SIMD lanes the CPU has (8 f64
    /// with AVX-512, 4 with AVX2).
    Lanes,
    /// The same on at most 4 lanes (AVX2), also where AVX-512 is present.
    Lanes4,
    /// The loop written out on AVX-512's 8 lanes (`contact::avx512`): the owner's values by a
    /// load and a permute, j's by scalar loads, in place of the gathers. Where the CPU lacks
    /// AVX-512 it runs as [`ContactKernel::Lanes`].
    Avx512,
}

impl ContactKernel {
    /// The fastest loop on this CPU, as measured on the peer pack: the lanes where AVX2 is
    /// present, else the scalar loop (built for SSE2 alone the lanes were slower). 8 lanes only
    /// where the CPU's 512-bit gathers are known to be fast ([`wide_lanes_pay`]), and there the
    /// loop written out on them ([`ContactKernel::Avx512`]). No feature flag tells those CPUs
    /// apart, so the vendor and family decide. The measurements behind each choice, per CPU,
    /// are in docs/engine.md ("The contact loop on SIMD lanes").
    pub fn fastest() -> ContactKernel {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && wide_lanes_pay_here()
            {
                ContactKernel::Avx512
            } else {
                ContactKernel::Lanes4
            };
        }
        ContactKernel::Scalar
    }

    /// Whether this loop runs on lanes (and so needs the list's scratch for its passes).
    pub fn on_lanes(self) -> bool {
        self != ContactKernel::Scalar
    }
}

/// [`wide_lanes_pay`] on this machine's `/proc/cpuinfo` (read once; false where it cannot be
/// read). The standard library offers `cpuid` safely only from Rust 1.9x on, later than the
/// workspace's `rust-version`, and the workspace has no `unsafe`.
fn wide_lanes_pay_here() -> bool {
    static WIDE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *WIDE.get_or_init(|| {
        std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|info| wide_lanes_pay(&info))
    })
}

/// Whether, by the first CPU of `cpuinfo` (the text of `/proc/cpuinfo`), 8 f64 lanes with
/// 512-bit gathers beat AVX2's 4 on an AVX-512 CPU: on Intel's and on AMD's from Zen 5 on
/// (family 26), not on Zen 4 (family 25, whose 512-bit operations run on 256-bit units). Any
/// other or unreadable vendor gets 4 lanes, which were never slower than the scalar loop.
/// docs/engine.md has the measurements.
fn wide_lanes_pay(cpuinfo: &str) -> bool {
    let field = |name: &str| {
        cpuinfo
            .lines()
            .filter_map(|l| l.split_once(':'))
            .find(|(key, _)| key.trim() == name)
            .map(|(_, value)| value.trim())
    };
    match field("vendor_id") {
        Some("GenuineIntel") => true,
        Some("AuthenticAMD") => field("cpu family")
            .and_then(|f| f.parse::<u32>().ok())
            .is_some_and(|family| family >= 26),
        _ => false,
    }
}

/// The forces of the list entries of grains `grains` into `entry` (and their springs into
/// `history`, both counted from the range's first entry) through the loop `kernel`; every loop
/// writes the same values bit for bit. `owner[k]` is entry k's grain, `owner_radius[k]` its
/// radius.
#[allow(clippy::too_many_arguments)]
pub(crate) fn entry_forces_through<const FRICTION: bool, const ROTATION: bool>(
    kernel: ContactKernel,
    input: &KernelInput<'_>,
    start: &[u32],
    neighbors: &[u32],
    (owner, owner_radius): (&[u32], &[f64]),
    pair: &[[f64; 4]],
    grains: std::ops::Range<usize>,
    n_grains: usize,
    history: &mut [f64],
    entry: &mut EntryForces<'_>,
) -> ContactStats {
    let (k0, k1) = (start[grains.start] as usize, start[grains.end] as usize);
    let (nb, own, own_r, pr) = (
        &neighbors[k0..k1],
        &owner[k0..k1],
        &owner_radius[k0..k1],
        &pair[k0..k1],
    );
    let on_lanes = match kernel {
        ContactKernel::Scalar => {
            return accumulate::<FRICTION, ROTATION>(
                input, start, neighbors, pair, grains, n_grains, history, entry,
            )
        }
        ContactKernel::Lanes4 => entry_forces_on_4_lanes::<FRICTION, ROTATION>,
        ContactKernel::Lanes => entry_forces_on_widest_lanes::<FRICTION, ROTATION>,
        #[cfg(target_arch = "x86_64")]
        ContactKernel::Avx512 => super::avx512::entry_forces::<FRICTION, ROTATION>,
        #[cfg(not(target_arch = "x86_64"))]
        ContactKernel::Avx512 => entry_forces_on_widest_lanes::<FRICTION, ROTATION>,
    };
    on_lanes(
        input,
        nb,
        own,
        own_r,
        pr,
        n_grains,
        history,
        entry.rows,
        entry.force_rows,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane width follows the vendor and family of `/proc/cpuinfo`'s first CPU.
    #[test]
    fn wide_lanes_only_where_512_bit_gathers_are_fast() {
        let cpu = |vendor: &str, family: &str| {
            format!("processor\t: 0\nvendor_id\t: {vendor}\ncpu family\t: {family}\nmodel\t\t: 2\n")
        };
        assert!(wide_lanes_pay(&cpu("GenuineIntel", "6")));
        assert!(wide_lanes_pay(&cpu("AuthenticAMD", "26")));
        assert!(!wide_lanes_pay(&cpu("AuthenticAMD", "25")));
        assert!(!wide_lanes_pay(&cpu("AuthenticAMD", "x")));
        assert!(!wide_lanes_pay(&cpu("HygonGenuine", "24")));
        assert!(!wide_lanes_pay("vendor_id : AuthenticAMD\n"));
        assert!(!wide_lanes_pay(""));
    }
}
