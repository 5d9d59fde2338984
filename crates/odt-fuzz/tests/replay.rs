//! Every committed input of every fuzz target, run again without the fuzzer: the minimised
//! corpora (`corpus/TARGET/`) and the inputs that once crashed, hung or blew up
//! (`regressions/TARGET/`, each named for what it found). A regression that comes back fails
//! here: a panic or an allocation beyond the bound ends the test process, a hang never ends it.

use std::path::{Path, PathBuf};

use odt_fuzz::{fuzz, TARGETS};

fn inputs(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

fn replay(kind: &str) -> Vec<(&'static str, usize)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(kind);
    TARGETS
        .iter()
        .map(|&(name, target)| {
            let files = inputs(&root.join(name));
            for file in &files {
                let data = match std::fs::read(file) {
                    Ok(data) => data,
                    Err(e) => panic!("cannot read {}: {e}", file.display()),
                };
                fuzz(&data, target);
            }
            (name, files.len())
        })
        .collect()
}

/// One test, not two: the allocation bound is the process's (the targets' insertion runs on
/// several threads), and two replays side by side would set it for each other's inputs.
#[test]
fn every_target_runs_its_corpus_and_every_regression_input() {
    let counts = replay("corpus");
    let empty: Vec<&str> = counts
        .iter()
        .filter(|&&(_, n)| n == 0)
        .map(|&(name, _)| name)
        .collect();
    assert!(empty.is_empty(), "targets without a corpus: {empty:?}");
    let total: usize = counts.iter().map(|&(_, n)| n).sum();
    eprintln!("replayed {total} corpus inputs of {} targets", counts.len());
    let regressions: usize = replay("regressions").iter().map(|&(_, n)| n).sum();
    // The inputs committed with their fixes (FUZZING.md lists them); none may go missing.
    assert!(regressions >= 9, "{regressions} regression inputs found");
    eprintln!("replayed {regressions} regression inputs");
}
