//! Solves the PnP anchor problems with LEAR's exact options and writes the harness's results CSV:
//! the same library calls as `lear pnp --solver lear-exact`, without building the whole CLI
//! (handy for profiling). Usage: `anchor_run DIR OUT.csv [REPEATS]`.

use std::path::PathBuf;

use lear_pnp::anchor;
use lear_pnp::{Camera, PnpOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(dir), Some(out)) = (args.next(), args.next()) else {
        return Err("usage: anchor_run DIR OUT.csv [REPEATS]".into());
    };
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let dir = PathBuf::from(dir);
    let manifest = anchor::read_manifest(&dir.join("problems.csv"))?;
    let options = PnpOptions::lear_exact();
    let mut csv = String::from(anchor::RESULTS_HEADER);
    csv.push('\n');
    for entry in &manifest {
        let problem = anchor::read_problem(&dir.join(&entry.file))?;
        let [f, _, cx, cy] = problem.calib;
        let camera = Camera::SimplePinhole { f, cx, cy };
        let solve = anchor::solve_timed(&problem, &camera, &options, repeats, 2.0);
        csv += &anchor::results_row("rust_lear_exact", &entry.problem_id, &problem, &solve);
    }
    std::fs::write(&out, csv)?;
    Ok(())
}
