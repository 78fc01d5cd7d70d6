//! `sightline`: the command line of the perception engine.
//!
//! Every subcommand returns `anyhow::Result`; errors print as one line naming the input and exit
//! with status 1 (2 for command-line usage errors, from clap).

mod commands;
mod dataset;
mod ply;

use clap::{Parser, Subcommand};

/// Vision-guided picking and placing: where is object N, and can I grasp it?
#[derive(Debug, Parser)]
#[command(name = "sightline", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Summarize a scene folder (or a TUM RGB-D folder).
    Info(commands::info::Args),
    /// Back-project one frame's depth into a PLY point cloud in the robot base frame.
    Cloud(commands::cloud::Args),
    /// Compute base_from_camera from camera/base point pairs (Kabsch) and write a cell file.
    Calibrate(commands::calibrate::Args),
    /// Find the dominant plane of a frame by RANSAC (JSON, base frame).
    Plane(commands::plane::Args),
    /// Render a simulated robot cell (labware, door, belt, sheet) with exact ground truth.
    Sim(commands::sim::Args),
    /// Render a labware workstation, locate every mark and write the annotated picture.
    Demo(commands::labware::DemoArgs),
    /// Teach marks, or belt parts from their CAD, into a catalog (the papers' offline step).
    Teach(commands::labware::TeachArgs),
    /// Locate labware and holder marks in a scene: JSON report and annotated picture.
    Locate(commands::labware::LocateArgs),
    /// Check laser-cut parts on a sheet (seed 003): aligned, tilted, fallen or absent, with poses.
    Sheet(commands::sheet::Args),
    /// Run a paper's experiment on simulated cells and print it beside the paper's figures.
    Eval(commands::eval::Args),
    /// Serve robots: TCP line protocol, JSON lines, audit log and live web dashboard.
    Serve(Box<commands::serve::Args>),
    /// Time the hot paths on this machine.
    Bench(commands::bench::Args),
}

fn main() {
    // Behave like a Unix tool when the reader goes away (`sightline plane … | head`): end quietly
    // on SIGPIPE instead of panicking on the failed write.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(args) => commands::info::run(args),
        Command::Cloud(args) => commands::cloud::run(args),
        Command::Calibrate(args) => commands::calibrate::run(args),
        Command::Plane(args) => commands::plane::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Sim(args) => commands::sim::run(args),
        Command::Sheet(args) => commands::sheet::run(args),
        Command::Demo(args) => commands::labware::demo(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Serve(args) => commands::serve::run(*args),
        Command::Teach(args) => commands::labware::teach(args),
        Command::Locate(args) => commands::labware::locate(args),
    };
    if let Err(error) = result {
        eprintln!("error: {}", one_line(&error));
        std::process::exit(1);
    }
}

/// The error and its causes on one line, each said once: a library error that already quotes its
/// source (`rgb/000000.png: missing`) is not followed by the same words again.
fn one_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn a_cause_already_quoted_is_not_repeated() {
        let source = std::io::Error::new(std::io::ErrorKind::NotFound, "missing");
        let quoting = sightline_scene::SceneError::Io { path: "rgb/000000.png".into(), source };
        let error = anyhow::Error::new(quoting).context("reading frame 0");
        assert_eq!(one_line(&error), "reading frame 0: rgb/000000.png: missing");
        let plain = anyhow::anyhow!("unexpected end of file").context("layout.csv");
        assert_eq!(one_line(&plain), "layout.csv: unexpected end of file");
    }
}
