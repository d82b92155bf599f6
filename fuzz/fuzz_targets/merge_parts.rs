#![no_main]
#![allow(dead_code, unused_imports)]
//! `reckon merge`'s part files: parsed, re-checked against the run their header records
//! (the plan rebuilt from its scenario, space, costs and requirements), merged as a one-part
//! run, and when accepted answered (sentence, JSON, text tables, report) as merge would; a
//! study part likewise (its header rebuilt into the study, its runs re-checked against its
//! shard, the merged rows summarised, the table and JSON written).
use libfuzzer_sys::fuzz_target;
include!("reckon_modules.rs");

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(part) = study_shard::StudyPart::from_json(text, "fuzz.json") {
        if let Ok(whole) = study_shard::merge(vec![("fuzz.json".into(), part)]) {
            let _ = study::to_json(&whole).to_string();
            let _ = study::drift_table_markdown(&whole);
            let _ = study::to_csv(&whole);
        }
        return;
    }
    let Ok(part) = serde_json::from_str::<advise::shard::Part>(text) else {
        return;
    };
    let Ok(whole) = advise::shard::merge(vec![("fuzz.json".into(), part)]) else {
        return;
    };
    let Ok(costs) = advise::costs::Costs::from_toml_str(&whole.run.costs_toml) else {
        return;
    };
    if let Ok(answer) = advise::answer::Answer::of(&whole, &costs.currency) {
        let _ = answer.to_json(&whole).to_string();
        let _ = cmd::advise::text(&answer, &whole);
        let _ = advise::report::build(&answer, &whole, &costs.text);
    }
});
