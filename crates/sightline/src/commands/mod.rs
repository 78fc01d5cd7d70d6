//! One module per subcommand.

pub mod calibrate;
pub mod cloud;
pub mod info;
pub mod plane;
