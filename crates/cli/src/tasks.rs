//! `actuate tasks`: the registry's tasks with their spaces, controllers and metrics.

use actuate_tasks::{ObservationSpace, TaskKind};
use clap::Args;
use serde_json::json;

/// Flags of `actuate tasks`.
#[derive(Args)]
pub struct TasksArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: TasksArgs) -> anyhow::Result<()> {
    let mut list = Vec::new();
    for &task in TaskKind::ALL {
        let env = task.default_scenario().build(0)?;
        list.push((task, env.spec().clone(), task.controllers()));
    }
    if args.json {
        let v: Vec<_> = list
            .iter()
            .map(|(task, spec, ctl)| {
                json!({"task": task, "summary": task.summary(), "fidelities": task.fidelities(),
                       "controllers": ctl, "metrics": task.metrics(), "spec": spec})
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for (task, spec, ctl) in list {
        let obs = match &spec.observation {
            ObservationSpace::Box(b) => format!(
                "vector of {} ({})",
                b.dim(),
                b.units.first().map_or("", |u| u.as_str())
            ),
            ObservationSpace::Set { item, max_items } => {
                format!(
                    "set of up to {max_items} parcels × [{}]",
                    item.names.join(", ")
                )
            }
        };
        println!("{task}: {}", task.summary());
        match &task.fidelities()[1..] {
            [] => println!("  fidelity     {}", spec.fidelity),
            more => println!(
                "  fidelity     {} (default; also {})",
                spec.fidelity,
                more.join(", ")
            ),
        }
        println!("  observation  {obs}");
        println!(
            "  action       {} values in [{}, {}] {}",
            spec.action.dim(),
            spec.action.low.iter().cloned().fold(f32::MAX, f32::min),
            spec.action.high.iter().cloned().fold(f32::MIN, f32::max),
            spec.action
                .units
                .iter()
                .fold(String::new(), |acc, u| if acc.contains(u.as_str()) {
                    acc
                } else {
                    format!("{acc}{}{u}", if acc.is_empty() { "" } else { ", " })
                })
        );
        println!(
            "  step         {} s, episodes of {} steps",
            spec.dt_s, spec.max_episode_steps
        );
        println!("  controllers  {}", ctl.join(", "));
        let metrics: Vec<String> = task
            .metrics()
            .iter()
            .map(|m| format!("{} ({})", m.name, m.unit))
            .collect();
        if !metrics.is_empty() {
            println!("  metrics      {}", metrics.join(", "));
        }
    }
    Ok(())
}
