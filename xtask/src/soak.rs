//! The soak run: a long sequence through the real `mlfm track` binary, its resident memory and CPU
//! time sampled from /proc while it runs, its per-frame times read back from tracks.jsonl.
//!
//! The long sequence is a generated typing sequence played forwards and backwards (a palindrome, so
//! the motion never jumps) until it has the frames asked for; its frames are hard links to the
//! generated PNGs, so 10,000 frames cost no disk. The tracker sees an ordinary sequence folder.
//!
//! Every second the monitor also times a fixed piece of arithmetic (the reference): on a shared
//! machine the wall clock of the same work moves by a quarter within minutes, so per-frame time is
//! judged relative to the reference measured over the same frames (the wall clock's and the CPU
//! time's changes are printed beside it).

use std::io::{Read, Seek};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mlfm_tracker::plot::{LinePlot, Series};
use mlfm_tracker::synth::{Synth, SynthParams};

/// Resident and peak resident set (kB) of a running process, from /proc/PID/status.
fn memory_kb(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field =
        |name: &str| status.lines().find(|l| l.starts_with(name))?.split_whitespace().nth(1)?.parse::<u64>().ok();
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// CPU time (user + system, seconds) a running process has used, from /proc/PID/stat.
fn cpu_seconds(pid: u32, ticks_per_second: f64) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // the fields after the command name (which may hold spaces, in parentheses): state is the first,
    // utime the 12th, stime the 13th
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / ticks_per_second)
}

/// The clock ticks per second of /proc's times (`getconf CLK_TCK`; 100 when that cannot run).
fn clock_ticks() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|t| *t > 0.0)
        .unwrap_or(100.0)
}

/// CPU seconds at frame `f`, interpolated between the samples (frames done, CPU seconds) around it.
fn cpu_at(samples: &[(usize, f64)], f: usize) -> Option<f64> {
    let after = samples.iter().position(|s| s.0 >= f)?;
    let (f1, c1) = samples[after];
    let Some(&(f0, c0)) = after.checked_sub(1).map(|i| &samples[i]) else { return Some(c1) };
    if f1 == f0 {
        return Some(c1);
    }
    Some(c0 + (c1 - c0) * (f - f0) as f64 / (f1 - f0) as f64)
}

/// Milliseconds a fixed piece of arithmetic takes now (about 1.4 ms on this VM): the host's speed at
/// this moment, which a shared machine changes by a quarter within minutes whatever the program does.
fn reference_ms() -> f64 {
    let started = Instant::now();
    let mut x = [1.0f64; 4096];
    for _ in 0..200 {
        for v in x.iter_mut() {
            *v = (*v * 1.000_001 + 0.5).sqrt();
        }
        std::hint::black_box(&mut x);
    }
    started.elapsed().as_secs_f64() * 1e3
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

/// Builds the long sequence under `dir/seq` from a generated one under `dir/base`.
fn long_sequence(dir: &Path, frames: usize) -> Result<PathBuf> {
    let base = dir.join("base");
    if !base.join("groundtruth.jsonl").exists() {
        let params = SynthParams {
            text: "the quick brown fox jumps over the lazy dog".into(),
            seed: 11,
            ..SynthParams::default()
        };
        let synth = Synth::new(&params).map_err(anyhow::Error::msg)?;
        synth.write(&base, |_, _| {})?;
    }
    let n = std::fs::read_dir(base.join("depth")).with_context(|| format!("{}: cannot list", base.display()))?.count();
    if n < 2 {
        bail!("{}: too few frames to loop", base.display());
    }
    let seq = dir.join("seq");
    let _ = std::fs::remove_dir_all(&seq);
    std::fs::create_dir_all(seq.join("depth")).with_context(|| format!("{}: cannot create", seq.display()))?;
    for file in ["camera.json", "keyboard.json"] {
        std::fs::copy(base.join(file), seq.join(file)).with_context(|| format!("{}: cannot copy", file))?;
    }
    let period = 2 * n - 2;
    for i in 0..frames {
        let k = i % period;
        let source = mlfm_tracker::sequence::depth_path(&base, if k < n { k } else { period - k });
        let target = mlfm_tracker::sequence::depth_path(&seq, i);
        if std::fs::hard_link(&source, &target).is_err() {
            std::fs::copy(&source, &target).with_context(|| format!("{}: cannot copy", target.display()))?;
        }
    }
    Ok(seq)
}

/// Counts the newlines appended to a file since `offset` (updated).
fn count_new_lines(path: &Path, offset: &mut u64) -> usize {
    let Ok(mut file) = std::fs::File::open(path) else { return 0 };
    if file.seek(std::io::SeekFrom::Start(*offset)).is_err() {
        return 0;
    }
    let mut bytes = Vec::new();
    if file.read_to_end(&mut bytes).is_err() {
        return 0;
    }
    // only whole lines count: stop at the last newline
    let Some(last) = bytes.iter().rposition(|b| *b == b'\n') else { return 0 };
    *offset += last as u64 + 1;
    bytes[..=last].iter().filter(|b| **b == b'\n').count()
}

/// Runs the soak: `frames` frames through `mlfm track`; writes `picture`; fails when memory grows by
/// more than 5 % after warm-up or the last 1,000 frames' median time differs from the first 1,000's by
/// more than 10 %.
pub(crate) fn soak(frames: usize, threads: usize, picture: &Path) -> Result<()> {
    if frames < 2_000 {
        bail!("--frames must be at least 2000 (two windows of 1,000 frames are compared), got {frames}");
    }
    let dir = PathBuf::from("target/mlfm-soak");
    let seq = long_sequence(&dir, frames)?;
    let status = std::process::Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--release", "--quiet", "-p", "mlfm-tracker", "--bin", "mlfm"])
        .status()
        .context("cannot run cargo build")?;
    if !status.success() {
        bail!("cargo build of the mlfm binary failed");
    }
    let out = dir.join("out");
    let _ = std::fs::remove_dir_all(&out);
    let log = std::fs::File::create(dir.join("mlfm.log")).context("target/mlfm-soak/mlfm.log: cannot create")?;
    let started = Instant::now();
    let mut child = std::process::Command::new("target/release/mlfm")
        .arg("track")
        .arg(&seq)
        .arg("--out")
        .arg(&out)
        .arg("--threads")
        .arg(threads.to_string())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .context("target/release/mlfm: cannot start")?;
    let pid = child.id();
    // (frames done, rss kB) and (frames done, CPU seconds) every quarter second
    let mut samples: Vec<(usize, u64)> = Vec::new();
    let mut cpu: Vec<(usize, f64)> = Vec::new();
    // (frames done, the reference's ms) every second
    let mut reference: Vec<(usize, f64)> = Vec::new();
    let ticks = clock_ticks();
    let (mut done, mut offset, mut peak) = (0usize, 0u64, 0u64);
    let tracks = out.join("tracks.jsonl");
    let exit = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if let Some((rss, hwm)) = memory_kb(pid) {
            done += count_new_lines(&tracks, &mut offset);
            samples.push((done, rss));
            peak = peak.max(hwm);
            if let Some(c) = cpu_seconds(pid, ticks).filter(|_| done > 0) {
                cpu.push((done, c));
            }
            if samples.len().is_multiple_of(4) {
                reference.push((done, reference_ms()));
            }
            if samples.len().is_multiple_of(40) {
                eprint!("\rsoak: {done}/{frames} frames, {:.1} MB resident", rss as f64 / 1024.0);
            }
        }
        std::thread::sleep(Duration::from_millis(250));
    };
    eprintln!();
    if !exit.success() {
        bail!("mlfm track failed ({exit}); see target/mlfm-soak/mlfm.log");
    }
    let lines = mlfm_tracker::sequence::read_tracks(&tracks)?;
    if lines.len() != frames {
        bail!("{}: {} lines for {frames} frames", tracks.display(), lines.len());
    }
    let times: Vec<f64> = lines.iter().map(|l| l.ms_total).collect();
    let first = median(&mut times[..1000].to_vec());
    let last = median(&mut times[frames - 1000..].to_vec());
    let warm = samples.iter().find(|s| s.0 >= 1000).map_or(0, |s| s.1);
    let fin = samples.iter().rev().find(|s| s.0 > 0).map_or(0, |s| s.1);
    let mb = |kb: u64| (kb as f64 / 1024.0 * 10.0).round() / 10.0;
    let growth = (fin as f64 - warm as f64) / (warm as f64).max(1.0);
    let change = (last - first) / first;
    // CPU time per frame over the same windows (from the first frame written: the start-up, reading
    // the model and estimating the hand's length, is not a frame's): the work the program does,
    // which a shared host's load does not change the way it changes the wall clock
    let cpu_ms = |a: usize, b: usize| Some((cpu_at(&cpu, b)? - cpu_at(&cpu, a)?) * 1e3 / (b - a) as f64);
    // the last window ends at the last frame sampled: the run can end between two samples, and
    // there is nothing to interpolate beyond the last one
    let sampled = cpu.last().map_or(frames, |s| s.0).min(frames.saturating_sub(1));
    let (cpu_first, cpu_last) = (cpu_ms(1, 1000), cpu_ms(sampled.saturating_sub(1000), sampled));
    let cpu_change = cpu_first.zip(cpu_last).map(|(a, b)| (b - a) / a);
    // each window's median frame time over the median reference time measured while it ran: the
    // program's time relative to what the host gave a thread then
    let reference_in = |a: usize, b: usize| {
        let mut r: Vec<f64> = reference.iter().filter(|s| s.0 >= a && s.0 <= b).map(|s| s.1).collect();
        Some(median(&mut r)).filter(|m| m.is_finite() && *m > 0.0)
    };
    let (ref_first, ref_last) = (reference_in(1, 1000), reference_in(frames - 1000, frames));
    let relative_change = ref_first.zip(ref_last).map(|(a, b)| (last / b - first / a) / (first / a));
    let round3 = |x: f64| (x * 1e3).round() / 1e3;
    println!(
        "{}",
        serde_json::json!({
            "frames": frames,
            "threads": threads,
            "seconds": (started.elapsed().as_secs_f64() * 10.0).round() / 10.0,
            "peak_rss_mb": mb(peak),
            "rss_after_1000_frames_mb": mb(warm),
            "final_rss_mb": mb(fin),
            "rss_growth_after_warmup": (growth * 1e4).round() / 1e4,
            "median_ms_first_1000": (first * 1e3).round() / 1e3,
            "median_ms_last_1000": (last * 1e3).round() / 1e3,
            "time_change": (change * 1e4).round() / 1e4,
            "cpu_ms_per_frame_first_1000": cpu_first.map(round3),
            "cpu_ms_per_frame_last_1000": cpu_last.map(round3),
            "cpu_time_change": cpu_change.map(|c| (c * 1e4).round() / 1e4),
            "reference_ms_first_1000": ref_first.map(round3),
            "reference_ms_last_1000": ref_last.map(round3),
            "relative_time_change": relative_change.map(|c| (c * 1e4).round() / 1e4),
        })
    );
    // the picture: resident MB (red) and the 200-frame running median of ms per frame (blue)
    let mut running = Vec::new();
    for end in (200..=frames).step_by(100) {
        running.push((end as f64, median(&mut times[end - 200..end].to_vec())));
    }
    // and the CPU ms per frame over the same windows (green)
    let running_cpu: Vec<(f64, f64)> = (200..=frames)
        .step_by(100)
        .filter_map(|end| Some((end as f64, (cpu_at(&cpu, end)? - cpu_at(&cpu, end - 200)?) * 1e3 / 200.0)))
        .collect();
    let top = (running.iter().chain(&running_cpu).map(|p| p.1).fold(mb(peak), f64::max) / 10.0).ceil().max(1.0) * 10.0;
    let plot = LinePlot {
        x_range: (0.0, frames as f64),
        y_range: (0.0, top),
        x_ticks: (0..=5).map(|t| (t * frames / 5) as f64).collect(),
        y_ticks: (0..=5).map(|t| t as f64 * top / 5.0).collect(),
        series: vec![
            Series {
                points: samples.iter().map(|(f, kb)| (*f as f64, *kb as f64 / 1024.0)).collect(),
                color: [200, 40, 40],
                name: "resident MB".into(),
            },
            Series { points: running, color: [40, 80, 200], name: "ms per frame (median of 200)".into() },
            Series { points: running_cpu, color: [40, 160, 60], name: "CPU ms per frame".into() },
        ],
        x_label: "frame".into(),
        y_label: "MB, ms".into(),
    };
    plot.render(640, 400).save(picture).with_context(|| format!("{}: cannot write", picture.display()))?;
    println!(
        "wrote {} (x: frame; red: resident MB, blue: median ms per frame over 200 frames, green: CPU ms per frame over them)",
        picture.display()
    );
    if growth > 0.05 {
        bail!("resident memory grew {:.1} % after warm-up ({} → {} MB)", growth * 100.0, mb(warm), mb(fin));
    }
    // the verdict on the time relative to the host's speed; the wall clock's change is printed too
    let percent = |c: Option<f64>| c.map_or("not measured".to_string(), |c| format!("{:+.1} %", c * 100.0));
    let judged = relative_change.unwrap_or(change);
    if judged.abs() > 0.10 {
        bail!(
            "the last 1,000 frames' median time differs from the first's by {} relative to the host's speed \
             (wall clock {:+.1} %, CPU time per frame {})",
            percent(Some(judged)),
            change * 100.0,
            percent(cpu_change)
        );
    }
    eprintln!(
        "soak: per-frame time relative to the host's speed {}, wall clock {:+.1} %, CPU time per frame {}",
        percent(Some(judged)),
        change * 100.0,
        percent(cpu_change)
    );
    Ok(())
}
