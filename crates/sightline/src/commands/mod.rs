//! One module per subcommand.

pub mod bench;
pub mod calibrate;
pub mod cloud;
pub mod eval;
pub mod info;
pub mod labware;
pub mod plane;
pub mod serve;
pub mod sheet;
pub mod sim;
