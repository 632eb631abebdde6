//! Task planner, execution supervisor, task database and dialog manager MMI.
