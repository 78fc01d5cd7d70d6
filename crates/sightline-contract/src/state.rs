//! What an application carries from one frame of a cell to the next, held by the caller.

use crate::TaskError;
use std::any::Any;

/// One cell's state for one application: a door's plane across a scan, the tracks on a belt.
/// The application makes it ([`crate::Locator::new_state`]) and reads it back by its own type
/// ([`CellState::get_mut`]); the caller only keeps it, one per cell, and passes it to every
/// locate of that cell. Applications that carry nothing use [`CellState::stateless`].
#[derive(Default)]
pub struct CellState(Option<Box<dyn Any + Send>>);

impl CellState {
    /// No state: every answer depends on its window alone.
    pub fn stateless() -> Self {
        Self(None)
    }

    /// A state holding `value`.
    pub fn new<T: Any + Send>(value: T) -> Self {
        Self(Some(Box::new(value)))
    }

    /// True for [`CellState::stateless`].
    pub fn is_stateless(&self) -> bool {
        self.0.is_none()
    }

    /// The state as the application's own type; an error naming `application` when it is
    /// another type or stateless (a state made by another application).
    pub fn get_mut<T: Any>(&mut self, application: &str) -> Result<&mut T, TaskError> {
        self.0.as_mut().and_then(|b| b.downcast_mut::<T>()).ok_or_else(|| TaskError::BadInput {
            source_name: format!("{application} cell state"),
            message: format!("not a state of the {application} application (make it with its new_state)"),
        })
    }
}

impl std::fmt::Debug for CellState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() { "CellState(..)" } else { "CellState(stateless)" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_is_read_back_by_its_type_only() {
        let mut state = CellState::new(41u32);
        *state.get_mut::<u32>("test").expect("u32") += 1;
        assert_eq!(*state.get_mut::<u32>("test").expect("u32"), 42);
        assert!(state.get_mut::<String>("test").is_err());
        assert!(!state.is_stateless());
        let mut none = CellState::stateless();
        assert!(none.is_stateless());
        assert!(none.get_mut::<u32>("test").unwrap_err().to_string().contains("test cell state"));
    }
}
