//! `cargo xtask sweep`: the same walk over several seeds, one line per walk and a total, to
//! measure how robust the closed loop is on a terrain (and, with `--compare-blind`, the impact
//! forces of the blind mode against the vision mode on the same terrain and seed, Sec. 4.2).

use std::path::Path;

use clap::Args;
use rough_walk::walk::{Walk, WalkOutcome, WalkReport};

use crate::sim::{BlindGroundArg, WalkArgs, peak_impacts, walk_settings};

/// Arguments of `cargo xtask sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    walk: WalkArgs,
    /// Seeds: a half-open range `A..B` or a comma-separated list.
    #[arg(long, default_value = "0..10")]
    seeds: String,
    /// Walk every seed twice, with vision and blind, and compare their peak impact forces.
    #[arg(long)]
    compare_blind: bool,
    /// With a terrain spec file, give the spec each seed of the sweep (its terrains then
    /// differ; otherwise every walk has the file's terrain and only the sensor noise changes).
    #[arg(long)]
    reseed: bool,
}

/// Parses `A..B` or `a,b,c`.
fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("seeds `{text}` (expected A..B or a comma-separated list)");
    if let Some((a, b)) = text.split_once("..") {
        let a: u64 = a.trim().parse().map_err(|_| bad())?;
        let b: u64 = b.trim().parse().map_err(|_| bad())?;
        if b <= a {
            return Err(bad());
        }
        return Ok((a..b).collect());
    }
    text.split(',')
        .map(|s| s.trim().parse().map_err(|_| bad()))
        .collect()
}

/// One walk without a log; `reseed` gives the terrain spec the walk's seed.
fn walk(a: &WalkArgs, seed: u64, reseed: bool, root: &Path) -> Result<WalkReport, String> {
    let mut s = walk_settings(a, seed, root)?;
    if reseed {
        s.terrain = s.terrain.with_seed(seed);
    }
    Walk::new(s)
        .and_then(|w| w.run(|_| {}))
        .map_err(|e| format!("seed {seed}: {e}"))
}

/// Largest and mean peak impact force over the steps (N), NaN without a step.
fn impacts(r: &WalkReport) -> (f64, f64) {
    peak_impacts(r).unwrap_or((f64::NAN, f64::NAN))
}

/// Totals over the walks of a sweep.
#[derive(Default)]
struct Tally {
    walks: usize,
    completed: usize,
    steps: usize,
    distance: f64,
}

impl Tally {
    fn add(&mut self, r: &WalkReport) {
        self.walks += 1;
        self.completed += usize::from(r.outcome == WalkOutcome::Completed);
        self.steps += r.steps.len();
        self.distance += r.distance;
    }
}

fn outcome(r: &WalkReport) -> String {
    match &r.outcome {
        WalkOutcome::Completed => "completed".into(),
        WalkOutcome::Fell { time, .. } => format!("fell at {time:.2} s"),
    }
}

/// Runs the sweep; `Err` when a walk fails to start or any walk falls.
pub fn run(a: SweepArgs, root: &Path) -> Result<(), String> {
    let seeds = parse_seeds(&a.seeds)?;
    let mode = if a.walk.no_vision { "blind" } else { "vision" };
    let blind_ground = match a.walk.blind_ground {
        BlindGroundArg::Stance => "the standing sole's height",
        BlindGroundArg::Start => "the plane the walk began on",
    };
    println!(
        "  terrain {} ({mode}), {} seeds; blind ground: {blind_ground}",
        a.walk.terrain,
        seeds.len()
    );
    println!();
    if a.compare_blind {
        println!(
            "  seed  vision: outcome      steps  peak max / mean  speed  collision   blind: outcome       steps  peak max / mean  speed  collision"
        );
    } else {
        println!(
            "  seed  outcome          steps  distance  peak impact max / mean  contact speed  collision  tilted  beyond limits"
        );
    }
    let mut tally = Tally::default();
    let (mut blind_higher, mut blind_harder, mut blind_faster) = (0usize, 0usize, 0usize);
    for &seed in &seeds {
        let mut vision_args = a.walk.clone();
        if a.compare_blind {
            vision_args.no_vision = false;
        }
        let r = walk(&vision_args, seed, a.reseed, root)?;
        tally.add(&r);
        let (max, mean) = impacts(&r);
        if a.compare_blind {
            let mut blind_args = a.walk.clone();
            blind_args.no_vision = true;
            let b = walk(&blind_args, seed, a.reseed, root)?;
            tally.add(&b);
            let (bmax, bmean) = impacts(&b);
            blind_higher += usize::from(bmax > max);
            // The collisions compare the steps both walks took.
            let n = r.steps.len().min(b.steps.len());
            let (speed, collision) = mean_collision(&r, n);
            let (bspeed, bcollision) = mean_collision(&b, n);
            blind_harder += usize::from(bcollision > collision);
            blind_faster += usize::from(bspeed > speed);
            println!(
                "  {seed:>4}  {:<18} {:>5}  {max:>6.0} / {mean:>4.0} N  {speed:>5.3}  {collision:>7.0} N   {:<18} {:>5}  {bmax:>6.0} / {bmean:>4.0} N  {bspeed:>5.3}  {bcollision:>7.0} N",
                outcome(&r),
                r.steps.len(),
                outcome(&b),
                b.steps.len()
            );
        } else {
            let (speed, collision) = mean_collision(&r, usize::MAX);
            let tilted = r.tilted_touchdowns();
            println!(
                "  {seed:>4}  {:<16} {:>5}  {:>6.2} m  {max:>6.0} / {mean:>4.0} N        {speed:>5.3} m/s  {collision:>7.0} N  {tilted:>6}  {:>7.3} rad",
                outcome(&r),
                r.steps.len(),
                r.distance,
                r.joint_limit_excess.worst
            );
        }
    }
    println!();
    let Tally {
        walks,
        completed,
        steps,
        distance,
    } = tally;
    println!("  completed {completed} of {walks} walks; {steps} steps, {distance:.2} m in all");
    if a.compare_blind {
        println!(
            "  blind peak impact above vision's on {blind_higher} of {} seeds",
            seeds.len()
        );
        println!(
            "  over the steps both walks took, blind's mean collision peak is above vision's on \
             {blind_harder} of {n} seeds, its mean contact speed on {blind_faster}",
            n = seeds.len()
        );
    }
    if completed == walks {
        Ok(())
    } else {
        Err(format!("{} of {walks} walks fell", walks - completed))
    }
}

/// Mean contact speed and collision peak over the first `n` steps (NaN without a step).
fn mean_collision(r: &WalkReport, n: usize) -> (f64, f64) {
    r.collisions(n).map_or((f64::NAN, f64::NAN), |c| {
        (c.mean_contact_speed, c.mean_peak)
    })
}

#[cfg(test)]
mod tests {
    use super::parse_seeds;

    #[test]
    fn seeds_parse_as_ranges_and_lists() {
        assert_eq!(parse_seeds("2..5").unwrap(), vec![2, 3, 4]);
        assert_eq!(parse_seeds("7, 1,3").unwrap(), vec![7, 1, 3]);
        assert!(parse_seeds("5..5").is_err());
        assert!(parse_seeds("a..3").is_err());
        assert!(parse_seeds("1,,2").is_err());
    }
}
