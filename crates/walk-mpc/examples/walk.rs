//! Walks from standstill with a velocity command for a number of steps, stops, and writes the
//! trajectory as a plot (top view and against time, like the figures of Herdt et al. 2010) and
//! optionally as JSON.
//!
//! ```sh
//! cargo run --release -p walk-mpc --example walk -- --vx 0.2 --vy 0 --omega 0 --steps 12 \
//!     --plot walk.png --json walk.json
//! ```
use clap::Parser;
use plotters::prelude::*;
use serde_json::json;
use walk_mpc::*;

/// DejaVu Sans (Debian fonts-dejavu-core, Bitstream Vera licence: assets/DejaVuSans-LICENSE.txt).
static FONT: &[u8] = include_bytes!("assets/DejaVuSans.ttf");

#[derive(Parser, Debug)]
#[command(about = "Herdt-2010 walking MPC: walk, stop, plot")]
struct Args {
    /// Forward velocity (m/s).
    #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
    vx: f64,
    /// Lateral velocity (m/s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    vy: f64,
    /// Yaw rate (rad/s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    omega: f64,
    /// Steps to walk before the stop command.
    #[arg(long, default_value_t = 12)]
    steps: usize,
    /// Output PNG.
    #[arg(long, default_value = "walk.png")]
    plot: String,
    /// Optional JSON trajectory (every 10 ms).
    #[arg(long)]
    json: Option<String>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let cfg = WalkConfig::default();
    let mut pg = DefaultMpc::standing(cfg.clone(), 0.0, 0.0, 0.0)?;
    let status = pg.set_command(VelocityCommand::new(args.vx, args.vy, args.omega))?;
    if let CommandStatus::Clamped { applied, .. } = status {
        eprintln!("command beyond the step limits, clamped to {applied:?}");
    }
    let mut refs: Vec<WalkReference> = Vec::new();
    let mut steps = 0usize;
    let mut stopped_at = None;
    let mut prev = pg.reference().support.kind;
    // Walk, then stop; give up 20 s after the stop command.
    loop {
        let r = *pg.tick()?;
        if matches!(prev, SupportKind::Single { .. })
            && !matches!(r.support.kind, SupportKind::Single { .. })
        {
            steps += 1;
            if steps == args.steps {
                pg.set_command(VelocityCommand::default())?;
                stopped_at = Some(r.time);
            }
        }
        prev = r.support.kind;
        refs.push(r);
        let done = stopped_at.is_some_and(|t| {
            (r.support.kind == SupportKind::Standing && r.time > t + 1.5) || r.time > t + 20.0
        });
        if done {
            break;
        }
    }
    let last = refs.last().expect("at least one tick");
    println!(
        "walked {} steps in {:.2} s, {} MPC iterations ({}), final CoM ({:.3}, {:.3}), {:?}",
        steps,
        last.time,
        last.status.iterations,
        pg.solver_mut().name(),
        last.com.pos[0],
        last.com.pos[1],
        last.support.kind
    );
    // Footprints: every pose a foot took on the ground.
    let mut prints: Vec<(Side, FootPose)> = vec![
        (Side::Left, refs[0].feet[0]),
        (Side::Right, refs[0].feet[1]),
    ];
    for w in refs.windows(2) {
        for side in [Side::Left, Side::Right] {
            let (a, b) = (w[0].feet[side.index()], w[1].feet[side.index()]);
            if a != b
                && !matches!(w[1].support.kind, SupportKind::Single { support } if support != side)
            {
                prints.push((side, b));
            }
        }
    }
    plot(&args.plot, &cfg, &refs, &prints)?;
    println!("plot written to {}", args.plot);
    if let Some(path) = &args.json {
        let samples: Vec<_> = refs
            .iter()
            .step_by(10)
            .map(|r| {
                json!({
                    "t": r.time,
                    "com": r.com.pos, "com_vel": r.com.vel, "com_acc": r.com.acc,
                    "com_height": r.com.height,
                    "zmp": r.zmp,
                    "support": format!("{:?}", r.support.kind),
                    "time_in_phase": r.support.time_in_phase,
                    "waist_yaw": r.waist_yaw,
                    "next_steps": r.planned_steps().iter().map(|s| json!({
                        "side": format!("{:?}", s.side), "x": s.pose.x, "y": s.pose.y,
                        "yaw": s.pose.yaw, "liftoff": s.liftoff_time, "touchdown": s.touchdown_time,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        let footprints: Vec<_> = prints
            .iter()
            .map(|(s, p)| json!({"side": format!("{s:?}"), "x": p.x, "y": p.y, "z": p.z, "yaw": p.yaw}))
            .collect();
        let doc = json!({
            "command": {"vx": args.vx, "vy": args.vy, "omega": args.omega},
            "config": {"T": cfg.sampling_period, "N": cfg.horizon, "com_height": cfg.com_height,
                        "single_support": cfg.single_support, "double_support": cfg.double_support,
                        "foot": [cfg.foot.length, cfg.foot.width], "security_margin": cfg.security_margin},
            "footprints": footprints,
            "samples": samples,
        });
        std::fs::write(path, serde_json::to_string(&doc)?)?;
        println!("trajectory written to {path}");
    }
    Ok(())
}

fn plot(
    path: &str,
    cfg: &WalkConfig,
    refs: &[WalkReference],
    prints: &[(Side, FootPose)],
) -> Result<(), Box<dyn std::error::Error>> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "cannot load the font")?;
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(560);
    let (bl, br) = bottom.split_horizontally(700);
    let blue = RGBColor(30, 90, 200);
    let red = RGBColor(210, 50, 40);
    let green = RGBColor(40, 150, 60);
    let orange = RGBColor(230, 140, 20);

    // Top view, equal axes.
    let xs = refs
        .iter()
        .map(|r| r.com.pos[0])
        .chain(prints.iter().map(|p| p.1.x));
    let ys = refs
        .iter()
        .map(|r| r.com.pos[1])
        .chain(prints.iter().map(|p| p.1.y));
    let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let (y0, y1) = ys.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half_w = ((x1 - x0) / 2.0 + 0.2).max((y1 - y0) / 2.0 * 1330.0 / 480.0 + 0.2);
    let half_h = half_w * 480.0 / 1330.0;
    let mut ch = ChartBuilder::on(&top)
        .caption("top view: CoM, ZMP and footprints", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(cx - half_w..cx + half_w, cy - half_h..cy + half_h)?;
    ch.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    for (side, p) in prints {
        let c = if *side == Side::Left { green } else { orange };
        let mut corners: Vec<(f64, f64)> =
            cfg.foot.corners(p).iter().map(|q| (q[0], q[1])).collect();
        corners.push(corners[0]);
        ch.draw_series(std::iter::once(PathElement::new(
            corners,
            c.stroke_width(2),
        )))?;
    }
    ch.draw_series(LineSeries::new(
        refs.iter().map(|r| (r.com.pos[0], r.com.pos[1])),
        blue.stroke_width(2),
    ))?
    .label("CoM")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
    ch.draw_series(LineSeries::new(
        refs.iter().map(|r| (r.zmp[0], r.zmp[1])),
        red,
    ))?
    .label("ZMP")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
    ch.draw_series(std::iter::once(PathElement::new(vec![], green)))?
        .label("left foot")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green.stroke_width(2)));
    ch.draw_series(std::iter::once(PathElement::new(vec![], orange)))?
        .label("right foot")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], orange.stroke_width(2)));
    ch.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;

    // Against time.
    let t1 = refs.last().map(|r| r.time).unwrap_or(1.0);
    for (area, ax, name) in [(&bl, 0usize, "x"), (&br, 1usize, "y")] {
        let vals = refs.iter().flat_map(|r| [r.com.pos[ax], r.zmp[ax]]);
        let (lo, hi) = vals.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let pad = 0.05 * (hi - lo).max(0.05);
        let mut ch = ChartBuilder::on(area)
            .caption(
                format!("{name}: CoM and ZMP against time"),
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t1, lo - pad..hi + pad)?;
        ch.configure_mesh()
            .x_desc("t (s)")
            .y_desc(format!("{name} (m)"))
            .draw()?;
        ch.draw_series(LineSeries::new(
            refs.iter().map(|r| (r.time, r.com.pos[ax])),
            blue.stroke_width(2),
        ))?
        .label("CoM")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
        ch.draw_series(LineSeries::new(
            refs.iter().map(|r| (r.time, r.zmp[ax])),
            red,
        ))?
        .label("ZMP")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
