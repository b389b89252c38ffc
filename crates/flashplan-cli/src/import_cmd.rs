//! `flashplan import mbm`: MotionBenchMaker's problems as it ships them (MoveIt planning-scene
//! and request YAML files) to one v2 query file per family ([`flashplan_experiments::mbm`]).
use std::path::PathBuf;

use clap::{Args, Subcommand};
use flashplan_experiments::mbm::{import_family, FAMILIES};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

use crate::error::CliResult;

#[derive(Subcommand)]
pub enum ImportCommand {
    /// The seven Panda families of the unpacked problems archive (DIR/problems/<family>_panda
    /// or DIR/<family>_panda): <family>.json each, problems whose start or goal collides left
    /// out, `straight_line_valid` at VAMP's resolution.
    Mbm(MbmImportArgs),
}

#[derive(Args)]
pub struct MbmImportArgs {
    /// The unpacked archive (e.g. from ../shared/reference/mbm/raw/problems.tar.bz2).
    dir: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(cmd: ImportCommand) -> CliResult<()> {
    let ImportCommand::Mbm(args) = cmd;
    let problems = if args.dir.join("problems").is_dir() { args.dir.join("problems") } else { args.dir.clone() };
    // MotionBenchMaker's robot: the Panda with the Franka hand.
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let mut total = 0;
    for family in FAMILIES {
        let file = import_family(&problems, family, &robot)?;
        let path = args.out.join(format!("{family}.json"));
        file.write(&path)?;
        eprintln!("{family}: {} problems -> {}", file.queries.len(), path.display());
        total += file.queries.len();
    }
    eprintln!("{total} problems in {} families", FAMILIES.len());
    Ok(())
}
