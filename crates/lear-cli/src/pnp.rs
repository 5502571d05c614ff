//! `lear pnp`: solve the PnP anchor problems (`fixtures/pnp-anchor`) with `lear-pnp` and write the
//! harness's results CSV, so `summarize.py` compares it with PoseLib (pnp.md §5).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use lear_pnp::anchor::{self, AnchorProblem};
use lear_pnp::{Camera, PnpOptions};

/// Which PoseLib call to mirror.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SolverPreset {
    /// LEAR's Flow2Pose call (lear-reference.md §8.3): SIMPLE_PINHOLE [fx, cx, cy], 12 px,
    /// Huber 1 px, gradient_tol 1e-8. Compare with the anchor's `poselib_lear_exact`.
    LearExact,
    /// The Python wrapper with only 12 px and HUBER: PINHOLE, Huber 6 px, gradient_tol 1e-10.
    /// Compare with the anchor's `poselib_lear`.
    Lear,
}

impl SolverPreset {
    fn column_name(self) -> &'static str {
        match self {
            SolverPreset::LearExact => "rust_lear_exact",
            SolverPreset::Lear => "rust_lear",
        }
    }

    fn options(self) -> PnpOptions {
        match self {
            SolverPreset::LearExact => PnpOptions::lear_exact(),
            SolverPreset::Lear => PnpOptions::poselib_wrapper_huber(),
        }
    }

    fn camera(self, p: &AnchorProblem) -> Camera {
        let [fx, fy, cx, cy] = p.calib;
        match self {
            SolverPreset::LearExact => Camera::SimplePinhole { f: fx, cx, cy },
            SolverPreset::Lear => Camera::Pinhole { fx, fy, cx, cy },
        }
    }
}

/// Flags of `lear pnp`.
#[derive(Debug, clap::Args)]
pub struct PnpArgs {
    /// Folder holding `problems.csv` and the `.pnp` files (write them with the anchor's
    /// `gen.py --out DIR`).
    #[arg(long)]
    problems: PathBuf,
    /// Results CSV to write, in the anchor harness's columns (written atomically).
    #[arg(long)]
    out: PathBuf,
    /// Timed runs per problem; the median and minimum are reported.
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Stop repeating a problem once its runs have used this many seconds (the harness's rule).
    #[arg(long, default_value_t = 2.0)]
    max_repeat_seconds: f64,
    /// Options preset (which PoseLib call to mirror).
    #[arg(long, value_enum, default_value = "lear-exact")]
    solver: SolverPreset,
    /// Value of the `solver` column; default `rust_lear_exact` / `rust_lear`.
    #[arg(long)]
    name: Option<String>,
    /// Solve only the first K problems of each (n, outlier ratio, sigma) cell (0 = all).
    #[arg(long, default_value_t = 0)]
    limit: usize,
}

/// Runs `lear pnp`.
pub fn run(args: PnpArgs) -> anyhow::Result<()> {
    if args.repeats == 0 {
        bail!("--repeats must be at least 1");
    }
    let manifest_path = args.problems.join("problems.csv");
    let mut manifest = anchor::read_manifest(&manifest_path).context("reading the problem manifest")?;
    anchor::limit_per_cell(&mut manifest, args.limit);
    let name = args.name.clone().unwrap_or_else(|| args.solver.column_name().to_string());
    let options = args.solver.options();
    let target = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let bar = ProgressBar::with_draw_target(Some(manifest.len() as u64), target);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} problems, eta {eta}")?);

    let mut csv = String::from(anchor::RESULTS_HEADER);
    csv.push('\n');
    let mut failures = 0usize;
    for entry in &manifest {
        let path = args.problems.join(&entry.file);
        let problem = anchor::read_problem(&path).with_context(|| format!("loading problem {}", entry.problem_id))?;
        let camera = args.solver.camera(&problem);
        let solve = anchor::solve_timed(&problem, &camera, &options, args.repeats, args.max_repeat_seconds);
        if !solve.deterministic {
            tracing::warn!("{name} not deterministic on {}", entry.problem_id);
        }
        failures += usize::from(solve.result.is_err());
        csv += &anchor::results_row(&name, &entry.problem_id, &problem, &solve);
        bar.inc(1);
    }
    bar.finish_and_clear();
    write_atomically(&args.out, &csv)?;
    tracing::info!("wrote {} rows to {} ({failures} without a pose)", manifest.len(), args.out.display());
    Ok(())
}

fn write_atomically(path: &Path, text: &str) -> anyhow::Result<()> {
    path.file_name().with_context(|| format!("--out {} has no file name", path.display()))?;
    lear_io::write_bytes(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}
