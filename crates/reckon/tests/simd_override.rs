//! `RECKON_SIMD` sets the SIMD backend the filters dispatch to (never beyond the CPU), and
//! `reckon bench` says which one ran (so each build can be measured on an AVX-512 CPU);
//! unset, AVX-512 is used only where it keeps the clock.

use std::process::Command;

fn bench_simd(env: Option<&str>) -> (String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_reckon"));
    c.args([
        "bench",
        "--filter",
        "ekf",
        "--measurements",
        "2000",
        "--json",
    ]);
    match env {
        Some(v) => c.env("RECKON_SIMD", v),
        None => c.env_remove("RECKON_SIMD"),
    };
    let out = c.output().expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    (
        v["simd"].as_str().expect("simd").to_string(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn reckon_simd_caps_the_backend_and_bench_names_it() {
    #[cfg(target_arch = "x86_64")]
    let (avx2, avx512) = (
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"),
        std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma"),
    );
    #[cfg(not(target_arch = "x86_64"))]
    let (avx2, avx512) = (false, false);
    // AVX-512 by default only where it keeps the clock (AVX512-VBMI: not Skylake-SP to
    // Cooper Lake)
    #[cfg(target_arch = "x86_64")]
    let keeps_clock = std::is_x86_feature_detected!("avx512vbmi");
    #[cfg(not(target_arch = "x86_64"))]
    let keeps_clock = false;
    let widest = if avx512 {
        "avx512"
    } else if avx2 {
        "avx2"
    } else {
        "scalar"
    };
    let default = if avx512 && keeps_clock {
        "avx512"
    } else if avx2 {
        "avx2"
    } else {
        "scalar"
    };
    assert_eq!(bench_simd(None).0, default);
    assert_eq!(bench_simd(Some("")).0, default);
    assert_eq!(bench_simd(Some("scalar")).0, "scalar");
    assert_eq!(
        bench_simd(Some("AVX2")).0,
        if avx2 { "avx2" } else { "scalar" }
    );
    // never more than the CPU has
    assert_eq!(bench_simd(Some("avx512")).0, widest);
    let (got, stderr) = bench_simd(Some("sse9"));
    assert_eq!(got, default);
    assert!(stderr.contains("RECKON_SIMD=\"sse9\""), "{stderr}");
}
