//! `cargo run -p odt-fuzz --example run_one -- TARGET FILE...`: runs one target on the given
//! inputs without the fuzzer, under the same allocation bound, to reproduce and debug a finding
//! (`ODT_FUZZ_SHOW=1` prints what a structure-aware target drew from the bytes).

use anyhow::{bail, Context, Result};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((name, files)) = args.split_first() else {
        bail!("usage: run_one TARGET FILE...");
    };
    let Some(&(_, target)) = odt_fuzz::TARGETS.iter().find(|(n, _)| n == name) else {
        bail!("no target '{name}'");
    };
    for file in files {
        let data = std::fs::read(file).with_context(|| format!("reading {file}"))?;
        let started = std::time::Instant::now();
        odt_fuzz::fuzz(&data, target);
        eprintln!("{file}: {:.3} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}
