//! Developer tasks for mlfm (`cargo xtask <task>`): synthetic sequences, regression runs, benchmarks.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use mlfm_tracker::synth::{MotionKind, Synth, SynthParams};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "mlfm developer tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Generate a synthetic typing sequence in the sequence format (with ground truth).
    Synth {
        /// The text the hand types.
        #[arg(long, default_value = "hello world")]
        text: String,
        /// Output folder (created).
        #[arg(long)]
        out: PathBuf,
        /// Seed of the hand's perturbation, the scene, the motion and the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Sensor noise level: 0 none, 1 realistic, 2 twice as bad.
        #[arg(long, default_value_t = 1)]
        noise: u8,
        /// Size of the generating hand relative to the default 189 × 84 mm.
        #[arg(long, default_value_t = 1.0)]
        hand_scale: f64,
        /// How depth is made: `direct` (rendered + sensor noise) or `stripes` (not yet available).
        #[arg(long, default_value = "direct")]
        ranging: String,
        /// typing | static | wave | occlusion.
        #[arg(long, default_value = "typing")]
        kind: String,
    },
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.task {
        Task::Synth { text, out, seed, noise, hand_scale, ranging, kind } => {
            let Some(kind) = MotionKind::parse(&kind) else {
                bail!("--kind must be typing, static, wave or occlusion, got {kind:?}");
            };
            match ranging.as_str() {
                "direct" => {}
                "stripes" => bail!("--ranging stripes needs mlfm-ranging's decoder, which is not built yet (issue 4)"),
                other => bail!("--ranging must be direct or stripes, got {other:?}"),
            }
            let params = SynthParams { text, seed, noise, hand_scale, kind, ..SynthParams::default() };
            let synth = Synth::new(&params).map_err(anyhow::Error::msg)?;
            let t = std::time::Instant::now();
            synth.write(&out, |i, n| {
                if i % 10 == 0 || i == n {
                    eprint!("\rsynth: frame {i}/{n}");
                }
            })?;
            eprintln!();
            println!(
                "wrote {} frames, {} key presses to {} in {:.1} s (hand {:.0} × {:.0} mm)",
                synth.len(),
                synth.events.len(),
                out.display(),
                t.elapsed().as_secs_f64(),
                synth.shape.hand_length_mm,
                synth.shape.hand_breadth_mm
            );
            Ok(())
        }
    }
}
