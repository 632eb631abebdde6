//! What the test modules of this crate's integration tests saw, kept by the `id` parameter of
//! each test's module instances: the tests of one binary run in parallel, in one process.

use std::collections::HashMap;
use std::sync::Mutex;

/// A record of type `T` per test id, for a `static`.
pub struct ById<T>(Mutex<Option<HashMap<i64, T>>>);

impl<T: Default + Clone> ById<T> {
    pub const fn new() -> Self {
        ById(Mutex::new(None))
    }

    /// Changes the record of `id` (a default one at first).
    pub fn with(&self, id: i64, f: impl FnOnce(&mut T)) {
        if let Ok(mut g) = self.0.lock() {
            f(g.get_or_insert_with(HashMap::new).entry(id).or_default());
        }
    }

    /// The record of `id` so far (the default when there is none).
    pub fn get(&self, id: i64) -> T {
        self.0
            .lock()
            .ok()
            .and_then(|g| g.as_ref().and_then(|m| m.get(&id).cloned()))
            .unwrap_or_default()
    }
}
