//! `ssr`: the command-line program of the ssr workspace.

mod heightmap;

use clap::{Parser, Subcommand};

/// Semantic-spatial reasoning for language-conditioned pick-and-place.
#[derive(Debug, Parser)]
#[command(name = "ssr", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fuse a recorded episode's RGB-D views into the top-down heightmap
    /// (writes PREFIX.color.png and PREFIX.height.npy).
    Heightmap(heightmap::HeightmapArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Heightmap(args) => heightmap::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
