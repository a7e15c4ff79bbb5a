//! The contact loops: the SIMD-lanes loop (on the widest lanes and on AVX2's 4), the same loop
//! written out on AVX-512 (the default where 8 lanes pay; elsewhere it runs as the widest
//! lanes) and the scalar loop give the same run bit for bit, for each compiled combination of
//! friction and rotation, on one and two threads. They share the contact law's arithmetic; what this checks is the
//! rest: the lanes' masking of entries out of contact (forces +0.0, springs reset), the
//! minimum image, the order in which forces are summed into the disks, and the stats.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use shearcell_sim::contact::ContactKernel;
use shearcell_sim::World;

/// [`common::exact_state`] and the contact stats the loop reports (count, largest overlap).
fn exact_state(w: &World) -> Vec<u64> {
    let mut bits = common::exact_state(w);
    let o = w.observe();
    bits.push(o.contacts as u64);
    bits.push(o.max_overlap.to_bits());
    bits
}

/// A pile falling onto a floor under a piston, periodic in x, in the variant `effects` names.
fn pile(effects: &str, threads: usize) -> String {
    // μ = 0.1: a falling pile slips at many contacts, so the Coulomb branch runs on the lanes.
    let mu = if effects == "frictionless" { 0.0 } else { 0.1 };
    let mut toml = common::pile_toml(
        60,
        12.0,
        30.0,
        mu,
        &format!(
            "[[effect]]\nkind = \"piston\"\nmass = 10.0\npressure = 1.0\n\
             [integration]\nthreads = {threads}"
        ),
    );
    if effects != "friction with rotation" {
        toml = toml.replace("[[effect]]\n        kind = \"rotation\"", "");
    }
    toml
}

#[test]
fn the_lanes_and_the_scalar_loop_give_the_same_run_bit_for_bit() {
    // Every variant runs on every CPU; say which ran as itself here (visible with --nocapture).
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        let avx512 = std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq");
        eprintln!(
            "kernels on this CPU: Lanes on {} lanes, Lanes4 on {}, Avx512 {}",
            if avx512 {
                8
            } else if avx2 {
                4
            } else {
                2
            },
            if avx2 { "4 lanes" } else { "SSE2's 2" },
            if avx512 {
                "written out"
            } else {
                "SKIPPED as itself (no AVX-512: it runs as Lanes)"
            }
        );
    }
    for effects in [
        "friction with rotation",
        "friction without rotation",
        "frictionless",
    ] {
        for threads in [1, 2] {
            let toml = pile(effects, threads);
            let (mut lanes, mut scalar) = (common::world(&toml), common::world(&toml));
            let (mut lanes4, mut avx512) = (common::world(&toml), common::world(&toml));
            lanes.set_contact_kernel(ContactKernel::Lanes);
            lanes4.set_contact_kernel(ContactKernel::Lanes4);
            avx512.set_contact_kernel(ContactKernel::Avx512);
            scalar.set_contact_kernel(ContactKernel::Scalar);
            let has_springs = lanes.tangential_history_len() > 0;
            assert_eq!(has_springs, effects != "frictionless", "{effects}");
            for round in 0..8 {
                for w in [&mut lanes, &mut lanes4, &mut avx512, &mut scalar] {
                    w.run_for(1.0).unwrap();
                }
                let at = format!(
                    "{effects}, {threads} threads, after {} time units",
                    round + 1
                );
                assert_eq!(exact_state(&lanes), exact_state(&scalar), "{at}");
                assert_eq!(exact_state(&lanes4), exact_state(&scalar), "4 lanes, {at}");
                assert_eq!(exact_state(&avx512), exact_state(&scalar), "AVX-512, {at}");
            }
            // Entries out of contact must be in the list for the masking to be tested.
            let contacts = lanes.observe().contacts;
            // (Measured: 120–150 contacts with friction, 15 without, whose pile still bounces.)
            assert!(contacts > 10, "{effects}: the pile must have collided");
            assert!(
                lanes.neighbor_entries() > contacts + 30,
                "{effects}: {} entries, {contacts} contacts",
                lanes.neighbor_entries()
            );
        }
    }
}

#[test]
fn a_world_starts_on_the_fastest_loop_and_keeps_its_loop_across_a_thread_change() {
    let mut w = common::world(&pile("friction with rotation", 1));
    assert_eq!(w.contact_kernel(), ContactKernel::fastest());
    w.set_contact_kernel(ContactKernel::Scalar);
    w.set_threads(2).unwrap();
    assert_eq!(w.contact_kernel(), ContactKernel::Scalar);
}
