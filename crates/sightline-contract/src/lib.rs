//! The contract between the applications and whatever drives them (the command line, the
//! service's TCP, Zenoh and web transports, the evaluations): all a transport needs to know of
//! an application, and nothing of how it works.
//!
//! An application is a [`Locator`]. It declares
//! - the target kinds the robot's short commands name ([`Roles`]: `GRASP 3` → `labware 3`),
//! - how many consecutive frames one answer reads ([`WindowSpec`]: the labware marks 1, the
//!   sheet a temporal median of 3 and up to 30 for a second look),
//! - what it carries from one frame to the next ([`CellState`]: a door's plane across a scan,
//!   the tracks on a belt; nothing for the labware and the sheet),
//!
//! and answers a [`TargetQuery`] on a [`FrameWindow`] with a [`Report`]: per target its state,
//! verdict with the reason, pose in the robot base frame and the numbers behind it. Unusable
//! input is a [`TaskError`] that names it.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod error;
mod report;
mod state;
mod window;

pub use error::TaskError;
pub use report::{Report, TargetQuery, TargetReport};
pub use sightline_scene::Frame;
pub use state::CellState;
pub use window::{FrameWindow, WindowSpec};

/// The target kinds that the robot's short commands name (`GRASP <id>`, `PLACE <id>` in the
/// line protocol); `None` where the application has no such target.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Roles {
    /// What `GRASP <id>` locates (labware: `labware`; sheet: `part`).
    pub grasp: Option<String>,
    /// What `PLACE <id>` locates (labware: `holder`).
    pub place: Option<String>,
}

impl Roles {
    /// Roles from kind names.
    pub fn new(grasp: Option<&str>, place: Option<&str>) -> Self {
        Self { grasp: grasp.map(str::to_string), place: place.map(str::to_string) }
    }
}

/// An application that answers "where is target N, and can I grasp it?".
///
/// Callers keep one [`CellState`] per cell, made by [`Locator::new_state`], and pass it to every
/// [`Locator::locate`] of that cell, one call at a time; with a stateless application (the
/// state [`CellState::is_stateless`]) they may run calls concurrently, each with a state of its
/// own. An application must give the same answer when called twice on the same window (the
/// service locates one frame for several queries): state advances with frames it has not seen,
/// not with calls.
pub trait Locator: Send + Sync {
    /// Short name of the application (`labware`, `sheet`…).
    fn name(&self) -> &str;

    /// The kinds `GRASP` and `PLACE` stand for; none by default.
    fn roles(&self) -> Roles {
        Roles::default()
    }

    /// How many consecutive frames one answer reads; one by default.
    fn window(&self) -> WindowSpec {
        WindowSpec::SINGLE
    }

    /// A cell's state before its first frame; stateless by default.
    fn new_state(&self) -> CellState {
        CellState::stateless()
    }

    /// Locates the queried targets on `window` (its newest frame is the one answered for). A
    /// target that is not found is a [`TargetReport`] with its reason, not an error; errors are
    /// for unusable input (an unknown target kind or id, a frame the application cannot read,
    /// a state of another application).
    fn locate(&self, window: &FrameWindow<'_>, state: &mut CellState, query: &TargetQuery)
    -> Result<Report, TaskError>;

    /// [`Locator::locate`] on one frame with a fresh state: for callers that hold single frames
    /// (`sightline locate`, the evaluations).
    fn locate_frame(&self, frame: &Frame, query: &TargetQuery) -> Result<Report, TaskError> {
        let mut state = self.new_state();
        self.locate(&FrameWindow::single(frame), &mut state, query)
    }
}
