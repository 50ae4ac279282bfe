//! One module per subcommand, each with its clap arguments.

pub mod bench;
