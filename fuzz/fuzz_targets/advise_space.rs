#![no_main]
#![allow(dead_code, unused_imports)]
//! `reckon advise`'s text inputs: the search space (`--space`, with and without a scenario
//! GNSS table), the price table (`--costs`) and a requirement (`--require`). What parses is
//! used as a plan uses it: the space counted, and when small enough its configurations listed
//! and priced with the default and the parsed tables.
use libfuzzer_sys::fuzz_target;
include!("reckon_modules.rs");

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let costs = advise::costs::Costs::from_toml_str(text).ok();
    let default = advise::costs::Costs::from_toml_str(advise::costs::DEFAULT_COSTS)
        .expect("the default table parses");
    for gnss in [false, true] {
        let Ok(space) = advise::space::Space::from_toml_str(text, gnss) else {
            continue;
        };
        let n = space.count();
        assert!(n <= reckon_core::limits::MAX_CONFIGURATIONS as u128);
        if n <= 5_000 {
            let configs = space.configurations();
            assert_eq!(configs.len() as u128, n);
            for c in &configs {
                let _ = default.cost(&space, c);
                if let Some(t) = &costs {
                    if let Ok(v) = t.cost(&space, c) {
                        assert!(v.is_finite() && v >= 0.0, "cost {v}");
                    }
                }
            }
        }
    }
    let _ = advise::requirement::Requirement::parse(text);
});
