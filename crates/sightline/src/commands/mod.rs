//! One module per subcommand.

pub mod bench;
pub mod calibrate;
pub mod cloud;
pub mod info;
pub mod plane;
pub mod sheet;
pub mod sim;
