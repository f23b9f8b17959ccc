//! `biped simulate`: the closed loop of any robot from its scenario's initial state.

use crate::cli::SimulateArgs;
use crate::record::{RunRecorder, TrajectoryWriter};
use crate::robots::{CliRobot, Visitor};
use anyhow::Result;

/// Refuses `--steps` and `--record-every` out of range.
pub fn check_args(a: &SimulateArgs) -> Result<()> {
    if a.steps == 0 {
        return Err(crate::bad_input("--steps 0: must be >= 1"));
    }
    if a.steps > 100_000 {
        return Err(crate::bad_input(format!(
            "--steps {}: at most 100000",
            a.steps
        )));
    }
    if a.record_every == 0 {
        return Err(crate::bad_input("--record-every 0: must be >= 1"));
    }
    Ok(())
}

pub fn run(a: &SimulateArgs) -> Result<()> {
    check_args(a)?;
    crate::robots::visit(crate::config::load_any(&a.scenario)?, Command(a))
}

struct Command<'a>(&'a SimulateArgs);

impl Visitor for Command<'_> {
    type Output = Result<()>;

    fn visit<S: CliRobot>(self, sc: S) -> Result<()> {
        let a = self.0;
        // Prepared before any file is created, so a scenario that cannot run leaves nothing
        // behind.
        let p = crate::robots::prepare(&sc, &a.run)?;
        // The trajectory goes to disk as the run produces it, and the step records are
        // spooled: memory stays flat however long the run (issue 12, item 2).
        let mut rec = RunRecorder::new(a.steps, a.out.as_deref());
        if let Some(dir) = &a.out {
            let header = S::trajectory_header(&p);
            let header: Vec<&str> = header.iter().map(String::as_str).collect();
            let robot = &p.model;
            rec = rec.with_trajectory(TrajectoryWriter::create(
                &dir.join("trajectory.csv"),
                &header,
                a.record_every,
                Box::new(move |s| S::trajectory_row(robot, s)),
            )?);
        }
        let summary = p.run(a.steps, &mut rec);
        let steps = rec.finish()?;
        S::simulate_output(&p, &summary, &steps, a)
    }
}
