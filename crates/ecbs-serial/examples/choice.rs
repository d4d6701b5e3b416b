//! Serial ECBS with a chosen conflict rule on one MovingAI instance (a development aid
//! for comparing split rules): `choice MAP SCEN K earliest|busiest|seed:N:FIRST [SECONDS]`.
#![allow(clippy::print_stdout)]
use ecbs_serial::{ConflictChoice, EcbsConfig, Expander, Problem};
use mapf_core::{Budget, Stats};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let inst =
        mapf_core::movingai::load_instance(Path::new(&args[1]), Path::new(&args[2]), args[3].parse().unwrap()).unwrap();
    let choice = match args[4].as_str() {
        "earliest" => ConflictChoice::Earliest,
        "busiest" => ConflictChoice::Busiest,
        s => {
            let (seed, first) = s.strip_prefix("seed:").and_then(|r| r.split_once(':')).expect("seed:N:FIRST");
            ConflictChoice::Seeded { seed: seed.parse().unwrap(), first: first.parse().unwrap() }
        }
    };
    let secs: u64 = args.get(5).map_or(30, |s| s.parse().unwrap());
    let cfg = EcbsConfig::default();
    let t = Instant::now();
    let mut ex = Expander::new(Arc::new(Problem::new(inst.clone(), cfg.w)), cfg.bypass, cfg.ll_effort_cap);
    ex.choice = choice;
    let mut stats = Stats::default();
    let o =
        ecbs_serial::ecbs::run(&mut ex, &Budget::unlimited().with_time_limit(Duration::from_secs(secs)), &mut stats);
    let ok = o.solution().map(|s| mapf_core::validate::validate(&inst, s).is_empty());
    println!(
        "{} {} {:?} status={:?} valid={ok:?} time={:.2}s hl={} soc/lb={:.4}",
        args[2].rsplit('/').next().unwrap_or(""),
        args[3],
        choice,
        o.status(),
        t.elapsed().as_secs_f64(),
        ex.counters.expanded,
        stats.soc.zip(stats.lb).map_or(f64::NAN, |(s, l)| s as f64 / l as f64)
    );
}
